"""Driver: a preset built into a Scene, a State and an integrator, stepping; what `run`,
`report` and `view` share. It measures per-droplet metric rows, and between steps changes the
topology when droplets touch (merge) or a liquid neck thins (split). It writes nothing."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from tifluid.sim import build
from tifluid.geometry import meshes
from tifluid.geometry import metrics
from tifluid.geometry.faces import min_angle
from tifluid.core.errors import BadInput, Stopped, TopologyError
from tifluid.core.state import State
from tifluid.core.topology import Topology
from tifluid.models import registry


HOLD_STEPS = 20  # steps without looking for necks after a merge (its bridge widens) or a split (its caps round)
REMESH_BELOW = 12.0  # degrees: upkeep = "remesh" remeshes a droplet whose smallest angle falls below this
REFINE_EVERY = 5  # steps between looks at the sizing field (neck_edges)
LONG_EDGE = 2.2  # neck_edges: remesh when an edge is this many times its target (a fresh remesh leaves up to ~1.8)
SHORT_EDGES = 0.3  # ... or when the short edges (2nd percentile) fall to this fraction of theirs (a fresh one: ~0.45)
REMESH_GROWTH = 4  # a remesh makes at most this many times the droplet's vertices ...
REMESH_MAX = 20000  # ... and at most this many (remesh_botsch cannot be interrupted: about a second here)
FEW_LINE_VERTICES = 8  # a model that keeps its resolution (the liquid) keeps at least this many on a line
                       # (a fresh touchdown's wetted patch has about nine: its line is short, not coarse)


class Driver:
    def __init__(self, preset, scene=None, state=None):
        self.preset = preset
        self.model = registry.get(preset.forces.model)  # what it can do: self.model.capabilities
        if scene is None:
            scene, state = build.scene(preset)
        self.integrator, state = build.integrator(preset, scene, state)
        self.scene, self.state = scene, state
        self.limit = build.step_limit(preset, self.integrator)  # the run's last step (by time: an estimate)
        timed = preset.run.duration is not None and self.integrator.dt is not None
        self.duration = preset.run.duration if timed else None
        self.previous = state.x.copy()  # positions at the last recorded row (for max_displacement)
        self._parts = None
        self.events: list = []  # merges and splits: step, time, ids, volumes
        self._necks: dict = {}  # droplet -> thinnest neck radius at the last look
        self._split_from = 0
        self._parted: set = set()  # id pairs a split made, still touching along their cut
        self._edge0 = float(meshes.edge_lengths(state.x, scene.topology.faces).mean())  # neck refinement's coarsest edge
        self._last_height = None  # a drop on a wall: its mean height at the last look (does it rise?)

    @property
    def faces(self) -> np.ndarray:
        return self.scene.topology.faces

    def advance(self, n: int = 1) -> None:
        """n steps (fewer if a statics model converges first). Raises Diverged, or Stopped (a drop
        reaching a wall it does not rest on: `check_walls`)."""
        if self.integrator.multi_step:
            self.integrator.step(self.state, n)
            self.check_walls()
            return
        for _ in range(n):
            before = self.state.time
            self.integrator.step(self.state)
            self.smooth(self.state.time - before)
            self.check_walls()
            if self.topology_changes():
                break  # a new scene: the caller records it before stepping on
            if self.converged:
                break

    def topology_changes(self) -> bool:
        """Merge the first touching pair, else split the first thinning neck (physical models).
        Droplets touch when their surfaces are within the merge gap: the integrator's own
        `merge_gap` where it has one (the liquid's drops reach contact by their own motion, and
        merge at a twentieth of an edge), else [forces] merge_gap, in mean edge lengths. Touching
        droplets that cannot merge (merge = false, or a model without merging) stop the run
        (Stopped): they would pass through each other."""
        if self.touchdowns():
            return True
        f, top, x, can = self.preset.forces, self.scene.topology, self.state.x, self.model.capabilities
        several = top.n_droplets > 1
        merging = can.merging and f.merge and several
        splitting = can.splitting and f.split and self.state.step >= self._split_from
        if not (several or splitting):
            return self.remeshes()
        from tifluid.surgery import merge_split as surgery  # manifold3d and gpytoolbox: only when a topology change can happen

        gap = f.merge_gap if self.integrator.merge_gap is None else self.integrator.merge_gap
        edge, change = float(meshes.edge_lengths(x, top.faces).mean()), None
        pairs = surgery.contacts(x, top, gap * edge) if several else []
        # two drops a split just made touch along their cut: not merged again until they part
        ids = lambda p: frozenset(top.ids[k] for k in p)
        self._parted &= {ids(p) for p in pairs}
        pairs = [p for p in pairs if ids(p) not in self._parted]
        if pairs and not merging:
            why = "[forces] merge = false" if not f.merge else f"the {f.model} model cannot merge droplets"
            a, b = (top.ids[k] for k in pairs[0])
            raise Stopped(f"droplets {a} and {b} touch at t = {self.state.time:.6g} s and {why} (their surfaces "
                          f"came within {gap:g} mean edge lengths; they would pass through each other)",
                          self.state.step)
        if pairs:
            change = surgery.merge(x, top, self.scene.droplets, *pairs[0], target_edge=edge,
                                   seam=can.seam_edges)
        elif splitting:
            thin = surgery.necks(x, top, f.split_radius * edge)
            before, self._necks = self._necks, {n.droplet: n.radius for n in thin}
            # only a neck that is thinning: a fresh merge's bridge is thin too, but it widens
            pinching = [n for n in thin if n.radius < before.get(n.droplet, 0.0)
                        and 0 < n.section < 2 * f.split_radius * edge]
            for neck in pinching:  # the first that cuts two drops (not a sliver off a ripple)
                change = surgery.split(x, top, self.scene.droplets, neck, target_edge=edge)
                if change is not None:
                    break
        if change is None:
            return self.remeshes()
        x_new, topology, droplets, mapping, event = change
        self._necks = {}
        if event["kind"] == "split" and len(event["ids"]) == 2:
            self._parted.add(frozenset(event["ids"]))
        self._split_from = self.state.step + HOLD_STEPS  # a merge's bridge widens, a split's caps round off
        source, phi = x.copy(), self.state.phi  # the old surface where the new one lies, and its φ
        if event["kind"] == "merge":  # the two drops were moved together
            for d, offset in zip(sorted(pairs[0]), event.pop("offsets")):
                source[slice(*top.vertex_ranges[d])] += offset
            if phi is not None:
                pair = sorted(pairs[0])  # matched at one point along each drop's own translation: every frame alike
                phi = surgery.matched_potential(source, top, phi, *pair, edge,
                                                [self.scene.droplets[d].velocity for d in pair])
        # φ carried less the merged drop's U·x, added back at the new vertices: a seam vertex off
        # the old surface then gets the same φ in every frame (U·x is exact at any point)
        u = np.zeros(3)
        if event["kind"] == "merge" and phi is not None and can.inertia:
            u = np.asarray(droplets[min(pairs[0])].velocity, np.float64)
            phi = phi - source @ u
        self.events.append({"step": self.state.step, "time": self.state.time} | event)
        state = self._carried(x_new, mapping, source, phi)
        if state.phi is not None:
            state.phi = state.phi + x_new @ u
        self.set_scene(self.scene.with_topology(topology, droplets), state)
        if event["kind"] == "split" and can.inertia:  # the pieces share the momentum as their φ does
            self.state.held = {}  # the pieces start afresh: momenta from their φ, the energy check again
            self.integrator.load(self.state)
            self.scene = self._moving(self.scene)  # kept by a checkpoint
        return True

    def touchdowns(self) -> bool:
        """Drops meeting walls (a `touchdown` model's: the liquid's; surgery.touchdown does the cuts):
        - a closed drop within the contact gap of a wall (its merge gap, in mean edges) lands: cut
          by a plane just above its lowest point into a drop resting on the wall with a small wetted
          patch (event `touchdown`);
        - a drop on a wall whose surface comes within WETTING_EDGES of it beyond its line wets it
          there: the patch grows to where it reached (`wetting`);
        - a drop on a wall whose line has shrunk below a landing's patch while it rises leaves: its
          rim closed, moved off by twice the gap (`liftoff`).
        The model is built again for the new drop, from its state, its momentum the one its φ
        carries. Several drops, or two walls near at once, stop the run (Stopped): not followed yet."""
        walls, top, x = self.scene.walls, self.scene.topology, self.state.x
        if not (walls and self.model.capabilities.touchdown):
            return False
        from tifluid.geometry import contact  # scipy: only a scene with walls needs it
        from tifluid.surgery import touchdown  # trimesh and gpytoolbox: only a landing drop needs them

        edge = float(meshes.edge_lengths(x, top.faces).mean())
        gap = (self.preset.forces.merge_gap if self.integrator.merge_gap is None else self.integrator.merge_gap) * edge
        distances = contact.wall_distances(x, [w.point for w in walls], [w.normal for w in walls])
        loops = top.boundary_loops
        if loops:  # resting on a wall: does it leave?
            k = int(np.argmin(np.abs(distances[loops[0]]).max(axis=0)))
            height = float(distances[:, k].mean())
            rising = self._last_height is not None and height > self._last_height
            self._last_height = height
            line = x[loops[0]]
            off_line = np.setdiff1d(np.arange(len(x)), loops[0])
            near = touchdown.WETTING_EDGES * edge
            if distances[off_line, k].min() <= near:  # its surface reached the wall beyond its line
                u, g, offset = touchdown.spread_to(x, top.faces, walls[k].point, walls[k].normal, near, edge)
                kind = "wetting"
            elif not rising or contact.base_radius(line) > touchdown.PATCH_EDGES * edge:
                return False
            else:
                u, g, offset = touchdown.lifted(x, top.faces, walls[k].normal, edge, 2 * gap)
                kind = "liftoff"
        else:
            near = np.flatnonzero(distances.min(axis=0) <= gap)
            if not len(near):
                return False
            if top.n_droplets > 1 or len(near) > 1:
                raise Stopped(f"a drop reached [[walls]] {int(near[0])} at t = {self.state.time:.6g} s with "
                              f"{top.n_droplets} drops and {len(near)} walls near: the {self.preset.forces.model} "
                              "model lands one drop on one wall only", self.state.step)
            k = int(near[0])
            u, g, offset = touchdown.landed(x, top.faces, walls[k].point, walls[k].normal, edge)
            kind = "touchdown"
        from tifluid.geometry.intersect import nearest_vertices

        source = x + offset  # the old surface moved where the new one lies
        state = self._carried(u, nearest_vertices(source, u), source)
        self.events.append({"step": self.state.step, "time": self.state.time, "kind": kind, "wall": int(k),
                            "ids": [int(top.ids[0])], "vertices": len(u)})
        self.set_scene(self.scene.with_topology(Topology.join([(g, len(u))], ids=top.ids)), state)
        self._last_height = None
        return True

    def check_walls(self) -> None:
        """A drop never crosses a wall: one that touches a wall it does not rest on (its rims lie on
        the walls it wets, as it started), or passes behind one it rests on, stops the run (Stopped):
        the model cannot follow it there (geometry.contact.walls_reached; each vertex's distance
        from each wall's plane, after every step)."""
        walls = self.scene.walls
        if not walls:
            return
        from tifluid.geometry import contact  # scipy: only a scene with walls needs it

        points, normals = np.array([w.point for w in walls]), np.array([w.normal for w in walls])
        hits = contact.droplet_walls_reached(self.state.x, self.scene.topology, points, normals)
        for d, k, distance, rests in hits:
            how = (f"passed {-distance:.3g} behind [[walls]] {k}, the wall it rests on" if rests else
                   f"reached [[walls]] {k}, a wall it did not start on (the {self.preset.forces.model} model "
                   "cannot wet it)")
            raise Stopped(f"droplet {self.scene.topology.ids[d]} {how}", self.state.step)

    def _carried(self, x_new, mapping, source=None, phi=None):
        """The state on a new mesh: the model's fields (capabilities.fields: a liquid's φ, the state's
        or `phi`) and its State.extra (q) at each new vertex's closest point on the old surface
        (`source`, the old positions by default), interpolated, so that a smooth potential stays
        smooth; anything else, and everything of a model without fields, from the nearest old
        vertex (`mapping`)."""
        from tifluid.surgery import flow_upkeep  # scipy: only a model that changes its mesh needs it

        state = self.state.remapped(x_new, mapping)
        if not self.model.capabilities.fields:
            return state
        source = self.state.x if source is None else source
        moved = lambda a: None if a is None else flow_upkeep.transferred(source, self.faces, a, x_new)
        for k in self.model.capabilities.fields:
            setattr(state, k, moved(phi if k == "phi" and phi is not None else getattr(self.state, k)))
        state.extra = {k: moved(a) for k, a in self.state.extra.items()}
        return state

    def smooth(self, dt: float) -> None:
        """`[forces] smoothing` (liquid): a tangential smoothing step after a step of `dt`, φ carried
        with the vertices; a step shorter than the capillary limit moved them less, and is smoothed less."""
        f = self.preset.forces
        if not self.model.capabilities.smoothing or not f.smoothing or f.upkeep == "off":
            return
        from tifluid.surgery import flow_upkeep  # scipy: only a model that changes its mesh needs it

        fraction = f.smoothing * min(1.0, dt / self.integrator.dt)
        self.state.x, self.state.phi = flow_upkeep.smoothed(self.state.x, self.faces, self.state.phi, fraction)

    def remeshes(self) -> bool:
        """`upkeep = "remesh"`: a droplet whose smallest angle fell below REMESH_BELOW degrees is
        remeshed isotropically at its mean edge length (a liquid: at the scene's starting mean edge):
        a large deformation, such as a merged pair rounding into one drop, stretches triangles that
        smoothing alone cannot mend. A contact line keeps MIN_LINE_VERTICES where the vertex budget
        (REMESH_GROWTH times the droplet's, at most REMESH_MAX) allows; a remesh that would lose the
        line stops the run (TopologyError)."""
        can = self.model.capabilities
        if self.preset.forces.upkeep != "remesh" or not can.remeshing:
            return False
        if can.graded and self.preset.forces.neck_edges:
            return self.refines()
        from tifluid.surgery import upkeep  # scipy and gpytoolbox: only a remesh needs them
        from tifluid.kernels import runtime  # Taichi: the model that remeshes runs on it already

        top, x, parts = self.scene.topology, self.state.x, []
        for d in range(top.n_droplets):
            runtime.check_stop()  # a signal between remeshes (each one bounded: REMESH_MAX) stops here
            v, f = top.droplet_mesh(d, x)
            if min_angle(v, f) >= REMESH_BELOW:
                parts.append(d)
                continue
            loops = Topology.of(f, len(v)).boundary_loops
            if len(loops) > 1:  # a bridge between two walls: upkeep.remesh handles one rim
                parts.append(d)
                continue
            # a liquid keeps its starting resolution: remeshing to the current mean, a little longer
            # after each remesh, coarsened a wobbling drop by a third within a dozen remeshes
            edge = self._edge0 if can.keeps_resolution else float(meshes.edge_lengths(v, f).mean())
            if loops:  # a contact line keeps at least MIN_LINE_VERTICES vertices (a liquid's: FEW_LINE_VERTICES)
                line = np.linalg.norm(v[loops[0]] - v[np.roll(loops[0], -1)], axis=1).sum()
                edge = min(edge, line / (FEW_LINE_VERTICES if can.keeps_resolution else meshes.MIN_LINE_VERTICES))
            # ... within the vertex budget: a uniform mesh of edge h over area A has about 2A/(√3h²)
            budget = min(REMESH_GROWTH * len(v), REMESH_MAX)
            edge = max(edge, float(np.sqrt(2 * metrics.surface_area(v, f) / (np.sqrt(3) * budget))))
            u, g, mapping = upkeep.remesh(v, f, edge)
            if len(Topology.of(g, len(u)).boundary_loops) != len(loops):
                raise TopologyError(f"a remesh of droplet {top.ids[d]} at step {self.state.step} lost its contact "
                                    f"line: the line is finer than the remesh (edge {edge:.3g}) can follow",
                                    self.state.step)
            parts.append((u, g, self.scene.droplets[d], mapping + top.vertex_ranges[d][0]))
        if all(isinstance(p, int) for p in parts):
            return False
        from tifluid.surgery.merge_split import assembled  # manifold3d and gpytoolbox load only when needed

        x, topology, droplets, mapping = assembled(x, top, self.scene.droplets, parts)
        self.events.append({"step": self.state.step, "time": self.state.time, "kind": "remesh",
                            "vertices": topology.n_vertices})
        self.set_scene(self.scene.with_topology(topology, droplets), self._carried(x, mapping))
        return True

    def refines(self) -> bool:
        """`neck_edges` (liquid): every REFINE_EVERY steps, a droplet whose smallest angle fell below
        REMESH_BELOW, or whose edges outgrew their targets (`flow_upkeep.sizing`: neck_edges around
        a neck) by LONG_EDGE or crowded below SHORT_EDGES of them, is remeshed to those targets; φ
        and q are interpolated onto the new vertices (the liquid's step then follows the shortest edges)."""
        from tifluid.surgery import flow_upkeep  # scipy: only a model that changes its mesh needs it

        if self.state.step % REFINE_EVERY:
            return False
        from tifluid.surgery.merge_split import assembled

        f, top, x = self.preset.forces, self.scene.topology, self.state.x
        kept = [k for k in self.model.capabilities.fields if getattr(self.state, k) is not None]
        carried = {k: getattr(self.state, k) for k in kept} | self.state.extra
        parts, fields = [], []
        for d, (v0, v1) in enumerate(top.vertex_ranges):
            v, g = top.droplet_mesh(d, x)
            own = {k: np.asarray(a)[v0:v1] for k, a in carried.items()}
            h = flow_upkeep.sizing(v, g, self._edge0, f.neck_edges)
            ratio = flow_upkeep.edge_ratios(v, g, h)
            if (min_angle(v, g) >= REMESH_BELOW and ratio.max() <= LONG_EDGE
                    and np.percentile(ratio, 2) >= SHORT_EDGES):
                parts.append(d), fields.append(own)
                continue
            u, e = flow_upkeep.graded_remesh(v, g, h)
            parts.append((u, e, self.scene.droplets[d], np.zeros(len(u), np.int64)))
            fields.append({k: flow_upkeep.transferred(v, g, a, u) for k, a in own.items()})
        if all(isinstance(p, int) for p in parts):
            return False
        x_new, topology, droplets, _ = assembled(x, top, self.scene.droplets, parts)
        new = {k: np.concatenate([fl[k] for fl in fields]) for k in carried}
        state = State(x_new, step=self.state.step, time=self.state.time, **{k: new.pop(k) for k in kept}, extra=new)
        self.events.append({"step": self.state.step, "time": self.state.time, "kind": "remesh",
                            "vertices": topology.n_vertices})
        self.set_scene(self.scene.with_topology(topology, droplets), state)
        return True

    def _reestimate_limit(self) -> None:
        """A timed run (a liquid's) ends at `duration` still: its step count estimated again at the
        new mesh's time step."""
        p, dt = self.preset, self.integrator.dt
        if dt is None or p.run.duration is None:
            return
        left = max(p.run.duration - self.state.time, 0.0)
        self.limit = min(self.state.step + int(np.ceil(left / dt - 1e-9)), p.run.max_steps)

    def load(self, state) -> None:
        """Continue from other positions (a reset, a poke, a checkpoint) on the same topology."""
        self.state = state
        self.integrator.load(state)

    def event_state(self) -> dict:
        """What the next merge, split or remesh depends on besides the State, as arrays (a checkpoint
        keeps them): the hold after the last one, the pairs a split parted, the necks' radii at the
        last look, the coarsest edge of neck refinement, and the run's last step."""
        return {"split_from": np.int64(self._split_from),
                "parted": np.array(sorted(sorted(p) for p in self._parted), np.int64).reshape(-1, 2),
                "neck_droplets": np.array(list(self._necks), np.int64),
                "neck_radii": np.array(list(self._necks.values()), np.float64),
                "edge0": np.float64(self._edge0), "limit": np.int64(self.limit),
                "last_height": np.array([] if self._last_height is None else [self._last_height], np.float64)}

    def restore_events(self, saved: dict) -> None:
        """Take back what `event_state` gave (a checkpoint's: untrusted, so each field is checked;
        one without them leaves the fresh driver's)."""
        if not saved:
            return

        def field(key: str, shape: tuple, integer: bool = True):
            a = saved.get(key)
            if a is None or len(a.shape) != len(shape) or any(s not in (None, t) for s, t in zip(shape, a.shape)) \
                    or (integer and a.dtype.kind not in "iu") or (a < 0).any():
                kind = "integers" if integer else "numbers"
                raise BadInput(f"driver.{key}: expected {kind} >= 0 of shape {shape} (None: any length); "
                               "the file is damaged (start without it)")
            return a

        droplets, radii = field("neck_droplets", (None,)), field("neck_radii", (None,), integer=False)
        edge0 = float(field("edge0", (), integer=False))
        if len(droplets) != len(radii) or (droplets >= self.scene.topology.n_droplets).any() or edge0 <= 0:
            raise BadInput("driver.neck_droplets: expected a radius for each of some droplets, and edge0 > 0; "
                           "the file is damaged (start without it)")
        self._split_from, self.limit = int(field("split_from", ())), int(field("limit", ()))
        self._parted = {frozenset(int(i) for i in p) for p in field("parted", (None, 2))}
        self._necks, self._edge0 = {int(d): float(r) for d, r in zip(droplets, radii)}, edge0
        if "last_height" in saved:  # a drop on a wall's mean height at the last look (a checkpoint from before: none)
            height = field("last_height", (None,), integer=False)
            self._last_height = float(height[0]) if len(height) == 1 else None

    @property
    def finished(self) -> bool:
        """The run's end: its steps, its simulated duration (dt may change at a merge), at most
        max_steps, or a statics model's convergence."""
        s = self.state
        if self.duration is not None:
            return s.time >= self.duration * (1 - 1e-12) or s.step >= self.preset.run.max_steps
        return s.step >= self.limit or self.converged

    def cut_short(self) -> str | None:
        """Why a finished run ended before its end, or None: run.max_steps came before the
        duration (a timed model) or before convergence (steps = "converge")."""
        s, r = self.state, self.preset.run
        if self.duration is not None and s.time < self.duration * (1 - 1e-12):
            return (f"run.max_steps = {r.max_steps} steps came at t = {s.time:.6g} s, before "
                    f"run.duration = {self.duration:g} s")
        if self.duration is None and r.steps is None and not self.converged:
            return (f"not converged within run.max_steps = {r.max_steps} steps "
                    f"(tolerance {r.tolerance:g})")
        return None

    @property
    def converged(self) -> bool:
        return bool(self.integrator.converged)

    def set_scene(self, scene, state) -> None:
        """A new topology (remesh, merge, split, touchdown, liftoff): the integrator rebuilds (or the
        model builds another, where it does not accept the scene), the rows go on. A scene the
        model cannot take (too many vertices after a refinement) stops the run as diverged (exit 3):
        the preset was fine, the run went where the model cannot follow."""
        if not self.integrator.accepts(scene):  # a drop landed on a wall or left it: the model builds another
            self.integrator.close()
            self.integrator, state = build.integrator(self.preset, scene, state)  # its momentum its φ's
            scene = self._moving(scene)
        self.scene, self.state, self._parts = scene, state, None
        try:
            self.integrator.rebuild(scene, state)
        except BadInput as exc:
            raise TopologyError(f"after a merge, split or remesh at step {state.step}: {exc}", state.step) from None
        self._reestimate_limit()
        self.previous = state.x.copy()

    def _moving(self, scene):
        """`scene` with each droplet's velocity the integrator's (the momentum its φ carries)."""
        return scene.with_topology(scene.topology, tuple(replace(d, velocity=tuple(float(c) for c in v))
                                                         for d, v in zip(scene.droplets, self.integrator.velocities)))

    def _droplet_parts(self):
        """Per droplet: (vertex slice, faces renumbered from 0, its edges, its rims), cached per topology."""
        if self._parts is None:
            top = self.scene.topology
            self._parts = []
            for d, (v0, v1) in enumerate(top.vertex_ranges):
                f = top.droplet_mesh(d, top.faces)[1]
                self._parts.append((slice(v0, v1), f, meshes.edges(f), Topology.of(f, v1 - v0).boundary_loops))
        return self._parts

    def rows(self) -> list:
        """One metrics row per droplet for the current state (max_displacement since the last call)."""
        x, same = self.state.x, self.previous.shape == self.state.x.shape
        extra = self.integrator.metrics(self.state)
        out = []
        for d, (span, f, e, loops) in enumerate(self._droplet_parts()):
            prev = self.previous[span] if same else None
            row = metrics.shape_metrics(x[span], f, prev, e, loops)
            if not same:
                row["max_displacement"] = float("nan")  # the vertices are new: no move to measure
            row |= {"step": self.state.step, "droplet": self.scene.topology.ids[d],
                    "droplet_count": self.scene.topology.n_droplets}
            out.append(row | {k: (v[d] if isinstance(v, (list, tuple, np.ndarray)) else v) for k, v in extra.items()})
        self.previous = x.copy()
        return out

    def close(self) -> None:
        self.integrator.close()
