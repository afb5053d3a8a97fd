"""The Dirichlet-to-Neumann map of the Laplace equation inside closed triangle meshes, by boundary elements.

For φ harmonic inside a droplet, Green's identity at a surface point x gives

    c(x) φ(x) + ∫ φ(y) ∂G/∂n_y dS_y = ∫ G(x, y) ∂φ/∂n(y) dS_y,      G = 1 / (4π|x − y|),  n outward.

Discretised by collocation at the vertices with piecewise-linear φ and q = ∂φ/∂n on the flat
triangles, this is S q = H φ with

    S_ij = ∫ ψ_j G(x_i, ·),   H_ij = K_ij + c_i δ_ij,   K_ij = ∫ ψ_j ∂G/∂n(x_i, ·),   c_i = −Σ_j K_ij.

c_i is the solid angle the mesh subtends at x_i over 4π, computed from the same quadrature, so that
H·1 = 0 exactly (a constant φ has no flux); on a faceted mesh it is 0.42–0.48, not ½, and ½ costs
5–26% of accuracy. The quadrature is in `bem_quadrature` (Duffy for the singular, collapsed Gauss
for near, 7 points for far triangles). Each droplet is its own interior problem, so the matrices are
per droplet (a block diagonal). q = S⁻¹Hφ is solved by GMRES (scipy, Jacobi-preconditioned), warm
started from the last solution.

Assembly is one Taichi kernel per dtype taking ndarrays: one thread per collocation row, looping
over the droplet's faces in order, so each entry is written by one thread in a fixed order (no
atomics; reruns are bit-identical). Dense: O(N²) memory and time, so meshes above MAX_VERTICES are
refused; a treecode would replace `far` in the quadrature and the dense products here.
"""

from functools import cache

import numpy as np
import scipy.sparse.linalg as spla

from ._ti import ti
from .bem_quadrature import FAR, GAUSS_ORDER, NEAR, gauss01, rules
from .errors import BadInput

MAX_VERTICES = 5000


def check_size(n_vertices: int) -> None:
    """BadInput above the dense BEM's limit."""
    if n_vertices > MAX_VERTICES:
        raise BadInput(f"[mesh] resolution: the liquid model's dense boundary elements take at most "
                       f"{MAX_VERTICES} vertices, got {n_vertices}; use a coarser mesh")


@cache
def _assemble_kernel(dtype):
    singular, near, far, point_rule = rules(dtype)
    vec3 = ti.types.vector(3, dtype)
    arr = ti.types.ndarray(dtype=dtype, ndim=2)

    @ti.func
    def at(x: ti.template(), v):
        return vec3(x[v, 0], x[v, 1], x[v, 2])

    @ti.kernel
    def assemble(x: arr, weights: arr, faces: ti.types.ndarray(dtype=ti.i32, ndim=2), gauss: arr,
                 near_factor: dtype, far_factor: dtype, S: arr, H: arr):
        n = x.shape[0]
        for i in range(n):
            xi = at(x, i)
            # far field: the vertex rule, a point source A_j and dipole Σ_f∋j (A_f/3) n_f at each vertex
            for j in range(n):
                sk = point_rule(xi, at(x, j), weights[j, 0], vec3(weights[j, 1], weights[j, 2], weights[j, 3]))
                S[i, j] = ti.select(j == i, 0.0, sk[0])
                H[i, j] = ti.select(j == i, 0.0, sk[1])
            # near field: replace the vertex rule on triangles within far_factor of x_i by real quadrature
            for f in range(faces.shape[0]):
                a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
                pa, pb, pc = at(x, a), at(x, b), at(x, c)
                h2 = ti.max((pa - pb).norm_sqr(), (pb - pc).norm_sqr(), (pc - pa).norm_sqr())
                dist2 = (xi - (pa + pb + pc) / 3.0).norm_sqr()
                if dist2 < far_factor * far_factor * h2:
                    # rotate the corners (keeping the orientation) so that the one at / nearest x_i is first
                    da, db, dc = (xi - pa).norm_sqr(), (xi - pb).norm_sqr(), (xi - pc).norm_sqr()
                    r = 0
                    if db < da and db <= dc:
                        r = 1
                    elif dc < da and dc < db:
                        r = 2
                    v0, v1, v2 = faces[f, r], faces[f, (r + 1) % 3], faces[f, (r + 2) % 3]
                    p0, p1, p2 = at(x, v0), at(x, v1), at(x, v2)
                    sk = ti.Matrix.zero(dtype, 2, 3)
                    if v0 == i:
                        sk = singular(p0, p1, p2, gauss)
                    elif dist2 < near_factor * near_factor * h2:
                        sk = near(xi, p0, p1, p2, gauss)
                    else:
                        sk = far(xi, p0, p1, p2)
                    normal = (p1 - p0).cross(p2 - p0)         # |normal| = 2A, so A/3 n = normal / 6
                    share = normal.norm() / 6.0
                    vs = ti.Vector([v0, v1, v2])
                    for k in ti.static(range(3)):
                        old = point_rule(xi, at(x, vs[k]), share, normal / 6.0)
                        keep = vs[k] != i                     # the vertex rule skips j = i
                        S[i, vs[k]] = S[i, vs[k]] + sk[0, k] - ti.select(keep, old[0], 0.0)
                        H[i, vs[k]] = H[i, vs[k]] + sk[1, k] - ti.select(keep, old[1], 0.0)
            row = ti.cast(0.0, dtype)
            for j in range(n):
                row += H[i, j]
            H[i, i] -= row          # the jump term c_i = −Σ_j K_ij

    return assemble


def vertex_weights(x, faces) -> np.ndarray:
    """(N, 4): per vertex its area A_j = Σ_f∋j A_f/3 and its weighted normal Σ_f∋j (A_f/3) n_f,
    the source and dipole strengths of the far-field vertex rule."""
    x = np.asarray(x, np.float64)
    cross = np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]]) / 6.0
    per_face = np.concatenate([np.linalg.norm(cross, axis=1, keepdims=True), cross], axis=1)
    out = np.zeros((len(x), 4))
    for k in range(3):
        np.add.at(out, faces[:, k], per_face)
    return out


def _np_dtype(dtype):
    return np.float64 if dtype == ti.f64 else np.float32


class DtN:
    """∂φ/∂n = DtN(φ) on the droplets of `topology`: `assemble(x)` at new positions, then `solve(phi)`;
    `dtn(x, phi)` does both. `rtol` is GMRES's relative residual; `iterations` its last count."""

    def __init__(self, topology, dtype=ti.f64, rtol: float = 1e-10, near: float = NEAR, far: float = FAR,
                 gauss_order: int = GAUSS_ORDER):
        check_size(topology.n_vertices)
        self.topology, self.dtype, self.rtol, self.near = topology, dtype, float(rtol), float(near)
        self.far = float(far)
        self._np = _np_dtype(dtype)
        self._kernel = _assemble_kernel(dtype)
        self._gauss = gauss01(gauss_order).astype(self._np)
        self.blocks = []
        for d in range(topology.n_droplets):
            (v0, v1), (f0, f1) = topology.vertex_ranges[d], topology.face_ranges[d]
            n = v1 - v0
            faces = np.ascontiguousarray(topology.faces[f0:f1] - v0, np.int32)
            self.blocks.append(dict(v=(v0, v1), faces=faces, S=np.zeros((n, n), self._np),
                                    H=np.zeros((n, n), self._np), diag=np.ones(n)))
        self.q = np.zeros(topology.n_vertices)
        self.iterations = 0

    def assemble(self, x) -> None:
        x = np.asarray(x)
        for b in self.blocks:
            v0, v1 = b["v"]
            xd = np.ascontiguousarray(x[v0:v1], self._np)
            w = vertex_weights(xd, b["faces"]).astype(self._np)
            self._kernel(xd, w, b["faces"], self._gauss, self.near, self.far, b["S"], b["H"])
            b["diag"] = np.diag(b["S"]).astype(np.float64)

    def solve(self, phi, guess=None) -> np.ndarray:
        """q with S q = H φ for the last assembled positions; GMRES starts from `guess` (default:
        the last solution)."""
        phi = np.asarray(phi, np.float64)
        q = np.array(self.q if guess is None else guess, np.float64)
        self.iterations = 0

        def count(_):
            self.iterations += 1

        for b in self.blocks:
            v0, v1 = b["v"]
            S, rhs = b["S"], b["H"] @ phi[v0:v1].astype(self._np)
            if not np.any(rhs):
                q[v0:v1] = 0.0
                continue
            n, diag = len(rhs), b["diag"]
            A = spla.LinearOperator((n, n), matvec=lambda v, S=S: S @ v.astype(S.dtype), dtype=np.float64)
            M = spla.LinearOperator((n, n), matvec=lambda v, d=diag: v / d, dtype=np.float64)
            sol, info = spla.gmres(A, rhs.astype(np.float64), x0=q[v0:v1], rtol=self.rtol, atol=0.0,
                                   restart=min(n, 100), maxiter=20, M=M, callback=count,
                                   callback_type="pr_norm")
            if info < 0 or not np.all(np.isfinite(sol)):
                raise FloatingPointError(f"GMRES failed (info {info}) on a droplet of {n} vertices")
            q[v0:v1] = sol
        self.q = q
        return q.copy()

    def __call__(self, x, phi, guess=None) -> np.ndarray:
        self.assemble(x)
        return self.solve(phi, guess)


def dtn(vertices, faces, phi, dtype=ti.f64, **kwargs) -> np.ndarray:
    """∂φ/∂n at the vertices of one closed mesh (a convenience over `DtN`)."""
    from .topology import Topology

    return DtN(Topology.of(faces, len(vertices)), dtype, **kwargs)(vertices, phi)
