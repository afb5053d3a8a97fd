"""The liquid's motion measured in each droplet's own frame, in plain numpy: what a step may do
must not depend on the frame the scene is seen in (both drops shifted by one velocity U make the
same shape history), so the speed caps and the filter act on the motion relative to each
droplet's translation, and the approach of two droplets is capped by their closing speed.

- `relative_speeds`: each droplet's fastest vertex relative to its translation;
- `closing_dt`: a step short enough that no two droplets close more than CLOSE of the gap between
  them (a contact is reached, never stepped through, whatever the frame);
- `energy_factor`: the scale on a droplet's relative motion that keeps the energy under a ceiling;
- `oscillation_energies`: each droplet's energy of shape and internal motion, the kinetic energy
  in its centre-of-mass frame plus γ(A − the area of the sphere of its volume).
"""
import numpy as np

from tifluid.geometry.meshes import equal_volume_area

CLOSE = 0.5  # a step closes at most this fraction of the gap between two droplets


def relative_speeds(w, velocities, droplet) -> np.ndarray:
    """(droplets,) the largest |w_i − U_d| over each droplet d's vertices i."""
    rel = np.asarray(w, np.float64) - np.asarray(velocities, np.float64)[droplet]
    out = np.zeros(len(velocities))
    np.maximum.at(out, droplet, np.sqrt(np.einsum("ij,ij->i", rel, rel)))
    return out


def closing_speed(velocities, speeds, a: int, b: int) -> float:
    """An upper bound of how fast droplets a and b's surfaces approach: |U_a − U_b| plus each one's
    fastest vertex relative to its own translation."""
    return float(np.linalg.norm(np.subtract(velocities[a], velocities[b])) + speeds[a] + speeds[b])


def closing_dt(x, topology, velocities, speeds, dt: float) -> float:
    """`dt`, shortened where two droplets are near, to CLOSE · gap / closing speed: the gap at most
    halves in a step, so the driver sees the contact (its merge gap) before the surfaces cross.
    Droplets that overlap already (gap 0) are the driver's to merge or stop, and left alone."""
    from tifluid.surgery.merge_split import to_manifold  # manifold3d: only when two drops are near

    x = np.asarray(x, np.float64)
    boxes = [(x[v0:v1].min(axis=0), x[v0:v1].max(axis=0)) for v0, v1 in topology.vertex_ranges]
    solids = {}
    solid = lambda d: solids.get(d) or solids.setdefault(d, to_manifold(*topology.droplet_mesh(d, x)))
    for a in range(topology.n_droplets):
        for b in range(a + 1, topology.n_droplets):
            c = closing_speed(velocities, speeds, a, b)
            reach = c * dt / CLOSE
            if c <= 0 or np.any(boxes[a][0] - boxes[b][1] > reach) or np.any(boxes[b][0] - boxes[a][1] > reach):
                continue
            gap = solid(a).min_gap(solid(b), reach)
            if 0 < gap < reach:
                dt = min(dt, CLOSE * gap / c)
    return dt


def wall_dt(x, w, walls, dt: float) -> float:
    """`dt`, shortened so that no vertex closes more than CLOSE of its gap to a wall in a step (a
    touchdown is reached at its gap, never stepped through)."""
    for wall in walls:
        gap = wall.distance(x)
        approach = -(np.asarray(w, np.float64) @ np.asarray(wall.normal, np.float64))
        closing = (approach > 0) & (gap > 0)
        if closing.any():
            dt = min(dt, CLOSE * float((gap[closing] / approach[closing]).min()))
    return dt


def energy_factor(relative: float, total: float, ceiling: float) -> float:
    """The factor c ∈ [0, 1] on the relative motion's potential (its kinetic energy goes as c²) that
    brings the `total` energy down to `ceiling`: 1 where it is at or below it already."""
    if total <= ceiling or relative <= 0:
        return 1.0
    return float(np.sqrt(max(0.0, 1.0 - (total - ceiling) / relative)))


def short_wave_factor(quadratic: float, linear: float, rest: float, ceiling: float) -> float:
    """The largest s ∈ [0, 1] with rest + linear·s + quadratic·s² ≤ ceiling (the energy with the
    short waves scaled by s); 0 where even s = 0 is above it, 1 where s = 1 is below."""
    energy = lambda s: rest + linear * s + quadratic * s * s   # noqa: E731
    if energy(1.0) <= ceiling:
        return 1.0
    if energy(0.0) > ceiling:
        return 0.0
    low, high = 0.0, 1.0   # energy(low) ≤ ceiling < energy(high)
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if energy(mid) <= ceiling else (low, mid)
    return low


def oscillation_energies(kinetic_rest, areas, volumes, surface_tension: float) -> np.ndarray:
    """(droplets,) each droplet's kinetic energy in its centre-of-mass frame plus γ(A − A_sphere(V)):
    what its wobble holds (0 for a round drop at rest or in uniform motion)."""
    rest_area = equal_volume_area(np.abs(np.asarray(volumes, np.float64)))
    return np.asarray(kinetic_rest, np.float64) + surface_tension * (np.asarray(areas, np.float64) - rest_area)
