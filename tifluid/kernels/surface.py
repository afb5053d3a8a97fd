"""The discrete surface's area, enclosed volume and their gradients, as Taichi kernels.

Taichi kernels (compiled once per dtype, they take numpy arrays as ndarrays) compute per-face
values and per-vertex gradients as GATHERS over `Topology.vertex_faces` (sorted by face), so
no float atomics touch a sum and every result is bit-reproducible. Per-droplet totals are
per-face values summed by numpy in a fixed order (`np.add.reduceat`).

For face (i, j, k), wound outward, with unit normal n̂ and o its droplet's volume origin:

    A_f = ½|(x_j − x_i) × (x_k − x_i)|        ∇_i A_f = ½ n̂ × (x_k − x_j)
    V_f = (x_i − o)·((x_j − o) × (x_k − o))/6   ∇_i V_f = (x_j − o) × (x_k − o)/6

The origin changes nothing on a closed droplet; on an open one (a drop on a wall) it lies on
the wall, so the implied flat base adds no volume.

The same per-face formulas in numpy are `tifluid.geometry.faces` (areas) and
`tifluid.geometry.meshes.signed_volume`; the kernels exist for speed (every step of the tension
and liquid models, in float32 too). The numpy/scipy operators built on them (cotangent Laplacian,
lumped mass, curvature κ from these gradients, the Hessian of A − λV) are
`tifluid.geometry.operators`.
"""

import weakref

import numpy as np

from tifluid.kernels import runtime
from tifluid.kernels.runtime import ti

nd = ti.types.ndarray()


def _started():
    if runtime.current_arch() is None:
        runtime.init()


@ti.func
def _row(x: ti.template(), i):
    return ti.Vector([x[i, 0], x[i, 1], x[i, 2]])


@ti.kernel
def _face_terms(x: nd, faces: nd, face_droplet: nd, origins: nd, area: nd, volume: nd):
    """A_f and V_f of every face: geometry.faces.face_areas and the terms of meshes.signed_volume,
    as a kernel for speed (it runs every step, in x's dtype)."""
    for f in range(faces.shape[0]):
        o = _row(origins, face_droplet[f])
        a, b, c = _row(x, faces[f, 0]) - o, _row(x, faces[f, 1]) - o, _row(x, faces[f, 2]) - o
        area[f] = 0.5 * (b - a).cross(c - a).norm()
        volume[f] = a.dot(b.cross(c)) / 6


@ti.kernel
def _vertex_gradients(x: nd, faces: nd, offsets: nd, vertex_faces: nd, corner: nd,
                      face_droplet: nd, origins: nd, grad_area: nd, grad_volume: nd):
    """∇A and ∇V at every vertex, gathered over its faces in face order (bit-reproducible)."""
    for i in range(x.shape[0]):
        ga = _row(x, i) * 0  # zero vectors of x's own dtype
        gv = ga
        for k in range(offsets[i], offsets[i + 1]):
            f, c = vertex_faces[k], corner[k]
            o = _row(origins, face_droplet[f])
            xi = _row(x, i) - o
            xj = _row(x, faces[f, (c + 1) % 3]) - o
            xk = _row(x, faces[f, (c + 2) % 3]) - o
            n = (xj - xi).cross(xk - xi)
            ga += 0.5 * n.normalized().cross(xk - xj)
            gv += xj.cross(xk) / 6
        for d in ti.static(range(3)):
            grad_area[i, d] = ga[d]
            grad_volume[i, d] = gv[d]


_cache = weakref.WeakKeyDictionary()


def _arrays(topology):
    """Contiguous int32 arrays a kernel reads, made once per Topology."""
    if topology not in _cache:
        offsets, vf, corner = topology.vertex_faces
        c = lambda a: np.ascontiguousarray(a, np.int32)
        _cache[topology] = dict(faces=c(topology.faces), offsets=c(offsets), vertex_faces=c(vf),
                                corner=c(corner), face_droplet=c(topology.face_droplet),
                                face_starts=np.array([a for a, _ in topology.face_ranges], np.intp))
    return _cache[topology]


def _origins(topology, origins, dtype):
    if origins is None:
        return np.zeros((topology.n_droplets, 3), dtype)
    return np.ascontiguousarray(np.broadcast_to(origins, (topology.n_droplets, 3)), dtype)


def face_areas_volumes(x, topology, origins=None):
    """Per-face area (F,) and signed volume (F,) in x's dtype (float32 or float64)."""
    _started()
    x = np.ascontiguousarray(x)
    t = _arrays(topology)
    area, volume = (np.empty(len(t["faces"]), x.dtype) for _ in range(2))
    _face_terms(x, t["faces"], t["face_droplet"], _origins(topology, origins, x.dtype), area, volume)
    return area, volume


def areas_volumes(x, topology, origins=None):
    """Per-droplet area (D,) and enclosed volume (D,) as float64, reduced in a fixed order."""
    area, volume = face_areas_volumes(x, topology, origins)
    starts = _arrays(topology)["face_starts"]
    return (np.add.reduceat(area.astype(np.float64), starts),
            np.add.reduceat(volume.astype(np.float64), starts))


def gradients(x, topology, origins=None):
    """(∇A, ∇V): (N, 3) each, in x's dtype; vertex i's rows are its own droplet's gradients."""
    _started()
    x = np.ascontiguousarray(x)
    t = _arrays(topology)
    ga, gv = np.empty_like(x), np.empty_like(x)
    _vertex_gradients(x, t["faces"], t["offsets"], t["vertex_faces"], t["corner"], t["face_droplet"],
                      _origins(topology, origins, x.dtype), ga, gv)
    return ga, gv
