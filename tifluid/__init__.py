"""tifluid: liquids in zero gravity, after Somlo's "Simulating Fluids in Zero Gravity".

Public API: `Simulation`, `tifluid.meshes`, `tifluid.metrics.shape_metrics`, `tifluid.render.render`.
"""
import importlib

__version__ = "0.2.0"
__all__ = ["Simulation", "meshes", "metrics", "render", "presets", "model", "__version__"]

_MODULES = {"meshes": "tifluid.meshes", "metrics": "tifluid.metrics", "render": "tifluid.render",
            "presets": "tifluid.config.presets", "model": "tifluid.model"}


def __getattr__(name):
    # Importing tifluid stays cheap (no Taichi) until a Simulation is asked for.
    if name == "Simulation":
        from tifluid.kernels.solver import Simulation

        return Simulation
    if name in _MODULES:
        return importlib.import_module(_MODULES[name])
    raise AttributeError(f"module 'tifluid' has no attribute {name!r}")
