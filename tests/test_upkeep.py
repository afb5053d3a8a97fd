"""Mesh upkeep: tangential smoothing keeps the shape; remeshing keeps it and refines a rim."""
import numpy as np

from tifluid.geometry import meshes
from tifluid.geometry import metrics
from tifluid.core.topology import boundary_loops
from tifluid.geometry.faces import min_angle
from tifluid.surgery import upkeep


def test_tangential_smoothing_improves_angles_and_keeps_the_sphere():
    v, f = meshes.icosphere(3)
    rng = np.random.default_rng(0)
    normal = v / np.linalg.norm(v, axis=1, keepdims=True)
    jitter = 0.3 * rng.standard_normal(v.shape) * meshes.edge_lengths(v, f).mean()
    jitter -= np.einsum("ij,ij->i", jitter, normal)[:, None] * normal  # tangential only
    x = v + jitter
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    smooth = upkeep.tangential_smoothing(x, f, 0.5, 10)
    assert min_angle(smooth, f) > min_angle(x, f) + 5
    r = np.linalg.norm(smooth, axis=1)
    assert np.abs(r - 1).max() < 0.02  # the vertices stay on the sphere (no shrinking)


def test_fixed_vertices_stay():
    v, f = meshes.icosphere(2)
    fixed = np.arange(10)
    out = upkeep.tangential_smoothing(v * [1, 1, 1.5], f, 0.5, 3, fixed=fixed)
    np.testing.assert_array_equal(out[fixed], (v * [1, 1, 1.5])[fixed])


def test_remesh_closed_keeps_shape_and_maps_vertices():
    v, f = meshes.uv_sphere(16, 16)
    x, faces, mapping = upkeep.remesh(v, f, 0.2)
    assert min_angle(x, faces) > 20
    # projected onto the old faceted surface: within its sagitta 1 − cos(π/16) = 0.019 of the sphere
    assert np.abs(np.linalg.norm(x, axis=1) - 1).max() < 0.025
    assert len(mapping) == len(x) and mapping.max() < len(v)
    # the mapping names the closest old vertex
    j = 7
    assert mapping[j] == np.argmin(np.linalg.norm(v - x[j], axis=1))
    assert abs(metrics.solid_moments(x, faces)[0] / meshes.signed_volume(v, f) - 1) < 0.02


def _cap(rings=6, segments=16):
    """An open hemisphere z >= 0 (outward winding), its rim a circle on z = 0."""
    v, f = meshes.uv_sphere(2 * rings + 1, segments)
    keep = v[:, 2] > -1e-12
    keep_f = keep[f].all(axis=1)
    used = np.flatnonzero(keep)
    renumber = -np.ones(len(v), int)
    renumber[used] = np.arange(len(used))
    return v[used], renumber[f[keep_f]]


def test_remesh_open_refines_the_rim_on_its_plane():
    v, f = _cap()
    (rim,) = boundary_loops(f)
    x, faces, _ = upkeep.remesh(v, f, 0.1)
    (new_rim,) = boundary_loops(faces)
    assert len(new_rim) > 2 * len(rim)                 # the line refined with the rest
    assert np.abs(x[new_rim, 2]).max() < 1e-9          # and stayed on its plane
    # on the old 16-gon rim: within its sagitta 1 − cos(π/16) = 0.0192 of the circle
    assert np.abs(np.linalg.norm(x[new_rim], axis=1) - 1).max() < 0.0195
    assert (x[:, 2] > -1e-9).all()                     # the cap was dropped
