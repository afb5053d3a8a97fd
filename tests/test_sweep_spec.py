"""Sweep files: points (grid, zip, cases), safe folder names, the shipped sweeps, and every bad
input refused with one line and exit 2 before anything starts."""
import itertools
import subprocess
import sys

import pytest

from tifluid.config import presets
from tifluid.core.errors import BadInput
from tifluid.sweeps import measures, points, spec

BAD = {
    "unknown key": ('[sweep.grid]\n"mesh.levle" = [1, 2]\n', "unknown key 'levle' in [mesh]"),
    "unknown section": ('[sweep.grid]\n"mesh_level" = [1, 2]\n', "expected section.key"),
    "unknown set key": ('[sweep.set]\n"run.stpes" = 3\n[sweep.grid]\n"mesh.level" = [1]\n', "unknown key 'stpes'"),
    "empty grid": ("[sweep.grid]\n", "[sweep.grid]: empty"),
    "grid value not a list": ('[sweep.grid]\n"mesh.level" = 2\n', "expected a non-empty list"),
    "unequal zip": ('[sweep.zip]\n"mesh.level" = [1, 2]\n"run.steps" = [3]\n', "expected lists of equal length"),
    "grid and zip": ('[sweep.grid]\n"mesh.level" = [1, 2]\n[sweep.zip]\n"mesh.level" = [1, 2]\n',
                     "both in [sweep.grid] and [sweep.zip]"),
    "no points": ("", "no points"),
    "wall index": ('[sweep.grid]\n"walls.0.contact_angle" = [30.0]\n', "N below 0"),
    "threads varied": ('[sweep.grid]\n"run.threads" = [1, 2]\n', "'run.threads': cannot be varied"),
    "arch varied": ('[[sweep.cases]]\n"run.arch" = "cpu"\n', "'run.arch': cannot be varied"),
    "plot series not varied": ('[sweep.grid]\n"mesh.level" = [1, 2]\n[sweep.plot]\ny = "vertices"\nseries = "mesh.kind"\n',
                               "series: expected a varied key (mesh.level), got 'mesh.kind'"),
}
HEAD = '[sweep]\npreset = "tension-paper"\nmeasures = ["vertices"]\n'


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_is_one_line(tmp_path, case):
    body, expected = BAD[case]
    with pytest.raises(BadInput) as exc:
        spec.load(write(tmp_path, HEAD + body))
    assert expected in str(exc.value) and "\n" not in str(exc.value)


def test_unknown_measure_and_theory(tmp_path):
    grid = '[sweep.grid]\n"mesh.level" = [1]\n'
    with pytest.raises(BadInput, match="unknown measure 'perriod'"):
        spec.load(write(tmp_path, '[sweep]\npreset = "wobble"\nmeasures = ["perriod"]\n' + grid))
    with pytest.raises(BadInput, match="unknown theory 'rayleigh'"):
        spec.load(write(tmp_path, '[sweep]\npreset = "wobble"\nmeasures = ["period"]\n' + grid
                        + '[sweep.plot]\nx = "mesh.level"\ny = "period"\ntheory = "rayleigh"\n'))
    with pytest.raises(BadInput, match="not the theory of measure 'period'"):
        spec.load(write(tmp_path, '[sweep]\npreset = "wobble"\nmeasures = ["period"]\n' + grid
                        + '[sweep.plot]\nx = "mesh.level"\ny = "period"\ntheory = "lamb_rate"\n'))


def test_too_many_points_unless_allowed(tmp_path):
    body = HEAD + '[sweep.grid]\n"mesh.level" = [1, 2, 3]\n"run.seed" = [' + ", ".join(map(str, range(4000))) + "]\n"
    path = write(tmp_path, body)
    with pytest.raises(BadInput, match="12000 points; expected at most 10000"):
        spec.load(path)
    assert len(spec.load(path, max_points=12000).points) == 12000


def test_grid_zip_and_cases_multiply(tmp_path):
    grid = {"mesh.level": [1, 2], "run.seed": [5, 6, 7]}
    zipped = {"run.steps": [3, 4], "run.max_steps": [30, 40]}
    rows, keys = points.points(grid, zipped, [{"fluid.density": 1.0}], "s", 100)
    expected = [{"mesh.level": a, "run.seed": b, "run.steps": c, "run.max_steps": d, "fluid.density": 1.0}
                for a, b in itertools.product([1, 2], [5, 6, 7]) for c, d in [(3, 30), (4, 40)]]
    assert rows == expected
    assert keys == ["mesh.level", "run.seed", "run.steps", "run.max_steps", "fluid.density"]


def test_folder_names_are_safe_and_distinct():
    long = {"mesh.path": "../../" + "é/x" * 200, "run.seed": 1}
    names = [points.folder_name(k, p, 2000) for k, p in enumerate([long, dict(long, **{"run.seed": 2}),
                                                                    {"walls.0.contact_angle": 20.0}])]
    for name in names:
        assert len(name.encode()) <= 255 and "/" not in name and name not in (".", "..")
    assert names[0] != names[1] and names[0].startswith("0000-path=")
    assert names[2] == "0002-contact_angle=20"


def test_nested_tables_are_keys(tmp_path):
    s = spec.load(write(tmp_path, HEAD + "[sweep.grid.mesh]\nlevel = [1, 2]\n"))
    assert s.points == [{"mesh.level": 1}, {"mesh.level": 2}]


def test_point_of_another_mesh_kind_drops_the_base_kinds_keys(tmp_path):
    s = spec.load(write(tmp_path, '[sweep]\npreset = "wobble"\nmeasures = ["period"]\n'
                        '[[sweep.cases]]\n"mesh.kind" = "octasphere"\n"mesh.level" = 1\n'))
    data = spec.point_data(s, s.points[0], 1)
    assert "subdivisions" not in data["mesh"] and data["mesh"]["level"] == 1 and data["run"]["threads"] == 1
    assert data["output"]["video"] is False and data["output"]["frames"] is False
    presets.from_dict(data, source="point")  # a valid preset


@pytest.mark.parametrize("path", spec.shipped(), ids=lambda p: p.stem)
def test_shipped_sweeps_load_and_every_point_is_a_valid_preset(path):
    s = spec.load(path.stem)
    assert s.points and s.measures
    for point in s.points:
        preset = presets.from_dict(spec.point_data(s, point, 1), source=f"{path.name} {point}", base_dir=s.base_dir)
        for key, value in point.items():  # the point's values reached the preset
            section, _, name = key.partition(".")
            if section == "walls":
                section, name = preset.walls[int(name.partition(".")[0])], name.partition(".")[2]
            else:
                section = getattr(preset, section)
            assert getattr(section, name) == value


def test_shipped_sweeps_are_not_presets():
    assert {"sweep-rayleigh", "sweep-dispersion", "sweep-wetting", "sweep-topology"} == {p.stem for p in spec.shipped()}
    assert not any(p.stem.startswith("sweep-") for p in presets.shipped())
    with pytest.raises(BadInput, match="is a sweep file"):
        presets.load(spec.shipped()[0])


def test_measure_columns():
    assert measures.columns(["period", "vertices", "final.area"]) == [
        "period", "rayleigh_period", "period_error", "vertices", "final.area"]


def test_cli_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path):
    path = write(tmp_path, HEAD + '[sweep.grid]\n"mesh.level" = 2\n')
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "tifluid", "sweep", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "expected a non-empty list" in done.stderr and not out.exists()


def test_unreachable_scheduler_is_bad_input_within_about_10_s(tmp_path):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = write(tmp_path, HEAD + '[sweep.grid]\n"mesh.level" = [1]\n')
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "tifluid", "sweep", str(path), "--out", str(out),
                           "--scheduler", f"tcp://127.0.0.1:{port}"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "cannot reach a Dask scheduler within 10 s" in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not out.exists()
