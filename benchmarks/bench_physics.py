"""`tifluid bench`'s rows for the physical models, each measured side by side in one run:

- surface tension: the whole `tifluid run` against Surface Evolver on the same fixed-topology
  problem (tifluid_bench.bench_tension);
- liquid: ms per step at 642 and 2562 vertices, DtN errors on the unit sphere, Rayleigh periods
  (tifluid_bench.bench_liquid);
- the liquid on a wall: a step of sessile-wobble against the closed drop it mirrors
  (tifluid_bench.bench_liquid_walls);
- merging: a merge at rest, as a whole `tifluid run merge`.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def measure(quick: bool, log) -> dict:
    from tifluid_bench import bench_liquid
    from tifluid_bench import bench_tension

    out: dict = {}
    log("surface tension vs Surface Evolver")
    out["tension"] = bench_tension.bench(sizes=(2562,) if quick else (2562, 10242), out=_Quiet())
    log("liquid: ms per step, DtN, Rayleigh")
    out["liquid_steps"] = [bench_liquid.step_ms(n) for n in (642, 2562)]
    out["dtn"] = [bench_liquid.dtn_errors(n) for n in ((642,) if quick else (642, 2562))]
    out["rayleigh"] = [bench_liquid.rayleigh(642, l) for l in (2, 3)]
    log("liquid on a wall: a step against the closed drop it mirrors")
    from tifluid_bench import bench_liquid_walls

    out["wall_step"] = bench_liquid_walls.step_cost()
    log("merge at rest, whole run")
    out["merge_run_s"] = _run_s("merge")
    log("sweep-wetting: --workers 1, then a 2-worker LocalCluster")
    from tifluid.sweeps.bench import speedup

    out["sweep"] = speedup("sweep-wetting", 2)
    return out


def _run_s(preset: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="tifluid-bench-") as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "tifluid", "run", preset, "--out", str(Path(tmp) / "r"), "--quiet",
                        "--set", "output.frames=false", "--set", "output.video=false"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        seconds = time.perf_counter() - t0
        record = json.loads((Path(tmp) / "r" / "run.json").read_text())
    return {"seconds": seconds, "steps": record["step"], "status": record["status"]}


class _Quiet:
    def write(self, _text):
        pass

    def flush(self):
        pass


def lines(result: dict) -> list:
    """(what, figure) rows for the table and the README."""
    rows = []
    from tifluid_bench.bench_tension import line

    for r in result.get("tension", ()):
        rows.append((f"surface tension, ellipsoid 1:1:2, {r['vertices']} vertices, to A*(1 + 1e-4): whole "
                     "`tifluid run` vs Surface Evolver's scripts", line(r)))
    for r in result.get("liquid_steps", ()):
        rows.append((f"liquid step, {r['vertices']} vertices",
                     f"{r['ms_per_step']:.1f} ms best, {r['ms_mean']:.1f} ms mean "
                     f"({r['ms_assembly']:.1f} ms BEM assembly, {r['gmres_iterations']} GMRES iterations)"))
    for r in result.get("dtn", ()):
        errors = " / ".join(f"{100 * r[f'error_l{l}']:.2f}" for l in (1, 2, 3, 4))
        rows.append((f"DtN error on the unit sphere, l = 1..4, {r['vertices']} vertices", f"{errors} %"))
    for r in result.get("rayleigh", ()):
        rows.append((f"Rayleigh period l = {r['l']}, {r['vertices']} vertices, ε = 0.03",
                     f"{100 * r['period_error']:+.2f} % (energy drift {100 * r['energy_drift_end']:.2f} % of the "
                     f"oscillation energy, volume {r['volume_drift']:.0e})"))
    if "wall_step" in result:
        from tifluid_bench.bench_liquid_walls import cost_line

        rows.append(("liquid on a wall, a step against the closed mirrored drop's, best of alternating blocks",
                     cost_line(result["wall_step"])))
    if "merge_run_s" in result:
        m = result["merge_run_s"]
        rows.append(("`merge` preset end to end (two drops unite and round, no frames)",
                     f"{m['seconds']:.2f} s, {m['steps']} steps, {m['status']}"))
    if "sweep" in result:
        w = result["sweep"]
        rows.append((f"`tifluid sweep sweep-wetting` ({w['points']} points), 2 local Dask workers vs `--workers 1`, "
                     f"{len(w['speedups'])} pairs, each sweep in a fresh process",
                     f"{w['speedup']:.2f}x, the median ({', '.join(f'{r:.2f}' for r in sorted(w['speedups']))}; "
                     f"{w['serial_s']:.1f} s vs {w['parallel_s']:.1f} s of points, each process's start-up and the "
                     f"cluster's, {w['cluster_start_s']:.1f} s, apart); overhead per point on the cluster "
                     f"{w['cluster_overhead_per_point_s']:.2f} s (target ≤ {w['overhead_target_s']:g} s), "
                     f"{w['overhead_per_point_s']:.2f} s in-process; this machine's own ceiling, two processes of "
                     f"a memory-bound numpy loop against one after the other: {w['machine_ceiling']:.2f}x"))
    return rows
