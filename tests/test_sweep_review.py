"""Sweeps, checked where a review found them wrong: one thread count in every mode, --out '',
progress lines, final.COLUMN checked up front, --workers with --scheduler, tasks that come back
cancelled, --resume of the same sweep spelled another way, a Ctrl-C while the cluster starts,
the plot's sort, the bench's keys and folder names of keys that share a last part."""
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from tifluid.config import presets
from tifluid.core.errors import BadInput, TifluidError
from tifluid.io import files as fileio
from tifluid.sweeps import bench, engine, main, outputs, points, spec

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
HEAD = '[sweep]\npreset = "tension-paper"\nmeasures = ["vertices"]\n'
ENV = dict(os.environ, ENABLE_TAICHI_HEADER_PRINT="False", TI_SKIP_VERSION_CHECK="ON")


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_every_point_gets_one_thread_unless_the_sweep_says(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 8)  # more cores than points: the count must not follow them
    s = spec.load(write(tmp_path, HEAD + '[sweep.grid]\n"mesh.level" = [1, 2]\n'))
    assert s.threads == 1 and [spec.point_data(s, p, s.threads)["run"]["threads"] for p in s.points] == [1, 1]
    assert spec.default_workers() == 8
    s = spec.load(write(tmp_path, HEAD + 'threads = 3\n[sweep.grid]\n"mesh.level" = [1]\n'))
    assert spec.point_data(s, s.points[0], s.threads)["run"]["threads"] == 3


def test_empty_out_is_refused_and_the_current_folder_kept(tmp_path):
    path = write(tmp_path, HEAD + '[sweep.grid]\n"mesh.level" = [1]\n')
    (tmp_path / "points").mkdir()
    (tmp_path / "points" / "keep").write_text("mine")
    done = subprocess.run([sys.executable, "-m", "tifluid", "sweep", str(path), "--out", "", "--overwrite"],
                          cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--out ''" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert (tmp_path / "points" / "keep").read_text() == "mine"
    with pytest.raises(BadInput, match="--out ''"):
        main.sweep(path, "", workers=1, progress=False)


def test_progress_off_a_terminal_is_a_few_lines(tmp_path, capsys):
    seeds = ", ".join(map(str, range(40)))  # 40 points that fail at once: [mesh] level 99 is out of range
    path = write(tmp_path, HEAD + f'[sweep.set]\n"mesh.level" = 99\n[sweep.grid]\n"run.seed" = [{seeds}]\n')
    result = main.sweep(path, tmp_path / "out", workers=1, progress=True)
    assert [r["status"] for r in result.rows] == ["failed"] * 40
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("tifluid: sweep: ")]
    assert 5 <= len(lines) <= 12 and "40/40 points (100%" in lines[-1], lines
    assert all("s left)" in line for line in lines[:-1]), lines  # the time left, at the pace so far


@pytest.mark.parametrize("measure, preset, known", [
    ("final.sphericity", "tension-paper", True), ("final.no_such_column", "tension-paper", False),
    ("final.residual", "tension-paper", True), ("final.mode_l2", "tension-paper", False),
    ("final.mode_l2", "wobble", True), ("final.wall0_cap_height", "sessile", True),
    ("final.wall1_cap_height", "sessile", False), ("final.wall0_cap_height", "wobble", False),
])
def test_final_column_is_checked_before_any_point(tmp_path, measure, preset, known):
    path = write(tmp_path, f'[sweep]\npreset = "{preset}"\nmeasures = ["{measure}"]\n[sweep.grid]\n"run.seed" = [1]\n')
    if known:
        assert spec.load(path).measures == [measure]
    else:
        with pytest.raises(BadInput, match=f"writes no metrics.csv column '{measure[6:]}'"):
            spec.load(path)


def test_a_point_of_another_model_is_checked_against_its_columns(tmp_path):
    path = write(tmp_path, '[sweep]\npreset = "tension-paper"\nmeasures = ["final.residual"]\n'
                 '[sweep.grid]\n"forces.model" = ["surface-tension", "paper"]\n')
    with pytest.raises(BadInput, match="model 'paper' writes no metrics.csv column 'residual'"):
        spec.load(path)


def test_workers_with_a_scheduler_is_refused_by_sweep_itself(tmp_path):
    path = write(tmp_path, HEAD + '[sweep.grid]\n"mesh.level" = [1]\n')
    with pytest.raises(BadInput, match="--workers and --scheduler"):
        main.sweep(path, tmp_path / "out", workers=2, scheduler="tcp://127.0.0.1:1", progress=False)
    assert not (tmp_path / "out").exists()


class FakeFuture:
    def __init__(self, status, value=None):
        self.status, self.value = status, value

    def result(self):
        return self.value

    def exception(self):
        if self.status == "cancelled":
            raise AssertionError("a cancelled future's exception() raises CancelledError")
        return RuntimeError("worker died")

    def done(self):
        return True


class FakeClient:
    loop = None

    def __init__(self, statuses):
        self.statuses = list(statuses)

    def submit(self, fn, job, **kwargs):
        status = self.statuses[job.index]
        return FakeFuture(status, {"index": job.index, "status": "done"} if status == "finished" else None)

    def cancel(self, futures, force=False):
        pass


def test_tasks_that_do_not_finish_are_failed_rows(monkeypatch, tmp_path):
    import distributed

    monkeypatch.setattr(distributed, "as_completed", lambda futures, loop=None: list(futures)[::-1])
    eng = engine.Engine(2, None, 1)
    eng.client = FakeClient(["finished", "cancelled", "error", "lost"])
    jobs = [engine.Job(k, f"{k:03d}", {}, "s", ".", 1) for k in range(4)]
    got = []
    eng.run(jobs, tmp_path, got.append)
    by_index = {r["index"]: r for r in got}
    assert sorted(by_index) == [0, 1, 2, 3] and by_index[0]["status"] == "done"
    assert [by_index[k]["status"] for k in (1, 2, 3)] == ["failed"] * 3
    assert by_index[1]["message"] == "lost: cancelled" and by_index[2]["message"] == "lost: worker died"


def test_resume_takes_the_same_sweep_by_name_or_path(tmp_path):
    by_name = spec.load("sweep-wetting")
    by_path = spec.load(os.path.relpath(presets.PRESET_DIR / "sweep-wetting.toml"))
    assert by_name.source != by_path.source
    fileio.write_json(tmp_path / "sweep.json", {"sweep": by_name.to_dict()})
    main.prepare(tmp_path, by_path, resume=True, overwrite=False)  # no BadInput
    other = spec.load("sweep-rayleigh")
    with pytest.raises(BadInput, match="the sweep differs"):
        main.prepare(tmp_path, other, resume=True, overwrite=False)


def test_resume_does_not_read_a_fifo(tmp_path):
    os.mkfifo(tmp_path / "sweep.json")
    caught = []

    def attempt():
        try:
            main.prepare(tmp_path, spec.load("sweep-wetting"), resume=True, overwrite=False)
        except BadInput as exc:
            caught.append(str(exc))

    reader = threading.Thread(target=attempt, daemon=True)
    reader.start()
    reader.join(20)
    if reader.is_alive():  # blocked opening the FIFO: unblock it, then fail
        with open(tmp_path / "sweep.json", "w"):
            pass
        pytest.fail("--resume blocked reading a FIFO sweep.json")
    assert caught and "nothing to --resume" in caught[0]


def test_ctrl_c_while_the_cluster_starts_leaves_no_worker(monkeypatch):
    import psutil
    from distributed import Client

    started = []
    wait = Client.wait_for_workers

    def interrupted(self, n_workers, timeout=None):
        wait(self, n_workers, timeout=60)
        # the worker processes spawned when Ctrl-C comes, as the scheduler knows them
        started.extend(self.run(os.getpid).values())
        raise KeyboardInterrupt

    monkeypatch.setattr(Client, "wait_for_workers", interrupted)
    eng = engine.Engine(2, None, 1, say=lambda text: None)
    with pytest.raises(KeyboardInterrupt):
        eng.start()
    pids = list(started)
    assert len(pids) == 2 and all(psutil.pid_exists(p) for p in pids)
    eng.close()
    for pid in pids:
        assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_plot_sort_ignores_the_theory_on_ties():
    rows = [{"x": 1.0, "y": 2.0, "t": None}, {"x": 1.0, "y": 2.0, "t": 3.0}]
    png = outputs.plot_png(rows, {"x": "x", "y": "y", "theory": "t", "log_x": False, "log_y": False}, "ties")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_bench_heads_with_the_clusters_overhead_and_takes_the_median_pair(monkeypatch):
    serial = iter([8.0, 6.0, 10.0])  # against 4 s on the cluster each time: 2x, 1.5x, 2.5x

    def timings(sweep, out, workers):
        return {"points_wall_s": next(serial) if workers == 1 else 4.0, "cluster_start_s": 0.0 if workers == 1 else 2.0,
                "overhead_per_point_s": 0.1 if workers == 1 else 0.3}

    monkeypatch.setattr(bench, "timings", timings)
    monkeypatch.setattr(bench, "machine_ceiling", lambda workers: 1.6)
    got = bench.speedup("sweep-wetting", 2)
    assert next(iter(got)) == "cluster_overhead_per_point_s" and got["cluster_overhead_per_point_s"] == 0.3
    assert got["machine_ceiling"] == 1.6
    assert got["overhead_per_point_s"] == 0.1 and got["overhead_target_s"] == 0.5
    assert got["speedup"] == 2.0 and got["speedups"] == [2.0, 1.5, 2.5] and got["serial_s"] == 8.0
    assert got["cluster_start_s"] == 2.0 and got["points"] == 8


def test_the_bench_refuses_a_sweep_whose_points_did_not_all_finish(tmp_path, monkeypatch):
    """A speed-up of failed points is no figure: the bench says so instead."""
    def fake_run(args, **kwargs):
        out = Path(args[args.index("--out") + 1])
        out.mkdir(parents=True)
        (out / "sweep.json").write_text(json.dumps({"timings": {}, "rows": [{"status": "done"}, {"status": "failed"}]}))

    monkeypatch.setattr(bench.subprocess, "run", fake_run)
    with pytest.raises(TifluidError, match="not all done"):
        bench.timings("sweep-wetting", tmp_path / "s", 1)


def test_folder_names_tell_keys_with_one_last_part_apart():
    point = {"walls.0.contact_angle": 20.0, "walls.1.contact_angle": 30.0, "mesh.level": 2}
    assert points.folder_name(0, point, 5) == "000-0.contact_angle=20,1.contact_angle=30,level=2"
    assert points.folder_name(1, {"walls.0.point": 1, "droplets.0.point": 2}, 5) == \
        "001-walls.0.point=1,droplets.0.point=2"
    assert points.folder_name(2, {"walls.0.contact_angle": 20.0}, 5) == "002-contact_angle=20"


def test_plot_series_draws_one_line_per_value_of_its_key():
    rows = [{"kind": k, "n": n, "e_error": e} for k, n, e in
            (("ico", 42, 0.02), ("uv", 80, 0.05), ("ico", 162, 0.005), ("uv", 288, 0.01), ("ico", 642, None))]
    plot = {"x": "n", "y": "e.error", "theory": None, "log_x": True, "log_y": True, "series": "kind"}
    lines = outputs.plot_figure(rows, plot, "series").axes[0].get_lines()
    assert [line.get_label() for line in lines] == ["kind = ico", "kind = uv"]
    assert [list(line.get_xdata()) for line in lines] == [[42, 162], [80, 288]]  # sorted, the unmeasured left out
    assert list(lines[0].get_ydata()) == [0.02, 0.005]


def test_plot_ticks_an_integer_key_at_integers_only():
    rows = [{"l": l, "T": 1.0 / l} for l in (2, 3, 4, 5)]
    ticks = outputs.plot_figure(rows, {"x": "l", "y": "T", "theory": None, "log_x": False, "log_y": True},
                                "ticks").axes[0].get_xticks()
    assert len(ticks) and all(float(t).is_integer() for t in ticks)
