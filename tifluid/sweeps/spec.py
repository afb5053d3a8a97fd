"""A sweep file read and checked: the preset it varies, its fixed overrides, its points, its
measures and its plot. Everything is checked here, before any point starts: the [sweep] keys,
every varied key against the preset's schema (tifluid.config.schema), the grid, zip and cases,
the measures and the plot's theory. Each mistake is one BadInput line naming the file and key.

    [sweep]
    preset = "wobble"                    # a shipped name or a path (relative to this file)
    measures = ["period", "vertices"]    # tifluid.sweeps.measures
    frames = false                       # frames and video as the preset says (default: off)
    [sweep.set]                          # fixed overrides, "section.key" = value
    "run.duration" = 1.0
    [sweep.grid]                         # every combination
    "fluid.viscosity" = [0.0, 1e-6]
    [sweep.zip]                          # taken in step (equal lengths)
    "mesh.mode" = [2, 3]
    [[sweep.cases]]                      # explicit points, each a table of keys
    [sweep.plot]                         # x: a key or a measure; y: a measure (or MEASURE.error)
    x = "mesh.mode"
    y = "period"
    theory = "rayleigh_period"
    log_x = false
    log_y = false
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

from tifluid.config import presets
from tifluid.config.schema import MESH_KINDS, SECTIONS, Droplet, Forces, Wall, mesh_keys
from tifluid.core.errors import BadInput
from tifluid.sweeps import measures as registry
from tifluid.sweeps import points as expand

MAX_POINTS = 10_000
WHERE = ("source", "base_dir", "preset")  # a Sweep's paths: not what it runs
SWEEP_KEYS = ("preset", "measures", "set", "grid", "zip", "cases", "plot", "frames", "threads")
PLOT_KEYS = ("x", "y", "theory", "log_x", "log_y", "series")
ENTRIES = {"walls": Wall, "droplets": Droplet}  # the schema of an entry of each of presets.LISTS
THREADS = 1  # every point's Taichi and BLAS threads, whatever runs it, unless [sweep] threads says


@dataclass
class Sweep:
    """A checked sweep: the base preset data (its [sweep.set] applied), the points (each a dict
    of "section.key" -> value), the measures, the plot."""
    source: str
    name: str
    description: str
    preset: str                  # the preset file it varies
    base: dict                   # that preset's data with [sweep.set] (and frames off) applied
    base_dir: str
    fixed: dict                  # [sweep.set]
    keys: list                   # the varied keys, in order
    points: list                 # one dict per point
    measures: list
    plot: dict = field(default_factory=dict)
    frames: bool = False
    threads: int = THREADS       # [sweep] threads: every point's run.threads and BLAS threads, in every mode

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def comparable(data: dict) -> dict:
    """A Sweep's to_dict() as --resume compares it: without where its files were found
    (`sweep-wetting` and `presets/sweep-wetting.toml` are one sweep; the preset's data is `base`)."""
    return {k: v for k, v in data.items() if k not in WHERE}


def resolve(name) -> Path:
    """A sweep file as given, or a shipped one by name (`sweep-wetting`)."""
    path = Path(name)
    if not path.exists() and len(path.parts) == 1:
        candidate = presets.PRESET_DIR / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
        if candidate.is_file():
            return candidate
    return path


def shipped() -> list:
    """The shipped sweep files (presets/sweep-*.toml)."""
    return sorted(presets.PRESET_DIR.glob("sweep-*.toml"))


def load(name, max_points: int = MAX_POINTS) -> Sweep:
    path = resolve(name)
    return from_dict(presets.read_toml(path), str(path), path.parent, max_points)


def flat(table, where: str) -> dict:
    """A table of keys, nested tables flattened: {"mesh": {"mode": 2}} -> {"mesh.mode": 2}."""
    if not isinstance(table, dict):
        raise BadInput(f"{where}: expected a table of \"section.key\" = value, got {presets.shown(table)}")
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update({f"{key}.{k}": v for k, v in flat(value, where).items()})
        else:
            out[key] = value
    return out


def check_key(key: str, data: dict, where: str) -> None:
    """BadInput unless `key` names a key of the preset's schema: section.key, or walls.N.key /
    droplets.N.key for an entry the preset has."""
    section, _, rest = key.partition(".")
    if section in presets.LISTS:
        index, _, name = rest.partition(".")
        entries = data.get(section)
        if not index.isdigit() or not isinstance(entries, list) or int(index) >= len(entries):
            count = len(entries) if isinstance(entries, list) else 0
            raise BadInput(f"{where} {key!r}: expected {section}.N.key with N below {count} "
                           f"(the preset's [[{section}]] entries)")
        known = [f.name for f in dataclasses.fields(ENTRIES[section])]
    elif section in SECTIONS:
        name, known = rest, [f.name for f in dataclasses.fields(SECTIONS[section])]
    else:
        raise BadInput(f"{where} {key!r}: expected section.key with section one of "
                       f"{', '.join([*SECTIONS, *presets.LISTS])}")
    if name not in known:
        raise BadInput(f"{where} {key!r}: unknown key {name!r} in [{section}]; expected one of {', '.join(known)}")


def overrides(point: dict) -> dict:
    """A point's "section.key" values as presets.merge's nested overrides."""
    out: dict = {}
    for key, value in point.items():
        section, _, rest = key.partition(".")
        out.setdefault(section, {})[rest] = value
    return out


def from_dict(data: dict, source: str = "<sweep>", base_dir=".", max_points: int = MAX_POINTS) -> Sweep:
    for key in data:
        if key not in ("name", "description", "sweep"):
            raise BadInput(f"{source}: unknown key {key!r}; a sweep file has name, description and [sweep]")
    table = data.get("sweep")
    if not isinstance(table, dict):
        raise BadInput(f"{source}: [sweep]: expected a table with preset and measures")
    for key in table:
        if key not in SWEEP_KEYS:
            raise BadInput(f"{source}: [sweep] {key!r}: unknown key; expected one of {', '.join(SWEEP_KEYS)}")
    if not isinstance(table.get("preset"), str):
        raise BadInput(f"{source}: [sweep] preset: expected a shipped preset's name or a path, "
                       f"got {presets.shown(table.get('preset'))}")
    given = Path(base_dir, table["preset"])
    path = presets.resolve_path(given if given.exists() else table["preset"])
    preset_data = presets.read_toml(path)
    fixed = flat(table.get("set", {}), f"{source}: [sweep.set]")
    for key in fixed:
        check_key(key, preset_data, f"{source}: [sweep.set]")
    frames = table.get("frames", False)
    if not isinstance(frames, bool):
        raise BadInput(f"{source}: [sweep] frames: expected true or false, got {presets.shown(frames)}")
    threads = table.get("threads", THREADS)
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 1024:
        raise BadInput(f"{source}: [sweep] threads: expected an integer in [1, 1024], got {presets.shown(threads)}")
    base = presets.merge(preset_data, overrides(fixed) if frames else
                         presets.merge({"output": {"frames": False, "video": False, "gif": False}}, overrides(fixed)))
    grid = flat(table["grid"], f"{source}: [sweep.grid]") if "grid" in table else None
    zipped = flat(table["zip"], f"{source}: [sweep.zip]") if "zip" in table else None
    cases = table.get("cases")
    if cases is not None and (not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases)):
        raise BadInput(f"{source}: [[sweep.cases]]: expected an array of tables, got {presets.shown(cases)}")
    cases = None if cases is None else [flat(c, f"{source}: [[sweep.cases]] {k}") for k, c in enumerate(cases)]
    points, keys = expand.points(grid, zipped, cases, source, max_points)
    for key in keys:
        check_key(key, preset_data, f"{source}: [sweep]")
        if key in ONCE_PER_PROCESS:
            raise BadInput(f"{source}: [sweep] {key!r}: cannot be varied (a worker starts Taichi once, so all its "
                           "points share one run.arch and one thread count); expected run.arch in [sweep.set] "
                           "and the thread count as [sweep] threads")
        if key in fixed:
            raise BadInput(f"{source}: [sweep.set] {key!r}: also varied by the sweep; expected it in one place")
    chosen = table.get("measures")
    if not isinstance(chosen, list) or not chosen or not all(isinstance(m, str) for m in chosen):
        raise BadInput(f"{source}: [sweep] measures: expected a list of measure names "
                       f"(e.g. {', '.join(registry.names()[:4])}), got {presets.shown(chosen)}")
    for name in chosen:
        registry.get(name, f"{source}: [sweep] measures")
    registry.check_columns(chosen, point_models(preset_data, fixed, points), f"{source}: [sweep] measures")
    plot = check_plot(table.get("plot", {}), chosen, keys, source)
    return Sweep(source=str(source), name=str(data.get("name", presets.default_name(source))),
                 description=str(data.get("description", "")), preset=str(path), base=base,
                 base_dir=str(Path(path).parent), fixed=fixed, keys=keys, points=points, measures=chosen,
                 plot=plot, frames=frames, threads=threads)


def check_plot(plot, chosen: list, keys: list, source: str) -> dict:
    where = f"{source}: [sweep.plot]"
    if not isinstance(plot, dict):
        raise BadInput(f"{where}: expected a table with x and y, got {presets.shown(plot)}")
    for key in plot:
        if key not in PLOT_KEYS:
            raise BadInput(f"{where} {key!r}: unknown key; expected one of {', '.join(PLOT_KEYS)}")
    if not plot:
        return {}
    x, y = plot.get("x", keys[0] if keys else None), plot.get("y", chosen[0])
    if x not in (*keys, *chosen):
        raise BadInput(f"{where} x: expected a varied key or a measure ({', '.join([*keys, *chosen])}), got {x!r}")
    measure = y[:-len(".error")] if isinstance(y, str) and y.endswith(".error") else y
    if measure not in chosen:
        raise BadInput(f"{where} y: expected one of the sweep's measures (or MEASURE.error), got {y!r}")
    theory = plot.get("theory")
    if theory is not None:
        known = registry.theories()
        if theory not in known:
            raise BadInput(f"{where} theory: unknown theory {theory!r}; expected one of {', '.join(known)}")
        if registry.get(measure).theory != theory:
            raise BadInput(f"{where} theory: {theory!r} is not the theory of measure {measure!r} "
                           f"(its theory: {registry.get(measure).theory or 'none'})")
    for key in ("log_x", "log_y"):
        if not isinstance(plot.get(key, False), bool):
            raise BadInput(f"{where} {key}: expected true or false, got {presets.shown(plot[key])}")
    series = plot.get("series")
    if series is not None and series not in keys:
        raise BadInput(f"{where} series: expected a varied key ({', '.join(keys)}), got {series!r}")
    return {"x": x, "y": y, "theory": theory, "log_x": plot.get("log_x", False), "log_y": plot.get("log_y", False),
            "series": series}


ONCE_PER_PROCESS = ("run.arch", "run.threads")  # Taichi's, fixed when a process first starts it


def point_data(sweep: Sweep, point: dict, threads: int) -> dict:
    """The preset data of one point: the base, the point's keys, and run.threads pinned (unless
    the sweep sets it)."""
    pinned = {} if "run.threads" in sweep.fixed else {"run.threads": threads}
    data = presets.merge(sweep.base, overrides({**pinned, **point}))
    mesh = data.get("mesh")
    if isinstance(mesh, dict) and mesh.get("kind") in MESH_KINDS:  # a case of another kind: the base's
        given = {k.partition(".")[2] for k in [*sweep.fixed, *point] if k.startswith("mesh.")}  # keys of its kind go
        data["mesh"] = {k: v for k, v in mesh.items() if k in mesh_keys(mesh["kind"]) or k in given}
    return data


def point_models(data: dict, fixed: dict, points: list) -> dict:
    """{model name: the most [[walls]] a point of it has}: the models the points run (the
    preset's [forces] model unless [sweep.set] or a point sets one)."""
    forces = data.get("forces") if isinstance(data.get("forces"), dict) else {}
    default = forces.get("model", Forces.model)
    walls = len(data["walls"]) if isinstance(data.get("walls"), list) else 0
    out: dict = {}
    for point in points or [{}]:
        name = {**fixed, **point}.get("forces.model", default)
        out[name] = max(out.get(name, 0), walls)
    return out


def default_workers() -> int:
    """The local cluster's worker processes: one per core."""
    return max(1, os.cpu_count() or 1)
