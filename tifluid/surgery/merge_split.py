"""Topology changes between steps: droplets that touch merge, necks that thin split.

Model-independent: plain functions over a scene's positions `x` (N, 3), its `Topology` and its
`Droplet`s. Droplets are named by their index in the Topology (`a`, `b`, `Neck.droplet`); the
events record their ids. Each change returns `(x_new, topology_new, droplets_new, mapping, event)`:
`mapping[i]` is the old vertex whose values new vertex i takes (`State.remapped(x_new, mapping)`),
the closest one for remeshed droplets and the same one for untouched droplets, which keep their
vertices, renumbered. Then `Scene.with_topology(topology_new, droplets_new)` and
`Driver.set_scene`.

The route is the one prototyping found robust (notes/liquid-prototypes.md §3):
- merge: move the two drops together (mass-weighted, along the line of centres) until they
  overlap slightly, unite them with manifold3d, remesh with gpytoolbox.remesh_botsch; the
  target volume is the sum of the two targets (volume is mass, whatever the union lost);
- split: cut the neck with a thin slab shaped like its own cross-section (manifold3d), keep the
  two pieces, remesh each; their targets share the old target in proportion to their volumes.
A result that is not one closed, consistently wound, genus-0 surface (Euler characteristic 2),
or that passes through itself, raises `TopologyError` (exit 3): a union that makes a handle
(two drops touching at two places) is one.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import manifold3d
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from tifluid.geometry import meshes
from tifluid.core.errors import TopologyError
from tifluid.geometry.intersect import inward_thickness, nearest_vertices, self_intersections
from tifluid.geometry.meshes import solid_moments, vertex_normals
from tifluid.geometry.operators import umbrella
from tifluid.geometry.vectors import plane_axes
from tifluid.core import libraries
from tifluid.core.topology import Topology, closedness_problem, half_edges

gpytoolbox = libraries.gpytoolbox()  # this module is imported only where a topology change can happen

__all__ = ["contacts", "merge", "necks", "split", "Neck", "self_intersections", "closed_surface_problem",
           "assembled"]


# --- meshes <-> manifold3d -------------------------------------------------------------------

def to_manifold(v, f) -> manifold3d.Manifold:
    m = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=np.ascontiguousarray(v, np.float64),
                                              tri_verts=np.ascontiguousarray(f, np.uint64)))
    if m.status() != manifold3d.Error.NoError:
        raise TopologyError(f"manifold3d refused a droplet mesh: {m.status()}")
    return m


def from_manifold(m: manifold3d.Manifold):
    mesh = m.to_mesh64()
    return (np.array(np.asarray(mesh.vert_properties)[:, :3], np.float64, order="C"),
            np.array(np.asarray(mesh.tri_verts), np.int32, order="C"))


def closed_surface_problem(v, f) -> str | None:
    """What keeps (v, f) from being one closed, consistently wound, outward, genus-0 surface
    (Euler characteristic 2), or None if nothing does."""
    f = np.asarray(f, np.int64)
    problem = closedness_problem(f)
    if problem:
        return problem
    directed = half_edges(f)
    used = np.unique(f)
    euler = len(used) - len(directed) // 2 + len(f)
    graph = coo_matrix((np.ones(len(directed)), (directed[:, 0], directed[:, 1])), shape=(len(v), len(v)))
    parts = connected_components(graph, directed=False)[1][used]
    if len(np.unique(parts)) != 1:
        return f"{len(np.unique(parts))} separate pieces"
    if euler != 2:
        return f"Euler characteristic {euler}, not 2 (genus {(2 - euler) // 2}: a handle)"
    if meshes.signed_volume(v, f) <= 0:
        return "it is wound inside out"
    return None


def remeshed(v, f, target_edge: float, iterations: int = 10):
    """Isotropic remesh (Botsch–Kobbelt, gpytoolbox.remesh_botsch, projected onto the input) to
    edges of about `target_edge`, checked closed, genus 0 and free of self-intersections."""
    u, g = gpytoolbox.remesh_botsch(np.array(v, np.float64), np.array(f, np.int32), iterations,
                                    float(target_edge), True)
    u, g = np.ascontiguousarray(u, np.float64), np.ascontiguousarray(g, np.int32)
    problem = closed_surface_problem(u, g)
    if problem is None and self_intersections(u, g):
        problem = "it passes through itself"
    if problem:
        raise TopologyError(f"the remeshed surface is not clean: {problem}")
    return u, g


# --- contacts and merging ---------------------------------------------------------------------

GRID = 1e-7  # a merge works on positions rounded to this many target edges about the pair's centre
MAX_LENS = 0.02  # a merge's union may lose at most this fraction of the summed target volumes (a lens)
VOLUME_TOLERANCE = 1e-9  # the merged mesh holds its target volume to this, relative, or the merge stops


def volume_gradient(v, f) -> np.ndarray:
    """(N, 3) the gradient of the signed volume Σ a·(b × c)/6 with respect to each vertex."""
    v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
    a, b, c = (v[f[:, k]] for k in range(3))
    out = np.zeros_like(v)
    for k, g in enumerate((np.cross(b, c), np.cross(c, a), np.cross(a, b))):
        np.add.at(out, f[:, k], g / 6)
    return out


def with_volume(v, f, volume: float, iterations: int = 8) -> np.ndarray:
    """v moved along the volume gradient, one multiplier (Newton), until its signed volume is `volume`."""
    v = np.array(v, np.float64)
    for _ in range(iterations):
        err = volume - meshes.signed_volume(v, f)
        if abs(err) <= 1e-15 * abs(volume):
            break
        g = volume_gradient(v, f)
        v += err / np.einsum("ij,ij->", g, g) * g
    return v

def contacts(x, topology: Topology, gap: float) -> list:
    """[(a, b), ...] (droplet indices, a < b): pairs whose surfaces are within `gap` (a length)
    of each other, or overlap (one inside the other included).

    Broad phase: axis-aligned bounding boxes grown by `gap`. Narrow phase: manifold3d's
    `min_gap` (exact triangle-to-triangle distances on its own BVH, 0 when the surfaces cross),
    then an intersection volume for a drop swallowed whole."""
    x = np.asarray(x, np.float64)
    boxes = [(x[v0:v1].min(axis=0) - gap, x[v0:v1].max(axis=0) + gap) for v0, v1 in topology.vertex_ranges]
    solids, out = {}, []
    solid = lambda d: solids.get(d) or solids.setdefault(d, to_manifold(*topology.droplet_mesh(d, x)))
    for a in range(topology.n_droplets):
        for b in range(a + 1, topology.n_droplets):
            if np.any(boxes[a][1] < boxes[b][0]) or np.any(boxes[b][1] < boxes[a][0]):
                continue
            if solid(a).min_gap(solid(b), 2 * gap) <= gap or (solid(a) ^ solid(b)).volume() > 0:
                out.append((a, b))
    return out


def _gap(A, B, guess: float) -> float:
    """The distance between two solids' surfaces, 0 if they cross. manifold3d's min_gap looks at
    pairs within its search length, so it grows from `guess` rather than starting large."""
    search = max(guess, 1e-9)
    while (gap := A.min_gap(B, search)) >= search:
        search *= 4
    return gap


def _brought_together(va, fa, vb, fb, wa: float, wb: float, depth: float, tries: int = 8):
    """Both drops moved along their line of centres, keeping the mass-weighted centre, until they
    overlap by about `depth`; unchanged if they overlap already. Returns (va, vb, distance moved)."""
    ca, cb = solid_moments(va, fa)[1], solid_moments(vb, fb)[1]
    apart = float(np.linalg.norm(cb - ca))
    n = (cb - ca) / apart if apart > 0 else np.array([1.0, 0.0, 0.0])  # one centre: they overlap, nothing moves
    A, B = to_manifold(va, fa), to_manifold(vb, fb)
    moved = 0.0
    for _ in range(tries):
        gap = _gap(A.translate(tuple(n * moved * wb / (wa + wb))), B.translate(tuple(-n * moved * wa / (wa + wb))),
                   depth)
        if gap == 0:
            break
        moved += gap + (depth if moved == 0 else 0.0)
    else:
        raise TopologyError("two droplets in contact could not be brought to overlap along their line of centres")
    return va + n * moved * wb / (wa + wb), vb - n * moved * wa / (wa + wb), moved


def assembled(x, topology, droplets, new_parts):
    """The new scene from `new_parts`, one per new droplet in order: either an old droplet index
    (kept as it is) or (vertices, faces, Droplet, mapping into old vertices)."""
    xs, parts, ids, drops, maps = [], [], [], [], []
    for part in new_parts:
        if isinstance(part, (int, np.integer)):
            (v0, v1), (f0, f1) = topology.vertex_ranges[part], topology.face_ranges[part]
            part = (x[v0:v1], topology.faces[f0:f1] - v0, droplets[part], np.arange(v0, v1))
        v, f, drop, mapping = part
        xs.append(v), parts.append((f, len(v))), ids.append(drop.id), drops.append(drop), maps.append(mapping)
    top = Topology.join(parts, ids)
    return np.concatenate(xs), top, tuple(drops), np.concatenate(maps).astype(np.int64)


def _closest(old_points, old_index, new_points) -> np.ndarray:
    return np.asarray(old_index)[nearest_vertices(old_points, new_points)]


def rounded_seam(v, f, va, vb, band: float, iterations: int = 10) -> np.ndarray:
    """v with the union's seam (the vertices within `band` of both old surfaces va and vb) relaxed
    by `iterations` umbrella steps of one half: the cusp where two drops meet becomes a neck a few
    edges wide. A liquid cannot start from the cusp: its curvature there, tens of times the drops',
    fires the ring of seam vertices off within a step."""
    v = np.asarray(v, np.float64)
    return _relaxed(v, f, np.maximum(cKDTree(va).query(v)[0], cKDTree(vb).query(v)[0]) < band, iterations)


def _relaxed(v, f, moving, iterations: int) -> np.ndarray:
    """v with the `moving` vertices relaxed by `iterations` umbrella steps of one half."""
    v = np.array(v, np.float64)
    e = meshes.edges(f)
    for _ in range(iterations):
        v[moving] += 0.5 * umbrella(v, e)[moving]
    return v


def matched_potential(x, topology: Topology, phi, a: int, b: int, band: float, velocities=None) -> np.ndarray:
    """φ with droplet b's shifted by a constant so that it agrees with a's where they touch (the
    vertices of each within `band` of the other). A constant in one droplet's φ moves nothing,
    but each drop's φ is its own gauge: U·(x − c) about its centre, the two differ at the contact
    by R·n·(U_a + U_b), which the merged drop would take as a jump across its seam.
    `velocities` (U_a, U_b), their translations: each side's mean is carried to the midpoint of the
    two sides' mean contact points along its own ∇φ ≈ U, so the match is the same in every frame
    (a scene moving at W adds W·x to both: matched at one point, not at two a band apart)."""
    (a0, a1), (b0, b1) = topology.vertex_ranges[a], topology.vertex_ranges[b]
    da, db = cKDTree(x[b0:b1]).query(x[a0:a1])[0], cKDTree(x[a0:a1]).query(x[b0:b1])[0]
    near_a, near_b = da <= max(band, da.min()), db <= max(band, db.min())
    out = np.array(phi, np.float64)
    xa, xb = x[a0:a1][near_a].mean(axis=0), x[b0:b1][near_b].mean(axis=0)
    ua, ub = np.zeros((2, 3)) if velocities is None else np.asarray(velocities, np.float64)
    middle = (xa + xb) / 2
    out[b0:b1] += (out[a0:a1][near_a].mean() + ua @ (middle - xa)) - (out[b0:b1][near_b].mean() + ub @ (middle - xb))
    return out


def merge(x, topology: Topology, droplets, a: int, b: int, target_edge: float,
          overlap: float | None = None, iterations: int = 10, seam: float = 0.0):
    """Droplets a and b (indices) become one closed mesh; returns
    (x_new, topology_new, droplets_new, mapping, event).

    Drops that do not touch yet are first moved together, mass-weighted along the line of
    centres, until they overlap by `overlap` (default target_edge / 4): a deep overlap loses its
    lens in the union (equal unit drops, edge 0.15: -0.26% after union and remesh at overlap
    0.03, -0.33% at 0.075, -0.66% at 0.15). The union (manifold3d) must be one genus-0 solid,
    else TopologyError (two contacts make a handle). It is remeshed to about `target_edge`. The merged droplet takes
    a's place in the order, the lower id, the summed target volume and the volume-weighted mean
    velocity. `seam` > 0 rounds the seam over that many target edges (`rounded_seam`; the liquid).
    The event's `offsets` are the two drops' moves (a's, then b's).

    The merged mesh is put at the summed target volume exactly (`with_volume`): every row after
    the merge holds all the liquid. A union that lost more than MAX_LENS of it (drops overlapping
    deeply, as at a start that put them inside each other), or a mesh that could not be brought
    to the target within VOLUME_TOLERANCE, raises TopologyError: a merge never loses liquid
    silently. The union and remesh are done about the pair's mean vertex, so that a scene shifted
    as a whole merges the same way."""
    x = np.asarray(x, np.float64)
    a, b = sorted((int(a), int(b)))
    da, db = droplets[a], droplets[b]
    (va, fa), (vb, fb) = topology.droplet_mesh(a, x), topology.droplet_mesh(b, x)
    depth = target_edge / 4 if overlap is None else float(overlap)
    va, vb, moved = _brought_together(va, fa, vb, fb, da.volume, db.volume, depth)
    centre = np.vstack([va, vb]).mean(axis=0)
    # about the pair's centre, on a grid of GRID target edges: a scene seen moving (every position
    # shifted by W·t) then gives the union and its remesh bit for bit, not one whose last bits, and
    # with them the remesher's ties between two mirror-image drops, depend on the frame
    la, lb = (np.round((v - centre) / (GRID * target_edge)) * (GRID * target_edge) for v in (va, vb))
    union = to_manifold(la, fa) + to_manifold(lb, fb)
    pieces = len(union.decompose())
    if pieces != 1:
        raise TopologyError(f"droplets {da.id} and {db.id} did not overlap after moving them together")
    if union.genus() != 0:
        raise TopologyError(f"merging droplets {da.id} and {db.id} would make a handle (they touch in "
                            f"more than one place: genus {union.genus()}); the run stops here")
    total = da.volume + db.volume
    if union.volume() < (1 - MAX_LENS) * total:
        raise TopologyError(f"droplets {da.id} and {db.id} overlap too deeply to merge: their union holds "
                            f"{union.volume() / total:.4g} of their summed volume {total:.6g} (the lens "
                            "between them would be lost); start them apart")
    vu, fu = from_manifold(union)
    vn, fn = remeshed(vu, fu, target_edge, iterations)
    if seam > 0:
        vn = rounded_seam(vn, fn, la, lb, seam * target_edge)
    remeshed_volume = meshes.signed_volume(vn, fn)
    vn = with_volume(vn, fn, total) + centre
    if not abs(meshes.signed_volume(vn, fn) / total - 1) <= VOLUME_TOLERANCE:
        raise TopologyError(f"merging droplets {da.id} and {db.id}: the merged mesh holds "
                            f"{meshes.signed_volume(vn, fn) / total:.12g} of the summed volume {total:.6g} "
                            "and could not be brought to it")
    velocity = tuple(float(c) for c in (np.asarray(da.velocity) * da.volume + np.asarray(db.velocity) * db.volume) / total)
    merged = replace(da, id=min(da.id, db.id), volume=total, velocity=velocity)
    (a0, a1), (b0, b1) = topology.vertex_ranges[a], topology.vertex_ranges[b]
    mapping = _closest(np.vstack([va, vb]), np.r_[a0:a1, b0:b1], vn)
    parts = [(vn, fn, merged, mapping) if d == a else d for d in range(topology.n_droplets) if d != b]
    x_new, top, drops, maps = assembled(x, topology, droplets, parts)
    event = {"kind": "merge", "ids": [da.id, db.id], "id": merged.id,
             "volumes": [da.volume, db.volume], "volume": total,
             "mesh_volumes": [meshes.signed_volume(va, fa), meshes.signed_volume(vb, fb)],
             "union_volume": float(union.volume()), "remeshed_volume": remeshed_volume,
             "mesh_volume": meshes.signed_volume(vn, fn),
             "moved": moved, "vertices": len(vn),
             "offsets": [(va - topology.droplet_mesh(a, x)[0])[0].tolist(), (vb - topology.droplet_mesh(b, x)[0])[0].tolist()]}
    return x_new, top, drops, maps, event


# --- necks and splitting ----------------------------------------------------------------------

MIN_PIECE = 0.005  # a split's smaller piece holds at least this fraction of the volume
MIN_DROP = 4 * np.pi / 3  # a piece under this many target edges cubed (a ball of one edge's radius) is let go


@dataclass(frozen=True)
class Neck:
    droplet: int        # index in the Topology
    point: tuple        # a point on the neck's axis
    normal: tuple       # unit, along the neck's axis: the cutting plane's normal
    radius: float       # half the local thickness there
    section: float      # √(area/π) of the droplet's cross-section in that plane, the piece round the
                        # point (0 if the plane misses the liquid there): a single vertex's inward ray
                        # can read a spike or a bad triangle as a thin place, the whole section cannot


def necks(x, topology: Topology, min_radius: float) -> list:
    """[Neck, ...]: places where a droplet is thinner than 2·min_radius, one per connected patch
    of thin vertices, at its thinnest vertex; a droplet resting on a wall (open) is not looked at.

    Thickness is measured by casting a ray inward along each vertex normal (intersect.
    inward_thickness). The neck's axis, the cutting plane's normal, is the one of least cross-section
    through the neck point among the direction the patch's normals are most perpendicular to (the
    smallest eigenvector of Σ n nᵀ: a round neck's normals point radially) and the droplet's three
    principal axes: behind a retracting end bulb the neck's rear wall faces along the thread, and
    the normals alone then tip the plane along it."""
    x = np.asarray(x, np.float64)
    out = []
    for d in range(topology.n_droplets):
        if d in topology.open_droplets:  # resting on a wall: not cut here
            continue
        v, f = topology.droplet_mesh(d, x)
        thick = inward_thickness(v, f, 2 * min_radius)
        thin = np.flatnonzero(thick < 2 * min_radius)
        if len(thin) == 0:
            continue
        e = meshes.edges(f)
        e = e[np.isin(e[:, 0], thin) & np.isin(e[:, 1], thin)]
        graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(v), len(v)))
        label = connected_components(graph, directed=False)[1][thin]
        normals = vertex_normals(v, f)
        principal = np.linalg.eigh(solid_moments(v, f)[2])[1].T
        solid = to_manifold(v, f)
        for patch in np.unique(label):
            members = thin[label == patch]
            n = normals[members]
            i = members[np.argmin(thick[members])]
            centre = v[i] - normals[i] * thick[i] / 2
            candidates = [np.linalg.eigh(n.T @ n)[1][:, 0], *principal]
            areas = [_section_area(solid, centre, a, thick[i] / 20) for a in candidates]
            k = int(np.argmin([a or np.inf for a in areas]))
            out.append(Neck(d, tuple(map(float, centre)), tuple(map(float, candidates[k])), float(thick[i] / 2),
                            float(np.sqrt(areas[k] / np.pi))))
    return out


def _section_area(solid: manifold3d.Manifold, point, normal, size: float) -> float:
    """The area of the piece of `solid`'s section by the plane through `point` normal to `normal`
    that holds the point (0 where the plane misses the solid there)."""
    rot = _frame(normal)
    local = solid.translate(tuple(-np.asarray(point, float))).transform(np.c_[rot, np.zeros(3)])
    probe = manifold3d.CrossSection.square((size, size), True)
    pieces = [c for c in local.slice(0.0).decompose() if (c ^ probe).area() > 0]
    return float(pieces[0].area()) if pieces else 0.0


def _frame(normal) -> np.ndarray:
    """Rows e1, e2, n: a right-handed orthonormal frame with n last (n the unit `normal`)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    return np.stack([*plane_axes(n), n])


def split(x, topology: Topology, droplets, neck: Neck, target_edge: float, iterations: int = 10):
    """The droplet cut in two at `neck`; returns (x_new, topology_new, droplets_new, mapping, event),
    or None when the cut would only shave off a sliver (under MIN_PIECE of the volume), does not
    sever the droplet at all, or its plane misses the liquid at the neck point (the thin middle of
    a drop flattened by a hard collision, where the neck's point lies outside its section) or cuts it
    in more than two (that sheet's thin middle and its rim at once).

    The cut is a slab target_edge/50 thick whose outline is the neck's own cross-section (the
    manifold3d slice through the neck plane, the piece around the neck point, grown a little), so
    nothing else of the droplet is touched; both sides come out flat-capped and are remeshed, and
    each cap's rim is rounded (umbrella steps within two edges of the cut; the rest of the piece
    stays): a right angle there would fire a liquid's ring of rim vertices off, as a merge's cusp would.
    The larger piece keeps the droplet's place and id, the other comes last with id max + 1;
    both keep its velocity; their target volumes share its target in proportion to their volumes,
    so they add up to it exactly, less what was let go: a piece that is no sliver but too small for
    the mesh (a satellite under MIN_DROP target edges cubed, a ball of one edge's radius), the
    event's `dropped_volume` (then the event has one id).
    TopologyError if the cut does not make two genus-0 pieces."""
    x = np.asarray(x, np.float64)
    d, drop = neck.droplet, droplets[neck.droplet]
    v, f = topology.droplet_mesh(d, x)
    rot, origin = _frame(neck.normal), np.asarray(neck.point, float)
    local = to_manifold((v - origin) @ rot.T, f)                  # the neck plane is z = 0 here
    thin = target_edge / 50
    section = [s for s in local.slice(0.0).decompose()
               if (s ^ manifold3d.CrossSection.square((thin, thin), True)).area() > 0]
    if not section:
        return None  # the plane misses the liquid at the neck point: a thin sheet (a flattened drop), not a neck
    cutter = manifold3d.Manifold.extrude(section[0].offset(thin), thin).translate((0.0, 0.0, -thin / 2))
    pieces = (local - cutter).decompose()
    if len(pieces) == 1:
        return None  # the plane did not sever it: a dent or a fresh cap's spike, not a neck
    if len(pieces) > 2:
        return None  # the plane crosses several thin places at once (a flattened drop's sheet), not one neck
    if any(p.genus() != 0 for p in pieces):
        raise TopologyError(f"droplet {drop.id}: cutting the neck gave {len(pieces)} pieces, not two drops")
    total = sum(p.volume() for p in pieces)
    if min(p.volume() for p in pieces) < MIN_PIECE * total:
        return None  # a sliver (a fin or ripple crossing the plane sideways), not a neck between two drops
    kept = [p for p in pieces if p.volume() >= MIN_DROP * target_edge**3] or [max(pieces, key=lambda p: p.volume())]
    kept_share = sum(p.volume() for p in kept) / total
    cut = [from_manifold(p) for p in kept]
    # each old vertex belongs to the piece that kept it (the cut keeps every vertex outside the slab)
    owner = np.argmin([cKDTree(pv).query((v - origin) @ rot.T)[0] for pv, _ in cut], axis=0)
    remeshed_pieces = []
    reach = np.sqrt(section[0].area() / np.pi) + 2 * target_edge   # the cap and two edges round it
    for k, (pv, pf) in enumerate(cut):
        pv, pf = remeshed(pv @ rot + origin, pf, target_edge, iterations)
        near = (pv - origin) @ rot.T
        pv = _relaxed(pv, pf, (np.abs(near[:, 2]) < 2 * target_edge) & (np.hypot(*near[:, :2].T) < reach), 10)
        remeshed_pieces.append((pv, pf, meshes.signed_volume(pv, pf), owner == k))
    remeshed_pieces.sort(key=lambda p: -p[2])
    mesh_total = sum(p[2] for p in remeshed_pieces) / kept_share  # a let-go piece's share too
    v0, v1 = topology.vertex_ranges[d]
    fresh = max(max(topology.ids), max(o.id for o in droplets)) + 1
    new = []
    for k, (pv, pf, vol, own) in enumerate(remeshed_pieces):
        piece = replace(drop, id=drop.id if k == 0 else fresh, volume=drop.volume * vol / mesh_total)
        new.append((pv, pf, piece, _closest(v[own], np.arange(v0, v1)[own], pv)))
    parts = [new[0] if k == d else k for k in range(topology.n_droplets)] + new[1:]
    x_new, top, drops, maps = assembled(x, topology, droplets, parts)
    event = {"kind": "split", "id": drop.id, "ids": [p[2].id for p in new], "volume": drop.volume,
             "volumes": [p[2].volume for p in new], "mesh_volume": meshes.signed_volume(v, f),
             "mesh_volumes": [float(p[2]) for p in remeshed_pieces], "neck_radius": neck.radius,
             "vertices": [len(p[0]) for p in new],
             "dropped_volume": drop.volume * (1 - kept_share)}
    return x_new, top, drops, maps, event
