"""Sweeps that run: in this process, on a real LocalCluster of 2 workers, through a real `dask
scheduler` and `dask worker` started here on 127.0.0.1, and stopped by SIGINT then --resume.
Every point's metrics.csv is byte-identical whichever way it ran, the sweep file leaving the
threads to the sweep (one per point, in every mode). The points are the surface-tension model on
octaspheres of levels 1 and 2 (18 and 66 vertices), a few steps."""
import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tifluid.sweeps import main

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
SWEEP = """name = "tiny"
[sweep]
preset = "tension-paper"
measures = ["final.sphericity", "vertices", "steps"]
[sweep.set]
"run.steps" = {steps}
"run.max_steps" = {steps}
[sweep.grid]
"mesh.level" = {levels}
[sweep.plot]
x = "vertices"
y = "final.sphericity"
"""
ENV = dict(os.environ, ENABLE_TAICHI_HEADER_PRINT="False", TI_SKIP_VERSION_CHECK="ON")


def sweep_file(folder: Path, steps=5, levels=(1, 2)) -> Path:
    path = folder / "tiny.toml"
    path.write_text(SWEEP.format(steps=steps, levels=list(levels)))
    return path


def metrics(out: Path) -> dict:
    return {p.parent.name: p.read_bytes() for p in sorted((out / "points").glob("*/metrics.csv"))}


def warmed(out: Path) -> bool:
    """Every point ran after its process's start-up (the sweep's warm-up took the import_s that a
    process's first run records), and the warm-up left nothing in the folder."""
    records = [json.loads(p.read_text()) for p in sorted((out / "points").glob("*/run.json"))]
    return bool(records) and all(r["timings"].get("import_s") is None for r in records) and not list(out.glob("tifluid-warm-*"))


def threads(out: Path) -> list:
    """Each point's Taichi threads, as its run.json records them."""
    return [json.loads(p.read_text())["threads"] for p in sorted((out / "points").glob("*/run.json"))]


def cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "tifluid", "sweep", *map(str, args)], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


@pytest.fixture(scope="module")
def here(tmp_path_factory):
    """The sweep run in this process (--workers 1): the reference."""
    folder = tmp_path_factory.mktemp("sweep")
    done = cli(sweep_file(folder), "--out", folder / "here", "--workers", 1, "--quiet")
    assert done.wait(timeout=300) == 0, done.stderr.read()
    return folder


def test_in_process_rows_measure_each_run_folder(here):
    out = here / "here"
    rows = list(csv.DictReader(io.StringIO((out / "sweep.csv").read_text())))
    assert [r["folder"] for r in rows] == ["000-level=1", "001-level=2"]
    for row, level in zip(rows, (1, 2)):
        assert row["status"] == "done" and int(row["vertices"]) == 4 * 4**level + 2  # an octasphere's count
        last = list(csv.DictReader(io.StringIO((out / "points" / row["folder"] / "metrics.csv").read_text())))[-1]
        assert float(row["final.sphericity"]) == float(last["sphericity"]) and int(row["steps"]) == 5
    record = json.loads((out / "sweep.json").read_text())
    assert record["status"] == "done" and record["threads_per_point"] == 1 and len(record["rows"]) == 2
    assert threads(out) == [1, 1] and warmed(out)
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "data:image/png;base64," in (out / "sweep.html").read_text()


def test_local_cluster_gives_the_same_metrics(here, tmp_path):
    result = main.sweep(here / "tiny.toml", tmp_path / "cluster", workers=2, progress=False)
    assert [r["status"] for r in result.rows] == ["done", "done"]
    assert result.record["scheduler"].startswith("tcp://127.0.0.1:")
    assert all(r["worker"].startswith("tcp://127.0.0.1:") for r in result.rows)
    assert metrics(tmp_path / "cluster") == metrics(here / "here") and len(metrics(here / "here")) == 2
    assert threads(tmp_path / "cluster") == [1, 1] and result.record["workers"] == 2 and warmed(tmp_path / "cluster")


def test_remote_scheduler_and_worker_give_the_same_metrics(here, tmp_path):
    from distributed import Client

    info = tmp_path / "scheduler.json"
    started = [subprocess.Popen(["dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                 "--scheduler-file", str(info)], env=ENV, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not info.is_file() or not info.read_text().strip():
            assert time.monotonic() < deadline and started[0].poll() is None, "the scheduler did not start"
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        started.append(subprocess.Popen(["dask", "worker", address, "--nthreads", "1", "--nworkers", "2",
                                         "--host", "127.0.0.1", "--no-dashboard"], env=ENV, cwd=tmp_path, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL))
        with Client(address, timeout=30) as client:  # both worker processes in, before the sweep counts them
            client.wait_for_workers(2, timeout=120)
        done = cli(here / "tiny.toml", "--out", tmp_path / "remote", "--scheduler", address, "--quiet")
        assert done.wait(timeout=300) == 0, done.stderr.read()
        assert started[1].poll() is None  # the sweep left the worker it did not start running
        rows = list(csv.DictReader(io.StringIO((tmp_path / "remote" / "sweep.csv").read_text())))
        assert [r["status"] for r in rows] == ["done", "done"]
        assert metrics(tmp_path / "remote") == metrics(here / "here") and threads(tmp_path / "remote") == [1, 1]
        record = json.loads((tmp_path / "remote" / "sweep.json").read_text())
        assert record["workers"] == 2  # the scheduler's two worker processes, counted for the overhead
    finally:
        for p in reversed(started):
            p.terminate()
        for p in reversed(started):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_sigint_stops_the_cluster_sweep_then_resume_finishes_it(tmp_path):
    path = sweep_file(tmp_path, steps=40, levels=(1, 2, 3, 1, 2, 3))
    out = tmp_path / "out"
    run = cli(path, "--out", out, "--workers", 2)
    deadline = time.monotonic() + 240
    while not list((out / "points").glob("*/run.json")):  # a point came back: the others are under way
        assert time.monotonic() < deadline and run.poll() is None, run.stderr.read() if run.poll() is not None else ""
        time.sleep(0.1)
    sent = time.monotonic()
    run.send_signal(signal.SIGINT)
    assert run.wait(timeout=60) == 130
    stopped_in = time.monotonic() - sent
    assert stopped_in < 2.5, f"SIGINT to exit: {stopped_in:.2f} s; expected within 2 s"
    record = json.loads((out / "sweep.json").read_text())
    statuses = [r["status"] for r in record["rows"]]
    assert record["status"] == "interrupted" and "done" in statuses and "not run" in statuses, statuses
    first = metrics(out)
    resumed = cli(path, "--out", out, "--resume", "--workers", 1, "--quiet")
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read()
    record = json.loads((out / "sweep.json").read_text())
    assert [r["status"] for r in record["rows"]] == ["done"] * 6
    skipped = [r for r in record["rows"] if "earlier run" in r["message"]]
    assert len(skipped) == statuses.count("done")
    final = metrics(out)
    assert all(final[name] == data for name, data in first.items() if name in {r["folder"] for r in skipped})
    for a, b in ((0, 3), (1, 4), (2, 5)):  # the same point twice: the same bytes
        assert final[record["rows"][a]["folder"]] == final[record["rows"][b]["folder"]]


def test_a_lost_workers_point_is_run_again(tmp_path):
    """A worker process killed while it runs a point (its nanny starts a new one): Dask runs the
    point again, and the sweep ends with every point done, the same bytes as a point never lost."""
    import threading

    from distributed import Client, LocalCluster

    path = sweep_file(tmp_path, steps=60, levels=(3, 3))
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                      env={"OMP_NUM_THREADS": "1"}) as cluster, Client(cluster) as client:
        ended = {}
        sweeping = threading.Thread(target=lambda: ended.update(result=main.sweep(
            path, tmp_path / "out", scheduler=cluster.scheduler_address, progress=False)))
        sweeping.start()
        deadline = time.monotonic() + 240
        while not any(client.processing().values()):
            assert time.monotonic() < deadline and sweeping.is_alive(), "no point started"
            time.sleep(0.05)
        busy = next(address for address, keys in client.processing().items() if keys)
        killed = next(n.process.pid for n in cluster.workers.values() if n.worker_address == busy)
        os.kill(killed, signal.SIGKILL)
        sweeping.join(timeout=300)
        assert not sweeping.is_alive()
    rows = ended["result"].rows
    assert [r["status"] for r in rows] == ["done", "done"], [r["message"] for r in rows]
    assert busy not in {r["worker"] for r in rows}  # the point that was on the killed worker ran elsewhere
    first, second = metrics(tmp_path / "out").values()
    assert first == second  # the point run again gives the bytes of the one never lost
