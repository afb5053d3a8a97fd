"""The liquid: potential flow on the surface by boundary elements, with its analytic references.

`MODEL` is its plugin object (tifluid.models.registry): its [forces] upkeep keys (split, smoothing,
follow, neck_edges) and its contact gap, the [fluid] start (squeeze, filter), the [run] time step; it is timed, has
inertia and carries φ (and its State.extra, the DtN warm start q) through remeshes, merges and splits; the report's
energies-and-modes section; the viewer's sliders γ, ν and the poke's strength.
"""
from tifluid.config.fields import spec
from tifluid.models.liquid import factory
from tifluid.models.registry import Capabilities, Control, Model, ReportSection


def report_section(run, preset, name: str):
    """The report's "liquid" section (tifluid.models.liquid.report, which loads Taichi and scipy)."""
    from tifluid.models.liquid import report

    return report.section(run, preset, name)


KEYS = (
    ("forces", "split", "bool", spec(True, doc="liquid: a neck thinner than split_radius is cut and both sides capped")),
    ("forces", "split_radius", "float", spec(0.5, range=(0.0, 10.0), doc="that neck radius, in mean edge lengths")),
    ("forces", "smoothing", "float", spec(0.0, range=(0.0, 0.5), doc="liquid: tangential smoothing of the vertices "
                                          "each step, as a fraction of the umbrella step (less in a step shorter "
                                          "than the capillary limit; φ moves with them; 0: off)")),
    ("forces", "follow", "float", spec(1.0, range=(0.0, 1.0), doc="liquid: the fraction of the flow's tangential "
                                       "velocity the vertices follow (1: they are fluid particles; 0: normal motion "
                                       "only, φ corrected)")),
    ("forces", "neck_edges", "int", spec(0, range=(0, 64), doc="liquid: remesh finer where the surface bends, this "
                                         "many edges to a full turn of its normal (so many around a thinning neck; "
                                         "down to a quarter of the start's edge; 0: off); the time step follows")),
    ("forces", "contact_gap", "float", spec(0.05, range=(0.01, 1.0), doc="liquid: drops merge (or stop, merge off) when "
                                            "their surfaces come this close, in mean edge lengths (in place of "
                                            "merge_gap; the step shortens as they close, so no step passes it)")),
    ("fluid", "squeeze_mode", "int", spec(0, range=(0, 8), doc="liquid: start with an l-mode velocity potential (0: none)")),
    ("fluid", "squeeze_speed", "float", spec(0.0, range=(-1e3, 1e3), doc="liquid: its peak surface speed in m/s")),
    ("fluid", "filter", "float", spec(0.0, range=(0.0, 0.99), doc="liquid: mild smoothing of φ against spurious "
                                      "modes (0: off)")),
    ("run", "dt", "float | None", spec(None, range=(1e-12, 1e3), auto=True,
                                       doc="liquid: time step in s (auto: cfl x capillary limit)")),
    ("run", "cfl", "float", spec(0.5, range=(0.01, 1.0), doc="liquid: fraction of the capillary time-step limit")),
)

METRICS = ("time", "kinetic_energy", "surface_energy", "energy_total", "volume", "com_velocity_x", "com_velocity_y",
           "com_velocity_z", "centre_x", "centre_y", "centre_z", "mode_l2", "mode_l3", "mode_l4", "mode_l5",
           "gmres_iterations",
           "oscillation_energy", "energy_removed")

CONTROLS = (
    Control("surface_tension", ("fluid", "surface_tension"), (0.005, 0.2, 0.001), "surface tension γ (N/m)"),
    Control("viscosity", ("fluid", "viscosity"), (0.0, 1e-4, 1e-6), "viscosity ν (m²/s)"),
    Control("poke", (), (0.1, 5.0, 0.1), "poke strength", default=1.0),
)

MODEL = Model(
    name="liquid", summary="potential flow", label="Liquid", build=factory.build, keys=KEYS,
    capabilities=Capabilities(
        timed=True, inertia=True, walls=True, touchdown=True, fields=("phi",), merging=True, splitting=True, remeshing=True, graded=True,
        keeps_resolution=True, seam_edges=3.0, smoothing=True, own_mode=True, metrics=METRICS,
        report_sections=(ReportSection("liquid", report_section),),
        evolver_note="not run: a liquid's shape is in motion, not at an area minimum", controls=CONTROLS),
    poke=factory.poke,
)
