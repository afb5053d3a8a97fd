"""Geometry: plain numpy functions over vertex and face arrays, one home for each formula.

faces: per-face normals, areas, determinants, cotangents and angles; operators: the cotangent
Laplacian, lumped mass, curvature, surface gradient, umbrella step and the Hessian of A − λV;
vectors: the cross-product matrix and a plane's axes; meshes: generators, loading and validation,
volumes and moments, the equal-volume sphere and the spherical cap; metrics, intersect, contact.
A face array's connectivity (edges, neighbours, rims, closedness) is tifluid.core.topology's.
"""
