"""Barnes–Hut repulsion for the spring model: R_i = sum_{j != i} kg^2 (p_i - p_j) / |p_i - p_j|^2.

The force d/|d|^2 is the gradient of phi(d) = ln|d|, so a cell of m equal points about its centre of
mass c, seen from r = p - c, has the Taylor (multipole) expansion

    F(r) = m grad phi + 1/2 Q_bc d_abc phi - 1/6 O_bcd d_abcd phi + ...,

Q = sum s s (quadrupole) and O = sum s s s (octupole) over the offsets s = p_j - c; the dipole vanishes
at the centre of mass. ln r is not harmonic in 3-D, so the tensors keep their traces (6 and 10
components). With u = 1/r^2 the derivatives of ln r give (see `_far_field`)

    monopole   m u r
    quadrupole -u^2 (2 Q r + tr(Q) r) + 4 u^3 (r.Q.r) r
    octupole   u^2 t - 4 u^3 (O:rr + (t.r) r) + 8 u^4 (O:rrr) r,   t_a = O_acc.

The truncation error is ~ (b/|r|)^4 of the cell's monopole m/|r|, b the largest distance of a cell point
from its centre of mass. A cell is used whole when b < theta |r| (b is exact, measured over the cell's
points: tighter than the side length, and it can never accept a cell holding the target when theta < 1).
theta = 0 opens every cell and reproduces the direct sum up to summation order. The default theta = 0.5
gives an RMS relative error of ~6e-4 (largest per vertex ~1.2e-3) on icospheres of 2562 to 655362
vertices; a monopole-only tree needs far smaller theta on such closed shells.

Tree build (every call): on the host with numpy. Positions go to 63-bit Morton keys (21 bits an axis in
the bounding cube), `np.argsort(kind="stable")` orders them (timsort: 26 ms for 655k shuffled keys, 1 ms
for the almost-sorted keys of consecutive steps), and the octree is built level by level: a cell with more than
`leaf_size` points is split into the runs of equal 3L-bit key prefixes at level L+1. Nodes are kept in
pre-order (sorted by first point, then depth), single-child chains are collapsed, and each node gets a
skip pointer to the first node after its subtree. numpy was chosen over a Taichi radix tree (Karras) for
being short and obviously right; the whole host part costs ~13% of a step at 655k vertices on 2 cores. Everything that touches a vertex
per node or per pair runs in Taichi kernels:
- `_moments`: one thread per node sums its (contiguous, sorted) points: centre of mass, b^2, Q, O, all
  in offsets from the cell, so f32 loses nothing to cancellation.
- `_traverse`: one thread per vertex walks the pre-order array stacklessly (open a cell: go to node+1;
  accept it or finish a leaf: jump to its skip pointer). Leaves are summed directly; accepted leaves of
  a few points too, which is cheaper and exact.
No atomics anywhere: each output is written once, by one thread in a fixed order, so reruns are
bit-identical. The fields are rebuilt by every call, so all the repulsions of one size and dtype share
one set (`runtime.Pool`), and the kernels compile once for them all.
"""

import numpy as np

from tifluid.kernels.runtime import Pool, check_stop, ti

MORTON_BITS = 21          # bits per axis: 3 * 21 = 63-bit keys
DIRECT_MAX = 8            # an accepted cell of at most this many points is summed directly instead
DEFAULT_THETA = 0.5
DEFAULT_LEAF_SIZE = 16


# ----------------------------------------------------------------------------------------- host side

def _spread_bits(x: np.ndarray) -> np.ndarray:
    """Put bit k of each 21-bit integer at bit 3k (the usual magic-number Morton spread)."""
    x = x.astype(np.uint64) & np.uint64(0x1FFFFF)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x


def morton_keys(p: np.ndarray) -> np.ndarray:
    """63-bit Morton keys of points p (n, 3) in their bounding cube."""
    p = np.ascontiguousarray(np.asarray(p, dtype=np.float64).T)  # (3, n): numpy is slow along axis 0 of (n, 3)
    lo = p.min(axis=1, keepdims=True)
    size = float((p.max(axis=1, keepdims=True) - lo).max())
    scale = (1 << MORTON_BITS) / size if size > 0 else 0.0
    q = np.clip(np.floor((p - lo) * scale), 0, (1 << MORTON_BITS) - 1)
    s = _spread_bits(q)
    return s[0] | (s[1] << np.uint64(1)) | (s[2] << np.uint64(2))


def build_octree(keys: np.ndarray, leaf_size: int):
    """Octree over sorted Morton keys. Returns (start, end, skip) int32 arrays of the nodes in pre-order.

    Node k holds sorted points [start[k], end[k]); its subtree is nodes k .. skip[k]-1, so it is a leaf
    exactly when skip[k] == k + 1.
    """
    n = len(keys)
    run_s, run_e = np.array([0]), np.array([n])          # all non-empty cells of the current level
    split = run_e - run_s > leaf_size                    # ... and which of them are split further
    starts, ends, levels = [run_s], [run_e], [np.zeros(1, np.int64)]
    for level in range(1, MORTON_BITS + 1):
        if not split.any():
            break
        prefix = keys >> np.uint64(3 * (MORTON_BITS - level))
        cut = np.flatnonzero(prefix[1:] != prefix[:-1]) + 1
        s, e = np.concatenate(([0], cut)), np.concatenate((cut, [n]))
        # a cell is a node when its parent (the cell of the level above holding it) was split
        is_node = split[np.searchsorted(run_s, s, side="right") - 1]
        run_s, run_e, split = s, e, is_node & (e - s > leaf_size)
        starts.append(s[is_node]), ends.append(e[is_node]), levels.append(np.full(is_node.sum(), level))
    start, end, level = np.concatenate(starts), np.concatenate(ends), np.concatenate(levels)
    order = np.lexsort((level, start))                   # pre-order: by first point, parents first
    start, end = start[order], end[order]
    # a cell with one child holds the same points as it: keep only the deepest of each chain
    keep = np.ones(len(start), bool)
    keep[:-1] = (start[1:] != start[:-1]) | (end[1:] != end[:-1])
    start, end = start[keep], end[keep]
    skip = np.searchsorted(start, end, side="left")      # first node starting past the subtree
    return start.astype(np.int32), end.astype(np.int32), skip.astype(np.int32)


# ------------------------------------------------------------------------------------------- kernels

@ti.func
def _sym2(s):
    """The 6 components xx yy zz xy xz yz of s s."""
    return ti.Vector([s.x * s.x, s.y * s.y, s.z * s.z, s.x * s.y, s.x * s.z, s.y * s.z])


@ti.func
def _sym3(s):
    """The 10 components xxx yyy zzz xxy xxz xyy yyz xzz yzz xyz of s s s."""
    return ti.Vector([s.x * s.x * s.x, s.y * s.y * s.y, s.z * s.z * s.z,
                      s.x * s.x * s.y, s.x * s.x * s.z, s.x * s.y * s.y,
                      s.y * s.y * s.z, s.x * s.z * s.z, s.y * s.z * s.z, s.x * s.y * s.z])


@ti.kernel
def _moments(spos: ti.template(), start: ti.template(), end: ti.template(), com: ti.template(),
             bmax2: ti.template(), quad: ti.template(), octu: ti.template(), n_nodes: ti.i32):
    for k in range(n_nodes):
        a, b = start[k], end[k]
        # centre of mass as an offset from the first point: small numbers, no cancellation in f32
        p0 = spos[a]
        c = ti.Vector.zero(spos.dtype, 3)
        for j in range(a, b):
            c += spos[j] - p0
        c = p0 + c / (b - a)
        r2max = ti.cast(0, spos.dtype)
        q = ti.Vector.zero(spos.dtype, 6)
        o = ti.Vector.zero(spos.dtype, 10)
        for j in range(a, b):
            s = spos[j] - c
            r2max = ti.max(r2max, s.dot(s))
            q += _sym2(s)
            o += _sym3(s)
        com[k], bmax2[k], quad[k], octu[k] = c, r2max, q, o


@ti.func
def _far_field(r, m, q, o):
    """Multipole force of a cell at offset r = p - com: monopole + quadrupole + octupole of ln|r|."""
    u = 1.0 / r.dot(r)
    x, y, z = r.x, r.y, r.z
    # quadrupole: Q r, tr Q, r.Q.r
    qr = ti.Vector([q[0] * x + q[3] * y + q[4] * z,
                    q[3] * x + q[1] * y + q[5] * z,
                    q[4] * x + q[5] * y + q[2] * z])
    f_quad = -u * u * (2.0 * qr + (q[0] + q[1] + q[2]) * r) + 4.0 * u * u * u * qr.dot(r) * r
    # octupole: t_a = O_acc, w = O:rr, O:rrr = w.r  (o = xxx yyy zzz xxy xxz xyy yyz xzz yzz xyz)
    t = ti.Vector([o[0] + o[5] + o[7], o[3] + o[1] + o[8], o[4] + o[6] + o[2]])
    w = ti.Vector([o[0] * x * x + o[5] * y * y + o[7] * z * z + 2.0 * (o[3] * x * y + o[4] * x * z + o[9] * y * z),
                   o[3] * x * x + o[1] * y * y + o[8] * z * z + 2.0 * (o[5] * x * y + o[9] * x * z + o[6] * y * z),
                   o[4] * x * x + o[6] * y * y + o[2] * z * z + 2.0 * (o[9] * x * y + o[7] * x * z + o[8] * y * z)])
    f_oct = u * u * t - 4.0 * u * u * u * (w + t.dot(r) * r) + 8.0 * u * u * u * u * w.dot(r) * r
    return m * u * r + f_quad + f_oct


@ti.func
def _near_field(spos: ti.template(), p, a, b):
    """Direct sum over sorted points [a, b); a coincident point (the target itself) adds 0."""
    f = ti.Vector.zero(spos.dtype, 3)
    for j in range(a, b):
        d = p - spos[j]
        r2 = d.dot(d)
        f += d * ti.select(r2 > 0, 1.0 / r2, 0.0)
    return f


@ti.kernel
def _traverse(spos: ti.template(), perm: ti.template(), start: ti.template(), end: ti.template(),
              skip: ti.template(), com: ti.template(), bmax2: ti.template(), quad: ti.template(),
              octu: ti.template(), out: ti.template(),
              k0: ti.i32, k1: ti.i32, n_nodes: ti.i32, theta2: ti.f64, kg2: ti.f64):
    t2 = ti.cast(theta2, spos.dtype)
    for k in range(k0, k1):  # sorted order: neighbouring threads walk similar paths
        p = spos[k]
        f = ti.Vector.zero(spos.dtype, 3)
        node = 0
        while node < n_nodes:
            r = p - com[node]
            count = end[node] - start[node]
            leaf = skip[node] == node + 1            # pre-order: a leaf's subtree is itself
            far = r.dot(r) * t2 > bmax2[node]        # the cell's radius b subtends < theta
            if far and not (leaf and count <= DIRECT_MAX):
                f += _far_field(r, ti.cast(count, spos.dtype), quad[node], octu[node])
                node = skip[node]
            elif leaf:
                f += _near_field(spos, p, start[node], end[node])
                node = skip[node]
            else:
                node += 1                            # open the cell: its first child is next
        out[perm[k]] = ti.cast(kg2, spos.dtype) * f


# ------------------------------------------------------------------------------------------ the class

TARGETS_PER_CALL = 1 << 19  # about a second of traversal at most on 2 cores


class _Tree:
    """The fields of the repulsions of n points, each call's scratch: the points in Morton order (one
    SNodeTree) and the octree's nodes, room for `capacity` of them (another)."""

    def __init__(self, n: int, dtype, capacity: int):
        fb = ti.FieldsBuilder()
        self.spos = ti.Vector.field(3, dtype)   # positions in Morton order
        self.perm = ti.field(ti.i32)            # sorted index -> vertex index
        fb.dense(ti.i, n).place(self.spos)
        fb.dense(ti.i, n).place(self.perm)
        self._points_tree = fb.finalize()
        fb = ti.FieldsBuilder()
        self.start, self.end, self.skip = ti.field(ti.i32), ti.field(ti.i32), ti.field(ti.i32)
        self.com, self.bmax2 = ti.Vector.field(3, dtype), ti.field(dtype)
        self.quad, self.octu = ti.Vector.field(6, dtype), ti.Vector.field(10, dtype)
        for f in (self.start, self.end, self.skip, self.com, self.bmax2, self.quad, self.octu):
            fb.dense(ti.i, capacity).place(f)
        self._nodes_tree = fb.finalize()
        self.capacity = capacity

    def destroy(self) -> None:
        self._points_tree.destroy()
        self._nodes_tree.destroy()


_TREES = Pool(_Tree)  # (n, dtype), room (nodes,) -> the fields those repulsions share


class BarnesHutRepulsion:
    """R_i = kg2 sum_j (p_i - p_j)/|p_i - p_j|^2 for n points in O(n log n); see the module docstring.

    theta: opening angle (cell radius about its centre of mass / distance), 0 <= theta < 1; 0 is exact.
    leaf_size: a cell of at most this many points is not split.
    """

    def __init__(self, n: int, dtype=ti.f32, theta: float = DEFAULT_THETA, leaf_size: int = DEFAULT_LEAF_SIZE):
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        if not 0.0 <= theta < 1.0:
            raise ValueError(f"theta must be in [0, 1), got {theta}")
        self.n, self.dtype, self.theta, self.leaf_size = int(n), dtype, float(theta), int(leaf_size)
        self.n_nodes = 0
        self.room = max(64, self.n // 4)  # nodes: a shell with leaves of 16 needs ~n/6; a bigger tree gets 1.5x
        self._order = np.arange(self.n)
        with _TREES.lock:
            _TREES.share((self.n, self.dtype), (self.room,))

    def build(self, pos) -> _Tree:
        """Sort the points and build the octree with its moments; returns the fields holding them
        (compute() does this every call)."""
        p = pos.to_numpy().reshape(self.n, 3)
        keys = morton_keys(p)
        # sort starting from the last call's order: points move little between steps, so the keys come
        # almost sorted, which timsort does in ~1 ms (equal keys stay in their previous order)
        order = self._order[np.argsort(keys[self._order], kind="stable")]
        self._order = order
        start, end, skip = build_octree(keys[order], self.leaf_size)
        self.n_nodes = len(start)
        if self.n_nodes > self.room:
            self.room = self.n_nodes * 3 // 2
        with _TREES.lock:
            t = _TREES.share((self.n, self.dtype), (self.room,))
            t.spos.from_numpy(p[order])
            t.perm.from_numpy(order.astype(np.int32))
            for field, a in ((t.start, start), (t.end, end), (t.skip, skip)):
                field.from_numpy(np.pad(a, (0, t.capacity - self.n_nodes)))
            _moments(t.spos, t.start, t.end, t.com, t.bmax2, t.quad, t.octu, self.n_nodes)
        return t

    def compute(self, pos, out, kg2: float) -> None:
        """out[i] = R_i for positions pos (both ti.Vector.field(3, dtype, shape=(n,)))."""
        if pos.shape != (self.n,) or out.shape != (self.n,):
            raise ValueError(f"pos and out must have shape ({self.n},), got {pos.shape} and {out.shape}")
        with _TREES.lock:  # the fields are the other repulsions' too: build and walk them in one go
            t = self.build(pos)
            for k0 in range(0, self.n, TARGETS_PER_CALL):  # chunks: a pending signal waits no longer
                check_stop()
                _traverse(t.spos, t.perm, t.start, t.end, t.skip, t.com, t.bmax2, t.quad, t.octu, out,
                          k0, min(self.n, k0 + TARGETS_PER_CALL), self.n_nodes, self.theta ** 2, kg2)

    def close(self) -> None:
        """Nothing to free: the fields stay for the other and the next repulsions of this size."""
