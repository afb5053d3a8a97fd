"""`liquid`: an inviscid (or lightly viscous) incompressible drop by potential flow on its surface
alone, after Da, Hahn, Batty, Wojtan & Grinspun, "Surface-Only Liquids" (SIGGRAPH 2016).

Inside each droplet u = ∇φ with φ harmonic, so the surface values of φ fix everything: the normal
derivative q = ∂φ/∂n comes from the boundary-element Dirichlet-to-Neumann map (`tifluid.kernels.bem`), and
the surface velocity is u = ∇_s φ + q n. One step (symplectic Euler, one BEM solve):

    φ = U·x + φ' per droplet (U = ∮φn dA / V, its translation);  q = U·n + DtN_x(φ');
    u = U + ∇_s φ' + DtN_x(φ') n          (a rigid translation exact on any mesh)
    x ← x + dt u, then each droplet's volume is restored exactly by moving along ∇V (Newton)
    φ ← φ + dt (½|u|² − γκ(x)/ρ − p_visc/ρ)            (Bernoulli along the moving vertices; see `follow`)
    φ ← φ + δU·x, bringing each droplet's momentum back to its own (`with_momentum`)

κ_i = ∇A_i·∇V_i/|∇V_i|² (`geometry.operators.curvature`): far more even than the cotangent curvature, which
drives fake flows. A uniform part of the pressure moves nothing, so each droplet's area-weighted
mean of the φ rate is removed (a gauge; φ stays bounded). SI units throughout: γ in N/m, ρ in
kg/m³, ν in m²/s, lengths in m, t in s.

Time step: dt = cfl·√(ρΔx³/(2πγ)), the capillary-wave limit at the mesh's edge length Δx (stable
at cfl 0.8, blown up at 1.0 in prototyping). Δx is the mean edge of an icosphere with the droplet's
vertex count and volume, Δx = R·√(8π/(√3 N)), known from the scene alone; each step then shortens
it where the mesh's short edges crowd or its vertices move fast (`step_dt`).

Viscosity (an approximation): viscous potential flow with a normal-stress correction. The pressure
gains p_visc = 2μ[2(−Δ_s φ) − 3Hq − H²(φ − φ̄)], H = κ/2 the mean curvature. On a sphere the mode
φ ∝ r^l Y_l gets p_visc = 2μ(l−1)(2l+1)φ/R², whose work ∮p_visc q dA is exactly the viscous
dissipation μ∮∂_n|u|² dA of that mode, so each mode decays at Lamb's rate (l−1)(2l+1)ν/R² and
translation (l = 1) is not damped. Valid while the drop is near-spherical and underdamped
(Ohnesorge number small); boundary-layer vorticity is ignored.

Energy ceiling (`tifluid.models.liquid.ceiling`): the discrete flow does not keep its energy
exactly where the surface bends sharply, so every step ends at most at the energy of the start or
the last merge or remesh, taken from the short waves first, the translations kept.

`filter` (off by default) relaxes φ towards its neighbour mean by that fraction each step (in
proportion, in a step shorter than the capillary limit, so that it damps as much per unit time), to
tame the weak spurious growing modes of very long inviscid runs; it damps real short waves too.

`follow` (1 by default) is the fraction of the tangential flow the vertices follow: below 1 they
slide back against it (w = u − (1 − follow)·u_t, u_t relative to the droplet's translation), φ's
rate along their path becomes w·u − ½|u|² − p/ρ, and the shape moves just the same. A thread's end
bulb draws fluid particles out of its neck and crowds them in its rear wall; vertices that follow
half of that keep the neck resolved.
"""
import numpy as np
import scipy.sparse as sp

from tifluid.geometry.operators import vertex_adjacency
from tifluid.geometry import operators
from tifluid.geometry.meshes import equal_volume_radius
from tifluid.kernels import surface
from tifluid.kernels.runtime import ti
from tifluid.kernels.bem import DtN, check_size
from tifluid.core.errors import BadInput, Diverged
from tifluid.models import Integrator
from tifluid.core.state import State
from tifluid.models.liquid import motion
from tifluid.models.liquid.ceiling import REMOVABLE, EnergyCeiling
from tifluid.models.liquid.shape import (centroid, equilibrium, lamb_decay_rate, legendre, mode_amplitudes,
                                         projected_to_volumes, rayleigh_period)

__all__ = ["Liquid", "centroid", "equilibrium", "legendre", "mode_amplitudes", "rayleigh_period", "lamb_decay_rate"]

PROJECT = 0.0   # 1: drop the normal part of the face-averaged ∇_s φ (it is O(h²) and costs energy drift)
CROWDED = 0.85  # step_dt: the 2nd-percentile edge over the mean below which dt shortens
MAX_MOVE = 0.25  # dt = "auto": no vertex moves more than this fraction of the shortest edge in a step
ENERGY_GROWTH = 0.05  # the total energy may grow by this fraction over the run's first step, no more
CONTACT_GAP = 0.05  # drops merge (or stop, merging off) when their surfaces come this close, in mean edges
DEFAULTS = dict(surface_tension=0.072, density=1000.0, viscosity=0.0, cfl=0.5)


@ti.func
def _row3(ti_x: ti.template(), i):
    return ti.Vector([ti_x[i, 0], ti_x[i, 1], ti_x[i, 2]])


@ti.kernel
def _surface_velocity(x: ti.types.ndarray(), phi: ti.types.ndarray(), q: ti.types.ndarray(),
                      faces: ti.types.ndarray(), offsets: ti.types.ndarray(),
                      vertex_faces: ti.types.ndarray(), project: ti.f64, u: ti.types.ndarray()):
    """u_i = P_t ∇_s φ + q_i n_i: the tangential part of the area-weighted mean of the incident faces' gradients of the linear
    φ (∇φ_f = Σ_k φ_k n̂_f × e_k / 2A_f, e_k the edge opposite corner k), n_i the area-weighted normal.
    A gather over the vertex's faces in a fixed order. The ∇_s φ part is
    geometry.operators.surface_gradient's formula, kept here as a kernel for speed (every step)."""
    for i in range(x.shape[0]):
        grad = _row3(x, i) * 0.0
        normal = grad
        area = 0.0 * x[i, 0]
        for k in range(offsets[i], offsets[i + 1]):
            f = vertex_faces[k]
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            pa, pb, pc = _row3(x, a), _row3(x, b), _row3(x, c)
            n2 = (pb - pa).cross(pc - pa)          # 2A n̂
            grad += 0.5 * n2.normalized().cross(phi[a] * (pc - pb) + phi[b] * (pa - pc) + phi[c] * (pb - pa))
            normal += n2
            area += 0.5 * n2.norm()
        n = normal.normalized()
        g = grad / area
        v = g - g.dot(n) * n * project + q[i] * n  # project = 1: the normal part from the DtN alone
        for d in ti.static(range(3)):
            u[i, d] = v[d]


class Liquid(EnergyCeiling, Integrator):  # the interface of tifluid.models: timed (dt set by rebuild), no constants
    """The `liquid` integrator (see the module docstring and tifluid.models for the contract).

    surface_tension γ (N/m), density ρ (kg/m³), viscosity ν (kinematic, m²/s); dt in seconds, or
    None for cfl × the capillary limit; filter ∈ [0, 1) (0: off). `rotation` is refused: potential
    flow carries no vorticity. Closed drops only: one that reaches a wall lands on it (the driver's
    touchdown), and a drop resting on a wall is `on_wall.WallLiquid`'s.
    """

    converged = False
    mode_axis = (0.0, 0.0, 1.0)  # the metrics' mode_l columns: Legendre modes about this axis

    def __init__(self, scene, dtype=ti.f64, surface_tension=DEFAULTS["surface_tension"],
                 density=DEFAULTS["density"], viscosity=DEFAULTS["viscosity"], dt=None,
                 cfl=DEFAULTS["cfl"], filter=0.0, follow=1.0, rotation=None, rtol=1e-10,
                 contact_gap=CONTACT_GAP):
        if rotation is not None and np.any(np.asarray(rotation, float) != 0):
            raise BadInput("[fluid] rotation: the liquid model is potential flow, which carries no "
                           "vorticity, so a spinning drop cannot be represented; expected no rotation, "
                           f"got {rotation}")
        for key, value, low in (("surface_tension", surface_tension, 0.0), ("density", density, 0.0)):
            if not np.isfinite(value) or value <= low:
                raise BadInput(f"[fluid] {key}: expected a positive number, got {value}")
        if not np.isfinite(viscosity) or viscosity < 0:
            raise BadInput(f"[fluid] viscosity: expected a number >= 0 (m²/s), got {viscosity}")
        if not 0 < cfl <= 1:
            raise BadInput(f"[run] cfl: expected a number in (0, 1], got {cfl}")
        if not 0 <= filter < 1:
            raise BadInput(f"[fluid] filter: expected a number in [0, 1), got {filter}")
        self.gamma, self.rho, self.nu = float(surface_tension), float(density), float(viscosity)
        if not 0 <= follow <= 1:
            raise BadInput(f"[forces] follow: expected a number in [0, 1], got {follow}")
        self.cfl, self.filter, self.follow, self.dtype, self.rtol = float(cfl), float(filter), float(follow), dtype, rtol
        self._given_dt = None if dt is None or dt == "auto" else float(dt)
        if self._given_dt is not None and not (np.isfinite(self._given_dt) and self._given_dt > 0):
            raise BadInput(f"[run] dt: expected a positive number of seconds or \"auto\", got {dt}")
        if not 0 < contact_gap <= 1:
            raise BadInput(f"[forces] contact_gap: expected a number in (0, 1] (mean edge lengths), got {contact_gap}")
        self.merge_gap = float(contact_gap)  # the driver merges (or stops) this model's drops at this gap, in edges
        self.energy0 = None  # the first step's total energy (see _check_energy)
        self.ceiling = None  # the most energy a step may end with (`energy_ceiling`, `within_ceiling`)
        self.removed = 0.0  # the energy `within_ceiling` took away, J, over the run
        self.allowance = 0.0  # the most it may take away (REMOVABLE x the oscillation energy at a ceiling)
        self.rebuild(scene, None)

    # ------------------------------------------------------------------ scene and time step
    def accepts(self, scene) -> bool:
        """Closed drops only (one resting on a wall is on_wall.WallLiquid's)."""
        return not scene.topology.open_droplets

    def rebuild(self, scene, state) -> None:
        """A new topology (or the first): a new DtN, warm started from the state's q where it has
        one; energy0 is kept (a merge turns surface energy into motion), the momenta are the scene's.
        The new mesh is put at its droplets' volumes exactly (a remesh loses about 0.2%), φ moved
        with it by each droplet's U·δ (δ the small move along ∇V), so every frame sees the same."""
        self._fresh(scene, state)
        if state is not None:
            x = self.project_volume(state.x)
            if state.phi is not None:
                state.phi = state.phi + np.einsum("ij,ij->i", x - state.x, self.velocities[self._droplet])
            state.x = x
            if self.ceiling is not None and state.phi is not None:  # a merge or remesh loses energy, never gains:
                self.ceiling = min(self.ceiling, self.energy_ceiling(state.x, state.phi))
                self.allowance = max(self.allowance, REMOVABLE * self.oscillation_energy(state.x, state.phi))
                state.phi = self.within_ceiling(state.x, state.phi, state.step)  # what its transfer made goes now
            self._hold(state)

    def _fresh(self, scene, state) -> None:
        check_size(scene.topology.n_vertices)
        self.scene, self.topology = scene, scene.topology
        self.dtn = DtN(self.topology, self.dtype, rtol=self.rtol)
        if state is not None and state.extra.get("q") is not None and len(state.extra["q"]) == self.topology.n_vertices:
            self.dtn.q = np.array(state.extra["q"], np.float64)
        offsets, vf, _ = self.topology.vertex_faces
        self._offsets, self._vertex_faces = np.ascontiguousarray(offsets), np.ascontiguousarray(vf)
        self._faces = np.ascontiguousarray(self.topology.faces)
        self.volumes = np.array([d.volume for d in scene.droplets], np.float64)
        self.velocities = np.array([d.velocity for d in scene.droplets], np.float64)
        self.dt = self._given_dt or self.capillary_dt() * self.cfl
        self._solved = None  # (x, φ, q) of the last DtN solve, which the next call may reuse
        self._flowed = None  # (x, φ, (q, u)) of the last `flow`: a step, its energy check and the ceiling share it
        self._droplet = self.topology.droplet
        adj = vertex_adjacency(self.topology.n_vertices, self.topology.edges)
        self._neighbour_mean = sp.diags(1 / np.asarray(adj.sum(1)).ravel()) @ adj

    def load(self, state) -> None:
        """Go on from a state on this topology with the numbers it holds (a checkpoint's: energy0,
        the momenta, the DtN's warm start, clusters, lagged LUs and last solve). A state without
        them (a poke, a reset, a split's pieces) starts afresh: each droplet's momentum is the one
        its φ carries, and the energy check starts again (a poke gives energy)."""
        self._fresh(self.scene, state)
        n, held = self.topology.n_vertices, state.held_value
        velocities = held("velocities", (self.topology.n_droplets, 3))
        self.velocities = self.translation(state.x, state.phi) if velocities is None else velocities
        self.energy0, self.dtn.q = held("energy0"), held("dtn.q", (n,), self.dtn.q)
        self.ceiling, self.removed = held("energy_ceiling"), float(held("energy_removed", default=self.removed))
        self.allowance = float(held("energy_allowance", default=self.allowance))
        self.dtn.iterations = int(held("dtn.iterations", default=0))
        self.dtn.restore([(held(f"dtn.order_x.{d}", (v1 - v0, 3)), held(f"dtn.lu_x.{d}", (v1 - v0, 3)))
                          for d, (v0, v1) in enumerate(self.topology.vertex_ranges)])
        x, phi = held("solved_x", (n, 3)), held("solved_phi", (n,))
        self._solved = None if x is None or phi is None else (x, phi, self.dtn.q.copy())
        self._flowed = None
        self._hold(state)

    def _hold(self, state) -> None:
        """Every number the next step depends on, into state.held (see tifluid.core.state): the
        DtN's lagged state as the positions that rebuild it (`DtN.lagged`)."""
        held = {"velocities": np.asarray(self.velocities, np.float64), "dtn.q": self.dtn.q,
                "dtn.iterations": np.int64(self.dtn.iterations)}
        if self.energy0 is not None:
            held["energy0"] = np.float64(self.energy0)
        if self.ceiling is not None:
            held["energy_ceiling"] = np.float64(self.ceiling)
        held["energy_removed"], held["energy_allowance"] = np.float64(self.removed), np.float64(self.allowance)
        for d, lagged in enumerate(self.dtn.lagged()):
            held |= {f"dtn.{k}.{d}": np.asarray(a, np.float64) for k, a in zip(("order_x", "lu_x"), lagged) if a is not None}
        if self._solved is not None:
            held["solved_x"], held["solved_phi"] = self._solved[:2]
        state.held = held

    def capillary_dt(self) -> float:
        """√(ρΔx³/(2πγ)) with Δx the mean icosphere edge for each droplet's vertex count and volume
        (the smallest over droplets)."""
        out = np.inf
        for (v0, v1), vol in zip(self.topology.vertex_ranges, self.volumes):
            radius = equal_volume_radius(abs(vol))
            dx = radius * np.sqrt(8 * np.pi / (np.sqrt(3) * (v1 - v0)))
            out = min(out, np.sqrt(self.rho * dx**3 / (2 * np.pi * self.gamma)))
        return float(out)

    # ------------------------------------------------------------------ pieces of a step
    def _solve(self, x, phi) -> np.ndarray:
        """q = DtN_x(φ), reused when the same (x, φ) was solved last (metrics, then the step)."""
        last = self._solved
        if last is None or last[0].tobytes() != x.tobytes() or last[1].tobytes() != phi.tobytes():
            self._solved = (np.array(x, np.float64), np.array(phi, np.float64), self.dtn(x, phi))
        return self._solved[2]

    def flow(self, x, phi):
        """(q, u) at the vertices, each droplet's translation exact: φ = U·x + φ' with U its
        `translation`, q = U·n + DtN(φ') and u = U + ∇_s φ' + DtN(φ') n. A rigid translation then
        moves every vertex at U on any mesh (through the BEM and the vertex-averaged gradients a
        162-vertex drop's centre drifted 3.5% off its momentum). The same x and φ again (a step's
        energy check, the ceiling's next step) give back the last result."""
        last = self._flowed
        if last is not None and np.array_equal(last[0], x) and np.array_equal(last[1], phi):
            return last[2]
        per_droplet, rest, gv = self.split_translation(x, phi)
        U = per_droplet[self._droplet]
        q_rest = self._solve(x, rest)
        n = gv / np.linalg.norm(gv, axis=1, keepdims=True)
        self.q_rest = q_rest  # the DtN's own solution: GMRES starts from it after a rebuild
        self.parts = (per_droplet, rest, q_rest, gv)  # the translations, φ' and DtN(φ') (kinetic_energies)
        out = q_rest + np.einsum("ij,ij->i", n, U), self.velocity(x, rest, q_rest) + U
        self._flowed = (np.array(x, np.float64), np.array(phi, np.float64), out)
        return out

    def split_translation(self, x, phi) -> tuple:
        """(each droplet's translation U, φ' = φ − U·x, ∇V at x)."""
        gv = surface.gradients(x, self.topology)[1]
        per_droplet = self.translation(x, phi, gv)
        return per_droplet, phi - np.einsum("ij,ij->i", x, per_droplet[self._droplet]), gv

    def velocity(self, x, phi, q) -> np.ndarray:
        u = np.empty_like(x)
        _surface_velocity(x, phi, q, self._faces, self._offsets, self._vertex_faces, PROJECT, u)
        return u

    def _per_droplet(self, values) -> np.ndarray:
        return np.bincount(self._droplet, values, minlength=self.topology.n_droplets)

    def project_volume(self, x) -> np.ndarray:
        return projected_to_volumes(x, self.topology, self.volumes)

    def settled(self, x, dt: float) -> np.ndarray:
        """A step's moved positions before the volume projection, after what else moves them in
        that step (none here; a wall's line friction: on_wall)."""
        return x

    def surface_gradients(self, x) -> tuple:
        """(∇E/γ, ∇V) at the vertices: the surface energy's gradient over γ (here the area's)."""
        return surface.gradients(x, self.topology)

    def surface_energies(self, x) -> np.ndarray:
        """(droplets,) each droplet's surface energy (J): γA."""
        return self.gamma * surface.areas_volumes(x, self.topology)[0]

    def oscillation_energies(self, x, relative) -> np.ndarray:
        """(droplets,) `relative` (each one's kinetic energy in its own frame) plus its surface energy
        above that of its rest shape, the sphere of its volume (motion.oscillation_energies)."""
        area, volume = surface.areas_volumes(x, self.topology)
        return motion.oscillation_energies(relative, area, volume, self.gamma)

    def pressure(self, x, phi, q, gradients=None) -> np.ndarray:
        """γκ + p_visc at the vertices (Pa); `gradients`: x's `surface_gradients` when already known."""
        ga, gv = self.surface_gradients(x) if gradients is None else gradients
        kappa = operators.curvature(ga, gv)
        p = self.gamma * kappa
        if self.nu > 0:
            mass = operators.lumped_mass(x, self._faces)
            phi_r, q_r = self._without_translation(x, phi, q, mass, gv)
            minus_laplacian = (operators.cotangent_laplacian(x, self._faces) @ phi_r) / mass
            h = kappa / 2
            p = p + 2 * self.rho * self.nu * (2 * minus_laplacian - 3 * h * q_r - h * h * phi_r)
        return p

    def _without_translation(self, x, phi, q, mass, gv):
        """φ and q less each droplet's l = 0 and l = 1 parts, c + U·x (the mass-weighted least-squares
        fit) and U·n: uniform pressure and rigid translation, which viscosity must not touch."""
        phi_r, q_r = phi.copy(), q.copy()
        n = gv / np.linalg.norm(gv, axis=1, keepdims=True)
        for v0, v1 in self.topology.vertex_ranges:
            basis = np.c_[np.ones(v1 - v0), x[v0:v1]]
            w = np.sqrt(mass[v0:v1])
            coef = np.linalg.lstsq(basis * w[:, None], phi[v0:v1] * w, rcond=None)[0]
            phi_r[v0:v1] -= basis @ coef
            q_r[v0:v1] -= n[v0:v1] @ coef[1:]
        return phi_r, q_r

    def step_dt(self, x, w) -> float:
        """This step's dt (dt = "auto"), from this state alone and the same in every frame: the
        capillary limit, which goes as h^(3/2), shortened once the short edges (their 2nd
        percentile) fall below CROWDED of the mean (vertices crowding into a retracting end bulb, a
        refined neck; a fresh mesh has about 0.92, and a wobble's small deformation leaves dt
        steady, as symplectic Euler wants), short enough that no vertex moves more than MAX_MOVE of
        the shortest edge relative to its droplet's translation (a fresh merge's neck opens at
        metres per second), and that two droplets close at most half the gap between them
        (`motion.closing_dt`). A given dt is kept, but the closing cap still holds."""
        speeds = motion.relative_speeds(w, self.velocities, self._droplet)
        dt = self.dt
        if self._given_dt is None:
            lengths = np.linalg.norm(x[self.topology.edges[:, 0]] - x[self.topology.edges[:, 1]], axis=1)
            crowding = float(np.percentile(lengths, 2) / lengths.mean()) / CROWDED
            dt = self.dt * min(1.0, crowding) ** 1.5
            speed = float(speeds.max())
            dt = min(dt, MAX_MOVE * float(lengths.min()) / speed) if speed > 0 else dt
        if self.topology.n_droplets > 1:
            dt = motion.closing_dt(x, self.topology, self.velocities, speeds, dt)
        return motion.wall_dt(x, w, self.scene.walls, dt) if self.scene.walls else dt

    def mesh_velocity(self, x, u) -> np.ndarray:
        """The vertices' velocity w: the fluid's u less (1 − follow) of its tangential part relative
        to each droplet's translation (follow = 1: the vertices are fluid particles; 0: they move
        only along the normal and with the drop). The shape moves the same either way."""
        if self.follow == 1.0:
            return u
        gv = surface.gradients(x, self.topology)[1]
        n = gv / np.linalg.norm(gv, axis=1, keepdims=True)
        rel = u - self.velocities[self._droplet]
        tangential = rel - np.einsum("ij,ij->i", rel, n)[:, None] * n
        return u - (1.0 - self.follow) * tangential

    def step(self, state: State) -> None:
        x, phi = state.x, state.phi
        q, u = self.flow(x, phi)
        w = self.mesh_velocity(x, u)
        dt = self.step_dt(x, w)
        moved = x + dt * w
        x_new = self.project_volume(self.settled(moved, dt))
        if not np.all(np.isfinite(x_new)):
            raise Diverged("liquid: non-finite positions", state.step)
        gradients = self.surface_gradients(x_new)  # for the pressure and the momentum
        # Bernoulli along the vertices' own path: dφ/dt = ∂φ/∂t + w·u = w·u − ½|u|² − p/ρ
        rate = np.einsum("ij,ij->i", w - 0.5 * u, u) - self.pressure(x_new, phi, q, gradients) / self.rho
        mass = operators.lumped_mass(x_new, self._faces)
        rate -= (self._per_droplet(mass * rate) / self._per_droplet(mass))[self._droplet]
        # the volume projection's small move along ∇V carries φ with it (∇φ = u), as every frame sees it
        phi_new = phi + dt * rate + np.einsum("ij,ij->i", u, x_new - moved)
        if self.filter > 0:  # `filter` per step at the capillary limit: a shorter step filters less
            phi_new = self.filtered(x_new, phi_new, self.filter * min(1.0, dt / self.dt))
        phi_new = self.with_momentum(x_new, phi_new, gradients[1])
        if not np.all(np.isfinite(phi_new)):  # (x_new is checked above)
            raise Diverged("liquid: non-finite potential", state.step)
        self._check_energy(x, phi, state.step)
        if self.ceiling is None:
            self.ceiling = self.energy_ceiling(x, phi)
            self.allowance = max(self.allowance, REMOVABLE * self.oscillation_energy(x, phi))
        phi_new = self.within_ceiling(x_new, phi_new, state.step)
        state.x, state.phi = x_new, phi_new
        state.extra["q"] = self.q_rest  # DtN(φ'), the non-translating part: the warm start a rebuild takes
        state.step += 1
        state.time += dt
        self._hold(state)

    def filtered(self, x, phi, fraction: float) -> np.ndarray:
        """φ with its part relative to each droplet's translation, φ' = φ − U·x, relaxed towards its
        neighbour mean by `fraction`: the U·x part is left whole (its neighbour mean is not U·x on
        a curved mesh, which would filter a translating drop differently from a resting one)."""
        linear = np.einsum("ij,ij->i", x, self.velocities[self._droplet])
        rest = phi - linear
        return linear + (1 - fraction) * rest + fraction * (self._neighbour_mean @ rest)

    def kinetic_energies(self, x, phi) -> tuple:
        """((droplets,), (droplets,)): each droplet's kinetic energy of translation, ½ρV|U|² exactly
        (U its `translation`, V its mesh volume), and of its motion relative to it, ½ρ∮(φ' − φ̄')q' dA
        with φ' = φ − U·x, q' = DtN(φ') and φ̄' the area-weighted mean (a constant in φ moves nothing,
        but the discrete ∮q dA is not exactly 0). The cross terms vanish for a harmonic φ' that
        carries no momentum (∮x q' dA = ∮φ' n dA = 0). (½ρ∮φq dA through the DtN put a translating
        642-vertex drop 0.46% above ½MU²: the DtN's l = 1 error.)"""
        self.flow(x, phi)
        U, rest, q_rest, gv = self.parts
        volume = self._per_droplet(np.einsum("ij,ij->i", x, gv)) / 3     # Euler: Σ x_i·∇V_i = 3V
        translating = 0.5 * self.rho * volume * np.einsum("ij,ij->i", U, U)
        return translating, self.relative_energies(operators.lumped_mass(x, self._faces), rest, q_rest)

    def relative_energies(self, mass, f, q) -> np.ndarray:
        """(droplets,) ½ρ∮(f − f̄)q dA per droplet, f̄ its area-weighted mean (`mass` the vertices'
        lumped areas): the kinetic energy of a relative potential f with DtN(f) = q (bilinear)."""
        mean = (self._per_droplet(mass * f) / self._per_droplet(mass))[self._droplet]
        return 0.5 * self.rho * self._per_droplet(mass * (f - mean) * q)

    def kinetic_energy(self, x, phi) -> float:
        """The scene's kinetic energy: every droplet's translation and relative motion (`kinetic_energies`)."""
        return float(sum(a.sum() for a in self.kinetic_energies(x, phi)))

    def translation(self, x, phi, gv=None) -> np.ndarray:
        """(droplets, 3): each droplet's translation velocity ∮φn dA / V (its momentum over its mass)."""
        gv = surface.gradients(x, self.topology)[1] if gv is None else gv
        out = []
        for v0, v1 in self.topology.vertex_ranges:
            volume = np.einsum("ij,ij->", x[v0:v1], gv[v0:v1]) / 3    # Euler: Σ x_i·∇V_i = 3V
            out.append(phi[v0:v1] @ gv[v0:v1] / volume)
        return np.array(out)

    def with_momentum(self, x, phi, gv=None) -> np.ndarray:
        """φ + δU·x per droplet, δU bringing its translation back to its droplet's `velocity`:
        momentum is kept exactly (Σ_i x_i ⊗ ∇V_i = V·I for the discrete volume, so the l = 1 part
        moves nothing else). Nothing acts between droplets, and a merge or split sets each
        droplet's velocity from the momenta it joins or shares, so each momentum is a constant
        that the discrete flow, the filter and the remeshes' transfers drift from."""
        drift = self.translation(x, phi, gv) - self.velocities
        return phi - np.einsum("ij,ij->i", x, drift[self._droplet])

    def _check_energy(self, x, phi, step) -> float:
        """Potential flow keeps its total energy (viscosity only takes it away; a merge turns
        surface energy into motion): one that has grown by ENERGY_GROWTH over the first step's is
        an instability, a Diverged, not a run that goes on."""
        energy = self.total_energy(x, phi)
        if self.energy0 is None:
            self.energy0 = energy
        elif energy > self.energy0 * (1 + ENERGY_GROWTH):
            raise Diverged(f"liquid: the total energy grew {energy / self.energy0:.2f}x (unstable: the time step is "
                           "too long for this mesh, or a merged or split mesh is too coarse)", step + 1)
        return energy

    # ------------------------------------------------------------------ start and metrics
    def initial_state(self, x, mode=0, amplitude=0.0, squeeze_mode=0, squeeze_speed=0.0, axis=(0, 0, 1),
                      relax=True) -> State:
        """The start: positions `x`, first brought to the discrete equilibrium (`equilibrium`, unless
        relax=False) at the scene's volumes, then each droplet deformed radially about its centroid by r → r(1 + amplitude·P_mode(cos θ)) and put
        back to its volume; φ = its translation velocity·x plus an l = `squeeze_mode` potential
        φ = (s R/l)(r/R)^l P_l(cos θ) whose normal speed at the poles is s = `squeeze_speed` (m/s)."""
        x = equilibrium(x, self.topology, self.volumes) if relax else np.array(x, np.float64)
        axis = np.asarray(axis, np.float64) / np.linalg.norm(axis)
        phi = np.zeros(len(x))
        for d, drop in enumerate(self.scene.droplets):
            (v0, v1), (f0, f1) = self.topology.vertex_ranges[d], self.topology.face_ranges[d]
            xd, faces = x[v0:v1], self.topology.faces[f0:f1] - v0
            c = centroid(xd, faces)
            rel = xd - c
            r = np.linalg.norm(rel, axis=1)
            if mode and amplitude:
                x[v0:v1] = c + rel * (1 + amplitude * legendre(int(mode), rel @ axis / r))[:, None]
                rel = x[v0:v1] - c
                r = np.linalg.norm(rel, axis=1)
            radius = equal_volume_radius(drop.volume)
            phi[v0:v1] = rel @ np.asarray(drop.velocity, np.float64)
            if squeeze_mode and squeeze_speed:
                l = int(squeeze_mode)
                phi[v0:v1] += squeeze_speed * radius / l * (r / radius) ** l * legendre(l, rel @ axis / r)
        return State(self.project_volume(x), phi=phi)

    def metrics(self, state: State) -> dict:
        x, phi = state.x, state.phi
        translating, relative = self.kinetic_energies(x, phi)
        vol = surface.areas_volumes(x, self.topology)[1]
        kinetic = float(translating.sum() + relative.sum())
        surface_energy = float(self.surface_energies(x).sum())
        _, gv = surface.gradients(x, self.topology)
        momentum = (phi[:, None] * gv).sum(0)                  # ∮φ n dA / ρ, all droplets
        com_velocity = momentum / vol.sum()
        centres = [centroid(*self.topology.droplet_mesh(d, x)) for d in range(self.topology.n_droplets)]
        f0, f1 = self.topology.face_ranges[0]
        v0, v1 = self.topology.vertex_ranges[0]
        modes = mode_amplitudes(x[v0:v1], self.topology.faces[f0:f1] - v0, ls=(2, 3, 4, 5), axis=self.mode_axis)
        out = dict(time=state.time, kinetic_energy=kinetic, surface_energy=surface_energy,
                   energy_total=kinetic + surface_energy, volume=vol.tolist(),  # per droplet
                   com_velocity_x=com_velocity[0], com_velocity_y=com_velocity[1],
                   com_velocity_z=com_velocity[2], **{f"centre_{a}": [c[k] for c in centres] for k, a in enumerate("xyz")},
                   **{f"mode_l{l}": a for l, a in modes.items()}, gmres_iterations=self.dtn.iterations,
                   oscillation_energy=self.oscillation_energies(x, relative).tolist(),
                   energy_removed=self.removed)
        self._hold(state)  # the solve above changed the DtN's numbers
        return out

    def close(self) -> None:
        self.dtn = None
        self._solved = self._flowed = None

