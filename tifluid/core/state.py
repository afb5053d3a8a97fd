"""State: what changes from step to step, kept apart from the topology and the model.

Plain float64 numpy arrays, one row per vertex of the scene's Topology: positions `x`, and
where a model has them velocities `v` and a velocity potential `phi`, plus the step count and
simulated time. Integrators may mirror these in Taichi fields while they step; the State is
the copy that metrics, renderers, writers and checkpoints read. `arrays()` / `from_arrays()`
are the whole state, every field, for a checkpoint.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FIELDS = ("x", "v", "phi")


@dataclass
class State:
    x: np.ndarray                      # (N, 3) positions
    v: np.ndarray | None = None        # (N, 3) velocities, for models with inertia
    phi: np.ndarray | None = None      # (N,) velocity potential (liquid model)
    step: int = 0
    time: float = 0.0                  # simulated seconds (physical models); 0 for relaxations
    extra: dict = field(default_factory=dict)  # model-owned arrays that a checkpoint must keep

    def clone(self) -> "State":
        copy = lambda a: None if a is None else np.array(a, copy=True)
        return State(copy(self.x), copy(self.v), copy(self.phi), self.step, self.time,
                     {k: copy(a) for k, a in self.extra.items()})

    def arrays(self) -> dict:
        """Every field as numpy arrays (what a checkpoint saves)."""
        out = {k: getattr(self, k) for k in FIELDS if getattr(self, k) is not None}
        out |= {f"extra.{k}": a for k, a in self.extra.items()}
        return out | {"step": np.int64(self.step), "time": np.float64(self.time)}

    @classmethod
    def from_arrays(cls, arrays: dict) -> "State":
        get = lambda k: None if k not in arrays else np.array(arrays[k], np.float64)
        extra = {k[len("extra."):]: np.array(a) for k, a in arrays.items() if k.startswith("extra.")}
        return cls(get("x"), get("v"), get("phi"), int(arrays["step"]), float(arrays["time"]), extra)

    def remapped(self, x, mapping) -> "State":
        """The state on a new mesh with positions `x`: every per-vertex field carried over through
        `mapping` (for each new vertex, the old vertex it takes its values from)."""
        pick = lambda a: None if a is None else np.asarray(a)[mapping]
        return State(np.asarray(x, np.float64), pick(self.v), pick(self.phi), self.step, self.time,
                     {k: pick(a) for k, a in self.extra.items()})
