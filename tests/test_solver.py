"""The Taichi solver against a plain numpy transcription of the paper's Figure 2."""
import numpy as np
import pytest

from tifluid import Simulation
from tifluid.geometry import meshes
from tifluid.models.paper import constants as model


def paper_step(pos, edges, kg, ke, maxdisp, box):
    """Figure 2, literally: repulsion from all others, attraction along edges, capped move, clamp."""
    disp = np.zeros_like(pos)
    for v in range(len(pos)):
        delta = pos[v] - np.delete(pos, v, axis=0)
        dist = np.linalg.norm(delta, axis=1, keepdims=True)
        disp[v] = (delta / dist * (kg**2 / dist)).sum(axis=0)
    for a, b in edges:
        delta = pos[a] - pos[b]
        dist = np.linalg.norm(delta)
        disp[a] -= delta / dist * (dist**2 / ke)
        disp[b] += delta / dist * (dist**2 / ke)
    length = np.linalg.norm(disp, axis=1, keepdims=True)
    pos = pos + disp / length * np.minimum(length, maxdisp)
    half = np.asarray(box) / 2
    return np.clip(pos, -half, half)


def perturbed_octasphere():
    v, f = meshes.octasphere(2)
    rng = np.random.default_rng(7)
    return v + rng.normal(scale=0.05, size=v.shape), f


CASES = {
    "icosphere": lambda: meshes.icosphere(2),
    "uv_sphere": lambda: meshes.uv_sphere(8, 10),
    "perturbed": perturbed_octasphere,
}


@pytest.mark.parametrize("mesh", CASES)
@pytest.mark.parametrize("dtype,tol", [("f64", 1e-9), ("f32", 1e-4)])
def test_matches_numpy_reference_step_by_step(mesh, dtype, tol):
    v, f = CASES[mesh]()
    c = model.normalised(v, f, sigma=0.3, mu=0.2)  # above the stability limit: the cap engages
    box = (1.9, 1.9, 1.85)  # smaller than the droplet: clamping happens
    sim = Simulation(v, f, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp, box=box, dtype=dtype)
    edges = meshes.edges(f)
    clamped = 0
    for _ in range(4):
        before = sim.vertices
        expected = paper_step(before, edges, c.kg, c.ke, c.maxdisp, box)
        sim.step()
        got = sim.vertices
        clamped += int((np.abs(expected) >= np.asarray(box) / 2 - 1e-12).any(axis=1).sum())
        scale = np.abs(expected - before).max()
        assert np.abs(got - expected).max() <= tol * max(scale, 1e-300) + tol * 1e-3 * (dtype == "f32")
    assert clamped > 0
    sim.close()


def test_f64_trajectory_matches_reference_over_many_steps():
    v, f = meshes.icosphere(1)
    c = model.normalised(v, f)
    sim = Simulation(v, f, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp, dtype="f64")
    pos, edges = v.copy(), meshes.edges(f)
    for _ in range(30):
        pos = paper_step(pos, edges, c.kg, c.ke, c.maxdisp, sim.box)
    sim.step(30)
    assert np.abs(sim.vertices - pos).max() < 1e-9 * np.abs(pos).max()


def test_virial_identity_at_convergence():
    v, f = meshes.icosphere(2)
    c = model.normalised(v, f, sigma=0.08)
    sim = Simulation(v, f, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp, dtype="f64")
    sim.step(1500)
    x = sim.vertices
    n = len(x)
    lengths = meshes.edge_lengths(x, f)
    assert np.sum(lengths**3) / (c.kg**2 * c.ke * n * (n - 1) / 2) == pytest.approx(1.0, abs=1e-3)
    before = sim.vertices
    sim.step()
    assert np.abs(sim.vertices - before).max() < 1e-6 * model.edge_scale(x, f)  # converged, not capped


def test_several_simulations_coexist():
    (v1, f1), (v2, f2) = meshes.icosphere(1), meshes.uv_sphere(6, 8)
    a = Simulation(v1, f1, kg=0.05, ke=2.0, maxdisp=0.05, dtype="f64")
    b = Simulation(v2, f2, kg=0.05, ke=2.0, maxdisp=0.05, dtype="f32")
    a.step(3)
    b.step(2)
    alone = Simulation(v1, f1, kg=0.05, ke=2.0, maxdisp=0.05, dtype="f64")
    alone.step(3)
    assert a.vertices.shape == (42, 3) and b.vertices.shape == (50, 3)
    np.testing.assert_array_equal(a.vertices, alone.vertices)
    for s in (a, b, alone):
        s.close()


def test_rerun_is_bit_identical():
    v, f = meshes.octasphere(2)
    c = model.normalised(v, f)
    runs = []
    for _ in range(2):
        sim = Simulation(v, f, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp)
        sim.step(20)
        runs.append(sim.vertices)
        sim.close()
    assert runs[0].tobytes() == runs[1].tobytes()


def test_per_edge_stiffness_makes_the_start_force_free():
    v, f = meshes.uv_sphere(8, 8)
    c = model.normalised(v, f)
    w = model.per_edge_inv_ke(v, f, c.kg**2, project=False)
    assert (w >= 0).all()
    e = meshes.edges(f)
    d = v[e[:, 0]] - v[e[:, 1]]
    pull = np.zeros_like(v)
    np.add.at(pull, e[:, 0], d * (np.linalg.norm(d, axis=1) * w)[:, None])
    np.add.at(pull, e[:, 1], -d * (np.linalg.norm(d, axis=1) * w)[:, None])
    push = model.repulsion_numpy(v, c.kg**2)
    assert np.abs(push - pull).max() < 1e-6 * np.abs(push).max()


def test_divergence_is_reported_with_its_step():
    from tifluid.core.errors import Diverged

    v, f = meshes.icosphere(1)
    sim = Simulation(v, f, kg=1e30, ke=1.0, maxdisp=0.1, box=(1e9,) * 3)
    with pytest.raises(Diverged) as info:
        sim.step(5)
    assert info.value.step == 1


def test_new_constants_match_a_fresh_simulation_bit_for_bit():
    v, f = meshes.icosphere(1)
    live = Simulation(v, f, kg=0.05, ke=2.0, maxdisp=0.05)
    live.step(3)
    live.set_vertices(v)  # reset, as the viewer does
    live.set_constants(kg=0.04, ke=3.0, maxdisp=0.04)
    live.step_count = 0
    fresh = Simulation(v, f, kg=0.04, ke=3.0, maxdisp=0.04)
    live.step(5)
    fresh.step(5)
    assert live.vertices.tobytes() == fresh.vertices.tobytes()


def test_a_closed_simulation_refuses_use_instead_of_crashing():
    v, f = meshes.icosphere(0)
    sim = Simulation(v, f, kg=0.1, ke=1.0, maxdisp=0.1)
    sim.close()
    with pytest.raises(RuntimeError, match="closed"):
        sim.step()
    with pytest.raises(RuntimeError, match="closed"):
        sim.vertices


def test_taichi_is_not_restarted_under_live_simulations():
    from tifluid.kernels import runtime
    from tifluid.core.errors import BadInput

    v, f = meshes.icosphere(0)
    sim = Simulation(v, f, kg=0.1, ke=1.0, maxdisp=0.1)
    with pytest.raises(BadInput, match="already runs"):
        Simulation(v, f, kg=0.1, ke=1.0, maxdisp=0.1, threads=runtime.threads() + 1)
    sim.step()  # still alive
    sim.close()
