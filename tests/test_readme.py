"""The README's claims hold: its shape table (written by `python -m tifluid_bench.docs`) agrees with
fresh runs of each preset, within the tolerance the README states; the pictures it shows exist;
the commands it names exist."""
import re
from pathlib import Path

import pytest

from tifluid_bench import docs

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")
TOLERANCE = {"pole_ratio": 0.01, "sphericity": 0.01, "radius_deviation": 0.01, "volume_ratio": 0.01}


def readme_rows():
    lines = README.splitlines()
    start = lines.index(docs.TABLE_HEAD)
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("| `"):
            break
        name, steps, pole, sph, dev, vol = (c.strip() for c in line.strip("|").split("|"))
        rows[name.strip("`")] = {"steps": int(steps), "pole_ratio": float(pole), "sphericity": float(sph),
                                 "radius_deviation": float(dev), "volume_ratio": float(vol)}
    return rows


def test_the_readme_states_its_tolerance():
    assert "holds every figure to ±0.01" in README


@pytest.mark.parametrize("name", docs.SHOWN)
def test_the_shape_table_matches_a_run(name):
    claimed = readme_rows()[name]
    preset, start, final, faces = docs.relaxed(name)
    measured = docs.shape_row(name, start, final, faces, preset.run.steps)
    assert measured["steps"] == claimed["steps"]
    for key, tolerance in TOLERANCE.items():
        assert measured[key] == pytest.approx(claimed[key], abs=tolerance), key


def test_the_prose_claims_match_the_table():
    rows = readme_rows()
    assert f"pole ratio {rows['football']['pole_ratio']:.1f}" in README  # "pole ratio 3.3"
    assert f"football ends at\n{rows['football']['volume_ratio']:.2f}× its starting volume" in README
    assert f"the ellipsoid at {rows['ellipsoid']['volume_ratio']:.3f}×" in README
    assert rows["paper"]["radius_deviation"] > 0.04 and rows["paper"]["pole_ratio"] < 1.01  # tipped, not long


def test_pictures_and_commands_exist():
    for path in re.findall(r"\]\((docs/[^)]+)\)", README):
        assert (ROOT / path).is_file(), path
    assert "python -m tifluid_bench.docs" in README and "tifluid bench --markdown" in README
