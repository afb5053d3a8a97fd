"""Barnes–Hut repulsion against the float64 direct sum (small N: the whole file runs in seconds)."""
import numpy as np
import pytest
import trimesh

from tifluid.kernels.runtime import init, ti

init("cpu")

from tifluid.kernels.barnes_hut import BarnesHutRepulsion, _far_field  # noqa: E402
from tifluid.models.paper.constants import repulsion_numpy as direct_repulsion_numpy  # noqa: E402

KG2 = 0.7


def rel_errors(f, ref):
    """(RMS relative error over all vertices, largest per-vertex relative error)."""
    rms = np.sqrt(((f - ref) ** 2).sum(1).mean() / (ref ** 2).sum(1).mean())
    worst = (np.linalg.norm(f - ref, axis=1) / np.linalg.norm(ref, axis=1)).max()
    return rms, worst


def bh_forces(points, dtype=ti.f32, **kw):
    """Run BarnesHutRepulsion once on points; return the forces as float64."""
    n = len(points)
    np_dtype = np.float32 if dtype == ti.f32 else np.float64
    pos, out = ti.Vector.field(3, dtype, shape=n), ti.Vector.field(3, dtype, shape=n)
    pos.from_numpy(points.astype(np_dtype))
    bh = BarnesHutRepulsion(n, dtype, **kw)
    try:
        bh.compute(pos, out, KG2)
        return out.to_numpy().astype(np.float64)
    finally:
        bh.close()


@pytest.fixture(scope="module")
def sphere():
    return np.asarray(trimesh.creation.icosphere(subdivisions=4, radius=1.0).vertices)  # 2562 vertices


@pytest.fixture(scope="module")
def cloud():
    return np.random.default_rng(12345).random((3000, 3)) * 2.0 - 1.0


@pytest.mark.parametrize("name", ["sphere", "cloud"])
def test_default_theta_within_1e3(name, request):
    p = request.getfixturevalue(name)
    rms, worst = rel_errors(bh_forces(p), direct_repulsion_numpy(p, KG2))
    assert rms <= 1e-3, (rms, worst)


@pytest.mark.parametrize("dtype, tol", [(ti.f64, 1e-10), (ti.f32, 1e-5)])
def test_theta_zero_is_the_direct_sum(sphere, dtype, tol):
    rms, worst = rel_errors(bh_forces(sphere, dtype, theta=0.0), direct_repulsion_numpy(sphere, KG2))
    assert rms <= tol and worst <= 10 * tol, (rms, worst)


def test_reruns_are_bit_identical_and_instances_coexist(sphere, cloud):
    fields = {}
    for p in (sphere, cloud):
        pos, out = ti.Vector.field(3, ti.f32, shape=len(p)), ti.Vector.field(3, ti.f32, shape=len(p))
        pos.from_numpy(p.astype(np.float32))
        fields[len(p)] = (BarnesHutRepulsion(len(p)), pos, out)
    first = {}
    for rep in range(2):  # interleave the two sizes
        for n, (bh, pos, out) in fields.items():
            bh.compute(pos, out, KG2)
            if rep == 0:
                first[n] = out.to_numpy()
            else:
                assert np.array_equal(out.to_numpy(), first[n])
    bh_small = fields[len(sphere)][0]
    bh_small.close()
    bh, pos, out = fields[len(cloud)]
    bh.compute(pos, out, KG2)  # still works after the other instance is gone
    assert np.array_equal(out.to_numpy(), first[len(cloud)])
    bh.close()


def test_duplicate_points(cloud):
    p = cloud[:800].copy()
    p[100:140] = p[7]  # 41 copies of one point: more than a leaf holds
    p[500] = p[501]
    ref = direct_repulsion_numpy(p, KG2)  # coincident pairs add 0
    exact = bh_forces(p, ti.f64, theta=0.0)
    assert np.isfinite(exact).all()
    assert np.allclose(exact, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
    approx = bh_forces(p)
    assert np.isfinite(approx).all()
    assert rel_errors(approx, ref)[0] <= 1e-3
    assert not bh_forces(np.zeros((50, 3))).any()  # all points in one place: no force, no NaN


def test_tree_outgrowing_its_first_allocation(cloud):
    # leaf_size=1 makes about 2n nodes, more than the n/4 allocated up front
    p = cloud[:500]
    rms, _ = rel_errors(bh_forces(p, ti.f64, theta=0.0, leaf_size=1), direct_repulsion_numpy(p, KG2))
    assert rms <= 1e-10
    rms, _ = rel_errors(bh_forces(p, ti.f64, leaf_size=1), direct_repulsion_numpy(p, KG2))
    assert rms <= 3e-3  # small leaves: more, smaller cells taken whole


def test_far_field_truncation_is_fifth_order():
    """Error of the cell expansion (up to octupole) of the ln r kernel falls as (b/r)^4 * m/r.

    Monopole-only would fall as r^-3, quadrupole as r^-4: a ratio ~32 per doubling of r checks
    the octupole term too.
    """
    cluster = np.random.default_rng(7).random((64, 3)) - 0.5  # b < 0.87
    bh = BarnesHutRepulsion(len(cluster), ti.f64, leaf_size=len(cluster))  # one cell: the root
    pos = ti.Vector.field(3, ti.f64, shape=len(cluster))
    pos.from_numpy(cluster)
    nodes = bh.build(pos)
    res = ti.Vector.field(3, ti.f64, shape=())
    mass = float(len(cluster))

    @ti.kernel
    def expand(target: ti.types.vector(3, ti.f64)):
        res[None] = _far_field(target - nodes.com[0], mass, nodes.quad[0], nodes.octu[0])

    direction = np.array([0.48, -0.6, 0.64])
    errors = []
    for dist in (8.0, 16.0, 32.0):
        target = dist * direction
        expand(ti.Vector(list(target)))
        d = target - cluster
        exact = (d / (d * d).sum(1, keepdims=True)).sum(0)
        errors.append(np.linalg.norm(res[None].to_numpy() - exact))
    bh.close()
    assert errors[0] / errors[1] > 24 and errors[1] / errors[2] > 24, errors
