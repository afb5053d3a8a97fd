"""tifluid: liquids in zero gravity, after Somlo's "Simulating Fluids in Zero Gravity".

Public API: `Simulation`, `tifluid.meshes`, `tifluid.metrics.shape_metrics`, `tifluid.render.render`.
"""
__version__ = "0.2.0"


def __getattr__(name):
    # Importing tifluid stays cheap (no Taichi) until a Simulation is asked for.
    if name == "Simulation":
        from .solver import Simulation

        return Simulation
    if name in ("meshes", "metrics", "render", "presets", "model"):
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'tifluid' has no attribute {name!r}")
