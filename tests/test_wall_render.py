"""Walls in frames (tifluid.render.walls): the checker where a numpy ray-plane computation says the
plane projects, the drop in front of it where it is in front, and in glass a drop of ior 1 that
leaves the wall exactly as it is, while ior 1.33 refracts it without adding light; a drop's wetted
patch in the wet colours exactly inside its contact line (matplotlib's point-in-polygon)."""
import numpy as np
import pytest
from matplotlib.path import Path

from tifluid.core.topology import boundary_loops
from tifluid.geometry import meshes
from tifluid.render import walls as walls_render
from tifluid.core.errors import BadInput
from tifluid.render.raster import Camera, Renderer

W, H = 64, 56
EMPTY = (np.zeros((0, 3)), np.zeros((0, 3), np.int32))
FLOOR = [((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))]
BLACK = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def r():
    with Renderer(W, H) as r:
        r.render(*meshes.icosphere(1), shading="glass")
        r._glass.adaptive = False       # one ray a pixel: pixels compare with single numpy rays
        yield r


def sphere(centre, subdivisions=3):
    v, f = meshes.icosphere(subdivisions)
    return v + np.asarray(centre, float), f


def rays(cam):
    """Eye and unit ray directions through the pixel centres (H, W, 3), from the camera's own axes."""
    eye, right, up, forward = cam._look()
    tan = np.tan(np.radians(cam.fov) / 2)
    x = ((np.arange(W) + 0.5) / W * 2 - 1) * tan * W / H
    y = (1 - (np.arange(H) + 0.5) / H * 2) * tan
    d = forward + x[None, :, None] * right + y[:, None, None] * up
    return eye, d / np.linalg.norm(d, axis=2, keepdims=True)


def axes(n):
    """The plane's checker axes as documented: the world axis least along n, less its n part; n x e1."""
    a = np.eye(3)[np.argmin(np.abs(n))]
    e1 = a - n * (a @ n)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


@np.errstate(invalid="ignore")
def reference(cam, walls, cell=0.5, half=3.0):
    """Per pixel: -1 (no wall), else 2 k + the checker cell's parity for the nearest wall square k hit from its
    liquid side inside every other wall; squares centred on their points (no drop: radius 1, cells of
    half a radius, 3 radii to a side); and how close the hit is to a cell or square edge (in cells)."""
    eye, d = rays(cam)
    walls = [(np.asarray(p, float), np.asarray(n, float) / np.linalg.norm(n)) for p, n in walls]
    best_t = np.full((H, W), np.inf)
    cls, margin = np.full((H, W), -1), np.full((H, W), np.inf)
    for k, (p, n) in enumerate(walls):
        towards = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(towards < 0, (p - eye) @ n / towards, np.inf)
        q = eye + t[..., None] * d
        e1, e2 = axes(n)
        x, y = (q - p) @ e1 / cell, (q - p) @ e2 / cell
        ok = ((eye - p) @ n > 0) & (np.abs(x) <= half / cell) & (np.abs(y) <= half / cell)
        frac = lambda a: np.abs(a - np.round(a))   # noqa: E731
        m = np.minimum(np.minimum(frac(x), frac(y)), np.abs(half / cell - np.maximum(np.abs(x), np.abs(y))))
        for j, (pj, nj) in enumerate(walls):
            if j != k:
                ok &= (q - pj) @ nj >= 0
                m = np.minimum(m, np.abs((q - pj) @ nj) / cell)
        near = ok & (t < best_t)
        best_t[near] = t[near]
        cls[near] = (2 * k + (np.floor(x) + np.floor(y)) % 2)[near]
        margin = np.where(np.isfinite(t), np.minimum(margin, m), margin)   # any wall's edge nearby: skip
    return cls, margin


def same_partition(image, expected, background=BLACK):
    """The image's colours split the pixels as `expected` does: the background where it says -1, and
    one colour per wall and parity (uniform light over a plane), the even cells the brighter."""
    bg = np.round(np.asarray(background) * 255).astype(int)
    if not np.all(image[expected == -1] == bg) or np.any(np.all(image[expected >= 0] == bg, axis=1)):
        return False
    colour = {}
    for code in np.unique(expected[expected >= 0]):
        c = np.unique(image[expected == code], axis=0)
        if len(c) != 1:
            return False
        colour[code] = tuple(c[0].astype(int))
    if len(set(colour.values())) != len(colour):
        return False
    return all(sum(colour[c]) > sum(colour[c + 1]) for c in colour if c % 2 == 0 and c + 1 in colour)


@pytest.mark.parametrize("walls, elevation", [
    (FLOOR, 55.0),
    ([((0.2, 0.1, -0.3), (0.3, -0.2, 1.0))], 40.0),                          # tilted, off the origin
    ([((0, 0, 0), (0, 0, 1)), ((-1.0, 0, 0), (1, 0, 0)), ((0, 0.8, 0), (0, -1, 0))], 35.0),   # a corner
])
def test_a_wall_alone_is_the_checker_where_the_plane_projects(r, walls, elevation):
    cam = Camera(target=(0, 0, 0), azimuth=30, elevation=elevation, distance=9.0)
    image = r.render(*EMPTY, cam, shading="phong", background=BLACK, walls=walls)
    expected, margin = reference(cam, walls)
    clear = margin > 1e-3
    assert (expected[clear] >= 0).sum() > 500 and (expected[clear] == -1).sum() > 100
    assert same_partition(image[clear], expected[clear])
    assert (~clear).sum() < 0.02 * W * H


def test_the_wall_is_unlit_from_behind_and_invisible():
    """Seen from below the floor (its far side) the wall is not drawn: the view is the background."""
    cam = Camera(target=(0, 0, 0), azimuth=30, elevation=-40, distance=9.0)
    with Renderer(W, H) as r:
        plain = r.render(*EMPTY, cam)
        assert np.array_equal(r.render(*EMPTY, cam, walls=FLOOR), plain)


def drop_hits(cam, v, f):
    """Brute force: the nearest hit of each pixel's ray on the mesh (Moller-Trumbore, every triangle)."""
    eye, d = rays(cam)
    d = d.reshape(-1, 3)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e1, e2, s = b - a, c - a, eye - a
    p = np.cross(d[:, None, :], e2[None])
    det = np.einsum("rfk,fk->rf", p, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.einsum("rfk,fk->rf", p, s) / det
        q = np.cross(s, e1)
        w = (d @ q.T) / det
        t = (e2 * q).sum(axis=1)[None] / det
    t = np.where((u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0), t, np.inf).min(axis=1)
    return (eye + t[:, None] * d).reshape(H, W, 3), t.reshape(H, W)


@pytest.mark.parametrize("height", [0.8, 0.3])   # resting on the wall (a flat base); sunk into it
def test_the_drop_hides_the_wall_only_where_it_is_in_front(height):
    v, f = sphere((0.1, -0.2, height))
    if height == 0.8:
        v[:, 2] = np.maximum(v[:, 2], 0.0)      # a flat base exactly on the wall: no z-fighting there
    cam = Camera(target=(0, 0, 0.5), azimuth=30, elevation=12, distance=7.0)
    with Renderer(W, H) as r:
        bare = r.render(v, f, cam, background=BLACK, walls=())
        bare_ids = r.triangle_ids()
        image = r.render(v, f, cam, background=BLACK, walls=FLOOR)
        ids = r.triangle_ids()
        colours = {tuple(c) for c in r.render(*EMPTY, cam, background=BLACK, walls=FLOOR).reshape(-1, 3)} - {(0, 0, 0)}
    assert len(colours) == 2
    shows_wall = np.array([tuple(c) in colours for c in image.reshape(-1, 3)]).reshape(H, W)
    point, t = drop_hits(cam, v, f)
    drop = np.isfinite(t)
    assert np.array_equal(drop, bare_ids >= 0)      # the reference sees what the rasteriser sees
    in_front = drop & (point[..., 2] >= 0)
    assert in_front.sum() > 400
    # Where the drop is in front it shows, exactly as without the wall, and its ids stay.
    assert not shows_wall[in_front].any()
    assert np.array_equal(image[in_front], bare[in_front])
    assert np.array_equal(ids[in_front], bare_ids[in_front])
    # Where it is behind the wall (well below the plane), the wall shows and no triangle is visible.
    behind = drop & (point[..., 2] < -0.02)
    assert (behind.sum() > 100) == (height < 0.8)
    assert shows_wall[behind].all() and np.all(ids[behind] == -1)
    assert shows_wall[~drop].sum() > 300


def _glass_drop_on_the_floor(r, ior):
    """(v, f, camera, the floor alone, a glass drop of `ior` on it, the drop's triangle ids): a unit
    sphere cut flat at the floor, seen from above and aside."""
    v, f = sphere((0.0, 0.0, 0.8))
    v[:, 2] = np.maximum(v[:, 2], 0.0)
    cam = Camera(target=(0, 0, 0.6), azimuth=30, elevation=30, distance=4.5)
    plain = r.render(*EMPTY, cam, shading="glass", walls=FLOOR)
    image = r.render(v, f, cam, shading="glass", ior=ior, walls=FLOOR)
    return v, f, cam, plain, image, r.triangle_ids()


def test_ior_one_leaves_the_wall_as_it_is(r):
    """An invisible drop: the wall (and the backdrop beyond) through it equal the wall alone. The
    sphere's box projects like no drop at all: the same square, centred under it. Its base lies on the
    wall: rays inside meet the base and the wall at once, and must see the wall."""
    _, _, cam, plain, image, ids = _glass_drop_on_the_floor(r, ior=1.0)
    p = plain.astype(int)
    # Pixels whose 3x3 neighbourhood is one colour (not on a cell edge) and not on the silhouette.
    pad_p = np.pad(p, ((1, 1), (1, 1), (0, 0)), mode="edge")
    pad_i = np.pad(ids >= 0, 1, mode="edge")
    flat = np.ones((H, W), bool)
    for dy in range(3):
        for dx in range(3):
            flat &= np.all(pad_p[dy:dy + H, dx:dx + W] == p, axis=2) & (pad_i[dy:dy + H, dx:dx + W] == (ids >= 0))
    check = (ids >= 0) & flat
    assert check.sum() > 300
    assert np.abs(image.astype(int) - p)[check].max() <= 2
    no_wall = r.render(*EMPTY, cam, shading="glass")
    assert (np.abs(p - no_wall).max(axis=2)[check] > 10).mean() > 0.5     # and it is the wall we see there
    assert len({tuple(c) for c in plain[check]}) >= 2      # the drop is over more than one cell


def test_ior_1_33_refracts_the_wall_without_adding_light(r):
    v, f, cam, plain, image, ids = _glass_drop_on_the_floor(r, ior=1.33)
    under = ids >= 0
    assert (np.abs(image.astype(int) - plain).max(axis=2)[under] > 10).sum() > 0.3 * under.sum()   # refracted
    assert np.all(image.max(axis=(0, 1)) <= plain.max(axis=(0, 1)))           # no light from nowhere
    assert np.array_equal(image[~under], plain[~under])      # the wall beside the drop is untouched
    no_wall = r.render(v, f, cam, shading="glass", ior=1.33)
    assert (np.abs(image.astype(int) - no_wall).max(axis=2)[under] > 10).mean() > 0.3   # the drop refracts the wall


def test_squares_sit_under_the_drop_and_snap_to_the_plane():
    v, f = sphere((0.3, -0.2, 1.0))
    (q,) = walls_render.wall_squares(FLOOR, v, size=2.0)
    # A radius of 1 (the box's half extent), checker cells of half a radius, the centre on a cell corner.
    assert q["radius"] == pytest.approx(1.0, abs=1e-2)
    assert q["cell"] == 0.5
    assert np.allclose(q["centre"], (0.5, 0.0, 0.0))
    assert q["half"] == 2.0
    # Moved a little, the drop keeps its square: the pattern does not swim between frames.
    (moved,) = walls_render.wall_squares(FLOOR, v + [0.05, 0.03, 0.2], size=2.0)
    assert np.array_equal(moved["centre"], q["centre"]) and moved["half"] == q["half"]


def test_the_pattern_stays_put_while_the_drop_moves():
    cam = Camera(target=(0, 0, 0.5), azimuth=30, elevation=25, distance=8.0)
    v, f = sphere((0.3, -0.2, 1.0))
    with Renderer(W, H) as r:
        a = r.render(v, f, cam, walls=FLOOR)
        ids_a = r.triangle_ids() >= 0
        b = r.render(v + [0.04, 0.0, 0.0], f, cam, walls=FLOOR)
        ids_b = r.triangle_ids() >= 0
    away = ~ids_a & ~ids_b
    assert away.sum() > 1000
    assert np.array_equal(a[away], b[away])


@pytest.mark.parametrize("walls", [[(0, 0)], [((0, 0, 0), (0, 0, 0))], [((0, 0, np.nan), (0, 0, 1))], "floor",
                                   [((0, 0, 0), (0, 0, 1))] * 9])
def test_bad_walls(walls):
    with pytest.raises(BadInput, match="walls"):
        walls_render.check_walls(walls)


def test_bad_wall_size():
    with pytest.raises(BadInput, match="wall_size"):
        walls_render.wall_squares(FLOOR, EMPTY[0], size=0)


# ------------------------------------------------------------------ the wetted patch
# Where a drop's rim lies on a wall, the wall's cells inside that rim are the wet colours, in both
# renderers, and seen from behind the wall the patch alone shows. The references: numpy rays
# meeting the plane and matplotlib's point-in-polygon on the drop's contact line.

@pytest.fixture(scope="module")
def cap():
    """A 60° cap on the floor, moved off the origin and stretched along x: its line is no circle
    about the wall's point."""
    v, f = meshes.spherical_cap(60.0, n_vertices=300)
    return v * [1.3, 1.0, 1.0] + [0.2, -0.1, 0.0], f


def floor_hits(cam):
    """Per pixel centre: where its ray meets the floor (x, y), and whether it does (t > 0)."""
    eye, d = rays(cam)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -eye[2] / d[..., 2]
    return (eye + t[..., None] * d)[..., :2], t > 0


def regions(cam, v, f, square):
    """Pixels well inside the drop's line and well outside it (0.04 radii from it and from the cells'
    edges), and each pixel's checker parity, from the wall's documented axes and cells."""
    (loop,) = boundary_loops(f)
    q, hit = floor_hits(cam)
    line = Path(v[loop, :2])
    flat = q.reshape(-1, 2)
    inside = line.contains_points(flat, radius=-0.04).reshape(H, W) & hit     # shrunk: well inside
    outside = ~line.contains_points(flat, radius=0.04).reshape(H, W) & hit
    cx = (q - square["point"][:2]) @ np.stack([square["e1"][:2], square["e2"][:2]], axis=1) / square["cell"]
    parity = (np.floor(cx[..., 0]) + np.floor(cx[..., 1])) % 2
    clear = np.all(np.abs(cx - np.round(cx)) > 0.04 / square["cell"], axis=-1)
    return inside & clear, outside & clear, parity


def test_a_radial_profile_is_a_polygons_distance_from_its_centroid():
    a, c = 0.7, np.array([0.3, -0.2])
    square = c + a * np.array([(1, -1), (1, 1), (-1, 1), (-1, -1)])
    centre, radii = walls_render.radial_profile(square, rays=16)
    angle = 2 * np.pi * np.arange(16) / 16
    assert np.allclose(centre, c)
    assert np.allclose(radii, a / np.maximum(np.abs(np.cos(angle)), np.abs(np.sin(angle))))


def test_only_a_rim_on_the_wall_is_a_patch(cap):
    v, f = cap
    (q,) = walls_render.wall_squares(FLOOR, v, faces=f)
    (loop,) = boundary_loops(f)
    assert len(q["patches"]) == 1
    assert np.allclose(q["patches"][0] @ np.stack([q["e1"], q["e2"]]), v[loop])     # the line, in the plane
    (lifted,) = walls_render.wall_squares(FLOOR, v + [0, 0, 0.01], faces=f)     # the rim off the plane
    sphere, faces = meshes.icosphere(2)
    (closed,) = walls_render.wall_squares(FLOOR, sphere + [0, 0, 1], faces=faces)
    assert lifted["patches"] == [] and closed["patches"] == []


def test_from_behind_the_wall_shows_the_patch_alone(r, cap):
    """Below the floor: the drop's footprint in the two wet colours, inside its line exactly; the
    background everywhere else (the rest of the wall and the drop's open base are not drawn)."""
    v, f = cap
    cam = Camera(target=(0.2, 0, 0.2), azimuth=30, elevation=-50, distance=4.5)
    image = r.render(v, f, cam, background=BLACK, walls=FLOOR).astype(int)
    (square,) = walls_render.wall_squares(FLOOR, v, faces=f)
    inside, outside, parity = regions(cam, v, f, square)
    assert inside.sum() > 400 and outside.sum() > 400
    assert np.all(image[outside] == 0)
    even, odd = (np.unique(image[inside & (parity == p)], axis=0) for p in (0, 1))
    assert len(even) == 1 and len(odd) == 1 and even.sum() > odd.sum()
    assert even[0, 2] > even[0, 0] and odd[0, 2] > odd[0, 0]        # wet: bluish


@pytest.mark.parametrize("shading", ["glass", "phong"])
def test_through_an_invisible_drop_the_patch_is_wet_and_the_rest_dry(r, cap, shading):
    """Glass of ior 1 bends no ray: the floor under the drop is the wet colours inside its line,
    exactly (the wall takes no light in glass), and the floor as without a patch outside it (the drop
    lifted a hair off the wall: the same square). In phong, seen from above, the opaque drop hides
    its patch and the wall around it is as without one."""
    v, f = cap
    cam = Camera(target=(0.2, 0, 0.2), azimuth=30, elevation=55, distance=4.5)
    plain = r.render(v + [0, 0, 1e-3], f, cam, shading=shading, ior=1.0, walls=FLOOR).astype(int)
    plain_ids = r.triangle_ids()
    image = r.render(v, f, cam, shading=shading, ior=1.0, walls=FLOOR).astype(int)
    ids = r.triangle_ids()
    (square,) = walls_render.wall_squares(FLOOR, v, faces=f)
    inside, outside, parity = regions(cam, v, f, square)
    assert inside.sum() > 300
    if shading == "glass":
        expected = np.round(np.array(walls_render.WET_COLOURS) * 255)[parity[inside].astype(int)]
        assert np.abs(image[inside] - expected).max() <= 2
        away = outside & (ids >= 0)     # seen through the drop but beyond its line: dry
        assert np.abs(image[away] - plain[away]).max(initial=0) <= 2
    else:
        assert np.all(ids[inside] >= 0)
    bare = outside & (ids < 0) & (plain_ids < 0)
    assert bare.sum() > 600 and np.array_equal(image[bare], plain[bare])


def test_every_frame_of_a_preset_draws_its_walls():
    """render_style is what run, render, view and the report's pictures render with."""
    from tifluid.config import presets
    from tifluid.sim.runner import render_style

    preset = presets.load("sessile", ["walls.0.point=[0, 0, 0.25]", "walls.0.normal=[0, 0.6, 0.8]"])
    (wall,) = render_style(preset)["walls"]
    assert np.allclose(wall[0], (0, 0, 0.25)) and np.allclose(wall[1], (0, 0.6, 0.8))
