"""Shape metrics (public API; the code lives in tifluid.geometry.metrics)."""
from tifluid.geometry.metrics import (  # noqa: F401
    FIELDS, surface_area, shape_metrics,
)

__all__ = ["FIELDS", "surface_area", "shape_metrics"]
