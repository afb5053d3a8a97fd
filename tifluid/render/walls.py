"""Walls in frames: each wall plane drawn as a finite checkered square under the drop, by both renderers.

A wall comes as a plain (point, normal) pair; the normal points into the liquid's side. Per frame,
`wall_squares` sizes each square from the drop's bounding box projected on the plane: centred under
the drop, `size` droplet radii from its centre to each side (the radius: half the larger extent of
the projected box). The checker is fixed to the plane, not to the drop: its cells are a power of two
near half a radius, its origin the wall's point, its axes `plane_axes`, and the square's centre and
edges snap to whole cells. A drop that moves or deforms a little does not make the pattern swim.

A wall is seen from its liquid side only (the camera behind it sees through it, like a cutaway of a
box), and only where it lies on the liquid side of every other wall (a box's walls meet at its edges).

The wetted patch of a drop resting on a wall (a rim of its mesh lying in the wall's plane,
`geometry.contact.wetted_patches`) is drawn in darker, bluer cells ("wet"), and from both sides: seen
from behind, the wall shows the patch alone, the drop's footprint as through a glass plate. The
kernels read a patch as its boundary's distance from its centroid along PATCH_RAYS directions
(`radial_profile`), linear between them: exact for a patch that is star-shaped about its centroid.

The kernels read the squares from a small block of floats (`wall_block`) that each renderer keeps in
its uniforms, at an offset of its own: no new fields per frame, the same compiled kernels for any walls.
`in_front` is the depth test against the drop by sides of the plane, not by depth values: the wall
hides a drop point only when that point lies behind the plane by more than `bias` (negative: the
drop wins ties, as the rasteriser wants where the drop sits on the wall; positive: the wall wins, as
the ray tracer wants where a ray inside the drop meets its base lying on the wall).
"""
# No `from __future__ import annotations`: Taichi reads ti.func annotations as live objects.

import math

import numpy as np

from tifluid.kernels.runtime import ti
from tifluid.render.camera import to_linear
from tifluid.core.errors import BadInput
from tifluid.geometry.contact import wetted_patches
from tifluid.geometry.vectors import plane_axes

MAX_WALLS = 8
STRIDE = 15                   # per wall: its point, e1 / cell, e2 / cell, normal (3 each), the square's centre
                              # (2) and half side (1) in cells from the point
MAX_PATCHES = 8               # wetted patches drawn (the largest, where there are more)
PATCH_RAYS = 64
PATCH_STRIDE = 3 + PATCH_RAYS  # per patch: its wall, its centre (2) and radii, in cells from the wall's point
PATCHES = MAX_WALLS * STRIDE
N_WALL_UNIFORMS = 3 + PATCHES + MAX_PATCHES * PATCH_STRIDE   # then: the patch count, the wall count and the
                                                              # tie tolerance (world units)
WALL_SIZE = 3.0               # half side of a square, in droplet radii
TIE = 1e-4                    # tie tolerance, as a fraction of the droplet radius
INF = 1e30

WALL_COLOURS = ((0.90, 0.88, 0.83), (0.60, 0.56, 0.50))   # checker cells (display sRGB): even, odd
WET_COLOURS = ((0.50, 0.60, 0.72), (0.33, 0.39, 0.48))    # ... inside a wetted patch
WALL_LINEAR = tuple(to_linear(c) for c in WALL_COLOURS)
WET_LINEAR = tuple(to_linear(c) for c in WET_COLOURS)

# k: the wall (-1: none); odd: the cell's parity; wet: inside a wetted patch
WallHit = ti.types.struct(t=ti.f32, k=ti.i32, odd=ti.i32, wet=ti.i32)


def check_walls(walls) -> list:
    """The walls as (point, unit normal) float arrays; BadInput if not a list of (point, normal) pairs."""
    if walls is None:
        return []
    try:
        pairs = [(np.asarray(p, np.float64), np.asarray(n, np.float64)) for p, n in walls]
    except (TypeError, ValueError):
        raise BadInput(f"walls: expected a list of (point, normal) pairs of 3 numbers, got {walls!r}") from None
    if len(pairs) > MAX_WALLS:
        raise BadInput(f"walls: expected at most {MAX_WALLS} walls, got {len(pairs)}")
    out = []
    for p, n in pairs:
        if p.shape != (3,) or n.shape != (3,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
            raise BadInput(f"walls: expected a point and a normal of 3 finite numbers each, got {p!r}, {n!r}")
        length = float(np.linalg.norm(n))
        if length == 0:
            raise BadInput("walls: expected a nonzero normal, got (0, 0, 0)")
        out.append((p, n / length))
    return out


def radial_profile(polygon, rays: int = PATCH_RAYS):
    """(centre (2,), radii (rays,)) of a closed polygon (L, 2): its area centroid, and how far the
    polygon's boundary lies from it along the directions 2πj/rays (the farthest crossing; 0: none)."""
    a = np.asarray(polygon, np.float64)
    b = np.roll(a, -1, axis=0)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    area = cross.sum() / 2
    centre = ((a + b) * cross[:, None]).sum(axis=0) / (6 * area) if abs(area) > 1e-30 else a.mean(axis=0)
    angle = 2 * np.pi * np.arange(rays) / rays
    d = np.stack([np.cos(angle), np.sin(angle)], axis=1)[:, None, :]       # (R, 1, 2)
    e, ac = (b - a)[None], (a - centre)[None]                               # (1, L, 2)
    det = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ac[..., 0] * e[..., 1] - ac[..., 1] * e[..., 0]) / det
        s = (ac[..., 0] * d[..., 1] - ac[..., 1] * d[..., 0]) / det
    t = np.where((det != 0) & (s >= 0) & (s <= 1) & (t >= 0), t, 0.0)
    return centre, t.max(axis=1)


def wall_squares(walls, vertices, size=WALL_SIZE, faces=None) -> list:
    """Per wall, its square: dict(point, normal, e1, e2, centre, half, cell, radius, patches), all in
    world units (half: centre to each side; cell: the checker's; radius: the drop's, as measured;
    patches: the mesh's wetted patches on it as (L, 2) loops in (e1, e2) from the point, when `faces`
    are given). Without vertices the square is centred on the wall's point with a radius of 1."""
    if isinstance(size, bool) or not isinstance(size, (int, float, np.number)) or not 0 < size < 1e6:
        raise BadInput(f"wall_size: expected a positive number of droplet radii, got {size!r}")
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    corners = None
    if len(v):
        lo, hi = v.min(axis=0), v.max(axis=0)
        corners = np.array([[(lo, hi)[(k >> m) & 1][m] for m in range(3)] for k in range(8)])
    squares, walls = [], check_walls(walls)
    patches = [] if faces is None or not walls else wetted_patches(
        v, faces, [p for p, _ in walls], [n for _, n in walls])
    for k, (point, normal) in enumerate(walls):
        e1, e2 = plane_axes(normal)
        if corners is None:
            mid, radius = np.zeros(2), 1.0
        else:
            uv = (corners - point) @ np.stack([e1, e2], axis=1)     # the box's corners in the plane
            mid, radius = (uv.min(axis=0) + uv.max(axis=0)) / 2, max(float(np.ptp(uv, axis=0).max()) / 2, 1e-9)
        cell = 2.0 ** round(math.log2(radius / 2))
        mid = np.round(mid / cell) * cell
        squares.append({"point": point, "centre": point + mid[0] * e1 + mid[1] * e2, "e1": e1, "e2": e2, "normal": normal,
                        "half": math.ceil(size * radius / cell - 1e-9) * cell, "cell": cell, "radius": radius,
                        "patches": [(v[loop] - point) @ np.stack([e1, e2], axis=1) for j, loop in patches if j == k]})
    return squares


def wall_block(squares) -> np.ndarray:
    """The squares as the kernels read them: N_WALL_UNIFORMS float32s."""
    block = np.zeros(N_WALL_UNIFORMS, np.float32)
    for k, q in enumerate(squares):
        mid = [(q["centre"] - q["point"]) @ q["e1"] / q["cell"], (q["centre"] - q["point"]) @ q["e2"] / q["cell"]]
        block[k * STRIDE:(k + 1) * STRIDE] = np.concatenate(
            [q["point"], q["e1"] / q["cell"], q["e2"] / q["cell"], q["normal"], mid, [q["half"] / q["cell"]]])
    patches = [(k, p / q["cell"]) for k, q in enumerate(squares) for p in q["patches"]]
    patches = sorted(patches, key=lambda kp: -len(kp[1]))[:MAX_PATCHES]    # the largest (by their lines)
    for j, (k, loop) in enumerate(patches):
        centre, radii = radial_profile(loop)
        block[PATCHES + j * PATCH_STRIDE:PATCHES + (j + 1) * PATCH_STRIDE] = np.concatenate([[k], centre, radii])
    block[-3] = len(patches)
    block[-2] = len(squares)
    if squares:
        scale = max(max(q["radius"], float(np.abs(q["centre"]).max())) for q in squares)
        block[-1] = TIE * max(q["radius"] for q in squares) + 1e-6 * scale
    return block


# --------------------------------------------------------------------------------------------
# Kernel side
# --------------------------------------------------------------------------------------------

@ti.func
def _vec(u: ti.template(), k):
    return ti.math.vec3(u[k], u[k + 1], u[k + 2])


@ti.func
def in_front(u: ti.template(), base: ti.template(), o, d, p, has_drop, bias) -> WallHit:
    """The nearest wall square the ray o + t d (t > 0) meets before the drop point p (if has_drop),
    seen from its liquid side and inside every other wall; k = -1 if none. The wall hides p only
    when p is behind its plane by more than `bias` (see the module notes)."""
    best = WallHit(t=INF, k=-1, odd=0, wet=0)
    count = ti.i32(u[base + N_WALL_UNIFORMS - 2])
    tol = u[base + N_WALL_UNIFORMS - 1]
    for k in range(count):
        w = base + k * STRIDE
        c, n = _vec(u, w), _vec(u, w + 9)
        towards, side = d.dot(n), (o - c).dot(n)
        facing = 1.0 if side > 0 else -1.0     # behind the wall (-1), only its wetted patches are seen
        if side * towards < 0 and (has_drop == 0 or facing * (p - c).dot(n) < bias):
            t = (c - o).dot(n) / towards
            q = o + t * d
            x, y = (q - c).dot(_vec(u, w + 3)), (q - c).dot(_vec(u, w + 6))    # in cells from the point
            inside = ti.abs(x - u[w + 12]) <= u[w + 14] and ti.abs(y - u[w + 13]) <= u[w + 14]
            for j in range(count):
                if j != k and (q - _vec(u, base + j * STRIDE)).dot(_vec(u, base + j * STRIDE + 9)) < -tol:
                    inside = False
            wet = wetted(u, base, k, x, y)
            if inside and (side > 0 or wet) and t < best.t:
                cell = ti.floor(x) + ti.floor(y)
                best = WallHit(t=t, k=k, odd=ti.i32(cell - 2.0 * ti.floor(cell * 0.5)), wet=wet)
    return best


@ti.func
def wetted(u: ti.template(), base: ti.template(), k, x, y) -> ti.i32:
    """1 where (x, y), in cells on wall k, lies inside one of its wetted patches: nearer its centre
    than its radius at that angle (linear between the patch's rays)."""
    wet = 0
    for j in range(ti.i32(u[base + N_WALL_UNIFORMS - 3])):
        w = base + PATCHES + j * PATCH_STRIDE
        if ti.i32(u[w]) == k:
            dx, dy = x - u[w + 1], y - u[w + 2]
            a = ti.atan2(dy, dx) * (PATCH_RAYS / (2.0 * math.pi))
            a -= PATCH_RAYS * ti.floor(a / PATCH_RAYS)
            i = ti.min(ti.i32(ti.floor(a)), PATCH_RAYS - 1)
            r = ti.math.mix(u[w + 3 + i], u[w + 3 + (i + 1) % PATCH_RAYS], a - i)
            if dx * dx + dy * dy <= r * r:
                wet = 1
    return wet


@ti.func
def tie(u: ti.template(), base: ti.template()):
    """The tie tolerance of this frame (world units)."""
    return u[base + N_WALL_UNIFORMS - 1]


@ti.func
def normal_of(u: ti.template(), base: ti.template(), k, eye):
    """Wall k's unit normal on the side `eye` sees it from."""
    n = _vec(u, base + k * STRIDE + 9)
    if (eye - _vec(u, base + k * STRIDE)).dot(n) < 0:
        n = -n
    return n


@ti.func
def albedo(hit):
    """The linear colour of the checker cell hit."""
    c = ti.math.vec3(*WALL_LINEAR[0])
    if hit.wet and hit.odd:
        c = ti.math.vec3(*WET_LINEAR[1])
    elif hit.wet:
        c = ti.math.vec3(*WET_LINEAR[0])
    elif hit.odd:
        c = ti.math.vec3(*WALL_LINEAR[1])
    return c
