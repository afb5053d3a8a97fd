"""A closed drop landing on a wall, and leaving it: `landed` cuts it by a plane just above its
lowest point into an open drop whose rim, a small contact line, rests on the wall (the driver's
`touchdown` event); `lifted` closes a drop's shrunken rim with a flat patch and moves it off the
wall (`liftoff`).

The plane is parallel to the wall, PATCH_EDGES mean edges of wetted radius up the drop (a sphere
of radius R cut at height s above its lowest point leaves a patch of radius √(2Rs)); what lies
below it is dropped (a sliver of volume about πs²R, which the model's volume projection puts back),
the drop moves along the wall's normal by the gap and s so that the rim lies on the wall, and the
cut's slivers are remeshed away (upkeep.remesh keeps the rim a line on its plane).
"""
from __future__ import annotations

import numpy as np

from tifluid.core.topology import boundary_loops
from tifluid.geometry.contact import onto_plane
from tifluid.geometry.meshes import equal_volume_radius, signed_volume
from tifluid.surgery import upkeep

PATCH_EDGES = 1.5  # the wetted patch's radius at touchdown, in mean edge lengths
WETTING_EDGES = 0.05  # a drop on a wall whose surface comes this close to it beyond its line wets it there


def above(x, faces, point, normal, height: float):
    """(v, f): the part of the mesh more than `height` in front of the wall through `point` (unit
    `normal`), its cut rim (the new vertices, one per edge it crossed) moved onto the wall."""
    import trimesh  # only a landing drop needs it
    from trimesh.intersections import slice_faces_plane

    n = np.asarray(normal, np.float64)
    v, f, _ = slice_faces_plane(np.asarray(x, np.float64), np.asarray(faces, np.int64), plane_normal=n,
                                plane_origin=np.asarray(point) + height * n)
    kept = trimesh.Trimesh(v, f, process=True)  # the cut's vertices, one per face it crossed, merged
    kept.remove_unreferenced_vertices()
    v, f = np.array(kept.vertices, np.float64), np.array(kept.faces, np.int64)
    rim = (v - point) @ n <= height + 1e-12 * float(np.abs(v - point).max())  # on the cut, to roundoff
    return onto_plane(v, rim, point, n), f


def landed(x, faces, point, normal, edge: float):
    """(x', faces', offset): the closed drop (x, faces) cut and moved onto the wall through `point`
    with unit `normal` (into the liquid), remeshed at `edge`; `offset` is the move along the normal
    (the old surface moved by it is where the new one lies, for carrying its fields)."""
    x, n = np.asarray(x, np.float64), np.asarray(normal, np.float64)
    radius = equal_volume_radius(abs(signed_volume(x, faces)))
    cut = float(((x - point) @ n).min() + (PATCH_EDGES * edge) ** 2 / (2 * radius))
    offset = -cut * n
    u, g, _ = upkeep.remesh(*above(x + offset, faces, point, n, 0.0), edge)  # moved down first: cut at the wall
    return u, g, offset


def lifted(x, faces, normal, edge: float, lift: float):
    """(x', faces', offset): the open drop's rim closed by a fan about its centroid, moved `lift`
    along the wall's unit `normal` (off the wall), remeshed at `edge`; `offset` that move."""
    x, loop = np.asarray(x, np.float64), boundary_loops(faces)[0]
    fan = np.stack([np.roll(loop, -1), loop, np.full(len(loop), len(x))], axis=1)  # each rim edge reversed
    offset = lift * np.asarray(normal, np.float64)
    v = np.vstack([x, x[loop].mean(axis=0)]) + offset
    u, g, _ = upkeep.remesh(v, np.vstack([faces, fan]), edge)
    return u, g, offset


def spread_to(x, faces, point, normal, height: float, edge: float):
    """(x', faces', offset 0): the drop resting on the wall with what lies below `height` over the wall cut
    away (its surface came that close to the wall beyond its line), the cut's rim put on the wall:
    the wetted patch grows to where the surface reached; remeshed at `edge`."""
    u, g, _ = upkeep.remesh(*above(x, faces, point, normal, height), edge)
    return u, g, np.zeros(3)
