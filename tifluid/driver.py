"""Driver: a preset built into a Scene, a State and an integrator, stepping; what `run`,
`report` and `view` share. It measures per-droplet metric rows; it writes nothing."""
from __future__ import annotations

import numpy as np

from . import build, meshes, metrics


class Driver:
    def __init__(self, preset, scene=None, state=None):
        self.preset = preset
        if scene is None:
            scene, state = build.scene(preset)
        self.integrator, state = build.integrator(preset, scene, state)
        self.scene, self.state = scene, state
        self.limit = build.step_limit(preset, self.integrator)  # the run's last step
        self.previous = state.x.copy()  # positions at the last recorded row (for max_displacement)
        self._parts = None

    @property
    def faces(self) -> np.ndarray:
        return self.scene.topology.faces

    def advance(self, n: int = 1) -> None:
        """n steps (fewer if a statics model converges first). Raises Diverged."""
        if getattr(self.integrator, "multi_step", False):
            self.integrator.step(self.state, n)
            return
        for _ in range(n):
            self.integrator.step(self.state)
            if self.converged:
                break

    def load(self, state) -> None:
        """Continue from other positions (a reset, a poke, a checkpoint) on the same topology."""
        self.state = state
        load = getattr(self.integrator, "load", None)
        load(state) if load else self.integrator.rebuild(self.scene, state)

    @property
    def converged(self) -> bool:
        return bool(getattr(self.integrator, "converged", False))

    def set_scene(self, scene, state) -> None:
        """A new topology (remesh, merge, split): the integrator rebuilds, the rows go on."""
        self.scene, self.state, self._parts = scene, state, None
        self.integrator.rebuild(scene, state)
        self.previous = state.x.copy()

    def _droplet_parts(self):
        """Per droplet: (vertex slice, faces renumbered from 0, its edges), cached per topology."""
        if self._parts is None:
            top = self.scene.topology
            self._parts = []
            for d, (v0, v1) in enumerate(top.vertex_ranges):
                f = top.droplet_mesh(d, top.faces)[1]
                self._parts.append((slice(v0, v1), f, meshes.edges(f)))
        return self._parts

    def rows(self) -> list:
        """One metrics row per droplet for the current state (max_displacement since the last call)."""
        x, same = self.state.x, self.previous.shape == self.state.x.shape
        extra = self.integrator.metrics(self.state)
        out = []
        for d, (span, f, e) in enumerate(self._droplet_parts()):
            prev = self.previous[span] if same else None
            row = metrics.shape_metrics(x[span], f, prev, e)
            if not same:
                row["max_displacement"] = float("nan")  # the vertices are new: no move to measure
            row |= {"step": self.state.step, "droplet": self.scene.topology.ids[d]}
            out.append(row | {k: (v[d] if isinstance(v, (list, tuple, np.ndarray)) else v) for k, v in extra.items()})
        self.previous = x.copy()
        return out

    def close(self) -> None:
        self.integrator.close()
