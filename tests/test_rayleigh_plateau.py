"""The capsule mesh, the Rayleigh–Plateau measurement, and the liquid's growth rate against Rayleigh's
dispersion relation (coarse and short here; `python -m tifluid_bench.bench_pinch` gives the full figures)."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar

from tifluid.surgery import flow_upkeep
from tifluid.geometry import meshes
from tifluid.models.liquid import rayleigh_plateau as rp
from tifluid.geometry.faces import min_angle
from tifluid.surgery.merge_split import closed_surface_problem


@pytest.mark.parametrize("around", [3, 12, 16])
def test_capsule_is_closed_outward_and_holds_pi_r_squared(around):
    v, f = meshes.capsule(1.3, 10.0, around)
    assert closed_surface_problem(v, f) is None
    assert min_angle(v, f) > 20 or around == 3
    # two lengths differ only in the cylinder: the difference is πR²ΔL, whatever the caps hold
    longer = meshes.capsule(1.3, 10.0 + 2 * np.pi / 0.7, around)
    assert np.isclose(meshes.signed_volume(*longer) - meshes.signed_volume(v, f),
                      np.pi * 1.3**2 * 2 * np.pi / 0.7, rtol=1e-4)   # the cylinder's bands; the caps' junction differs slightly


def test_profile_fit_recovers_the_ripple():
    v, f = meshes.capsule(1.0, 4 * 2 * np.pi / 0.697, 16, 0.697, 0.02)
    a, b = rp.profile_amplitude(v, 0.697)
    assert abs(b / a - 0.02) < 1e-9
    a2, b2 = rp.profile_amplitude(v + [0.3, -0.2, 1.0], 0.697)  # the fit follows the thread's middle
    assert abs(b2 / a2 - 0.02) < 0.02 * 0.2


def test_rayleigh_dispersion():
    s2 = rp.rayleigh_sigma_squared
    best = minimize_scalar(lambda x: -s2(x), bounds=(0.1, 0.99), method="bounded")
    assert abs(best.x - 0.697) < 1e-3 and abs(np.sqrt(s2(best.x)) - 0.3433) < 1e-4   # Rayleigh's numbers
    assert abs(s2(1.0)) < 1e-15 and s2(1.2) < 0
    i0 = lambda x: quad(lambda t: np.exp(x * np.cos(t)), 0, np.pi)[0] / np.pi       # I₀, I₁ by quadrature
    i1 = lambda x: quad(lambda t: np.exp(x * np.cos(t)) * np.cos(t), 0, np.pi)[0] / np.pi
    x = 0.4
    assert np.isclose(s2(x, 2.0, 3.0, 0.5), 2.0 / (3.0 * 0.125) * x * i1(x) / i0(x) * (1 - x * x), rtol=1e-10)


def test_fits_recover_known_rates():
    t = np.linspace(0, 4, 60)
    assert np.isclose(rp.fit_growth(t, 0.02 * np.cosh(0.33 * t))[0], 0.33, rtol=1e-8)
    omega, b0, c = rp.fit_oscillation(t, 0.001 + 0.02 * np.cos(0.52 * t))
    assert np.isclose(omega, 0.52, rtol=1e-8) and np.isclose(b0, 0.02) and np.isclose(c, 0.001)


def test_smoothing_and_transfer_carry_a_linear_potential():
    v, f = meshes.capsule(1.0, 8.0, 12, 0.697, 0.3)
    a = np.array([0.3, -0.5, 0.8])
    x, phi = flow_upkeep.smoothed(v, f, v @ a, 0.3)
    uncorrected = np.abs(v @ a - x @ a).max()
    assert 0 < uncorrected and np.abs(phi - x @ a).max() < 0.2 * uncorrected   # first order: O((hκ)²) left
    h = flow_upkeep.sizing(v, f, 0.5, 12)
    u, g = flow_upkeep.graded_remesh(v, f, h)
    assert closed_surface_problem(u, g) is None and min_angle(u, g) > 15
    rng = np.random.default_rng(1)
    b = rng.dirichlet(np.ones(3), len(f))
    on_old = np.einsum("fk,fkd->fd", b, v[f]) + 1e-9 * rng.normal(size=(len(f), 3))   # points on the old triangles
    moved = np.abs(flow_upkeep.transferred(v, f, v @ a, on_old) - on_old @ a).max()
    assert moved < 1e-7   # interpolated at the closest point: a linear φ exactly


def test_largest_curvature_of_sphere_and_cylinder():
    v, f = meshes.icosphere(4)
    v = 2.0 * v
    assert np.allclose(flow_upkeep.largest_curvature(v, f), 0.5, rtol=0.1)   # 1/R: -6% to +9% (area-weighted normals)
    v, f = meshes.capsule(0.5, 12.0, 24)
    middle = np.abs(v[:, 2]) < 3
    assert np.allclose(flow_upkeep.largest_curvature(v, f)[middle], 2.0, rtol=0.03)  # 1/r around a cylinder
    h = flow_upkeep.sizing(v, f, 0.3, 24)
    assert np.allclose(h[middle], 2 * np.pi * 0.5 / 24, rtol=0.03)                  # 24 edges around it


def test_phong_projection_is_closer_to_the_sphere():
    coarse, fine = meshes.icosphere(2), 0.97 * meshes.icosphere(4)[0]
    flat = flow_upkeep.transferred(*coarse, coarse[0], fine)
    smooth = flow_upkeep.on_smooth_surface(*coarse, fine)
    error = lambda p: np.abs(np.linalg.norm(p, axis=1) - 1).max()
    assert error(smooth) < 0.2 * error(flat)     # Phong at 0.5: 0.0024 against the flat triangles' 0.0167


def test_graded_remesh_refines_the_neck():
    v, f = meshes.capsule(1.0, 18.0, 16, 0.697, 0.7)       # radius 0.3 at the necks z = ±4.5, 1.7 at 0
    h = flow_upkeep.sizing(v, f, 0.4, 16)
    u, g = flow_upkeep.graded_remesh(v, f, h)
    e = meshes.edges(g)
    mid, length = (u[e[:, 0]] + u[e[:, 1]]) / 2, np.linalg.norm(u[e[:, 0]] - u[e[:, 1]], axis=1)
    neck, belly = length[np.abs(np.abs(mid[:, 2]) - 4.5) < 0.3].mean(), length[np.abs(mid[:, 2]) < 0.3].mean()
    assert neck < 0.2 < 0.3 < belly          # 16 edges around r = 0.3 is 0.12; the belly keeps about 0.4
    assert abs(meshes.signed_volume(u, g) / meshes.signed_volume(v, f) - 1) < 0.02


def test_growth_rate_against_rayleigh_coarse():
    """12 vertices around, t ≤ 2.5 (the bench: 16 around, t ≤ 4.5, within 3%). Prototyping found
    +1.3% at 12 around; here the 12-gon holds πR² (the radius is the equal-area one), -2.4%."""
    t, b, _ = rp.amplitude_history(rp.FASTEST, 2.5, around=12)
    assert t[-1] >= 2.5 - 1e-9                 # ran to the end (a breakdown stops the history early)
    sigma, b0 = rp.fit_growth(t, b)
    exact = np.sqrt(rp.rayleigh_sigma_squared(rp.FASTEST))
    assert abs(sigma / exact - 1) < 0.04, (sigma, exact)
    assert abs(b0 / b[0] - 1) < 0.02 and b[-1] > 1.3 * b[0]   # started from rest, and grew


def test_short_wave_oscillates_at_rayleigh_frequency_coarse():
    """kR = 1.2 is stable: released from rest the ripple swings through zero instead of growing,
    at Rayleigh's ω = √(−σ²) (12 around, 8λ, t ≤ 4: measured −0.8%; the bench: 16 around)."""
    t, b, _ = rp.amplitude_history(1.2, 4.0, around=12, wavelengths=8, filter=0.005)
    assert t[-1] >= 4.0 - 1e-9
    assert b.min() < -0.2 * b[0]               # it turned over: an oscillation, not a growth
    omega = rp.fit_oscillation(t, b)[0]
    assert abs(omega / np.sqrt(-rp.rayleigh_sigma_squared(1.2)) - 1) < 0.03   # the bench's target: 10%
