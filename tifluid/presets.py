"""Presets: TOML files read as data (never evaluated) and validated into dataclasses.

Every mistake becomes one BadInput line naming the file, the [section] key and what was
expected, e.g. ``presets/x.toml: [forces] sigma: expected a number in (0, 1], got 'big'``.
"""
from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from . import fileio
from .errors import BadInput



def _preset_dir() -> Path:
    """The checkout's presets/ when tifluid runs from its source tree (next to its pyproject.toml),
    else the installed package data `tifluid.presets_data` (the same files). Never a folder that
    merely happens to be called presets/ beside an installed tifluid (site-packages/presets)."""
    root = Path(__file__).resolve().parent.parent
    if (root / "presets").is_dir() and 'name = "tifluid"' in _text(root / "pyproject.toml"):
        return root / "presets"
    try:
        from importlib.resources import files

        return Path(str(files("tifluid") / "presets_data"))  # a plain folder in an installed tifluid
    except (ImportError, TypeError):  # pragma: no cover
        return root / "presets"


def _text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return ""


PRESET_DIR = _preset_dir()
MESH_KINDS = {  # kind -> the [mesh] keys it uses, beside kind, radius and perturb
    "octasphere": ("level",), "icosphere": ("subdivisions",), "uv_sphere": ("rings", "segments"),
    "box": ("subdivisions",), "ellipsoid": ("axes", "subdivisions"), "blob": ("subdivisions",), "file": ("path",),
    "capsule": ("length", "around", "wavenumber"),
}
# Limits checked before anything is read or parsed: a preset is a few kB of TOML, never a
# device, a FIFO or a gigabyte; nothing in it is nested more than a few levels.
MAX_PRESET_BYTES = 1 << 20
MAX_MESH_BYTES = 1 << 30     # a binary STL of 20 M triangles
MAX_IMAGE_BYTES = 1 << 28    # an environment image
MAX_DEPTH = 16               # tables and arrays inside one another
FOLDER_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}")


def spec(default, *, range=None, choices=None, auto=False, doc=""):
    """A preset key: its default, allowed range (lo, hi) or choices, and whether a word stands for
    None: `auto=True` allows "auto", `auto="converge"` allows that word."""
    factory = (lambda: list(default)) if isinstance(default, list) else None
    meta = dict(range=range, choices=choices, auto="auto" if auto is True else auto, doc=doc)
    return field(default_factory=factory, metadata=meta) if factory else field(default=default, metadata=meta)


@dataclass
class Mesh:
    kind: str = spec("octasphere", choices=tuple(MESH_KINDS), doc="which surface to start from")
    level: int = spec(3, range=(0, 12), doc="octasphere subdivisions (3 = the paper's 258 vertices)")
    subdivisions: int = spec(3, range=(0, 12), doc="icosphere / box / ellipsoid subdivisions")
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


MODELS = ("paper", "surface-tension", "liquid")


@dataclass
class Droplet(Mesh):
    """One `[[droplets]]` entry: the [mesh] keys (defaults from [mesh]) plus where it starts."""
    center: list = spec([0.0, 0.0, 0.0], range=(-1e9, 1e9), doc="where its centroid starts")
    velocity: list = spec([0.0, 0.0, 0.0], range=(-1e9, 1e9), doc="initial velocity (models with inertia)")
    spin: list = spec([0.0, 0.0, 0.0], range=(-1e9, 1e9),
                      doc="angular velocity in rad/s: refused, since potential flow carries no vorticity")


@dataclass
class Forces:
    model: str = spec("paper", choices=MODELS,
                      doc="paper: Somlo's relaxation; surface-tension: least area at fixed volume; liquid: potential flow")
    mode: str = spec("normalised", choices=("normalised", "raw"),
                     doc="normalised: sigma/mu keep the radius; raw: the paper's kg, ke, maxdisp")
    sigma: float | None = spec(None, range=(1e-6, 1.0), auto=True, doc="spring stiffness per step (auto: min(0.05, 0.5/max degree))")
    mu: float = spec(0.2, range=(1e-6, 10.0), doc="step cap as a fraction of the edge length")
    kg: float = spec(1.0, range=(1e-12, 1e12), doc="raw: repulsion constant")
    ke: float = spec(1.0, range=(1e-12, 1e12), doc="raw: spring constant")
    maxdisp: float = spec(0.05, range=(1e-12, 1e12), doc="raw: largest move per step")
    upkeep: str = spec("remesh", choices=("off", "smooth", "remesh"),
                       doc="physical models: mesh upkeep (tangential smoothing; remesh: also isotropic "
                           "remeshing of a droplet whose smallest angle falls below 12 degrees)")
    merge: bool = spec(True, doc="physical models: droplets that touch become one (the paper's repel)")
    merge_gap: float = spec(0.5, range=(0.0, 10.0), doc="merge when surfaces come this close, in mean edge lengths")
    split: bool = spec(True, doc="liquid: a neck thinner than split_radius is cut and both sides capped")
    split_radius: float = spec(0.5, range=(0.0, 10.0), doc="that neck radius, in mean edge lengths")
    smoothing: float = spec(0.0, range=(0.0, 0.5), doc="liquid: tangential smoothing of the vertices each step, as a "
                                                       "fraction of the umbrella step (φ moves with them; 0: off)")
    neck_edges: int = spec(0, range=(0, 64), doc="liquid: remesh a thinning neck finer, to keep this many edges around "
                                                 "it (down to a quarter of the start's edge; 0: off); the time step follows")
    per_edge: bool = spec(False, doc="per-edge stiffness so the start (or its sphere) is force-free")
    per_edge_project: bool = spec(True, doc="per-edge targets from the sphere of the mesh's own volume")
    repulsion: str = spec("auto", choices=("direct", "barnes-hut", "auto"),
                          doc="auto: direct below 6000 vertices, Barnes-Hut from there")
    theta: float = spec(0.5, range=(0.0, 0.95), doc="Barnes-Hut opening angle (0: exact)")


@dataclass
class Fluid:
    """Physical models, SI units."""
    surface_tension: float = spec(0.072, range=(1e-9, 1e3), doc="γ in N/m (water 0.072)")
    density: float = spec(1000.0, range=(1e-6, 1e6), doc="ρ in kg/m³ (water 1000)")
    viscosity: float = spec(0.0, range=(0.0, 1.0), doc="kinematic ν in m²/s (0: inviscid; water 1e-6)")
    squeeze_mode: int = spec(0, range=(0, 8), doc="liquid: start with an l-mode velocity potential (0: none)")
    squeeze_speed: float = spec(0.0, range=(-1e3, 1e3), doc="liquid: its peak surface speed in m/s")
    filter: float = spec(0.0, range=(0.0, 0.99), doc="liquid: mild smoothing of φ against spurious modes (0: off)")


@dataclass
class Run:
    steps: int | None = spec(100, range=(0, 10**8), auto="converge",
                             doc='steps, or "converge" (statics: until the tolerance, at most max_steps)')
    max_steps: int = spec(5000, range=(1, 10**8), doc='the cap of steps = "converge"')
    tolerance: float = spec(1e-8, range=(1e-15, 1.0), doc="statics: relative area change (or normal speed) to stop at")
    dt: float | None = spec(None, range=(1e-12, 1e3), auto=True, doc="liquid: time step in s (auto: cfl x capillary limit)")
    cfl: float = spec(0.5, range=(0.01, 1.0), doc="liquid: fraction of the capillary time-step limit")
    duration: float | None = spec(None, range=(1e-9, 1e6), auto="none", doc="liquid: simulated seconds (sets the steps)")
    seed: int = spec(0, range=(0, 2**32 - 1))
    dtype: str = spec("f32", choices=("f32", "f64"))
    arch: str = spec("cpu", choices=("cpu", "gpu"))
    box: list = spec([8.0, 8.0, 8.0], range=(1e-9, 1e12), doc="W, H, D of the clamping box, centred")
    threads: int = spec(0, range=(0, 1024), doc="CPU threads (0: all)")
    start: str = spec("", doc="start from this state file (tifluid view saves one), relative to the preset")
    checkpoint_every: int = spec(0, range=(0, 10**8), doc="save the state every k steps for --resume (0: never)")


@dataclass
class Render:
    width: int = spec(300, range=(8, 8192))
    height: int = spec(300, range=(8, 8192))
    shading: str = spec("phong", choices=("flat", "gouraud", "phong", "glass"))
    wireframe: bool = spec(False)
    ssaa: int = spec(1, choices=(1, 2, 4))
    background: list = spec([0.06, 0.07, 0.10], range=(0.0, 1.0))
    colour: list = spec([0.25, 0.55, 0.95], range=(0.0, 1.0))
    azimuth: float = spec(30.0, range=(-3600.0, 3600.0))
    elevation: float = spec(20.0, range=(-90.0, 90.0))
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


@dataclass
class Preset:
    name: str = "preset"
    description: str = ""
    mesh: Mesh = field(default_factory=Mesh)
    forces: Forces = field(default_factory=Forces)
    fluid: Fluid = field(default_factory=Fluid)
    run: Run = field(default_factory=Run)
    render: Render = field(default_factory=Render)
    output: Output = field(default_factory=Output)
    droplets: list | None = None  # [[droplets]] as given (Droplet objects), or None: one droplet from [mesh]
    source: str = "<defaults>"  # where it was read from, for messages
    base_dir: str = "."  # mesh paths are relative to this

    def to_dict(self) -> dict:
        """The resolved preset as TOML-able data (what run.json records and `s` in the viewer saves)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for section in SECTIONS:
            values = dataclasses.asdict(getattr(self, section))
            words = {f.name: f.metadata["auto"] for f in dataclasses.fields(SECTIONS[section])}
            out[section] = {k: (words[k] if v is None else v) for k, v in values.items()}
        for section, key in (("mesh", "path"), ("render", "environment"), ("run", "start")):  # files relative to the preset
            if out[section][key]:
                out[section][key] = str(Path(self.base_dir, out[section][key]).resolve())
        if self.droplets is not None:
            out["droplets"] = [dataclasses.asdict(d) | ({"path": str(Path(self.base_dir, d.path).resolve())}
                                                       if d.path else {}) for d in self.droplets]
        return out

    def droplet_specs(self) -> list:
        """Every droplet of the scene: the [[droplets]] entries, or one at the origin from [mesh]."""
        if self.droplets is not None:
            return self.droplets
        return [Droplet(**dataclasses.asdict(self.mesh))]

    def mesh_path(self) -> Path:
        return Path(self.base_dir, self.mesh.path)


def _describe(meta) -> str:
    if meta["choices"]:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    return ""


def shown(value, limit: int = 80) -> str:
    """repr(value) cut to `limit` characters, for one-line messages."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _check(where: str, key: str, kind, meta, value):
    """The value converted to the key's type, or BadInput naming where, key and what was expected."""
    def bad(expected):
        raise BadInput(f"{where} {key}: expected {expected}, got {shown(value)}")

    if meta["auto"] and value == meta["auto"]:
        return None
    lo_hi = meta["range"]
    rng = f" in [{lo_hi[0]:g}, {lo_hi[1]:g}]" if lo_hi else ""
    auto = f' or "{meta["auto"]}"' if meta["auto"] else ""
    base = kind.replace(" | None", "")
    if base == "bool":
        if not isinstance(value, bool):
            bad("true or false")
    elif base == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            bad(f"an integer{rng}" + (f" ({_describe(meta)})" if meta["choices"] else "") + auto)
        if lo_hi and not lo_hi[0] <= value <= lo_hi[1]:
            bad(f"an integer{rng}")
    elif base == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            bad(f"a finite number{rng}{auto}")
        if lo_hi and not lo_hi[0] <= value <= lo_hi[1]:
            bad(f"a number{rng}{auto}")
        value = float(value)
    elif base == "str":
        if not isinstance(value, str):
            bad(_describe(meta) or "a string")
    elif base == "list":
        if (not isinstance(value, list) or len(value) != 3
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in value)):
            bad(f"a list of 3 finite numbers{rng}")
        if lo_hi and not all(lo_hi[0] <= x <= lo_hi[1] for x in value):
            bad(f"3 numbers{rng}")
        value = [float(x) for x in value]
    if meta["choices"] and value not in meta["choices"]:
        bad(_describe(meta))
    return value


def _unknown(where: str, key: str, known) -> BadInput:
    close = difflib.get_close_matches(key, list(known), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else f"; expected one of {', '.join(known)}"
    return BadInput(f"{where}: unknown key {key!r}{hint}")


def _section(cls, data: dict, where: str):
    known = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in data.items():
        if key not in known:
            raise _unknown(where, key, known)
        f = known[key]
        values[key] = _check(where, key, str(f.type), f.metadata, value)
    return cls(**values)


def from_dict(data: dict, source: str = "<preset>", base_dir: str | Path = ".") -> Preset:
    if "report" in data:
        raise BadInput(f"{source}: is a report preset; run it with `tifluid report {source}`")
    top = {"name", "description", "droplets", *SECTIONS}
    for key, value in data.items():
        if key not in top:
            raise _unknown(source, key, sorted(top))
        if key in SECTIONS and not isinstance(value, dict):
            raise BadInput(f"{source}: [{key}] must be a table of keys, got {shown(value)}")
        if key in ("name", "description") and not isinstance(value, str):
            raise BadInput(f"{source}: {key}: expected a string, got {shown(value)}")
    # The name becomes a folder (out/<name>, a report's member folders): it must not climb out.
    name = data["name"] if "name" in data else default_name(source)
    if not FOLDER_NAME.fullmatch(name):
        raise BadInput(f"{source}: name: expected letters, digits, '_', '-' or '.' (a folder name), "
                       f"got {shown(name)}")
    sections = {name: _section(cls, data.get(name, {}), f"{source}: [{name}]") for name, cls in SECTIONS.items()}
    preset = Preset(name=name, description=data.get("description", ""),
                    source=source, base_dir=str(base_dir), **sections)
    _check_mesh(preset, data.get("mesh", {}))
    if "droplets" in data:
        preset.droplets = _droplets(preset, data["mesh"] if isinstance(data.get("mesh"), dict) else {},
                                    data["droplets"])
    _check_render(preset)
    _check_start(preset)
    return preset


MAX_DROPLETS = 64


def _droplets(preset: Preset, mesh: dict, entries) -> list:
    """[[droplets]]: each entry is [mesh] (its defaults) overridden by the entry's own keys."""
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise BadInput(f"{preset.source}: droplets: expected one or more [[droplets]] tables, got {entries!r}")
    if len(entries) > MAX_DROPLETS:
        raise BadInput(f"{preset.source}: droplets: expected at most {MAX_DROPLETS} droplets, got {len(entries)}")
    out = []
    for k, entry in enumerate(entries):
        where = f"{preset.source}: [[droplets]] {k}"
        kind = entry.get("kind", mesh.get("kind", Mesh.kind))
        inherited = {key: v for key, v in mesh.items()
                     if key in ("kind", "radius", "perturb", "mode", "amplitude", *MESH_KINDS.get(kind, ()))}
        d = _section(Droplet, inherited | entry, where)
        _check_mesh_keys(where, d, [key for key in entry if key not in ("center", "velocity", "spin")], preset.base_dir)
        out.append(d)
    return out


def default_name(source: str) -> str:
    """The name of a preset without a `name` key: its file's stem made a folder name.

    Characters a folder name may not have become '-', leading dots and dashes go (so `...toml`,
    stem `..`, never names the parent folder), and what is left empty becomes "preset".
    """
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", Path(str(source)).stem).lstrip(".-")[:64]
    return stem if FOLDER_NAME.fullmatch(stem) else "preset"


MAX_SAMPLES = 1 << 26  # width·height·ssaa²: 64 M samples is about 1.5 GB of frame buffers


def _check_start(preset: Preset) -> None:
    if preset.run.start:
        path = Path(preset.base_dir, preset.run.start)
        if not path.exists():
            raise BadInput(f"{preset.source}: [run] start: expected a state file saved by tifluid view, not found: {path}")
        _regular(path, 1 << 31, "a state file", f"{preset.source}: [run] start")


def _check_render(preset: Preset) -> None:
    r = preset.render
    if r.width * r.height * r.ssaa**2 > MAX_SAMPLES:
        raise BadInput(f"{preset.source}: [render] width, height, ssaa: expected at most {MAX_SAMPLES} samples "
                       f"(width·height·ssaa²), got {r.width}x{r.height} at ssaa {r.ssaa}")
    if r.backdrop == "image":
        path = Path(preset.base_dir, r.environment)
        where = f"{preset.source}: [render] environment"
        if not r.environment or not path.exists():
            raise BadInput(f"{where}: expected an image file for backdrop 'image', not found: {path}")
        _regular(path, MAX_IMAGE_BYTES, "an image file", where)


def _check_mesh(preset: Preset, given: dict) -> None:
    _check_mesh_keys(f"{preset.source}: [mesh]", preset.mesh, given, preset.base_dir)


def _check_mesh_keys(where: str, mesh: Mesh, given, base_dir) -> None:
    kind = mesh.kind
    for key in given:
        if key not in ("kind", "radius", "perturb", "mode", "amplitude", *MESH_KINDS[kind]):
            raise BadInput(f"{where} {key}: does not apply to kind {kind!r} (its keys: {', '.join(MESH_KINDS[kind])})")
    if kind == "file":
        if not mesh.path:
            raise BadInput(f"{where} path: expected a mesh file for kind 'file'")
        path = Path(base_dir, mesh.path)
        if path.is_dir():
            raise BadInput(f"{where} path: is a folder, expected a mesh file: {path}")
        if not path.exists():
            raise BadInput(f"{where} path: mesh file not found: {path}")
        _regular(path, MAX_MESH_BYTES, "a mesh file", f"{where} path")


def _regular(path: Path, max_bytes: int, what: str, where: str) -> None:
    try:
        fileio.check_regular_file(path, max_bytes, what)
    except BadInput as exc:
        raise BadInput(f"{where}: {exc}") from None
    except OSError as exc:
        raise BadInput(f"{where}: cannot read {path} ({exc.strerror or exc})") from None


def parse_overrides(items) -> dict:
    """`section.key=value` strings into nested data; a value is read as TOML, else kept as a string."""
    out: dict = {}
    for item in items or ():
        name, eq, text = item.partition("=")
        section, dot, key = name.strip().partition(".")
        if not eq or not dot or not section or not key:
            raise BadInput(f"--set {item!r}: expected section.key=value, e.g. run.steps=50")
        try:
            value = _loads(f"v = {text}", f"--set {name.strip()}")["v"]
        except ValueError:  # not TOML (or an integer of thousands of digits): the text itself
            value = text
        out.setdefault(section, {})[key] = value
    return out


def merge(data: dict, overrides: dict) -> dict:
    merged = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for section, values in overrides.items():
        if section in ("name", "description"):
            raise BadInput(f"--set {section}: only section.key is accepted")
        if isinstance(merged.get(section), list):  # an array of tables: --set droplets.1.center=[3,0,0]
            merged[section] = _merge_list(section, merged[section], values)
            continue
        if not isinstance(merged.setdefault(section, {}), dict):
            raise BadInput(f"--set {section}.*: {section} is not a section")
        merged[section].update(values)
    return merged


def _merge_list(section: str, entries: list, values: dict) -> list:
    entries = [dict(e) if isinstance(e, dict) else e for e in entries]
    for name, value in values.items():
        index, dot, key = name.partition(".")
        if not dot or not index.isdigit() or not key:
            raise BadInput(f"--set {section}.{name}: expected {section}.N.key=value, e.g. {section}.0.center=[1,0,0]")
        if int(index) >= len(entries) or not isinstance(entries[int(index)], dict):
            raise BadInput(f"--set {section}.{name}: expected an index below {len(entries)}, got {index}")
        entries[int(index)][key] = value
    return entries


def _loads(text: str, source: str) -> dict:
    """tomllib.loads, with BadInput for data nested deeper than MAX_DEPTH (tomllib itself
    recurses once per level: a few hundred `[` exhaust Python's stack)."""
    try:
        data = tomllib.loads(text)
    except RecursionError:
        data = None
    if data is None or _depth(data) > MAX_DEPTH:
        raise BadInput(f"{source}: nested too deep; expected tables and arrays at most {MAX_DEPTH} levels deep")
    return data


def _depth(data) -> int:
    """How many tables and arrays deep `data` goes, counted without recursion."""
    deepest, todo = 0, [(data, 1)]
    while todo:
        value, level = todo.pop()
        if isinstance(value, (dict, list)):
            deepest = max(deepest, level)
            if level <= MAX_DEPTH:  # deeper is refused anyway
                todo += [(v, level + 1) for v in (value.values() if isinstance(value, dict) else value)]
    return deepest


def preset_data(text: str, source: str = "<text>") -> dict:
    """TOML text as data; BadInput if it is not TOML or nested too deep."""
    try:
        return _loads(text, source)
    except tomllib.TOMLDecodeError as exc:
        raise BadInput(f"{source}: not valid TOML ({exc})") from None
    except ValueError:  # int() refuses thousands of digits
        raise BadInput(f"{source}: not valid TOML (an integer of more than 4300 digits)") from None


def read_toml(path: str | Path) -> dict:
    """A preset file's data: a regular file of at most MAX_PRESET_BYTES, UTF-8 TOML."""
    path = Path(path)
    try:
        text = fileio.read_regular_file(path, MAX_PRESET_BYTES, "a preset .toml file").decode("utf-8")
    except FileNotFoundError:
        raise BadInput(f"{path}: preset not found (try `tifluid presets`)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"{path}: cannot read the preset ({exc})") from None
    return preset_data(text, str(path))


def resolve_path(name: str | Path) -> Path:
    """A preset path as given, or the name of a shipped preset (`paper`, `paper.toml`)."""
    path = Path(name)
    if not path.exists():
        candidate = PRESET_DIR / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
        if candidate.is_file():
            return candidate
        close = difflib.get_close_matches(path.stem, [p.stem for p in shipped()], n=1)
        if len(path.parts) == 1 and close:  # a bare name, perhaps a shipped preset misspelt
            raise BadInput(f"{name}: preset not found; did you mean {close[0]!r}? (`tifluid presets` lists them)")
    return path


def load(path: str | Path, overrides=()) -> Preset:
    """Read, override (`--set section.key=value` strings) and validate a preset."""
    path = resolve_path(path)
    data = merge(read_toml(path), parse_overrides(overrides))
    return from_dict(data, source=str(path), base_dir=path.parent)


def shipped() -> list[Path]:
    return sorted(p for p in PRESET_DIR.glob("*.toml"))


def dumps(preset: Preset) -> str:
    """The preset as TOML text that `load` reads back to an equal preset."""
    data = preset.to_dict()
    lines = [f"name = {_toml(data['name'])}", f"description = {_toml(data['description'])}"]
    used = ("kind", "radius", "perturb", "mode", "amplitude", *MESH_KINDS[preset.mesh.kind])
    data["mesh"] = {k: v for k, v in data["mesh"].items() if k in used}
    for section in SECTIONS:
        lines += ["", f"[{section}]"] + [f"{k} = {_toml(v)}" for k, v in data[section].items()]
    for d in preset.droplets or ():
        used = ("kind", "radius", "perturb", "mode", "amplitude", "center", "velocity", "spin", *MESH_KINDS[d.kind])
        lines += ["", "[[droplets]]"] + [f"{k} = {_toml(v)}" for k, v in dataclasses.asdict(d).items() if k in used]
    return "\n".join(lines) + "\n"


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return json.dumps(str(value), ensure_ascii=False)  # a JSON string is a TOML basic string
