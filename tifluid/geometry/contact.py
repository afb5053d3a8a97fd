"""A drop on a wall, measured: contact angle, cap height, base radius, wetted area.

The contact angle θ is measured inside the liquid, between the wetted wall and the free
surface. At each contact-line vertex p, with n the wall normal (into the liquid), t the line's
tangent and m = t × n the in-plane outward normal of the line, the free surface leaves p along

    d(θ) = −cosθ·m + sinθ·n.

`contact_angles` fits the surface around p (its two rings of neighbours) as a quadratic graph
r = c₁s + c₂w + c₃s² + c₄sw + c₅w² over (s, w) = (along d(θ₀), along t), r along ∂d/∂θ, and
takes θ = θ₀ + atan c₁; twice, from θ₀ = 90°. The first row of faces alone reads 0.5–3° low
(the discrete equilibrium sets the secant slope half a row in), so it is not used.

The exact cap of angle θ and volume V (zero gravity) has radius R from
V = πR³(2 − 3cosθ + cos³θ)/3 (meshes.cap_radius), base radius R·sinθ, height R(1 − cosθ), and
energy (over γ) A_free − cosθ·A_wet = 2πR²(1 − cosθ) − cosθ·πR²sin²θ.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tifluid.core.topology import boundary_loops, edges
from tifluid.geometry.operators import vertex_adjacency
from tifluid.geometry.meshes import cap_radius, equal_volume_area

ON_PLANE = 1e-6  # a vertex this close to a wall's plane (over the droplet's size) lies on it


def cap_energy(theta_deg: float, volume: float) -> float:
    """(A_free − cosθ·A_wet) of the exact spherical cap."""
    R, c = cap_radius(theta_deg, volume), np.cos(np.radians(theta_deg))
    return float(2 * np.pi * R**2 * (1 - c) - c * np.pi * R**2 * (1 - c**2))


def _two_rings(faces, n):
    """(N, N) boolean sparse: i's neighbours and theirs (i itself included)."""
    A = ((vertex_adjacency(n, edges(faces)) + sp.eye(n)) > 0).astype(np.float64)
    return (A @ A).tocsr()


def contact_angles(x, faces, loop, normal, rings=None) -> np.ndarray:
    """The contact angle in degrees at each vertex of `loop` (a rim of the open mesh, counter-
    clockwise about the unit wall `normal`), by the local quadratic fit described above."""
    x = np.asarray(x, np.float64)
    n = np.asarray(normal, np.float64)
    rings = _two_rings(faces, len(x)) if rings is None else rings
    out = np.empty(len(loop))
    for k, i in enumerate(loop):
        t = x[loop[(k + 1) % len(loop)]] - x[loop[k - 1]]
        t -= (t @ n) * n
        t /= np.linalg.norm(t)
        m = np.cross(t, n)
        near = rings.indices[rings.indptr[i]:rings.indptr[i + 1]]
        delta = x[near[near != i]] - x[i]
        theta = np.pi / 2
        for _ in range(2):
            d = -np.cos(theta) * m + np.sin(theta) * n
            e = np.sin(theta) * m + np.cos(theta) * n
            s, w, r = delta @ d, delta @ t, delta @ e
            c = np.linalg.lstsq(np.stack([s, w, s * s, s * w, w * w], axis=1), r, rcond=None)[0]
            theta += np.arctan(c[0])
        out[k] = np.degrees(theta)
    return out


def wetted_area(p, normal) -> float:
    """The area a contact line's vertices `p` (counter-clockwise about the unit wall `normal`)
    enclose on the wall: the shoelace ½ Σ_k n·(p_k × p_{k+1}), about their mean (for roundoff)."""
    p = np.asarray(p, np.float64)
    p = p - p.mean(axis=0)
    return float(0.5 * (np.cross(p, np.roll(p, -1, axis=0)) @ np.asarray(normal, np.float64)).sum())


def wetted_area_gradient(p, normal) -> np.ndarray:
    """(L, 3) the gradient of `wetted_area` at each line vertex: ½ n × (p_{k−1} − p_{k+1})."""
    p = np.asarray(p, np.float64)
    return 0.5 * np.cross(np.asarray(normal, np.float64), np.roll(p, 1, axis=0) - np.roll(p, -1, axis=0))


def onto_plane(x, rows, point, normal) -> np.ndarray:
    """A copy of x with its `rows` projected exactly onto the plane through `point` (unit `normal`)."""
    x = np.array(x, copy=True)
    x[rows] -= np.outer((x[rows] - point) @ normal, normal).astype(x.dtype)
    return x


def along_plane(v, rows, normal) -> np.ndarray:
    """A float64 copy of v with its `rows` projected into the plane of unit `normal`."""
    v = np.array(v, np.float64, copy=True)
    v[rows] -= np.outer(v[rows] @ normal, normal)
    return v


def wall_distances(x, points, normals) -> np.ndarray:
    """(N, K) each vertex's signed distance from each wall's plane (`points` and unit `normals`
    into the liquid, (K, 3) each): negative behind the wall."""
    x, points, normals = (np.asarray(a, np.float64).reshape(-1, 3) for a in (x, points, normals))
    return np.einsum("nkd,kd->nk", x[:, None, :] - points[None], normals)


def walls_holding(rim_distances, tolerance: float) -> np.ndarray:
    """(K,) bool: the walls whose plane holds a whole rim, from its vertices' distances (n, K)."""
    return (np.abs(rim_distances) <= tolerance).all(axis=0)


def walls_reached(x, rims, points, normals) -> list:
    """[(k, distance, rests)] for one droplet (vertices `x`, its rims as index arrays into x): each
    wall k it may not be where it is, with its vertices' smallest signed distance from k. A drop
    rests on the walls whose planes hold one of its rims (within ON_PLANE of its size; `rests`)
    and may not pass behind them by more than that; every other wall it may not touch: each vertex
    must lie more than that in front of it."""
    x = np.asarray(x, np.float64)
    tolerance = ON_PLANE * float(np.ptp(x, axis=0).max())
    d = wall_distances(x, points, normals)
    held = np.zeros(d.shape[1], bool)
    for rim in rims:
        held |= walls_holding(d[rim], tolerance)
    nearest = d.min(axis=0)
    bad = np.where(held, nearest < -tolerance, nearest <= tolerance)
    return [(int(k), float(nearest[k]), bool(held[k])) for k in np.flatnonzero(bad)]


def wetted_patches(x, faces, points, normals) -> list:
    """[(k, loop)]: each rim of the mesh (x, faces) that lies on wall k's plane (within ON_PLANE of
    the mesh's size), as its vertex loop; [] for a closed mesh, or one whose rim is pinched."""
    x = np.asarray(x, np.float64).reshape(-1, 3)
    if len(x) == 0 or len(points) == 0:
        return []
    try:
        loops = boundary_loops(faces)
    except ValueError:
        return []
    tolerance = ON_PLANE * float(np.ptp(x, axis=0).max())
    out = []
    for loop in loops:
        held = walls_holding(wall_distances(x[loop], points, normals), tolerance)
        out += [(int(np.argmax(held)), loop)] if held.any() else []
    return out


def droplet_walls_reached(x, topology, points, normals) -> list:
    """[(d, k, distance, rests)]: `walls_reached` for each droplet d of `topology` (a core Topology)."""
    loops, out = topology.boundary_loops, []
    for d, (v0, v1) in enumerate(topology.vertex_ranges):
        rims = [loop - v0 for loop in loops if v0 <= loop[0] < v1]
        out += [(d, *hit) for hit in walls_reached(np.asarray(x)[v0:v1], rims, points, normals)]
    return out


def cap_height(x, point, normal) -> float:
    """The largest distance of the droplet's vertices from the wall."""
    return float(((np.asarray(x, np.float64) - point) @ np.asarray(normal, np.float64)).max())


def base_radius(x_line) -> float:
    """The mean distance of the contact line's vertices from their centroid."""
    p = np.asarray(x_line, np.float64)
    return float(np.linalg.norm(p - p.mean(axis=0), axis=1).mean())


def ideal_energies(wetting, volumes) -> np.ndarray:
    """Per droplet: the energy over γ of its ideal shape: the exact cap on its one wall, else
    the sphere of its volume (a drop on several walls too)."""
    volumes = np.asarray(volumes, np.float64)
    out = equal_volume_area(volumes)
    walls_of = {}
    for c in wetting.contacts:
        walls_of.setdefault(c.droplet, []).append(c.wall)
    for d, walls in walls_of.items():
        if len(walls) == 1:
            out[d] = cap_energy(wetting.walls[walls[0]].contact_angle, volumes[d])
    return out


def wall_metrics(x, topology, n_walls: int, contacts) -> dict:
    """Per wall k, per droplet lists (NaN where the droplet is not on wall k): wall{k}_wetted_area,
    wall{k}_contact_angle (mean over the line; _min and _max too), wall{k}_cap_height,
    wall{k}_base_radius. `contacts`: each with .droplet, .wall, .loop (its line, counter-clockwise
    about .normal), .point and .normal (the wall's)."""
    x = np.asarray(x, np.float64)
    D, names = topology.n_droplets, ("wetted_area", "contact_angle", "contact_angle_min",
                                     "contact_angle_max", "cap_height", "base_radius")
    out = {f"wall{k}_{name}": [float("nan")] * D for k in range(n_walls) for name in names}
    if not contacts:
        return out
    rings = _two_rings(topology.faces, len(x))
    for c in contacts:
        v0, v1 = topology.vertex_ranges[c.droplet]
        angles = contact_angles(x, topology.faces, c.loop, c.normal, rings)
        values = (wetted_area(x[c.loop], c.normal), angles.mean(), angles.min(), angles.max(),
                  cap_height(x[v0:v1], c.point, c.normal), base_radius(x[c.loop]))
        for name, value in zip(names, values):
            out[f"wall{c.wall}_{name}"][c.droplet] = float(value)
    return out
