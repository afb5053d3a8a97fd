"""Surface tension: least area at fixed volume (statics), with walls at contact angles.

`MODEL` is its plugin object (tifluid.models.registry): no preset keys of its own ([fluid]
surface_tension, [run] tolerance and [forces] upkeep are everyone's), drops on [[walls]], merging,
remeshing and a convergence test; the viewer's sliders set the radius and the merge gap.
"""
from tifluid.models.registry import Capabilities, Control, Model
from tifluid.models.tension import factory

METRICS = ("energy", "area", "area_excess", "volume_drift", "min_angle", "residual", "shift")  # and per wall

CONTROLS = (
    Control("radius", ("mesh", "radius"), (0.1, 3.0, 0.05), "radius"),
    Control("merge_gap", ("forces", "merge_gap"), (0.0, 2.0, 0.05), "merge gap (edges)"),
)

MODEL = Model(
    name="surface-tension", summary="least area at fixed volume", label="Surface-tension model",
    build=factory.build,
    capabilities=Capabilities(walls=True, merging=True, convergence=True, remeshing=True, metrics=METRICS,
                              controls=CONTROLS),
)
