"""The surface-tension model built from a preset: SurfaceTension with its mesh upkeep, tolerance
and γ. Taichi loads only in `build`."""
from __future__ import annotations


def build(preset, scene, state):
    """(SurfaceTension, the start state unchanged)."""
    from tifluid.kernels import runtime

    r, f = preset.run, preset.forces
    runtime.init(r.arch, r.threads or None)
    from tifluid.models.tension.minimiser import SurfaceTension
    from tifluid.surgery.upkeep import Upkeep

    upkeep = Upkeep.off() if f.upkeep == "off" else Upkeep()  # "remesh": the driver remeshes too
    return SurfaceTension(scene, dtype=r.dtype, tolerance=r.tolerance, upkeep=upkeep,
                          gamma=preset.fluid.surface_tension), state
