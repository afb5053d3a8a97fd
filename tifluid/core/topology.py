"""Topology: the immutable connectivity of a scene's surface meshes.

One `Topology` holds every droplet of a scene in one vertex numbering: droplet d owns the
vertices `vertex_ranges[d]` (contiguous) and the faces `face_ranges[d]`. Everything a kernel
needs to gather per vertex is derived once and cached: unique edges, the neighbour CSR (with
each entry's edge index), and the vertex -> incident-face CSR (with the corner the vertex is in).
A remesh, merge or split makes a new Topology; nothing here ever changes in place.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tifluid.geometry import meshes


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
        return meshes.edges(self.faces)

    @cached_property
    def neighbour_csr(self):
        """(offsets, neighbours, edge_of): meshes.neighbour_csr of this topology."""
        return meshes.neighbour_csr(self.n_vertices, self.edges)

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
        directed = self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        key = np.sort(directed, axis=1)
        _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        return directed[counts[inverse.ravel()] == 1].astype(np.int32)

    @cached_property
    def boundary_vertices(self) -> np.ndarray:
        return np.unique(self.boundary_edges)

    @cached_property
    def boundary_loops(self) -> tuple:
        """Each rim as an ordered vertex loop (int64 array), edges running as in the faces; () if closed."""
        nxt = dict(self.boundary_edges.tolist())
        if len(nxt) != len(self.boundary_edges):
            raise ValueError("topology: a boundary vertex starts two rim edges (a pinched rim)")
        loops, left = [], set(nxt)
        while left:
            loop = [min(left)]
            while nxt[loop[-1]] != loop[0]:
                loop.append(nxt[loop[-1]])
            left -= set(loop)
            loops.append(np.array(loop, np.int64))
        return tuple(loops)
