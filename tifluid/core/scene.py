"""Scene: the droplets and walls one simulation holds, on one Topology.

A Scene is immutable: a remesh, merge or split makes a new one (`with_topology`), and the
integrator is told to `rebuild` for it; the State is carried over through a vertex mapping
(`State.remapped`). Frames, metric rows and checkpoints live in the runner, so they survive.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tifluid.core.topology import Topology


@dataclass(frozen=True)
class Droplet:
    id: int
    volume: float                          # its volume (the target of volume-keeping models)
    velocity: tuple = (0.0, 0.0, 0.0)      # initial translation (models with inertia)


@dataclass(frozen=True)
class BoxClamp:
    """The paper's box: every vertex is clamped into [-half, half] after each move."""
    half: tuple


@dataclass(frozen=True)
class Wall:
    """A plane the liquid cannot cross; it wets at Young's contact angle (degrees)."""
    point: tuple
    normal: tuple                          # unit, pointing into the liquid's side
    contact_angle: float = 90.0
    contact_line: str = "free"           # "pinned": a drop's contact line on it does not move (the liquid)
    line_friction: float = 0.0           # Pa·s: > 0, the liquid's line moves at (γ/ζ)(cosθ_Y − cosθ)

    def distance(self, x) -> np.ndarray:
        return (np.asarray(x) - self.point) @ np.asarray(self.normal)


@dataclass(frozen=True)
class Scene:
    topology: Topology
    droplets: tuple                        # one Droplet per topology droplet, same order
    colliders: tuple = ()                  # BoxClamp and Wall objects

    def with_topology(self, topology: Topology, droplets=None) -> "Scene":
        return replace(self, topology=topology, droplets=tuple(droplets or self.droplets))

    @property
    def walls(self) -> tuple:
        return tuple(c for c in self.colliders if isinstance(c, Wall))

    @property
    def box(self) -> BoxClamp | None:
        return next((c for c in self.colliders if isinstance(c, BoxClamp)), None)
