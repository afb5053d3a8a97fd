"""The one place that turns a preset into objects: meshes -> Scene and State -> integrator.

Adding a mesh kind touches GENERATORS (and presets.MESH_KINDS); a model is a plugin
(tifluid.models.registry) whose factory `integrator` calls. Nothing here writes files.
"""
from __future__ import annotations

import os

import numpy as np

from tifluid.geometry import meshes
from tifluid.geometry import metrics
from tifluid.io import mesh_files
from tifluid.sim import checkpoint
from tifluid.models import registry
from tifluid.core.errors import BadInput
from tifluid.config.presets import Preset
from tifluid.core.scene import BoxClamp, Droplet, Scene, Wall
from tifluid.core.state import State
from tifluid.core.topology import Topology

GENERATORS = {
    "octasphere": lambda m: meshes.octasphere(m.level),
    "icosphere": lambda m: meshes.icosphere(m.subdivisions),
    "uv_sphere": lambda m: meshes.uv_sphere(m.rings, m.segments),
    "box": lambda m: meshes.box(m.subdivisions),
    "ellipsoid": lambda m: meshes.ellipsoid(*m.axes, subdivisions=m.subdivisions),
    "blob": lambda m: meshes.blob(m.subdivisions),
    "capsule": lambda m: meshes.capsule(m.radius, m.length * m.radius, m.around, m.wavenumber / m.radius, m.amplitude),
}
SIZED = ("capsule",)  # kinds built at their own size: `radius` is theirs, not an equal-volume sphere's
BYTES_PER_VERTEX = 600  # fields, CSR, numpy copies and metrics temporaries, measured generously
MIN_SPHERICITY = 1e-3  # a start flatter than this (a disc about 2e-5 as thick as it is wide) is degenerate
VOLUME_SLACK = 2.0  # a start's droplet volume (its target) within this factor of its mesh's


def droplet_mesh(preset: Preset, spec, index: int = 0):
    """One droplet's start: generated or loaded, centred, scaled to `radius`, perturbed by the
    run's seed (+ its index), moved to its `center`. Open meshes rest on the preset's walls."""
    if spec.kind in ("cap", "bridge"):
        return _wall_mesh(preset, spec)
    if spec.kind == "file":
        path = os.path.join(preset.base_dir, spec.path)
        vertices, faces = mesh_files.load(path)
        _check_memory(len(vertices), path)
    else:
        _check_memory(_vertex_count(spec), f"{preset.source}: [mesh]")  # before the generator allocates
        vertices, faces = GENERATORS[spec.kind](spec)
    if spec.kind not in SIZED:
        vertices, faces = meshes.normalised(vertices, faces, spec.radius)
    own_mode = registry.get(preset.forces.model).capabilities.own_mode  # the liquid adds it after relaxing
    if spec.mode and spec.amplitude and not own_mode:
        vertices = meshes.legendre_mode(vertices, spec.mode, spec.amplitude)
    if spec.perturb:
        noise = np.random.default_rng(preset.run.seed + index).normal(size=vertices.shape)
        vertices = vertices + noise * (spec.perturb * meshes.edge_lengths(vertices, faces).mean())
    center = getattr(spec, "center", (0.0, 0.0, 0.0))
    return (vertices + center if any(center) else vertices), faces


def _wall_mesh(preset: Preset, spec):
    """A cap (volume of the hemisphere of `radius`) on wall 0, at its point + `center`; or a bridge,
    a barrel of the sphere of `radius`'s volume from wall 0 to wall 1 (parallel, facing)."""
    walls = preset.walls
    if spec.kind == "cap":
        if not walls:
            raise BadInput(f"{preset.source}: [mesh] kind = \"cap\": expected a [[walls]] table to rest on")
        w = walls[0]
        v, f = meshes.spherical_cap(w.contact_angle if spec.angle is None else spec.angle,
                                    2 * np.pi / 3 * spec.radius**3, n_vertices=spec.vertices,
                                    line_vertices=spec.line_vertices or None)
        v = v * [(1 + spec.stretch) ** -0.5, (1 + spec.stretch) ** -0.5, 1 + spec.stretch]  # something to settle
        return meshes.on_plane(v, np.add(w.point, spec.center), w.normal), f
    if len(walls) < 2 or np.dot(walls[0].normal, walls[1].normal) > -0.999:
        raise BadInput(f"{preset.source}: [mesh] kind = \"bridge\": expected [[walls]] 0 and 1 parallel and "
                       "facing each other")
    height = float(np.dot(np.subtract(walls[1].point, walls[0].point), walls[0].normal))
    if height <= 0:
        raise BadInput(f"{preset.source}: [mesh] kind = \"bridge\": wall 1 must lie on wall 0's liquid side")
    v, f = meshes.tube(1.0, height, rings=spec.rings, segments=spec.segments)
    v[:, :2] *= (1 + 0.25 * (1 - (2 * v[:, 2:] / height - 1) ** 2))  # a barrel: something to settle from
    v[:, :2] *= np.sqrt(4 / 3 * np.pi * spec.radius**3 / closed_volume(v, f))  # the sphere's volume
    return meshes.on_plane(v, np.add(walls[0].point, spec.center), walls[0].normal), f


def settled_caps(preset: Preset) -> list:
    """For each cap droplet, points of the exact cap it settles to on wall 0 (zero gravity: a
    spherical cap at the wall's angle, of the start's volume): its rim circle and apex."""
    out = []
    for spec in preset.droplet_specs():
        if spec.kind != "cap" or not preset.walls:
            continue
        w, volume = preset.walls[0], 2 * np.pi / 3 * spec.radius**3
        R, theta = meshes.cap_radius(w.contact_angle, volume), np.radians(w.contact_angle)
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        rim = np.stack([R * np.sin(theta) * np.cos(a), R * np.sin(theta) * np.sin(a), 0 * a], axis=1)
        points = np.vstack([rim, [[0.0, 0.0, R * (1 - np.cos(theta))]]])
        out.append(meshes.on_plane(points, np.add(w.point, spec.center), w.normal))
    return out


def build_mesh(preset: Preset):
    """The first droplet's start (the whole scene for a one-droplet preset)."""
    return droplet_mesh(preset, preset.droplet_specs()[0])


def _vertex_count(m) -> int:
    """Vertices a generator will make, known before it allocates anything."""
    if m.kind == "octasphere":
        return 4 * 4**m.level + 2
    if m.kind in ("icosphere", "ellipsoid", "blob"):
        return 10 * 4**m.subdivisions + 2
    if m.kind == "capsule":
        spacing = 2 * np.pi / m.around * np.sqrt(3) / 2
        return int(m.around * (m.length / spacing + np.pi / spacing)) + 2
    if m.kind == "box":
        return 12 * 4**m.subdivisions // 2 + 2
    return m.rings * m.segments + 2


def _check_memory(n: int, where: str) -> None:
    try:
        available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return
    if n * BYTES_PER_VERTEX > available:
        raise BadInput(f"{where}: a mesh of {n} vertices needs about {n * BYTES_PER_VERTEX / 2**30:.1f} GiB; "
                       f"{available / 2**30:.1f} GiB are free")


def scene(preset: Preset):
    """(Scene, State) at step 0: every droplet in one Topology, the colliders, the positions;
    checked as every start is (`check_start`)."""
    scene_, state = _saved_scene(preset) if preset.run.start else _built_scene(preset)
    check_start(preset, scene_, state.x)
    return scene_, state


def _built_scene(preset: Preset):
    specs = preset.droplet_specs()
    parts = [droplet_mesh(preset, spec, k) for k, spec in enumerate(specs)]
    topology = Topology.join([(f, len(v)) for v, f in parts])
    # open drops (on walls): the volume they enclose with their wetted bases
    droplets = tuple(Droplet(k, closed_volume(v, f), tuple(spec.velocity))
                     for k, ((v, f), spec) in enumerate(zip(parts, specs)))
    x = np.concatenate([v for v, _ in parts])
    return Scene(topology, droplets, _colliders(preset)), State(x)


def _colliders(preset: Preset) -> tuple:
    """The preset's walls, or the paper's box (each model has one or the other, or neither)."""
    if registry.get(preset.forces.model).capabilities.box:
        return (BoxClamp(tuple(b / 2 for b in preset.run.box)),)
    return tuple(Wall(tuple(w.point), tuple(w.normal), w.contact_angle, w.contact_line,
                      w.line_friction) for w in preset.walls)


def closed_volume(v, f) -> float:
    """The volume a droplet's mesh encloses, an open one with the walls its rims rest on."""
    return float(metrics.solid_moments(*metrics.closed_by_bases(v, f))[0])


def _saved_scene(preset: Preset):
    """The scene and state a `[run] start` file holds (a poked drop saved by the viewer), at step 0,
    among the preset's colliders."""
    with np.errstate(all="ignore"):  # an untrusted file's numbers may overflow: check_start names them
        saved = checkpoint.read(os.path.join(preset.base_dir, preset.run.start))
    state = saved["state"]
    state.step, state.time, state.held = 0, 0.0, {}  # a start: the model's own numbers afresh
    return Scene(saved["topology"], saved["droplets"], _colliders(preset)), state


def check_start(preset: Preset, scene_: Scene, x) -> None:
    """The checks every start passes, generated, read from a mesh file or from a `[run] start`
    state, each failure one BadInput naming the droplet: each droplet a valid surface (meshes.
    validate), closed, or open with its rims on walls the model wets; of a size whose volume and
    moments are finite; not flat; holding its target volume (within VOLUME_SLACK); inside the
    box; on the liquid side of every wall (contact.walls_reached); and no two drops overlapping
    or touching (intersect.solids_meet)."""
    can, top = registry.get(preset.forces.model).capabilities, scene_.topology
    solids = []
    for d in range(top.n_droplets):
        v, f = top.droplet_mesh(d, x)
        solids.append(_checked_droplet(preset, scene_, d, v, f, can))
    if scene_.walls:
        _check_walls(preset, scene_, x)
    if scene_.box is not None:
        half = np.asarray(scene_.box.half)
        for d, (v, _) in enumerate(solids):
            extent = float(np.abs(v).max(axis=0).max())
            if (np.abs(v).max(axis=0) > half).any():
                raise BadInput(f"{_droplet_name(preset, d)} reaches {extent:.3g} from the centre, outside the [run] "
                               f"box {' x '.join(f'{2 * h:g}' for h in half)}; expected a droplet inside the box "
                               "(a smaller radius or a larger box)")
    _check_apart(preset, solids)


def _droplet_name(preset: Preset, d: int) -> str:
    """How a message names droplet d: the start state's, the [[droplets]] entry or the [mesh]."""
    if preset.run.start:
        return f"{os.path.join(preset.base_dir, preset.run.start)}: droplet {d}"
    return f"{preset.source}: " + ("[mesh]" if preset.droplets is None else f"[[droplets]] {d}")


def _checked_droplet(preset: Preset, scene_: Scene, d: int, v, f, can):
    """Droplet d's solid (closed by its wetted bases), checked as `check_start` says."""
    name = _droplet_name(preset, d)
    if problem := meshes.coordinates_problem(v):
        raise BadInput(f"{name}: {problem}")
    try:
        loops = Topology.of(f, len(v)).boundary_loops
    except ValueError as exc:
        raise BadInput(f"{name}: {exc}; expected a closed mesh or one rim per wall") from None
    if loops and not can.walls:
        raise BadInput(f"{name}: the mesh is open (a rim of {len(loops[0])} vertices); expected a closed mesh "
                       f"(the {preset.forces.model} model has no walls to close it)")
    for loop in loops:
        if not _on_a_wall(v[loop], scene_.walls, float(np.ptp(v, axis=0).max())):
            raise BadInput(f"{name}: the mesh is open and a rim of {len(loop)} vertices lies on no [[walls]] "
                           "plane; expected a closed mesh, or each rim on a wall")
    solid = metrics.closed_by_bases(v, f, loops)
    meshes.validate(*solid, source=name + (" closed by its bases on the walls" if loops else ""))
    volume = float(metrics.solid_moments(*solid)[0])
    area = metrics.surface_area(*solid)
    roundness = np.pi ** (1 / 3) * (6 * max(volume, 0.0)) ** (2 / 3) / area
    if volume <= 0:
        raise BadInput(f"{name}: encloses a volume of {volume:.3g}; expected outward faces around a positive volume")
    if roundness < MIN_SPHERICITY:
        raise BadInput(f"{name}: is flat or thin (sphericity {roundness:.2g}); expected a drop of sphericity at "
                       f"least {MIN_SPHERICITY:g}")
    target = scene_.droplets[d].volume
    if not 1 / VOLUME_SLACK <= volume / target <= VOLUME_SLACK:
        raise BadInput(f"{name}: its stored volume {target:.6g} is {target / volume:.3g} times its mesh's "
                       f"({volume:.6g}); expected them within a factor {VOLUME_SLACK:g}")
    return solid


def _on_a_wall(rim, walls, size: float) -> bool:
    """Whether every vertex of `rim` lies on one of the walls' planes (within ON_PLANE of `size`)."""
    from tifluid.geometry import contact  # scipy: only a scene with walls needs it

    if not walls:
        return False
    d = contact.wall_distances(rim, [w.point for w in walls], [w.normal for w in walls])
    return bool(contact.walls_holding(d, contact.ON_PLANE * size).any())


def _check_walls(preset: Preset, scene_: Scene, x) -> None:
    """No wall through a drop, none touching it but the walls its rims rest on."""
    from tifluid.geometry import contact  # scipy: only a scene with walls needs it

    walls = scene_.walls
    points, normals = np.array([w.point for w in walls]), np.array([w.normal for w in walls])
    for d, k, distance, _ in contact.droplet_walls_reached(x, scene_.topology, points, normals):
        how = f"cuts the drop (a vertex {-distance:.3g} behind the wall)" if distance < 0 else "touches the drop"
        raise BadInput(f"{_droplet_name(preset, d)}: [[walls]] {k} {how}; expected every wall in front of "
                       "the drop, apart from the walls its rims rest on")


def _check_apart(preset: Preset, solids) -> None:
    """No two drops overlapping or touching (their bounding boxes first, then the solids)."""
    boxes = [(v.min(axis=0), v.max(axis=0)) for v, _ in solids]
    for d in range(len(solids)):
        for e in range(d + 1, len(solids)):
            if (boxes[d][0] > boxes[e][1]).any() or (boxes[e][0] > boxes[d][1]).any():
                continue
            from tifluid.geometry import intersect  # scipy: only drops whose boxes overlap need it

            if intersect.solids_meet(solids[d], solids[e]):
                first, second = _droplet_name(preset, d), _droplet_name(preset, e).rsplit(": ", 1)[-1]
                raise BadInput(f"{first} and {second} overlap or touch at the start; expected drops apart "
                               "(move a center, or make them smaller)")


def largest_radius(preset: Preset) -> float:
    """The largest [mesh] radius whose droplets still fit the paper's box (extent scales with radius)."""
    specs, half = preset.droplet_specs(), np.asarray(preset.run.box) / 2
    worst = np.inf
    for k, spec in enumerate(specs):
        v, _ = droplet_mesh(preset, spec, k)
        c = np.asarray(spec.center)
        worst = min(worst, spec.radius * float(np.min((half - np.abs(c)) / np.maximum(np.abs(v - c).max(axis=0), 1e-12))))
    return worst


def integrator(preset: Preset, scene_: Scene, state: State):
    """(integrator, start state): the preset's model (tifluid.models.registry) over `scene_`, built by
    its factory. A model may replace the start (the liquid relaxes it to its discrete equilibrium
    before adding the shape mode)."""
    model = registry.get(preset.forces.model)
    for k, spec in enumerate(preset.droplet_specs()):
        if any(spec.spin):
            raise BadInput(f"{preset.source}: [[droplets]] {k} spin: a spinning drop cannot be represented "
                           f"(potential flow carries no vorticity, and the other models have no inertia); "
                           f"expected [0, 0, 0], got {spec.spin}")
        if any(spec.velocity) and not model.capabilities.inertia:
            moving = " or ".join(f'[forces] model = "{m.name}"' for m in registry.models() if m.capabilities.inertia)
            raise BadInput(f"{preset.source}: [[droplets]] {k} velocity: the {model.name} model has no inertia; "
                           f"expected [0, 0, 0]" + (f" (or {moving})" if moving else "") + f", got {spec.velocity}")
    return model.build(preset, scene_, state)


def step_limit(preset: Preset, integrator) -> int:
    """How many steps a run makes: `duration` / dt (a timed model), else `steps`, else (steps =
    "converge") at most max_steps, stopping when the model converges. max_steps caps them all."""
    r = preset.run
    if r.duration is not None and integrator.dt is not None:
        return min(int(np.ceil(r.duration / integrator.dt - 1e-9)), r.max_steps)
    return r.max_steps if r.steps is None else r.steps
