"""Speed of the surface-tension minimiser against Surface Evolver at fixed topology.

Problem: the ellipsoid 1:1:2 on an icosphere (2562 and 10242 vertices), volume kept. Both tools
are timed until their area reaches A*·(1 + 1e-4), with A* the lowest area either reached when
run to convergence, stored in benchmarks/tension_reference.json (made by
`python -m tifluid.bench_tension --reference`).

- Evolver: its own process, start included, best of conjugate gradient (`U`, then `g 10`
  until the area is reached) and `g` followed by Newton steps (`hessian_seek`), capped at
  120 s; if neither got there, the ratio printed is a lower bound.
- tifluid: SurfaceTension from the start mesh (model built inside the timing, kernels warm).
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import evolver, meshes, metrics

REFERENCE = Path(__file__).resolve().parent.parent / "benchmarks" / "tension_reference.json"
SUBDIVISIONS = {2562: 4, 10242: 5}
CAP_S = 120.0
SCRIPTS = {
    "g": "U\nwhile total_area > {target:.15g} do g 10\nquit 0\n",
    "g+hessian_seek": "U\ng 50\nwhile total_area > {target:.15g} do {{ hessian_seek; g 10 }}\nquit 0\n",
}


def start(n_vertices: int):
    return meshes.ellipsoid(1, 1, 2, SUBDIVISIONS[n_vertices])


def _model(v, f, tolerance=1e-8):
    from .models.tension import SurfaceTension
    from .scene import Droplet, Scene
    from .state import State
    from .topology import Topology

    scene = Scene(Topology.of(f), (Droplet(0, meshes.signed_volume(v, f)),))
    return SurfaceTension(scene, tolerance=tolerance), State(np.array(v))


def tifluid_time(v, f, target: float, max_steps: int = 200):
    """(seconds, steps, area) until the area is ≤ target."""
    t0 = time.perf_counter()
    model, state = _model(v, f)
    area = metrics.surface_area(state.x, f)
    while area > target and state.step < max_steps:
        model.step(state)
        area = metrics.surface_area(state.x, f)
    return time.perf_counter() - t0, state.step, area


def evolver_time(v, f, target: float, script: str, cap: float = CAP_S):
    """Seconds for Evolver's process to reach `target` with `script`; None if it did not within cap."""
    with tempfile.TemporaryDirectory(prefix="tifluid-bench-") as tmp:
        folder = Path(tmp)
        (folder / "mesh.fe").write_text(evolver.datafile(v, f))
        (folder / "run.txt").write_text(SCRIPTS[script].format(target=target))
        t0 = time.perf_counter()
        try:
            subprocess.run([evolver.COMMAND, "-x", "-i", "-f", "run.txt", "mesh.fe"], cwd=folder,
                           stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           timeout=cap, check=True)
        except (subprocess.TimeoutExpired, subprocess.CalledProcessError, OSError):
            return None
        return time.perf_counter() - t0


def reference() -> dict:
    return {int(k): v for k, v in json.loads(REFERENCE.read_text())["area"].items()}


def make_reference() -> dict:
    """A* per size: SurfaceTension run to convergence at tolerance 1e-12 (it reaches lower than
    Evolver's conjugate gradient, see the bench)."""
    out = {}
    for n in SUBDIVISIONS:
        v, f = start(n)
        model, state = _model(v, f, tolerance=1e-12)
        while not model.converged and state.step < 100:
            model.step(state)
        out[n] = metrics.surface_area(state.x, f)
    REFERENCE.parent.mkdir(exist_ok=True)
    REFERENCE.write_text(json.dumps({"command": "python -m tifluid.bench_tension --reference",
                                     "area": {str(k): a for k, a in out.items()}}, indent=1) + "\n")
    return out


def bench(sizes=(2562, 10242), out=sys.stdout) -> list:
    """One row per size: tifluid and Evolver seconds to A*(1 + 1e-4), and their ratio."""
    rows = []
    tifluid_time(*meshes.icosphere(1), target=0.0, max_steps=1)  # kernels compiled outside the timings
    for n in sizes:
        v, f = start(n)
        target = reference()[n] * (1 + 1e-4)
        ours, steps, _ = tifluid_time(v, f, target)
        theirs = {s: evolver_time(v, f, target, s) if evolver.available() else None for s in SCRIPTS}
        reached = [t for t in theirs.values() if t is not None]
        best = min(reached) if reached else None
        ratio = f"{best / ours:.1f}x" if best else f">= {CAP_S / ours:.1f}x (Evolver not there in {CAP_S:.0f} s)"
        row = dict(vertices=n, tifluid_s=ours, steps=steps, evolver_s=theirs, ratio=ratio)
        rows.append(row)
        print(f"tension ellipsoid {n}: tifluid {ours:.2f} s ({steps} steps), Evolver "
              + ", ".join(f"{k} {'%.2f s' % t if t else f'> {CAP_S:.0f} s'}" for k, t in theirs.items())
              + f": {ratio}", file=out, flush=True)
    return rows


if __name__ == "__main__":
    if "--reference" in sys.argv:
        print(make_reference())
    else:
        bench()
