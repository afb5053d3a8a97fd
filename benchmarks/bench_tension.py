"""Speed of the surface-tension minimiser against Surface Evolver at fixed topology.

Problem: the ellipsoid 1:1:2 on an icosphere (2562 and 10242 vertices), volume kept. Both tools
are timed until their area reaches A*·(1 + 1e-4), with A* the lowest area either reached when
run to convergence, stored in benchmarks/tension_reference.json (made by
`python -m tifluid_bench.bench_tension --reference`).

- Evolver: its own process, start included, best of conjugate gradient (`U`, then `g 10`
  until the area is reached) and `g` followed by Newton steps (`hessian_seek`), capped at
  120 s; if neither got there, the ratio printed is a lower bound.
- tifluid: the whole `tifluid run tension-ellipsoid` command on the same mesh, its own process,
  start-up included, Taichi's disk cache warm, stopped by its own convergence test at a relative
  area change of 1e-5 a step (its final area is then checked to be at or below A*(1 + 1e-4)).
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tifluid.io import evolver, mesh_files
from tifluid.geometry import meshes
from tifluid.geometry import metrics

REFERENCE = Path(__file__).resolve().parent / "tension_reference.json"  # package data of tifluid_bench
SUBDIVISIONS = {2562: 4, 10242: 5}
CAP_S = 120.0
TOLERANCE = 1e-5  # the run's stop: relative area change per step; its area is then checked <= A*(1 + 1e-4)
SCRIPTS = {
    "g": "U\nwhile total_area > {target:.15g} do g 10\nquit 0\n",
    "g+hessian_seek": "U\ng 50\nwhile total_area > {target:.15g} do {{ hessian_seek; g 10 }}\nquit 0\n",
}


def start(n_vertices: int):
    return meshes.ellipsoid(1, 1, 2, SUBDIVISIONS[n_vertices])


def _model(v, f, tolerance=1e-8):
    from tifluid.models.tension.minimiser import SurfaceTension
    from tifluid.core.scene import Droplet, Scene
    from tifluid.core.state import State
    from tifluid.core.topology import Topology

    scene = Scene(Topology.of(f), (Droplet(0, meshes.signed_volume(v, f)),))
    return SurfaceTension(scene, tolerance=tolerance), State(np.array(v))


def tifluid_time(v, f, target: float, n_vertices: int):
    """(seconds, steps, area): the whole `tifluid run tension-ellipsoid` command at this size, as
    its own process (start-up included, Taichi's disk cache warm), run until its area changes by
    less than TOLERANCE a step; the area is its final.ply's, checked against `target`."""
    radius = meshes.equal_volume_radius(meshes.signed_volume(v, f))  # the bench's mesh, unscaled
    with tempfile.TemporaryDirectory(prefix="tifluid-bench-") as tmp:
        command = [sys.executable, "-m", "tifluid", "run", "tension-ellipsoid", "--out", str(Path(tmp) / "run"),
                   "--quiet", "--set", f"mesh.subdivisions={SUBDIVISIONS[n_vertices]}",
                   "--set", f"mesh.radius={radius!r}", "--set", "output.frames=false", "--set", "output.video=false",
                   "--set", f"run.tolerance={TOLERANCE!r}"]
        t0 = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        seconds = time.perf_counter() - t0
        final = mesh_files.load(Path(tmp) / "run" / "final.ply")
        steps = json.loads((Path(tmp) / "run" / "run.json").read_text())["step"]
    return seconds, steps, metrics.surface_area(*final)


def evolver_time(v, f, target: float, script: str, cap: float = CAP_S):
    """Seconds for Evolver's process to reach `target` with `script`; None if it did not within cap."""
    return evolver.seconds_to_run(evolver.datafile(v, f), SCRIPTS[script].format(target=target), cap)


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
    REFERENCE.write_text(json.dumps({"command": "python -m tifluid_bench.bench_tension --reference",
                                     "area": {str(k): a for k, a in out.items()}}, indent=1) + "\n")
    return out


def bench(sizes=(2562, 10242), out=sys.stdout) -> list:
    """One row per size: tifluid and Evolver seconds to A*(1 + 1e-4), and their ratio."""
    rows = []
    v, f = start(sizes[0])
    tifluid_time(v, f, 0.0, sizes[0])  # a warm-up run: Taichi's disk cache holds the kernels
    for n in sizes:
        v, f = start(n)
        target = reference()[n] * (1 + 1e-4)
        ours, steps, area = tifluid_time(v, f, target, n)
        if area > target:
            raise RuntimeError(f"tension bench: tifluid ended at area {area} above A*(1 + 1e-4) = {target}")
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
