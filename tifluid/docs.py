"""`python -m tifluid.docs`: the README's pictures and shape table, regenerated from runs.

Writes into docs/ (or the folder given): `paper-first.png` and `paper-last.png` (the paper
preset's first and last frames, as `tifluid run presets/paper.toml` renders them), `presets.png`
(the final frame of every shipped run preset, side by side, labelled in the README's order) and
`glass.png` (the paper's final drop ray-traced as water in front of the checker); then prints
the README's shape table (Markdown) on stdout. `tests/test_readme.py` reruns that table.
"""
from __future__ import annotations

import sys
from pathlib import Path


from . import frames, metrics, presets, runner
from .report_pages import contact_sheet

SHOWN = ("paper", "icosphere", "football", "football-fixed", "cube", "ellipsoid")
TABLE_HEAD = "| preset | steps | pole ratio | sphericity | radius dev. | V/V0 |"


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
    return {"preset": name, "steps": steps, "pole_ratio": m["pole_ratio"], "sphericity": m["sphericity"],
            "radius_deviation": m["radius_deviation"], "volume_ratio": m["volume"] / m0["volume"]}


def shape_table(rows) -> str:
    lines = [TABLE_HEAD, "|---|---|---|---|---|---|"]
    lines += [f"| `{r['preset']}` | {r['steps']} | {r['pole_ratio']:.3f} | {r['sphericity']:.4f} | "
              f"{r['radius_deviation']:.3f} | {r['volume_ratio']:.3f} |" for r in rows]
    return "\n".join(lines)


def picture(preset, vertices, faces, camera_vertices, **style):
    from . import render

    r = preset.render
    return render.render(vertices, faces, camera=runner.camera_for(preset, camera_vertices), width=r.width,
                         height=r.height, ssaa=r.ssaa, **(runner.render_style(preset) | style))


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
        finals.append(picture(presets.load(name, ["render.width=200", "render.height=200"]), final, faces, start))
    frames.write_png(out / "presets.png", contact_sheet(finals, columns=len(finals)))
    return shape_table(rows)


if __name__ == "__main__":
    print(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs")))
