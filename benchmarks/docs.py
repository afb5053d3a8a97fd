"""`python -m tifluid_bench.docs`: the README's pictures and shape table, regenerated from runs.

Writes into docs/ (or the folder given): `paper-first.png` and `paper-last.png` (the paper
preset's first and last frames, as `tifluid run presets/paper.toml` renders them), `presets.png`
(the final frame of every shipped run preset, side by side, labelled in the README's order) and
`glass.png` (the paper's final drop ray-traced as water in front of the checker), one labelled
contact sheet per physics group (`tension.png`, `walls.png`, `liquid.png`, the `bounce.png` strip:
see PHYSICS); then
prints the README's shape table (Markdown) on stdout. `tests/test_readme.py` reruns that table.
`python -m tifluid_bench.docs --table` prints the table alone (no pictures: a few seconds).
`python -m tifluid_bench.docs --sweeps` runs each sweep of SWEEPS as `tifluid sweep NAME` on 2
local workers (about 10 min in all) and copies its own `sweep.png` into docs/ as `NAME.png`.

Every picture comes from the preset's own settings (its camera, shading and colours); only the
size of a contact sheet's tile and the liquid's `run.duration` (the moment shown) are set here.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


from tifluid.io import frames
from tifluid.geometry import metrics
from tifluid.config import presets
from tifluid.sim import runner
from tifluid.sim.driver import Driver
from tifluid.report.pages import contact_sheet

SHOWN = ("paper", "icosphere", "football", "football-fixed", "cube", "ellipsoid")
# The physics presets, one frame each: the statics converged, the liquids at a telling moment,
# which becomes their run.duration: a number of seconds, or a fraction of the preset's own Rayleigh
# period (`rayleigh_period` of its mode, surface tension, density and radius)
PHYSICS = {
    "tension.png": [(n,) for n in ("tension-football", "tension-paper", "tension-cube", "tension-ellipsoid",
                                        "tension-blob", "merge", "merge-unequal")],
    "walls.png": [(n,) for n in ("sessile", "hydrophilic", "hydrophobic", "box")],
    "liquid.png": [("wobble", "1/2 period"),  # squashed the other way
                   ("wobble-l3", "1/2 period"),  # the pear turned over
                   ("squeeze", "1/4 period"),  # the squeeze at its deepest
                   ("wobble-viscous", "1/2 period"),  # as wobble, smaller
                   ("collide", 0.16),  # coalescing: the bridge between them widening
                   ("pinch", 0.015)],  # end bulbs, necks thinning (they break at about 20 ms)
    "bounce.png": [("bounce", 0.0033),  # squashed on the wall
                   ("bounce", 0.0065),  # recoiling, stretched up
                   ("bounce", 0.008),  # its line shrunk to a point: lifting off
                   ("bounce", 0.014)],  # away, wobbling
}
PICTURES = ("paper-first.png", "paper-last.png", "glass.png", "presets.png", *PHYSICS)  # what main writes
SWEEPS = ("sweep-rayleigh", "sweep-wetting", "sweep-topology")  # --sweeps: each one's sweep.png as NAME.png
TILE = 200  # pixels, each side
TABLE_HEAD = "| preset | steps | pole ratio | axis ratio | sphericity | radius dev. | V/V0 |"


def relaxed(name: str):
    """(preset, start vertices, final vertices, faces) after the preset's own steps."""
    preset = presets.load(name)
    vertices, faces = runner.build_mesh(preset)
    sim = runner.build_simulation(preset, vertices, faces)
    try:
        sim.step(preset.run.steps)
        return preset, vertices, sim.vertices.copy(), faces
    finally:
        sim.close()


def shape_row(name: str, start, final, faces, steps: int) -> dict:
    m0, m = metrics.shape_metrics(start, faces), metrics.shape_metrics(final, faces)
    return {"preset": name, "steps": steps, "pole_ratio": m["pole_ratio"], "axis_ratio": m["axis_ratio"],
            "sphericity": m["sphericity"], "radius_deviation": m["radius_deviation"],
            "volume_ratio": m["volume"] / m0["volume"]}


def shape_table(rows) -> str:
    lines = [TABLE_HEAD, "|" + "---|" * (TABLE_HEAD.count("|") - 1)]
    lines += [f"| `{r['preset']}` | {r['steps']} | {r['pole_ratio']:.3f} | {r['axis_ratio']:.3f} | "
              f"{r['sphericity']:.4f} | {r['radius_deviation']:.3f} | {r['volume_ratio']:.3f} |" for r in rows]
    return "\n".join(lines)


def moment(name: str, when) -> float:
    """Simulated seconds: `when` itself, or "1/2 period" of the preset's own Rayleigh period (of its
    shape's mode, or of its squeeze's)."""
    if not isinstance(when, str):
        return when
    from tifluid.models.liquid.flow import rayleigh_period

    p = presets.load(name)
    numerator, denominator = when.split()[0].split("/")
    period = rayleigh_period(p.mesh.mode or p.fluid.squeeze_mode, p.fluid.surface_tension, p.fluid.density, p.mesh.radius)
    return round(period * int(numerator) / int(denominator), 4)


def picture(preset, vertices, faces, camera_vertices, **style):
    from tifluid.render import raster as render

    r = preset.render
    return render.render(vertices, faces, camera=runner.camera_for(preset, camera_vertices), width=r.width,
                         height=r.height, ssaa=r.ssaa, **(runner.render_style(preset) | style))


def physics_frame(name: str, when=None):
    """The last frame of `name` stepped to its end (to the moment `when` if given: see PHYSICS),
    walls drawn, labelled with the name and the time."""
    duration = None if when is None else moment(name, when)
    preset = presets.load(name, [f"run.duration={duration}"] if duration else [])
    driver = Driver(preset)
    start = driver.state.x.copy()
    try:
        while not driver.finished:
            driver.advance(1)
        image = picture(preset, driver.state.x, driver.faces, start)
    finally:
        driver.close()
    return labelled(tile(image), f"{name}, t = {duration:g} s" if duration else name)


def tile(image):
    """A frame as the preset renders it (its own size and framing), scaled to fit TILE x TILE and
    centred on its own background colour."""
    from PIL import Image

    h, w = image.shape[:2]
    scale = TILE / max(h, w)
    small = np.asarray(Image.fromarray(image).resize((max(1, round(w * scale)), max(1, round(h * scale))),
                                                     Image.LANCZOS))
    out = np.empty((TILE, TILE, 3), np.uint8)
    out[:] = image[0, 0]
    y, x = (TILE - small.shape[0]) // 2, (TILE - small.shape[1]) // 2
    out[y:y + small.shape[0], x:x + small.shape[1]] = small
    return out


def labelled(image, text: str):
    """The image with `text` in light grey, top left (Pillow's default font)."""
    from PIL import Image, ImageDraw

    picture_ = Image.fromarray(image)
    ImageDraw.Draw(picture_).text((6, 4), text, fill=(235, 235, 235))
    return np.asarray(picture_)


def table() -> str:
    """The shape table alone: each of SHOWN relaxed for its own steps."""
    rows = []
    for name in SHOWN:
        preset, start, final, faces = relaxed(name)
        rows.append(shape_row(name, start, final, faces, preset.run.steps))
    return shape_table(rows)


def main(out: Path = Path("docs")) -> str:
    rows, finals = [], []
    for name in SHOWN:
        preset, start, final, faces = relaxed(name)
        rows.append(shape_row(name, start, final, faces, preset.run.steps))
        if name == "paper":
            frames.write_png(out / "paper-first.png", picture(preset, start, faces, start))
            frames.write_png(out / "paper-last.png", picture(preset, final, faces, start))
            glass = presets.load(name, ['render.shading="glass"'])
            frames.write_png(out / "glass.png", picture(glass, final, faces, start))
        finals.append(tile(picture(preset, final, faces, start)))
    frames.write_png(out / "presets.png", contact_sheet(finals, columns=len(finals)))
    for sheet, shown in PHYSICS.items():
        tiles = [physics_frame(*entry) for entry in shown]
        frames.write_png(out / sheet, contact_sheet(tiles, columns=min(len(tiles), 4)))
    return shape_table(rows)


def sweep_pictures(out: Path = Path("docs")) -> None:
    """Each of SWEEPS run by `tifluid sweep` (2 local workers, a fresh process), its sweep.png
    copied to out/NAME.png; its wall time on stderr."""
    for name in SWEEPS:
        with tempfile.TemporaryDirectory(prefix="tifluid-docs-") as tmp:
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "tifluid", "sweep", name, "--out", f"{tmp}/{name}", "--workers", "2",
                            "--quiet"], check=True, stdout=subprocess.DEVNULL)
            print(f"{name}: {time.perf_counter() - t:.0f} s", file=sys.stderr)
            shutil.copyfile(f"{tmp}/{name}/sweep.png", out / f"{name}.png")


if __name__ == "__main__":
    if sys.argv[1:] == ["--table"]:
        print(table())
    elif sys.argv[1:2] == ["--sweeps"]:
        sweep_pictures(Path(sys.argv[2]) if len(sys.argv) > 2 else Path("docs"))
    else:
        print(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs")))
