"""The discrete surface's geometry: area, enclosed volume, their gradients, curvature.

Taichi kernels (compiled once per dtype, they take numpy arrays as ndarrays) compute per-face
values and per-vertex gradients as GATHERS over `Topology.vertex_faces` (sorted by face), so
no float atomics touch a sum and every result is bit-reproducible. Per-droplet totals are
per-face values summed by numpy in a fixed order (`np.add.reduceat`).

For face (i, j, k), wound outward, with unit normal n̂ and o its droplet's volume origin:

    A_f = ½|(x_j − x_i) × (x_k − x_i)|        ∇_i A_f = ½ n̂ × (x_k − x_j)
    V_f = (x_i − o)·((x_j − o) × (x_k − o))/6   ∇_i V_f = (x_j − o) × (x_k − o)/6

The origin changes nothing on a closed droplet; on an open one (a drop on a wall) it lies on
the wall, so the implied flat base adds no volume.

The numpy/scipy side: the cotangent Laplacian L (with ∇A = L·x), the lumped (barycentric) mass,
the mean-curvature normal, the smallest angle, and the curvature κ_i = ∇A_i·∇V_i/|∇V_i|²
(the sum of principal curvatures: 2/R on a sphere), which is far more even on a faceted mesh
than the cotangent curvature |∇A_i|/(vertex area).
"""

import weakref

import numpy as np
import scipy.sparse as sp

from tifluid.kernels import runtime
from tifluid.kernels.runtime import ti
from tifluid.geometry.meshes import vertex_normals  # noqa: F401  (surface.vertex_normals, as the models call it)

nd = ti.types.ndarray()


def _started():
    if runtime.current_arch() is None:
        runtime.init()


@ti.func
def _row(x: ti.template(), i):
    return ti.Vector([x[i, 0], x[i, 1], x[i, 2]])


@ti.kernel
def _face_terms(x: nd, faces: nd, face_droplet: nd, origins: nd, area: nd, volume: nd):
    for f in range(faces.shape[0]):
        o = _row(origins, face_droplet[f])
        a, b, c = _row(x, faces[f, 0]) - o, _row(x, faces[f, 1]) - o, _row(x, faces[f, 2]) - o
        area[f] = 0.5 * (b - a).cross(c - a).norm()
        volume[f] = a.dot(b.cross(c)) / 6


@ti.kernel
def _vertex_gradients(x: nd, faces: nd, offsets: nd, vertex_faces: nd, corner: nd,
                      face_droplet: nd, origins: nd, grad_area: nd, grad_volume: nd):
    for i in range(x.shape[0]):
        ga = _row(x, i) * 0  # zero vectors of x's own dtype
        gv = ga
        for k in range(offsets[i], offsets[i + 1]):
            f, c = vertex_faces[k], corner[k]
            o = _row(origins, face_droplet[f])
            xi = _row(x, i) - o
            xj = _row(x, faces[f, (c + 1) % 3]) - o
            xk = _row(x, faces[f, (c + 2) % 3]) - o
            n = (xj - xi).cross(xk - xi)
            ga += 0.5 * n.normalized().cross(xk - xj)
            gv += xj.cross(xk) / 6
        for d in ti.static(range(3)):
            grad_area[i, d] = ga[d]
            grad_volume[i, d] = gv[d]


_cache = weakref.WeakKeyDictionary()


def _arrays(topology):
    """Contiguous int32 arrays a kernel reads, made once per Topology."""
    if topology not in _cache:
        offsets, vf, corner = topology.vertex_faces
        c = lambda a: np.ascontiguousarray(a, np.int32)
        _cache[topology] = dict(faces=c(topology.faces), offsets=c(offsets), vertex_faces=c(vf),
                                corner=c(corner), face_droplet=c(topology.face_droplet),
                                face_starts=np.array([a for a, _ in topology.face_ranges], np.intp))
    return _cache[topology]


def _origins(topology, origins, dtype):
    if origins is None:
        return np.zeros((topology.n_droplets, 3), dtype)
    return np.ascontiguousarray(np.broadcast_to(origins, (topology.n_droplets, 3)), dtype)


def face_areas_volumes(x, topology, origins=None):
    """Per-face area (F,) and signed volume (F,) in x's dtype (float32 or float64)."""
    _started()
    x = np.ascontiguousarray(x)
    t = _arrays(topology)
    area, volume = (np.empty(len(t["faces"]), x.dtype) for _ in range(2))
    _face_terms(x, t["faces"], t["face_droplet"], _origins(topology, origins, x.dtype), area, volume)
    return area, volume


def areas_volumes(x, topology, origins=None):
    """Per-droplet area (D,) and enclosed volume (D,) as float64, reduced in a fixed order."""
    area, volume = face_areas_volumes(x, topology, origins)
    starts = _arrays(topology)["face_starts"]
    return (np.add.reduceat(area.astype(np.float64), starts),
            np.add.reduceat(volume.astype(np.float64), starts))


def gradients(x, topology, origins=None):
    """(∇A, ∇V): (N, 3) each, in x's dtype; vertex i's rows are its own droplet's gradients."""
    _started()
    x = np.ascontiguousarray(x)
    t = _arrays(topology)
    ga, gv = np.empty_like(x), np.empty_like(x)
    _vertex_gradients(x, t["faces"], t["offsets"], t["vertex_faces"], t["corner"], t["face_droplet"],
                      _origins(topology, origins, x.dtype), ga, gv)
    return ga, gv


def curvature(grad_area, grad_volume):
    """κ_i = ∇A_i·∇V_i/|∇V_i|² (N,): the pressure-like sum of principal curvatures, 2/R on a sphere."""
    ga, gv = np.asarray(grad_area, np.float64), np.asarray(grad_volume, np.float64)
    return np.einsum("ij,ij->i", ga, gv) / np.einsum("ij,ij->i", gv, gv)


# ---------------------------------------------------------------- numpy / scipy


def _cotangents(x, faces):
    """cot of the angle at each corner (F, 3)."""
    tri = np.asarray(x, np.float64)[faces]
    out = np.empty(faces.shape, np.float64)
    for c in range(3):
        u, v = tri[:, (c + 1) % 3] - tri[:, c], tri[:, (c + 2) % 3] - tri[:, c]
        out[:, c] = np.einsum("ij,ij->i", u, v) / np.linalg.norm(np.cross(u, v), axis=1)
    return out


def cotangent_laplacian(x, faces) -> sp.csr_matrix:
    """L (N, N), symmetric positive semi-definite, rows summing to 0, with ∇A = L·x:
    L_ij = −½(cot α_ij + cot β_ij) for each edge ij (one cotangent on a boundary edge)."""
    faces = np.asarray(faces)
    n = len(x)
    cot = _cotangents(x, faces)
    i = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])  # edge opposite corner 0, 1, 2
    j = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    w = 0.5 * np.concatenate([cot[:, 0], cot[:, 1], cot[:, 2]])
    off = sp.coo_matrix((-w, (i, j)), shape=(n, n))
    off = (off + off.T).tocsr()
    return (off - sp.diags(np.asarray(off.sum(axis=1)).ravel())).tocsr()


def lumped_mass(x, faces) -> np.ndarray:
    """Barycentric vertex areas (N,): a third of each incident face's area; they sum to the area."""
    tri = np.asarray(x, np.float64)[faces]
    third = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 6
    return np.bincount(np.asarray(faces).ravel(), np.repeat(third, 3), minlength=len(x))


def mean_curvature_normal(x, faces) -> np.ndarray:
    """H·n̂ (N, 3) with H the mean curvature (1/R on a sphere, outward n̂): L·x / (2·mass)."""
    x = np.asarray(x, np.float64)
    return (cotangent_laplacian(x, faces) @ x) / (2 * lumped_mass(x, faces))[:, None]


def angles(x, faces) -> np.ndarray:
    """Interior angles (F, 3) in degrees, at corners 0, 1, 2."""
    return np.degrees(np.arctan2(1.0, _cotangents(x, faces)))


def min_angle(x, faces) -> float:
    """The smallest interior angle of any triangle, in degrees."""
    return float(angles(x, faces).min())


def _skew(v):
    """[v]× (..., 3, 3): [v]× u = v × u."""
    z = np.zeros(v.shape[:-1] + (3, 3))
    z[..., 0, 1], z[..., 0, 2], z[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    z[..., 1, 0], z[..., 2, 0], z[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return z


def lagrangian_hessian(x, faces, lam, origins=None) -> sp.csc_matrix:
    """The exact Hessian (3N, 3N) of Σ_f (A_f − lam_f·V_f), rows 3i + d; `lam` per face (F,),
    `origins` per face (F, 3) or None. For face (a, b, c) with n = (b − a) × (c − a):

        ∂n = [c − b]× ∂a − [c − a]× ∂b + [b − a]× ∂c = J ∂x
        H_A = ½ (Jᵀ (I − n̂n̂ᵀ) J / |n| + Q),  Q_ab = Q_bc = −[n̂]×,  Q_ac = [n̂]×  (Q_qp = Q_pqᵀ)
        H_V: ∂²V/∂a∂b = −[c]×/6, ∂²V/∂a∂c = [b]×/6, ∂²V/∂b∂c = −[a]×/6  (diagonal blocks 0)
    """
    tri = np.asarray(x, np.float64)[faces]
    if origins is not None:
        tri = tri - np.asarray(origins, np.float64)[:, None, :]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    length = np.linalg.norm(n, axis=1)
    nh = n / length[:, None]
    J = np.concatenate([_skew(c - b), -_skew(c - a), _skew(b - a)], axis=2)
    projector = np.eye(3) - nh[:, :, None] * nh[:, None, :]
    H = np.einsum("fki,fkl,flj->fij", J, projector, J) / length[:, None, None]
    S = _skew(nh)
    lam = np.asarray(lam, np.float64)[:, None, None]
    for p, q, sign, r in ((0, 1, -1, c), (0, 2, 1, b), (1, 2, -1, a)):
        block = sign * (S - lam * _skew(r) / 3)  # ½·Q − lam·H_V, the ½ of H_A folded in below
        H[:, 3 * p:3 * p + 3, 3 * q:3 * q + 3] += block
        H[:, 3 * q:3 * q + 3, 3 * p:3 * p + 3] += np.swapaxes(block, 1, 2)
    H *= 0.5
    idx = (3 * np.asarray(faces)[:, :, None] + np.arange(3)).reshape(-1, 9)
    rows = np.broadcast_to(idx[:, :, None], H.shape).ravel()
    cols = np.broadcast_to(idx[:, None, :], H.shape).ravel()
    return sp.coo_matrix((H.ravel(), (rows, cols)), shape=(3 * len(x),) * 2).tocsc()
