"""Command-line habits: --version, one error prefix, typo hints, --quiet, plain progress off a
terminal, `tifluid render final.ply` framed like the run's last frame, the script format."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=str(ROOT))


def tifluid(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tifluid", *map(str, args)], capture_output=True, text=True,
                          env=ENV, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """The paper preset, 30 steps, frames but no video; stderr is a pipe here, not a terminal."""
    out = tmp_path_factory.mktemp("cli") / "paper"
    proc = tifluid("run", "paper", "--out", out, "--steps", 30, "--set", "output.video=false")
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_version_is_the_packaged_one():
    proc = tifluid("--version")
    version = next(line.split('"')[1] for line in (ROOT / "pyproject.toml").read_text().splitlines()
                   if line.startswith("version ="))
    assert proc.returncode == 0 and proc.stdout.strip() == f"tifluid {version}"


def test_a_misspelt_preset_gets_a_suggestion():
    proc = tifluid("run", "footbal")
    assert proc.returncode == 2
    assert "did you mean 'football'?" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_an_argument_error_has_one_prefix():
    proc = tifluid("run", "paper", "--steps", "x")
    assert proc.returncode == 2
    line, = proc.stderr.strip().splitlines()
    assert line.startswith("tifluid run: error: argument --steps") and line.count("tifluid") == 2  # prefix + hint


def test_progress_off_a_terminal_is_a_few_plain_lines(short_run):
    _, proc = short_run
    assert "\r" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "/30 steps" in line]
    assert 3 <= len(lines) <= 11 and lines[-1].startswith("progress: 30/30 steps (100%")


def test_quiet_leaves_only_the_data_on_stdout(tmp_path):
    proc = tifluid("run", "paper", "--out", tmp_path / "q", "--steps", 3, "--quiet", "--set", "output.frames=false",
                   "--set", "output.video=false")
    assert proc.returncode == 0 and proc.stderr == "" and proc.stdout.strip() == str(tmp_path / "q")


def test_render_of_a_final_mesh_matches_the_runs_last_frame(short_run, tmp_path):
    import imageio.v3 as iio

    out, _ = short_run
    proc = tifluid("render", out / "final.ply", "--out", tmp_path / "final.png")
    assert proc.returncode == 0, proc.stderr
    last = sorted((out / "frames").glob("frame_*.png"))[-1]
    a, b = (iio.imread(p)[..., :3].astype(float) for p in (tmp_path / "final.png", last))
    assert a.shape == b.shape
    assert np.abs(a - b).mean() < 0.5  # the same camera (framed on the start, as the run's frames are)


def test_the_script_format_lists_every_script_command():
    from tifluid.app import cli
    from tifluid.app import view_script

    listed = {line.split()[0] for line in cli.SCRIPT_FORMAT.splitlines() if line.startswith("  ") and line.split()}
    assert set(view_script.COMMANDS) <= listed
    assert "script format" in tifluid("view", "--help").stdout
