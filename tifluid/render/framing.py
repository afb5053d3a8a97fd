"""Framing a scene before its first step, so that every frame of a run (a resumed one too) uses one
camera: where the droplets go over the run (each on its start velocity; drops that meet unite at
their centre of mass), which way to look (side-on to the lines between drops, to their relative
motion and to a long start shape), and the camera distance that keeps every point in the frame.
Plain numpy: `tifluid.render.camera.Camera` and the runner's `camera_for` use it."""
from __future__ import annotations

import math

import numpy as np

from tifluid.geometry import meshes

SWELL = 1.3      # a drop of a timed run is framed as a sphere 30% wider than its own: room for its wobble
TOUCH = 0.1      # drops closer than this fraction of the smaller radius are expected to unite
SLACK = 15.0     # degrees: a long start shape counts as side-on this far out of the image plane
LONG = 1.3       # a start whose longest principal extent is this many times its shortest is "long"
DEFAULT_VIEW = (30.0, 20.0)  # (azimuth, elevation) where nothing asks for another view
SPHERE = meshes.icosphere(1)[0]  # 42 directions: the points that stand for a drop's sphere


def orbit_basis(up) -> tuple:
    """(e1, e2, up) orthonormal: azimuth 0 looks from +e1, azimuth 90 from +e2 (Camera's convention)."""
    up = unit(up)
    ref = np.array([1.0, 0, 0]) if abs(up[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = unit(ref - up * (ref @ up))
    e2 = np.array([up[1] * e1[2] - up[2] * e1[1], up[2] * e1[0] - up[0] * e1[2], up[0] * e1[1] - up[1] * e1[0]])
    return e1, e2, up


def unit(v) -> np.ndarray:
    """v / |v| (v itself when zero)."""
    v = np.asarray(v, dtype=np.float64)
    n = math.sqrt(v @ v)
    return v / n if n > 0 else v


def view_axes(azimuth: float, elevation: float, up) -> tuple:
    """(towards_eye, right, image_up): unit vectors of an orbit camera's view (degrees)."""
    e1, e2, up = orbit_basis(up)
    az, el = math.radians(azimuth), math.radians(elevation)
    level = math.cos(az) * e1 + math.sin(az) * e2
    towards_eye = math.cos(el) * level + math.sin(el) * up
    right = -math.sin(az) * e1 + math.cos(az) * e2
    return towards_eye, right, math.cos(el) * up - math.sin(el) * level


def droplet_paths(centres, velocities, radii, duration: float | None, samples: int = 100, walls=()) -> tuple:
    """(centres (T, K, 3), radii (T, K)) of K drops over `duration` (None: the start alone, T = 1):
    each moves at its velocity; two that touch (within TOUCH of the smaller radius) become one of
    their summed volume at their centre of mass, with their momentum, kept in the lower index
    (the other's radius is 0 from then on); one that reaches a wall ((point, unit normal) pairs)
    bounces off it, its velocity along the normal turned over (it lands, not passes through)."""
    c = np.array(centres, np.float64).reshape(-1, 3)
    v = np.array(velocities, np.float64).reshape(-1, 3)
    r = np.array(radii, np.float64).reshape(-1)
    if duration:
        travel = float(np.abs(v).max(initial=0.0)) * duration
        samples = int(min(max(samples, math.ceil(travel / (0.25 * r.min()))), 10_000))
    times = np.linspace(0.0, duration or 0.0, samples + 1 if duration else 1)
    path_c, path_r = [], []
    for k, t in enumerate(times):
        if k:
            c = c + v * (t - times[k - 1])
        _bounce_off(c, v, r, walls)
        _unite_touching(c, v, r)
        path_c.append(c.copy())
        path_r.append(r.copy())
    return np.array(path_c), np.array(path_r)


def _bounce_off(c, v, r, walls) -> None:
    """Turn over (in place) the normal velocity of every live drop that reached a wall, heading in."""
    for point, normal in walls:
        n = unit(normal)
        reached = (r > 0) & ((c - np.asarray(point, np.float64)) @ n <= r) & (v @ n < 0)
        v[reached] -= 2 * np.outer(v[reached] @ n, n)


def _unite_touching(c, v, r) -> None:
    """Merge (in place) every pair of live drops that touch, until none does."""
    merged = True
    while merged:
        merged = False
        for i in range(len(r)):
            for j in range(i + 1, len(r)):
                if r[i] > 0 and r[j] > 0 and np.linalg.norm(c[i] - c[j]) <= r[i] + r[j] + TOUCH * min(r[i], r[j]):
                    vi, vj = r[i] ** 3, r[j] ** 3
                    c[i], v[i] = (vi * c[i] + vj * c[j]) / (vi + vj), (vi * v[i] + vj * v[j]) / (vi + vj)
                    r[i], r[j], merged = (vi + vj) ** (1 / 3), 0.0, True


def path_points(path_c, path_r, swell: float) -> np.ndarray:
    """Points on the sphere of every live drop at every time, its radius times `swell`."""
    live = path_r > 0
    centres, radii = path_c[live], path_r[live] * swell
    return (centres[:, None, :] + radii[:, None, None] * SPHERE[None]).reshape(-1, 3)


def long_axis(points) -> np.ndarray | None:
    """The principal axis of `points` with the largest spread, or None unless that spread (standard
    deviation) is LONG times the next one's: a rod is long; a cube, a ball or a disc is not."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if len(p) < 4:
        return None
    spread, axes = np.linalg.eigh(np.cov((p - p.mean(axis=0)).T))
    return axes[:, 2] if spread[2] >= LONG**2 * max(spread[1], 1e-300) else None


def event_lines(centres, velocities) -> list:
    """The unit directions a view should see exactly side-on: the line between every two drops and
    their relative velocity, and a lone drop's velocity."""
    c = np.asarray(centres, np.float64).reshape(-1, 3)
    v = np.asarray(velocities, np.float64).reshape(-1, 3)
    lines = [v[0]] if len(c) == 1 else []
    for i in range(len(c)):
        for j in range(i + 1, len(c)):
            lines += [c[j] - c[i], v[j] - v[i]]
    return [a / np.linalg.norm(a) for a in lines if np.linalg.norm(a) > 0]


def side_on_view(lines, up, azimuth: float | None = None, elevation: float | None = None) -> tuple:
    """(azimuth, elevation) in whole degrees about `up`: of the views from which every (direction,
    slack) of `lines` lies within `slack` degrees of the image plane (or as near to that as any view
    comes), the one nearest DEFAULT_VIEW (its elevation first). A given azimuth or elevation is kept; the other is chosen."""
    azimuths = np.array([azimuth], float) if azimuth is not None else np.arange(-180.0, 180.0)
    elevations = np.array([elevation], float) if elevation is not None else np.arange(-45.0, 61.0)
    az, el = np.meshgrid(np.radians(azimuths), np.radians(elevations), indexing="ij")
    e1, e2, up = orbit_basis(up)
    d = (np.cos(el)[..., None] * (np.cos(az)[..., None] * e1 + np.sin(az)[..., None] * e2)
         + np.sin(el)[..., None] * up)
    miss = sum((np.maximum(np.abs(d @ a) - math.sin(math.radians(slack)), 0.0) ** 2 for a, slack in lines),
               np.zeros(az.shape))
    turn = (np.degrees(az) - DEFAULT_VIEW[0] + 180.0) % 360.0 - 180.0
    rise = np.degrees(el) - DEFAULT_VIEW[1]
    k = np.unravel_index(np.argmin(np.round(miss, 9) + 1e-6 * rise**2 + 1e-9 * turn**2), az.shape)
    return float(azimuths[k[0]]), float(elevations[k[1]])


def frame_up(points, wall_normals, width: int, height: int) -> np.ndarray:
    """The camera's up: the first wall's normal; in a frame wider than tall (or taller than wide)
    one that lays the points' long axis along the frame's long side; +z otherwise."""
    if len(wall_normals):
        return np.asarray(wall_normals[0], np.float64) / np.linalg.norm(wall_normals[0])
    z, axis = np.array([0.0, 0.0, 1.0]), long_axis(points)
    if axis is None or width == height:
        return z
    if height > width:
        return axis if axis @ z >= 0 else -axis
    for ref in (z, np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        up = ref - axis * (ref @ axis)
        if np.linalg.norm(up) > 0.1:
            return up / np.linalg.norm(up)
    return z


def fitted_view(groups, azimuth: float, elevation: float, up, fov: float, aspect: float) -> tuple:
    """(target, distance) of a perspective camera at (azimuth, elevation) about `up` with vertical
    field of view `fov` (degrees) and aspect width/height that shows every point of each
    (points, margin) group inside the frame shrunk by its margin."""
    towards, right, image_up = view_axes(azimuth, elevation, up)
    every = np.vstack([np.asarray(p, np.float64).reshape(-1, 3) for p, _ in groups])
    axes = np.stack([right, image_up, towards])
    lo, hi = (every @ axes.T).min(axis=0), (every @ axes.T).max(axis=0)
    target = (lo + hi) / 2 @ axes
    ty = math.tan(math.radians(fov) / 2)
    tx = ty * aspect
    distance = 0.0
    for points, margin in groups:
        p = np.asarray(points, np.float64).reshape(-1, 3) - target
        need = p @ towards + margin * np.maximum(np.abs(p @ right) / tx, np.abs(p @ image_up) / ty)
        distance = max(distance, float(need.max()))
    nearest = float(((every - target) @ towards).max())  # the eye stays in front of every point
    return target, max(distance, 1.02 * nearest, 1e-9)
