"""Mesh upkeep for a moving liquid surface (the `liquid` model), where each vertex carries φ.

- `smoothed`: a tangential umbrella step of the vertices, with φ re-interpolated at the moved
  vertices to first order, φ(x + δ) = φ + ∇_s φ·δ (δ is tangential, so only ∇_s φ enters).
  Vertices that simply follow the fluid crowd and stretch (a retracting end bulb is wrecked by
  t ≈ 3.3 in prototyping); a little of this each step keeps them spread.
- `sizing`: a target edge length per vertex that keeps `around` edges on every cross-section of a
  thinning neck: h = clamp(2π·r/around, h_min, h_max), r half the local thickness (an inward ray).
- `graded_remesh`: `remesh_botsch` (one target edge) made to follow such a sizing field along an
  axis. The mesh is mapped by a local scaling h_max/h(s) (s the coordinate along the axis,
  h(s) the smallest target near s, its slope limited): Z = ∫ h_max/h ds along the axis and the
  distance from it scaled by h_max/h(s). Uniform edges h_max in that space are edges h(s) back
  in ours; the new vertices are then put back onto the old surface (closest points).
- `transferred`: values carried to new vertices by barycentric interpolation at their closest
  points on the old surface (a closest-vertex copy would jolt φ by ∇φ·h/2).
"""
from __future__ import annotations

import numpy as np

from . import meshes, surface
from .intersect import inward_thickness
from .metrics import solid_moments


def surface_gradient(x, faces, phi) -> np.ndarray:
    """(N, 3): the area-weighted mean of the incident faces' gradients of the linear φ."""
    x, faces = np.asarray(x, float), np.asarray(faces, np.int64)
    a, b, c = (x[faces[:, k]] for k in range(3))
    n2 = np.cross(b - a, c - a)                                  # 2A n̂
    area2 = np.linalg.norm(n2, axis=1, keepdims=True)
    p = phi[faces]
    edges = p[:, :1] * (c - b) + p[:, 1:2] * (a - c) + p[:, 2:] * (b - a)
    grad = np.cross(n2 / area2, edges) / area2                   # ∇φ_f = n̂ × Σ φ_k e_k / 2A
    total, weight = np.zeros_like(x), np.zeros(len(x))
    for k in range(3):
        np.add.at(total, faces[:, k], grad * area2)
        np.add.at(weight, faces[:, k], area2[:, 0])
    return total / weight[:, None]


def smoothed(x, faces, phi, fraction: float = 0.1):
    """(x, φ) after one tangential umbrella step of `fraction`, φ moved with the vertices."""
    from .upkeep import _umbrella

    x = np.asarray(x, float)
    step = _umbrella(x, meshes.edges(faces))
    n = surface.vertex_normals(x, faces)
    step = fraction * (step - np.einsum("ij,ij->i", step, n)[:, None] * n)
    return x + step, phi + np.einsum("ij,ij->i", surface_gradient(x, faces, phi), step)


def sizing(x, faces, h_max: float, around: int = 16, h_min: float | None = None) -> np.ndarray:
    """(N,) target edge per vertex: 2π·r/around on a neck of radius r, within [h_min, h_max]
    (h_min defaults to h_max / 4)."""
    h_min = h_max / 4 if h_min is None else h_min
    reach = 2 * around * h_max / (2 * np.pi)
    r = np.minimum(inward_thickness(x, faces, reach), reach) / 2
    return np.clip(2 * np.pi * r / around, h_min, h_max)


def _axis(x, faces):
    centre, second = solid_moments(x, faces)[1:]
    return centre, np.linalg.eigh(second)[1][:, -1]    # the long axis


def graded_remesh(x, faces, h, iterations: int = 10, slope: float = 0.25):
    """(x_new, faces_new): isotropic remeshing to the per-vertex target `h` (varying along the
    droplet's long axis; `slope` limits dh/ds)."""
    import gpytoolbox

    x, h = np.asarray(x, float), np.asarray(h, float)
    h_max = float(h.max())
    centre, axis = _axis(x, faces)
    s = (x - centre) @ axis
    grid = np.linspace(s.min() - h_max, s.max() + h_max, max(64, int(4 * (np.ptp(s) + 2 * h_max) / h.min())))
    hg = np.full(len(grid), h_max)
    np.minimum.at(hg, np.clip(np.searchsorted(grid, s), 0, len(grid) - 1), h)
    ds = grid[1] - grid[0]
    for order in (range(1, len(grid)), range(len(grid) - 2, -1, -1)):   # |dh/ds| <= slope
        step = -1 if order.step > 0 else 1
        for i in order:
            hg[i] = min(hg[i], hg[i + step] + slope * ds)
    Z = np.r_[0.0, np.cumsum(h_max / (0.5 * (hg[1:] + hg[:-1])) * ds)] + grid[0]
    warp = lambda p, scale, s_new: centre + np.outer(s_new, axis) + (p - centre - np.outer((p - centre) @ axis, axis)) * scale[:, None]
    w = warp(x, h_max / np.interp(s, grid, hg), np.interp(s, grid, Z))
    u, g = gpytoolbox.remesh_botsch(w, np.asarray(faces, np.int32), iterations, h_max, True)
    z_new = (u - centre) @ axis
    s_new = np.interp(z_new, Z, grid)
    v = warp(u, np.interp(s_new, grid, hg) / h_max, s_new)
    v = transferred(x, faces, x, v)      # back onto the old surface (the warp bends flat triangles)
    return np.ascontiguousarray(v, float), np.ascontiguousarray(g, np.int32)


def transferred(old_x, old_faces, values, new_x) -> np.ndarray:
    """`values` (per old vertex, (N,) or (N, k)) at the new vertices, interpolated at their closest
    points on the old surface."""
    import gpytoolbox

    old_faces = np.asarray(old_faces, np.int32)
    _, face, bary = gpytoolbox.squared_distance(np.asarray(new_x, float), np.asarray(old_x, float),
                                                F=old_faces, use_cpp=True)
    values = np.asarray(values, float)
    corners = values[old_faces[face]]                     # (M, 3) or (M, 3, k)
    return np.einsum("mk,mk...->m...", bary, corners)


def long_edges(x, faces, h) -> float:
    """The largest ratio of an edge's length to its ends' mean target."""
    e = meshes.edges(faces)
    return float((np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1) / (0.5 * (h[e[:, 0]] + h[e[:, 1]]))).max())
