"""The models tifluid knows, each described as data by a `Model`.

A model is a plugin: a `Model` object found through the entry-point group `tifluid.models`
(a package declares `[project.entry-points."tifluid.models"]` with `name = "module:OBJECT"` in its
pyproject.toml), or handed to `register`. The three built-ins are declared that way in tifluid's own
pyproject.toml and are also registered here directly, so a checkout that was never reinstalled
still has them. Nothing outside tifluid/models/ compares a model's name: the rest of the package
asks `get(name)` for the model's preset keys, factory, capabilities, report sections and viewer
controls.

Importing this module or a model's package never imports Taichi: a factory imports what it
needs when it builds. The preset schema (tifluid.config.schema) is assembled from the models
registered when it is first imported; a model registered later by `register` can be run, but its
preset keys must then exist already. A plugin imports `spec` from tifluid.config.fields (the
schema itself is being built while plugins load).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib import import_module, metadata
from typing import Callable

from tifluid.core.errors import BadInput

GROUP = "tifluid.models"
BUILTINS = ("tifluid.models.paper:MODEL", "tifluid.models.tension:MODEL", "tifluid.models.liquid:MODEL")
SECTIONS = ("forces", "fluid", "run")  # the preset sections a model may add keys to


@dataclass(frozen=True)
class Control:
    """A viewer slider (`set NAME VALUE` in a `tifluid view --script`)."""
    name: str
    key: tuple = ()             # (section, key) of the preset it sets; (): the viewer's own setting, not saved
    range: tuple | None = None  # (lo, hi, step); None: from the value, 1/100 of it up to 4 times it
    label: str = ""
    default: float = 1.0        # a viewer setting's value at the start (key = ())
    auto: Callable | None = None  # auto(preset, faces): the value shown while the key is "auto" (None)
    when: tuple = ()            # (section, key, value): the slider exists only while the preset has that value


@dataclass(frozen=True)
class ReportSection:
    """A part of each member's page in `tifluid report`. `make(run, preset, name)` returns (data,
    images): data is the member's report.json entry under `key` and holds the "section" the pages
    show ({"title", "lines", "table": {"head", "rows"} or None, "images": [(path, caption)]});
    images maps those paths (in the member's folder `name`/) to RGB arrays."""
    key: str
    make: Callable


@dataclass(frozen=True)
class Capabilities:
    """What a model does, as data: the driver, runner, report and viewer ask these, never its name."""
    timed: bool = False           # steps in simulated time: a dt, the end at [run] duration, frames by time
    inertia: bool = False         # droplets may start moving ([[droplets]] velocity); a split shares momentum
    fields: tuple = ()            # per-vertex State fields it carries (("phi",)): on a new mesh (remesh,
                                  # merge, split) they and its State.extra arrays are interpolated; a model
                                  # without fields takes every value from the nearest old vertex
    box: bool = False             # the [run] box clamps every vertex
    walls: bool = False           # drops rest on [[walls]] at contact angles
    touchdown: bool = False       # a closed drop reaching a wall lands on it (surgery.touchdown)
    merging: bool = False         # touching droplets become one ([forces] merge)
    splitting: bool = False       # a thinning neck is cut ([forces] split)
    convergence: bool = False     # statics: a convergence test ([run] steps = "converge")
    remeshing: bool = False       # [forces] upkeep = "remesh" remeshes a droplet whose triangles went bad
    graded: bool = False          # remeshing graded by curvature ([forces] neck_edges)
    keeps_resolution: bool = False  # a remesh goes back to the start's mean edge, not the current one
    seam_edges: float = 0.0       # a merge rounds its seam over this many edges (0: a sharp seam)
    smoothing: bool = False       # tangential smoothing after each step ([forces] smoothing)
    own_mode: bool = False        # the model adds the [mesh] mode itself (after relaxing its start)
    metrics: tuple = ()           # the metric columns it adds to metrics.csv
    report_sections: tuple = ()   # ReportSection: its parts of a member's report page
    compare_with: str = ""        # report: the model whose run on the same start stands beside it
    evolver_note: str = ""        # report: why Surface Evolver is not run from its final shape ("": it is)
    controls: tuple = ()          # Control: the viewer's sliders

    @property
    def keeps_mesh(self) -> bool:
        """Its topology never changes: no merge, split or remesh."""
        return not (self.merging or self.splitting or self.remeshing)


@dataclass(frozen=True)
class Model:
    """A model: its name (`[forces] model`), a one-line summary, its preset keys, its factory and
    what it can do. `keys` are (section, key, type, spec(...)) with section one of SECTIONS and type
    the annotation as text ("float", "int | None", "list", ...); a key two models declare is one
    key, the first registered declaration's."""
    name: str
    summary: str
    build: Callable                     # build(preset, scene, state) -> (integrator, start state)
    keys: tuple = ()
    capabilities: Capabilities = Capabilities()
    label: str = ""                     # how the report's prose names it ("Spring model")
    retune: Callable | None = None      # retune(integrator, preset, scene, x) -> bool: a slider applied in place
    poke: Callable | None = None        # poke(state, preset, bump, size, sign, rng, strength) -> State: the
                                        # viewer's poke (None: a displacement along the normals)


_models: dict = {}
_discovered = False


def register(model: Model) -> Model:
    """Add a model (ValueError if another of its name is registered); returns it."""
    if not isinstance(model, Model):
        raise TypeError(f"expected a tifluid.models.registry.Model, got {type(model).__name__}")
    known = _models.get(model.name)
    if known is not None and known is not model:
        raise ValueError(f"a model named {model.name!r} is registered already")
    for key in model.keys:
        if len(key) != 4 or key[0] not in SECTIONS:
            raise ValueError(f"model {model.name!r}: expected keys as (section, key, type, spec(...)) with "
                             f"section one of {', '.join(SECTIONS)}, got {key!r}")
    _models[model.name] = model
    return model


def _load(target: str):
    module, _, attr = target.partition(":")
    return getattr(import_module(module), attr)


def _discover() -> None:
    """The built-ins, then every entry point of GROUP (once). A plugin that fails to load is
    skipped with a warning on stderr: the other models still run."""
    global _discovered
    if _discovered:
        return
    _discovered = True
    for target in BUILTINS:
        register(_load(target))
    for entry in metadata.entry_points(group=GROUP):
        try:
            model = entry.load()
            if _models.get(getattr(model, "name", None)) is not model:
                register(model)
        except Exception as exc:  # a broken plugin is its own problem, not every run's
            print(f"tifluid: warning: model plugin {entry.name!r} ({entry.value}) not loaded: {exc}",
                  file=sys.stderr)


def models() -> tuple:
    """Every registered Model, built-ins first."""
    _discover()
    return tuple(_models.values())


def names() -> tuple:
    return tuple(m.name for m in models())


def get(name: str) -> Model:
    """The model called `name`; BadInput naming the registered ones otherwise."""
    _discover()
    if name not in _models:
        raise BadInput(f"[forces] model: expected one of {', '.join(map(repr, _models))}, got {name!r}")
    return _models[name]


def preset_keys(section: str) -> list:
    """(key, type, field) of every registered model's keys in [section], in registration order;
    a key declared twice is the first declaration's."""
    seen, out = set(), []
    for model in models():
        for where, key, kind, spec in model.keys:
            if where == section and key not in seen:
                seen.add(key)
                out.append((key, kind, spec))
    return out
