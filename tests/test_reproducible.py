"""Bit-identical results whatever the thread count (gathers, no float atomics), and
`repulsion = "auto"` picking the solver it documents (direct below 6000 vertices, else
Barnes-Hut), each compared byte for byte with the explicit choice."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def final_ply(tmp_path, name, preset, *sets):
    out = tmp_path / name
    args = [sys.executable, "-m", "tifluid", "run", preset, "--out", str(out), "--quiet",
            "--set", "output.frames=false", "--set", "output.video=false", *sum((["--set", s] for s in sets), [])]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr
    return (out / "final.ply").read_bytes()


@pytest.mark.parametrize("repulsion", ["direct", "barnes-hut"])
def test_one_thread_and_two_give_the_same_bytes(tmp_path, repulsion):
    sets = ("run.steps=40", f'forces.repulsion="{repulsion}"', "mesh.perturb=0.05")
    one = final_ply(tmp_path, "one", "icosphere", "run.threads=1", *sets)
    two = final_ply(tmp_path, "two", "icosphere", "run.threads=2", *sets)
    assert one == two


def test_auto_repulsion_is_direct_below_6000_vertices_and_barnes_hut_above(tmp_path):
    small = ("run.steps=20", "mesh.perturb=0.05")  # icosphere 3: 642 vertices
    auto = final_ply(tmp_path, "auto-small", "icosphere", 'forces.repulsion="auto"', *small)
    assert auto == final_ply(tmp_path, "direct-small", "icosphere", 'forces.repulsion="direct"', *small)
    assert auto != final_ply(tmp_path, "bh-small", "icosphere", 'forces.repulsion="barnes-hut"', *small)
    large = ("run.steps=2", "mesh.subdivisions=5")  # 10242 vertices
    auto = final_ply(tmp_path, "auto-large", "icosphere", 'forces.repulsion="auto"', *large)
    assert auto == final_ply(tmp_path, "bh-large", "icosphere", 'forces.repulsion="barnes-hut"', *large)
    assert auto != final_ply(tmp_path, "direct-large", "icosphere", 'forces.repulsion="direct"', *large)
