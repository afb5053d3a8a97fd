"""The preset schema: every section a preset may have, as dataclasses whose fields carry their
default, range or choices and a one-line doc (`spec`). tifluid.config.presets reads, checks and writes
presets against it.

[forces], [fluid] and [run] are assembled: the keys every model shares (the Core* classes below)
and each registered model's own keys (tifluid.models.registry; the paper's constants and box, the
liquid's time step and upkeep), in the order presets have always been written (ORDER), so that a
model plugin brings its keys with it.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from tifluid.config.fields import spec
from tifluid.geometry.meshes import MAX_SUBDIVISIONS
from tifluid.models import registry

MESH_KINDS = {  # kind -> the [mesh] keys it uses, beside kind, radius and perturb
    "octasphere": ("level",), "icosphere": ("subdivisions",), "uv_sphere": ("rings", "segments"),
    "box": ("subdivisions",), "ellipsoid": ("axes", "subdivisions"), "blob": ("subdivisions",), "file": ("path",),
    # open meshes resting on walls (model = "surface-tension"): a cap on wall 0, a bridge from wall 0 to wall 1
    "cap": ("angle", "stretch", "vertices", "line_vertices"), "bridge": ("rings", "segments"),
    "capsule": ("length", "around", "wavenumber"),  # a liquid thread (the pinch preset)
}
# Limits checked before anything is read or parsed: a preset is a few kB of TOML, never a
# device, a FIFO or a gigabyte; nothing in it is nested more than a few levels.

@dataclass
class Mesh:
    kind: str = spec("octasphere", choices=tuple(MESH_KINDS), doc="which surface to start from")
    level: int = spec(3, range=(0, MAX_SUBDIVISIONS), doc="octasphere subdivisions (3 = the paper's 258 vertices)")
    subdivisions: int = spec(3, range=(0, MAX_SUBDIVISIONS), doc="icosphere / box / ellipsoid subdivisions")
    rings: int = spec(16, range=(1, 1000), doc="uv_sphere vertex rings between the poles")
    segments: int = spec(16, range=(3, 1000), doc="uv_sphere vertices per ring")
    axes: list = spec([1.0, 1.0, 2.0], range=(1e-3, 1e3), doc="ellipsoid semi-axes")
    path: str = spec("", doc="mesh file, relative to the preset")
    length: float = spec(36.06, range=(1e-3, 1e4), doc="capsule: the cylinder's length between its caps, in radii")
    around: int = spec(16, range=(3, 256), doc="capsule: vertices around the cylinder")
    wavenumber: float = spec(0.697, range=(0.0, 100.0), doc="capsule: kR of the radius perturbation R(1 + amplitude cos kz)")
    radius: float = spec(1.0, range=(1e-6, 1e6), doc="the mesh is scaled to a sphere of this radius's volume "
                                                     "(capsule: the cylinder's radius)")
    perturb: float = spec(0.0, range=(0.0, 1.0), doc="random noise on the start, as a fraction of the edge length")
    mode: int = spec(0, range=(0, 8), doc="a Legendre shape mode l on the start (0: none), about z")
    amplitude: float = spec(0.0, range=(-0.5, 0.5), doc="that mode's relative amplitude: r = R(1 + amplitude P_l(cos θ)); "
                                                        "capsule: ε of R(1 + ε cos kz)")
    angle: float | None = spec(None, range=(1.0, 179.0), auto=True,
                               doc="cap: the starting cap's angle in degrees (auto: the wall's)")
    stretch: float = spec(0.2, range=(0.0, 2.0), doc="cap: the start is stretched up by this, narrowed to keep its volume")
    vertices: int = spec(600, range=(50, 200000), doc="cap: about this many vertices")
    line_vertices: int = spec(0, range=(0, 100000), doc="cap: contact-line vertices (0: graded, at least 40)")


@dataclass
class Droplet(Mesh):
    """One `[[droplets]]` entry: the [mesh] keys (defaults from [mesh]) plus where it starts."""
    center: list = spec([0.0, 0.0, 0.0], range=(-1e9, 1e9), doc="where its centroid starts")
    velocity: list = spec([0.0, 0.0, 0.0], range=(-1e9, 1e9), doc="initial velocity (models with inertia)")
    spin: list = spec([0.0, 0.0, 0.0], range=(-1e9, 1e9),
                      doc="angular velocity in rad/s: refused, since potential flow carries no vorticity")


@dataclass
class Wall:
    """One `[[walls]]` entry: a plane the liquid wets at Young's contact angle."""
    point: list = spec([0.0, 0.0, 0.0], range=(-1e9, 1e9), doc="a point of the plane")
    normal: list = spec([0.0, 0.0, 1.0], range=(-1.0, 1.0), doc="its normal, into the liquid's side")
    contact_angle: float = spec(90.0, range=(1.0, 179.0), doc="Young's angle in degrees (water on glass ~25)")
    contact_line: str = spec("free", choices=("free", "pinned"),
                             doc="liquid: free, the line slides along the wall with the flow; pinned, it stays put")
    line_friction: float = spec(0.0, range=(0.0, 1e3),
                                doc="liquid: contact-line friction ζ in Pa·s (0: none, the free line moves with the "
                                    "flow); > 0, the line moves along the wall at (γ/ζ)(cos θ_Y − cos θ), "
                                    "dissipating ζv² per length")


@dataclass
class CoreForces:
    """[forces] keys of every model; the model's own follow (`Forces`)."""
    model: str = spec("paper", doc="; ".join(f"{m.name}: {m.summary}" for m in registry.models()))
    upkeep: str = spec("remesh", choices=("off", "smooth", "remesh"),
                       doc="physical models: mesh upkeep (tangential smoothing; remesh: also isotropic "
                           "remeshing of a droplet whose smallest angle falls below 12 degrees)")
    merge: bool = spec(True, doc="physical models: droplets that touch become one (the paper's repel)")
    merge_gap: float = spec(0.5, range=(0.0, 10.0), doc="merge when surfaces come this close, in mean edge lengths")


@dataclass
class CoreFluid:
    surface_tension: float = spec(0.072, range=(1e-9, 1e3), doc="γ in N/m (water 0.072)")
    density: float = spec(1000.0, range=(1e-6, 1e6), doc="ρ in kg/m³ (water 1000)")
    viscosity: float = spec(0.0, range=(0.0, 1.0), doc="kinematic ν in m²/s (0: inviscid; water 1e-6)")


@dataclass
class CoreRun:
    steps: int | None = spec(100, range=(0, 10**8), auto="converge",
                             doc='steps, or "converge" (statics: until the tolerance, at most max_steps)')
    max_steps: int = spec(5000, range=(1, 10**8), doc='the cap of steps = "converge"')
    tolerance: float = spec(1e-8, range=(1e-15, 1.0), doc="statics: relative area change (or normal speed) to stop at")
    duration: float | None = spec(None, range=(1e-9, 1e6), auto="none", doc="liquid: simulated seconds (sets the steps)")
    seed: int = spec(0, range=(0, 2**32 - 1))
    dtype: str = spec("f32", choices=("f32", "f64"))
    arch: str = spec("cpu", choices=("cpu", "gpu"))
    threads: int = spec(0, range=(0, 1024), doc="CPU threads (0: all)")
    start: str = spec("", doc="start from this state file (tifluid view saves one), relative to the preset")
    checkpoint_every: int = spec(0, range=(0, 10**8), doc="save the state every k steps for --resume (0: never)")


# The order presets are written in (run.json, a preset the viewer saves): the built-in keys where
# they have always been; any other key (a plugin's) follows them, in registration order.
ORDER = {
    "forces": ("model", "mode", "sigma", "mu", "kg", "ke", "maxdisp", "upkeep", "merge", "merge_gap", "split",
               "split_radius", "smoothing", "follow", "neck_edges", "per_edge", "per_edge_project", "repulsion",
               "theta"),
    "run": ("steps", "max_steps", "tolerance", "dt", "cfl", "duration", "seed", "dtype", "arch", "box", "threads",
            "start", "checkpoint_every"),
}


def assembled(name: str, core, doc: str):
    """The dataclass of a section: `core`'s keys and every registered model's keys of it, in ORDER."""
    shared = [(f.name, f.type, dataclasses.field(default=f.default, default_factory=f.default_factory,
                                                 metadata=f.metadata)) for f in dataclasses.fields(core)]
    own = {key for key, _, _ in shared}
    keys = shared + [key for key in registry.preset_keys(name.lower()) if key[0] not in own]
    order = ORDER.get(name.lower(), ())
    keys.sort(key=lambda key: order.index(key[0]) if key[0] in order else len(order))
    cls = dataclasses.make_dataclass(name, keys, namespace={"__doc__": doc})
    cls.__module__ = __name__
    return cls


Forces = assembled("Forces", CoreForces, "[forces]: how the model moves the surface")
Fluid = assembled("Fluid", CoreFluid, "Physical models, SI units.")
Run = assembled("Run", CoreRun, "[run]: how long, how precise, on what")


@dataclass
class Render:
    width: int = spec(300, range=(8, 8192))
    height: int = spec(300, range=(8, 8192))
    shading: str = spec("phong", choices=("flat", "gouraud", "phong", "glass"))
    wireframe: bool = spec(False)
    ssaa: int = spec(1, choices=(1, 2, 4))
    background: list = spec([0.06, 0.07, 0.10], range=(0.0, 1.0))
    colour: list = spec([0.25, 0.55, 0.95], range=(0.0, 1.0))
    azimuth: float | None = spec(None, range=(-3600.0, 3600.0), auto=True,
                                 doc="camera azimuth in degrees (auto: side-on to the drops' line and motion)")
    elevation: float | None = spec(None, range=(-90.0, 90.0), auto=True,
                                   doc="camera elevation in degrees (auto: chosen with the azimuth)")
    fov: float = spec(30.0, range=(1.0, 170.0))
    distance: float | None = spec(None, range=(1e-6, 1e9), auto=True, doc="camera distance (auto: frame the droplet)")
    # glass shading only: a ray-traced clear drop in front of a backdrop
    ior: float = spec(1.33, range=(1.0, 3.0), doc="index of refraction (water 1.33)")
    tint: list = spec([1.0, 1.0, 1.0], range=(0.0, 1.0), doc="colour left after one radius of fluid (Beer-Lambert)")
    bounces: int = spec(6, range=(1, 64), doc="most reflection/refraction events per ray")
    backdrop: str = spec("checker", choices=("checker", "sky", "image"), doc="what the drop refracts")
    environment: str = spec("", doc="backdrop image file for backdrop = 'image', relative to the preset")


@dataclass
class Output:
    frames: bool = spec(True, doc="write frames/frame_NNNNN.png")
    frame_every: int = spec(1, range=(1, 10**8))
    video: bool = spec(True, doc="write video.mp4 (needs frames rendered)")
    gif: bool = spec(False)
    fps: int = spec(25, range=(1, 240))
    speed: float = spec(1.0, range=(1e-6, 1e6), doc="liquid: video playback speed against simulated time")
    metrics_every: int = spec(0, range=(0, 10**8),
                              doc="metrics every k steps (0: at every frame step, and always the last)")


SECTIONS = {"mesh": Mesh, "forces": Forces, "fluid": Fluid, "run": Run, "render": Render, "output": Output}


def mesh_keys(kind: str) -> tuple:
    """The [mesh] (and [[droplets]]) keys a mesh kind uses."""
    return ("kind", "radius", "perturb", "mode", "amplitude", *MESH_KINDS.get(kind, ()))


def table(section) -> dict:
    """A section's dataclass as data: a key left to its word ("auto", "converge") written as the word."""
    words = {f.name: f.metadata["auto"] for f in dataclasses.fields(section)}
    return {k: (words[k] if v is None else v) for k, v in dataclasses.asdict(section).items()}
