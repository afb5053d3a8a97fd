"""Discrete differential operators on a triangle mesh, plain numpy and scipy.sparse: the cotangent
Laplacian L (with ∇A = L·x), the lumped (barycentric) mass, the mean-curvature normal, the
curvature κ_i = ∇A_i·∇V_i/|∇V_i|² (the sum of principal curvatures: 2/R on a sphere, far more
even on a faceted mesh than the cotangent curvature |∇A_i|/(vertex area)), the surface gradient of
a piecewise-linear function, the umbrella step, and the exact Hessian of A − λV.

gpytoolbox has the first two (`cotangent_laplacian`, `massmatrix(type="barycentric")`, the same
sign convention: L positive semi-definite). They are not used: gpytoolbox builds both from squared
edge lengths (cotangents (b² + c² − a²)/4A, areas by Kahan's formula on unsorted lengths), which
agrees with the cross products here to 1e-16 on well-shaped meshes but loses digits on slivers,
as 1/sin² of the small angle: 1e-13 at 1°, 1e-9 at 0.006°, 3e-5 at 6e-5°, where these stay at
round-off; a mesh a model is still repairing has such triangles.
"""
import numpy as np
import scipy.sparse as sp

from tifluid.geometry.faces import cotangents, face_areas, face_normals_unnormalised, triangle_normals
from tifluid.geometry.vectors import cross_matrix


def vertex_adjacency(n: int, edge_list) -> sp.csr_matrix:
    """(n, n) the symmetric 0/1 adjacency matrix of the undirected `edge_list` (E, 2), as float64."""
    e = np.asarray(edge_list)
    return sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), (n, n)).tocsr()


def cotangent_laplacian(x, faces) -> sp.csr_matrix:
    """L (N, N), symmetric positive semi-definite, rows summing to 0, with ∇A = L·x:
    L_ij = −½(cot α_ij + cot β_ij) for each edge ij (one cotangent on a boundary edge)."""
    # not gpytoolbox.cotangent_laplacian: from edge lengths it loses digits on slivers (module docstring)
    faces = np.asarray(faces)
    n = len(x)
    cot = cotangents(x, faces)
    i = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])  # edge opposite corner 0, 1, 2
    j = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    w = 0.5 * np.concatenate([cot[:, 0], cot[:, 1], cot[:, 2]])
    off = sp.coo_matrix((-w, (i, j)), shape=(n, n))
    off = (off + off.T).tocsr()
    return (off - sp.diags(np.asarray(off.sum(axis=1)).ravel())).tocsr()


def lumped_mass(x, faces) -> np.ndarray:
    """Barycentric vertex areas (N,): a third of each incident face's area; they sum to the area."""
    third = face_areas(x, faces) / 3  # not gpytoolbox.massmatrix: Kahan's area, unsorted, on slivers
    return np.bincount(np.asarray(faces).ravel(), np.repeat(third, 3), minlength=len(x))


def mean_curvature_normal(x, faces) -> np.ndarray:
    """H·n̂ (N, 3) with H the mean curvature (1/R on a sphere, outward n̂): L·x / (2·mass)."""
    x = np.asarray(x, np.float64)
    return (cotangent_laplacian(x, faces) @ x) / (2 * lumped_mass(x, faces))[:, None]


def curvature(grad_area, grad_volume) -> np.ndarray:
    """κ_i = ∇A_i·∇V_i/|∇V_i|² (N,): the pressure-like sum of principal curvatures, 2/R on a sphere."""
    ga, gv = np.asarray(grad_area, np.float64), np.asarray(grad_volume, np.float64)
    return np.einsum("ij,ij->i", ga, gv) / np.einsum("ij,ij->i", gv, gv)


def surface_gradient(x, faces, phi) -> np.ndarray:
    """(N, 3) ∇_s φ of the piecewise-linear φ: the area-weighted mean of the incident faces'
    gradients ∇φ_f = n̂ × Σ_k φ_k e_k / 2A (e_k the edge opposite corner k)."""
    x, faces = np.asarray(x, float), np.asarray(faces, np.int64)
    a, b, c = (x[faces[:, k]] for k in range(3))
    n2 = face_normals_unnormalised(x, faces)                     # 2A n̂
    area2 = np.linalg.norm(n2, axis=1, keepdims=True)
    p = phi[faces]
    edges = p[:, :1] * (c - b) + p[:, 1:2] * (a - c) + p[:, 2:] * (b - a)
    grad = np.cross(n2 / area2, edges) / area2
    total, weight = np.zeros_like(x), np.zeros(len(x))
    for k in range(3):
        np.add.at(total, faces[:, k], grad * area2)
        np.add.at(weight, faces[:, k], area2[:, 0])
    return total / weight[:, None]


def umbrella(x, edge_list) -> np.ndarray:
    """(N, 3) the mean of each vertex's neighbours minus the vertex, over the unique edges (E, 2)."""
    e = np.asarray(edge_list)
    n = len(x)
    total = np.zeros((n, 3))
    count = np.bincount(e.ravel(), minlength=n).astype(np.float64)
    for a, b in ((0, 1), (1, 0)):
        np.add.at(total, e[:, a], x[e[:, b]])
    return total / np.maximum(count, 1)[:, None] - x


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
    n = triangle_normals(a, b, c)
    length = np.linalg.norm(n, axis=1)
    nh = n / length[:, None]
    J = np.concatenate([cross_matrix(c - b), -cross_matrix(c - a), cross_matrix(b - a)], axis=2)
    projector = np.eye(3) - nh[:, :, None] * nh[:, None, :]
    H = np.einsum("fki,fkl,flj->fij", J, projector, J) / length[:, None, None]
    S = cross_matrix(nh)
    lam = np.asarray(lam, np.float64)[:, None, None]
    for p, q, sign, r in ((0, 1, -1, c), (0, 2, 1, b), (1, 2, -1, a)):
        block = sign * (S - lam * cross_matrix(r) / 3)  # ½·Q − lam·H_V, the ½ of H_A folded in below
        H[:, 3 * p:3 * p + 3, 3 * q:3 * q + 3] += block
        H[:, 3 * q:3 * q + 3, 3 * p:3 * p + 3] += np.swapaxes(block, 1, 2)
    H *= 0.5
    idx = (3 * np.asarray(faces)[:, :, None] + np.arange(3)).reshape(-1, 9)
    rows = np.broadcast_to(idx[:, :, None], H.shape).ravel()
    cols = np.broadcast_to(idx[:, None, :], H.shape).ravel()
    return sp.coo_matrix((H.ravel(), (rows, cols)), shape=(3 * len(x),) * 2).tocsc()
