"""The paper's constants (public API; the code lives in tifluid.models.paper.constants)."""
from tifluid.models.paper.constants import (  # noqa: F401
    Constants, default_sigma, edge_scale, normalised, repulsion_numpy, DENSE_NNLS_EDGES,
    per_edge_inv_ke, onto_sphere_of_volume, stable_scale,
)

__all__ = ["Constants", "default_sigma", "edge_scale", "normalised", "repulsion_numpy",
           "DENSE_NNLS_EDGES", "per_edge_inv_ke", "onto_sphere_of_volume", "stable_scale"]
