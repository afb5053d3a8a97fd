"""The runs behind `tifluid report`: one member stepped through `tifluid.sim.driver.Driver` with
every droplet's metric rows and a bounded set of snapshots kept, the same mesh under the
surface-tension model (the column beside the spring model), and Surface Evolver from a final
shape, each with its wall time.

A run keeps its snapshots at every k-th step, k doubling whenever more than MAX_SNAPSHOTS are
held, plus the report's checkpoints and the last step: the contact sheet picks its frames from
those, so a run whose length is not known in advance (`steps = "converge"`, a liquid's
`duration`) still shows evenly spaced frames, in bounded memory.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from tifluid.io import evolver
from tifluid.geometry import meshes
from tifluid.io.progress import progress_bar
from tifluid.sim import build
from tifluid.sim.driver import Driver
from tifluid.core.errors import Diverged, Stopped
from tifluid.models import registry

MAX_SNAPSHOTS = 64
SHEET_FRAMES = 8
TENSION_MAX_STEPS = 200  # the tension column's cap of steps = "converge"


@dataclass
class Shape:
    """One droplet scene at one step: all vertices and the topology (faces, droplet ranges)."""
    x: np.ndarray
    topology: object

    @property
    def faces(self) -> np.ndarray:
        return np.asarray(self.topology.faces)

    def droplets(self):
        """(vertices, faces renumbered from 0) per droplet."""
        for d in range(self.topology.n_droplets):
            yield self.topology.droplet_mesh(d, self.x)


@dataclass
class Run:
    rows: list                    # per step: every droplet's metrics row (droplet 0's first)
    snapshots: dict               # step -> Shape
    status: str = "done"          # done | converged | incomplete | stopped | diverged
    message: str = ""
    events: list = field(default_factory=list)
    wall_s: float = 0.0           # the whole run: building the scene, compiling, stepping, metrics
    limit: int = 0                # the step the run would have stopped at

    @property
    def final(self) -> int:
        return self.rows[-1][0]["step"]

    @property
    def first_rows(self) -> list:
        """Droplet 0's row per step (the lowest id: a merged droplet keeps it)."""
        return [r[0] for r in self.rows]


def _shape(driver) -> Shape:
    return Shape(driver.state.x.copy(), driver.scene.topology)


def _rows(driver) -> list:
    """Driver rows with each droplet's own enclosed volume (`droplet_volume`, from its mesh, a drop
    on a wall's with its base: a model's `volume` column may be the scene's), lowest id first."""
    top, x = driver.scene.topology, driver.state.x
    rows = driver.rows()
    for d, row in enumerate(rows):  # a drop on a wall: closed by its base
        row["droplet_volume"] = (build.closed_volume if d in top.open_droplets else meshes.signed_volume)(
            *top.droplet_mesh(d, x))
        row.setdefault("time", driver.state.time)
    return sorted(rows, key=lambda r: r["droplet"])


def simulate(preset, keep=(), progress: bool = False, name: str = "") -> Run:
    """Step `preset` to its end (steps, duration, or convergence); rows every step; snapshots at
    `keep`, the thinned regular grid and the last step. Divergence ends the run, reported."""
    start = time.perf_counter()
    driver = Driver(preset)
    run = Run(rows=[_rows(driver)], snapshots={0: _shape(driver)}, limit=driver.limit)
    keep, every = set(keep), 1
    seconds = driver.duration is not None  # simulated seconds: the step count is only an estimate
    bar = progress_bar(progress, driver.duration if seconds else driver.limit, desc=name or None, seconds=seconds)
    try:
        while not driver.finished:
            driver.advance(1)
            step = driver.state.step
            run.rows.append(_rows(driver))
            if step in keep or step % every == 0:
                run.snapshots[step] = _shape(driver)
            regular = [s for s in run.snapshots if s % every == 0 and s not in keep]
            if len(regular) > MAX_SNAPSHOTS:
                every *= 2
                run.snapshots = {s: v for s, v in run.snapshots.items() if s in keep or s % every == 0}
            bar.to(driver.state.time if seconds else step)
        if cut := driver.cut_short():  # max_steps before the duration or the convergence
            run.status, run.message = "incomplete", cut
        elif preset.run.steps is None:  # steps = "converge"
            run.status = "converged"
    except Stopped as exc:  # an event the model cannot follow: reported, the other members go on
        run.status, run.message = "stopped", str(exc)
    except Diverged as exc:
        run.status, run.message = "diverged", str(exc)
    finally:
        bar.close()
        run.snapshots[driver.state.step] = _shape(driver)
        run.events = [dict(e) for e in driver.events]
        driver.close()
        run.wall_s = time.perf_counter() - start
    return run


def sheet_steps(run: Run, frames: int = SHEET_FRAMES) -> list:
    """Up to `frames` kept steps spread evenly over the run, the first and the last included."""
    kept = np.array(sorted(run.snapshots))
    wanted = np.linspace(0, run.final, frames)
    return sorted({int(kept[np.abs(kept - w).argmin()]) for w in wanted} | {0, run.final})


def tension_preset(preset, max_steps: int = TENSION_MAX_STEPS, model: str = ""):
    """The same preset (mesh, droplets, render) under `model` (the member's model's `compare_with`:
    the paper's is "surface-tension"), in f64, until it converges (at most `max_steps`)."""
    model = model or registry.get(preset.forces.model).capabilities.compare_with
    forces = dataclasses.replace(preset.forces, model=model)
    run = dataclasses.replace(preset.run, steps=None, max_steps=max_steps, duration=None, dtype="f64")
    return dataclasses.replace(preset, forces=forces, run=run)


def evolver_from(shape: Shape, iterations: int):
    """(vertices or None, wall seconds): Surface Evolver's area minimum of each droplet of `shape`
    at its own volume, one Evolver process per droplet (a body each), topology fixed."""
    start, found = time.perf_counter(), []
    for v, f in shape.droplets():
        out = evolver.minimise(v, f, iterations=iterations)
        if out is None:
            return None, time.perf_counter() - start
        found.append(out)
    return np.vstack(found), time.perf_counter() - start


def held_volume(run, step: int) -> float | None:
    """V0 of droplet 0 (the lowest id) at `step`: the start volume of every drop it holds by then
    (its own and those that united into it)."""
    start = {r["droplet"]: r.get("volume") for r in run.rows[0]}
    held = {min(start)}
    for e in run.events:
        if e["kind"] == "merge" and e["step"] <= step and held & {e.get("id"), *e["ids"]}:
            held |= {e.get("id"), *e["ids"]}
    volumes = [start[d] for d in held if d in start]
    return sum(volumes) if volumes and None not in volumes else None
