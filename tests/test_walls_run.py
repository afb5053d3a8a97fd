"""Walls from presets, end to end: `tifluid run` of the wall presets against the exact spherical
cap (zero gravity), `--set walls.0.contact_angle`, and the checks on [[walls]]."""
import csv
import json

import numpy as np
import pytest

from tifluid.app.cli import main

QUIET = ["--quiet", "--set", "output.frames=false", "--set", "output.video=false"]
V = 2 * np.pi / 3


def last_row(out):
    return list(csv.DictReader((out / "metrics.csv").open()))[-1]


@pytest.mark.parametrize("preset, theta", [("sessile", 90), ("hydrophilic", 30), ("hydrophobic", 150),
                                           ("sessile", 120)])
def test_a_wall_drop_settles_to_the_exact_cap(preset, theta, tmp_path):
    out = tmp_path / preset
    assert main(["run", preset, "--out", str(out), "--set", f"walls.0.contact_angle={theta}", *QUIET]) == 0
    assert json.loads((out / "run.json").read_text())["status"] == "done"
    row = last_row(out)
    c = np.cos(np.radians(theta))
    R = (3 * V / (np.pi * (2 - 3 * c + c**3))) ** (1 / 3)
    assert abs(float(row["wall0_cap_height"]) / (R * (1 - c)) - 1) <= 0.002
    assert abs(float(row["wall0_base_radius"]) / (R * np.sin(np.radians(theta))) - 1) <= (0.01 if theta > 120 else 0.003)
    assert abs(float(row["wall0_contact_angle"]) - theta) <= (2.0 if theta > 120 else 0.75)
    assert abs(float(row["volume_drift"])) <= 1e-9


def test_the_box_bridge_becomes_the_cylinder_of_its_volume(tmp_path):
    out = tmp_path / "box"
    assert main(["run", "box", "--out", str(out), *QUIET]) == 0
    row = last_row(out)
    r = np.sqrt(4 / 3 * np.pi / (np.pi * 1.2))  # the sphere of radius 1's volume between plates 1.2 apart
    for k in (0, 1):
        assert abs(float(row[f"wall{k}_base_radius"]) / r - 1) <= 0.003
        assert abs(float(row[f"wall{k}_contact_angle"]) - 90) <= 0.75


@pytest.mark.parametrize("sets, message", [
    (["walls.0.contact_angle=200"], "contact_angle: expected a number in [1, 179]"),
    (["walls.0.normal=[0,0,0]"], "normal: expected a non-zero vector"),
    (["forces.model=\"paper\""], "walls with a contact angle need"),
    (["walls.3.point=[0,0,0]"], "so no wall 3"),
])
def test_bad_walls_are_bad_input(sets, message, tmp_path, capsys):
    out = tmp_path / "bad"
    args = ["run", "sessile", "--out", str(out), "--quiet"] + [a for s in sets for a in ("--set", s)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and not out.exists()
