"""The Rayleigh–Plateau instability of a liquid thread, measured on a closed capsule (meshes.capsule).

Rayleigh (1879), inviscid: a thread of radius R perturbed by ε cos kz grows (or, past kR = 1,
oscillates) at σ² = (γ/ρR³)·x·I₁(x)/I₀(x)·(1 − x²), x = kR, fastest at x = 0.697 (σ = 0.3433).
Released from rest the linear amplitude is b₀·cosh σt (x < 1) or b₀·cos ωt with ω² = −σ² (x > 1).

The amplitude b is measured on the central wavelength(s), away from the caps, whose retraction
sends a disturbance along the thread (about 2.4–3 R per unit time in prototyping): the vertices'
distances from the axis there are fitted to a + b·cos k(z − z₀), z₀ the capsule's centroid.
Units: lengths in R, times in √(ρR³/γ) (γ = ρ = R = 1 in the runs here).
"""
from __future__ import annotations

import time

import numpy as np
from scipy.optimize import curve_fit
from scipy.special import iv

from tifluid.core.errors import Diverged
from tifluid.core.scene import Droplet, Scene
from tifluid.core.topology import Topology
from tifluid.geometry import meshes
from tifluid.surgery.flow_upkeep import smoothed

FASTEST = 0.697  # kR of the inviscid fastest mode


def rayleigh_sigma_squared(x, surface_tension: float = 1.0, density: float = 1.0, radius: float = 1.0):
    """σ² = (γ/ρR³)·x·I₁(x)/I₀(x)·(1 − x²): positive (growth σ) for x < 1, negative (ω² = −σ²) past it."""
    x = np.asarray(x, float)
    return surface_tension / (density * radius**3) * x * iv(1, x) / iv(0, x) * (1 - x * x)


def profile_amplitude(x, wavenumber: float, wavelengths: float = 1.0, axis: int = 2):
    """(a, b): the least-squares fit r = a + b·cos k(z − z₀) to the vertices within ±wavelengths·λ/2
    of the centroid z₀ along `axis`, r their distance from the axis through the mean of the rest."""
    x = np.asarray(x, float)
    z = x[:, axis] - x[:, axis].mean()
    near = np.abs(z) <= wavelengths * np.pi / wavenumber
    others = np.delete(x[near], axis, axis=1)
    r = np.linalg.norm(others - others.mean(axis=0), axis=1)
    basis = np.c_[np.ones(near.sum()), np.cos(wavenumber * z[near])]
    a, b = np.linalg.lstsq(basis, r, rcond=None)[0]
    return float(a), float(b)


def fit_growth(t, b):
    """(σ, b₀) of b = b₀·cosh σt (least squares, started from the rate of the first samples)."""
    t, b = np.asarray(t, float), np.asarray(b, float)
    (b0, sigma), _ = curve_fit(lambda t, b0, s: b0 * np.cosh(s * t), t, b, p0=(b[0], FASTEST / 2))
    return float(abs(sigma)), float(b0)


def fit_oscillation(t, b):
    """(ω, b₀, c) of b = c + b₀·cos ωt (least squares; c takes the slow mean drift the caps cause)."""
    t, b = np.asarray(t, float), np.asarray(b, float)
    turn = t[np.argmin(b)] if b.min() < 0 < b[0] else t[-1]
    (b0, omega, c), _ = curve_fit(lambda t, b0, w, c: c + b0 * np.cos(w * t), t, b,
                                  p0=(b[0], np.pi / max(turn, 1e-9), 0.0))
    return float(abs(omega)), float(b0), float(c)


def capsule_liquid(kR: float, around: int = 16, wavelengths: float = 4.0, amplitude: float = 0.02, **liquid):
    """(Liquid, State): a capsule of radius 1, `wavelengths` λ long, perturbed by ε cos kz, at rest,
    γ = ρ = 1 (SI numbers, so times are in √(ρR³/γ))."""
    from tifluid.kernels import runtime

    runtime.init()
    from tifluid.models.liquid.flow import Liquid

    v, f = meshes.capsule(1.0, wavelengths * 2 * np.pi / kR, around, kR, amplitude)
    scene = Scene(Topology.of(f, len(v)), (Droplet(0, meshes.signed_volume(v, f)),))
    model = Liquid(scene, surface_tension=1.0, density=1.0, **liquid)
    return model, model.initial_state(v, relax=False)


def amplitude_history(kR: float, t_end: float, around: int = 16, wavelengths: float = 4.0,
                      amplitude: float = 0.02, fit_wavelengths: float = 1.0, smoothing: float = 0.1, **liquid):
    """(t, b, seconds per step): the central profile amplitude b(t) of a capsule run to `t_end`
    (or to the step before a breakdown, a Diverged: t[-1] says how far it got),
    with `smoothing` (flow_upkeep.smoothed) after each step: vertices that only follow the flow
    wreck the retracting end bulbs (t ≈ 3.3 at 16 around) and the run blows up."""
    model, state = capsule_liquid(kR, around, wavelengths, amplitude, **liquid)
    faces = model.topology.faces
    t, b = [0.0], [profile_amplitude(state.x, kR, fit_wavelengths)[1]]
    start = time.perf_counter()
    while state.time < t_end - 1e-9:
        try:
            model.step(state)
        except Diverged:  # the history up to the breakdown is the measurement (t[-1] says when)
            break
        if smoothing:
            state.x, state.phi = smoothed(state.x, faces, state.phi, smoothing)
        t.append(state.time)
        b.append(profile_amplitude(state.x, kR, fit_wavelengths)[1])
    per_step = (time.perf_counter() - start) / max(len(t) - 1, 1)
    return np.array(t), np.array(b), per_step
