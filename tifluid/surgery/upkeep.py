"""Mesh upkeep: keep triangles well shaped without changing the surface's shape.

- `tangential_smoothing` moves each vertex toward its neighbours' mean *within the tangent
  plane only* (the normal part of the umbrella step is dropped), so the shape stays put to
  first order; a volume-keeping model re-projects the volume afterwards.
- `remesh` is isotropic remeshing to a target edge length (split, collapse, flip, tangential
  relaxation, projection back onto the old surface) by gpytoolbox's `remesh_botsch`. It returns
  the new (x, faces) and, for each new vertex, the closest old one (for `State.remapped`). An
  OPEN mesh whose boundary lies on a plane (a drop's contact line on a wall) is capped with a
  flat fan first, its rim passed as feature edges, remeshed, and the cap dropped again: without
  the cap `remesh_botsch` keeps boundary vertices fixed, so the line would never refine.

`Upkeep` holds the settings a model applies between steps.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tifluid.core import libraries
from tifluid.core.topology import boundary_loops
from tifluid.geometry import meshes
from tifluid.geometry.intersect import nearest_vertices
from tifluid.geometry.operators import umbrella


@dataclass(frozen=True)
class Upkeep:
    smooth_below: float = 10.0      # degrees: smooth when the smallest angle falls below this
    smoothing: float = 0.5          # fraction of the tangential umbrella step
    iterations: int = 3             # smoothing passes each time it triggers

    @classmethod
    def off(cls) -> "Upkeep":
        return cls(smooth_below=0.0)


def tangential_smoothing(x, faces, fraction: float = 0.5, iterations: int = 1, fixed=None):
    """x (N, 3) after `iterations` tangential umbrella steps of `fraction`; `fixed` vertices
    (e.g. a contact line) stay where they are."""
    x, e = np.array(x, np.float64), meshes.edges(faces)
    for _ in range(iterations):
        step = umbrella(x, e)
        n = meshes.vertex_normals(x, faces)
        step -= np.einsum("ij,ij->i", step, n)[:, None] * n
        if fixed is not None:
            step[fixed] = 0
        x += fraction * step
    return x


def remesh(x, faces, edge_length: float, iterations: int = 10):
    """(x_new, faces_new, mapping): `remesh_botsch` to `edge_length`; `mapping[j]` is the old
    vertex closest to new vertex j. An open mesh's single rim stays a line on its plane and
    is refined with the rest."""
    gpytoolbox = libraries.gpytoolbox()
    x = np.asarray(x, np.float64)
    faces = np.asarray(faces, np.int64)
    loops = boundary_loops(faces)
    if len(loops) > 1:
        raise ValueError("remesh: the open mesh has more than one boundary loop")
    if not loops:
        v, f = gpytoolbox.remesh_botsch(x, faces.astype(np.int32), iterations, float(edge_length), True)
    else:
        # rim edges run (loop[k], loop[k+1]) in the free surface's faces; the cap runs them backwards
        (loop,), centre = loops, len(x)
        cap = np.stack([np.roll(loop, -1), loop, np.full(len(loop), centre)], axis=1)
        closed_v = np.vstack([x, x[loop].mean(axis=0)])
        closed_f = np.vstack([faces, cap]).astype(np.int32)
        feature_edges = np.stack([loop, np.roll(loop, -1)], axis=1).astype(np.int32)
        v, f = gpytoolbox.remesh_botsch(closed_v, closed_f, iterations, float(edge_length), True,
                                        feature_edges=feature_edges)
        f = _drop_cap(v, f, x[loop])
        used = np.unique(f)
        renumber = np.full(len(v), -1, np.int64)
        renumber[used] = np.arange(len(used))
        v, f = v[used], renumber[f]
    mapping = nearest_vertices(x, v)
    return np.ascontiguousarray(v, np.float64), np.ascontiguousarray(f, np.int32), mapping.astype(np.int64)


def _drop_cap(v, f, rim_points):
    """Faces of the remeshed closed surface minus those whose three corners lie on the rim's plane
    (least-squares fit): the flat cap, and any flap of the free surface folded flat onto the plane
    (three line vertices: a remesh at a small contact angle can leave one; it bounds nothing, and
    its mirror image in the wall would cancel it, its vertices' volume gradient zero)."""
    centre = rim_points.mean(axis=0)
    normal = np.linalg.svd(rim_points - centre)[2][-1]
    scale = np.linalg.norm(rim_points - centre, axis=1).max()
    on_plane = (np.abs((v[f] - centre) @ normal) < 1e-6 * scale).all(axis=1)
    return f[~on_plane]
