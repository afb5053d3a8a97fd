"""The triangle scene a ray tracer walks: a bounding volume hierarchy built in numpy once per
topology (`build_bvh`, top down by the surface area heuristic, flattened depth first), its fields
(`GlassFields`), the per-frame upload and bottom-up refit, and the closest ray-triangle hit (`closest`).
tifluid.render.glass shades with it."""
# No `from __future__ import annotations`: Taichi reads kernel annotations as live objects.

import math

import numpy as np

from tifluid.kernels.runtime import ti
from tifluid.render.camera import LUT_SIZE, gamma_lut, unit
from tifluid.render.walls import N_WALL_UNIFORMS

LEAF = 4              # most triangles in a BVH leaf
BALANCED_FROM = 32    # BVH levels split by the surface area heuristic; median splits below
STACK = 64            # BVH traversal stack: more than the depth of any tree `build_bvh` makes
INF = 1e30            # no hit (yet)
MISS = 3e30           # a ray that misses a box: beyond any hit, even none
ROBUST = 1.0 + 4 * 2.0**-24   # a slab test's far distance times this never loses a box the ray grazes
EDGE_EPS = 1e-5       # triangles grow by this (barycentric) hair, so rounding leaves no crack between two
BOX_PAD = 1e-4        # leaf boxes grow by this fraction of their size
CONVEX_TOL = 1e-4     # a dent shallower than this fraction of an edge still counts as convex

# Per-frame constants in one small f32 field, like the rasteriser's uniforms.
U_EYE, U_RIGHT, U_UP, U_FWD, U_PLANE, U_PX, U_PY, U_TINT, U_MEAN, U_IOR, U_OFFSET, U_IMG, U_WALLS = (
    0, 3, 6, 9, 12, 15, 18, 21, 24, 27, 28, 29, 31)
N_UNIFORMS = U_WALLS + N_WALL_UNIFORMS     # the walls' block (tifluid.render.walls) last

Hit = ti.types.struct(t=ti.f32, u=ti.f32, v=ti.f32, k=ti.i32)     # k: the triangle in leaf order


# --------------------------------------------------------------------------------------------
# BVH build (numpy, once per topology)
# --------------------------------------------------------------------------------------------

def build_bvh(vertices, faces, leaf=LEAF) -> dict:
    """Top down: sort a node's triangles along the longest axis of their box centres and cut where the
    surface area heuristic (each side's count times its box area) is least; deep down (a lopsided
    mesh) cut at the median instead, which bounds the depth. Flattened depth first.

    Returns `order` (the faces in leaf order) and per node `right` (-1 for a leaf), `first`
    and `count` (0 for an inner node). A child's index is always above its parent's.
    """
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)].reshape(-1, 3, 3)
    tri_lo, tri_hi = tri.min(axis=1), tri.max(axis=1)
    centre = (tri_lo + tri_hi) / 2
    order = np.arange(len(tri), dtype=np.int32)
    right, first, count = [], [], []

    def area(lo, hi):     # half the surface area of boxes (lo, hi)
        e = hi - lo
        return e[:, 0] * e[:, 1] + e[:, 1] * e[:, 2] + e[:, 2] * e[:, 0]

    def cost_cut(idx):    # 1 + the cut index the heuristic likes best
        left = area(np.minimum.accumulate(tri_lo[idx]), np.maximum.accumulate(tri_hi[idx]))[:-1]
        rest = area(np.minimum.accumulate(tri_lo[idx][::-1]), np.maximum.accumulate(tri_hi[idx][::-1]))[::-1][1:]
        i = np.arange(1, len(idx))
        return 1 + int(np.argmin(i * left + (len(idx) - i) * rest))

    def split(lo, hi, depth):
        node = len(right)
        right.append(-1)
        first.append(lo)
        count.append(hi - lo)
        if hi - lo <= leaf:
            return node, depth
        c = centre[order[lo:hi]]
        axis = int(np.argmax(c.max(axis=0) - c.min(axis=0)))
        order[lo:hi] = idx = order[lo:hi][np.argsort(c[:, axis], kind="stable")]
        mid = lo + (cost_cut(idx) if depth < BALANCED_FROM else (hi - lo) // 2)
        count[node] = 0
        _, d_left = split(lo, mid, depth + 1)          # the left child is node + 1
        right[node], d_right = split(mid, hi, depth + 1)
        return node, max(d_left, d_right)

    depth = split(0, len(tri), 1)[1] if len(tri) else 0
    return {"order": order, "right": np.array(right, np.int32), "first": np.array(first, np.int32),
            "count": np.array(count, np.int32), "depth": depth}


def opposite_vertices(faces):
    """For face f and its edge m (corner m to corner m + 1): the far vertex of the face across that edge.
    None unless every edge is met once each way (a closed, consistently wound surface)."""
    faces = np.asarray(faces, np.int64)
    if len(faces) == 0:
        return None
    a, b, c = faces, np.roll(faces, -1, axis=1), np.roll(faces, -2, axis=1)   # edge a->b, c opposite
    n = int(faces.max()) + 1
    edge, reverse = (a * n + b).ravel(), (b * n + a).ravel()
    order = np.argsort(edge, kind="stable")
    edges = edge[order]
    if np.any(edges[1:] == edges[:-1]):
        return None
    at = np.minimum(np.searchsorted(edges, reverse), len(edges) - 1)
    if not np.all(edges[at] == reverse):
        return None
    return c.ravel()[order[at]].reshape(-1, 3).astype(np.int32)


@ti.data_oriented
class GlassFields:
    """The fields the Glasses of one image size share, in one SNodeTree: mesh, BVH, uniforms (each
    Glass's results of its last frame are its own: tifluid.render.glass)."""

    def __init__(self, width, height, ssaa, max_vertices, max_triangles):
        self.width, self.height, self.ssaa = width, height, ssaa
        self.max_vertices, self.max_triangles = max_vertices, max_triangles
        fb = ti.FieldsBuilder()
        self.pos, self.normal = ti.Vector.field(3, ti.f32), ti.Vector.field(3, ti.f32)
        fb.dense(ti.i, max_vertices).place(self.pos, self.normal)
        self.tri = ti.Vector.field(3, ti.i32)          # faces as given (normals, volume)
        self.leaf_tri = ti.Vector.field(3, ti.i32)     # faces in leaf order ...
        self.face_id = ti.field(ti.i32)                # ... and their index in the faces given
        self.opp = ti.Vector.field(3, ti.i32)          # far vertex across each edge (opposite_vertices)
        self.v0, self.e1, self.e2 = (ti.Vector.field(3, ti.f32) for _ in range(3))
        fb.dense(ti.i, max_triangles).place(self.tri, self.leaf_tri, self.face_id, self.opp, self.v0, self.e1,
                                            self.e2)
        self.lo, self.hi = ti.Vector.field(3, ti.f32), ti.Vector.field(3, ti.f32)
        self.right, self.first, self.count = ti.field(ti.i32), ti.field(ti.i32), ti.field(ti.i32)
        fb.dense(ti.i, 2 * max_triangles).place(self.lo, self.hi, self.right, self.first, self.count)
        self.n_faces, self.n_nodes = ti.field(ti.i32), ti.field(ti.i32)
        self.volume, self.orient = ti.field(ti.f32), ti.field(ti.f32)
        self.closed, self.convex = ti.field(ti.i32), ti.field(ti.i32)
        self.sigma = ti.Vector.field(3, ti.f32)        # absorption per unit length
        fb.place(self.n_faces, self.n_nodes, self.volume, self.orient, self.closed, self.convex, self.sigma)
        self.u = ti.field(ti.f32)
        fb.dense(ti.i, N_UNIFORMS).place(self.u)
        self.lut = ti.field(ti.i32)
        fb.dense(ti.i, LUT_SIZE).place(self.lut)
        self.tree = fb.finalize()
        self.lut.from_numpy(gamma_lut())

    def destroy(self):
        self.tree.destroy()


# --------------------------------------------------------------------------------------------
# Per frame: upload and refit
# --------------------------------------------------------------------------------------------

@ti.kernel
def set_topology(s: ti.template(), faces: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 order: ti.types.ndarray(dtype=ti.i32, ndim=1), right: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 first: ti.types.ndarray(dtype=ti.i32, ndim=1), count: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 opp: ti.types.ndarray(dtype=ti.i32, ndim=1), closed: ti.i32):
    s.n_faces[None] = order.shape[0]
    s.n_nodes[None] = right.shape[0]
    s.closed[None] = closed
    for f in range(order.shape[0]):
        s.tri[f] = ti.math.ivec3(faces[3 * f], faces[3 * f + 1], faces[3 * f + 2])
        if closed:
            s.opp[f] = ti.math.ivec3(opp[3 * f], opp[3 * f + 1], opp[3 * f + 2])
        g = order[f]
        s.leaf_tri[f] = ti.math.ivec3(faces[3 * g], faces[3 * g + 1], faces[3 * g + 2])
        s.face_id[f] = g
    for n in range(right.shape[0]):
        s.right[n], s.first[n], s.count[n] = right[n], first[n], count[n]


@ti.kernel
def upload(s: ti.template(), verts: ti.types.ndarray(dtype=ti.f32, ndim=1),
           uniforms: ti.types.ndarray(dtype=ti.f32, ndim=1)):
    """Vertices, smooth normals (area weighted), the volume and from it the absorption coefficient."""
    for k in range(N_UNIFORMS):
        s.u[k] = uniforms[k]
    n_verts = verts.shape[0] // 3
    for v in range(n_verts):
        s.pos[v] = ti.math.vec3(verts[3 * v], verts[3 * v + 1], verts[3 * v + 2])
        s.normal[v] = ti.math.vec3(0.0)
    s.volume[None] = 0.0
    # Serial: the float sums run in one fixed order, so the same mesh gives the same bytes.
    ti.loop_config(serialize=True)
    for f in range(s.n_faces[None]):
        a, b, c = s.pos[s.tri[f][0]], s.pos[s.tri[f][1]], s.pos[s.tri[f][2]]
        n = (b - a).cross(c - a)          # twice the area along the normal: area weights for free
        for m in ti.static(range(3)):
            s.normal[s.tri[f][m]] += n
        s.volume[None] += a.dot(b.cross(c)) / 6.0     # signed tetrahedra from the origin
    # Outward normals even for a mesh wound inside out (negative volume).
    orient = 1.0 if s.volume[None] >= 0 else -1.0
    s.orient[None] = orient
    # Beer-Lambert: tint is what is left after one radius (of the sphere of the drop's volume).
    radius = ti.max(ti.pow(3.0 * ti.abs(s.volume[None]) / (4.0 * math.pi), 1.0 / 3.0), 1e-30)
    tint = ti.math.vec3(s.u[U_TINT], s.u[U_TINT + 1], s.u[U_TINT + 2])
    s.sigma[None] = -ti.log(ti.max(tint, 1e-6)) / radius
    for v in range(n_verts):
        s.normal[v] = unit(s.normal[v]) * orient


@ti.kernel
def refit(s: ti.template(), shortcut: ti.i32):
    """Is the drop convex; the triangles in leaf order (as Moller-Trumbore wants them); every box bottom-up."""
    # Convex when each face has its neighbours' far vertices on or below its plane. Then a ray that
    # leaves the drop cannot meet it again, and the tracer need not look.
    s.convex[None] = s.closed[None] * shortcut
    for f in range(s.n_faces[None]):
        if s.closed[None]:
            a = s.pos[s.tri[f][0]]
            n = unit((s.pos[s.tri[f][1]] - a).cross(s.pos[s.tri[f][2]] - a)) * s.orient[None]
            size = (s.pos[s.tri[f][1]] - a).norm()
            for m in ti.static(range(3)):
                if (s.pos[s.opp[f][m]] - a).dot(n) > CONVEX_TOL * size:
                    ti.atomic_min(s.convex[None], 0)
    for k in range(s.n_faces[None]):
        i, j, l = s.leaf_tri[k]
        s.v0[k] = s.pos[i]
        s.e1[k] = s.pos[j] - s.pos[i]
        s.e2[k] = s.pos[l] - s.pos[i]
    # Children sit after their parent, so one serial pass from the last node to the root meets
    # both children of a node before the node itself.
    ti.loop_config(serialize=True)
    for r in range(s.n_nodes[None]):
        node = s.n_nodes[None] - 1 - r
        lo, hi = ti.math.vec3(INF), ti.math.vec3(-INF)
        if s.count[node] > 0:
            for k in range(s.first[node], s.first[node] + s.count[node]):
                for m in ti.static(range(3)):
                    p = s.pos[s.leaf_tri[k][m]]
                    lo, hi = ti.min(lo, p), ti.max(hi, p)
            # Pad a little, so that neither the triangles' EDGE_EPS nor float rounding in the slab
            # test (about 1e-7 of the coordinates) ever puts a hit outside its box.
            pad = BOX_PAD * (hi - lo).max() + 1e-6 * ti.max(ti.abs(lo), ti.abs(hi)).max()
            lo, hi = lo - pad, hi + pad
        else:
            a, b = node + 1, s.right[node]
            lo, hi = ti.min(s.lo[a], s.lo[b]), ti.max(s.hi[a], s.hi[b])
        s.lo[node], s.hi[node] = lo, hi


# --------------------------------------------------------------------------------------------
# Intersection
# --------------------------------------------------------------------------------------------

@ti.func
def enter(s: ti.template(), node, o, inv_d):
    """Where the ray o + t d enters the node's box (t >= 0, slab test); MISS if it does not."""
    t0 = (s.lo[node] - o) * inv_d
    t1 = (s.hi[node] - o) * inv_d
    near = ti.max(ti.min(t0, t1).max(), 0.0)
    far = ti.max(t0, t1).min() * ROBUST
    return near if near <= far else MISS


@ti.func
def intersect(s: ti.template(), k, o, d):
    """Moller-Trumbore: t, u, v with o + t d = v0 + u e1 + v e2 (t = INF on a miss). Either side counts:
    rays inside the drop hit it from within. It is not watertight: a ray within rounding of a shared
    edge can miss both triangles, so each one reaches EDGE_EPS past its edges."""
    t, u, v = INF, 0.0, 0.0
    p = d.cross(s.e2[k])
    det = s.e1[k].dot(p)
    if det != 0:
        inv = 1.0 / det
        a = o - s.v0[k]
        u = a.dot(p) * inv
        q = a.cross(s.e1[k])
        v = d.dot(q) * inv
        if u >= -EDGE_EPS and v >= -EDGE_EPS and u + v <= 1.0 + EDGE_EPS:
            t_hit = s.e2[k].dot(q) * inv
            if t_hit > 0:
                t = t_hit
    return Hit(t=t, u=u, v=v, k=-1)


@ti.func
def closest(s: ti.template(), o, d):
    """The nearest hit along o + t d, ties to the lowest face id (so any tree over the same triangles
    finds the same hit). Depth first through the BVH, the nearer child first, the other one on a stack."""
    best = Hit(t=INF, u=0.0, v=0.0, k=-1)
    inv_d = 1.0 / ti.select(ti.abs(d) > 1e-20, d, 1e-20)
    todo = ti.Vector([0] * STACK, ti.i32)
    todo_t = ti.Vector([0.0] * STACK, ti.f32)      # entry distance, to skip nodes a later hit beat
    n = 0
    node = -1
    if s.n_nodes[None] > 0 and enter(s, 0, o, inv_d) <= best.t:
        node = 0
    while node >= 0:
        if s.count[node] > 0:
            for k in range(s.first[node], s.first[node] + s.count[node]):
                h = intersect(s, k, o, d)
                if h.t < best.t:
                    best = Hit(t=h.t, u=h.u, v=h.v, k=k)
                elif h.t == best.t and h.t < INF:  # noqa: SIM102 (Taichi's `and` would read face_id[-1])
                    if s.face_id[k] < s.face_id[best.k]:
                        best = Hit(t=h.t, u=h.u, v=h.v, k=k)
            node = -1
        else:
            a, b = node + 1, s.right[node]
            ta, tb = enter(s, a, o, inv_d), enter(s, b, o, inv_d)
            # <= keeps a box entered exactly at the best hit: it may hold a tie with a lower face id.
            if ta <= best.t and tb <= best.t:
                node = a if ta <= tb else b
                todo[n] = b if ta <= tb else a
                todo_t[n] = ti.max(ta, tb)
                n += 1
            elif ta <= best.t:
                node = a
            elif tb <= best.t:
                node = b
            else:
                node = -1
        while node < 0 and n > 0:
            n -= 1
            if todo_t[n] <= best.t:
                node = todo[n]
    return best
