"""State: what changes from step to step, kept apart from the topology and the model.

Plain float64 numpy arrays, one row per vertex of the scene's Topology: positions `x`, and
where a model has them velocities `v` and a velocity potential `phi`, plus the step count and
simulated time. Integrators may mirror these in Taichi fields while they step; the State is
the copy that metrics, renderers, writers and checkpoints read. `arrays()` / `from_arrays()`
are the whole state, every field, for a checkpoint.

A model's own numbers come in two kinds, kept apart so that a new mesh treats each right:
- `extra`: per-vertex arrays (one row per vertex), carried onto a new mesh (remesh, merge,
  split) like `phi`, by interpolation or from the nearest old vertex;
- `held`: everything else the integrator needs to go on exactly where it was: scalars,
  per-droplet arrays, what rebuilds its caches bit for bit. A new topology starts without
  them (`remapped`); the integrator's `rebuild` then writes its own, and each step keeps them
  current, so a checkpoint taken at any step has them all. `load` takes them back; a state
  without them (a reset, a poke) starts the integrator afresh.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tifluid.core.errors import BadInput

FIELDS = ("x", "v", "phi")


@dataclass
class State:
    x: np.ndarray                      # (N, 3) positions
    v: np.ndarray | None = None        # (N, 3) velocities, for models with inertia
    phi: np.ndarray | None = None      # (N,) velocity potential (liquid model)
    step: int = 0
    time: float = 0.0                  # simulated seconds (physical models); 0 for relaxations
    extra: dict = field(default_factory=dict)  # model-owned per-vertex arrays, carried to a new mesh
    held: dict = field(default_factory=dict)   # the integrator's other numbers, dropped at a new mesh

    def clone(self) -> "State":
        copy = lambda a: None if a is None else np.array(a, copy=True)
        return State(copy(self.x), copy(self.v), copy(self.phi), self.step, self.time,
                     {k: copy(a) for k, a in self.extra.items()}, {k: copy(a) for k, a in self.held.items()})

    def arrays(self) -> dict:
        """Every field as numpy arrays (what a checkpoint saves)."""
        out = {k: getattr(self, k) for k in FIELDS if getattr(self, k) is not None}
        out |= {f"extra.{k}": a for k, a in self.extra.items()}
        out |= {f"held.{k}": np.asarray(a) for k, a in self.held.items()}
        return out | {"step": np.int64(self.step), "time": np.float64(self.time)}

    @classmethod
    def from_arrays(cls, arrays: dict) -> "State":
        get = lambda k: None if k not in arrays else np.array(arrays[k], np.float64)
        part = lambda prefix: {k[len(prefix):]: np.array(a) for k, a in arrays.items() if k.startswith(prefix)}
        return cls(get("x"), get("v"), get("phi"), int(arrays["step"]), float(arrays["time"]),
                   part("extra."), part("held."))

    def remapped(self, x, mapping) -> "State":
        """The state on a new mesh with positions `x`: every per-vertex field carried over through
        `mapping` (for each new vertex, the old vertex it takes its values from); no `held`
        numbers (the integrator's rebuild for the new topology writes its own)."""
        pick = lambda a: None if a is None else np.asarray(a)[mapping]
        return State(np.asarray(x, np.float64), pick(self.v), pick(self.phi), self.step, self.time,
                     {k: pick(a) for k, a in self.extra.items()})

    def held_value(self, key: str, shape: tuple = (), default=None):
        """held[key] as float64: a float for shape () (stored 0-d or as one element), else an array of
        `shape`; `default` when absent. BadInput naming the key when its shape is another (a
        checkpoint is untrusted input; tifluid.sim.checkpoint has checked that it is finite)."""
        if key not in self.held:
            return default
        a = np.asarray(self.held[key], np.float64)
        if shape == () and a.size == 1:
            return float(a.reshape(()))
        if a.shape != tuple(shape):
            raise BadInput(f"state.held.{key}: expected shape {tuple(shape)}, got {a.shape}; "
                           "the file is damaged (start without it)")
        return a.copy()
