"""Topology: the immutable connectivity of a scene's surface meshes.

One `Topology` holds every droplet of a scene in one vertex numbering: droplet d owns the
vertices `vertex_ranges[d]` (contiguous) and the faces `face_ranges[d]`. Everything a kernel
needs to gather per vertex is derived once and cached: unique edges, the neighbour CSR (with
each entry's edge index), and the vertex -> incident-face CSR (with the corner the vertex is in).
A remesh, merge or split makes a new Topology; nothing here ever changes in place.

The connectivity of a face array alone (half edges, unique edges, neighbour lists, the vertex
adjacency matrix, an open mesh's rim edges and loops, whether it is closed) are the plain functions
below: the one home of each, for Topology and for the geometry above it.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tifluid.core import libraries


def half_edges(faces) -> np.ndarray:
    """(3F, 2) the directed edges of the faces in order: face f's (0→1, 1→2, 2→0) are rows 3f..3f+2."""
    return np.asarray(faces)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)


def unique_rows(rows, return_inverse: bool = False, return_counts: bool = False):
    """np.unique(rows, axis=0) of non-negative integer rows (edges, faces) and its inverse and
    counts as asked, the same to the bit: each row packed into one int64 (lexicographic order is
    the packed order), which numpy sorts many times faster than rows; np.unique's own way where
    the numbers are too large to pack."""
    rows = np.asarray(rows)
    bits = 63 // max(rows.shape[1], 1)
    if not len(rows) or rows.min() < 0 or rows.max() >= 1 << bits:
        return np.unique(rows, axis=0, return_inverse=return_inverse, return_counts=return_counts)
    key = np.zeros(len(rows), np.int64)
    for column in rows.T.astype(np.int64):
        key = (key << bits) | column
    _, first, inverse, counts = np.unique(key, return_index=True, return_inverse=True, return_counts=True)
    found = (rows[first],) + ((inverse.reshape(-1),) if return_inverse else ()) + ((counts,) if return_counts else ())
    return found if len(found) > 1 else found[0]


def edges(faces) -> np.ndarray:
    """Unique undirected edges (E, 2) int32, each as (low, high), sorted."""
    return unique_rows(np.sort(half_edges(faces), axis=1)).astype(np.int32)


def neighbour_csr(n: int, edge_list):
    """Compressed neighbour lists: `offsets` (n+1,), `neighbours` (2E,), `edge_of` (2E,) the edge
    index of each entry. Vertex i's neighbours are neighbours[offsets[i]:offsets[i+1]]."""
    edge_list = np.asarray(edge_list)
    src = np.concatenate([edge_list[:, 0], edge_list[:, 1]])
    dst = np.concatenate([edge_list[:, 1], edge_list[:, 0]])
    eid = np.concatenate([np.arange(len(edge_list))] * 2)
    order = np.lexsort((dst, src))
    offsets = np.zeros(n + 1, np.int32)
    np.cumsum(np.bincount(src, minlength=n), out=offsets[1:])
    return offsets, dst[order].astype(np.int32), eid[order].astype(np.int32)


def boundary_edges(faces) -> np.ndarray:
    """(B, 2) int32 the directed edges used by one face only, in face order (an open mesh's rim)."""
    directed = half_edges(faces)
    _, inverse, counts = unique_rows(np.sort(directed, axis=1), return_inverse=True, return_counts=True)
    return directed[counts[inverse.ravel()] == 1].astype(np.int32)


def boundary_loops(faces) -> tuple:
    """Each rim as an ordered vertex loop (int64), edges running as in the faces, starting at its
    smallest vertex, the loops in the order of those; () if closed. ValueError on a pinched rim
    (a vertex starting two rim edges).

    gpytoolbox.boundary_loops walks them; it starts each loop at an arbitrary vertex of it and
    lists the loops in its own order, so both are put in the order above (then the loops are the
    ones a plain walk of `boundary_edges` gives, to the bit)."""
    gpytoolbox = libraries.gpytoolbox()  # slow to import: only where a rim is looked for

    rim = boundary_edges(faces)
    if len(np.unique(rim[:, 0])) != len(rim):
        raise ValueError("topology: a boundary vertex starts two rim edges (a pinched rim)")
    if len(rim) == 0:
        return ()
    loops = gpytoolbox.boundary_loops(np.asarray(faces), allow_wrong_orientations=False)
    loops = [np.roll(np.asarray(loop, np.int64), -int(np.argmin(loop))) for loop in loops]
    return tuple(sorted(loops, key=lambda loop: loop[0]))


def closedness_problem(faces) -> str | None:
    """What keeps `faces` from being closed and consistently wound (every edge used once in each
    direction), or None if nothing does."""
    directed = half_edges(faces)
    _, counts = unique_rows(np.sort(directed, axis=1), return_counts=True)
    if (counts != 2).any():
        return (f"not watertight ({int((counts != 2).sum())} edges not shared by exactly two faces); "
                "expected a closed surface")
    if len(unique_rows(directed)) != len(directed):
        return "faces are not consistently wound; expected every edge used once in each direction"
    return None


@dataclass(frozen=True, eq=False)
class Topology:
    faces: np.ndarray          # (F, 3) int32, outward winding
    vertex_ranges: tuple       # ((start, stop), ...) per droplet
    face_ranges: tuple         # ((start, stop), ...) per droplet
    ids: tuple = ()            # droplet ids (kept across merges and splits); default 0, 1, ...

    @classmethod
    def of(cls, faces, n_vertices: int | None = None) -> "Topology":
        """A single droplet."""
        faces = np.ascontiguousarray(faces, np.int32)
        n = int(faces.max()) + 1 if n_vertices is None else int(n_vertices)
        return cls(faces, ((0, n),), ((0, len(faces)),), (0,))

    @classmethod
    def join(cls, parts, ids=None) -> "Topology":
        """Several droplets, `parts` = [(faces, n_vertices), ...], numbered one after another."""
        faces, vr, fr, nv, nf = [], [], [], 0, 0
        for f, n in parts:
            faces.append(np.asarray(f, np.int32) + nv)
            vr.append((nv, nv + int(n)))
            fr.append((nf, nf + len(f)))
            nv, nf = nv + int(n), nf + len(f)
        ids = tuple(range(len(vr))) if ids is None else tuple(int(i) for i in ids)
        return cls(np.ascontiguousarray(np.concatenate(faces), np.int32), tuple(vr), tuple(fr), ids)

    def __post_init__(self):
        if not self.ids:
            object.__setattr__(self, "ids", tuple(range(len(self.vertex_ranges))))

    @property
    def n_vertices(self) -> int:
        return self.vertex_ranges[-1][1]

    @property
    def n_droplets(self) -> int:
        return len(self.vertex_ranges)

    def droplet_mesh(self, d: int, vertices):
        """Droplet d's own (vertices, faces), renumbered from 0."""
        (v0, v1), (f0, f1) = self.vertex_ranges[d], self.face_ranges[d]
        return np.asarray(vertices)[v0:v1], self.faces[f0:f1] - v0

    @cached_property
    def droplet(self) -> np.ndarray:
        """(N,) the droplet index of every vertex."""
        return np.repeat(np.arange(self.n_droplets, dtype=np.int32), [b - a for a, b in self.vertex_ranges])

    @cached_property
    def face_droplet(self) -> np.ndarray:
        """(F,) the droplet index of every face."""
        return np.repeat(np.arange(self.n_droplets, dtype=np.int32), [b - a for a, b in self.face_ranges])

    @cached_property
    def edges(self) -> np.ndarray:
        return edges(self.faces)

    @cached_property
    def neighbour_csr(self):
        """(offsets, neighbours, edge_of): `neighbour_csr` of this topology."""
        return neighbour_csr(self.n_vertices, self.edges)

    @cached_property
    def vertex_faces(self):
        """(offsets, faces, corner): vertex i lies in faces[offsets[i]:offsets[i+1]], at `corner` of each.
        Sorted by face index, so a gather over them always sums in the same order."""
        flat = self.faces.ravel()
        order = np.argsort(flat, kind="stable")
        offsets = np.zeros(self.n_vertices + 1, np.int32)
        np.cumsum(np.bincount(flat, minlength=self.n_vertices), out=offsets[1:])
        return offsets, (order // 3).astype(np.int32), (order % 3).astype(np.int32)

    @cached_property
    def boundary_edges(self) -> np.ndarray:
        """(B, 2) directed edges used by one face only (an open mesh's rim, e.g. a contact line)."""
        return boundary_edges(self.faces)

    @cached_property
    def boundary_vertices(self) -> np.ndarray:
        return np.unique(self.boundary_edges)

    @cached_property
    def open_droplets(self) -> frozenset:
        """The droplets whose mesh has a rim (resting on a wall)."""
        return frozenset(self.droplet[self.boundary_vertices].tolist())

    @cached_property
    def boundary_loops(self) -> tuple:
        """`boundary_loops` of this topology: each rim as an ordered vertex loop; () if closed."""
        return boundary_loops(self.faces)
