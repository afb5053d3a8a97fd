"""Shape metrics of a closed mesh: how round, how elongated, how even.

Elongation is judged on the *solid's* second-moment tensor (the droplet's mass
distribution), not the vertex covariance: vertices crowd at a UV sphere's poles, so their
covariance calls a perfect UV sphere 1.37 when the solid is exactly round.
"""
import numpy as np

from tifluid.geometry import meshes
from tifluid.geometry.faces import face_areas, face_normals_unnormalised
from tifluid.geometry.meshes import solid_moments

# Column order of metrics.csv.
FIELDS = ("volume", "area", "sphericity", "axis_ratio", "pole_ratio", "radius_deviation",
          "edge_cv", "inverted_faces", "max_displacement")

def surface_area(vertices, faces) -> float:
    return float(face_areas(vertices, faces).sum())


def shape_metrics(vertices, faces, previous=None, edges=None) -> dict:
    """Every metric of FIELDS as a plain float (inverted_faces an int).

    - sphericity π^(1/3)(6V)^(2/3)/A (the equal-volume sphere's area over A, written as Wadell
      defined it, so its digits stay those of earlier versions): 1 for a sphere, less for anything else;
    - axis_ratio sqrt(max/min eigenvalue) of the solid's second moments: 1 when round;
    - pole_ratio sqrt(S_zz / mean(S_xx, S_yy)): > 1 prolate along z (a football), < 1 oblate;
    - radius_deviation std/mean of vertex distance from the centroid;
    - edge_cv std/mean of edge lengths;
    - inverted_faces faces whose normal points toward the centroid;
    - max_displacement the largest vertex move since `previous` (0 without it).

    `edges` (meshes.edges(faces)) may be passed to save recomputing it every step.
    """
    v = np.asarray(vertices, np.float64)
    volume, centroid, S = solid_moments(v, faces)
    area = surface_area(v, faces)
    eig = np.linalg.eigvalsh(S)
    r = np.linalg.norm(v - centroid, axis=1)
    e = meshes.edges(faces) if edges is None else edges
    lengths = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    normals = face_normals_unnormalised(v, faces)
    outward = np.einsum("ij,ij->i", normals, v[faces].mean(axis=1) - centroid)
    moved = 0.0 if previous is None else float(np.linalg.norm(v - np.asarray(previous), axis=1).max())
    return {
        "volume": float(volume),
        "area": area,
        "sphericity": float(np.pi ** (1 / 3) * (6 * abs(volume)) ** (2 / 3) / area),
        "axis_ratio": float(np.sqrt(eig[-1] / eig[0])) if eig[0] > 0 else float("inf"),
        "pole_ratio": float(np.sqrt(S[2, 2] / ((S[0, 0] + S[1, 1]) / 2))),
        "radius_deviation": float(r.std() / r.mean()),
        "edge_cv": float(lengths.std() / lengths.mean()),
        "inverted_faces": int((outward < 0).sum()),
        "max_displacement": moved,
    }
