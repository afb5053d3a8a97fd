"""The window's session on the liquid model, headless: a poke is a velocity impulse, and a saved
poked drop is the start `tifluid run` continues from."""
import json

import numpy as np

from tifluid.config import presets
from tifluid.app.cli import main
from tifluid.app.viewer import Viewer

SMALL = ["mesh.subdivisions=2", "render.width=48", "render.height=48", "output.video=false"]


def test_a_poke_sets_the_liquid_moving_and_the_saved_state_is_the_runs_start(tmp_path):
    v = Viewer(presets.load("squeeze", SMALL + ["fluid.squeeze_speed=0"]), tmp_path)  # a drop at rest
    for _ in range(3):
        v.advance()
    energy = lambda: v.driver.integrator.metrics(v.driver.state)["kinetic_energy"]
    assert energy() < 1e-20
    x_before = v.driver.state.x.copy()
    v.poke()
    assert np.array_equal(v.driver.state.x, x_before)  # an impulse, not a displacement
    for _ in range(18):  # the real-time factor is measured over every 10 frames
        v.advance()
    assert energy() > 1e-9 and v.realtime > 0
    saved_phi = v.driver.state.phi.copy()
    path = v.save()
    v.close()
    assert path.with_suffix(".npz").is_file()
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--steps", "2", "--quiet"]) == 0
    rows = [l.split(",") for l in (out / "metrics.csv").read_text().splitlines()]
    header = rows[0]
    first = dict(zip(header, rows[1]))
    assert float(first["kinetic_energy"]) > 1e-9  # it starts moving: the poked state, not the preset's rest
    record = json.loads((out / "run.json").read_text())
    assert record["preset"]["run"]["start"].endswith(".npz")
    assert len(saved_phi) == record["mesh"]["vertices"]


def test_reset_brings_a_poked_liquid_back_to_its_start(tmp_path):
    v = Viewer(presets.load("squeeze", SMALL + ["fluid.squeeze_speed=0"]), tmp_path)
    start = v.driver.state.x.copy()
    v.poke()
    for _ in range(3):
        v.advance()
    v.reset()
    assert v.driver.state.step == 0 and np.array_equal(v.driver.state.x, start)
    v.advance()  # and it steps on, at rest again
    assert v.driver.integrator.metrics(v.driver.state)["kinetic_energy"] < 1e-20
    v.close()
