"""True surface tension: least area γ·A at the fixed volume of every droplet (statics).

The minimiser is a Levenberg–Marquardt-damped Newton method on the Lagrangian
ℒ = Σ_d γ(A_d − λ_d(V_d − V_d⁰)), with the H¹ metric as the damping:

    (H + μ·P) dx − Σ_d δλ_d ∇V_d = −(∇A − λ∇V),   ∇V_dᵀ dx = V_d⁰ − V_d
    P = M/R² + L  (M lumped mass, L cotangent Laplacian, R the droplet's volume radius; ⊗ I₃)

H is the exact Hessian of A − λV (tifluid.surface.lagrangian_hessian). μ large gives the
H¹-preconditioned projected gradient step that the prototypes found robust; μ → 0 gives
Newton's quadratic convergence. One LDLᵀ of H + μP (Eigen, via Taichi) solves for both the gradient
and every droplet's ∇V column, so the constraint is met in the same metric as the step, and
each δλ_d is a scalar Schur complement. After the step each droplet's volume is restored to
float precision by Newton along M⁻¹∇V_d. A step is kept only if the energy did not rise:
then μ ← μ/4; otherwise μ ← 4μ and the step is solved again. Nothing is tuned per mesh: μ
starts at 1 (an H¹ step of one radius²) and adapts; every scale comes from R.

Gradients and volumes come from Taichi kernels (tifluid.surface) in the model's dtype;
sums are per face then fixed-order numpy, so runs are bit-reproducible.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from .. import surface, upkeep as upkeep_
from ..sparse import SymmetricSolver
from ..errors import BadInput

DTYPES = {"f32": np.float32, "f64": np.float64}
MU_START, MU_MIN, MU_MAX = 1.0, 1e-8, 1e10


class SurfaceTension:
    def __init__(self, scene, dtype: str = "f64", tolerance: float = 1e-8, upkeep=None,
                 gamma: float = 1.0, max_retries: int = 30):
        if dtype not in DTYPES:
            raise BadInput(f"[run] dtype: expected one of {sorted(DTYPES)}, got {dtype!r}")
        if scene.walls:
            raise BadInput("[[walls]]: the surface-tension model has no walls yet; expected none")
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
        top = scene.topology
        self.scene, self.topology = scene, top
        self.faces = top.faces
        self.target = np.array([d.volume for d in scene.droplets], np.float64)
        if len(self.target) != top.n_droplets or (self.target <= 0).any():
            raise BadInput("scene: expected one droplet of positive volume per mesh component")
        self.radius = (3 * self.target / (4 * np.pi)) ** (1 / 3)
        self.vertex_radius = self.radius[top.droplet]
        self.face_droplet = np.repeat(np.arange(top.n_droplets), [b - a for a, b in top.face_ranges])
        self.mu = MU_START
        self.lam = None
        self.solver = SymmetricSolver()
        self.converged = False
        self.last_change = np.inf
        self.quiet_steps = 0
        self.retries = 0

    def step(self, state) -> None:
        x = self._cast(state.x)
        ga, gv = surface.gradients(x, self.topology)
        area, volume = surface.areas_volumes(x, self.topology)
        if self.lam is None:
            self.lam = self._least_squares_lambda(ga, gv)
        energy = area.sum()
        ga, gv = ga.astype(np.float64), gv.astype(np.float64)
        H = surface.lagrangian_hessian(x, self.faces, self.lam[self.face_droplet])
        P = self._metric(x)
        residual = -(ga - self.lam[self.topology.droplet][:, None] * gv).ravel()
        columns = self._droplet_columns(gv)
        self.retries = 0
        while True:
            dx, dlam = self._solve(H + self.mu * P, residual, columns, self.target - volume)
            x_new = self._project(self._cast(x + dx.reshape(-1, 3)), gv / self._mass(x)[:, None])
            new_area, _ = surface.areas_volumes(x_new, self.topology)
            if new_area.sum() <= energy * (1 + 8 * np.finfo(self.dtype).eps) or self.mu >= MU_MAX:
                break
            self.mu = min(MU_MAX, self.mu * 4)
            self.retries += 1
            if self.retries > self.max_retries:
                break
        self.last_change = (energy - new_area.sum()) / energy
        self.lam = self.lam + dlam
        self.mu = max(MU_MIN, self.mu / 4)
        x_new = self._upkeep(x_new)
        state.x = np.asarray(x_new, np.float64)
        state.step += 1
        small = abs(self.last_change) < self.area_tolerance and self.mu < 1e-3
        self.quiet_steps = self.quiet_steps + 1 if small else 0  # three in a row: not a stall
        self.converged = self.quiet_steps >= 3 or self._residual(state.x) < self.tolerance

    def metrics(self, state) -> dict:
        x = self._cast(state.x)
        area, volume = surface.areas_volumes(x, self.topology)
        sphere = 4 * np.pi * ((3 * volume / (4 * np.pi)) ** (2 / 3))
        return {  # per droplet where a list; the scene's where a number
            "energy": float(self.gamma * area.sum()),
            "area": area.tolist(),
            "area_excess": (area / sphere - 1).tolist(),
            "volume_drift": (volume / self.target - 1).tolist(),
            "min_angle": surface.min_angle(state.x, self.faces),
            "residual": float(self._residual(state.x)),
            "shift": float(self.mu),
        }

    def close(self) -> None:
        pass

    # ------------------------------------------------------------------ pieces

    def _cast(self, x):
        return np.ascontiguousarray(x, self.dtype)

    def _mass(self, x):
        return surface.lumped_mass(x, self.faces)

    def _metric(self, x):
        """P ⊗ I₃ with P = M/R² + L, dimensionless like the area Hessian."""
        P = sp.diags(self._mass(x) / self.vertex_radius ** 2) + surface.cotangent_laplacian(x, self.faces)
        return sp.kron(P, sp.eye(3), format="csc")

    def _droplet_columns(self, gv):
        """(3N, D): droplet d's ∇V in its own rows, zero elsewhere."""
        cols = np.zeros((gv.size, self.topology.n_droplets))
        for d, (a, b) in enumerate(self.topology.vertex_ranges):
            cols[3 * a:3 * b, d] = gv[a:b].ravel()
        return cols

    def _solve(self, K, residual, columns, volume_gap):
        """dx and δλ per droplet from one LU of K, the volume rows by Schur complements."""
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
            _, volume = surface.areas_volumes(x, self.topology)
            gap = self.target - volume
            if (np.abs(gap) <= 4 * np.finfo(self.dtype).eps * self.target).all():
                break
            gv = surface.gradients(x, self.topology)[1].astype(np.float64)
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
        """The largest normal-speed imbalance |κ_i − λ_d|·R_d/2 (0 at the discrete minimum)."""
        ga, gv = surface.gradients(self._cast(x), self.topology)
        kappa = surface.curvature(ga, gv)
        lam = self._least_squares_lambda(ga, gv) if self.lam is None else self.lam  # before the first step
        return float((np.abs(kappa - lam[self.topology.droplet]) * self.vertex_radius / 2).max())

    def _upkeep(self, x):
        keep = self.upkeep
        if keep.smooth_below <= 0 or surface.min_angle(x, self.faces) >= keep.smooth_below:
            return x
        smoothed = upkeep_.tangential_smoothing(x, self.faces, keep.smoothing, keep.iterations)
        self.mu = max(self.mu, 1e-2)  # the smoothing moved it off the Newton path
        return self._project(self._cast(smoothed), surface.vertex_normals(smoothed, self.faces))
