"""The boundary-element Dirichlet-to-Neumann map against harmonic polynomials on the unit sphere."""
import numpy as np
import pytest

from tifluid.kernels import runtime
from tifluid.geometry import meshes
from tifluid.core.errors import BadInput
from tifluid.core.topology import Topology

runtime.init("cpu")
from tifluid.kernels import bem  # noqa: E402


def solid_harmonics(x):
    """r^l Y_l (real, unnormalised) for l = 1..4: on the unit sphere ∂φ/∂n = l φ."""
    X, Y, Z = x.T
    r2 = (x * x).sum(1)
    return {1: Z + 0.3 * X,
            2: 3 * Z * Z - r2 + X * Y,
            3: Z * (5 * Z * Z - 3 * r2) + X * (X * X - 3 * Y * Y),
            4: 35 * Z**4 - 30 * Z * Z * r2 + 3 * r2 * r2 + X * Y * (X * X - Y * Y)}


def dtn_errors(subdivisions):
    v, f = meshes.icosphere(subdivisions)
    d = bem.DtN(Topology.of(f, len(v)))
    d.assemble(v)
    out = {}
    for l, phi in solid_harmonics(v).items():
        q = d.solve(phi)
        out[l] = np.linalg.norm(q - l * phi) / np.linalg.norm(l * phi)
    return out


@pytest.fixture(scope="module")
def errors():
    return {n: dtn_errors(s) for n, s in ((162, 2), (642, 3))}


def test_dtn_within_two_percent_at_642(errors):
    for l, e in errors[642].items():
        assert e <= 0.02, f"l={l}: {e:.4f}"


def test_dtn_error_falls_like_h_squared(errors):
    # h halves from 162 to 642 vertices: O(h²) gives 4x, O(h) only 2x
    for l in range(1, 5):
        assert errors[162][l] / errors[642][l] > 2.6, (l, errors[162][l], errors[642][l])


def interior_solid_angle(v, f, i):
    """The solid angle of the mesh's interior at convex vertex i, from its dihedral angles: the
    spherical polygon of its edge directions has area Σ dihedral − (m − 2)π."""
    fi = f[np.any(f == i, axis=1)]
    normals = np.cross(v[fi[:, 1]] - v[fi[:, 0]], v[fi[:, 2]] - v[fi[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    total = 0.0
    for a in range(len(fi)):
        for b in range(a + 1, len(fi)):
            if len(set(fi[a]) & set(fi[b])) == 2:      # the two faces share an edge at i
                total += np.pi - np.arccos(np.clip(normals[a] @ normals[b], -1, 1))
    return total - (len(fi) - 2) * np.pi


@pytest.mark.parametrize("far, tol", [(bem.FAR, 5e-5), (1e9, 5e-6)])
def test_jump_term_is_the_solid_angle(far, tol):
    # the edge-midpoint rule beyond FAR costs accuracy in Σ_j K_ij; 7 points everywhere (far=1e9) less
    v, f = meshes.icosphere(2)
    d = bem.DtN(Topology.of(f, len(v)), far=far)
    d.assemble(v)
    H = d.blocks[0]["H"]
    # c_i = H_ii − K_ii, and K_ii = 0 (every triangle at x_i is flat through it): c_i = H_ii
    for i in (0, 11, 12, 100, 161):
        expected = interior_solid_angle(v, f, i) / (4 * np.pi)
        assert abs(H[i, i] - expected) < tol, (i, H[i, i], expected)
        assert 0.4 < H[i, i] < 0.5
    np.testing.assert_allclose(H.sum(1), 0, atol=1e-12)   # a constant φ has no flux


def test_droplets_are_separate_interior_problems():
    v, f = meshes.icosphere(2)
    topo = Topology.join([(f, len(v)), (f, len(v))])
    x = np.vstack([v, v * 0.5 + [3.0, 0, 0]])
    phi = x[:, 2].copy()                                  # φ = z in both: q = n_z
    q = bem.DtN(topo)(x, phi)
    nz = np.r_[v[:, 2], v[:, 2]]
    assert np.linalg.norm(q - nz) / np.linalg.norm(nz) < 0.015


def test_warm_start_needs_fewer_iterations():
    v, f = meshes.icosphere(2)
    d = bem.DtN(Topology.of(f, len(v)))
    phi = solid_harmonics(v)[2]
    q = d(v, phi)
    cold = d.iterations
    d(v * 1.001, phi)                                     # a nearby geometry, warm-started
    assert d.iterations < cold
    np.testing.assert_allclose(d.q, q / 1.001, rtol=1e-6, atol=1e-8)


def test_refuses_meshes_above_the_limit():
    v, f = meshes.icosphere(5)                            # 10242 vertices
    with pytest.raises(BadInput, match=str(bem.MAX_VERTICES)):
        bem.DtN(Topology.of(f, len(v)))


def test_fast_far_field_agrees_with_seven_points_everywhere():
    # the edge-midpoint far field, the near faces found through clusters, and the lagged LU, against
    # the 7-point rule on every triangle (far=1e9) solved directly, on a squashed, twisted sphere
    # whose faces are shuffled (so the clusters are not the mesh's own face order)
    v, f = meshes.icosphere(2)
    f = f[np.random.default_rng(1).permutation(len(f))]
    x = v * [1.0, 0.8, 0.6]
    x[:, 0] += 0.3 * x[:, 2] ** 2
    phi = solid_harmonics(x)[3]
    d = bem.DtN(Topology.of(f, len(x)))
    q = d(x, phi)
    q = d(x * 1.0001, phi) * 1.0001           # second solve: the lagged LU preconditions it
    ref = bem.DtN(Topology.of(f, len(x)), far=1e9)
    ref.assemble(x)
    S, H = ref.blocks[0]["S"], ref.blocks[0]["H"]
    expected = np.linalg.solve(S, H @ phi)
    assert np.linalg.norm(q - expected) / np.linalg.norm(expected) < 5e-4   # 2.5e-4; 8e-4 with far = 2
