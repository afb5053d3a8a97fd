"""SurfaceTension against the sphere, Surface Evolver and its own volume constraint."""
import numpy as np
import pytest

from tifluid.io import evolver
from tifluid.geometry import meshes
from tifluid.geometry import metrics
from tifluid.models.tension.minimiser import SurfaceTension
from tifluid.core.scene import Droplet, Scene
from tifluid.core.state import State
from tifluid.core.topology import Topology
from tifluid.surgery.upkeep import Upkeep


def _blob():
    v, f = meshes.icosphere(2)
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    bumps = sum(0.6 * np.maximum(0, u @ np.array(d, float)) ** 8
                for d in ([1, 0, 0], [0, 1, 0], [0, 0, -1], [-0.6, -0.6, 0.5]))
    return u * (1 + bumps)[:, None], f


def _relax(parts, dtype="f64", upkeep=None, max_steps=60):
    top = Topology.join([(f, len(v)) for v, f in parts])
    volumes = [meshes.signed_volume(v, f) for v, f in parts]
    scene = Scene(top, tuple(Droplet(i, vol) for i, vol in enumerate(volumes)))
    state = State(np.vstack([v for v, _ in parts]))
    model = SurfaceTension(scene, dtype=dtype, upkeep=upkeep)
    while not model.converged and state.step < max_steps:
        model.step(state)
    return model, state, np.array(volumes)


STARTS = {"uv": lambda: meshes.uv_sphere(16, 16), "octasphere": lambda: meshes.octasphere(3),
          "cube": lambda: meshes.box(2), "ellipsoid": lambda: meshes.ellipsoid(1, 1, 2, 2), "blob": _blob}


@pytest.mark.parametrize("name", sorted(STARTS))
def test_every_start_converges_round_at_its_volume(name):
    v, f = STARTS[name]()
    model, state, volume = _relax([(v, f)])
    assert model.converged
    m = metrics.shape_metrics(state.x, f)
    assert m["axis_ratio"] <= 1.005
    assert abs(m["volume"] / volume[0] - 1) <= 1e-9
    if name == "uv":
        assert m["pole_ratio"] <= 1.005
    if name == "octasphere":
        assert m["radius_deviation"] <= 0.005
    # above the round sphere of that volume, by no more than the faceting
    (excess,) = model.metrics(state)["area_excess"]  # one droplet
    assert 0 < excess < 0.02


@pytest.mark.parametrize("name", ["octasphere", "blob"])
def test_f32_keeps_volume(name):
    v, f = STARTS[name]()
    model, state, volume = _relax([(v, f)], dtype="f32")
    assert model.converged
    assert abs(meshes.signed_volume(state.x, f) / volume[0] - 1) <= 1e-5
    assert metrics.shape_metrics(state.x, f)["axis_ratio"] <= 1.005


def test_two_droplets_keep_their_own_volumes():
    a = meshes.ellipsoid(1, 1, 2, 2)
    b = meshes.box(2)
    b = (b[0] * 0.5 + [4.0, 0, 0], b[1])
    model, state, volume = _relax([a, b])
    assert model.converged
    top = model.topology
    for d in range(2):
        x, f = top.droplet_mesh(d, state.x)
        assert abs(meshes.signed_volume(x, f) / volume[d] - 1) <= 1e-9
        assert metrics.shape_metrics(x, f)["axis_ratio"] <= 1.005


def test_bit_reproducible():
    v, f = meshes.octasphere(2)
    runs = [_relax([(v, f)], max_steps=5)[1].x for _ in range(2)]
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.skipif(not evolver.available(), reason="Surface Evolver (evolver) not installed")
@pytest.mark.parametrize("name", ["uv", "cube"])
def test_area_agrees_with_surface_evolver_at_fixed_topology(name):
    v, f = STARTS[name]()
    _, state, _ = _relax([(v, f)], upkeep=Upkeep.off())
    theirs = evolver.minimise(v, f, iterations=3000)  # conjugate gradient, fixed topology
    assert theirs is not None
    ours, reference = metrics.surface_area(state.x, f), metrics.surface_area(theirs, f)
    assert abs(ours / reference - 1) <= 1e-4
