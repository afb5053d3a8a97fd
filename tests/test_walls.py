"""A drop on a wall (issue 15): the exact spherical cap, Surface Evolver, finite differences."""
import re
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tifluid.geometry import contact
from tifluid.io import evolver
from tifluid.geometry import meshes
from tifluid.core.errors import BadInput
from tifluid.models.tension.minimiser import SurfaceTension
from tifluid.models.tension.wetting import Wetting
from tifluid.core.scene import Droplet, Scene, Wall
from tifluid.core.state import State
from tifluid.core.topology import Topology

V = 2 * np.pi / 3  # R = 1 at 90°
ANGLES = (30, 60, 90, 120, 150)


def exact(theta):
    """(R, base radius, height) of the cap of angle θ and volume V, from V = πR³(2 − 3c + c³)/3."""
    c = np.cos(np.radians(theta))
    R = (3 * V / (np.pi * (2 - 3 * c + c**3))) ** (1 / 3)
    return R, R * np.sin(np.radians(theta)), R * (1 - c)


def start(theta, n):
    """The cap mesh, squeezed sideways and stretched up (volume 5% off): something to settle."""
    v, f = meshes.spherical_cap(theta, V, n_vertices=n)
    return v * [0.9, 0.9, 1.3], f


def settle(x, f, walls, max_steps=60, **kw):
    scene = Scene(Topology.of(f, len(x)), (Droplet(0, V),), tuple(walls))
    model, state = SurfaceTension(scene, **kw), State(np.array(x))
    while not model.converged and state.step < max_steps:
        model.step(state)
    return model, state, scene


def test_cap_mesh_is_an_open_disk_on_the_plane():
    for theta in ANGLES:
        v, f = meshes.spherical_cap(theta, V, n_vertices=500)
        top = Topology.of(f, len(v))
        (loop,) = top.boundary_loops
        assert len(v) - len(top.edges) + len(f) == 1  # a disk
        assert np.all(v[loop, 2] == 0) and np.all(np.delete(v[:, 2], loop) > 0)
        assert abs(meshes.signed_volume(v, f) / V - 1) < 1e-12  # outward, origin on the plane
        p = v[loop]
        assert np.cross(p, np.roll(p, -1, axis=0))[:, 2].sum() > 0  # counter-clockwise from +z
        R, a, _ = exact(theta)
        assert np.allclose(np.linalg.norm(v - [0, 0, -R * np.cos(np.radians(theta))], axis=1) / R, 1, atol=0.01)
        assert len(loop) >= 40 and abs(len(v) / 500 - 1) < 0.05


def _wetting(theta=120, n=300):
    v, f = meshes.spherical_cap(theta, V, n_vertices=n)
    x = meshes.on_plane(v * [1.1, 0.9, 1.0], [0.3, -0.2, 0.5], [1, 2, 2])
    wall = Wall((0.3, -0.2, 0.5), tuple(np.array([1, 2, 2]) / 3), theta)
    return Wetting(Scene(Topology.of(f, len(x)), (Droplet(0, V),), (wall,)), x), x


def test_wetted_area_gradient_and_hessian_match_finite_differences():
    wet, x = _wetting()
    (c,) = wet.contacts
    ge, _ = wet.gradients(x)
    H = wet.hessian(np.zeros(1)).toarray()
    rng = np.random.default_rng(0)
    for _ in range(5):
        d = rng.normal(size=x.shape)
        e = lambda y: wet.energies_volumes(y, 1)[0][0]  # −cosθ·A_wet
        fd = (e(x + 1e-6 * d) - e(x - 1e-6 * d)) / 2e-6
        assert fd == pytest.approx(np.sum(ge * d), rel=1e-7)
        fd2 = (wet.gradients(x + 1e-6 * d)[0] - wet.gradients(x - 1e-6 * d)[0]).ravel() / 2e-6
        assert np.allclose(H @ d.ravel(), fd2, atol=1e-7)
    # the shoelace area is the polygon's, by a brute triangle fan in the plane
    p = x[c.loop] - x[c.loop].mean(axis=0)
    fan = 0.5 * np.cross(p, np.roll(p, -1, axis=0)) @ c.normal
    assert wet.wetted_area(x, c) == pytest.approx(fan.sum(), rel=1e-13)
    assert wet.wetted_area(x, c) == pytest.approx(np.pi * 1.1 * 0.9 * exact(120)[1] ** 2, rel=0.02)


@pytest.mark.parametrize("theta", ANGLES)
def test_drop_settles_to_the_exact_cap(theta):
    x, f = start(theta, 800)
    model, state, scene = settle(x, f, [Wall((0, 0, 0), (0, 0, 1), theta)])
    assert model.converged
    m = model.metrics(state)
    R, a, h = exact(theta)
    (loop,) = scene.topology.boundary_loops
    assert np.abs(state.x[loop, 2]).max() < 1e-12  # the line stayed on the wall
    assert abs(m["volume_drift"][0]) <= 1e-9
    assert abs(m["wall0_cap_height"][0] / h - 1) <= 2e-3
    assert abs(m["wall0_base_radius"][0] / a - 1) <= (1e-2 if theta == 150 else 3e-3)
    assert len(loop) >= 40
    error = np.abs(contact.contact_angles(state.x, f, loop, (0, 0, 1)) - theta)
    mean, worst = (2.0, 3.0) if theta == 150 else (0.75, 1.5)
    assert error.mean() <= mean and error.max() <= worst
    assert 0 < m["area_excess"][0] < 2e-3  # above the exact cap's energy, by the faceting


def test_a_tilted_wall_gives_the_same_drop():
    theta, point, normal = 120, np.array([0.4, -1.0, 2.0]), np.array([2.0, -1.0, 2.0]) / 3
    x, f = start(theta, 500)
    flat = settle(x, f, [Wall((0, 0, 0), (0, 0, 1), theta)])
    tilted = settle(meshes.on_plane(x, point, normal), f,
                    [Wall((0, 0, 5.0), (1, 0, 0), 90), Wall(tuple(point), tuple(normal), theta)])
    mf, mt = flat[0].metrics(flat[1]), tilted[0].metrics(tilted[1])
    assert mt["energy"] == pytest.approx(mf["energy"], rel=1e-9)
    for key in ("wetted_area", "cap_height", "base_radius", "contact_angle"):
        assert mt[f"wall1_{key}"][0] == pytest.approx(mf[f"wall0_{key}"][0], rel=1e-6)
    assert np.isnan(mt["wall0_wetted_area"][0])  # the drop is not on the other wall


def test_an_open_drop_off_every_wall_is_refused():
    v, f = meshes.spherical_cap(90, V, n_vertices=200)
    model = SurfaceTension(Scene(Topology.of(f, len(v)), (Droplet(0, V),), (Wall((0, 0, 0.5), (0, 0, 1)),)))
    with pytest.raises(BadInput, match="rim lies on no wall"):
        model.step(State(v))


def _evolver_energies(x, f, theta, iterations):
    """Evolver's energy of the datafile's start, and after `iterations` conjugate-gradient steps."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "drop.fe").write_text(evolver.wall_datafile(x, f, theta, V))
        (folder / "run.txt").write_text(f"print total_energy\nU\ng {iterations}\nprint total_energy\nquit 0\n")
        out = subprocess.run([evolver.COMMAND, "-x", "-i", "-f", "run.txt", "drop.fe"], cwd=folder, timeout=120,
                             stdin=subprocess.DEVNULL, capture_output=True, text=True).stdout
    return [float(e) for e in re.findall(r"print total_energy\s*\n\s*(\S+)", out)]


@pytest.mark.skipif(not evolver.available(), reason="Surface Evolver (evolver) is not installed")
@pytest.mark.parametrize("theta", (30, 90, 150))
def test_energy_agrees_with_surface_evolver(theta):
    x, f = start(theta, 650)
    model, state, _ = settle(x, f, [Wall((0, 0, 0), (0, 0, 1), theta)])
    before, after = _evolver_energies(x, f, theta, 300)
    scene = Scene(Topology.of(f, len(x)), (Droplet(0, V),), (Wall((0, 0, 0), (0, 0, 1), theta),))
    ours_before = SurfaceTension(scene).metrics(State(x))["energy"]
    assert ours_before == pytest.approx(before, rel=1e-12)  # the same functional, on the same mesh
    assert model.metrics(state)["energy"] == pytest.approx(after, rel=1e-3)


def test_a_bridge_between_two_plates_at_90_degrees_is_a_cylinder():
    """Two walls: a barrel between z = 0 and z = 1 settles to the cylinder of its volume, whose
    energy is its side 2πrD; each rim meets its plate at 90°."""
    v, f = meshes.tube(0.8, 1.0, rings=12, segments=40)
    v[:, :2] *= (1 + 0.15 * np.sin(np.pi * v[:, 2]))[:, None]
    walls = (Wall((0, 0, 0), (0, 0, 1), 90.0), Wall((0, 0, 1), (0, 0, -1), 90.0))
    top = Topology.of(f, len(v))
    # the barrel's volume, brute force: the mesh closed by a fan at each rim's centre
    caps = [np.stack([np.roll(loop, -1), loop, np.full(len(loop), len(v) + k)], axis=1)
            for k, loop in enumerate(top.boundary_loops)]
    closed = np.vstack([v, [v[loop].mean(axis=0) for loop in top.boundary_loops]])
    volume = meshes.signed_volume(closed, np.vstack([f, *caps]))
    scene = Scene(top, (Droplet(0, volume),), walls)
    model, state = SurfaceTension(scene), State(v)
    while not model.converged and state.step < 40:
        model.step(state)
    assert model.converged
    m = model.metrics(state)
    r = np.sqrt(volume / np.pi)
    radius = np.linalg.norm(state.x[:, :2], axis=1)
    assert abs(radius.mean() / r - 1) < 3e-3 and radius.std() / r < 1e-4  # 40-gon inscribed: +0.2%
    assert m["energy"] == pytest.approx(2 * np.pi * r, rel=2e-3)
    assert abs(m["volume_drift"][0]) <= 1e-9
    for k in (0, 1):
        assert abs(m[f"wall{k}_contact_angle"][0] - 90) < 0.5
        assert m[f"wall{k}_wetted_area"][0] == pytest.approx(np.pi * r**2, rel=5e-3)
