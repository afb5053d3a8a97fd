"""The potential-flow liquid against Rayleigh's periods, Lamb's decay rate and the conservation laws.

Units γ = ρ = R = 1 (the model is in SI; these are SI numbers too). Periods are measured as twice
the time of the first turning point of the l-mode amplitude: a drop released from rest oscillates
symmetrically about it, and half a period is enough (the bench measures whole periods)."""
import numpy as np
import pytest

from tifluid.kernels import runtime
from tifluid.geometry import meshes
from tifluid.kernels import surface
from tifluid.core.errors import BadInput
from tifluid.core.scene import Droplet, Scene, Wall
from tifluid.core.state import State
from tifluid.core.topology import Topology

runtime.init("cpu")
from tifluid.models.liquid.flow import Liquid, equilibrium, lamb_decay_rate, mode_amplitudes, rayleigh_period  # noqa: E402

VOLUME = 4 * np.pi / 3


def scene_of(subdivisions, velocity=(0.0, 0.0, 0.0)):
    v, f = meshes.icosphere(subdivisions)
    return v, Scene(Topology.of(f, len(v)), (Droplet(0, VOLUME, velocity),))


def run(liquid, state, steps, every=1):
    rows = [liquid.metrics(state)]
    for k in range(steps):
        liquid.step(state)
        if (k + 1) % every == 0:
            rows.append(liquid.metrics(state))
    return {key: np.array([r[key] for r in rows]) for key in rows[0]}


def half_period_turn(t, a):
    """Time of the first minimum of a(t), by a parabola through the samples around it."""
    k = int(np.argmin(a))
    assert 3 <= k < len(a) - 3, "the minimum must lie inside the run"
    c = np.polyfit(t[k - 3:k + 4], a[k - 3:k + 4], 2)
    return -c[1] / (2 * c[0])


def measured_period(subdivisions, l, eps=0.03, **kwargs):
    v, scene = scene_of(subdivisions)
    liquid = Liquid(scene, surface_tension=1.0, density=1.0, **kwargs)
    state = liquid.initial_state(v, mode=l, amplitude=eps)
    T = rayleigh_period(l, 1.0, 1.0, 1.0)
    m = run(liquid, state, int(0.6 * T / liquid.dt))
    return 2 * half_period_turn(m["time"], m[f"mode_l{l}"]), T


def test_mode_amplitudes_are_the_legendre_coefficients():
    v, f = meshes.icosphere(4)
    for l in (2, 3):
        r = 1 + 0.03 * np.polynomial.legendre.legval(v[:, 2], [0] * l + [1])
        modes = mode_amplitudes(v * r[:, None] + [0.2, -0.1, 0.3], f)
        assert abs(modes[l] - 0.03) < 1e-3, modes
        assert abs(modes[5 - l]) < 1e-3, modes            # the other one sees nothing


def test_the_l4_and_l5_columns_read_a_pure_legendre_mode():
    # numpy's Legendre series as the reference shape; metrics() through the model, a mode_amplitudes() of all four
    v, f = meshes.icosphere(4)
    scene = Scene(Topology.of(f, len(v)), (Droplet(0, VOLUME, (0.0, 0.0, 0.0)),))
    liquid = Liquid(scene, surface_tension=1.0, density=1.0)
    for l in (4, 5):
        x = v * (1 + 0.02 * np.polynomial.legendre.legval(v[:, 2], [0] * l + [1]))[:, None]
        row = liquid.metrics(State(x, phi=np.zeros(len(v))))
        assert abs(row[f"mode_l{l}"] - 0.02) < 1e-3, row
        assert all(abs(row[f"mode_l{k}"]) < 1e-3 for k in (2, 3, 4, 5) if k != l), row


def test_rayleigh_period_l3_at_642():
    period, T = measured_period(3, 3)
    assert abs(period / T - 1) <= 0.015, period / T - 1


@pytest.mark.parametrize("follow", [0.0, 0.5])
def test_rayleigh_period_with_vertices_off_the_fluid(follow):
    """Vertices that follow only part of the tangential flow slide along the surface and leave the
    drop's motion alone: Rayleigh's l = 3 period still (the φ correction this takes is O(ε²) here:
    `test_normal_moving_vertices_carry_the_fluids_potential` is the test of that)."""
    period, T = measured_period(3, 3, follow=follow)
    assert abs(period / T - 1) <= 0.015, period / T - 1


def test_normal_moving_vertices_carry_the_fluids_potential():
    """One step with the vertices moving along the normal only (follow = 0) against one with them
    as fluid particles: the two meshes lie on one surface, and φ on them agrees (up to the gauge
    constant) where the Lagrangian φ is interpolated at the other's vertices; the correction w·u − |u|²
    it takes is over 5x what is left (measured 0.18 of it)."""
    from tifluid.surgery import flow_upkeep

    v, scene = scene_of(3)
    out = {}
    for follow in (1.0, 0.0):
        liquid = Liquid(scene, surface_tension=1.0, density=1.0, dt=0.01, follow=follow)
        state = liquid.initial_state(v, mode=3, amplitude=0.1, squeeze_mode=3, squeeze_speed=0.5)
        u = liquid.flow(state.x, state.phi)[1]
        w = liquid.mesh_velocity(state.x, u)
        liquid.step(state)
        out[follow] = state.x, state.phi, 0.01 * np.einsum("ij,ij->i", u - w, u)
    (x1, phi1, _), (x0, phi0, correction) = out[1.0], out[0.0]
    f = scene.topology.faces
    assert np.abs(flow_upkeep.on_smooth_surface(x1, f, x0) - x0).max() < 2e-4          # the same surface
    gap = phi0 - flow_upkeep.transferred(x1, f, phi1, x0)
    assert np.abs(gap - gap.mean()).max() < 0.3 * np.abs(correction).max()


def test_rayleigh_period_in_si_units():
    # a 2 cm water ball: T_2 = 0.74 s (the figure); 162 vertices, so a coarser tolerance
    v, f = meshes.icosphere(2)
    R = 0.02
    scene = Scene(Topology.of(f, len(v)), (Droplet(0, VOLUME * R**3),))
    liquid = Liquid(scene)                                # water by default
    T = rayleigh_period(2, 0.072, 1000.0, R)
    assert abs(T - 0.74) < 0.01
    state = liquid.initial_state(v * R, mode=2, amplitude=0.03)
    m = run(liquid, state, int(0.6 * T / liquid.dt))
    assert abs(2 * half_period_turn(m["time"], m["mode_l2"]) / T - 1) < 0.03


@pytest.fixture(scope="module")
def wobble():
    """An inviscid l = 2 drop, ε = 0.03, over one period at 642 vertices (5 periods are in the bench)."""
    v, scene = scene_of(3)
    liquid = Liquid(scene, surface_tension=1.0, density=1.0)
    rest_area = surface.areas_volumes(equilibrium(v, scene.topology, [VOLUME]), scene.topology)[0][0]
    state = liquid.initial_state(v, mode=2, amplitude=0.03)
    m = run(liquid, state, int(rayleigh_period(2, 1, 1, 1) / liquid.dt))
    return m, rest_area


def test_rayleigh_period_l2_at_642(wobble):
    m, _ = wobble
    T = rayleigh_period(2, 1.0, 1.0, 1.0)
    period = 2 * half_period_turn(m["time"], m["mode_l2"])
    assert abs(period / T - 1) <= 0.011, period / T - 1


def test_energy_is_kept(wobble):
    m, rest_area = wobble
    oscillation = m["energy_total"][0] - rest_area        # γ = 1
    drift = (m["energy_total"] - m["energy_total"][0]) / oscillation
    assert abs(drift[-1]) <= 0.02, drift[-1]
    assert np.abs(drift).max() <= 0.05, np.abs(drift).max()
    assert m["kinetic_energy"].max() > 0.8 * oscillation  # it really oscillates


def test_volume_is_kept_exactly(wobble):
    m, _ = wobble
    assert np.abs(m["volume"] / VOLUME - 1).max() <= 1e-9


@pytest.fixture(scope="module")
def resting():
    v, scene = scene_of(3)
    liquid = Liquid(scene, surface_tension=1.0, density=1.0)
    state = liquid.initial_state(v)
    x0 = state.x.copy()
    speeds = []
    for _ in range(60):
        q = liquid._solve(state.x, state.phi)
        speeds.append(np.linalg.norm(liquid.velocity(state.x, state.phi, q), axis=1).max())
        liquid.step(state)
    return x0, state, max(speeds), scene


def test_resting_sphere_stays_at_rest(resting):
    _, _, peak, _ = resting
    velocity_scale = np.sqrt(8.0)          # R ω_2 = √(l(l−1)(l+2)γ/(ρR)) for l = 2
    assert peak <= 1e-5 * velocity_scale, peak


def test_resting_centre_of_mass_stays(resting):
    x0, state, _, scene = resting
    from tifluid.models.liquid.flow import centroid
    f = scene.topology.faces
    assert np.linalg.norm(centroid(state.x, f) - centroid(x0, f)) <= 1e-6


def test_translation_is_uniform_and_undamped_by_viscosity():
    v, scene = scene_of(2, velocity=(0.1, 0.0, 0.0))
    liquid = Liquid(scene, surface_tension=1.0, density=1.0, viscosity=0.02)
    state = liquid.initial_state(v)
    m = run(liquid, state, 20)
    np.testing.assert_allclose(m["com_velocity_x"], 0.1, rtol=1e-3)
    assert np.abs(m["com_velocity_y"]).max() < 1e-6
    expected_ke = 0.5 * VOLUME * 0.1**2
    assert abs(m["kinetic_energy"][-1] / expected_ke - 1) < 0.03   # the l = 1 DtN error at 162 is 1.2%


def test_viscous_decay_at_lambs_rate():
    # the same drop with and without viscosity: the oscillation energy E − E_rest falls like e^{−2βt}
    # relative to the inviscid run (which cancels the mesh's own drift), read at half a period; 642
    # vertices (at 162 the cotangent Laplacian's error puts the rate 15% low)
    nu, eps = 0.02, 0.02
    T = rayleigh_period(2, 1, 1, 1)
    out = {}
    for viscosity in (0.0, nu):
        v, scene = scene_of(3)
        liquid = Liquid(scene, surface_tension=1.0, density=1.0, viscosity=viscosity)
        rest = surface.areas_volumes(equilibrium(v, scene.topology, [VOLUME]), scene.topology)[0][0]
        state = liquid.initial_state(v, mode=2, amplitude=eps)
        m = run(liquid, state, int(0.52 * T / liquid.dt))
        out[viscosity] = (m["time"], m["energy_total"] - rest)
    t, e0 = out[0.0]
    e1 = out[nu][1]
    beta = lamb_decay_rate(2, nu, 1.0)
    for when in (0.5 * T,):
        k = int(np.argmin(np.abs(t - when)))
        rate = -np.log(e1[k] / e0[k]) / (2 * t[k])
        assert abs(rate / beta - 1) <= 0.10, (when, rate, beta)


def test_squeeze_starts_a_wobble():
    v, scene = scene_of(2)
    liquid = Liquid(scene, surface_tension=1.0, density=1.0)
    state = liquid.initial_state(v, squeeze_mode=2, squeeze_speed=0.05)
    m = run(liquid, state, 5)
    # the poles move out at 0.05 and slow down: a_2 = (0.05/ω_2) sin ω_2 t (162 vertices: 7%)
    omega = 2 * np.pi / rayleigh_period(2, 1, 1, 1)
    np.testing.assert_allclose(m["mode_l2"][1:], 0.05 / omega * np.sin(omega * m["time"][1:]), rtol=0.07)


def test_rotation_is_refused_and_a_closed_drop_takes_walls_as_obstacles():
    v, scene = scene_of(1)
    with pytest.raises(BadInput, match="vorticity"):
        Liquid(scene, rotation=(0, 0, 1.0))
    walled = Scene(scene.topology, scene.droplets, (Wall((0, 0, -1.5), (0, 0, 1.0)),))
    state = Liquid(walled).initial_state(v)  # the driver stops it if it reaches the wall (touchdown: not yet)
    assert np.isfinite(state.phi).all() and state.x[:, 2].min() > -1.5


def test_the_report_fits_the_excited_mode_up_to_l5():
    from tifluid.config import presets
    from tifluid.models.liquid.report import excited_mode

    for l, expected in ((2, 2), (4, 4), (5, 5), (6, 2)):   # 6 has no column: the default l = 2
        assert excited_mode(presets.load("wobble", [f"mesh.mode={l}"])) == expected
