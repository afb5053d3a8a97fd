"""The liquid's section of `tifluid report` (its registry.ReportSection "liquid"), from a member's
metric rows alone: its energies and mode amplitudes over simulated time, Rayleigh's period
T_l = 2π/ω_l, ω_l² = l(l−1)(l+2)γ/(ρR³), marked on the plot, and the period measured two ways
from the excited mode's amplitude ε_l(t):

- zero crossings, linearly interpolated between samples: T = 2·(t_last − t_first)/(n − 1);
- a least-squares fit of ε_l(t) = a·e^(−λt)·cos(ωt + φ) + c, giving T = 2π/ω and the amplitude
  decay rate λ, stated against Lamb's (l−1)(2l+1)ν/R² for a viscous member.

R is the volume radius of the drop measured (after the last merge or split, if any), γ, ρ, ν the
preset's [fluid]. No period is stated where the run ends with several droplets or covers less
than MIN_SPAN periods (after the last merge). Plots: matplotlib (Agg), loaded when drawn. This
module loads Taichi (flow's formulas) and scipy: the plugin object loads it when a report runs.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import curve_fit

from tifluid.geometry.meshes import equal_volume_area, equal_volume_radius
from tifluid.models.liquid.flow import lamb_decay_rate, rayleigh_period

TOPOLOGY_EVENTS = ("merge", "split", "touchdown", "liftoff")
MIN_SPAN = 0.75  # periods of samples needed to state a measured period (two zero crossings)


def zero_crossings(t, y) -> np.ndarray:
    """Times where y(t) changes sign, linearly interpolated between samples."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    i = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def crossing_period(t, y):
    """(period, number of crossings) from the zero crossings; period None below two."""
    c = zero_crossings(t, y)
    return (2 * (c[-1] - c[0]) / (len(c) - 1) if len(c) >= 2 else None), len(c)


def damped_fit(t, y, period_guess: float):
    """(period, decay rate) of the least-squares fit a·e^(−λt)·cos(ωt + φ) + c over t (from
    t[0]); None where the fit fails or the samples cover less than half a guessed period."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if len(t) < 8 or t[-1] - t[0] < period_guess / 2:
        return None
    s, w0 = t - t[0], 2 * np.pi / period_guess
    basis = np.stack([np.cos(w0 * s), np.sin(w0 * s), np.ones_like(s)], 1)  # a, φ, c at the guess
    (p, q, c), *_ = np.linalg.lstsq(basis, y, rcond=None)

    def model(s, a, lam, w, phi, c):
        return a * np.exp(-lam * s) * np.cos(w * s + phi) + c

    try:
        (a, lam, w, phi, c), _ = curve_fit(model, s, y, p0=(math.hypot(p, q), 0.0, w0, math.atan2(-q, p), c),
                                           maxfev=20000)
    except (RuntimeError, ValueError):
        return None
    if not (np.isfinite([a, lam, w]).all() and w > 0):
        return None
    return 2 * np.pi / w, float(lam)


def excited_mode(preset) -> int:
    """The l the start excites: [mesh] mode, else [fluid] squeeze_mode, when 2 to 5 (the metric
    columns mode_l2 ... mode_l5); else 2."""
    for l in (preset.mesh.mode, preset.fluid.squeeze_mode):
        if l in (2, 3, 4, 5):
            return l
    return 2


def _window(run):
    """Droplet-0 rows from the last merge or split on (all of them without one)."""
    steps = [e["step"] for e in run.events if e.get("kind") in TOPOLOGY_EVENTS]
    start = max(steps, default=0)
    return [r for r in run.first_rows if r["step"] >= start]


def _pct(measured, reference) -> str:
    return f"{100 * (measured / reference - 1):+.2f}%"


def section(run, preset, name: str):
    """(the member's "liquid" entry, {path: image}): the numbers below, the energy and mode plots."""
    plots = (f"{name}/energy.png", f"{name}/modes.png")
    found = liquid(run, preset, plots)
    return found, {plots[0]: energy_plot(run, preset, name), plots[1]: mode_plot(run, found, name)}


def liquid(run, preset, plot_paths: tuple) -> dict:
    """The liquid member's numbers and section; plot_paths: (energy plot, modes plot)."""
    f = preset.fluid
    l = excited_mode(preset)
    rows = _window(run)
    several = rows[-1]["droplet_count"] > 1
    volume = rows[0]["droplet_volume"]
    wall = preset.walls[0] if preset.walls and preset.mesh.kind == "cap" else None  # a drop resting on wall 0
    radius = equal_volume_radius(abs(volume) * (2 if wall else 1))  # on a wall: the sphere it and its mirror image make
    t = np.array([r["time"] for r in rows])
    y = np.array([r[f"mode_l{l}"] for r in rows])
    period = rayleigh_period(l, f.surface_tension, f.density, radius)
    lamb = lamb_decay_rate(l, f.viscosity, radius)
    out = {"l": l, "radius": radius, "surface_tension": f.surface_tension, "density": f.density,
           "viscosity": f.viscosity, "from_time": float(t[0]), "rayleigh_period": period, "lamb_rate": lamb,
           "crossing_period": None, "crossings": 0, "fit_period": None, "fit_rate": None,
           "period_error": None, "rate_error": None}
    whose = ("the volume radius of the drop and its mirror image in the wall, whose period a free line at 90° "
             "keeps" if wall else "the drop's volume radius")
    lines = [f"Rayleigh's l = {l} period for R = {radius:.4g} m ({whose}), "
             f"γ = {f.surface_tension:g} N/m, ρ = {f.density:g} kg/m³: T_{l} = {period:.4g} s "
             "(vertical lines on the mode plot)."]
    if wall and (wall.contact_angle != 90 or wall.contact_line != "free"):
        lines.append(f"This drop's line is {wall.contact_line} on a {wall.contact_angle:g}° wall, so Rayleigh's period "
                     "is a comparison, not its own (a pinned line rings faster).")
    span = float(t[-1] - t[0])
    if several:
        lines.append("The run ends with several droplets: no period is stated.")
    elif span < MIN_SPAN * period:
        lines.append(f"The run covers {span / period:.2f} T_{l}" + (" after the last merge" if t[0] > 0 else "")
                     + f": too short to measure the period (at least {MIN_SPAN} T_{l} needed).")
    else:
        out["crossing_period"], out["crossings"] = crossing_period(t, y)
        fit = damped_fit(t, y, period)
        if fit is not None:
            out["fit_period"], out["fit_rate"] = fit
        measured = out["fit_period"] or out["crossing_period"]
        out["period_error"] = measured / period - 1 if measured else None
        tail = f" from t = {t[0]:.4g} s (after the last merge)" if t[0] > 0 else ""
        if out["crossing_period"]:
            lines.append(f"Measured from ε_{l}(t){tail}: {out['crossings']} zero crossings give T = "
                         f"{out['crossing_period']:.4g} s ({_pct(out['crossing_period'], period)} against Rayleigh's).")
        else:
            lines.append(f"Fewer than two zero crossings of ε_{l}(t){tail}: run longer to measure the period.")
        if fit is not None:
            lines.append(f"A damped-cosine fit gives T = {out['fit_period']:.4g} s "
                         f"({_pct(out['fit_period'], period)}) and a decay rate λ = {out['fit_rate']:.4g} /s.")
        if f.viscosity > 0 and fit is not None:
            out["rate_error"] = out["fit_rate"] / lamb - 1
            lines.append(f"Lamb's decay rate (l−1)(2l+1)ν/R² for ν = {f.viscosity:g} m²/s: {lamb:.4g} /s; "
                         f"measured {out['fit_rate']:.4g} /s ({_pct(out['fit_rate'], lamb)}).")
    lines += _contact(run, f, out)
    energy, modes = plot_paths
    out["section"] = {"title": "Liquid: energies and modes over time", "lines": lines, "table": None,
                      "images": [(energy, "kinetic, surface and total energy over simulated time"),
                                 (modes, f"mode amplitudes ε_2, ε_3{f', ε_{l}' if l > 3 else ''}; lines at multiples of T_{l}")]}
    return out


def _contact(run, fluid, out: dict) -> list:
    """A drop that touched down on a wall and lifted off: its contact time (the first touchdown to
    the lift-off after it) against Richard, Clanet & Quéré's 2.6·√(ρR³/γ) (Nature 417, 811, 2002),
    R the volume radius of the drop at the start; into `out` too."""
    events = [e for e in run.events if e.get("kind") in ("touchdown", "liftoff")]
    down = next((e for e in events if e["kind"] == "touchdown"), None)
    up = next((e for e in events if e["kind"] == "liftoff" and down and e["time"] > down["time"]), None)
    if up is None:
        return []
    radius = equal_volume_radius(abs(run.rows[0][0]["droplet_volume"]))
    reference = 2.6 * math.sqrt(fluid.density * radius**3 / fluid.surface_tension)
    out["contact_time"], out["contact_time_reference"] = up["time"] - down["time"], reference
    return [f"It touched down on wall {down['wall']} at t = {down['time']:.4g} s and lifted off at {up['time']:.4g} s: "
            f"a contact time of {out['contact_time']:.4g} s against Richard, Clanet & Quéré's 2.6√(ρR³/γ) = "
            f"{reference:.4g} s for R = {radius:.4g} m ({_pct(out['contact_time'], reference)})."]


# ------------------------------------------------------------------------------------------
# Plots (matplotlib, Agg), as RGB arrays
# ------------------------------------------------------------------------------------------

def _axes():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.4, 3.4), dpi=100)
    return fig, FigureCanvasAgg(fig), fig.add_subplot()


def _over_time(fig, canvas, ax, title: str) -> np.ndarray:
    """A plot against simulated time, titled, gridded and with its legend, as an image."""
    ax.set_xlabel("time (s)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def energy_plot(run, preset, name: str) -> np.ndarray:
    """Kinetic, surface and total energy over time, less γ·4πR² of one sphere holding all the liquid."""
    fig, canvas, ax = _axes()
    rows = run.first_rows
    t = [r["time"] for r in rows]
    volume = sum(r["droplet_volume"] for r in run.rows[-1])
    rest = preset.fluid.surface_tension * equal_volume_area(volume)
    ax.plot(t, [r["kinetic_energy"] for r in rows], label="kinetic", linewidth=1.6)
    ax.plot(t, [r["surface_energy"] - rest for r in rows], label="surface − γ·4πR²", linewidth=1.6)
    ax.plot(t, [r["energy_total"] - rest for r in rows], label="total − γ·4πR²", linewidth=1.6, color="k")
    ax.set_ylabel("energy (J)")
    return _over_time(fig, canvas, ax, f"{name}: energies")


def mode_plot(run, found: dict, name: str) -> np.ndarray:
    """ε_2, ε_3 (and the excited mode's, l > 3) over time, with vertical lines at multiples of Rayleigh's period."""
    fig, canvas, ax = _axes()
    rows = run.first_rows
    t = [r["time"] for r in rows]
    for l in sorted({2, 3, found["l"]}):
        ax.plot(t, [r[f"mode_l{l}"] for r in rows], label=f"ε_{l}", linewidth=1.6)
    period, t0 = found["rayleigh_period"], found["from_time"]
    for k in range(1, int((t[-1] - t0) / period) + 1):
        ax.axvline(t0 + k * period, color="0.45", linestyle="--", linewidth=1,
                   label=f"Rayleigh T_{found['l']} = {period:.3g} s" if k == 1 else None)
    ax.axhline(0, color="0.7", linewidth=0.8)
    return _over_time(fig, canvas, ax, f"{name}: mode amplitudes")
