"""Ray-traced glass: the droplet as a clear ball of water that refracts a backdrop.

The paper's first item of future work, "a ray-tracing shader to add refraction and transparency".
A deterministic Whitted tracer in Taichi kernels, one short function per stage:

1. `build_bvh` (numpy, once per topology; in tifluid.render.glass_scene with the refit and the hit test): a bounding volume hierarchy, top down by the surface area
   heuristic, flattened depth first: a node's left child is the next node, `right` names the other
   one, and a leaf holds `count` triangles from `first` (triangles are kept in leaf order).
2. `upload`, `refit` (every frame): smooth vertex normals, the drop's volume, whether it is convex,
   the triangles in leaf order, then the node boxes bottom-up. The mesh deforms but its faces stay
   the same, so the tree is refitted, not rebuilt.
3. `trace`: per pixel, ssaa primary rays of the rasteriser's camera (`primary`); each ray's tree of
   reflections and refractions walked on a small fixed stack (`radiance`): the closest hit
   (`closest`), Fresnel's split at the surface (`fresnel`, Snell's law, total internal reflection),
   Beer-Lambert absorption inside; every ray that leaves the drop sees the `backdrop`
   (tifluid.render.backdrop; a ray that leaves a convex drop is not even traced: it cannot meet the
   drop again).
4. `refine` (adaptive anti-aliasing, on by default): a pixel on the silhouette (hit next to miss)
   or differing from a neighbour by more than CONTRAST (in display brightness) is traced again
   with REFINE x REFINE samples on a regular grid. That removes the single-sample speckles of
   the checker refracted near the rim and smooths the silhouette, on the few percent of
   pixels that need it, instead of ssaa 2's four rays for every pixel.

Walls (`walls=[(point, normal)]`, tifluid.render.walls) are opaque checkered squares that end the rays
meeting them, through the water or not: the drop refracts and reflects them. The backdrop and the
walls are the only light, so no pixel is brighter than their brightest colour.
Colours are linear inside the kernels; tint and the environment image are display (sRGB) values.

All the Glasses of one image size trace in one set of fields (`runtime.Pool`: the kernels compile
once however many are alive); each keeps its last frame's face ids and colours as its own ndarrays.
"""
# No `from __future__ import annotations`: Taichi reads kernel annotations as live objects.

import math
import os
import sys

import numpy as np
from tqdm import tqdm

from tifluid.kernels.runtime import Pool, current_arch, init, ti
from tifluid.render.camera import LUT_SIZE, Camera, check_colour, check_mesh, fitted_camera, to_linear, unit, vec3_at
from tifluid.core.errors import BadInput
from tifluid.render.glass_scene import INF, N_UNIFORMS, U_EYE, U_FWD, U_IOR, U_OFFSET, U_RIGHT, U_TINT, U_UP, U_WALLS, Hit, GlassFields, build_bvh, closest, opposite_vertices, refit, set_topology, upload
from tifluid.render.walls import WALL_SIZE, albedo, in_front, tie, wall_block, wall_squares
from tifluid.render.backdrop import BACKDROPS, CHECKER, CHECKER_COLOURS, HORIZON, IMAGE, NO_IMAGE, PLANE_BEHIND, SKY, SPLIT, SPLIT_COLOURS, backdrop, load_image, texels_of

RAYS = 8              # ray-tree stack: depth first it holds at most `bounces` + 1 rays, most far fewer
MIN_WEIGHT = 1.0 / 512  # a branch carrying less light than this is dropped

OFFSET = 1e-4         # secondary rays start this far (times the camera distance) off the surface
REFINE = 3            # an adaptive pixel gets REFINE x REFINE samples
CONTRAST = 0.12       # neighbours this far apart in sqrt(linear) brightness (about display space) refine
PROGRESS_SAMPLES = 2_000_000   # `progress=None` shows a bar from this many samples (about 1 s on 2 cores)

Light = ti.types.struct(colour=ti.math.vec3, face=ti.i32)         # face: the primary ray's face id
# Each Glass's own results of its last frame (kernel arguments; the rest of its fields are shared):
FaceIds = ti.types.ndarray(dtype=ti.i32, ndim=2)        # face hit first per ssaa sample (-1: none)
Colours = ti.types.ndarray(dtype=ti.math.vec3, ndim=2)  # first-pass colour per pixel (linear), for `refine`


# --------------------------------------------------------------------------------------------
# Shading: surface events and the ray tree
# --------------------------------------------------------------------------------------------

@ti.func
def fresnel(cos_i, cos_t, eta):
    """Unpolarised Fresnel reflectance; eta = n_incident / n_transmitted (exactly 0 when eta = 1)."""
    rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    return 0.5 * (rs * rs + rp * rp)


@ti.func
def radiance(s: ti.template(), img: ti.template(), eye, view, mode: ti.template(), bounces):
    """Light arriving at `eye` from direction -`view`: the ray tree of reflections and refractions, depth first
    on a fixed stack. Each surface event splits a ray's weight into Fresnel's R (reflected) and 1 - R
    (refracted); inside the drop a ray loses exp(-sigma * length); a ray that misses the drop adds its
    weight times the backdrop. A path ends after `bounces` events or once its weight is negligible."""
    colour = ti.math.vec3(0.0)
    face = -1
    ro = ti.Matrix.zero(ti.f32, RAYS, 3)
    rd = ti.Matrix.zero(ti.f32, RAYS, 3)
    rw = ti.Matrix.zero(ti.f32, RAYS, 3)
    depth = ti.Vector([0] * RAYS, ti.i32)
    leaves = ti.Vector([0] * RAYS, ti.i32)       # 1: the ray left a convex drop, it cannot meet it again
    for m in ti.static(range(3)):
        ro[0, m], rd[0, m], rw[0, m] = eye[m], view[m], 1.0
    n = 1
    ior, offset = s.u[U_IOR], s.u[U_OFFSET]
    while n > 0:
        n -= 1
        o = ti.math.vec3(ro[n, 0], ro[n, 1], ro[n, 2])
        d = ti.math.vec3(rd[n, 0], rd[n, 1], rd[n, 2])
        w = ti.math.vec3(rw[n, 0], rw[n, 1], rw[n, 2])
        level = depth[n]
        h = Hit(t=INF, u=0.0, v=0.0, k=-1)
        if not leaves[n]:
            h = closest(s, o, d)
        # A wall before the drop (or on its base: ties go to the wall) ends the ray: opaque, like the backdrop.
        wall = in_front(s.u, U_WALLS, o, d, o + h.t * d, h.k >= 0, tie(s.u, U_WALLS))
        if level == 0 and h.k >= 0 and wall.k < 0:
            face = s.face_id[h.k]
        if wall.k >= 0:
            if h.k >= 0 and d.dot(s.e1[h.k].cross(s.e2[h.k])) * s.orient[None] > 0:   # seen through the water
                w *= ti.exp(-s.sigma[None] * wall.t)
            colour += w * albedo(wall)
        elif h.k < 0:
            colour += w * backdrop(s, img, o, d, mode)
        elif level < bounces:
            k = h.k
            i, j, l = s.leaf_tri[k]
            p = s.v0[k] + h.u * s.e1[k] + h.v * s.e2[k]
            ng = unit(s.e1[k].cross(s.e2[k])) * s.orient[None]            # outward, geometric
            ns = unit((1.0 - h.u - h.v) * s.normal[i] + h.u * s.normal[j] + h.v * s.normal[l])
            inside = d.dot(ng) > 0
            if inside:
                w *= ti.exp(-s.sigma[None] * h.t)                           # Beer-Lambert
            # The normal facing the ray (the geometric one where the smooth one turns away).
            nf = -ns if inside else ns
            if d.dot(nf) >= 0:
                nf = -ng if inside else ng
            eta = ior if inside else 1.0 / ior                             # n_from / n_to
            cos_i = -d.dot(nf)
            sin2_t = eta * eta * (1.0 - cos_i * cos_i)                     # Snell
            r = 1.0                                                        # total internal reflection
            t_dir = d
            if sin2_t < 1.0:
                cos_t = ti.sqrt(1.0 - sin2_t)
                r = fresnel(cos_i, cos_t, eta)
                t_dir = unit(eta * d + (eta * cos_i - cos_t) * nf)
            r_dir = unit(d + 2.0 * cos_i * nf)
            for branch in ti.static(range(2)):
                bw, bo, bd = w * (1.0 - r), p - offset * nf, t_dir     # refracted: through the surface
                if ti.static(branch == 1):
                    bw, bo, bd = w * r, p + offset * nf, r_dir         # reflected: back off it
                if bw.max() >= MIN_WEIGHT and n < RAYS:
                    for m in ti.static(range(3)):
                        ro[n, m], rd[n, m], rw[n, m] = bo[m], bd[m], bw[m]
                    depth[n] = level + 1
                    leaves[n] = s.convex[None] and bd.dot(ng) > 0
                    n += 1
    return Light(colour=colour, face=face)


@ti.func
def through(s: ti.template(), fx, fy):
    """The direction through the image point (fx, fy) in pixels (0, 0: the top left corner): the
    rasteriser's projection inverted."""
    ndc_x = fx / s.width * 2.0 - 1.0
    ndc_y = 1.0 - fy / s.height * 2.0                # row 0 at the top
    return unit(vec3_at(s.u, U_FWD) + ndc_x * vec3_at(s.u, U_RIGHT) + ndc_y * vec3_at(s.u, U_UP))


@ti.func
def primary(s: ti.template(), px, py):
    """The direction through the centre of ssaa sample (px, py)."""
    return through(s, (px + 0.5) / s.ssaa, (py + 0.5) / s.ssaa)


@ti.func
def display(s: ti.template(), c, out: ti.template(), y, x):
    q = ti.math.clamp(c, 0.0, 1.0) * (LUT_SIZE - 1) + 0.5
    for ch in ti.static(range(3)):
        out[(y * s.width + x) * 3 + ch] = ti.u8(s.lut[ti.i32(q[ch])])


@ti.kernel
def trace(s: ti.template(), img: ti.template(), out: ti.types.ndarray(dtype=ti.u8, ndim=1), ids: FaceIds,
          lin: Colours, y0: ti.i32, y1: ti.i32, mode: ti.template(), bounces: ti.i32):
    """Rows y0..y1 of the (H, W, 3) image `out` (flattened): ssaa box filter in linear light, then gamma."""
    ss = ti.static(s.ssaa)
    for y, x in ti.ndrange((y0, y1), s.width):
        c = ti.math.vec3(0.0)
        for sy, sx in ti.ndrange(ss, ss):
            px, py = x * ss + sx, y * ss + sy
            light = radiance(s, img, vec3_at(s.u, U_EYE), primary(s, px, py), mode, bounces)
            ids[py, px] = light.face
            c += light.colour
        lin[y, x] = c * (1.0 / (ss * ss))
        display(s, lin[y, x], out, y, x)


@ti.func
def needs_refining(s: ti.template(), ids: ti.template(), lin: ti.template(), y, x) -> ti.i32:
    """On the silhouette (the drop hit here, missed next door), or a speckle: brighter or darker
    than both neighbours along a row or a column by more than CONTRAST (a detail thinner than a
    pixel, which one sample catches or misses by chance). Plain edges between two areas are not
    refined: they are steps, not speckles."""
    ss = ti.static(s.ssaa)
    here = ids[y * ss, x * ss] >= 0
    bright = ti.sqrt(ti.max(lin[y, x], 0.0))
    flag = 0
    for k in ti.static(range(2)):
        dy, dx = ti.static((0, 1)[k]), ti.static((1, 0)[k])
        ay, ax, by, bx = y - dy, x - dx, y + dy, x + dx
        if 0 <= ay and 0 <= ax and by < s.height and bx < s.width:
            if (ids[ay * ss, ax * ss] >= 0) != here or (ids[by * ss, bx * ss] >= 0) != here:
                flag = 1
            da = bright - ti.sqrt(ti.max(lin[ay, ax], 0.0))
            db = bright - ti.sqrt(ti.max(lin[by, bx], 0.0))
            if ((da > CONTRAST) & (db > CONTRAST)).any() or ((da < -CONTRAST) & (db < -CONTRAST)).any():
                flag = 1
    return flag


@ti.kernel
def refine(s: ti.template(), img: ti.template(), out: ti.types.ndarray(dtype=ti.u8, ndim=1), ids: FaceIds,
           lin: Colours, y0: ti.i32, y1: ti.i32, mode: ti.template(), bounces: ti.i32):
    """Rows y0..y1 again: each pixel `needs_refining` picks becomes the mean of REFINE x REFINE rays
    on a regular grid over it (the first pass's colours are only read, so the order is free)."""
    n = ti.static(REFINE)
    for y, x in ti.ndrange((y0, y1), s.width):
        if needs_refining(s, ids, lin, y, x):
            c = ti.math.vec3(0.0)
            for sy, sx in ti.ndrange(n, n):
                if ti.static(s.ssaa == 1 and n % 2 == 1) and sy == n // 2 and sx == n // 2:
                    c += lin[y, x]  # the pixel's centre: the first pass traced this very ray
                else:
                    d = through(s, x + (sx + 0.5) / n, y + (sy + 0.5) / n)
                    c += radiance(s, img, vec3_at(s.u, U_EYE), d, mode, bounces).colour
            display(s, c * (1.0 / (n * n)), out, y, x)


@ti.kernel
def refined_share(s: ti.template(), ids: FaceIds, lin: Colours) -> ti.f32:
    """The share of pixels `refine` traces again (for tests and the bench)."""
    count = 0
    for y, x in ti.ndrange(s.height, s.width):
        count += needs_refining(s, ids, lin, y, x)
    return count / (s.width * s.height)


@ti.kernel
def hits(s: ti.template(), o: ti.types.ndarray(dtype=ti.f32, ndim=1), d: ti.types.ndarray(dtype=ti.f32, ndim=1),
         face: ti.types.ndarray(dtype=ti.i32, ndim=1), t: ti.types.ndarray(dtype=ti.f32, ndim=1)):
    for r in range(face.shape[0]):
        h = closest(s, ti.math.vec3(o[3 * r], o[3 * r + 1], o[3 * r + 2]),
                    ti.math.vec3(d[3 * r], d[3 * r + 1], d[3 * r + 2]))
        face[r] = s.face_id[ti.max(h.k, 0)] if h.k >= 0 else -1
        t[r] = h.t


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------

def check_options(ior, tint, bounces, backdrop, environment):
    """BadInput for a bad glass option; returns them cleaned: (ior, linear tint, bounces, mode, environment)."""
    if isinstance(ior, bool) or not isinstance(ior, (int, float, np.number)) or not math.isfinite(ior) or ior <= 0:
        raise BadInput(f"ior: expected a positive finite number (water 1.33), got {ior!r}")
    tint = to_linear(check_colour("tint", tint, allow_pair=False)[0])
    if isinstance(bounces, bool) or not isinstance(bounces, (int, np.integer)) or not 1 <= bounces <= 64:
        raise BadInput(f"bounces: expected an integer in 1..64, got {bounces!r}")
    if backdrop not in BACKDROPS:
        raise BadInput(f"backdrop: expected one of {', '.join(BACKDROPS)}, got {backdrop!r}")
    if backdrop == "image":
        if not environment:
            raise BadInput("environment: backdrop 'image' needs an image file")
        if not os.path.isfile(environment):
            raise BadInput(f"environment: image file not found: {environment}")
    return float(ior), tint, int(bounces), BACKDROPS.index(backdrop), environment


_SCENES = Pool(GlassFields)  # (width, height, ssaa), room (max_vertices, max_triangles) -> the shared scene


class Glass:
    """A ray tracer of one image size; keeps its BVH between frames and refits it while the faces
    stay the same. Every Glass of one size traces in the same fields (and so the same compiled
    kernels); a Glass whose mesh another one replaced there loads its own again (BVH, vertices and
    refit: no rebuild). `close()` (or a with block) frees what is its own."""

    def __init__(self, width=300, height=300, ssaa=1, max_triangles=81920, max_vertices=None, adaptive=True):
        if current_arch() is None:     # never restart a Taichi someone else started
            init("cpu")
        self.width, self.height, self.ssaa = int(width), int(height), int(ssaa)
        self.adaptive = bool(adaptive)  # `refine` the silhouette and contrast steps (see the module notes)
        max_triangles = max(int(max_triangles), 1)
        self._layout = (self.width, self.height, self.ssaa)
        self._room = (max(int(max_vertices or max_triangles // 2 + 2), 1), max_triangles)
        self._ids = ti.ndarray(ti.i32, (self.height * self.ssaa, self.width * self.ssaa))
        self._lin = ti.ndarray(ti.math.vec3, (self.height, self.width))
        with _SCENES.lock:
            self._scene = _SCENES.share(self._layout, self._room)   # the fields of its last use
        self._faces = None            # the topology the BVH was built for
        self._topology = self._mesh = None  # set_topology's and upload's arguments: the BVH and the last mesh
        self._env = NO_IMAGE          # the last image of backdrop 'image'
        self.builds = 0               # BVH builds so far (refits are not counted)
        self.skip_escapes = True      # False: trace rays that leave a convex drop too (for tests)
        self.depth = 0

    def _reserve(self, n_vertices, n_faces):
        max_vertices, max_triangles = self._room
        if n_vertices > max_vertices or n_faces > max_triangles:
            self._room = (max(n_vertices, max_vertices * 3 // 2), max(n_faces, max_triangles * 3 // 2))

    def _claim(self) -> bool:
        """Take the shared scene (into self._scene); whether it still holds this Glass's mesh. Call
        with _SCENES.lock held, as everything that uses the scene."""
        self._scene = _SCENES.share(self._layout, self._room)
        return _SCENES.claim(self._scene, self)

    def _load(self, topology: bool) -> None:
        """The last mesh (and with `topology` its BVH) into the scene, and the refit."""
        if topology:
            set_topology(self._scene, *self._topology)
        upload(self._scene, *self._mesh)
        refit(self._scene, int(self.skip_escapes))

    def update(self, vertices, faces, uniforms=None):
        """Load a frame's mesh: build the BVH for new faces, else refit it to the moved vertices."""
        if self._scene is None:
            raise BadInput("renderer: already closed")
        v, f = check_mesh(vertices, faces)
        self._reserve(max(len(v), 1), max(len(f), 1))
        new_faces = self._faces is None or not np.array_equal(self._faces, f)
        if new_faces:
            bvh = build_bvh(v, f)
            opp = opposite_vertices(f)
            self._faces, self.depth = f.copy(), bvh["depth"]
            self._topology = (self._faces.reshape(-1), bvh["order"], bvh["right"], bvh["first"], bvh["count"],
                              np.zeros(3, np.int32) if opp is None else opp.reshape(-1), int(opp is not None))
            self.builds += 1
        if uniforms is None:
            uniforms = np.zeros(N_UNIFORMS, np.float32)    # no walls
            uniforms[U_TINT:U_TINT + 3] = 1.0
        # copies: loaded again after another Glass used the scene
        self._mesh = (np.array(v if len(v) else np.zeros((1, 3), np.float32)).reshape(-1), np.array(uniforms))
        with _SCENES.lock:
            mine = self._claim()
            self._load(topology=new_faces or not mine)

    def render(self, vertices, faces, camera=None, ior=1.33, tint=(1.0, 1.0, 1.0), bounces=6,
               backdrop="checker", environment=None, progress=False, walls=(), wall_size=WALL_SIZE) -> np.ndarray:
        """Ray-trace one frame; returns a new uint8 array (height, width, 3). progress: a tqdm bar on
        stderr (None: only for a frame of PROGRESS_SAMPLES samples or more). walls: (point, normal)
        pairs, opaque checkered squares under the drop (`tifluid.render.walls`)."""
        if self._scene is None:
            raise BadInput("renderer: already closed")
        ior, tint, bounces, mode, environment = check_options(ior, tint, bounces, backdrop, environment)
        if camera is not None and not isinstance(camera, Camera):
            raise BadInput(f"camera: expected a tifluid.render.Camera or None, got {type(camera).__name__}")
        v, f = check_mesh(vertices, faces)
        camera = fitted_camera(camera, v, self.width / self.height)
        env = self._environment(environment) if mode == IMAGE else NO_IMAGE
        block = wall_block(wall_squares(walls, v, wall_size, f))
        uniforms = np.concatenate([self._uniforms(camera, ior, tint, mode, env), block])

        image = np.empty((self.height, self.width, 3), dtype=np.uint8)
        if progress is None:
            progress = self.width * self.height * self.ssaa ** 2 >= PROGRESS_SAMPLES
        band = max(1, -(-self.height // 50)) if progress else self.height  # ~50 launches: the bar moves
        with _SCENES.lock:  # the scene is the other Glasses' too: one frame at a time
            self.update(v, f, uniforms)
            s, img, frame = self._scene, texels_of(env), (image.reshape(-1), self._ids, self._lin)
            if not progress:
                trace(s, img, *frame, 0, self.height, mode, bounces)
            else:
                with tqdm(total=self.height, unit="row", file=sys.stderr, leave=False, desc="glass") as bar:
                    for y0 in range(0, self.height, band):
                        y1 = min(y0 + band, self.height)
                        trace(s, img, *frame, y0, y1, mode, bounces)
                        bar.update(y1 - y0)
            if self.adaptive:  # after every band: `refine` reads the neighbours' first-pass colours
                refine(s, img, *frame, 0, self.height, mode, bounces)
        return image

    def refined_share(self) -> float:
        """The share of the last frame's pixels that adaptive anti-aliasing traced again."""
        with _SCENES.lock:
            return float(refined_share(_SCENES.share(self._layout, self._room), self._ids, self._lin))

    def _uniforms(self, camera, ior, tint, mode, env) -> np.ndarray:
        eye, right, up, forward = camera._look()
        aspect = self.width / self.height
        tan_half = math.tan(math.radians(camera.fov) / 2)
        distance = camera._distance()
        # The backdrop plane faces the camera; x, y on it in units of the view's half height there.
        half_height = tan_half * distance * (1.0 + PLANE_BEHIND)
        plane = np.asarray(camera.target, np.float64) + forward * distance * PLANE_BEHIND
        _, rgb, img_mean = env
        mean = {CHECKER: (CHECKER_COLOURS[0] + CHECKER_COLOURS[1]) / 2, SKY: HORIZON,
                SPLIT: (SPLIT_COLOURS[0] + SPLIT_COLOURS[1]) / 2, IMAGE: img_mean}[mode]
        # The image covers the view: its half extents (in half heights) fit the frame's aspect.
        img_aspect = rgb.shape[1] / rgb.shape[0]
        img_half_height = max(1.0, aspect / img_aspect)
        return np.concatenate([
            eye, right * aspect * tan_half, up * tan_half, forward, plane, right / half_height,
            up / half_height, tint, mean, [ior, OFFSET * distance, img_half_height * img_aspect, img_half_height],
        ]).astype(np.float32)

    def _environment(self, path):
        """(key, texels, mean) of the image for backdrop 'image', read once per file (and again when it changes)."""
        st = os.stat(path)
        key = (os.path.abspath(path), st.st_mtime_ns, st.st_size)
        if key != self._env[0]:
            rgb = load_image(path)
            self._env = (key, rgb, rgb.reshape(-1, 3).mean(axis=0))
        return self._env

    def first_hits(self, origins, directions):
        """Closest hits of rays on the current mesh (the last `update` or `render`): the face index
        (-1 for a miss) and t (o + t d, inf for a miss) per ray, by the tracer's own BVH traversal."""
        if self._scene is None:
            raise BadInput("renderer: already closed")
        o = np.ascontiguousarray(origins, np.float32).reshape(-1, 3)
        d = np.ascontiguousarray(directions, np.float32).reshape(-1, 3)
        if o.shape != d.shape:
            raise BadInput(f"first_hits: expected as many origins as directions, got {len(o)} and {len(d)}")
        face, t = np.full(len(o), -1, np.int32), np.empty(len(o), np.float32)
        if len(o) and self._mesh is not None:   # no mesh yet: every ray misses
            with _SCENES.lock:
                if not self._claim():
                    self._load(topology=True)
                hits(self._scene, o.reshape(-1), d.reshape(-1), face, t)
        t[face < 0] = np.inf
        return face, t

    def triangle_ids(self) -> np.ndarray:
        """Face hit first by each ssaa sample's primary ray in the last frame, int64 (H*ssaa, W*ssaa); -1: none."""
        if self._scene is None:
            raise BadInput("renderer: already closed")
        return self._ids.to_numpy().astype(np.int64)

    def close(self):
        """Free what is this Glass's own; the shared fields, and the kernels compiled for them, stay
        for the other and the next Glasses of this size."""
        if self._scene is not None:
            with _SCENES.lock:
                _SCENES.release(self._scene, self)
            self._scene = self._ids = self._lin = self._mesh = self._topology = None
            self._env = NO_IMAGE

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
