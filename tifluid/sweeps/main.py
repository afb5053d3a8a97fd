"""`tifluid sweep` and `tifluid.sweep(...)`: a sweep file's points run (engine), each into
DIR/points/NNN-key=value.../ (an ordinary run folder), measured (measures) and tabulated
(outputs). Everything is checked, and a --scheduler reached, before anything is written."""
from __future__ import annotations

import json
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tifluid.config import presets
from tifluid.core.errors import BadInput
from tifluid.io import files as fileio
from tifluid.io.progress import progress_bar
from tifluid.sim import runner
from tifluid.sweeps import engine, measures, outputs, spec
from tifluid.sweeps.points import folder_name

DONE = ("done", "incomplete")  # a point with one of these in its run.json is not run again by --resume
OWN_FILES = ("sweep.csv", "sweep.json", "sweep.png", "sweep.html")


@dataclass
class Result:
    out: Path
    rows: list = field(default_factory=list)
    status: str = "done"        # done | interrupted
    record: dict = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        return 130 if self.status == "interrupted" else 0


def prepare(out: Path, sweep: spec.Sweep, resume: bool, overwrite: bool, clean: bool = True) -> None:
    """BadInput unless `out` can take the sweep; with `clean`, what --overwrite replaces goes."""
    if out.exists() and not out.is_dir():
        raise BadInput(f"{out}: exists and is not a folder; expected an output folder")
    if resume:
        try:
            before = fileio.read_json(out / "sweep.json", "a sweep's record")["sweep"]
            before = fileio.json_ready(spec.comparable(before))
        except (OSError, ValueError, KeyError, TypeError, AttributeError):  # BadInput is a ValueError
            raise BadInput(f"{out}/sweep.json: missing or unreadable; nothing to --resume (run without it)") from None
        if before != fileio.json_ready(spec.comparable(sweep.to_dict())):
            raise BadInput(f"{out}: the sweep differs from the one this folder holds; --resume needs the same sweep")
        return
    if out.is_dir() and any(p.name != fileio.LOCK_NAME for p in out.iterdir()):
        if not overwrite:
            raise BadInput(f"{out}: output folder is not empty; pass --overwrite to replace it or --resume to continue")
        if not clean:
            return
        for leftover in (out / "points", *out.glob(engine.WARM_PREFIX + "*")):  # a warm-up a kill left behind too
            shutil.rmtree(leftover, ignore_errors=True)
        for name in OWN_FILES:
            (out / name).unlink(missing_ok=True)


def finished(folder: Path) -> bool:
    try:
        return json.loads((folder / "run.json").read_text(encoding="utf-8"))["status"] in DONE
    except (OSError, ValueError, KeyError, TypeError):
        return False


def receive(folder: Path, files: dict) -> None:
    """A worker's files written into the point's folder (replacing what an earlier try left)."""
    if folder.exists():
        shutil.rmtree(folder)
    for name, data in files.items():
        path = folder / name
        if Path(name).is_absolute() or ".." in Path(name).parts:
            continue  # a worker sends relative names only; anything else is not written
        path.parent.mkdir(parents=True, exist_ok=True)
        fileio.write_bytes(path, data)


def sweep(path, out, *, workers: int | None = None, scheduler: str | None = None, resume: bool = False,
          overwrite: bool = False, max_points: int = spec.MAX_POINTS, progress: bool = True) -> Result:
    """Run a sweep file (a path, or a shipped sweep's name) into the folder `out`; returns its
    rows. Raises BadInput (nothing started) for a bad sweep or an unreachable scheduler."""
    started = time.perf_counter()
    if scheduler and workers:
        raise BadInput("--workers and --scheduler: expected one of them (a scheduler's workers are its own)")
    if not str(out).strip():
        raise BadInput(f"--out {str(out)!r}: expected a folder's path (an empty one would be the current folder)")
    sw = spec.load(path, max_points)
    out = Path(out)
    names = [folder_name(k, p, len(sw.points)) for k, p in enumerate(sw.points)]
    datas = [spec.point_data(sw, p, sw.threads) for p in sw.points]
    say = (lambda text: print(text, file=sys.stderr, flush=True)) if progress else (lambda text: None)
    prepare(out, sw, resume, overwrite, clean=False)  # BadInput before anything starts
    eng = engine.Engine(None if scheduler else workers or spec.default_workers(), scheduler, sw.threads, say)
    try:
        eng.start()  # BadInput for an unreachable scheduler: nothing written yet
        with fileio.lock_folder(out):
            prepare(out, sw, resume, overwrite)
            return _sweep(sw, out, eng, names, datas, resume, progress, started)
    finally:
        eng.close()


def _sweep(sw, out, eng, names, datas, resume, progress, started) -> Result:
    points_dir = out / "points"
    points_dir.mkdir(parents=True, exist_ok=True)
    columns = measures.columns(sw.measures)
    rows = [{"point": k, **p, **{c: None for c in columns}, "status": "not run", "message": "", "wall_s": None,
             "worker": "", "folder": names[k]} for k, p in enumerate(sw.points)]
    record = {"sweep": sw.to_dict(), "versions": runner.versions(), "scheduler": eng.address or "this process",
              "dashboard": eng.dashboard, "workers": eng.workers, "threads_per_point": eng.threads,
              "timings": {"cluster_start_s": eng.start_s}}
    jobs = []
    for k, name in enumerate(names):
        if resume and finished(points_dir / name):
            rows[k].update(status="done", message="from an earlier run (--resume)")
            measure(sw, rows[k], points_dir / name, datas[k])
        else:
            jobs.append(engine.Job(k, name, datas[k], f"{sw.source}: point {name}", sw.base_dir, eng.threads))
    fileio.write_json(out / "sweep.json", record | {"status": "running", "rows": rows})  # what --resume checks
    point_s, bar = 0.0, None

    def on_result(result: dict) -> None:
        nonlocal point_s
        row = rows[result["index"]]
        folder = points_dir / row["folder"]
        if result["files"]:
            receive(folder, result["files"])
        row.update(status=result["status"], message=result["message"], wall_s=result["wall_s"],
                   worker=result["worker"])
        point_s += result["wall_s"]
        if result["status"] != "failed" and (folder / "run.json").is_file():
            measure(sw, row, folder, datas[result["index"]])
        bar.update(1)

    status, t = "done", time.perf_counter()
    try:
        if jobs:  # each process's start-up, before the points' clock starts (counted as the cluster's start)
            eng.warm(jobs[0], out)
            record["timings"]["cluster_start_s"], t = eng.start_s, time.perf_counter()
        bar = progress_bar(progress, len(jobs), desc="tifluid: sweep", unit="points")
        eng.run(jobs, points_dir, on_result)
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - t
        record["status"] = status
        record["timings"].update(points_wall_s=wall, points_own_s=point_s, total_s=time.perf_counter() - started,
                                 overhead_per_point_s=(wall * eng.workers - point_s) / len(jobs) if jobs else 0.0)
        with engine.ignored_signals():
            outputs.write_all(out, record, rows, outputs.table_columns(sw.keys, columns), pages=status == "done")
    return Result(out=out, rows=rows, status=status, record=record)


def measure(sw, row: dict, folder: Path, data: dict) -> None:
    """The point's measures (and theories, errors) into its row; what failed goes to its message."""
    try:
        preset = presets.from_dict(data, source=f"{sw.source}: point {row['folder']}", base_dir=sw.base_dir)
    except BadInput as exc:
        row["message"] = str(exc)
        return
    values, problems = measures.evaluate(folder, preset, sw.measures)
    row.update(values)
    if problems:
        row["message"] = "; ".join(m for m in (row["message"], problems) if m)
