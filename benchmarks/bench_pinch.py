"""Bench rows for the Rayleigh–Plateau instability and pinch-off (liquid model on meshes.capsule).
Units γ = ρ = R = 1: lengths in R, times in √(ρR³/γ). Each function returns a dict of plain numbers.

    python -m tifluid_bench.bench_pinch            # every row, printed with its steps and seconds per step (long)
    python -m tifluid_bench.bench_pinch growth     # one of: growth, oscillation, pinch
"""
from __future__ import annotations

import sys
import time

import numpy as np

from tifluid.models.liquid import rayleigh_plateau as rp


FILTER = 0.005  # φ relaxed 0.5% per step: without it the 16-around run blows up at t ≈ 4 (the end bulbs)


def _sane(t, b):
    """The samples before the run broke down (|b| past the thread's radius, or not finite)."""
    bad = np.flatnonzero(~(np.isfinite(b) & (np.abs(b) < 0.5)))
    n = bad[0] if len(bad) else len(t)
    return t[:n], b[:n]


def growth_rate(around: int = 16, t_end: float = 4.5, kR: float = rp.FASTEST) -> dict:
    """σ of b₀·cosh σt fitted over t ≤ t_end on a 4λ capsule (t_fit: the samples before any
    breakdown), against Rayleigh's."""
    t, b, per_step = rp.amplitude_history(kR, t_end, around=around, wavelengths=4, filter=FILTER)
    t, b = _sane(t, b)
    sigma, b0 = rp.fit_growth(t, b)
    exact = float(np.sqrt(rp.rayleigh_sigma_squared(kR)))
    return dict(kR=kR, around=around, t_end=t_end, t_fit=float(t[-1]), sigma=sigma, rayleigh=exact, error=sigma / exact - 1,
                b0=b0, growth=b[-1] / b[0], steps=len(t) - 1, s_per_step=per_step)


def oscillation(around: int = 16, t_end: float = 4.5, kR: float = 1.2) -> dict:
    """ω of c + b₀·cos ωt fitted over t ≤ t_end on an 8λ capsule, against Rayleigh's. t_end stops
    short of the end bulbs' breakdown (at t ≈ 4.7 to 5 at 16 around): a fit that ran up to it took
    its window's end from wherever that came, and moved by 3% with it (the same b(t) to 2.5e-5)."""
    t, b, per_step = rp.amplitude_history(kR, t_end, around=around, wavelengths=8, filter=FILTER)
    t, b = _sane(t, b)
    omega, b0, c = rp.fit_oscillation(t, b)
    exact = float(np.sqrt(-rp.rayleigh_sigma_squared(kR)))
    return dict(kR=kR, around=around, t_end=t_end, t_fit=float(t[-1]), omega=omega, rayleigh=exact, error=omega / exact - 1,
                b0=b0, offset=c, steps=len(t) - 1, s_per_step=per_step)


def pinch_preset(around: int = 16, duration: float = 8.0, **forces):
    """The `pinch` preset in units γ = ρ = R = 1."""
    import tomllib

    from tifluid.config import presets

    path = presets.PRESET_DIR / "pinch.toml"
    data = tomllib.loads(path.read_text())
    data["mesh"] |= dict(radius=1.0, around=around)
    data["fluid"] |= dict(surface_tension=1.0, density=1.0)
    data["run"] |= dict(duration=duration)
    data["forces"] |= forces
    return presets.from_dict(data, str(path), path.parent)


def thinnest(x, faces, reach: float = 4.0) -> float:
    """Half the smallest local thickness (the thinnest neck's radius)."""
    from tifluid.geometry.intersect import inward_thickness

    return float(np.min(inward_thickness(x, faces, reach)) / 2)


def pinch_off(around: int = 16, duration: float = 8.0, log=None, **forces) -> dict:
    """The `pinch` preset run through the Driver (smoothing, neck refinement, split): when and at
    what neck radius it split, the drops' target and mesh volumes against the start, and each final
    drop's axis ratio (smallest, largest) since the last split (the drops oscillating on)."""
    from tifluid.geometry import meshes
    from tifluid.geometry import metrics
    from tifluid.geometry.faces import min_angle
    from tifluid.sim.driver import Driver

    driver = Driver(pinch_preset(around, duration, **forces))
    top = driver.scene.topology
    start_volume = meshes.signed_volume(driver.state.x, top.faces)
    history, t0, steps = [], time.perf_counter(), 0
    error = None
    try:
        while not driver.finished:
            driver.advance(1)
            steps += 1
            x, top = driver.state.x, driver.scene.topology
            if driver.state.step % 10 == 0 or driver.events and driver.events[-1]["step"] == driver.state.step:
                drops = [top.droplet_mesh(d, x) for d in range(top.n_droplets)]
                row = dict(t=driver.state.time, step=driver.state.step, drops=top.n_droplets,
                           vertices=top.n_vertices, dt=driver.integrator.dt,
                           neck=min(thinnest(*m) for m in drops), min_angle=min(min_angle(*m) for m in drops),
                           axis_ratios=[metrics.shape_metrics(*m)["axis_ratio"] for m in drops])
                history.append(row)
                if log:
                    print(row, flush=True, file=log)
    except Exception as e:  # the report says how far it got
        error = f"{type(e).__name__}: {e}"
    seconds = time.perf_counter() - t0
    x, top = driver.state.x, driver.scene.topology
    splits = [e for e in driver.events if e["kind"] == "split"]
    mesh_volumes = [meshes.signed_volume(*top.droplet_mesh(d, x)) for d in range(top.n_droplets)]
    last = max((e["step"] for e in splits), default=None)
    since = [r["axis_ratios"] for r in history if last is not None and r["step"] > last]   # the drops since the last split
    swings = [(min(a), max(a)) for a in zip(*since)] if since else []
    return dict(around=around, t=driver.state.time, steps=steps, s_per_step=seconds / max(steps, 1),
                error=error, drops=top.n_droplets, splits=[(e["time"], e["neck_radius"]) for e in splits],
                remeshes=sum(e["kind"] == "remesh" for e in driver.events),
                volume_error=sum(mesh_volumes) / start_volume - 1,
                target_error=sum(d.volume for d in driver.scene.droplets) / start_volume - 1,
                volumes=mesh_volumes, axis_ratio_swings=swings, history=history)


ROWS = {"growth": growth_rate, "oscillation": oscillation, "pinch": pinch_off}


def main(argv=None) -> None:
    names = (argv if argv is not None else sys.argv[1:]) or list(ROWS)
    if set(names) - set(ROWS):
        print(f"tifluid_bench.bench_pinch: expected rows among {', '.join(ROWS)}, got {' '.join(names)}", file=sys.stderr)
        sys.exit(2)
    for name in names:
        row = ROWS[name](log=sys.stdout) if name == "pinch" else ROWS[name]()
        row.pop("history", None)
        print(name, row, flush=True)


if __name__ == "__main__":
    main()
