"""Bench rows for the liquid model (for `tifluid bench`): step time, DtN accuracy, Rayleigh periods,
conservation. Each function returns a dict of plain numbers; units γ = ρ = R = 1 unless named.

    python -m tifluid_bench.bench_liquid            # every row, printed
"""
import time

import numpy as np

from tifluid.kernels import runtime
from tifluid.geometry import meshes
from tifluid.kernels import surface
from tifluid.core.scene import Droplet, Scene
from tifluid.core.topology import Topology

VOLUME = 4 * np.pi / 3
SUBDIVISIONS = {162: 2, 642: 3, 2562: 4}


def _liquid(n_vertices, **kwargs):
    from tifluid.models.liquid.flow import Liquid

    v, f = meshes.icosphere(SUBDIVISIONS[n_vertices])
    scene = Scene(Topology.of(f, len(v)), (Droplet(0, VOLUME),))
    return v, scene, Liquid(scene, surface_tension=1.0, density=1.0, **kwargs)


def step_ms(n_vertices: int, steps: int = 10) -> dict:
    """Milliseconds per step (best and mean of `steps`, after two warm-up steps: the first has φ = 0,
    the second the cold GMRES and the first factorisation of the lagged preconditioner, see
    tifluid.kernels.bem) of an l = 2 wobble, with the share of BEM assembly and the GMRES iterations."""
    runtime.init()
    v, _, liquid = _liquid(n_vertices)
    state = liquid.initial_state(v, mode=2, amplitude=0.03)
    liquid.step(state)
    liquid.step(state)
    times, assemble = [], np.inf
    for _ in range(steps):
        t0 = time.perf_counter()
        liquid.step(state)
        times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        liquid.dtn.assemble(state.x)
        assemble = min(assemble, time.perf_counter() - t0)
    return dict(vertices=n_vertices, ms_per_step=1e3 * min(times), ms_mean=1e3 * float(np.mean(times)),
                ms_assembly=1e3 * assemble, gmres_iterations=liquid.dtn.iterations)


def dtn_errors(n_vertices: int) -> dict:
    """Relative L2 error of ∂φ/∂n for φ = r^l Y_l, l = 1..4, on the unit icosphere (exact: l φ)."""
    runtime.init()
    from tifluid.kernels.bem import DtN

    v, f = meshes.icosphere(SUBDIVISIONS[n_vertices])
    X, Y, Z = v.T
    r2 = (v * v).sum(1)
    harmonics = {1: Z + 0.3 * X, 2: 3 * Z * Z - r2 + X * Y, 3: Z * (5 * Z * Z - 3 * r2) + X * (X * X - 3 * Y * Y),
                 4: 35 * Z**4 - 30 * Z * Z * r2 + 3 * r2 * r2 + X * Y * (X * X - Y * Y)}
    d = DtN(Topology.of(f, len(v)))
    d.assemble(v)
    out = dict(vertices=n_vertices)
    for l, phi in harmonics.items():
        out[f"error_l{l}"] = float(np.linalg.norm(d.solve(phi) - l * phi) / np.linalg.norm(l * phi))
    return out


def rayleigh(n_vertices: int, l: int = 2, eps: float = 0.03, periods: float = 1.0) -> dict:
    """Period of the l-mode released from rest at amplitude eps against Rayleigh's: a least-squares
    fit of c + A cos ωt + B cos 2ωt (the drop starts at rest, so the signal is even in t; the 2ω term
    is the nonlinear harmonic) over `periods` periods; plus the energy and volume drift."""
    from scipy.optimize import curve_fit

    from tifluid.models.liquid.flow import equilibrium, rayleigh_period

    runtime.init()
    v, scene, liquid = _liquid(n_vertices)
    rest = surface.areas_volumes(equilibrium(v, scene.topology, [VOLUME]), scene.topology)[0][0]
    state = liquid.initial_state(v, mode=l, amplitude=eps)
    T = rayleigh_period(l, 1.0, 1.0, 1.0)
    rows = [liquid.metrics(state)]
    for _ in range(int(round(periods * T / liquid.dt))):
        liquid.step(state)
        rows.append(liquid.metrics(state))
    t = np.array([r["time"] for r in rows])
    a = np.array([r[f"mode_l{l}"] for r in rows])
    energy = np.array([r["energy_total"] for r in rows])
    volume = np.array([sum(r["volume"]) for r in rows])
    fit = lambda t, c, A, w, B: c + A * np.cos(w * t) + B * np.cos(2 * w * t)
    p, _ = curve_fit(fit, t, a, p0=[0.0, eps, 2 * np.pi / T, 0.0])
    drift = (energy - energy[0]) / (energy[0] - rest)
    return dict(vertices=n_vertices, l=l, period=2 * np.pi / p[2], rayleigh=T, period_error=2 * np.pi / p[2] / T - 1,
                energy_drift_end=float(drift[-1]), energy_drift_max=float(np.abs(drift).max()),
                volume_drift=float(np.abs(volume / VOLUME - 1).max()), steps=len(t) - 1)


def main():
    for n in (642, 2562):
        print(step_ms(n))
    for n in (642, 2562):
        print(dtn_errors(n))
    print(rayleigh(642, 2))
    print(rayleigh(642, 3))


if __name__ == "__main__":
    main()
