"""The two-worker speed-up of a sweep, for `tifluid bench`: the same sweep with `--workers 1`
and on a LocalCluster of `workers`, the cluster's start-up counted apart."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from tifluid.core.errors import TifluidError
from tifluid.sweeps import engine, spec

OVERHEAD_TARGET_S = 0.5  # the bound on the cluster run's overhead per point
# the machine's own ceiling for two processes: one memory-bound numpy loop, alone and two at once
CEILING_LOOP = ("import time, numpy as np\na = np.random.default_rng(0).random(4_000_000)\nt = time.perf_counter()\n"
                "for _ in range(40):\n    np.sort(a[::3]); (a * 1.0001 + 2.0).sum()\nprint(time.perf_counter() - t)")


def speedup(sweep: str = "sweep-wetting", workers: int = 2, repeats: int = 3) -> dict:
    """The headline first: "cluster_overhead_per_point_s" (the cluster run's wall time × its
    workers less the points' own times, over the points: a worker left idle counts too; sweep.json's
    overhead_per_point_s) against "overhead_target_s"; then "speedup" (the points' wall time,
    sweep.json's points_wall_s, in this process over on the cluster: the median of `repeats` pairs
    run one after the other, "speedups" each pair's), "serial_s", "parallel_s" (the median pair's),
    "cluster_start_s" (its start and warm-up), "overhead_per_point_s" (the same overhead in this
    process), "points", and "machine_ceiling" (`machine_ceiling`: what this machine gives two
    processes of plain numpy at best)."""
    pairs = []
    with tempfile.TemporaryDirectory(prefix="tifluid-sweep-bench-") as tmp:
        for k in range(repeats):
            serial = timings(sweep, Path(tmp) / f"serial{k}", 1)
            parallel = timings(sweep, Path(tmp) / f"parallel{k}", workers)
            pairs.append((serial["points_wall_s"] / parallel["points_wall_s"], serial, parallel))
    ratio, serial, parallel = sorted(pairs, key=lambda p: p[0])[len(pairs) // 2]
    return {"cluster_overhead_per_point_s": parallel["overhead_per_point_s"], "overhead_target_s": OVERHEAD_TARGET_S,
            "speedup": ratio, "speedups": [p[0] for p in pairs],
            "serial_s": serial["points_wall_s"], "parallel_s": parallel["points_wall_s"],
            "cluster_start_s": parallel["cluster_start_s"], "overhead_per_point_s": serial["overhead_per_point_s"],
            "points": len(spec.load(sweep).points), "machine_ceiling": machine_ceiling(workers)}


def machine_ceiling(workers: int = 2) -> float:
    """How much faster `workers` copies of a memory-bound numpy loop (CEILING_LOOP, one BLAS
    thread each) finish than one after another: this machine's own ceiling for a sweep's speed-up."""
    env = dict(os.environ, **engine.blas_env(1))

    def start():
        return subprocess.Popen([sys.executable, "-c", CEILING_LOOP], stdout=subprocess.PIPE, text=True, env=env)

    alone = float(start().communicate()[0])
    together = [start() for _ in range(workers)]
    return workers * alone / max(float(p.communicate()[0]) for p in together)


def timings(sweep: str, out: Path, workers: int) -> dict:
    """sweep.json's timings of `tifluid sweep` run in a fresh process (this one's Taichi may run
    with other threads than the points are pinned to), every point done, else TifluidError."""
    subprocess.run([sys.executable, "-m", "tifluid", "sweep", sweep, "--out", str(out), "--workers", str(workers),
                    "--quiet"], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    record = json.loads((out / "sweep.json").read_text())
    statuses = {row["status"] for row in record["rows"]}
    if statuses != {"done"}:
        raise TifluidError(f"sweep {sweep} with {workers} workers: points ended {sorted(statuses)}, not all done")
    return record["timings"]
