"""The liquid resting on a wall: a free surface whose rim, the contact line, lies on a plane wall
that is impermeable and free-slip, by the method of images (`mirror`).

The State holds the free surface alone (an open mesh, as for the surface-tension model's walls).
Each step runs the closed liquid (`flow.Liquid`) on the drop joined to its mirror image, which the
wall's ∂φ/∂n = 0 makes exact, with the energy of the drop on its wall, doubled:

    E = kinetic + γ(A_free − cosθ·A_wet)      (the mirrored drop: γ(A − 2cosθ·A_wet), twice E)

Its gradient is what drives the line (`MirroredLiquid.surface_gradients`): at each line vertex the
pressure γκ_i = ∇E_i·∇V_i/|∇V_i|² takes the wetting term −γcosθ·∇A_wet (the shoelace's gradient,
in the wall), so a line whose angle is off Young's is pushed along the wall until it is met,
and at rest κ is uniform exactly where the statics' discrete minimum lies. A free line moves with
the flow along the wall (its vertices keep to the plane); a pinned line does not move; a line with
friction (the wall's `line_friction` ζ > 0) is held in the flow's step as a pinned one, then moves
along the wall by its friction law, v = (γ/ζ)(cosθ_Y − cosθ), taken implicitly (`line`).

Every step leaves the mirrored drop exactly even about the wall (positions and φ of the mirror half
rebuilt from the free half), so the free half's own numbers, held in the State, rebuild it bit for
bit on a resume.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tifluid.core.errors import BadInput
from tifluid.core.scene import Droplet, Scene, Wall
from tifluid.core.state import State
from tifluid.core.topology import Topology
from tifluid.geometry import contact, operators
from tifluid.kernels import surface
from tifluid.models import Integrator
from tifluid.models.liquid import motion
from tifluid.models.liquid.flow import Liquid
from tifluid.models.liquid.line import frictional_line
from tifluid.models.liquid.mirror import Mirror
from tifluid.models.liquid.shape import centroid, projected_to_volumes


class MirroredLiquid(Liquid):
    """The closed liquid on a drop and its mirror image (`mirror`): its energy the wall's
    (`contact_angle` in degrees), its line free, `pinned` or with `line_friction` ζ (Pa·s, > 0:
    held in the flow, moved by `line.frictional_line`), the mirror half kept even."""

    def __init__(self, scene, mirror: Mirror, contact_angle: float, pinned: bool, line_friction: float = 0.0,
                 **kwargs):
        self.mirror, self.pinned, self.theta = mirror, bool(pinned), float(contact_angle)
        self.friction = float(line_friction)
        if pinned and self.friction > 0:
            raise BadInput("[[walls]] line_friction: a pinned line does not move, so it has no friction; "
                           f"expected 0 with contact_line = \"pinned\", got {self.friction}")
        self.held_line = self.pinned or self.friction > 0  # the flow's step does not move the line
        self.cos = math.cos(math.radians(self.theta))
        self.mode_axis = tuple(mirror.normal)
        self.wall = Wall(tuple(mirror.point), tuple(mirror.normal))
        super().__init__(scene, **kwargs)

    def surface_gradients(self, x) -> tuple:
        ga, gv = super().surface_gradients(x)
        line = self.mirror.line
        ga[line] -= 2 * self.cos * contact.wetted_area_gradient(x[line], self.mirror.normal)
        return ga, gv

    def surface_energies(self, x) -> np.ndarray:
        wetted = contact.wetted_area(x[self.mirror.line], self.mirror.normal)
        return super().surface_energies(x) - 2 * self.gamma * self.cos * wetted

    def oscillation_energies(self, x, relative) -> np.ndarray:
        """Above the rest shape on the wall: twice the exact cap of Young's angle and half the volume."""
        volume = surface.areas_volumes(x, self.topology)[1]
        rest = [2 * self.gamma * contact.cap_energy(self.theta, v / 2) for v in volume]
        return np.asarray(relative, np.float64) + self.surface_energies(x) - rest

    def pressure(self, x, phi, q, gradients=None) -> np.ndarray:
        """A pinned line's vertices cannot move, so the energy's gradient there (the wall's reaction
        holds the line) is no pressure: each takes the mean of its neighbours' off the line. So does a
        line with friction: its force is spent on the friction (`settled`), not on the flow."""
        p = super().pressure(x, phi, q, gradients)
        if self.held_line:
            off, count = self.mirror.off_line_neighbours
            p[self.mirror.line] = (off @ p) / count
        return p

    def mesh_velocity(self, x, u) -> np.ndarray:
        """The line's vertices keep to the wall. A pinned line's do not move: the volume their flow
        sweeps (∇V_i·u_i) is swept by their neighbours off the line instead, shared as `pressure`
        averages, so that the pressure's work and the surface energy's change still balance. A line
        with friction is held so in the flow's step (`settled` moves it)."""
        w = self.mirror.in_plane(super().mesh_velocity(x, u))
        if self.held_line:
            line, (off, count) = self.mirror.line, self.mirror.off_line_neighbours
            gv = surface.gradients(x, self.topology)[1]
            swept = np.einsum("ij,ij->i", gv[line], w[line])
            share = off.T @ (swept / count)
            w = w + (share / np.maximum(np.einsum("ij,ij->i", gv, gv), 1e-300))[:, None] * gv
            w[line] = 0.0
        return w

    def step_dt(self, x, w) -> float:
        """Liquid's dt, short enough that no vertex off the line closes more than half its gap to
        the wall in a step (the mirror plane is a wall for the free half)."""
        n = self.mirror.n
        return motion.wall_dt(x[:n], w[:n], (self.wall,), super().step_dt(x, w))

    def settled(self, x, dt: float) -> np.ndarray:
        """A line with friction moved by one implicit step of its law (`line.frictional_line`; the
        step's φ follows the move as it follows the volume projection's)."""
        if self.friction <= 0:
            return x
        x = self.mirror.mirrored(np.asarray(x, np.float64)[:self.mirror.n])
        return frictional_line(x, self.mirror, self.surface_gradients, self.friction, self.gamma, dt)

    def project_volume(self, x) -> np.ndarray:
        fixed = self.mirror.line if self.held_line else None
        x = projected_to_volumes(x, self.topology, self.volumes, fixed=fixed)
        return self.mirror.mirrored(x[:self.mirror.n])

    def with_momentum(self, x, phi, gv=None) -> np.ndarray:
        return self.mirror.mirrored_values(super().with_momentum(x, phi, gv)[:self.mirror.n])


class WallLiquid(Integrator):
    """The `liquid` integrator for one drop resting on one wall (the tifluid.models interface):
    a MirroredLiquid underneath, the State the free surface's (positions `x` at the start), its
    line free or pinned as its wall's `contact_line` says, with its `line_friction`. `liquid` are
    Liquid's keywords."""

    def __init__(self, scene, x, **liquid):
        inner_scene = self._mirror_scene(scene, x)
        wall = scene.walls[self.wall_index]
        self.inner = MirroredLiquid(inner_scene, self.mirror, wall.contact_angle, wall.contact_line == "pinned",
                                    wall.line_friction, **liquid)

    # ------------------------------------------------------------------ the mirrored drop
    def _mirror_scene(self, scene, x) -> Scene:
        """The closed mirrored drop's scene (and self.mirror, self.wall_index) from `scene` at x."""
        top, x = scene.topology, np.asarray(x, np.float64)
        loops = top.boundary_loops
        if top.n_droplets != 1 or len(loops) != 1:
            raise BadInput(f"scene: the liquid on a wall takes one drop with one rim on one wall; expected that, got "
                           f"{top.n_droplets} droplets with {len(loops)} rims")
        loop, size = np.asarray(loops[0], np.int64), float(np.ptp(x, axis=0).max())
        found = [k for k, w in enumerate(scene.walls) if np.all(np.abs(w.distance(x[loop])) <= contact.ON_PLANE * size)]
        if not found:
            raise BadInput("scene: the liquid drop's rim lies on no wall; expected its rim on a [[walls]] plane")
        self.scene, self.wall_index = scene, found[0]
        wall = scene.walls[self.wall_index]
        normal = np.asarray(wall.normal, np.float64)
        if contact.wetted_area(x[loop], normal) < 0:
            loop = loop[::-1].copy()  # counter-clockwise about the wall normal
        self.mirror = Mirror(top.n_vertices, np.asarray(top.faces), loop, np.asarray(wall.point, np.float64), normal)
        drop = scene.droplets[0]
        v = np.asarray(drop.velocity, np.float64)
        along = v - (v @ normal) * normal  # the mirrored drop cannot move through the plane
        mirrored = Topology.of(self.mirror.mirrored_faces, top.n_vertices + len(self.mirror.off_line))
        return Scene(mirrored, (Droplet(drop.id, 2 * drop.volume, tuple(float(c) for c in along)),))

    def mirrored_state(self, state) -> State:
        """The mirrored drop's state: the one the last step left (held) while the free surface is
        still its first rows, else rebuilt from the free surface (a poke, a remesh, a reset)."""
        held, n = state.held, self.mirror.n
        x2, phi2 = held.get("mirror.x"), held.get("mirror.phi")
        if (x2 is not None and phi2 is not None and len(x2) == self.inner.topology.n_vertices
                and np.array_equal(x2[:n], state.x) and np.array_equal(phi2[:n], state.phi)):
            x, phi = np.array(x2, np.float64), np.array(phi2, np.float64)
        else:
            x, phi = self.mirror.mirrored(state.x), self.mirror.mirrored_values(state.phi)
        extra = {k: self.mirror.mirrored_values(a) for k, a in state.extra.items()}
        inner_held = {k: a for k, a in held.items() if not k.startswith("mirror.")}
        return State(x, phi=phi, step=state.step, time=state.time, extra=extra, held=inner_held)

    def _free(self, mirrored: State, state: State) -> None:
        """The mirrored state's free half into `state`, with what rebuilds the mirrored one."""
        n = self.mirror.n
        state.x, state.phi = mirrored.x[:n].copy(), mirrored.phi[:n].copy()
        state.step, state.time = mirrored.step, mirrored.time
        state.extra = {k: np.asarray(a)[:n].copy() for k, a in mirrored.extra.items()}
        state.held = self._held(mirrored)

    @staticmethod
    def _held(mirrored: State) -> dict:
        """The mirrored state's held numbers, with what rebuilds the mirrored state itself."""
        return dict(mirrored.held) | {"mirror.x": mirrored.x, "mirror.phi": mirrored.phi}

    # ------------------------------------------------------------------ the integrator interface
    def accepts(self, scene) -> bool:
        """A drop resting on a wall (an open mesh), not a closed one."""
        return bool(scene.topology.open_droplets)

    def rebuild(self, scene, state) -> None:
        inner_scene = self._mirror_scene(scene, state.x)
        self.inner.mirror = self.mirror
        mirrored = self.mirrored_state(state)
        self.inner.rebuild(inner_scene, mirrored)
        self._free(mirrored, state)

    def load(self, state) -> None:
        mirrored = self.mirrored_state(state)
        self.inner.load(mirrored)
        self._free(mirrored, state)

    def step(self, state) -> None:
        mirrored = self.mirrored_state(state)
        self.inner.step(mirrored)
        self._free(mirrored, state)

    def initial_state(self, x, mode=0, amplitude=0.0, squeeze_mode=0, squeeze_speed=0.0, relax=True) -> State:
        """Liquid.initial_state of the mirrored drop (its modes about the wall's normal), halved."""
        mirrored = self.inner.initial_state(self.mirror.mirrored(x), mode=mode, amplitude=amplitude,
                                            squeeze_mode=squeeze_mode, squeeze_speed=squeeze_speed,
                                            axis=self.mirror.normal, relax=relax)
        state = State(np.asarray(x, np.float64))
        self._free(mirrored, state)
        return state

    @property
    def dt(self) -> float:
        return self.inner.dt

    @property
    def merge_gap(self) -> float:
        return self.inner.merge_gap

    @property
    def velocities(self) -> np.ndarray:
        return self.inner.velocities

    def metrics(self, state) -> dict:
        """The liquid's columns for the drop on its wall (energies and volume its own, half the
        mirrored drop's; the centre of the solid its base closes, and its velocity), and the wall's
        (geometry.contact.wall_metrics, and wall{k}_normal_velocity: d/dt of the mean height over
        the wall, ∫h dV/V, from ∫_free h·∂φ/∂n dA)."""
        mirrored = self.mirrored_state(state)
        out = self.inner.metrics(mirrored)
        for key in ("kinetic_energy", "surface_energy", "energy_total", "energy_removed"):
            out[key] = out[key] / 2
        for key in ("volume", "oscillation_energy"):
            out[key] = [v / 2 for v in out[key]]
        m, x = self.mirror, state.x
        centre = centroid(x - m.point, m.faces) + m.point  # the base on the plane through the origin adds nothing
        q = self.inner.flow(mirrored.x, mirrored.phi)[0][:m.n]
        mass = operators.lumped_mass(mirrored.x, self.inner.topology.faces)[:m.n]
        normal_velocity = float(np.sum(mass * ((x - m.point) @ m.normal) * q) / out["volume"][0])
        com = np.array([out[f"com_velocity_{a}"] for a in "xyz"], np.float64)
        com += (normal_velocity - com @ m.normal) * m.normal
        for k, a in enumerate("xyz"):
            out[f"centre_{a}"], out[f"com_velocity_{a}"] = [float(centre[k])], float(com[k])
        walls = len(self.scene.walls)
        out |= contact.wall_metrics(x, self.scene.topology, walls, [_Contact(self.wall_index, m.line, m.point, m.normal)])
        out |= {f"wall{k}_normal_velocity": [normal_velocity if k == self.wall_index else float("nan")]
                for k in range(walls)}
        state.held = self._held(mirrored)
        return out

    def close(self) -> None:
        self.inner.close()


@dataclass(frozen=True)
class _Contact:
    """A contact as geometry.contact.wall_metrics reads it."""
    wall: int
    loop: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    droplet: int = 0
