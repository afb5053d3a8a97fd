"""Walls for the surface-tension model: a droplet's open rim resting on a plane wets it.

Only the free surface is meshed. Each rim (boundary loop) of a droplet lies on one wall and is
its contact line, running counter-clockwise about the wall normal n (which points into the
liquid). With p_k the line's vertices, θ Young's angle and o the droplet's volume origin:

    A_wet = ½ Σ_k n·(p_k × p_{k+1})                      (shoelace: the implied base)
    ∇_k A_wet = ½ n × (p_{k−1} − p_{k+1})                ∂²A_wet/∂p_k∂p_{k+1} = −½[n]×
    E = A_free − Σ_walls cosθ·A_wet                      (times γ)
    V = V_free(o) + Σ_walls dist(o)·A_wet/3              (each base's divergence term)

A droplet on one wall has o on the plane, so its base adds no volume (dist = 0). The line's
vertices keep to their plane by a reduced basis (`basis`, x = x₀ + B·q): each slides along the
line's in-plane normal, every other vertex has its 3 columns (or, near the minimum, one: its
normal). Several walls: each rim on its own wall (a bridge between two plates); a line vertex
on two walls (a drop in a corner) is refused. A_wet is quadratic: its Hessian is exact and
constant per topology.

The drop is measured by tifluid.geometry.contact (wetted area, local-fit contact angle, cap height,
base radius, per wall).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tifluid.core.errors import BadInput
from tifluid.geometry.contact import ON_PLANE  # a rim vertex this close to a wall (over the droplet's size) lies on it
from tifluid.geometry import contact
from tifluid.geometry.vectors import cross_matrix


@dataclass(frozen=True)
class Contact:
    droplet: int
    wall: int
    loop: np.ndarray    # the contact line: scene vertex indices, counter-clockwise about `normal`
    point: np.ndarray   # the wall's point and unit normal (into the liquid)
    normal: np.ndarray
    cos: float          # cos of Young's angle
    dist: float         # the droplet's volume origin's distance from the wall


class Wetting:
    """The contacts of a scene's droplets with its walls, found from the rims of the meshes."""

    def __init__(self, scene, x, origins=None):
        """`origins` (D, 3): the droplets' volume origins, where already chosen (a resumed run's);
        by default each wetting droplet's centroid in `x`, on its wall's plane if it has one wall."""
        top, walls = scene.topology, scene.walls
        x = np.asarray(x, np.float64)
        self.n, self.walls, self.ranges = len(x), walls, top.vertex_ranges
        self.origins = np.zeros((top.n_droplets, 3))
        loops = {}
        for loop in top.boundary_loops:
            loops.setdefault(int(top.droplet[loop[0]]), []).append(loop)
        contacts = []
        for d, rims in sorted(loops.items()):
            v0, v1 = top.vertex_ranges[d]
            size = np.ptp(x[v0:v1], axis=0).max()
            found = [(loop, self._wall_of(x[loop], size, d)) for loop in rims]
            centroid = x[v0:v1].mean(axis=0) if origins is None else np.array(origins[d], np.float64)
            if len(found) == 1 and origins is None:  # on one wall: the origin on its plane, the base adds nothing
                w = walls[found[0][1]]
                centroid -= (centroid - w.point) @ np.asarray(w.normal) * np.asarray(w.normal)
            self.origins[d] = centroid
            for loop, k in found:
                n, p = np.asarray(walls[k].normal, np.float64), np.asarray(walls[k].point, np.float64)
                contacts.append(Contact(d, k, loop, p, n, float(np.cos(np.radians(walls[k].contact_angle))),
                                        float((centroid - p) @ n)))
        self.contacts = tuple(contacts)
        self.line = np.concatenate([c.loop for c in contacts]) if contacts else np.zeros(0, np.int64)
        if len(np.unique(self.line)) != len(self.line):
            raise BadInput("[[walls]]: a contact-line vertex lies on two walls (a drop in a corner); "
                           "expected each line on one wall")
        for c in contacts:
            if self.wetted_area(x, c) <= 0:
                raise BadInput(f"[[walls]] {c.wall}: droplet {c.droplet}'s rim runs clockwise about the "
                               "wall normal; expected outward faces and a normal into the liquid")
        self.face_origins = self.origins[top.face_droplet]
        self._hessians = [self._shoelace_hessian(c) for c in contacts]

    def _wall_of(self, rim, size, d) -> int:
        for k, w in enumerate(self.walls):
            if (np.abs(w.distance(rim)) <= ON_PLANE * size).all():
                return k
        raise BadInput(f"scene: droplet {d}'s mesh is open but its rim lies on no wall; expected a closed "
                       "mesh or a rim on a [[walls]] plane")

    # ------------------------------------------------------------------ energy and volume

    @staticmethod
    def wetted_area(x, c: Contact) -> float:
        return contact.wetted_area(np.asarray(x, np.float64)[c.loop], c.normal)

    def energies_volumes(self, x, n_droplets):
        """Per droplet (D,): −Σ cosθ·A_wet and Σ dist·A_wet/3 over its contacts."""
        e, v = np.zeros(n_droplets), np.zeros(n_droplets)
        for c in self.contacts:
            a = self.wetted_area(x, c)
            e[c.droplet] -= c.cos * a
            v[c.droplet] += c.dist * a / 3
        return e, v

    def gradients(self, x):
        """(N, 3) each: the gradients of the energy and the volume terms above."""
        x = np.asarray(x, np.float64)
        ge, gv = np.zeros((self.n, 3)), np.zeros((self.n, 3))
        for c in self.contacts:
            g = contact.wetted_area_gradient(x[c.loop], c.normal)
            ge[c.loop] -= c.cos * g
            gv[c.loop] += c.dist / 3 * g
        return ge, gv

    def hessian(self, lam) -> sp.csc_matrix:
        """(3N, 3N): the Hessian of Σ_contacts (−cosθ − λ_d·dist/3)·A_wet."""
        H = sp.csc_matrix((3 * self.n, 3 * self.n))
        for c, h in zip(self.contacts, self._hessians):
            H = H + (-c.cos - lam[c.droplet] * c.dist / 3) * h
        return H

    def _shoelace_hessian(self, c: Contact) -> sp.csc_matrix:
        k = c.loop
        block = -0.5 * cross_matrix(c.normal)  # ∂²/∂p_k∂p_{k+1}; its transpose below the diagonal
        rows = (3 * k[:, None, None] + np.arange(3)[None, :, None]).repeat(3, axis=2)
        cols = (3 * np.roll(k, -1)[:, None, None] + np.arange(3)[None, None, :]).repeat(3, axis=1)
        vals = np.broadcast_to(block, (len(k), 3, 3))
        upper = sp.coo_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * self.n,) * 2)
        return (upper + upper.T).tocsc()

    # ------------------------------------------------------------------ the line on its plane

    def line_normals(self, x) -> np.ndarray:
        """(N, 3): at each line vertex the line's in-plane outward normal m = t × n (t along the
        line, from the previous vertex to the next); zero elsewhere."""
        x, out = np.asarray(x, np.float64), np.zeros((self.n, 3))
        for c in self.contacts:
            t = x[np.roll(c.loop, -1)] - x[np.roll(c.loop, 1)]
            t -= np.outer(t @ c.normal, c.normal)
            m = np.cross(t, c.normal)
            out[c.loop] = m / np.linalg.norm(m, axis=1, keepdims=True)
        return out

    def basis(self, x, normals=None) -> sp.csc_matrix:
        """B (3N, M) at x: one column per line vertex, its line normal m (in the wall), and three
        unit columns per other vertex; or, given unit vertex `normals`, one column per vertex of
        a droplet on a wall, its normal (like Surface Evolver's `hessian_normal`). Moving along
        the surface or the line changes the shape only at second order: near a minimum those
        near-flat modes of the discrete energy only bunch the faces at the line into slivers."""
        one = np.zeros(self.n, bool)
        one[self.line] = True
        for c in self.contacts if normals is not None else ():
            v0, v1 = self.ranges[c.droplet]
            one[v0:v1] = True
        normals = np.zeros((self.n, 3)) if normals is None else np.array(normals, np.float64)
        normals[self.line] = self.line_normals(x)[self.line]
        width = np.where(one, 1, 3)
        first = np.concatenate([[0], np.cumsum(width)[:-1]])
        rows = np.concatenate([3 * np.flatnonzero(~one)[:, None] + np.arange(3), 3 * np.flatnonzero(one)[:, None] + np.arange(3)])
        cols = np.concatenate([first[~one][:, None] + np.arange(3), np.repeat(first[one][:, None], 3, axis=1)])
        vals = np.concatenate([np.ones((int((~one).sum()), 3)), normals[one]])
        return sp.csc_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * self.n, int(width.sum())))

    def snap(self, x):
        """x with every line vertex projected exactly onto its wall."""
        for c in self.contacts:
            x = contact.onto_plane(x, c.loop, c.point, c.normal)
        return x

    def tangential(self, v):
        """(N, 3) v with the line vertices' rows projected into their walls."""
        v = np.array(v, np.float64, copy=True)
        for c in self.contacts:
            v = contact.along_plane(v, c.loop, c.normal)
        return v

    def line_residual(self, x, g) -> float:
        """max over line vertices of |g·m| / (half its two line edges): in effect
        |cosθ_discrete − cosθ| for g = ∇(E − λV) over γ; 0 at the discrete minimum."""
        x, m, worst = np.asarray(x, np.float64), self.line_normals(x), 0.0
        for c in self.contacts:
            p = x[c.loop]
            e = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
            force = np.abs(np.einsum("ij,ij->i", g[c.loop], m[c.loop]))
            worst = max(worst, float((force / (0.5 * (e + np.roll(e, 1)))).max()))
        return worst

