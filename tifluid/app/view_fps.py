"""The viewer's loop measured without a window (`tifluid view --fps`, `tifluid bench`)."""
from __future__ import annotations

import copy
import time
from pathlib import Path

from tifluid.sim import runner
from tifluid.config.presets import Preset
from tifluid.app.viewer import Viewer


def measure_fps(preset: Preset, frames: int = 200, max_seconds: float = 10.0) -> float:
    """Frames per second of the viewer's loop without a window: one step and one render per
    frame, metrics every 10th; stops early after `max_seconds`."""
    viewer = Viewer(preset, Path("."))
    try:
        for _ in range(3):  # compile the kernels first
            viewer.advance()
        t0, n = time.perf_counter(), 0
        while n < frames and (n == 0 or time.perf_counter() - t0 < max_seconds):
            viewer.advance()
            n += 1
        return n / (time.perf_counter() - t0)
    finally:
        viewer.close()


def fps_rows(preset: Preset, frames: int = 200, max_seconds: float = 10.0) -> list:
    """(label, vertices, fps) for the preset and its settings on icospheres of 2562 and 10242 vertices."""
    variants = [("preset " + preset.name, preset)]
    for subdivisions in (4, 5):
        p = copy.deepcopy(preset)
        p.mesh.kind, p.mesh.subdivisions = "icosphere", subdivisions
        variants.append((f"icosphere {subdivisions}", p))
    return [(label, len(runner.build_mesh(p)[0]), measure_fps(p, frames, max_seconds)) for label, p in variants]


def fps_table(preset: Preset, frames: int = 200) -> str:
    r = preset.render
    lines = [f"{'mesh':<24}{'vertices':>9}{'fps':>9}   ({r.width}x{r.height}, {preset.forces.repulsion} repulsion)"]
    lines += [f"{label:<24}{n:>9}{fps:>9.1f}" for label, n, fps in fps_rows(preset, frames)]
    return "\n".join(lines)
