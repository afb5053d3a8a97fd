"""The paper's model: Fruchterman-Reingold relaxation (Somlo), with its constants.

`MODEL` is its plugin object (tifluid.models.registry): its [forces] constants and the [run] box
it is clamped in, the viewer's sliders (sigma, mu, radius; kg, ke, maxdisp in raw mode).
"""
from tifluid.config.fields import spec
from tifluid.models.paper import factory
from tifluid.models.paper.constants import default_sigma
from tifluid.models.registry import Capabilities, Control, Model


def _auto_sigma(preset, faces) -> float:
    return default_sigma(faces)


NORMALISED = ("forces", "mode", "normalised")
RAW = ("forces", "mode", "raw")

KEYS = (
    ("forces", "mode", "str", spec("normalised", choices=("normalised", "raw"),
                                   doc="normalised: sigma/mu keep the radius; raw: the paper's kg, ke, maxdisp")),
    ("forces", "sigma", "float | None", spec(None, range=(1e-6, 1.0), auto=True,
                                             doc="spring stiffness per step (auto: min(0.05, 0.5/max degree))")),
    ("forces", "mu", "float", spec(0.2, range=(1e-6, 10.0), doc="step cap as a fraction of the edge length")),
    ("forces", "kg", "float", spec(1.0, range=(1e-12, 1e12), doc="raw: repulsion constant")),
    ("forces", "ke", "float", spec(1.0, range=(1e-12, 1e12), doc="raw: spring constant")),
    ("forces", "maxdisp", "float", spec(0.05, range=(1e-12, 1e12), doc="raw: largest move per step")),
    ("forces", "per_edge", "bool", spec(False, doc="per-edge stiffness so the start (or its sphere) is force-free")),
    ("forces", "per_edge_project", "bool", spec(True, doc="per-edge targets from the sphere of the mesh's own volume")),
    ("forces", "repulsion", "str", spec("auto", choices=("direct", "barnes-hut", "auto"),
                                        doc="auto: direct below 6000 vertices, Barnes-Hut from there")),
    ("forces", "theta", "float", spec(0.5, range=(0.0, 0.95), doc="Barnes-Hut opening angle (0: exact)")),
    ("run", "box", "list", spec([8.0, 8.0, 8.0], range=(1e-9, 1e12), doc="W, H, D of the clamping box, centred")),
)

CONTROLS = (
    Control("sigma", ("forces", "sigma"), (0.005, 0.15, 0.001), "spring stiffness σ", auto=_auto_sigma,
            when=NORMALISED),
    Control("mu", ("forces", "mu"), (0.01, 1.0, 0.01), "step cap μ", when=NORMALISED),
    Control("radius", ("mesh", "radius"), (0.1, 3.0, 0.05), "radius", when=NORMALISED),
    Control("kg", ("forces", "kg"), None, "repulsion kg", when=RAW),
    Control("ke", ("forces", "ke"), None, "spring ke", when=RAW),
    Control("maxdisp", ("forces", "maxdisp"), None, "largest move", when=RAW),
)

MODEL = Model(
    name="paper", summary="Somlo's relaxation", label="Spring model", build=factory.build, keys=KEYS,
    capabilities=Capabilities(box=True, compare_with="surface-tension", controls=CONTROLS),
    retune=factory.retune,
)
