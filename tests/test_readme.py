"""The README's claims hold: its shape table (written by `python -m tifluid_bench.docs`) agrees with
fresh runs of each preset within the tolerance the README itself states; its prose figures are the
table's; its pictures are the ones that command writes, of the sizes it writes them, and the first
is a render of the paper preset's start; every command it names parses."""
import importlib
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from tifluid.app import cli
from tifluid.config import presets
from tifluid.core.errors import BadInput
from tifluid.sim import runner
from tifluid_bench import docs

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")
COLUMNS = {"preset": "preset", "steps": "steps", "pole ratio": "pole_ratio", "axis ratio": "axis_ratio",
           "sphericity": "sphericity", "radius dev.": "radius_deviation", "V/V0": "volume_ratio"}


def cells(line: str) -> list:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def readme_rows():
    lines = README.splitlines()
    start = lines.index(docs.TABLE_HEAD)
    keys = [COLUMNS[c] for c in cells(docs.TABLE_HEAD)]
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("| `"):
            break
        row = dict(zip(keys, cells(line)))
        name = row.pop("preset").strip("`")
        rows[name] = {k: int(v) if k == "steps" else float(v) for k, v in row.items()}
    return rows


def stated_tolerance() -> float:
    """The ± the README says the table is held to (the test below holds it to exactly that)."""
    return float(re.search(r"reruns it and holds every figure to ±([0-9.]+)", README)[1])


@pytest.mark.parametrize("name", docs.SHOWN)
def test_the_shape_table_matches_a_run(name):
    claimed = readme_rows()[name]
    preset, start, final, faces = docs.relaxed(name)
    measured = docs.shape_row(name, start, final, faces, preset.run.steps)
    assert set(claimed) == set(measured) - {"preset"}  # every column the command writes is in the README
    assert measured["steps"] == claimed["steps"]
    for key in set(claimed) - {"steps"}:
        assert measured[key] == pytest.approx(claimed[key], abs=stated_tolerance()), key


def test_the_prose_claims_match_the_table():
    rows = readme_rows()
    assert f"pole ratio {rows['football']['pole_ratio']:.1f}" in README  # "pole ratio 3.3"
    assert f"football ends at\n{rows['football']['volume_ratio']:.2f}× its starting volume" in README
    assert f"the ellipsoid at {rows['ellipsoid']['volume_ratio']:.3f}×" in README
    assert f"stays at pole ratio {rows['football-fixed']['pole_ratio']:.3f}." in README
    assert f"(radius deviation {rows['paper']['radius_deviation']:.3f}," in README
    assert f"(sphericity {rows['icosphere']['sphericity']:.4f})" in README
    assert f"the\naxis ratio {rows['cube']['axis_ratio']:.3f} at its {rows['cube']['steps']} steps" in README
    assert rows["paper"]["radius_deviation"] > 0.04 and rows["paper"]["pole_ratio"] < 1.01  # tipped, not long
    assert rows["cube"]["axis_ratio"] > 1.05 and "pulled into a ball" not in README  # flattened, not round


def test_the_pictures_are_those_the_docs_command_writes():
    import imageio.v3 as iio

    shown = set(re.findall(r"\]\(docs/([^)]+)\)", README))
    sweeps = {f"{name}.png" for name in docs.SWEEPS}
    assert shown == set(docs.PICTURES) | sweeps
    for name in sweeps:
        assert iio.imread(ROOT / "docs" / name).shape[:2] == (400, 600), name  # sweep.png, as `tifluid sweep` writes it
    shown -= sweeps
    paper = presets.load("paper")
    columns = {"presets.png": len(docs.SHOWN)} | {k: min(len(v), 4) for k, v in docs.PHYSICS.items()}
    tiles = {"presets.png": len(docs.SHOWN)} | {k: len(v) for k, v in docs.PHYSICS.items()}

    for name in shown:
        image = iio.imread(ROOT / "docs" / name)
        if name in columns:  # a contact sheet of TILE-pixel tiles, 4 pixels apart
            rows = -(-tiles[name] // columns[name])
            expected = (rows * (docs.TILE + 4) - 4, columns[name] * (docs.TILE + 4) - 4)
        else:
            expected = (paper.render.height, paper.render.width)
        assert image.shape[:2] == expected, name


def test_the_first_picture_is_the_paper_presets_start_as_its_settings_render_it():
    import imageio.v3 as iio

    preset = presets.load("paper")
    vertices, faces = runner.build_mesh(preset)
    fresh = docs.picture(preset, vertices, faces, vertices).astype(int)
    shown = iio.imread(ROOT / "docs" / "paper-first.png")[..., :3].astype(int)
    assert np.abs(fresh - shown).mean() < 1.0  # the same render, to rounding (regenerate the pictures otherwise)


def readme_commands() -> list:
    return sorted(set(re.findall(r"`((?:tifluid|python -m tifluid_bench\.\w+)(?: [^`\n]*)?)`", README)))


def test_every_command_the_readme_names_parses():
    parser = cli.build_parser()
    commands = readme_commands()
    assert "python -m tifluid_bench.bench_presets --markdown" in commands and "tifluid bench --quick --markdown" in commands
    for command in commands:
        words = shlex.split(command.replace("[", "").replace("]", "").replace("…", ""))
        if words[0] == "python":  # a benchmark module: it runs as a script and knows the words it is given
            module = importlib.import_module(words[2])
            source = Path(module.__file__).read_text()
            assert 'if __name__ == "__main__":' in source, command
            names = {p.stem for p in presets.shipped()}
            assert all(f'"{w}"' in source or f"'{w}'" in source or w.startswith("-") and w in source
                       or w in names or w.isdigit() for w in words[3:]), command
        elif len(words) == 2:  # `tifluid run` named in a sentence
            assert words[1] in cli.COMMANDS, command
        elif len(words) > 2:
            try:
                parser.parse_args(words[1:])
            except SystemExit as exc:  # --help
                assert exc.code == 0, command
            except BadInput as exc:
                pytest.fail(f"{command}: {exc}")
