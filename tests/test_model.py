"""Per-edge stiffness: the sparse bounded least-squares branch (above DENSE_NNLS_EDGES edges)
leaves the start force-free like the dense NNLS, and stable_scale keeps the spring Hessian
under the uniform model's bound (checked on the assembled Hessian's largest eigenvalue)."""
import numpy as np
import pytest

from tifluid.geometry import meshes
from tifluid.models.paper import constants as model


def net_force(p, edges, w, kg2):
    """Repulsion from every other vertex minus the per-edge springs, brute force in numpy."""
    d = p[:, None, :] - p[None, :, :]
    r2 = (d**2).sum(-1)
    np.fill_diagonal(r2, np.inf)
    force = kg2 * (d / r2[..., None]).sum(1)
    e = p[edges[:, 0]] - p[edges[:, 1]]
    pull = w[:, None] * e * np.linalg.norm(e, axis=1, keepdims=True)
    for k, (a, b) in enumerate(edges):
        force[a] -= pull[k]
        force[b] += pull[k]
    return force


@pytest.fixture(scope="module")
def football_start():
    v, f = meshes.normalised(*meshes.uv_sphere(16, 16), 1.0)
    return v, f, model.normalised(v, f).kg ** 2


def test_the_sparse_branch_matches_the_dense_solve(football_start, monkeypatch):
    v, f, kg2 = football_start
    edges = meshes.edges(f)
    p = model.onto_sphere_of_volume(v, f)
    dense = model.per_edge_inv_ke(v, f, kg2)
    monkeypatch.setattr(model, "DENSE_NNLS_EDGES", 0)  # the branch a mesh above 4000 edges takes
    sparse = model.per_edge_inv_ke(v, f, kg2)
    scale = np.abs(net_force(p, edges, np.zeros(len(edges)), kg2)).max()
    assert (sparse >= 0).all()
    assert np.abs(net_force(p, edges, dense, kg2)).max() < 1e-9 * scale
    assert np.abs(net_force(p, edges, sparse, kg2)).max() < 1e-4 * scale
    assert np.abs(sparse - dense).max() < 1e-3 * np.abs(dense).max()


def test_the_sparse_branch_above_4000_edges_is_force_free():
    v, f = meshes.normalised(*meshes.icosphere(4), 1.0)  # 7680 edges: past DENSE_NNLS_EDGES
    edges = meshes.edges(f)
    assert len(edges) > model.DENSE_NNLS_EDGES
    v = v * np.array([1.0, 1.0, 1.5])  # a stretched start, so the targets are not uniform
    kg2 = model.normalised(v, f).kg ** 2
    w = model.per_edge_inv_ke(v, f, kg2)
    p = model.onto_sphere_of_volume(v, f)
    scale = np.abs(net_force(p, edges, np.zeros(len(edges)), kg2)).max()
    assert (w >= 0).all() and np.abs(net_force(p, edges, w, kg2)).max() < 1e-4 * scale


def spring_hessian(p, edges, w):
    """The 3N x 3N Hessian of sum_e w_e |d_e|^3 / 3: per edge w (|d| I + d d^T / |d|)."""
    n = len(p)
    h = np.zeros((3 * n, 3 * n))
    for (a, b), we in zip(edges, w):
        d = p[a] - p[b]
        length = np.linalg.norm(d)
        k = we * (length * np.eye(3) + np.outer(d, d) / length)
        for i, j, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            h[3 * i:3 * i + 3, 3 * j:3 * j + 3] += sign * k
    return h


@pytest.mark.parametrize("sigma", [0.05, 0.02])
def test_stable_scale_holds_the_hessian_to_the_uniform_bound(football_start, sigma):
    v, f, kg2 = football_start
    edges = meshes.edges(f)
    w = model.per_edge_inv_ke(v, f, kg2)
    scale = model.stable_scale(v, f, w, sigma)
    h = spring_hessian(v, edges, w)
    top = np.linalg.eigvalsh(h)[-1]
    # each edge's block is at most 2 w l: H <= L (x) I for the graph Laplacian L with weights 2 w l,
    # whose Gershgorin bound is 2 max_i sum_{e at i} 2 w_e l_e
    loads = np.zeros(len(v))
    for (a, b), we, length in zip(edges, w, np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)):
        loads[a] += we * length
        loads[b] += we * length
    assert top <= 4 * loads.max() * (1 + 1e-12)
    assert 0 < scale <= 1
    assert top * scale <= 24 * sigma * (1 + 1e-9)  # no stiffer than the uniform model on a degree-6 vertex
    if scale < 1:  # and no slower than it needs to be
        assert 4 * loads.max() * scale == pytest.approx(24 * sigma, rel=1e-9)
