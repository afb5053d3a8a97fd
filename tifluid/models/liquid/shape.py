"""The liquid's shapes, in plain numpy: Rayleigh's periods and Lamb's decay rates, Legendre polynomials, a closed mesh's volume centroid, the
l-mode amplitudes of a drop, its discrete rest shape (`equilibrium`) and the exact volume
projection every step ends with (`projected_to_volumes`)."""
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tifluid.geometry import operators
from tifluid.geometry.faces import face_determinants, face_normals_unnormalised
from tifluid.geometry.meshes import equal_volume_radius
from tifluid.kernels import surface


def legendre(l: int, t):
    """P_l(t) by the three-term recurrence."""
    p0, p1 = np.ones_like(t), t
    if l == 0:
        return p0
    for k in range(1, l):
        p0, p1 = p1, ((2 * k + 1) * t * p1 - k * p0) / (k + 1)
    return p1


def centroid(x, faces) -> np.ndarray:
    """The volume centroid of one closed mesh."""
    a, b, c = (np.asarray(x, np.float64)[faces[:, k]] for k in range(3))
    v = face_determinants(x, faces) / 6
    return (v[:, None] * (a + b + c)).sum(0) / (4 * v.sum())


def mode_amplitudes(x, faces, ls=(2, 3), axis=(0.0, 0.0, 1.0)) -> dict:
    """ε_l of the shape r = R(1 + Σ ε_l P_l(cos θ)) about the volume centroid, θ from `axis`, R the
    volume radius: the Legendre projection of the radius, taken through the volume moment of the
    solid harmonic r^l P_l, ε_l = (2l+1)/(4π R^(l+3)) ∫_V r^l P_l dV (equal to first order in ε).
    It depends on the shape only, not on where the vertices sit on it (a vertex-sampled projection
    of r moves when vertices slide tangentially). ∫_V f dV = ∮ f x·n dA/(l+3) for f homogeneous of
    degree l; x·n is constant on a flat triangle and f is integrated by Dunavant's degree-5 rule."""
    from tifluid.kernels.bem_quadrature import DUNAVANT7
    x = np.asarray(x, np.float64) - centroid(x, faces)
    axis = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    a, b, c = (x[faces[:, k]] for k in range(3))
    cross = face_normals_unnormalised(x, faces)          # 2A n̂
    height = np.einsum("ij,ij->i", a, cross) / np.linalg.norm(cross, axis=1)   # x·n̂ on the face
    area = np.linalg.norm(cross, axis=1) / 2
    volume = (height * area).sum() / 3
    radius = equal_volume_radius(volume)
    out = {}
    for l in ls:
        integral = np.zeros(len(faces))
        for l0, l1, l2, w in DUNAVANT7:
            p = l0 * a + l1 * b + l2 * c
            r = np.linalg.norm(p, axis=1)
            integral += w * r**l * legendre(l, p @ axis / r)
        moment = (height * area * integral).sum() / (l + 3)
        out[l] = (2 * l + 1) * moment / (4 * np.pi * radius ** (l + 3))
    return out


def equilibrium(x, topology, volumes, tol: float = 1e-12, max_iter: int = 200, tau: float = 0.1) -> np.ndarray:
    """The liquid's discrete rest shape near `x`: every vertex moved along its normal until the
    curvature κ_i = ∇A_i·∇V_i/|∇V_i|² is the same at all vertices of a droplet (to `tol` relative),
    each droplet at its volume. Then φ = 0 stays at rest exactly: the Bernoulli rate is uniform.

    Only κ enters the dynamics, not the tangential part of ∇A, so this is all the liquid needs (the
    least-area minimiser also moves vertices tangentially, which converges far more slowly). An
    H¹-smoothed step δ = τR²(M + τR²L)⁻¹ M(κ − κ̄) inward, then the volume put back; converges in
    10–20 iterations on icospheres, ~40 on a UV sphere."""
    x = np.array(x, np.float64)
    droplet = topology.droplet
    n_d = topology.n_droplets
    per = lambda a: np.bincount(droplet, a, minlength=n_d)
    radius = equal_volume_radius(np.abs(np.asarray(volumes, np.float64)))
    step = tau * radius[droplet] ** 2
    for _ in range(max_iter):
        mass = operators.lumped_mass(x, topology.faces)
        ga, gv = surface.gradients(x, topology)
        kappa = operators.curvature(ga, gv)
        mean = per(mass * kappa) / per(mass)
        dk = kappa - mean[droplet]
        if np.all(np.abs(dk) <= tol * np.abs(mean[droplet])):
            break
        P = sp.diags(mass) + sp.diags(step) @ operators.cotangent_laplacian(x, topology.faces)
        delta = step * spla.spsolve(P.tocsc(), mass * dk)
        x = x - delta[:, None] * gv / np.linalg.norm(gv, axis=1, keepdims=True)
        x = projected_to_volumes(x, topology, volumes)
    return x


def projected_to_volumes(x, topology, volumes, fixed=None) -> np.ndarray:
    """x moved along ∇V, one multiplier per droplet, until every droplet has its volume (Newton);
    the vertices `fixed` (indices) stay where they are."""
    droplet, volumes = topology.droplet, np.asarray(volumes, np.float64)
    for _ in range(8):
        _, vol = surface.areas_volumes(x, topology)
        err = volumes - vol
        if np.all(np.abs(err) <= 1e-15 * np.abs(volumes)):
            break
        _, gv = surface.gradients(x, topology)
        if fixed is not None:
            gv[fixed] = 0.0
        lam = err / np.bincount(droplet, np.einsum("ij,ij->i", gv, gv), minlength=topology.n_droplets)
        x = x + lam[droplet, None] * gv
    return x


def rayleigh_period(l: int, surface_tension: float, density: float, radius: float) -> float:
    """2π/ω_l with ω_l² = l(l−1)(l+2)γ/(ρR³)."""
    return 2 * np.pi / np.sqrt(l * (l - 1) * (l + 2) * surface_tension / (density * radius**3))


def lamb_decay_rate(l: int, viscosity: float, radius: float) -> float:
    """(l−1)(2l+1)ν/R²: the amplitude decay rate of mode l of a weakly viscous drop."""
    return (l - 1) * (2 * l + 1) * viscosity / radius**2
