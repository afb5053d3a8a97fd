"""Headless rendering of a triangle mesh: a look-at camera and a small rasteriser in Taichi kernels.

The pipeline, one kernel per stage (like tinyrenderer):

1. `vertex_stage`: smooth vertex normals (area-weighted face normals), the perspective transform
   to screen coordinates, and per-vertex lighting for Gouraud shading.
2. `cover`: per triangle, walk its screen bounding box, test pixel centres with integer edge
   functions (top-left rule) and keep the nearest triangle with one `atomic_min` on a packed
   (depth, triangle id) word: a visibility buffer.
3. `shade`: per pixel, read the triangle id back, recompute barycentrics, light, draw the
   wireframe, box-filter the ssaa samples, gamma-correct through a lookup table and write the
   bytes straight into the numpy image.

Walls (`walls=[(point, normal)]`, tifluid.render.walls) are drawn in `shade`: per sample, the ray
through it meets each wall's checkered square analytically, and the wall shows where the drop's
point is behind its plane (matte, lit by the same light).

Colours given by the caller (mesh colour, background) are display (sRGB) values in 0..1;
lighting and the ssaa average happen in linear light.

`shading="glass"` ray-traces the drop as clear water in front of a backdrop instead (`tifluid.render.glass`):
same camera, same ssaa, its own options (ior, tint, bounces, backdrop, environment, progress).
"""
# No `from __future__ import annotations`: Taichi reads kernel annotations as live objects.


import numpy as np

from tifluid.render import walls as walls_render
from tifluid.kernels.runtime import Pool, current_arch, init, ti
from tifluid.render.camera import (LUT_SIZE, Camera, check_colour, check_mesh, fitted_camera, gamma_lut,
                                   to_linear, unit, unit_vector, vec3_at)
from tifluid.config.arguments import check_image_size
from tifluid.core.errors import BadInput
from tifluid.io import files as fileio, mesh_files
from tifluid.io.frames import write_png

SHADINGS = ("flat", "gouraud", "phong", "glass")   # glass: ray traced (tifluid.render.glass)

WATER = (0.22, 0.52, 0.86)                      # default droplet colour
BACKGROUND = ((0.97, 0.98, 1.0), (0.78, 0.83, 0.89))  # vertical gradient, top to bottom
LINE = (0.04, 0.06, 0.10)                       # wireframe colour

# Lighting constants (linear light).
AMBIENT = 0.16
SPECULAR = 0.55
SHININESS = 32                # an integer exponent compiles to a few multiplies, not powf
LINE_ALPHA = 0.9

SUB = 8                       # sub-pixel bits of the fixed-point screen coordinates
ONE = 1 << SUB
HALF = ONE // 2
GUARD = float(1 << 21)        # |screen coord| limit in pixels, so i64 edge functions never overflow
EMPTY = 0xFFFFFFFFFFFFFFFF    # visibility word of a pixel no triangle covers

# Per-frame constants live in one small f32 field ("uniforms"), uploaded by `vertex_stage`:
# a kernel's matrix and vector arguments cost far more to pass than the kernels take to run.
# The eye and the ray through the image (as glass's) are for the walls (tifluid.render.walls).
U_MVP, U_LIGHT, U_HALF, U_ALBEDO, U_BG_TOP, U_BG_BOTTOM, U_LINE = 0, 16, 19, 22, 25, 28, 31
U_EYE, U_RIGHT, U_UP, U_FWD, U_WALLS = 34, 37, 40, 43, 46
N_UNIFORMS = U_WALLS + walls_render.N_WALL_UNIFORMS

vec2i = ti.types.vector(2, ti.i64)


# --------------------------------------------------------------------------------------------
# Camera
# --------------------------------------------------------------------------------------------

@ti.func
def edge(a, b, p):
    """Twice the signed area of (a, b, p); positive when p is inside a front-facing triangle's edge a->b
    (screen y points down, so counter-clockwise on screen means clockwise in these coordinates)."""
    return (b[1] - a[1]) * (p[0] - a[0]) - (b[0] - a[0]) * (p[1] - a[1])


@ti.func
def owns_edge(a, b):
    """Top-left rule: a pixel centre exactly on edge a->b belongs to this triangle iff it would be inside
    after nudging it by (eps, eps^2). The neighbour sees the edge reversed, so exactly one owns it."""
    d = b - a
    return (d[1] > 0) or (d[1] == 0 and d[0] < 0)


@ti.func
def first_centre(lo):
    """First pixel index whose centre (i + 1/2) is >= lo (fixed point)."""
    i = 0
    if lo > HALF:
        i = ti.i32((lo - HALF + ONE - 1) // ONE)
    return i


@ti.func
def last_centre(hi):
    """Last pixel index whose centre is <= hi (fixed point); -1 if none."""
    i = -1
    if hi >= HALF:
        i = ti.i32((hi - HALF) // ONE)
    return i


@ti.func
def depth_key(inv_w, tri):
    """Visibility word: nearer (larger 1/w) sorts lower; ties go to the lower triangle id.
    The bits of a positive float sort like the float itself."""
    depth_bits = ti.u32(0xFFFFFFFF) - ti.bit_cast(ti.f32(inv_w), ti.u32)
    return (ti.u64(depth_bits) << ti.u64(32)) | ti.u64(tri)


@ti.func
def lit(albedo, n, light, half):
    """Ambient + Lambert + Blinn-Phong highlight from one white directional light.
    `half` is Blinn's half vector between the light and the view direction."""
    diffuse = ti.max(n.dot(light), 0.0)
    spec = 0.0
    if diffuse > 0:
        spec = ti.max(n.dot(half), 0.0) ** SHININESS
    return albedo * (AMBIENT + (1.0 - AMBIENT) * diffuse) + SPECULAR * spec


@ti.func
def transform(u: ti.template(), p):
    """Clip coordinates: the model-view-projection matrix (row-major in u) times (p, 1)."""
    q = ti.math.vec4(p, 1.0)
    clip = ti.math.vec4(0.0)
    for r in ti.static(range(4)):
        clip[r] = ti.math.vec4(u[U_MVP + 4 * r], u[U_MVP + 4 * r + 1], u[U_MVP + 4 * r + 2],
                               u[U_MVP + 4 * r + 3]).dot(q)
    return clip


FLAT, GOURAUD, PHONG = 0, 1, 2


@ti.data_oriented
class _Buffers:
    """The fields the Renderers of one image size share, in one SNodeTree: each frame's scratch and
    the visibility buffer of the last frame drawn (a Renderer whose frame it held keeps a copy when
    another draws: `Renderer.triangle_ids`). Replaced as a whole when a bigger mesh comes (the
    kernels then compile again, once)."""

    def __init__(self, width, height, ssaa, max_vertices, max_triangles):
        self.width, self.height, self.ssaa = width, height, ssaa
        self.max_vertices, self.max_triangles = max_vertices, max_triangles
        fb = ti.FieldsBuilder()
        self.pos = ti.Vector.field(3, ti.f32)        # world position
        self.normal = ti.Vector.field(3, ti.f32)     # smooth vertex normal
        self.vcol = ti.Vector.field(3, ti.f32)       # Gouraud vertex colour (linear)
        self.scr = ti.Vector.field(2, ti.i64)        # screen position, fixed point (SUB bits)
        self.inv_w = ti.field(ti.f32)                # 1/w; 0 marks a vertex behind the camera
        fb.dense(ti.i, max_vertices).place(self.pos, self.normal, self.vcol, self.scr, self.inv_w)
        self.tri = ti.Vector.field(3, ti.i32)
        fb.dense(ti.i, max_triangles).place(self.tri)
        self.u = ti.field(ti.f32)
        fb.dense(ti.i, N_UNIFORMS).place(self.u)
        self.vbuf = ti.field(ti.u64)                 # visibility buffer, one word per ssaa sample
        fb.dense(ti.ij, (height * ssaa, width * ssaa)).place(self.vbuf)
        self.tree = fb.finalize()
        self.vbuf.to_numpy()  # its copy kernel compiles with the set, not at the first hand-over (Renderer._keep)

    @ti.kernel
    def vertex_stage(self, verts: ti.types.ndarray(dtype=ti.f32, ndim=1),
                     faces: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     uniforms: ti.types.ndarray(dtype=ti.f32, ndim=1),
                     gouraud: ti.template()):
        """`verts` (N, 3) and `faces` (F, 3) come flattened: 1-D indexing is much cheaper in Taichi.
        `gouraud` (like shade's mode, wire and walls) is a compile-time choice: each kernel compiles
        only the branch a frame uses, which keeps Taichi's per-process front end short."""
        n_verts = verts.shape[0] // 3
        n_faces = faces.shape[0] // 3
        for k in range(N_UNIFORMS):
            self.u[k] = uniforms[k]
        for v in range(n_verts):
            self.pos[v] = ti.math.vec3(verts[3 * v], verts[3 * v + 1], verts[3 * v + 2])
            self.normal[v] = ti.math.vec3(0.0)
        for f in range(n_faces):
            self.tri[f] = ti.math.ivec3(faces[3 * f], faces[3 * f + 1], faces[3 * f + 2])
        # Serial, so the float sums run in one fixed order: same mesh, same bytes, every time.
        # (Also faster than parallel float atomics fighting over shared vertices.)
        ti.loop_config(serialize=True)
        for f in range(n_faces):
            i, j, k = self.tri[f]
            # |cross| is twice the area: summing raw cross products weights faces by area.
            n = (self.pos[j] - self.pos[i]).cross(self.pos[k] - self.pos[i])
            self.normal[i] += n
            self.normal[j] += n
            self.normal[k] += n
        sw = ti.cast(self.width * self.ssaa, ti.f32)
        sh = ti.cast(self.height * self.ssaa, ti.f32)
        for v in range(n_verts):
            n = unit(self.normal[v])
            self.normal[v] = n
            p = self.pos[v]
            clip = transform(self.u, p)
            inv_w = 0.0
            sx = 0.0
            sy = 0.0
            if clip.z > -clip.w:              # in front of the near plane
                inv_w = 1.0 / clip.w
                sx = (clip.x * inv_w * 0.5 + 0.5) * sw
                sy = (0.5 - clip.y * inv_w * 0.5) * sh     # row 0 at the top
                if ti.abs(sx) > GUARD or ti.abs(sy) > GUARD:
                    inv_w = 0.0
            self.inv_w[v] = inv_w
            self.scr[v] = vec2i(ti.round(sx * ONE, ti.i64), ti.round(sy * ONE, ti.i64))
            if ti.static(gouraud):
                self.vcol[v] = lit(vec3_at(self.u, U_ALBEDO), n, vec3_at(self.u, U_LIGHT),
                                   vec3_at(self.u, U_HALF))
        for y, x in self.vbuf:
            self.vbuf[y, x] = ti.u64(EMPTY)

    @ti.kernel
    def cover(self, n_faces: ti.i32):
        w_max = self.width * self.ssaa - 1
        h_max = self.height * self.ssaa - 1
        for f in range(n_faces):
            i, j, k = self.tri[f]
            iw = ti.math.vec3(self.inv_w[i], self.inv_w[j], self.inv_w[k])
            a, b, c = self.scr[i], self.scr[j], self.scr[k]
            area = edge(a, b, c)
            # Skip back faces (hidden on a closed mesh), degenerate ones and any behind the camera.
            if area > 0 and iw.min() > 0:
                x0 = ti.max(first_centre(ti.min(a[0], b[0], c[0])), 0)
                x1 = ti.min(last_centre(ti.max(a[0], b[0], c[0])), w_max)
                y0 = ti.max(first_centre(ti.min(a[1], b[1], c[1])), 0)
                y1 = ti.min(last_centre(ti.max(a[1], b[1], c[1])), h_max)
                # A pixel on an edge it does not own must be strictly inside: shift by -1 and test >= 0.
                bias0 = 0 if owns_edge(b, c) else -1
                bias1 = 0 if owns_edge(c, a) else -1
                bias2 = 0 if owns_edge(a, b) else -1
                inv_area = 1.0 / ti.f32(area)
                for y in range(y0, y1 + 1):
                    p = vec2i(ti.i64(x0) * ONE + HALF, ti.i64(y) * ONE + HALF)
                    w0 = edge(b, c, p) + bias0
                    w1 = edge(c, a, p) + bias1
                    w2 = edge(a, b, p) + bias2
                    for x in range(x0, x1 + 1):
                        if w0 >= 0 and w1 >= 0 and w2 >= 0:
                            # 1/w is affine in screen space, so plain barycentrics interpolate it.
                            inv_w = (ti.f32(w0) * iw[0] + ti.f32(w1) * iw[1] + ti.f32(w2) * iw[2]) * inv_area
                            ti.atomic_min(self.vbuf[y, x], depth_key(inv_w, f))
                        # Edge functions are linear in x: step by d/dx times one pixel.
                        w0 += (c[1] - b[1]) * ONE
                        w1 += (a[1] - c[1]) * ONE
                        w2 += (b[1] - a[1]) * ONE

    @ti.func
    def sample(self, px, py, mode: ti.template(), wire: ti.template(), walls: ti.template()):
        """Linear colour of the ssaa sample at pixel (px, py) of the visibility buffer, or of a wall in
        front of it (the sample's word is then cleared: `triangle_ids` reports what is visible)."""
        s = ti.static(self.ssaa)
        colour = ti.math.vec3(0.0)
        key = self.vbuf[py, px]
        covered = key != ti.u64(EMPTY)
        f = ti.i32(key & ti.u64(0xFFFFFFFF))
        i, j, k = 0, 0, 0
        a, b, c = ti.math.vec2(0.0), ti.math.vec2(0.0), ti.math.vec2(0.0)
        p = ti.math.vec2(px + 0.5, py + 0.5)
        e, mu = ti.math.vec3(0.0), ti.math.vec3(0.0)
        if covered:
            i, j, k = self.tri[f]
            a = ti.cast(self.scr[i], ti.f32) * (1.0 / ONE)
            b = ti.cast(self.scr[j], ti.f32) * (1.0 / ONE)
            c = ti.cast(self.scr[k], ti.f32) * (1.0 / ONE)
            e = ti.math.vec3(edge(b, c, p), edge(c, a, p), edge(a, b, p))
            # Perspective-correct barycentrics: screen-space weights times 1/w, renormalised.
            mu = e * ti.math.vec3(self.inv_w[i], self.inv_w[j], self.inv_w[k])
            mu *= 1.0 / mu.sum()
        on_wall = False
        if ti.static(walls):
            ray = unit(vec3_at(self.u, U_FWD) + (p.x / (self.width * s) * 2.0 - 1.0) * vec3_at(self.u, U_RIGHT)
                       + (1.0 - p.y / (self.height * s) * 2.0) * vec3_at(self.u, U_UP))
            at = mu[0] * self.pos[i] + mu[1] * self.pos[j] + mu[2] * self.pos[k]    # the drop's point here
            wall = walls_render.in_front(self.u, U_WALLS, vec3_at(self.u, U_EYE), ray, at, covered,
                                         -walls_render.tie(self.u, U_WALLS))
            if wall.k >= 0:     # matte: ambient + Lambert, the light's on the side the camera sees
                n = walls_render.normal_of(self.u, U_WALLS, wall.k, vec3_at(self.u, U_EYE))
                diffuse = ti.max(n.dot(vec3_at(self.u, U_LIGHT)), 0.0)
                colour = walls_render.albedo(wall) * (AMBIENT + (1.0 - AMBIENT) * diffuse)
                self.vbuf[py, px] = ti.u64(EMPTY)
                on_wall = True
        if not covered and not on_wall:
            colour = ti.math.mix(vec3_at(self.u, U_BG_TOP), vec3_at(self.u, U_BG_BOTTOM),
                                 (py + 0.5) * (1.0 / (self.height * s)))
        elif not on_wall:
            if ti.static(mode == GOURAUD):
                colour = mu[0] * self.vcol[i] + mu[1] * self.vcol[j] + mu[2] * self.vcol[k]
            else:
                n = mu[0] * self.normal[i] + mu[1] * self.normal[j] + mu[2] * self.normal[k]
                if ti.static(mode == FLAT):   # the face normal: the same for every pixel of the triangle
                    n = (self.pos[j] - self.pos[i]).cross(self.pos[k] - self.pos[i])
                colour = lit(vec3_at(self.u, U_ALBEDO), unit(n), vec3_at(self.u, U_LIGHT),
                             vec3_at(self.u, U_HALF))
            if ti.static(wire):
                # Distance (in output pixels) to the nearest edge: |edge function| / edge length.
                d = ti.min(ti.abs(e[0]) / (c - b).norm(), ti.abs(e[1]) / (a - c).norm(),
                           ti.abs(e[2]) / (b - a).norm()) * (1.0 / s)
                # Each side of a shared edge paints a 1 px ramp: a ~1 px line in all.
                alpha = LINE_ALPHA * ti.math.clamp(1.0 - d, 0.0, 1.0)
                colour = ti.math.mix(colour, vec3_at(self.u, U_LINE), alpha)
        return colour

    @ti.kernel
    def shade(self, out: ti.types.ndarray(dtype=ti.u8, ndim=1), lut: ti.types.ndarray(dtype=ti.i32, ndim=1),
              mode: ti.template(), wire: ti.template(), walls: ti.template()):
        """`out`: the (H, W, 3) image, flattened (1-D indexing is much cheaper in Taichi); `lut`: linear
        light to sRGB bytes (an argument, not a field: no upload kernel to compile)."""
        s = ti.static(self.ssaa)
        # One flat loop over the pixels: Taichi's CPU backend splits a long range over its threads,
        # but runs a range of a few hundred rows on one thread.
        for pixel in range(self.height * self.width):
            y, x = pixel // self.width, pixel % self.width
            c = ti.math.vec3(0.0)
            for sy, sx in ti.ndrange(s, s):
                c += self.sample(x * s + sx, y * s + sy, mode, wire, walls)
            # Box filter in linear light, then gamma through the table.
            q = ti.math.clamp(c * (1.0 / (s * s)), 0.0, 1.0) * (LUT_SIZE - 1) + 0.5
            for ch in ti.static(range(3)):
                out[pixel * 3 + ch] = ti.u8(lut[ti.i32(q[ch])])

    def destroy(self):
        self.tree.destroy()


_BUFFERS = Pool(_Buffers)  # (width, height, ssaa), room (max_vertices, max_triangles) -> the shared buffers


_LINE_LINEAR = to_linear(LINE)
_LUT = gamma_lut()


# --------------------------------------------------------------------------------------------
# Argument checks
# --------------------------------------------------------------------------------------------

# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------

class Renderer:
    """An offscreen renderer of one image size. Every Renderer of one size draws in the same buffers,
    and so with the same compiled kernels, each into a visibility buffer of its own.

    A mesh bigger than the buffers reallocates them (and recompiles the kernels) once.
    Call `close()` (or use it as a context manager) to free its visibility buffer.
    """

    def __init__(self, width=300, height=300, ssaa=1, max_triangles=81920, max_vertices=None):
        check_image_size(width, height, ssaa)  # before any buffer
        if current_arch() is None:     # never restart a Taichi someone else started
            init("cpu")
        self.width, self.height, self.ssaa = int(width), int(height), int(ssaa)
        max_triangles = max(int(max_triangles), 1)
        max_vertices = max(int(max_vertices or max_triangles // 2 + 2), 1)
        self._layout, self._room = (self.width, self.height, self.ssaa), (max_vertices, max_triangles)
        with _BUFFERS.lock:  # _buf: the shared buffers its last frame used
            self._buf = _BUFFERS.share(self._layout, self._room)
        self._open = True
        self._kept = None        # its last frame's visibility buffer, once another Renderer drew in the buffers
        self._glass = None       # the ray tracer, made on the first glass frame
        self._last = "raster"    # which one drew the last frame (for triangle_ids)

    def _reserve(self, n_vertices, n_faces):
        """Make room for a mesh: ask for 1.5x bigger buffers (and kernels) when it does not fit."""
        max_vertices, max_triangles = self._room
        if n_vertices > max_vertices or n_faces > max_triangles:
            self._room = (max(n_vertices, max_vertices * 3 // 2), max(n_faces, max_triangles * 3 // 2))

    def render(self, vertices, faces, camera=None, shading="phong", wireframe=False,
               background=BACKGROUND, colour=WATER, ior=1.33, tint=(1.0, 1.0, 1.0), bounces=6,
               backdrop="checker", environment=None, progress=False, walls=(), wall_size=walls_render.WALL_SIZE
               ) -> np.ndarray:
        """Render one frame; returns a new uint8 array (height, width, 3).

        ior, tint, bounces, backdrop, environment and progress are for shading="glass" (see
        `tifluid.render.glass.Glass.render`) and ignored by the other shadings; glass ignores wireframe,
        background and colour. walls: (point, normal) pairs, each drawn as a checkered square
        `wall_size` droplet radii from its centre to a side, under the drop (`tifluid.render.walls`)."""
        if not self._open:
            raise BadInput("renderer: already closed")
        if shading not in SHADINGS:
            raise BadInput(f"shading: expected one of {', '.join(SHADINGS)}, got {shading!r}")
        if camera is not None and not isinstance(camera, Camera):
            raise BadInput(f"camera: expected a tifluid.render.Camera or None, got {type(camera).__name__}")
        bg = to_linear(check_colour("background", background, allow_pair=True))
        albedo = to_linear(check_colour("colour", colour, allow_pair=False)[0])
        v, f = check_mesh(vertices, faces)
        if shading == "glass":
            return self._glass_render(v, f, camera, ior, tint, bounces, backdrop, environment, progress, walls,
                                      wall_size)
        squares = walls_render.wall_squares(walls, v, wall_size, f)
        block = walls_render.wall_block(squares)
        self._reserve(len(v), len(f))

        aspect = self.width / self.height
        camera = fitted_camera(camera, v, aspect)
        eye, right, up, forward = camera._look()
        light = unit_vector(-forward + 0.55 * up - 0.35 * right)     # a headlight, raised up and to the left
        # Viewer at infinity (OpenGL's default): one half vector for the whole frame.
        half = unit_vector(light - forward)
        tan_half = np.tan(np.radians(camera.fov) / 2)
        uniforms = np.concatenate([
            (camera.projection(aspect) @ camera.view_matrix()).ravel(),   # U_MVP
            light, half, albedo, bg[0], bg[1], _LINE_LINEAR,   # U_LIGHT ... U_LINE
            eye, right * aspect * tan_half, up * tan_half, forward, block,   # U_EYE ... U_WALLS
        ]).astype(np.float32)
        mode = SHADINGS.index(shading)

        if len(v) == 0:
            v = np.zeros((1, 3), np.float32)
        image = np.empty((self.height, self.width, 3), dtype=np.uint8)
        with _BUFFERS.lock:     # the buffers are the other Renderers' too: one frame at a time
            b = self._buf = _BUFFERS.share(self._layout, self._room)
            _BUFFERS.claim(b, self, Renderer._keep)
            self._kept = None
            b.vertex_stage(v.reshape(-1), f.reshape(-1), uniforms, mode == GOURAUD)
            b.cover(len(f))
            b.shade(image.reshape(-1), _LUT, mode, bool(wireframe), len(squares) > 0)  # into image
        self._last = "raster"
        return image

    def _glass_render(self, v, f, camera, ior, tint, bounces, backdrop, environment, progress, walls, wall_size):
        from tifluid.render import glass

        if self._glass is None:
            self._glass = glass.Glass(self.width, self.height, self.ssaa, max_triangles=self._room[1])
        # Glass.render checks its options and fits the camera itself.
        image = self._glass.render(v, f, camera, ior=ior, tint=tint, bounces=bounces, backdrop=backdrop,
                                   environment=environment, progress=progress, walls=walls, wall_size=wall_size)
        self._last = "glass"
        return image

    def triangle_ids(self) -> np.ndarray:
        """Visible triangle per ssaa sample of the last frame, int64 (H*ssaa, W*ssaa); -1 where empty.
        After a glass frame: the triangle each sample's primary ray hits first."""
        if not self._open:
            raise BadInput("renderer: already closed")
        if self._last == "glass":
            return self._glass.triangle_ids()
        shape = (self.height * self.ssaa, self.width * self.ssaa)
        with _BUFFERS.lock:
            key = self._kept
            if key is None:  # its frame is in the buffers, or it drew none (then nothing is visible)
                owns = self._buf.owner is not None and self._buf.owner[0]() is self
                key = self._buf.vbuf.to_numpy() if owns else np.full(shape, EMPTY, np.uint64)
        key = key.reshape(shape)
        ids = (key & np.uint64(0xFFFFFFFF)).astype(np.int64)
        ids[key == np.uint64(EMPTY)] = -1
        return ids

    def close(self):
        """Free the visibility buffer; the shared buffers, and their compiled kernels, stay for the
        other and the next Renderers of this size."""
        if self._open:
            with _BUFFERS.lock:
                _BUFFERS.release(self._buf, self)
        self._open, self._kept = False, None
        if self._glass is not None:
            self._glass.close()
            self._glass = None

    @staticmethod
    def _keep(renderer, buffers) -> None:
        """Another Renderer draws in the buffers: `renderer` keeps its last frame's visibility buffer."""
        renderer._kept = buffers.vbuf.to_numpy()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


_shared: dict = {}


def render(vertices, faces, camera=None, width=300, height=300, shading="phong", wireframe=False,
           ssaa=1, background=BACKGROUND, colour=WATER, ior=1.33, tint=(1.0, 1.0, 1.0), bounces=6,
           backdrop="checker", environment=None, progress=None, walls=(), wall_size=walls_render.WALL_SIZE
           ) -> np.ndarray:
    """One-off render. Reuses one cached Renderer while the image size stays the same (not thread-safe:
    give each thread, or each long-lived job, its own `Renderer`). The glass options are `Renderer.render`'s; progress=None shows a bar only for a
    large glass frame."""
    check_image_size(width, height, ssaa)
    key = (int(width), int(height), int(ssaa))
    r = _shared.get(key)
    if r is None:
        for old in _shared.values():
            old.close()
        _shared.clear()
        r = _shared[key] = Renderer(*key)
    return r.render(vertices, faces, camera=camera, shading=shading, wireframe=wireframe,
                    background=background, colour=colour, ior=ior, tint=tint, bounces=bounces,
                    backdrop=backdrop, environment=environment, progress=progress, walls=walls, wall_size=wall_size)


def render_file(mesh_path, out_png, **kwargs) -> np.ndarray:
    """Render a mesh file (open ones too) to a PNG, written whole, never over a device, a FIFO or a link."""
    fileio.check_output_path(out_png)
    image = render(*mesh_files.load(mesh_path, closed=False), **kwargs)
    write_png(out_png, image)
    return image


__all__ = ["Camera", "Renderer", "render", "render_file", "write_png", "SHADINGS"]
