"""`tifluid bench`'s own logic, without timing anything: the best-of rule on a fake clock, and
every measured figure reaching the printed table (and the README's Markdown table)."""
import pytest

from tifluid_bench import bench

RESULT = {  # a measurement as `bench.measure` returns it, with distinctive numbers
    "cpu_count": 2, "load_average": 0.37,
    "steps": [{"n": 258, "direct_ms": 0.161, "barnes_hut_ms": 0.912, "pairs_per_s": 4.13e8, "numpy_ms": 1.53,
               "networkx_ms_per_iter": 55.7},
              {"n": 10242, "direct_ms": 26.7, "barnes_hut_ms": 10.4, "pairs_per_s": 3.93e9, "numpy_ms": 3510.0},
              {"n": 655362, "direct_ms": None, "barnes_hut_ms": 1373.0}],
    "relaxation": {"n": 10242, "steps": 500, "max_rel_diff": 3.9e-4},
    "threads": {"n": 10242, "threads": 2, "ms_1_thread": 26.9, "ms_all_threads": 13.6, "speedup": 26.9 / 13.6},
    "raster_ms_1280_tris_300px": 2.54,
    "viewer_fps": {"258": 280.4, "2562": 192.2, "10242": 38.3},
    "glass": [{"mesh": "octasphere(3)", "vertices": 258, "triangles": 512, "size": "300x300", "ssaa": 1,
               "ms_per_frame": 38.44}],
    "paper_run_s": 1.243,
    "first_use": {"first_simulation_ms": 612.0, "second_simulation_ms": 7.25, "first_renderer_ms": 844.0,
                  "second_renderer_ms": 6.75, "paper_command_s": 1.87},
}


def test_timed_keeps_the_best_call_after_the_warm_up(monkeypatch):
    durations = iter([5.0, 0.30, 0.10, 0.20, 0.25, 0.15])  # the first call compiles: ignored
    now = [0.0]
    monkeypatch.setattr(bench.time, "perf_counter", lambda: now[0])

    def call():
        now[0] += next(durations)

    assert bench.timed(call, min_seconds=0.8, max_calls=5) == pytest.approx(0.10)


def test_the_table_prints_every_figure():
    text = bench.table(RESULT)
    for figure in ("0.16", "0.91", "26.70", "10.40", "2.57x", "3.93 Gpairs/s", "3510.00", "346x",
                   "3.9e-04", "26.90 ms", "13.60 ms", "1.98x", "2.54 ms", "280 fps at N=258",
                   "38 fps at N=10242", "38.4 ms/frame", "1.24 s", "612 ms", "7.2 ms", "844 ms", "6.8 ms", "1.87 s"):
        assert figure in text, figure
    assert "655362" in text and "—" in text  # direct not run at 655362


def test_the_markdown_table_carries_the_same_figures():
    text = bench.markdown_table(RESULT)
    lines = text.splitlines()
    assert lines[0] == "| what | figure |" and lines[1] == "|---|---|"
    for figure in ("0.16 / 26.70 / — ms", "1.53 / 3510.00 ms", "3.93 Gpairs/s", "1 thread 26.90 ms",
                   "13.60 ms: 1.98x", "0.91 / 10.40 / 1373.00 ms", "2.54 ms", "38 ms per frame",
                   "280 / 192 / 38 frames per second", "1.24 s", "within 3.9e-04"):
        assert figure in text, figure
    assert "Measured by `tifluid bench --markdown` on" in text and "2 cores" in text
