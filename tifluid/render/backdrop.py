"""What the ray tracer's rays that leave the drop see (tifluid.render.glass): a plane behind the drop,
facing the camera, checkered, split or showing an image, or a gradient sky by direction alone; and
the image's texels, shared by the Glasses whose images have one size (`texels_of`).
Colours are linear inside the kernels; the image file is display (sRGB)."""
# No `from __future__ import annotations`: Taichi reads kernel annotations as live objects.

import imageio.v3 as iio
import numpy as np

from tifluid.core.errors import BadInput
from tifluid.kernels.runtime import Pool, ti
from tifluid.render.camera import to_linear, vec3_at
from tifluid.render.glass_scene import U_FWD, U_IMG, U_MEAN, U_PLANE, U_PX, U_PY, U_UP

BACKDROPS = ("checker", "sky", "image", "split")     # split: left half red, right half blue (for tests)
CHECKER, SKY, IMAGE, SPLIT = range(4)

PLANE_BEHIND = 2.0    # the backdrop plane is this many camera distances behind the target
CHECKS = 4.0          # checker squares per half height of the view at the plane

CHECKER_COLOURS = (to_linear((0.92, 0.92, 0.88)), to_linear((0.16, 0.19, 0.25)))
SPLIT_COLOURS = (to_linear((0.90, 0.12, 0.10)), to_linear((0.10, 0.22, 0.90)))   # left, right
ZENITH, HORIZON = to_linear((0.28, 0.48, 0.82)), to_linear((0.86, 0.91, 0.97))
GROUND_NEAR, GROUND_FAR = to_linear((0.48, 0.43, 0.36)), to_linear((0.20, 0.17, 0.14))


@ti.data_oriented
class BackdropImage:
    """The texels (linear RGB) of the backdrop images of one size, in their own SNodeTree; `source`
    names the image in them."""

    def __init__(self, rows, cols):
        self.rows, self.cols, self.source = rows, cols, None
        fb = ti.FieldsBuilder()
        self.texels = ti.Vector.field(3, ti.f32)
        fb.dense(ti.ij, (self.rows, self.cols)).place(self.texels)
        self.tree = fb.finalize()

    def destroy(self):
        self.tree.destroy()


def load_image(path) -> np.ndarray:
    """An image file as linear RGB floats (H, W, 3); BadInput if it cannot be read."""
    try:
        a = np.asarray(iio.imread(str(path)))
    except (OSError, ValueError) as e:
        raise BadInput(f"environment: cannot read an image from {path} ({e})") from None
    if a.ndim == 4:                      # an animation: its first frame
        a = a[0]
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[0] == 0 or a.shape[1] == 0 or a.shape[2] not in (1, 2, 3, 4):
        raise BadInput(f"environment: expected an RGB image in {path}, got shape {a.shape}")
    scale = float(np.iinfo(a.dtype).max) if a.dtype.kind in "ui" else 1.0
    rgb = a[:, :, :3] if a.shape[2] >= 3 else np.repeat(a[:, :, :1], 3, axis=2)
    return to_linear(np.clip(rgb.astype(np.float64) / scale, 0.0, 1.0)).astype(np.float32)


_IMAGES = Pool(BackdropImage)  # (rows, cols) -> texels
NO_IMAGE = ("none", np.zeros((1, 1, 3), np.float32), np.zeros(3))   # (key, texels, mean): not backdrop 'image'


def texels_of(env) -> BackdropImage:
    """The shared texels of the size of env = (key, linear RGB (H, W, 3), mean colour), holding env's
    image (loaded if another one is there). Glass calls it, and traces with it, inside its frame's lock."""
    key, rgb, _ = env
    with _IMAGES.lock:
        img = _IMAGES.share(rgb.shape[:2])
        if img.source != key:
            img.texels.from_numpy(rgb)
            img.source = key
    return img


# --------------------------------------------------------------------------------------------
# Kernel functions
# --------------------------------------------------------------------------------------------

@ti.func
def sky(s: ti.template(), d):
    """A gradient sky over a darker ground; the horizon runs through the middle of the view."""
    y = d.dot(vec3_at(s.u, U_UP)) * ti.rsqrt(vec3_at(s.u, U_UP).norm_sqr())
    c = ti.math.mix(ti.math.vec3(*HORIZON), ti.math.vec3(*ZENITH), ti.sqrt(ti.max(y, 0.0)))
    if y < 0:
        c = ti.math.mix(ti.math.vec3(*GROUND_NEAR), ti.math.vec3(*GROUND_FAR), ti.sqrt(-y))
    return c


@ti.func
def mirrored(a):
    """Mirror-repeat a coordinate into [0, 1]: the image tiles with no seams."""
    m = a - 2.0 * ti.floor(a * 0.5)
    return 1.0 - ti.abs(1.0 - m)


@ti.func
def texture(s: ti.template(), img: ti.template(), x, y):
    """Bilinear lookup; the image covers the view at the plane (x, y in units of its half height)."""
    u = mirrored((x / s.u[U_IMG] + 1.0) * 0.5) * img.cols - 0.5
    v = mirrored((1.0 - y / s.u[U_IMG + 1]) * 0.5) * img.rows - 0.5
    c0 = ti.math.clamp(ti.cast(ti.floor(u), ti.i32), 0, img.cols - 1)
    r0 = ti.math.clamp(ti.cast(ti.floor(v), ti.i32), 0, img.rows - 1)
    c1, r1 = ti.min(c0 + 1, img.cols - 1), ti.min(r0 + 1, img.rows - 1)
    fu, fv = ti.math.clamp(u - ti.floor(u), 0.0, 1.0), ti.math.clamp(v - ti.floor(v), 0.0, 1.0)
    top = ti.math.mix(img.texels[r0, c0], img.texels[r0, c1], fu)
    bottom = ti.math.mix(img.texels[r1, c0], img.texels[r1, c1], fu)
    return ti.math.mix(top, bottom, fv)


@ti.func
def backdrop(s: ti.template(), img: ti.template(), o, d, mode: ti.template()):
    """What a ray that leaves the drop sees: the sky (by direction alone), or a plane behind the drop
    facing the camera; rays that never reach the plane see its mean colour."""
    c = ti.math.vec3(0.0)
    if ti.static(mode == SKY):
        c = sky(s, d)
    else:
        c = vec3_at(s.u, U_MEAN)
        fwd = vec3_at(s.u, U_FWD)
        towards = d.dot(fwd)
        if towards > 1e-6:
            p = o + (vec3_at(s.u, U_PLANE) - o).dot(fwd) / towards * d
            rel = p - vec3_at(s.u, U_PLANE)
            x, y = rel.dot(vec3_at(s.u, U_PX)), rel.dot(vec3_at(s.u, U_PY))
            if ti.static(mode == CHECKER):
                cell = ti.floor(x * CHECKS) + ti.floor(y * CHECKS)
                c = ti.math.vec3(*CHECKER_COLOURS[0])
                if cell - 2.0 * ti.floor(cell * 0.5) > 0.5:
                    c = ti.math.vec3(*CHECKER_COLOURS[1])
            elif ti.static(mode == SPLIT):
                c = ti.math.vec3(*SPLIT_COLOURS[0]) if x < 0 else ti.math.vec3(*SPLIT_COLOURS[1])
            else:
                c = texture(s, img, x, y)
    return c
