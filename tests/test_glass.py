"""The ray-traced glass shading: a lens that inverts, invisible at ior 1, no energy from nowhere,
refit = rebuild, and first hits equal to a brute-force reference."""
import math

import imageio.v3 as iio
import numpy as np
import pytest

import tifluid
from tifluid.render import glass
from tifluid.render import glass_scene
from tifluid.geometry import meshes
from tifluid.models.paper import constants as model
from tifluid.core.errors import BadInput
from tifluid.render.raster import SHADINGS, Camera, Renderer, to_linear, render

EMPTY = (np.zeros((0, 3)), np.zeros((0, 3), np.int32))


@pytest.fixture(scope="module")
def r64():
    """A 64x64 renderer whose glass traces one ray a pixel: these tests compare pixels with single
    rays traced in numpy; adaptive anti-aliasing (on by default) has tests of its own below."""
    with Renderer(64, 64) as r:
        r.render(*meshes.icosphere(1), shading="glass")
        r._glass.adaptive = False
        yield r


def sphere(subdivisions=3):
    return meshes.icosphere(subdivisions)


def camera(v, **kw):
    return Camera.framing(v, margin=1.35, **kw)


def lumpy(subdivisions=2, seed=0):
    """A deformed sphere with a second, smaller one poking out of it: not convex, layers to hit."""
    v, f = meshes.icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    v = v * (1 + 0.08 * rng.standard_normal((len(v), 1)))
    w, g = meshes.icosphere(1)
    return np.r_[v, 0.5 * w + [0.7, 0.3, 0.2]], np.r_[f, g + len(v)]


def near_edge_or_silhouette(ids):
    """Pixels whose 3x3 neighbourhood sees both the drop and the backdrop."""
    h, w = ids.shape
    pad = np.pad(ids >= 0, 1, mode="edge")
    win = np.stack([pad[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)])
    return win.any(axis=0) != win.all(axis=0)


def pattern_edges(image, tol=2):
    """Pixels whose 3x3 neighbourhood in `image` varies by more than tol (a checker edge, the horizon)."""
    h, w = image.shape[:2]
    pad = np.pad(image.astype(int), ((1, 1), (1, 1), (0, 0)), mode="edge")
    win = np.stack([pad[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)])
    return (win.max(axis=0) - win.min(axis=0)).max(axis=2) > tol


def moller_trumbore(o, d, vertices, faces):
    """Brute force, float64, no tolerance: (t, margin) per ray and triangle; margin = the smallest
    barycentric coordinate (< 0: outside), t = inf where the line misses the triangle's plane side."""
    v0, v1, v2 = (vertices[faces[:, k]][None] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0
    o, d = o[:, None], d[:, None]
    p = np.cross(d, e2)
    det = (e1 * p).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        a = o - v0
        u = (a * p).sum(-1) * inv
        q = np.cross(a, e1)
        v = (d * q).sum(-1) * inv
        t = (e2 * q).sum(-1) * inv
    margin = np.minimum(np.minimum(u, v), 1 - u - v)
    t = np.where((t > 0) & np.isfinite(t), t, np.inf)
    return t, np.where(np.isfinite(margin), margin, -np.inf)


def reference_hits(o, d, vertices, faces, eps=1e-4):
    """First face per ray (-1: none) and whether it is certain (no other face within eps of winning)."""
    t, margin = moller_trumbore(o, d, vertices, faces)
    hit_t = np.where(margin >= 0, t, np.inf)
    first = np.where(np.isfinite(hit_t.min(axis=1)), hit_t.argmin(axis=1), -1)
    # Ambiguous: a face near its edge (either way) that is as near as the first hit, or nearer.
    t_first = hit_t.min(axis=1, keepdims=True)
    close = (np.abs(margin) < eps) & (t <= t_first * (1 + eps) + eps)
    return first, ~close.any(axis=1)


def pixel_rays(cam, w, h, s=1):
    """Each ssaa sample's ray, unprojected from the rasteriser's own matrices (not the tracer's code)."""
    inv = np.linalg.inv(cam.projection(w / h) @ cam.view_matrix())
    x = (np.arange(w * s) + 0.5) / (w * s) * 2 - 1
    y = 1 - (np.arange(h * s) + 0.5) / (h * s) * 2
    xx, yy = np.meshgrid(x, y)
    ends = []
    for z in (-1.0, 1.0):
        p = np.stack([xx, yy, np.full_like(xx, z), np.ones_like(xx)], axis=-1) @ inv.T
        ends.append(p[..., :3] / p[..., 3:])
    d = ends[1] - ends[0]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return np.broadcast_to(cam.eye(), d.shape).reshape(-1, 3), d.reshape(-1, 3)


# -- the lens ------------------------------------------------------------------------------------------

def check_inverted(image, ids, backdrop):
    """Centre row: the drop shows the right (blue) half on its left and the left (red) half on its right;
    every pixel no primary ray of the drop reached is the backdrop, exactly (but for the ring next to
    the silhouette, which adaptive anti-aliasing blends with the drop)."""
    hit = ids >= 0
    near = hit.copy()
    near[1:] |= hit[:-1]
    near[:-1] |= hit[1:]
    near[:, 1:] |= hit[:, :-1]
    near[:, :-1] |= hit[:, 1:]
    outside = ~near
    assert np.array_equal(image[outside], backdrop[outside])
    row = image.shape[0] // 2
    xs = np.nonzero(ids[row] >= 0)[0]
    x0, width = xs.min(), xs.max() - xs.min() + 1
    left = image[row, x0 + int(0.15 * width):x0 + int(0.4 * width)].astype(int)
    right = image[row, x0 + int(0.6 * width):x0 + int(0.85 * width)].astype(int)
    assert np.all(left[:, 2] > left[:, 0] + 60), left
    assert np.all(right[:, 0] > right[:, 2] + 60), right
    # and the backdrop itself is red on the left, blue on the right
    assert backdrop[row, 2, 0] > backdrop[row, 2, 2] + 100 and backdrop[row, -3, 2] > backdrop[row, -3, 0] + 100


def test_a_drop_is_a_lens_that_inverts_the_backdrop(r64):
    v, f = sphere(3)
    cam = camera(v)
    backdrop = r64.render(*EMPTY, cam, shading="glass", backdrop="split")
    image = r64.render(v, f, cam, shading="glass", backdrop="split")
    check_inverted(image, r64.triangle_ids(), backdrop)


def test_an_environment_image_is_inverted_too(r64, tmp_path):
    path = tmp_path / "halves.png"
    halves = np.zeros((8, 32, 3), np.uint8)
    halves[:, :16], halves[:, 16:] = (230, 30, 25), (25, 55, 230)        # left red, right blue
    iio.imwrite(path, halves)
    v, f = sphere(3)
    cam = camera(v, azimuth=-70, elevation=35)
    backdrop = r64.render(*EMPTY, cam, shading="glass", backdrop="image", environment=str(path))
    image = r64.render(v, f, cam, shading="glass", backdrop="image", environment=str(path))
    check_inverted(image, r64.triangle_ids(), backdrop)


@pytest.mark.parametrize("backdrop", ["checker", "sky"])
def test_ior_one_makes_the_drop_invisible(r64, backdrop):
    v, f = sphere(3)
    cam = camera(v)
    plain = r64.render(*EMPTY, cam, shading="glass", backdrop=backdrop)
    image = r64.render(v, f, cam, shading="glass", backdrop=backdrop, ior=1.0)
    ids = r64.triangle_ids()
    check = (ids >= 0) & ~near_edge_or_silhouette(ids) & ~pattern_edges(plain)
    assert check.sum() > 300
    assert np.abs(image.astype(int) - plain)[check].max() <= 2


@pytest.mark.parametrize("backdrop, ior", [("checker", 1.33), ("sky", 1.33), ("checker", 2.4), ("sky", 2.4)])
def test_no_pixel_is_brighter_than_the_backdrop(r64, backdrop, ior):
    v, f = lumpy()
    cam = camera(v)
    plain = r64.render(*EMPTY, cam, shading="glass", backdrop=backdrop)
    image = r64.render(v, f, cam, shading="glass", backdrop=backdrop, ior=ior, bounces=12)
    # The sky is brightest exactly at the horizon, which the plain view's pixel centres straddle:
    # a refracted ray may land on it, one 8-bit step above the brightest pixel the plain view has.
    slack = 1 if backdrop == "sky" else 0
    assert np.all(image.max(axis=(0, 1)).astype(int) <= plain.max(axis=(0, 1)).astype(int) + slack)
    assert (np.abs(image.astype(int) - plain).max(axis=2) > 10).sum() > 300      # the drop does show


def test_tint_is_what_is_left_after_one_radius(r64):
    """Beer-Lambert at ior 1 (straight rays): transmittance = tint ** (path length / radius), with the
    radius of the sphere of the drop's volume and the tint in linear light."""
    v, f = sphere(3)
    v = v * 1.7                                    # units must not matter: the tint is per radius
    cam = camera(v)
    tint = np.array([0.45, 0.8, 1.0])
    plain = r64.render(*EMPTY, cam, shading="glass", backdrop="sky")
    image = r64.render(v, f, cam, shading="glass", backdrop="sky", ior=1.0, tint=tuple(tint))
    o, d = pixel_rays(cam, 64, 64)
    t, margin = moller_trumbore(o, d, v, f)
    t = np.where(margin >= 0, t, np.inf)
    t.sort(axis=1)
    with np.errstate(invalid="ignore"):
        length = (t[:, 1] - t[:, 0]).reshape(64, 64)     # chord through the drop (nan: missed)
    volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    radius = (3 * volume / (4 * math.pi)) ** (1 / 3)
    ids = r64.triangle_ids()
    check = np.isfinite(length) & (length > 1.0 * radius) & ~near_edge_or_silhouette(ids) & ~pattern_edges(plain)
    assert check.sum() > 200
    expected = to_linear(plain[check] / 255) * to_linear(tint) ** (length[check][:, None] / radius)
    got = to_linear(image[check] / 255)
    assert np.abs(got - expected).max() < 0.012
    assert np.array_equal(image[ids < 0], plain[ids < 0])


# -- the hierarchy ------------------------------------------------------------------------------------------

def test_refitted_hierarchy_gives_the_rebuilt_image():
    v, f = meshes.uv_sphere(8, 8)
    c = model.normalised(v, f)
    sim = tifluid.Simulation(v, f, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp)
    try:
        cam = camera(v)
        with Renderer(64, 64) as refit:
            refit.render(v, f, cam, shading="glass")
            sim.step(50)
            moved = sim.vertices
            assert np.abs(moved - v).max() > 0.05
            a = refit.render(moved, f, cam, shading="glass")
            assert refit._glass.builds == 1                     # refitted, not rebuilt
            with Renderer(64, 64) as fresh:
                b = fresh.render(moved, f, cam, shading="glass")
                assert fresh._glass.builds == 1
            assert a.tobytes() == b.tobytes()
            # new faces: built again
            refit.render(*sphere(1), cam, shading="glass")
            assert refit._glass.builds == 2
    finally:
        sim.close()


def test_first_hits_equal_a_brute_force_reference():
    v, f = lumpy()
    rng = np.random.default_rng(3)
    n = 3000
    o = rng.uniform(-1.6, 1.6, (n, 3))           # outside, inside, and in between the two spheres
    d = rng.uniform(-0.8, 0.8, (n, 3)) - o        # towards the drop, mostly
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    with glass.Glass(16, 16) as g:
        g.update(v, f)
        ids, t = g.first_hits(o, d)
    ref, sure = reference_hits(o, d, v, f)
    assert sure.mean() > 0.97 and (ref >= 0).mean() > 0.8
    assert np.array_equal(ids[sure], ref[sure])
    t_ref, _ = moller_trumbore(o, d, v, f)
    hit = sure & (ref >= 0)
    assert np.allclose(t[hit], t_ref[hit, ref[hit]], rtol=1e-4, atol=1e-5)
    assert np.all(np.isinf(t[ids < 0]))


def test_primary_rays_hit_what_the_reference_and_the_rasteriser_see(r64):
    v, f = lumpy()
    cam = camera(v, azimuth=55, elevation=-25)
    r64.render(v, f, cam, shading="glass")
    ids = r64.triangle_ids()
    ref, sure = reference_hits(*pixel_rays(cam, 64, 64), v, f)
    ref, sure = ref.reshape(64, 64), sure.reshape(64, 64)
    assert sure.mean() > 0.97 and (ref >= 0).sum() > 1000
    assert np.array_equal(ids[sure], ref[sure])
    # Silhouettes line up with the rasteriser's (away from its triangle edges).
    r64.render(v, f, cam, shading="flat")
    raster = r64.triangle_ids()
    h, w = raster.shape
    pad = np.pad(raster, 1, constant_values=-2)
    interior = np.all([pad[dy:dy + h, dx:dx + w] == raster for dy in range(3) for dx in range(3)], axis=0)
    assert interior.sum() > 500
    assert np.array_equal(ids[interior], raster[interior])


def test_escapes_from_a_convex_drop_are_skipped_without_changing_the_image(r64):
    v, f = sphere(3)
    cam = camera(v)
    a = r64.render(v, f, cam, shading="glass", backdrop="sky")
    assert r64._glass._scene.convex[None] == 1
    r64._glass.skip_escapes = False
    try:
        b = r64.render(v, f, cam, shading="glass", backdrop="sky")
    finally:
        r64._glass.skip_escapes = True
    assert np.abs(a.astype(int) - b).max() <= 1
    r64.render(*lumpy(), cam, shading="glass", backdrop="sky")
    assert r64._glass._scene.convex[None] == 0


def test_bvh_layout():
    v, f = lumpy()
    bvh = glass_scene.build_bvh(v, f)
    right, first, count = bvh["right"], bvh["first"], bvh["count"]
    assert sorted(bvh["order"]) == list(range(len(f)))
    leaves = count > 0
    assert count[leaves].max() <= glass_scene.LEAF and np.all(right[leaves] == -1)
    inner = np.nonzero(~leaves)[0]
    assert np.all(right[inner] > inner + 1)            # children after their parent
    assert count.sum() == len(f) and bvh["depth"] < glass_scene.STACK
    # every triangle sits in exactly one leaf
    covered = np.zeros(len(f), int)
    for a, n in zip(first[leaves], count[leaves]):
        covered[a:a + n] += 1
    assert np.all(covered == 1)


# -- through the public API ------------------------------------------------------------------------------

def test_glass_is_a_shading_of_render():
    assert "glass" in SHADINGS
    v, f = sphere(2)
    img = render(v, f, width=48, height=40, shading="glass", ior=1.5, tint=(0.9, 0.95, 1.0), bounces=4,
                 backdrop="checker")
    assert img.shape == (40, 48, 3) and img.dtype == np.uint8
    again = render(v, f, width=48, height=40, shading="glass", ior=1.5, tint=(0.9, 0.95, 1.0), bounces=4,
                   backdrop="checker", wireframe=True)           # wireframe: ignored by glass
    assert img.tobytes() == again.tobytes()
    # the glass options are ignored by the other shadings
    flat = render(v, f, width=48, height=40, shading="flat")
    assert render(v, f, width=48, height=40, shading="flat", ior=2.0, backdrop="sky").tobytes() == flat.tobytes()


def test_ssaa_and_progress(capsys):
    v, f = sphere(2)
    cam = camera(v)
    with Renderer(47, 48, ssaa=2) as r:      # odd: the middle pixel straddles the split
        quiet = r.render(v, f, cam, shading="glass", backdrop="split")
        capsys.readouterr()
        loud = r.render(v, f, cam, shading="glass", backdrop="split", progress=True)
        assert "glass" in capsys.readouterr().err
        assert r.triangle_ids().shape == (96, 94)
    assert quiet.tobytes() == loud.tobytes()
    # supersampling mixes red and blue at the split behind the drop
    row = quiet[2].astype(int)
    assert np.any((row[:, 0] > 60) & (row[:, 2] > 60))


@pytest.mark.parametrize("kwargs, name", [
    ({"ior": 0}, "ior"), ({"ior": "water"}, "ior"), ({"ior": float("nan")}, "ior"),
    ({"tint": (1, 2, 0)}, "tint"), ({"bounces": 0}, "bounces"), ({"bounces": 2.5}, "bounces"),
    ({"backdrop": "stars"}, "backdrop"), ({"backdrop": "image"}, "environment"),
    ({"backdrop": "image", "environment": "/nonexistent/sky.png"}, "environment"),
])
def test_bad_glass_options(kwargs, name):
    with pytest.raises(BadInput, match=name):
        render(*sphere(1), width=32, height=32, shading="glass", **kwargs)


def test_unreadable_environment(tmp_path):
    bad = tmp_path / "sky.png"
    bad.write_text("not an image")
    with pytest.raises(BadInput, match="environment"):
        render(*sphere(1), width=32, height=32, shading="glass", backdrop="image", environment=str(bad))


def test_the_bench_measures_what_a_run_renders():
    """`tifluid bench`'s glass rows use the settings a run's frames get: the Renderer's glass
    defaults (adaptive anti-aliasing on), refining the same pixels."""
    v, f = meshes.octasphere(2)
    from tifluid_bench.bench_glass import benchmark

    (row,) = benchmark([("octasphere(2)", v, f)], size=48, repeat=1, warmup=0)
    with Renderer(48, 48) as r:
        r.render(v, f, shading="glass")
        assert row["adaptive"] is r._glass.adaptive is True and row["ssaa"] == r.ssaa == 1
    assert row["triangles"] == len(f) and row["size"] == "48x48"


def speckles(image, step=48):
    """Pixels brighter or darker than both neighbours along a row or a column by `step` (of 255)."""
    b = image.astype(int).mean(-1)
    c, up, down, left, right = b[1:-1, 1:-1], b[:-2, 1:-1], b[2:, 1:-1], b[1:-1, :-2], b[1:-1, 2:]
    def extreme(a, z):
        return ((c - a > step) & (c - z > step)) | ((a - c > step) & (z - c > step))
    return int((extreme(left, right) | extreme(up, down)).sum())


@pytest.fixture(scope="module")
def checker_drop():
    """The paper's drop over the checker at 160x160: one sample a pixel, adaptive, and 4x4 (16 rays a pixel)."""
    v, f = meshes.normalised(*meshes.octasphere(3), 1.0)
    cam = Camera.framing(v, margin=1.35)
    out = {}
    for key, ssaa, adaptive in (("plain", 1, False), ("adaptive", 1, True), ("reference", 4, False)):
        with glass.Glass(160, 160, ssaa=ssaa, adaptive=adaptive) as g:
            out[key] = g.render(v, f, cam)
            if adaptive:
                out["share"] = g.refined_share()
    return out


def test_adaptive_anti_aliasing_removes_the_speckles(checker_drop):
    plain, adaptive, ref = (checker_drop[k].astype(int) for k in ("plain", "adaptive", "reference"))
    # the reference keeps some: real detail finer than a pixel; what counts is the excess over it
    stray_plain, stray_adaptive = speckles(plain) - speckles(ref), speckles(adaptive) - speckles(ref)
    assert stray_plain > 100 and stray_adaptive < 0.35 * stray_plain
    assert np.abs(adaptive - ref).mean() < 0.8 * np.abs(plain - ref).mean()
    changed = np.abs(adaptive - plain).max(-1) > 0
    assert changed.mean() <= checker_drop["share"] + 1e-9  # only refined pixels change


def test_adaptive_anti_aliasing_refines_few_pixels(checker_drop):
    """The cost: a few percent of the pixels get 9 rays (8 new), so a frame costs well under 2x."""
    assert 0.005 < checker_drop["share"] < 0.08
