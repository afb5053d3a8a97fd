"""Per-face quantities of a triangle mesh, plain numpy: the one home of each formula.

For face (a, b, c), wound counter-clockwise seen from outside, n = (b − a) × (c − a) points
outward and |n| is twice its area. Everything here is float64, whatever the input's dtype.
"""
import numpy as np


def triangle_normals(a, b, c) -> np.ndarray:
    """(F, 3) (b − a) × (c − a) of the triangles with corners a, b, c (each (F, 3)): the outward
    normal times twice the area."""
    return np.cross(b - a, c - a)


def face_normals_unnormalised(x, faces) -> np.ndarray:
    """(F, 3) each face's normal times twice its area (`triangle_normals` of its corners)."""
    tri = np.asarray(x, np.float64)[faces]
    return triangle_normals(tri[:, 0], tri[:, 1], tri[:, 2])


def face_determinants(x, faces) -> np.ndarray:
    """(F,) det[a b c] = a·(b × c) of each face's corners: six times the signed volume of the
    tetrahedron it makes with the origin (their sum over a closed mesh is six times its volume)."""
    tri = np.asarray(x, np.float64)[faces]
    return np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))


def face_areas(x, faces) -> np.ndarray:
    """(F,) each face's area."""
    return np.linalg.norm(face_normals_unnormalised(x, faces), axis=1) / 2


def cotangents(x, faces) -> np.ndarray:
    """(F, 3) the cotangent of the angle at each corner: u·v / |u × v| with u, v its two edges
    (exact to round-off on slivers too, where a cosine or an area from edge lengths is not)."""
    tri = np.asarray(x, np.float64)[faces]
    out = np.empty(np.shape(faces), np.float64)
    for c in range(3):
        u, v = tri[:, (c + 1) % 3] - tri[:, c], tri[:, (c + 2) % 3] - tri[:, c]
        out[:, c] = np.einsum("ij,ij->i", u, v) / np.linalg.norm(np.cross(u, v), axis=1)
    return out


def angles(x, faces) -> np.ndarray:
    """Interior angles (F, 3) in degrees, at corners 0, 1, 2."""
    return np.degrees(np.arctan2(1.0, cotangents(x, faces)))


def min_angle(x, faces) -> float:
    """The smallest interior angle of any triangle, in degrees."""
    return float(angles(x, faces).min())
