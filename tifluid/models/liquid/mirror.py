"""A drop on a wall and its mirror image: the closed drop the wall's method of images makes.

A plane wall that is impermeable and free-slip asks ∂φ/∂n = 0 on the wetted area. The drop joined
to its reflection in the wall's plane is a closed drop whose flow, even about the plane, has no
normal velocity there: so the wall's problem is the closed mirrored drop's, with the free surface
meshed alone and its reflection added (Green's function of the half-space, as a second copy of
the mesh). The contact line is the seam where the two halves meet; its vertices are shared.

Vertices of the mirrored mesh: the free surface's N first, in its own order, then the reflections
of the vertices off the line. Faces: the free surface's, then their reflections, turned over.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from tifluid.core.topology import edges
from tifluid.geometry.contact import along_plane, onto_plane
from tifluid.geometry.operators import vertex_adjacency


def reflected(x, point, normal) -> np.ndarray:
    """x reflected in the plane through `point` with unit `normal`."""
    x = np.asarray(x, np.float64)
    normal = np.asarray(normal, np.float64)
    return x - 2.0 * ((x - np.asarray(point, np.float64)) @ normal)[:, None] * normal


@dataclass(frozen=True)
class Mirror:
    """The free surface (N vertices, `faces`) with its contact line `line` on the wall (`point`,
    unit `normal` into the liquid), and the closed mirrored mesh's numbering."""
    n: int
    faces: np.ndarray
    line: np.ndarray
    point: np.ndarray
    normal: np.ndarray

    @cached_property
    def off_line(self) -> np.ndarray:
        """The free surface's vertices off the line, in order: the ones reflected."""
        keep = np.ones(self.n, bool)
        keep[self.line] = False
        return np.flatnonzero(keep)

    @cached_property
    def image(self) -> np.ndarray:
        """(N,) each free vertex's mirror vertex: itself on the line, N + k for the k-th off it."""
        out = np.arange(self.n)
        out[self.off_line] = self.n + np.arange(len(self.off_line))
        return out

    @cached_property
    def mirrored_faces(self) -> np.ndarray:
        """The closed mesh's faces: the free surface's, then their reflections turned over."""
        image = self.image[self.faces]
        return np.vstack([self.faces, image[:, [0, 2, 1]]]).astype(self.faces.dtype)

    def mirrored(self, x) -> np.ndarray:
        """The closed mesh's vertices: the free surface's, the line's exactly on the plane, then
        the reflections of the rest."""
        x = self.onto_plane(x)
        return np.vstack([x, reflected(x[self.off_line], self.point, self.normal)])

    def mirrored_values(self, a) -> np.ndarray:
        """A per-vertex field of the free surface on the closed mesh (even about the plane)."""
        a = np.asarray(a, np.float64)
        return np.concatenate([a, a[self.off_line]])

    def onto_plane(self, x) -> np.ndarray:
        """x with the line's vertices projected exactly onto the wall's plane."""
        return onto_plane(np.asarray(x, np.float64), self.line, self.point, self.normal)

    def in_plane(self, v) -> np.ndarray:
        """v with the line's rows projected into the wall's plane."""
        return along_plane(v, self.line, self.normal)

    @cached_property
    def off_line_neighbours(self) -> tuple:
        """(the (L, M) sparse adjacency of the line's vertices to the mirrored mesh's vertices off the
        line, each line vertex's count of them): what a pinned line's vertices average over."""
        adj = vertex_adjacency(self.n + len(self.off_line), edges(self.mirrored_faces)).tocsr()
        keep = np.ones(adj.shape[0])
        keep[self.line] = 0.0
        off = (adj[self.line] @ sp.diags(keep)).tocsr()
        return off, np.asarray(off.sum(axis=1)).ravel()
