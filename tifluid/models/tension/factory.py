"""The surface-tension model built from a preset: SurfaceTension with its mesh upkeep, tolerance
and γ. Taichi loads only in `build`."""
from __future__ import annotations

from tifluid.core.errors import BadInput

# Steeper than this, the free surface runs along the wall for so long near the contact line that
# the faces there pass through the wall (175°), or the line is too small for the remesh to keep (179°).
MAX_CONTACT_ANGLE = 170.0


def build(preset, scene, state):
    """(SurfaceTension, the start state unchanged)."""
    from tifluid.kernels import runtime

    r, f = preset.run, preset.forces
    for k, w in enumerate(preset.walls):
        if w.contact_angle > MAX_CONTACT_ANGLE:
            raise BadInput(f"{preset.source}: [[walls]] {k} contact_angle: the surface-tension model follows contact "
                           f"angles up to {MAX_CONTACT_ANGLE:g} degrees (a steeper drop's faces pass through the wall "
                           f"beside its contact line); expected at most {MAX_CONTACT_ANGLE:g}, got {w.contact_angle:g}")
        if w.contact_line != "free":
            raise BadInput(f"{preset.source}: [[walls]] {k} contact_line: the surface-tension model's drops find their "
                           f"least area with the line free on the wall; expected \"free\", got {w.contact_line!r}")
    runtime.init(r.arch, r.threads or None)
    from tifluid.models.tension.minimiser import SurfaceTension
    from tifluid.surgery.upkeep import Upkeep

    upkeep = Upkeep.off() if f.upkeep == "off" else Upkeep()  # "remesh": the driver remeshes too
    return SurfaceTension(scene, dtype=r.dtype, tolerance=r.tolerance, upkeep=upkeep,
                          gamma=preset.fluid.surface_tension), state
