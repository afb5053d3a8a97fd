"""`tifluid bench --quick` prints every row and writes the same figures as JSON."""
import json
import subprocess
import sys


def test_quick_bench_prints_every_row(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "tifluid", "bench", "--quick", "--json", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    for needle in ("2562", "10242", "direct ms", "BH ms", "pairs/s", "numpy ms", "threads at N=10242",
                   "raster, 1280 triangles", "viewer loop", "glass 300x300", "paper preset end to end"):
        assert needle in text, needle
    result = json.loads(out.read_text())
    sizes = {row["n"]: row for row in result["steps"]}
    assert set(sizes) == {258, 2562, 10242}
    for row in sizes.values():
        assert row["direct_ms"] > 0 and row["barnes_hut_ms"] > 0 and row["pairs_per_s"] > 0
    assert all(row["numpy_ms"] > 0 for row in sizes.values())
    assert result["threads"]["ms_1_thread"] > 0 and result["paper_run_s"] > 0
    assert set(result["viewer_fps"]) == {"258", "2562", "10242"} and len(result["glass"]) == 3
    assert "bench: step" not in text and "bench: step" in proc.stderr  # progress goes to stderr
