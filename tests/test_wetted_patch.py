"""The wetted patch in frames (tifluid.render.walls): where a drop's rim lies on a wall, the wall's
cells inside that rim are the wet colours, in both renderers, and seen from behind the wall the
patch alone shows. The references are numpy rays meeting the plane and matplotlib's point-in-polygon
on the drop's contact line."""
import numpy as np
import pytest
from matplotlib.path import Path

from tifluid.core.topology import boundary_loops
from tifluid.geometry import meshes
from tifluid.render import walls as walls_render
from tifluid.render.raster import Camera, Renderer

W, H = 72, 60
FLOOR = [((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))]
BLACK = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def r():
    with Renderer(W, H) as r:
        r.render(*meshes.icosphere(1), shading="glass")
        r._glass.adaptive = False       # one ray a pixel: pixels compare with single numpy rays
        yield r


@pytest.fixture(scope="module")
def cap():
    """A 60° cap on the floor, moved off the origin and stretched along x: its line is no circle
    about the wall's point."""
    v, f = meshes.spherical_cap(60.0, n_vertices=300)
    return v * [1.3, 1.0, 1.0] + [0.2, -0.1, 0.0], f


def floor_hits(cam):
    """Per pixel centre: where its ray meets the floor (x, y), and whether it does (t > 0)."""
    eye, right, up, forward = cam._look()
    tan = np.tan(np.radians(cam.fov) / 2)
    x = ((np.arange(W) + 0.5) / W * 2 - 1) * tan * W / H
    y = (1 - (np.arange(H) + 0.5) / H * 2) * tan
    d = forward + x[None, :, None] * right + y[:, None, None] * up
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
    assert bare.sum() > 1000 and np.array_equal(image[bare], plain[bare])


def test_every_frame_of_a_preset_draws_its_walls():
    """render_style is what run, render, view and the report's pictures render with."""
    from tifluid.config import presets
    from tifluid.sim.runner import render_style

    preset = presets.load("sessile", ["walls.0.point=[0, 0, 0.25]", "walls.0.normal=[0, 0.6, 0.8]"])
    (wall,) = render_style(preset)["walls"]
    assert np.allclose(wall[0], (0, 0, 0.25)) and np.allclose(wall[1], (0, 0.6, 0.8))
