"""A model is a plugin: a toy one (a rigid drift at constant velocity, a timed model), written here
into a folder with its own `*.dist-info` whose entry point (group `tifluid.models`) names it, is
found through PYTHONPATH alone, with no change to tifluid. It runs (`tifluid run`), reports
(`tifluid report`, its own section) and shows in the viewer (`--script`, under Xvfb)."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from tifluid.app.cli import main
from tifluid.geometry import meshes

TOY = '''
"""A rigid drift: every vertex moves by velocity * dt each step."""
import numpy as np

from tifluid.config.fields import spec
from tifluid.models import Integrator
from tifluid.models.registry import Capabilities, Control, Model, ReportSection


class Drift(Integrator):
    def __init__(self, scene, velocity, dt):
        self.scene, self.velocity, self.dt = scene, np.asarray(velocity, float), float(dt)

    def rebuild(self, scene, state):
        self.scene = scene

    def load(self, state):
        pass

    def step(self, state):
        state.x = state.x + self.velocity * self.dt
        state.step, state.time = state.step + 1, state.time + self.dt

    def metrics(self, state):
        return {"drift_distance": float(np.linalg.norm(self.velocity)) * state.time}


def build(preset, scene, state):
    f = preset.forces
    direction = np.asarray(f.drift_direction, float)
    return Drift(scene, f.drift_speed * direction / np.linalg.norm(direction), preset.run.dt or 1 / 64), state


def section(run, preset, name):
    moved = run.first_rows[-1]["drift_distance"]
    return {"distance": moved, "section": {"title": "Toy drift", "lines": [f"The toy drift moved {moved:.4f} m."],
                                           "table": None, "images": []}}, {}


MODEL = Model(
    name="drift", summary="a rigid drift at constant velocity", build=build,
    keys=(("forces", "drift_speed", "float", spec(0.5, range=(0.0, 100.0), doc="toy: speed in m/s")),
          ("forces", "drift_direction", "list", spec([1.0, 0.0, 0.0], range=(-1.0, 1.0), doc="toy: direction"))),
    capabilities=Capabilities(timed=True, metrics=("drift_distance",), report_sections=(ReportSection("drift", section),),
                              controls=(Control("speed", ("forces", "drift_speed"), (0.0, 2.0, 0.01), "drift speed"),)),
)
'''

PRESET = """
name = "toy"
[mesh]
kind = "icosphere"
subdivisions = 2
[forces]
model = "drift"
drift_speed = 0.8
drift_direction = [0.6, 0.8, 0.0]
[run]
dt = 0.015625
duration = 0.5
[render]
width = 96
height = 96
[output]
frames = false
video = false
"""
VELOCITY, DURATION = 0.8 * np.array([0.6, 0.8, 0.0]), 0.5


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """(folder, environment): the toy package, its dist-info and a preset; PYTHONPATH finds them."""
    folder = tmp_path_factory.mktemp("plugin")
    (folder / "toy_drift").mkdir()
    (folder / "toy_drift" / "__init__.py").write_text(TOY)
    info = folder / "toy_tifluid_model-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-tifluid-model\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[tifluid.models]\ndrift = toy_drift:MODEL\n")
    (folder / "toy.toml").write_text(PRESET)
    path = os.pathsep.join(p for p in (str(folder), os.environ.get("PYTHONPATH", "")) if p)
    return folder, dict(os.environ, PYTHONPATH=path)


def tifluid(args, env, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "tifluid", *map(str, args)], env=env, cwd=cwd, text=True,
                          capture_output=True, timeout=timeout)


def ply_vertices(path) -> np.ndarray:
    """The vertices of the runner's binary PLY (float64 x, y, z)."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    n = int(next(line.split()[2] for line in data[:end].decode().splitlines() if line.startswith("element vertex")))
    return np.frombuffer(data, "<f8", count=3 * n, offset=end).reshape(n, 3)


def test_a_plugin_model_runs(plugin):
    folder, env = plugin
    proc = tifluid(["run", "toy.toml", "--out", "run", "--quiet"], env, folder)
    assert proc.returncode == 0, proc.stderr
    record = json.loads((folder / "run" / "run.json").read_text())
    assert record["status"] == "done" and record["model"] == "drift"
    assert record["step"] == 32  # 0.5 s at 1/64 s
    start = meshes.normalised(*meshes.icosphere(2), 1.0)[0]
    moved = ply_vertices(folder / "run" / "final.ply").mean(axis=0) - start.mean(axis=0)
    expected = VELOCITY * DURATION
    assert np.linalg.norm(moved - expected) <= 1e-9 * np.linalg.norm(expected)
    header = (folder / "run" / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "drift_distance" in header


def test_a_plugin_model_has_its_report_section(plugin):
    folder, env = plugin
    proc = tifluid(["report", "toy.toml", "--out", "report", "--quiet"], env, folder)
    assert proc.returncode == 0, proc.stderr
    page = (folder / "report" / "report.html").read_text(encoding="utf-8")
    assert "Toy drift" in page and "The toy drift moved 0.4000 m." in page
    member = json.loads((folder / "report" / "report.json").read_text())["members"][0]
    assert member["model"] == "drift" and member["drift"]["distance"] == pytest.approx(0.4)
    assert member["liquid"] is None  # every model's section key is there


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed (apt-get install xvfb)")
def test_a_plugin_model_shows_in_the_viewer(plugin):
    import imageio.v3 as iio

    folder, env = plugin
    (folder / "script.txt").write_text("wait 5\nset speed 0.5\nwait 3\nscreenshot shot.png\nwait 1\n"
                                       "state state.json\nquit\n")
    xvfb = subprocess.Popen(["Xvfb", "-displayfd", "1", "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        number = xvfb.stdout.readline().decode().strip()
        assert number.isdigit(), "Xvfb did not start"
        proc = tifluid(["view", "toy.toml", "--out", "view", "--script", "script.txt"],
                       dict(env, DISPLAY=f":{number}"), folder, timeout=180)
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)
    assert proc.returncode == 0, proc.stderr
    shot = iio.imread(folder / "shot.png")[..., :3].astype(int)
    image = shot[:96, :96]  # the 96 x 96 render, top left of the window (the panel needs 300 px)
    background = np.array([0.06, 0.07, 0.10]) * 255
    droplet = np.abs(image - background).max(axis=-1) > 40
    assert droplet[32:64, 32:64].mean() > 0.9 and 0.1 < droplet.mean() < 0.9
    state = json.loads((folder / "state.json").read_text())
    assert state["params"] == {"speed": 0.5} and 0 < state["step"] < 9  # the slider restarted it


def test_an_unknown_model_is_one_line_naming_the_registered_ones(tmp_path, capsys):
    code = main(["run", "paper", "--out", str(tmp_path / "o"), "--quiet", "--set", 'forces.model="nope"'])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "[forces] model: expected one of 'paper', 'surface-tension', 'liquid', got 'nope'" in err
    assert not (tmp_path / "o").exists()


def test_an_unknown_model_names_the_plugins_too(plugin, tmp_path):
    folder, env = plugin
    proc = tifluid(["run", "paper", "--out", tmp_path / "o", "--set", 'forces.model="nope"'], env, folder)
    assert proc.returncode == 2 and proc.stdout == "" and proc.stderr.count("\n") == 1
    assert "expected one of 'paper', 'surface-tension', 'liquid', 'drift', got 'nope'" in proc.stderr
