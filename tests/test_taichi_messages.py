"""Taichi's own C++ messages never reach the user: a locked kernel cache (two processes at once)
and arch = "gpu" without a GPU give at most tifluid's one line."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GPU_LINE = "tifluid: no GPU found: running on the CPU"


def quick_run(tmp_path, *sets, env=None):
    args = [sys.executable, "-m", "tifluid", "run", "paper", "--out", str(tmp_path / "run"), "--steps", "2", "--quiet",
            "--set", "output.frames=false", "--set", "output.video=false", *sum((["--set", s] for s in sets), [])]
    return subprocess.run(args, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT), **(env or {})))


def test_a_locked_kernel_cache_says_nothing(tmp_path):
    cache = tmp_path / "ticache"
    cache.mkdir()
    (cache / "ticache.lock").touch()  # what another tifluid process holds while it opens the cache
    proc = quick_run(tmp_path, env={"TI_OFFLINE_CACHE_FILE_PATH": str(cache)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and proc.stdout.strip() == str(tmp_path / "run")


def test_gpu_without_a_gpu_is_one_line_at_most(tmp_path):
    proc = quick_run(tmp_path, 'run.arch="gpu"')
    assert proc.returncode == 0, proc.stderr
    assert "libcuda" not in proc.stderr + proc.stdout and "RHI" not in proc.stderr + proc.stdout
    assert set(proc.stderr.splitlines()) <= {GPU_LINE}
    assert proc.stdout.strip() == str(tmp_path / "run")
