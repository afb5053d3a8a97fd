"""The liquid resting on a wall: the shipped presets run whole, each as `tifluid run NAME` in a fresh
process, measured against references computed here, and the step's cost beside the closed drop's.

- `sessile-wobble` (free line, 90°): the cap height's period (damped-cosine fit) against Rayleigh's
  l = 2 period of the free sphere of the same radius; volume drift; the total energy's drift over
  the run against the oscillation energy at its end;
- the same with `contact_line = "pinned"`: how far the line moved, and the period against
  `ritz_pinned_period` (a Rayleigh–Ritz estimate over the sphere's even modes held at the rim);
- `spread` (60°, viscous, 20 s): the final cap height and base radius against the exact 60° cap of
  its volume, and the local-fit contact angle;
- `bounce` (170°, inviscid), at its 0.3 m/s and at 0.1 and 0.6 m/s: the contact time from
  `touchdown` to the first `liftoff` against Richard, Clanet & Quéré's 2.6·√(ρR³/γ), the
  coefficient of restitution (the speed it leaves at over the speed it came at), volume, energy and
  what the energy ceiling took during the impact; a run that does not end `done`, its status;
- `stick` (30°, viscous, line friction, 50 ms): whether it lifted off, and its final cap height, base
  radius and local-fit angle against the exact 30° cap of its volume; volume and energy;
- `step_cost`: a step of sessile-wobble against a step of the closed drop it mirrors (the same
  mirrored mesh, stepped as a free drop), best of alternating blocks in this process.

`python -m tifluid_bench.bench_liquid_walls [wobble] [pinned] [spread] [bounce] [stick] [cost]` (all by default)
prints one line each.
"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.linalg as la
from scipy.special import eval_legendre

from tifluid.geometry import contact
from tifluid.geometry.meshes import cap_radius
from tifluid.models.liquid.report import damped_fit
from tifluid.models.liquid.shape import rayleigh_period

GAMMA, RHO, R = 0.072, 1000.0, 0.02  # the presets' water (spread's oil has the same γ and ρ) and radius
R_DROP = 0.001  # the bounce preset's drop


def ritz_pinned_period(radius: float = R, surface_tension: float = GAMMA, density: float = RHO, top: int = 160) -> float:
    """The lowest period of a hemisphere whose rim is pinned on a free-slip wall, as the sphere mirrored
    about it: even Legendre modes ζ = Σ a_l P_l(cos θ), l = 2, 4, ..., `top`, held to ζ(π/2) = 0,
    with the sphere's kinetic ½ρΣ 4πR⁵ȧ_l²/(l(2l+1)) and surface ½γΣ (l−1)(l+2)4πR²a_l²/(2l+1)
    energies. The Ritz periods at `top` and `top`/2 converge like 1/top: extrapolated."""
    def period(top):
        ls = np.arange(2, top + 1, 2)
        stiffness = np.diag(surface_tension * (ls - 1) * (ls + 2) * radius**2 * 4 * np.pi / (2 * ls + 1))
        mass = np.diag(density * 4 * np.pi * radius**5 / (ls * (2 * ls + 1)))
        basis = la.null_space(eval_legendre(ls, 0.0)[None, :])
        w2 = la.eigh(basis.T @ stiffness @ basis, basis.T @ mass @ basis, eigvals_only=True)[0]
        return 2 * np.pi / np.sqrt(w2)
    return 2 * period(top) - period(top // 2)


def launched(name: str, out: Path, *sets: str) -> dict:
    """`tifluid run NAME` in a fresh process (no frames): its run.json."""
    args = [a for s in ("output.frames=false", "output.video=false", *sets) for a in ("--set", s)]
    subprocess.run([sys.executable, "-m", "tifluid", "run", name, "--out", str(out), "--quiet", *args],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads((out / "run.json").read_text())


def run(name: str, out: Path, *sets: str) -> list:
    """`launched`, run to its end: its metrics rows, as floats."""
    status = launched(name, out, *sets)["status"]
    if status != "done":
        raise SystemExit(f"{name}: the run ended {status}, not done")
    return run_rows(out)


def run_rows(out: Path) -> list:
    """A run folder's metrics rows, as floats."""
    with open(out / "metrics.csv") as f:
        return [{k: float(v) for k, v in row.items() if v not in ("", None) and k != "droplet"} for row in csv.DictReader(f)]


def column(rows, key) -> np.ndarray:
    return np.array([r[key] for r in rows])


def wobble(tmp: Path, pinned: bool = False) -> str:
    sets = ('walls.0.contact_line="pinned"',) if pinned else ()
    rows = run("sessile-wobble", tmp / ("pinned" if pinned else "free"), "output.fps=100", *sets)
    t, h = column(rows, "time"), column(rows, "wall0_cap_height")
    reference = ritz_pinned_period() if pinned else rayleigh_period(2, GAMMA, RHO, R)
    period = damped_fit(t, h, reference)[0]
    energy, volume = column(rows, "energy_total"), column(rows, "volume")
    drift = (energy[-1] - energy[0]) / rows[-1]["oscillation_energy"]
    what = "pinned line, period against the Rayleigh-Ritz estimate" if pinned else "free line, period against Rayleigh's l = 2"
    return (f"sessile-wobble, {what} {reference:.4f} s: {period:.4f} s ({100 * (period / reference - 1):+.2f}%); "
            f"volume drift {np.abs(volume / volume[0] - 1).max():.1e}; energy drift {100 * drift:+.2f}% of the "
            f"oscillation energy at the end; {int(rows[-1]['step'])} steps")


def spread(tmp: Path) -> str:
    rows = run("spread", tmp / "spread")
    last = rows[-1]
    r = cap_radius(60.0, last["volume"])
    height, base = r * (1 - np.cos(np.pi / 3)), r * np.sin(np.pi / 3)
    return (f"spread (60°, 20 s): cap height {100 * (last['wall0_cap_height'] / height - 1):+.3f}% and base radius "
            f"{100 * (last['wall0_base_radius'] / base - 1):+.3f}% against the exact 60° cap; local-fit angle "
            f"{last['wall0_contact_angle']:.2f}° (min {last['wall0_contact_angle_min']:.2f}, max "
            f"{last['wall0_contact_angle_max']:.2f}); oscillation energy left {last['oscillation_energy']:.2e} J")


def bounce(tmp: Path) -> str:
    return "\n".join(bounce_at(tmp, speed) for speed in (0.3, 0.1, 0.6))


def bounce_at(tmp: Path, speed: float) -> str:
    out = tmp / f"bounce-{speed}"
    record = launched("bounce", out, f"droplets.0.velocity=[0, 0, {-speed}]")
    if record["status"] != "done":
        return f"bounce at {speed} m/s: {record['status']} at step {record['step']}: {record.get('message', '')}"
    rows = run_rows(out)
    events = record["events"]
    first = {e["kind"]: e["time"] for e in reversed(events)}
    contact = first["liftoff"] - first["touchdown"]
    reference = 2.6 * np.sqrt(RHO * R_DROP**3 / GAMMA)
    speed_in, speed_out = -rows[0]["com_velocity_z"], rows[-1]["com_velocity_z"]
    energy, volume = column(rows, "energy_total"), column(rows, "volume")
    taken = column(rows, "energy_removed").max() / rows[0]["kinetic_energy"]
    return (f"bounce (1 mm, {speed_in:.2g} m/s, 170°): contact time {1e3 * contact:.2f} ms against 2.6·√(ρR³/γ) = "
            f"{1e3 * reference:.2f} ms ({100 * (contact / reference - 1):+.1f}%); leaves at {speed_out:.4f} m/s "
            f"(restitution {speed_out / speed_in:.2f}); volume drift {np.abs(volume / volume[0] - 1).max():.1e}; "
            f"energy {100 * (energy[-1] / energy[0] - 1):+.2f}% (at most {100 * (energy.max() / energy[0] - 1):+.2f}%); "
            f"the ceiling took {100 * taken:.0f}% of the impact's kinetic energy; "
            f"{sum(e['kind'] == 'touchdown' for e in events)} touchdowns, {sum(e['kind'] == 'liftoff' for e in events)} "
            f"lift-offs")


def stick(tmp: Path) -> str:
    record = launched("stick", tmp / "stick", "output.metrics_every=5")
    rows = run_rows(tmp / "stick")
    last, events = rows[-1], record["events"]
    r = cap_radius(30.0, last["volume"])
    height, base = r * (1 - np.cos(np.pi / 6)), r * np.sin(np.pi / 6)
    energy, volume = column(rows, "energy_total"), column(rows, "volume")
    return (f"stick (30°, ν = 2e-5, ζ = 0.1, 0.3 m/s, {1e3 * last['time']:.0f} ms): {record['status']}; "
            f"{sum(e['kind'] == 'liftoff' for e in events)} lift-offs; cap height "
            f"{100 * (last['wall0_cap_height'] / height - 1):+.2f}% and base radius "
            f"{100 * (last['wall0_base_radius'] / base - 1):+.2f}% against the exact 30° cap; local-fit angle "
            f"{last['wall0_contact_angle']:.2f}°; volume drift {np.abs(volume / volume[0] - 1).max():.1e}; energy "
            f"{energy[0]:.4g} J to {energy[-1]:.4g} J (the exact cap's {GAMMA * contact.cap_energy(30.0, last['volume']):.4g} J); "
            f"the ceiling took {column(rows, 'energy_removed').max():.3g} J")


def step_cost(blocks: int = 5, steps: int = 10) -> dict:
    """Best block of `steps` steps: sessile-wobble's step against the closed mirrored drop's, in ms
    ("wall_ms", "closed_ms"), with the vertex counts ("free", "mirrored") and their "ratio"."""
    from tifluid.config import presets
    from tifluid.core.scene import Droplet, Scene
    from tifluid.core.state import State
    from tifluid.core.topology import Topology
    from tifluid.models.liquid.flow import Liquid
    from tifluid.sim.driver import Driver

    wall = Driver(presets.load("sessile-wobble"))
    mirror = wall.integrator.mirror
    x2, phi2 = mirror.mirrored(wall.state.x), mirror.mirrored_values(wall.state.phi)
    scene = Scene(Topology.of(mirror.mirrored_faces, len(x2)), (Droplet(0, 2 * wall.scene.droplets[0].volume),))
    closed = Liquid(scene, surface_tension=GAMMA, density=RHO)
    state = State(x2, phi=phi2)
    best = {"wall": np.inf, "closed": np.inf}
    for _ in range(blocks):
        for key, step in (("wall", lambda: wall.integrator.step(wall.state)), ("closed", lambda: closed.step(state))):
            start = time.perf_counter()
            for _ in range(steps):
                step()
            best[key] = min(best[key], (time.perf_counter() - start) / steps)
    return {"wall_ms": 1e3 * best["wall"], "closed_ms": 1e3 * best["closed"], "free": mirror.n, "mirrored": len(x2),
            "ratio": best["wall"] / best["closed"]}


def cost_line(c: dict) -> str:
    return (f"sessile-wobble ({c['free']} free-surface vertices) {c['wall_ms']:.1f} ms, the closed mirrored drop "
            f"({c['mirrored']} vertices) {c['closed_ms']:.1f} ms: {c['ratio']:.2f}x (target ≤ 1.2x)")


if __name__ == "__main__":
    asked = sys.argv[1:] or ["wobble", "pinned", "spread", "bounce", "stick", "cost"]
    with tempfile.TemporaryDirectory(prefix="tifluid-bench-walls-") as tmp:
        jobs = {"wobble": lambda: wobble(Path(tmp)), "pinned": lambda: wobble(Path(tmp), pinned=True),
                "spread": lambda: spread(Path(tmp)), "bounce": lambda: bounce(Path(tmp)), "stick": lambda: stick(Path(tmp)),
                "cost": lambda: "step cost: " + cost_line(step_cost())}
        for name in asked:
            print(jobs[name](), flush=True)
