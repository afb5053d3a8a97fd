"""True surface tension: least area γ·A at the fixed volume of every droplet (statics).

The minimiser is a Levenberg–Marquardt-damped Newton method on the Lagrangian
ℒ = Σ_d γ(A_d − λ_d(V_d − V_d⁰)), with the H¹ metric as the damping:

    (H + μ·P) dx − Σ_d δλ_d ∇V_d = −(∇A − λ∇V),   ∇V_dᵀ dx = V_d⁰ − V_d
    P = M/R² + L  (M lumped mass, L cotangent Laplacian, R the droplet's volume radius; ⊗ I₃)

H is the exact Hessian of A − λV (tifluid.geometry.operators.lagrangian_hessian). μ large gives the
H¹-preconditioned projected gradient step that the prototypes found robust; μ → 0 gives
Newton's quadratic convergence. One LDLᵀ of H + μP (Eigen, via Taichi) solves for both the gradient
and every droplet's ∇V column, so the constraint is met in the same metric as the step, and
each δλ_d is a scalar Schur complement. After the step each droplet's volume is restored to
float precision by Newton along M⁻¹∇V_d. A step is kept only if the energy did not rise:
then μ ← μ/4; otherwise μ ← 4μ and the step is solved again. Nothing is tuned per mesh: μ
starts at 1 (an H¹ step of one radius²) and adapts; every scale comes from R.

Walls (tifluid.models.tension.wetting): a droplet whose open rim rests on a wall adds −cosθ·A_wet to
its energy (A_wet the shoelace area of the contact line) and keeps its volume origin on the
wall. The Newton system is solved in a reduced basis B (x = x₀ + B·q): a line vertex slides
across the line in the wall; below μ = MU_NORMAL every vertex of such a droplet moves along its
normal only (Surface Evolver's `hessian_normal`), since near the minimum the tangential modes
are near flat and would only bunch the faces at the line into slivers.

Gradients and volumes come from Taichi kernels (tifluid.kernels.surface) in the model's dtype;
sums are per face then fixed-order numpy, so runs are bit-reproducible.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from tifluid.geometry import contact, operators
from tifluid.geometry.faces import min_angle
from tifluid.geometry.meshes import equal_volume_radius, vertex_normals
from tifluid.kernels import surface
from tifluid.surgery import upkeep as upkeep_
from tifluid.models.tension import wetting as wetting_
from tifluid.kernels.sparse import SymmetricSolver
from tifluid.core.errors import BadInput
from tifluid.models import Integrator

DTYPES = {"f32": np.float32, "f64": np.float64}
# One sparse factorisation (Eigen LDLT, which no signal can stop) takes about 1 s at 10242
# vertices here and grows like N^1.5: at this size it stays within a few seconds, under 10.
MAX_VERTICES = 20000
MU_START, MU_MIN, MU_MAX = 1.0, 1e-8, 1e10
MU_NORMAL = 1e-3  # on a wall, below this shift the steps move vertices along their normals only


class SurfaceTension(Integrator):  # the interface of tifluid.models: untimed, no constants
    def __init__(self, scene, dtype: str = "f64", tolerance: float = 1e-8, upkeep=None,
                 gamma: float = 1.0, max_retries: int = 30):
        if dtype not in DTYPES:
            raise BadInput(f"[run] dtype: expected one of {sorted(DTYPES)}, got {dtype!r}")
        self.dtype = DTYPES[dtype]
        self.tolerance = float(tolerance)
        # f32 areas are only good to a few ulps: a smaller relative change cannot be seen
        self.area_tolerance = max(self.tolerance, 16 * float(np.finfo(self.dtype).eps))
        self.upkeep = upkeep_.Upkeep() if upkeep is None else upkeep
        self.gamma = float(gamma)
        self.max_retries = int(max_retries)
        self.rebuild(scene, None)

    # ------------------------------------------------------------------ contract

    def rebuild(self, scene, state) -> None:
        """A new topology (or the first): every number starts afresh; the state, where given, holds them."""
        self._fresh(scene)
        if state is not None:
            self.wetting = wetting_.Wetting(scene, self._cast(state.x))
            self._hold(state)

    def load(self, state) -> None:
        """Go on from `state` on this topology with the numbers it holds (a checkpoint's: the shift,
        the multipliers, the convergence count, the walls' volume origins); a state without them
        (a reset, a poke) starts afresh, as after `rebuild`."""
        self._fresh(self.scene)
        n = self.topology.n_droplets
        self.mu = state.held_value("mu", default=MU_START)
        self.lam = state.held_value("lam", (n,))
        self.quiet_steps = int(state.held_value("quiet_steps", default=0))
        self.last_change = state.held_value("last_change", default=np.inf)
        self.converged = bool(state.held_value("converged", default=0.0))
        self.wetting = wetting_.Wetting(self.scene, self._cast(state.x), state.held_value("origins", (n, 3)))
        self._hold(state)

    def _hold(self, state) -> None:
        """Every number the next step depends on, into state.held (see tifluid.core.state)."""
        held = {"mu": np.float64(self.mu), "quiet_steps": np.int64(self.quiet_steps),
                "converged": np.int64(self.converged)}
        if self.lam is not None:
            held["lam"] = np.asarray(self.lam, np.float64)
        if np.isfinite(self.last_change):
            held["last_change"] = np.float64(self.last_change)
        if self.wetting is not None:
            held["origins"] = np.asarray(self.wetting.origins, np.float64)
        state.held = held

    def _fresh(self, scene) -> None:
        top = scene.topology
        if top.n_vertices > MAX_VERTICES:
            raise BadInput(f"[mesh]: the surface-tension model takes at most {MAX_VERTICES} vertices (each step's "
                           f"sparse factorisation cannot be interrupted); expected fewer, got {top.n_vertices}")
        self.scene, self.topology = scene, top
        self.faces = top.faces
        self.target = np.array([d.volume for d in scene.droplets], np.float64)
        if len(self.target) != top.n_droplets or (self.target <= 0).any():
            raise BadInput("scene: expected one droplet of positive volume per mesh component")
        self.radius = equal_volume_radius(self.target)
        self.vertex_radius = self.radius[top.droplet]
        self.face_droplet = top.face_droplet
        self.mu = MU_START
        self.lam = None
        self.solver = SymmetricSolver()
        self.converged = False
        self.last_change = np.inf
        self.quiet_steps = 0
        self.retries = 0
        self.wetting = None  # made from the first positions seen (the volume origins need them)

    def step(self, state) -> None:
        x = self._cast(state.x)
        wet = self._wetting(x)
        ga, gv = self._gradients(x)
        energies, volume = self._energies_volumes(x)
        if self.lam is None:
            self.lam = self._least_squares_lambda(ga, gv)
        energy = energies.sum()
        H = operators.lagrangian_hessian(x, self.faces, self.lam[self.face_droplet], wet.face_origins)
        if wet.contacts:
            H = H + wet.hessian(self.lam)
        P = self._metric(x)
        residual = -(ga - self.lam[self.topology.droplet][:, None] * gv).ravel()
        columns = self._droplet_columns(gv)
        direction = wet.tangential(gv / self._mass(x)[:, None])  # the volume projection's, fixed for this step
        self.retries = 0
        while True:
            dx, dlam = self._solve(x, H + self.mu * P, residual, columns, self.target - volume)
            moved = wet.snap(x + dx.reshape(-1, 3))
            x_new = self._project(self._cast(moved), direction)
            new_energy = self._energies_volumes(x_new)[0].sum()
            if new_energy <= energy * (1 + 8 * np.finfo(self.dtype).eps) or self.mu >= MU_MAX:
                break
            self.mu = min(MU_MAX, self.mu * 4)
            self.retries += 1
            if self.retries > self.max_retries:
                break
        self.last_change = (energy - new_energy) / energy
        self.lam = self.lam + dlam
        self.mu = max(MU_MIN, self.mu / 4)
        x_new = self._upkeep(x_new)
        state.x = np.asarray(x_new, np.float64)
        state.step += 1
        small = abs(self.last_change) < self.area_tolerance and self.mu < 1e-3
        self.quiet_steps = self.quiet_steps + 1 if small else 0  # three in a row: not a stall
        self.converged = self.quiet_steps >= 3 or self._residual(state.x) < self.tolerance
        self._hold(state)

    def metrics(self, state) -> dict:
        """Per droplet where a list, the scene's where a number. `area_excess` is the energy over
        the ideal's: the sphere of the droplet's volume, or the exact cap for a drop on one wall.
        With walls, also per wall k (NaN for a droplet not on it): wall{k}_wetted_area,
        _contact_angle (mean of the local fits at the line, degrees; _min, _max), _cap_height,
        _base_radius (tifluid.geometry.contact)."""
        x = self._cast(state.x)
        wet = self._wetting(x)
        area, _ = surface.areas_volumes(x, self.topology, wet.origins)
        energies, volume = self._energies_volumes(x)
        out = {
            "energy": float(self.gamma * energies.sum()),
            "area": area.tolist(),
            "area_excess": (energies / contact.ideal_energies(wet, volume) - 1).tolist(),
            "volume_drift": (volume / self.target - 1).tolist(),
            "min_angle": min_angle(state.x, self.faces),
            "residual": float(self._residual(state.x)),
            "shift": float(self.mu),
        }
        return out | contact.wall_metrics(state.x, self.topology, len(wet.walls), wet.contacts)

    def close(self) -> None:
        pass

    # ------------------------------------------------------------------ pieces

    def _cast(self, x):
        return np.ascontiguousarray(x, self.dtype)

    def _mass(self, x):
        return operators.lumped_mass(x, self.faces)

    def _metric(self, x):
        """P ⊗ I₃ with P = M/R² + L, dimensionless like the area Hessian."""
        P = sp.diags(self._mass(x) / self.vertex_radius ** 2) + operators.cotangent_laplacian(x, self.faces)
        return sp.kron(P, sp.eye(3), format="csc")

    def _droplet_columns(self, gv):
        """(3N, D): droplet d's ∇V in its own rows, zero elsewhere."""
        cols = np.zeros((gv.size, self.topology.n_droplets))
        for d, (a, b) in enumerate(self.topology.vertex_ranges):
            cols[3 * a:3 * b, d] = gv[a:b].ravel()
        return cols

    def _wetting(self, x):
        if self.wetting is None:
            self.wetting = wetting_.Wetting(self.scene, x)
        return self.wetting

    def _energies_volumes(self, x):
        """Per droplet (D,): the energy over γ (area, less cosθ·A_wet on walls) and the volume."""
        wet = self._wetting(x)
        area, volume = surface.areas_volumes(x, self.topology, wet.origins)
        if not wet.contacts:
            return area, volume
        e, v = wet.energies_volumes(x, self.topology.n_droplets)
        return area + e, volume + v

    def _gradients(self, x):
        """(∇E/γ, ∇V) as float64 (N, 3) each."""
        wet = self._wetting(x)
        ga, gv = (g.astype(np.float64) for g in surface.gradients(x, self.topology, wet.origins))
        if not wet.contacts:
            return ga, gv
        ge, gw = wet.gradients(x)
        return ga + ge, gv + gw

    def _solve(self, x, K, residual, columns, volume_gap):
        """dx and δλ per droplet from one LU of K, the volume rows by Schur complements; with
        walls in the reduced basis B (x = x₀ + B·q), which keeps contact lines on their planes."""
        B = None
        if self.wetting.contacts:  # near the minimum (μ small) only normal moves: see Wetting.basis
            B = self.wetting.basis(x, vertex_normals(x, self.faces) if self.mu < MU_NORMAL else None)
        if B is not None:
            K, residual, columns = (B.T @ K @ B).tocsc(), B.T @ residual, B.T @ columns
        dx, dlam = self._solve_full(K, residual, columns, volume_gap)
        return (dx if B is None else B @ dx), dlam

    def _solve_full(self, K, residual, columns, volume_gap):
        self.solver.factorise(K)
        sol = self.solver.solve(np.column_stack([residual, columns]))
        if not np.isfinite(sol).all():  # LDLᵀ without pivoting broke down: pivot with splu
            sol = spl.splu(K.tocsc()).solve(np.column_stack([residual, columns]))
        a, b = sol[:, 0], sol[:, 1:]
        dlam = (volume_gap - columns.T @ a) / np.einsum("ij,ij->j", columns, b)
        return a + b @ dlam, dlam

    def _project(self, x, direction):
        """x with every droplet's volume restored by Newton along `direction` (N, 3)."""
        for _ in range(6):
            _, volume = self._energies_volumes(x)
            gap = self.target - volume
            if (np.abs(gap) <= 4 * np.finfo(self.dtype).eps * self.target).all():
                break
            gv = self._gradients(x)[1]
            moved = np.asarray(x, np.float64)
            for d, (a, b) in enumerate(self.topology.vertex_ranges):
                rate = np.einsum("ij,ij->", gv[a:b], direction[a:b])
                moved[a:b] += gap[d] / rate * direction[a:b]
            x = self._cast(moved)
        return x

    def _least_squares_lambda(self, ga, gv):
        ga, gv = np.asarray(ga, np.float64), np.asarray(gv, np.float64)
        return np.array([np.einsum("ij,ij->", ga[a:b], gv[a:b]) / np.einsum("ij,ij->", gv[a:b], gv[a:b])
                         for a, b in self.topology.vertex_ranges])

    def _residual(self, x):
        """The largest normal-speed imbalance |κ_i − λ_d|·R_d/2 off the contact lines, and on them
        the tangential force per length (Wetting.line_residual); 0 at the discrete minimum."""
        wet = self._wetting(x)
        ga, gv = self._gradients(self._cast(x))
        lam = self._least_squares_lambda(ga, gv) if self.lam is None else self.lam  # before the first step
        off = np.abs(operators.curvature(ga, gv) - lam[self.topology.droplet]) * self.vertex_radius / 2
        off[wet.line] = 0
        if not wet.contacts:
            return float(off.max())
        g = ga - lam[self.topology.droplet][:, None] * gv
        return max(float(off.max()), wet.line_residual(x, g))

    def _upkeep(self, x):
        keep = self.upkeep
        if keep.smooth_below <= 0 or min_angle(x, self.faces) >= keep.smooth_below:
            return x
        line = self.wetting.line
        smoothed = upkeep_.tangential_smoothing(x, self.faces, keep.smoothing, keep.iterations,
                                                fixed=line if len(line) else None)
        self.mu = max(self.mu, 1e-2)  # the smoothing moved it off the Newton path
        normals = self.wetting.tangential(vertex_normals(smoothed, self.faces))
        return self._project(self._cast(smoothed), normals)
