"""The Dirichlet-to-Neumann map of the Laplace equation inside closed triangle meshes, by boundary elements.

For φ harmonic inside a droplet, Green's identity at a surface point x gives

    c(x) φ(x) + ∫ φ(y) ∂G/∂n_y dS_y = ∫ G(x, y) ∂φ/∂n(y) dS_y,      G = 1 / (4π|x − y|),  n outward.

Discretised by collocation at the vertices with piecewise-linear φ and q = ∂φ/∂n on the flat
triangles, this is S q = H φ with

    S_ij = ∫ ψ_j G(x_i, ·),   H_ij = K_ij + c_i δ_ij,   K_ij = ∫ ψ_j ∂G/∂n(x_i, ·),   c_i = −Σ_j K_ij.

c_i is the solid angle the mesh subtends at x_i over 4π, computed from the same quadrature, so that
H·1 = 0 exactly (a constant φ has no flux); on a faceted mesh it is 0.42–0.48, not ½, and ½ costs
5–26% of accuracy. The quadrature is in `bem_quadrature` (Duffy for the singular, collapsed Gauss
for near, 7 points for far, 3 for distant triangles). Each droplet is its own interior problem, so the matrices are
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
    singular, near, far, distant = rules(dtype)
    vec3 = ti.types.vector(3, dtype)
    arr = ti.types.ndarray(dtype=dtype, ndim=2)

    @ti.func
    def at(x: ti.template(), v):
        return vec3(x[v, 0], x[v, 1], x[v, 2])

    @ti.kernel
    def face_data(x: arr, faces: ti.types.ndarray(dtype=ti.i32, ndim=2), out: arr):
        """Per face: centroid (3), longest edge² (1), unit normal (3), area (1)."""
        for f in range(faces.shape[0]):
            pa, pb, pc = at(x, faces[f, 0]), at(x, faces[f, 1]), at(x, faces[f, 2])
            c = (pa + pb + pc) / 3.0
            normal = (pb - pa).cross(pc - pa)
            area = normal.norm() / 2.0
            normal /= 2.0 * area
            h2 = ti.max((pa - pb).norm_sqr(), (pb - pc).norm_sqr(), (pc - pa).norm_sqr())
            for k in ti.static(range(3)):
                out[f, k] = c[k]
                out[f, 4 + k] = normal[k]
            out[f, 3] = h2
            out[f, 7] = area

    @ti.kernel
    def assemble(x: arr, faces: ti.types.ndarray(dtype=ti.i32, ndim=2), data: arr, gauss: arr,
                 near_factor: dtype, far_factor: dtype, S: arr, H: arr):
        n = x.shape[0]
        for i in range(n):
            xi = at(x, i)
            for j in range(n):
                S[i, j] = 0.0
                H[i, j] = 0.0
            for f in range(faces.shape[0]):
                h2 = data[f, 3]
                dist2 = (xi - vec3(data[f, 0], data[f, 1], data[f, 2])).norm_sqr()
                a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
                sk = ti.Matrix.zero(dtype, 2, 3)
                if dist2 >= far_factor * far_factor * h2:
                    sk = distant(xi, at(x, a), at(x, b), at(x, c),
                                 vec3(data[f, 4], data[f, 5], data[f, 6]), data[f, 7])
                else:
                    # rotate the corners (keeping the orientation) so that the one at / nearest x_i is first
                    da, db, dc = (xi - at(x, a)).norm_sqr(), (xi - at(x, b)).norm_sqr(), (xi - at(x, c)).norm_sqr()
                    r = 0
                    if db < da and db <= dc:
                        r = 1
                    elif dc < da and dc < db:
                        r = 2
                    a, b, c = faces[f, r], faces[f, (r + 1) % 3], faces[f, (r + 2) % 3]
                    if a == i:
                        sk = singular(at(x, a), at(x, b), at(x, c), gauss)
                    elif dist2 < near_factor * near_factor * h2:
                        sk = near(xi, at(x, a), at(x, b), at(x, c), gauss)
                    else:
                        sk = far(xi, at(x, a), at(x, b), at(x, c))
                S[i, a] = S[i, a] + sk[0, 0]
                S[i, b] = S[i, b] + sk[0, 1]
                S[i, c] = S[i, c] + sk[0, 2]
                H[i, a] = H[i, a] + sk[1, 0]
                H[i, b] = H[i, b] + sk[1, 1]
                H[i, c] = H[i, c] + sk[1, 2]
            row = ti.cast(0.0, dtype)
            for j in range(n):
                row += H[i, j]
            H[i, i] -= row          # the jump term c_i = −Σ_j K_ij

    return face_data, assemble


def _np_dtype(dtype):
    return np.float64 if dtype == ti.f64 else np.float32


class DtN:
    """∂φ/∂n = DtN(φ) on the droplets of `topology`: `assemble(x)` at new positions, then `solve(phi)`;
    `dtn(x, phi)` does both. `rtol` is GMRES's relative residual; `iterations` its last count."""

    def __init__(self, topology, dtype=ti.f64, rtol: float = 1e-10, near: float = NEAR, far: float = FAR,
                 gauss_order: int = GAUSS_ORDER):
        check_size(topology.n_vertices)
        self.topology, self.dtype, self.rtol, self.near = topology, dtype, float(rtol), float(near)
        self.far = max(float(far), 1.0)   # incident triangles always take the singular rule
        self._np = _np_dtype(dtype)
        self._face_data, self._assemble = _assemble_kernel(dtype)
        self._gauss = gauss01(gauss_order).astype(self._np)
        self.blocks = []
        for d in range(topology.n_droplets):
            (v0, v1), (f0, f1) = topology.vertex_ranges[d], topology.face_ranges[d]
            n = v1 - v0
            faces = np.ascontiguousarray(topology.faces[f0:f1] - v0, np.int32)
            self.blocks.append(dict(v=(v0, v1), faces=faces, S=np.zeros((n, n), self._np),
                                    H=np.zeros((n, n), self._np), diag=np.ones(n),
                                    data=np.zeros((len(faces), 8), self._np)))
        self.q = np.zeros(topology.n_vertices)
        self.iterations = 0

    def assemble(self, x) -> None:
        x = np.asarray(x)
        for b in self.blocks:
            v0, v1 = b["v"]
            xd = np.ascontiguousarray(x[v0:v1], self._np)
            self._face_data(xd, b["faces"], b["data"])
            self._assemble(xd, b["faces"], b["data"], self._gauss, self.near, self.far, b["S"], b["H"])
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
