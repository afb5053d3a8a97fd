"""tifluid.kernels.surface and tifluid.geometry.operators against numpy finite differences, numpy
transcriptions, gpytoolbox and the sphere."""
import numpy as np
import pytest

from tifluid.geometry import meshes
from tifluid.geometry import metrics
from tifluid.geometry import operators
from tifluid.geometry.faces import angles, cotangents, min_angle
from tifluid.kernels import surface
from tifluid.core.topology import Topology


def _bumpy(subdivisions=1, seed=0):
    v, f = meshes.icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    return v * (1 + 0.15 * rng.random((len(v), 1))) + 0.05 * rng.standard_normal(v.shape), f


def _area(x, f):
    return metrics.surface_area(x, f)


def _volume(x, f):
    return meshes.signed_volume(x, f)


def _finite_difference(func, x, f, h=1e-6):
    g = np.zeros_like(x)
    for i in range(len(x)):
        for d in range(3):
            up, down = x.copy(), x.copy()
            up[i, d] += h
            down[i, d] -= h
            g[i, d] = (func(up, f) - func(down, f)) / (2 * h)
    return g


def test_gradients_match_finite_differences():
    x, f = _bumpy()
    ga, gv = surface.gradients(x, Topology.of(f))
    np.testing.assert_allclose(ga, _finite_difference(_area, x, f), atol=1e-7)
    np.testing.assert_allclose(gv, _finite_difference(_volume, x, f), atol=1e-7)


def test_areas_and_volumes_per_droplet():
    (x1, f1), (x2, f2) = _bumpy(seed=1), meshes.octasphere(2)
    x2 = x2 * 0.5 + [3.0, 0, 0]
    top = Topology.join([(f1, len(x1)), (f2, len(x2))])
    x = np.vstack([x1, x2])
    area, volume = surface.areas_volumes(x, top)
    np.testing.assert_allclose(area, [_area(x1, f1), _area(x2, f2)], rtol=1e-13)
    np.testing.assert_allclose(volume, [_volume(x1, f1), _volume(x2, f2)], rtol=1e-13)
    # each droplet's gradient rows are its own: compare with the droplet alone
    ga, gv = surface.gradients(x, top)
    ga2, gv2 = surface.gradients(x2, Topology.of(f2))
    np.testing.assert_allclose(ga[len(x1):], ga2, atol=1e-14)
    np.testing.assert_allclose(gv[len(x1):], gv2, atol=1e-14)


def test_origin_moves_volume_of_open_mesh_only():
    x, f = _bumpy()
    top = Topology.of(f)
    _, v0 = surface.areas_volumes(x, top)
    _, v1 = surface.areas_volumes(x, top, origins=[[0.3, -0.2, 0.5]])
    np.testing.assert_allclose(v1, v0, rtol=1e-13)
    g0, g1 = surface.gradients(x, top)[1], surface.gradients(x, top, origins=[[0.3, -0.2, 0.5]])[1]
    np.testing.assert_allclose(g1, g0, atol=1e-13)


def test_bit_reproducible_and_f32_close():
    x, f = meshes.icosphere(3)
    top = Topology.of(f)
    a = surface.gradients(x, top)
    b = surface.gradients(x.copy(), top)
    assert all(np.array_equal(p, q) for p, q in zip(a, b))
    a32 = surface.gradients(x.astype(np.float32), top)
    assert a32[0].dtype == np.float32
    np.testing.assert_allclose(a32[0], a[0], atol=1e-6)
    np.testing.assert_allclose(surface.areas_volumes(x.astype(np.float32), top)[1],
                               surface.areas_volumes(x, top)[1], rtol=1e-6)


def test_cotangent_laplacian_is_area_gradient():
    x, f = _bumpy(seed=2)
    L = operators.cotangent_laplacian(x, f)
    np.testing.assert_allclose(L @ x, _finite_difference(_area, x, f), atol=1e-7)
    assert abs(L - L.T).max() < 1e-14
    np.testing.assert_allclose(np.asarray(L.sum(axis=1)).ravel(), 0, atol=1e-13)


def test_lumped_mass_sums_to_area():
    x, f = _bumpy(seed=3)
    m = operators.lumped_mass(x, f)
    assert m.min() > 0
    assert m.sum() == pytest.approx(_area(x, f), rel=1e-13)


def test_sphere_curvatures():
    x, f = meshes.icosphere(4)
    ga, gv = surface.gradients(x, Topology.of(f))
    kappa = operators.curvature(ga, gv)
    assert np.median(kappa) == pytest.approx(2.0, rel=0.01)  # 2/R, R = 1
    H = np.linalg.norm(operators.mean_curvature_normal(x, f), axis=1)
    assert np.median(H) == pytest.approx(1.0, rel=0.01)
    # H·n points outward on a sphere
    assert (np.einsum("ij,ij->i", operators.mean_curvature_normal(x, f), x) > 0).all()


def test_angles():
    x = np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0, -1, 0]], float)
    f = np.array([[0, 1, 2], [0, 3, 1]])
    a = angles(x, f)
    np.testing.assert_allclose(a[0], 60, atol=1e-12)
    np.testing.assert_allclose(np.sort(a[1]), [45, 45, 90], atol=1e-12)
    assert min_angle(x, f) == pytest.approx(45)


def test_lagrangian_hessian_matches_finite_differences():
    x, f = _bumpy(subdivisions=0, seed=4)
    lam, origin = 0.7, np.array([0.1, -0.2, 0.3])
    H = operators.lagrangian_hessian(x, f, np.full(len(f), lam), np.tile(origin, (len(f), 1))).toarray()

    top = Topology.of(f)

    def gradient(flat):  # the kernels' gradients, checked against finite differences above
        ga, gv = surface.gradients(flat.reshape(-1, 3), top, origins=[origin])
        return (ga - lam * gv).ravel()

    h, flat = 1e-5, x.ravel()
    numeric = np.stack([(gradient(flat + h * e) - gradient(flat - h * e)) / (2 * h) for e in np.eye(len(flat))], 1)
    np.testing.assert_allclose(H, numeric, atol=1e-8)
    np.testing.assert_allclose(H, H.T, atol=1e-14)


def test_operators_agree_with_gpytoolbox_on_well_shaped_meshes():
    """gpytoolbox's cotangent Laplacian and barycentric mass (same sign convention) agree to
    round-off where the triangles are well shaped; operators keeps its own (see its docstring)."""
    import gpytoolbox

    for x, f in (meshes.icosphere(3), meshes.uv_sphere(16, 16), meshes.spherical_cap(60.0), _bumpy(2, seed=5)):
        L = operators.cotangent_laplacian(x, f)
        assert abs(L - gpytoolbox.cotangent_laplacian(x, f)).max() <= 1e-14 * abs(L).max()
        m = operators.lumped_mass(x, f)
        np.testing.assert_allclose(gpytoolbox.massmatrix(x, f, type="barycentric").diagonal(), m, rtol=1e-14)


def test_cotangents_hold_on_slivers():
    """A sliver of angle atan(ε) at corner 0: cot = 1/ε and the area ε/2 to round-off, where a
    formula from edge lengths loses digits as 1/ε²."""
    for eps in (1e-3, 1e-6, 1e-9):
        x, f = np.array([[0, 0, 0], [1, 0, 0], [1, eps, 0]], float), np.array([[0, 1, 2]])
        assert cotangents(x, f)[0, 0] == pytest.approx(1 / eps, rel=1e-14)
        assert operators.lumped_mass(x, f).sum() == pytest.approx(eps / 2, rel=1e-14)
