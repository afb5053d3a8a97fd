"""`tifluid report`: run several presets in one process and compare their shapes.

Writes, into one folder: `report.html` (self-contained: inline CSS, images beside it, no
external URLs), `report.md`, `report.json` (every number the report shows, plus the per-step
series behind the plots), PNG plots and renders, and per member `metrics.csv` and `final.ply`.

The inputs are presets or *report presets*. A report preset lists its members and settings
shared by all of them::

    name = "compare-topology"
    [report]
    members = ["paper.toml", "football.toml"]   # relative to this file, or shipped names
    checkpoints = [0, 100]                       # table rows: these steps and the final one
    evolver_iterations = 500                     # Surface Evolver `g` steps (when installed)
    [shared.run]                                 # applied to every member
    steps = 500

`--set section.key=value` overrides apply to every member after [shared]; `--set
report.checkpoints=[0,50]` changes the report's own settings. Verdicts ("stays round",
"becomes prolate along the pole axis") are computed from the numbers with the study's
thresholds (ROUND_AXIS, ROUND_SPHERICITY, PROLATE, OBLATE).
"""
from __future__ import annotations

import html
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__, evolver, fileio, metrics, presets, runner
from .errors import BadInput, Diverged

DEFAULT_PRESET = "compare-topology"
DEFAULT_CHECKPOINTS = [0, 100]
REPORT_KEYS = ("members", "checkpoints", "evolver_iterations")
TOP_KEYS = ("name", "description", "report", "shared")

# Thresholds from ../shared/notes/fr-droplet-study.md ("Test thresholds").
ROUND_AXIS = 1.03        # round: axis ratio at most this ...
ROUND_SPHERICITY = 0.97  # ... and sphericity at least this
PROLATE = 1.1            # pole ratio at least this: stretched along the pole (z) axis
OBLATE = 0.9             # pole ratio at most this: flattened at the poles
BUMPY = 0.03             # a round shape whose vertex radii vary more than this is called out (the octasphere: 0.055)

TABLE = (("pole_ratio", "pole ratio"), ("axis_ratio", "axis ratio"), ("sphericity", "sphericity"),
         ("radius_deviation", "radius dev."), ("edge_cv", "edge-length CV"), ("volume_ratio", "V/V0"))
PLOTS = (("pole_ratio", "pole ratio", "linear"), ("sphericity", "sphericity", "linear"),
         ("edge_cv", "edge-length variation (CV)", "linear"), ("max_displacement", "largest displacement", "log"))
IMAGE_SIZE = 280  # square renders; the contact sheet tiles them
SHEET_FRAMES = 8
SHEET_COLUMNS = 4
NOT_INSTALLED = "Surface Evolver not installed"


def fmt(value) -> str:
    """How every number appears in the HTML and Markdown tables (None: not a finite number)."""
    if value is None:
        return "—"
    if isinstance(value, bool) or isinstance(value, int):
        return str(value)
    return f"{value:.4f}"


# ------------------------------------------------------------------------------------------
# Reading the inputs
# ------------------------------------------------------------------------------------------

@dataclass
class Settings:
    name: str = "report"
    description: str = ""
    checkpoints: list = field(default_factory=lambda: list(DEFAULT_CHECKPOINTS))
    evolver_iterations: int = evolver.ITERATIONS
    sources: list = field(default_factory=list)


@dataclass
class Member:
    name: str  # unique within the report; also its folder
    path: Path
    preset: presets.Preset


def _report_settings(settings: Settings, table: dict, where: str) -> list:
    """Apply a [report] table to `settings`; returns its members (strings, unresolved)."""
    if not isinstance(table, dict):
        raise BadInput(f"{where}: expected a table of keys, got {presets.shown(table)}")
    for key in table:
        if key not in REPORT_KEYS:
            raise BadInput(f"{where}: unknown key {key!r}; expected one of {', '.join(REPORT_KEYS)}")
    members = table.get("members", [])
    if not isinstance(members, list) or not all(isinstance(m, str) and m for m in members):
        raise BadInput(f"{where} members: expected a list of preset names or paths, got {presets.shown(members)}")
    if "checkpoints" in table:
        c = table["checkpoints"]
        if (not isinstance(c, list)
                or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in c)):
            raise BadInput(f"{where} checkpoints: expected a list of steps (integers >= 0), got {presets.shown(c)}")
        settings.checkpoints = sorted(set(c))
    if "evolver_iterations" in table:
        n = table["evolver_iterations"]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100000:
            raise BadInput(f"{where} evolver_iterations: expected an integer in [1, 100000], got {presets.shown(n)}")
        settings.evolver_iterations = n
    return members


def _shared(table, where: str) -> dict:
    """A report preset's [shared] sections, checked against the preset schema."""
    if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
        raise BadInput(f"{where}: expected tables of preset keys like [shared.run], got {presets.shown(table)}")
    for section in table:
        if section not in presets.SECTIONS:
            raise BadInput(f"{where}: unknown section {section!r}; expected one of {', '.join(presets.SECTIONS)}")
    # [mesh] keys depend on the member's kind, so they are checked when each member loads.
    presets.from_dict({k: v for k, v in table.items() if k != "mesh"}, source=where)
    return table


def _member_path(name: str, base: Path, where: str) -> Path:
    near = base / name
    if near.is_file():
        return near
    path = presets.resolve_path(name)
    if not path.is_file():
        raise BadInput(f"{where} members: preset {name!r} not found; expected a file relative to {base} "
                       f"or a shipped preset (see `tifluid presets`)")
    return path


def load(preset_paths, overrides=()) -> tuple[Settings, list[Member]]:
    """Settings and members (validated presets) for the given presets and report presets."""
    paths = list(preset_paths) or [DEFAULT_PRESET]
    given = presets.parse_overrides(overrides)
    report_overrides = given.pop("report", None)
    settings = Settings()
    entries = []  # (member path, shared sections, where it was listed)
    for item in paths:
        path = presets.resolve_path(item)
        data = presets.read_toml(path)
        settings.sources.append(str(path))
        if "report" not in data:
            entries.append((path, {}, str(path)))
            continue
        for key in data:
            if key not in TOP_KEYS:
                raise BadInput(f"{path}: unknown key {key!r}; a report preset has {', '.join(TOP_KEYS)}")
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                raise BadInput(f"{path}: {key}: expected a string, got {data[key]!r}")
        members = _report_settings(settings, data["report"], f"{path}: [report]")
        if not members:
            raise BadInput(f"{path}: [report] members: expected at least one preset")
        shared = _shared(data.get("shared", {}), f"{path}: [shared]")
        if len(paths) == 1:  # the report takes the name of its one report preset
            settings.name, settings.description = data.get("name", path.stem), data.get("description", "")
        entries += [(_member_path(m, path.parent, f"{path}: [report]"), shared, f"{path}: [report] members: {m!r}")
                    for m in members]
    if report_overrides is not None:
        if "members" in report_overrides:
            raise BadInput("--set report.members: expected the members as presets on the command line instead")
        _report_settings(settings, report_overrides, "--set report")
    members, used = [], set()
    for path, shared, where in entries:
        data = presets.read_toml(path)
        if "report" in data:
            raise BadInput(f"{where}: is a report preset ({path}); expected an ordinary preset")
        data = presets.merge(presets.merge(data, shared), given)
        preset = presets.from_dict(data, source=str(path), base_dir=path.parent)
        name = base = re.sub(r"[^A-Za-z0-9_.-]+", "-", preset.name).strip(".-") or "member"
        k = 2
        while name in used or name in ("plots",):
            name, k = f"{base}-{k}", k + 1
        used.add(name)
        members.append(Member(name, path, preset))
    return settings, members


# ------------------------------------------------------------------------------------------
# Numbers
# ------------------------------------------------------------------------------------------

def _clean(row: dict) -> dict:
    """A metrics row with non-finite floats as None (JSON has no inf/NaN)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


def shape_kind(m: dict) -> str:
    """round | prolate | oblate | uneven, by the study's thresholds."""
    ax, sph, pole = m.get("axis_ratio"), m.get("sphericity"), m.get("pole_ratio")
    if ax is not None and sph is not None and ax <= ROUND_AXIS and sph >= ROUND_SPHERICITY:
        return "round"
    if pole is not None and pole >= PROLATE:
        return "prolate"
    if pole is not None and pole <= OBLATE:
        return "oblate"
    return "uneven"


def _ratio(x) -> str:
    return "—" if x is None else f"{x:.3f}"


def verdict(final: dict, start: dict | None = None) -> dict:
    """{"kind", "text"}: a plain-language sentence computed from the final metrics (and the start)."""
    kind = shape_kind(final)
    verb = "stays" if start is not None and shape_kind(start) == kind else "becomes"
    pole, ax, sph = _ratio(final["pole_ratio"]), _ratio(final["axis_ratio"]), fmt(final["sphericity"])
    bumps = final.get("radius_deviation") or 0.0
    round_text = (f"{verb} round: sphericity {sph}, axis ratio {ax}" if bumps <= BUMPY else
                  f"{verb} round overall (sphericity {sph}, axis ratio {ax}) but bulges at its low-degree "
                  f"vertices: radius deviation {bumps:.3f}")
    text = {"round": round_text,
            "prolate": f"{verb} prolate along the pole axis: pole ratio {pole}",
            "oblate": f"{verb} oblate, flattened at the poles: pole ratio {pole}",
            "uneven": f"{verb} uneven: axis ratio {ax}, pole ratio {pole}, sphericity {sph}"}[kind]
    return {"kind": kind, "text": text}


def table_row(row: dict, volume0: float, label) -> dict:
    values = {k: row.get(k) for k, _ in TABLE if k != "volume_ratio"}
    volume = row.get("volume")
    values["volume_ratio"] = volume / volume0 if volume is not None and volume0 else None
    return {"label": label, **_clean(values)}


def simulate(member: Member, keep: set, progress: bool):
    """Run one member: (rows, snapshots {step: vertices}, faces, status, message)."""
    preset = member.preset
    vertices, faces = runner.build_mesh(preset)
    sim = runner.build_simulation(preset, vertices, faces)
    rows = [metrics.shape_metrics(vertices, faces) | {"step": 0}]
    snapshots = {0: vertices}
    status, message, last = "done", "", vertices
    bar = runner.progress_bar(progress, preset.run.steps, desc=member.name)
    try:
        for last, row in runner.relaxation(sim, faces, preset.run.steps, vertices):
            rows.append(row)
            if row["step"] in keep:
                snapshots[row["step"]] = last
            bar.update(1)
    except Diverged as exc:
        status, message = "diverged", str(exc)
    finally:
        bar.close()
        sim.close()
    snapshots[rows[-1]["step"]] = last
    return rows, snapshots, np.asarray(faces), status, message


def sheet_steps(final_step: int) -> list:
    return sorted({int(round(s)) for s in np.linspace(0, final_step, SHEET_FRAMES)})


# ------------------------------------------------------------------------------------------
# Images
# ------------------------------------------------------------------------------------------

def render_member(member: Member, faces, snapshots: dict, steps: list) -> dict:
    """{step: image} for `steps`, all from one camera framing every snapshot (a football fits)."""
    from . import render

    r = member.preset.render
    everything = np.vstack([snapshots[s] for s in sorted(snapshots)])
    camera = render.Camera.framing(everything, azimuth=r.azimuth, elevation=r.elevation, fov=r.fov)
    style = runner.render_style(member.preset) | {"wireframe": True}
    with render.Renderer(IMAGE_SIZE, IMAGE_SIZE, ssaa=2) as renderer:
        return {s: renderer.render(snapshots[s], faces, camera, **style) for s in steps}


def contact_sheet(images: list, columns: int = SHEET_COLUMNS, gap: int = 4) -> np.ndarray:
    """Tiles (H, W, 3) images row by row on white, `gap` pixels apart."""
    h, w = images[0].shape[:2]
    columns = min(columns, len(images))
    rows = -(-len(images) // columns)
    sheet = np.full((rows * h + (rows - 1) * gap, columns * w + (columns - 1) * gap, 3), 255, np.uint8)
    for k, image in enumerate(images):
        y, x = divmod(k, columns)
        sheet[y * (h + gap):y * (h + gap) + h, x * (w + gap):x * (w + gap) + w] = image
    return sheet


def plot(members: list, key: str, label: str, scale: str) -> np.ndarray:
    """One metric over steps for every member, as an RGB image (matplotlib, Agg)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.4, 3.4), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for m in members:
        steps, values = m["series"]["step"], m["series"][key]
        pts = [(s, v) for s, v in zip(steps, values) if v is not None and (scale != "log" or v > 0)]
        if pts:
            ax.plot(*zip(*pts), label=m["name"], linewidth=1.6)
    ax.set_yscale(scale)
    ax.set_xlabel("step")
    ax.set_title(label)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


# ------------------------------------------------------------------------------------------
# Documents
# ------------------------------------------------------------------------------------------

def metric_rows(member: dict) -> list:
    """The metrics table's rows for one member as cell texts: its steps, then Surface Evolver."""
    rows = [[member["name"], str(r["label"])] + [fmt(r[k]) for k, _ in TABLE] for r in member["table"]]
    e = member["evolver"]
    if e["table"] is not None:
        rows.append([member["name"], "Surface Evolver"] + [fmt(e["table"][k]) for k, _ in TABLE])
    else:
        rows.append([member["name"], "Surface Evolver", e["text"]])
    return rows


def summary_rows(report: dict) -> list:
    return [[m["name"], str(m["vertices"]), str(m["steps"]), m["verdict"]["text"], m["evolver"]["text"]]
            for m in report["members"]]


SUMMARY_HEAD = ("mesh", "vertices", "steps", "spring model (final)", "Surface Evolver (true surface tension)")
METRIC_HEAD = ("mesh", "step") + tuple(label for _, label in TABLE)

CSS = """
body { font: 15px/1.45 system-ui, sans-serif; color: #1b1f24; background: #fff; margin: 0; }
main { max-width: 1160px; margin: 0 auto; padding: 20px 28px 40px; }
h1 { font-size: 26px; margin: 8px 0 4px; } h2 { font-size: 20px; margin: 28px 0 8px; border-bottom: 1px solid #d0d7de; }
h3 { font-size: 17px; margin: 18px 0 4px; } p.meta { color: #57606a; margin: 2px 0; }
table { border-collapse: collapse; margin: 8px 0 12px; }
th, td { border: 1px solid #d0d7de; padding: 4px 9px; text-align: left; vertical-align: top; }
th { background: #f3f5f7; }
td.num { text-align: right; font-variant-numeric: tabular-nums; font-family: ui-monospace, monospace; }
tr.evolver td { background: #f6fbf3; } tr.first td { border-top: 2px solid #8c959f; }
.round { color: #1a7f37; } .prolate, .oblate { color: #b35900; } .uneven { color: #8250df; }
.plots { display: grid; grid-template-columns: repeat(2, minmax(0, 1fr)); gap: 10px; }
.plots img, .sheet img { width: 100%; height: auto; border: 1px solid #d0d7de; }
.member { display: flex; gap: 18px; flex-wrap: wrap; align-items: flex-start; }
.pair { display: flex; gap: 8px; } figure { margin: 0; } figcaption { color: #57606a; font-size: 13px; }
.pair img { width: 250px; height: 250px; border: 1px solid #d0d7de; } .sheet { width: 560px; max-width: 100%; }
"""


def _cells(cells, head=False, cls_for=None) -> str:
    out = []
    for k, text in enumerate(cells):
        if head:
            out.append(f"<th>{html.escape(text)}</th>")
            continue
        cls = cls_for(k, text) if cls_for else ""
        out.append(f"<td{cls}>{html.escape(text)}</td>")
    return "".join(out)


def to_html(report: dict) -> str:
    e = html.escape
    parts = [f"<h1>{e(report['name'])}</h1>"]
    if report["description"]:
        parts.append(f"<p>{e(report['description'])}</p>")
    parts.append(f"<p class=\"meta\">tifluid {e(report['version'])} · presets: {e(', '.join(report['sources']))}"
                 + (f" · overrides: {e(' '.join(report['overrides']))}" if report["overrides"] else "") + "</p>")
    parts.append(f"<p class=\"meta\">Verdicts: round = axis ratio ≤ {ROUND_AXIS} and sphericity ≥ {ROUND_SPHERICITY}; "
                 f"prolate = pole ratio ≥ {PROLATE}; oblate = pole ratio ≤ {OBLATE}; otherwise uneven. "
                 f"{e(report['evolver']['about'])}</p>")

    parts.append(f"<h2>Summary</h2><p><b>{e(report['finding'])}</b></p>")
    parts.append("<table id=\"summary\"><thead><tr>" + _cells(SUMMARY_HEAD, head=True) + "</tr></thead><tbody>")
    for m, cells in zip(report["members"], summary_rows(report)):
        kinds = {3: m["verdict"]["kind"], 4: m["evolver"]["kind"]}
        parts.append("<tr>" + _cells(cells, cls_for=lambda k, t: (
            f' class="{kinds[k]}"' if kinds.get(k) else (' class="num"' if k in (1, 2) else ""))) + "</tr>")
    parts.append("</tbody></table>")

    parts.append("<h2>Shape metrics</h2><table id=\"metrics\"><thead><tr>" + _cells(METRIC_HEAD, head=True)
                 + "</tr></thead><tbody>")
    for m in report["members"]:
        for k, cells in enumerate(metric_rows(m)):
            cls = "evolver" if cells[1] == "Surface Evolver" else ("first" if k == 0 else "")
            attr = f' class="{cls}"' if cls else ""
            if len(cells) == 3:  # Surface Evolver not run: one note across the metric columns
                parts.append(f"<tr{attr}>{_cells(cells[:2])}<td colspan=\"{len(TABLE)}\">{e(cells[2])}</td></tr>")
            else:
                parts.append(f"<tr{attr}>" + _cells(cells, cls_for=lambda i, t: ' class="num"' if i >= 2 else "")
                             + "</tr>")
    parts.append("</tbody></table>")

    parts.append("<h2>Over the run</h2><div class=\"plots\">")
    for key, label, _ in PLOTS:
        parts.append(f"<img src=\"{e(report['plots'][key])}\" alt=\"{e(label)} over steps\">")
    parts.append("</div>")

    for m in report["members"]:
        img = m["images"]
        parts.append(f"<h2 id=\"{e(m['name'])}\">{e(m['name'])}</h2>")
        parts.append(f"<p><b class=\"{m['verdict']['kind']}\">{e(m['verdict']['text'])}</b>"
                     + (f" — {e(m['message'])}" if m["message"] else "") + "</p>")
        parts.append(f"<p class=\"meta\">{e(m['description'])} ({m['vertices']} vertices, {m['faces']} faces, "
                     f"{m['steps']} steps; preset {e(m['preset'])})</p>")
        parts.append("<div class=\"member\"><div class=\"pair\">"
                     f"<figure><img src=\"{e(img['first'])}\" alt=\"{e(m['name'])} at step 0\">"
                     "<figcaption>step 0</figcaption></figure>"
                     f"<figure><img src=\"{e(img['final'])}\" alt=\"{e(m['name'])} at step {m['steps']}\">"
                     f"<figcaption>step {m['steps']} (final)</figcaption></figure></div>")
        steps = ", ".join(map(str, img["sheet_steps"]))
        parts.append(f"<figure class=\"sheet\"><img src=\"{e(img['sheet'])}\" alt=\"{e(m['name'])} at steps "
                     f"{steps}\"><figcaption>through the run: steps {steps} (left to right, top to bottom); "
                     "one camera for every frame of this mesh</figcaption></figure></div>")
    body = "\n".join(parts)
    return (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{e(report['name'])} — tifluid report</title>\n<style>{CSS}</style>\n</head>\n"
            f"<body><main>\n{body}\n</main></body>\n</html>\n")


def _md_table(head, rows) -> str:
    def cell(t):
        return str(t).replace("|", "\\|")

    lines = ["| " + " | ".join(map(cell, head)) + " |", "|" + "---|" * len(head)]
    for r in rows:
        r = list(r) + [""] * (len(head) - len(r))
        lines.append("| " + " | ".join(map(cell, r)) + " |")
    return "\n".join(lines)


def to_markdown(report: dict) -> str:
    out = [f"# {report['name']}", ""]
    if report["description"]:
        out += [report["description"], ""]
    out += [f"tifluid {report['version']}; presets: {', '.join(report['sources'])}"
            + (f"; overrides: {' '.join(report['overrides'])}" if report["overrides"] else ""), "",
            f"Verdicts: round = axis ratio ≤ {ROUND_AXIS} and sphericity ≥ {ROUND_SPHERICITY}; prolate = pole "
            f"ratio ≥ {PROLATE}; oblate = pole ratio ≤ {OBLATE}; otherwise uneven. {report['evolver']['about']}", "",
            "## Summary", "", f"**{report['finding']}**", "", _md_table(SUMMARY_HEAD, summary_rows(report)), "",
            "## Shape metrics", "", _md_table(METRIC_HEAD, [r for m in report["members"] for r in metric_rows(m)]),
            "", "## Over the run", ""]
    out += [f"![{label}]({report['plots'][key]})" for key, label, _ in PLOTS]
    for m in report["members"]:
        img = m["images"]
        out += ["", f"## {m['name']}", "", f"**{m['verdict']['text']}**"
                + (f" — {m['message']}" if m["message"] else ""), "",
                f"{m['description']} ({m['vertices']} vertices, {m['steps']} steps)", "",
                f"![step 0]({img['first']}) ![step {m['steps']}]({img['final']})", "",
                f"Steps {', '.join(map(str, img['sheet_steps']))}:", "", f"![contact sheet]({img['sheet']})"]
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------------------------------
# The report
# ------------------------------------------------------------------------------------------

def _evolver_entry(vertices, faces, start: dict, volume0: float, iterations: int, use: bool) -> dict:
    if not use:
        return {"status": "not installed", "text": NOT_INSTALLED, "kind": None, "metrics": None, "table": None}
    found = evolver.minimise(vertices, faces, iterations=iterations)
    if found is None:
        return {"status": "failed", "text": "Surface Evolver did not finish (error or timeout)", "kind": None, "metrics": None,
                "table": None}
    m = _clean(metrics.shape_metrics(found, faces))
    v = verdict(m, start)
    return {"status": "ok", "text": v["text"], "kind": v["kind"], "metrics": m,
            "table": table_row(m, volume0, "Surface Evolver")}


def finding(members: list, evolver_used: bool) -> str:
    """One sentence from the verdicts: which meshes the spring model deforms, and whether Evolver does."""
    n = len(members)
    bent = [m for m in members if m["verdict"]["kind"] != "round"]
    text = f"Spring model: {n - len(bent)} of {n} meshes round"
    if bent:
        text += "; " + ", ".join(f"{m['name']} {m['verdict']['kind']}" for m in bent)
    text += "."
    if evolver_used:
        ok = [m for m in members if m["evolver"]["kind"] is not None]
        rounds = [m for m in ok if m["evolver"]["kind"] == "round"]
        text += f" Surface Evolver: {len(rounds)} of {len(ok)} round."
        if bent and all(m["evolver"]["kind"] == "round" for m in bent):
            text += " The deformation comes from the spring model, not from surface tension."
    return text


def make_report(preset_paths: list[str], out: Path, overrides=(), progress=True) -> Path:
    """Run every member, write report.html/.md/.json and the images into `out`; returns report.html."""
    settings, members = load(preset_paths, overrides)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BadInput(f"{out}: exists and is not a folder; expected an output folder")
    with fileio.lock_folder(out):  # one tifluid writer per folder; BadInput naming the holder's pid
        fileio.remove_stale_temps(out)  # left by a killed report: a report always rewrites its folder
        return _write_report(settings, members, out, overrides, progress)


def _write_report(settings, members, out: Path, overrides, progress) -> Path:
    from . import frames, runner

    use_evolver = evolver.available()
    entries = []
    for member in members:
        p = member.preset
        print(f"report: {member.name}: {p.run.steps} steps ({member.path})", file=sys.stderr)
        keep = set(settings.checkpoints) | set(sheet_steps(p.run.steps))
        rows, snapshots, faces, status, message = simulate(member, keep, progress)
        final = rows[-1]["step"]
        folder = out / member.name
        fileio.write_text(folder / "metrics.csv", runner.metrics_csv(rows))
        fileio.write_bytes(folder / "final.ply", runner.ply_bytes(snapshots[final], faces))

        shown = sorted({s for s in sheet_steps(p.run.steps) if s <= final} | {final})  # kept by simulate
        images = render_member(member, faces, snapshots, sorted(set(shown) | {0, final}))
        frames.write_png(folder / "first.png", images[0])
        frames.write_png(folder / "final.png", images[final])
        frames.write_png(folder / "sheet.png", contact_sheet([images[s] for s in shown]))

        clean = [_clean(r) for r in rows]
        volume0 = rows[0]["volume"]
        table = [table_row(clean[s], volume0, s) for s in settings.checkpoints if s < final] + [
            table_row(clean[final], volume0, final)]
        start = clean[0]
        v = verdict(clean[final], start)
        if status == "diverged":
            v["text"] = f"diverged at step {final + 1}; before that it {v['text']}"
        if use_evolver:
            print(f"report: {member.name}: Surface Evolver, {settings.evolver_iterations} iterations",
                  file=sys.stderr)
        entries.append({
            "name": member.name, "preset": str(member.path), "description": p.description,
            "vertices": len(snapshots[0]), "faces": len(faces), "steps": final, "requested_steps": p.run.steps,
            "status": status, "message": message, "verdict": v, "table": table,
            "evolver": _evolver_entry(snapshots[0], faces, start, volume0, settings.evolver_iterations,
                                      use_evolver),
            "images": {"first": f"{member.name}/first.png", "final": f"{member.name}/final.png",
                       "sheet": f"{member.name}/sheet.png", "sheet_steps": shown},
            "files": {"metrics": f"{member.name}/metrics.csv", "final_mesh": f"{member.name}/final.ply"},
            "series": {k: [r[k] for r in clean] for k in ("step", *metrics.FIELDS)},
        })

    report = {
        "name": settings.name, "description": settings.description, "version": __version__,
        "sources": settings.sources, "overrides": list(overrides), "checkpoints": settings.checkpoints,
        "thresholds": {"round_axis_ratio_max": ROUND_AXIS, "round_sphericity_min": ROUND_SPHERICITY,
                       "prolate_pole_ratio_min": PROLATE, "oblate_pole_ratio_max": OBLATE},
        "evolver": {"available": use_evolver, "iterations": settings.evolver_iterations,
                    "about": ("Surface Evolver: the area minimum of each starting mesh at its own volume "
                              f"(same vertices and faces, topology fixed, conjugate gradient, "
                              f"{settings.evolver_iterations} iterations)." if use_evolver else
                              NOT_INSTALLED + ": no true surface-tension reference.")},
        "plots": {key: f"plots/{key}.png" for key, _, _ in PLOTS},
        "finding": finding(entries, use_evolver),
        "members": entries,
    }
    for key, label, scale in PLOTS:
        frames.write_png(out / report["plots"][key], plot(entries, key, label, scale))
    fileio.write_json(out / "report.json", report)
    fileio.write_text(out / "report.md", to_markdown(report))
    fileio.write_text(out / "report.html", to_html(report))
    print(f"report: wrote {out / 'report.html'}", file=sys.stderr)
    return out / "report.html"


__all__ = ["make_report", "load", "verdict", "shape_kind", "fmt", "metric_rows", "summary_rows"]
