"""Quadrature for the boundary integrals over one flat triangle, seen from a collocation point x.

Each rule returns, for the three linear basis functions ψ_0, ψ_1, ψ_2 of triangle (p0, p1, p2),

    s_k = ∫ ψ_k(y) G(x, y) dS_y            G = 1 / (4π |x − y|)          (single layer)
    k_k = ∫ ψ_k(y) ∂G/∂n_y (x, y) dS_y     ∂G/∂n_y = (x − y)·n / (4π |x − y|³)  (double layer)

as a 2×3 matrix [s; k]. The rules, chosen by the distance of x from the triangle:

- `singular`: x is corner p0. The Duffy map y = p0 + u(p1 − p0) + uv(p2 − p1), Jacobian 2A·u,
  cancels the 1/r of G, leaving G·J free of u: exact in u, Gauss–Legendre in v. The double layer
  is exactly zero there (x lies in the triangle's plane).
- `near` (|x − centroid| < NEAR·longest edge): the same collapsed map, with the corner nearest x as
  p0, the full kernels and Gauss in u and v (5 × 5 points agree with 8 × 8 to 1e-4 of the DtN error).
- `far` (< FAR·longest edge): Dunavant's 7-point rule (degree 5).
- `midpoint` (beyond): the edge-midpoint rule (degree 2), a third of the area at each edge's
  midpoint, where its two corners have ψ = ½. The dense far field sums it edge by edge (`edge`,
  each edge once for both its faces): 3 points per 2 faces instead of the 3-point rule's 6, as
  accurate. This is the part a treecode or FMM would replace, a function of x and the edge only.

The rules are `ti.func`s built for one dtype by `rules(dtype)`; the Gauss nodes come in as an
ndarray (n, 2): node on [0, 1], weight.
"""

import math
from functools import cache

import numpy as np

from tifluid.kernels.runtime import ti

GAUSS_ORDER = 5          # per direction, for the near rule (5 × 5 points) and the singular one (5 in v; exact in u)
NEAR = 1.5               # a triangle is near when |x − centroid| < NEAR · its longest edge
FAR = 3.0                # ... and summed by the edge-midpoint rule beyond FAR · its longest edge (7 points nearer)

# Dunavant degree-5: (barycentric l0, l1, l2, weight), weights summing to 1.
_A1, _B1, _W1 = 0.059715871789770, 0.470142064105115, 0.132394152788506
_A2, _B2, _W2 = 0.797426985353087, 0.101286507323456, 0.125939180544827
DUNAVANT7 = ((1 / 3, 1 / 3, 1 / 3, 0.225),
             (_A1, _B1, _B1, _W1), (_B1, _A1, _B1, _W1), (_B1, _B1, _A1, _W1),
             (_A2, _B2, _B2, _W2), (_B2, _A2, _B2, _W2), (_B2, _B2, _A2, _W2))


def gauss01(n: int = GAUSS_ORDER) -> np.ndarray:
    """(n, 2) Gauss–Legendre nodes and weights on [0, 1]."""
    t, w = np.polynomial.legendre.leggauss(n)
    return np.stack([(t + 1) / 2, w / 2], axis=1)


@cache
def rules(dtype):
    """(singular, near, far, midpoint, edge) ti.funcs for one dtype; see the module docstring."""
    vec3 = ti.types.vector(3, dtype)
    quarter_pi = 1.0 / (4.0 * math.pi)

    @ti.func
    def singular(p0, p1, p2, gauss: ti.template()):
        e1, e2 = p1 - p0, p2 - p1
        twice_area = e1.cross(p2 - p0).norm()
        s = vec3(0.0, 0.0, 0.0)
        for b in range(gauss.shape[0]):      # G·J is free of u: ψ's ∫(1 − u), ∫u over u ∈ [0, 1] are ½
            v, wv = gauss[b, 0], gauss[b, 1]
            g = wv * twice_area * quarter_pi / (e1 + v * e2).norm()
            s += g * vec3(0.5, 0.5 * (1.0 - v), 0.5 * v)
        return ti.Matrix.rows([s, vec3(0.0, 0.0, 0.0)])

    @ti.func
    def near(x, p0, p1, p2, gauss: ti.template()):
        e1, e2 = p1 - p0, p2 - p1
        normal = e1.cross(p2 - p0)
        twice_area = normal.norm()
        normal /= twice_area
        s, k = vec3(0.0, 0.0, 0.0), vec3(0.0, 0.0, 0.0)
        for a in range(gauss.shape[0]):
            u, wu = gauss[a, 0], gauss[a, 1]
            for b in range(gauss.shape[0]):
                v, wv = gauss[b, 0], gauss[b, 1]
                d = x - (p0 + u * e1 + u * v * e2)
                r = d.norm()
                w = wu * wv * twice_area * u * quarter_pi / r
                psi = vec3(1.0 - u, u * (1.0 - v), u * v)
                s += w * psi
                k += w * d.dot(normal) / (r * r) * psi
        return ti.Matrix.rows([s, k])

    @ti.func
    def far(x, p0, p1, p2):
        normal = (p1 - p0).cross(p2 - p0)
        area = normal.norm() / 2
        normal /= 2 * area
        s, k = vec3(0.0, 0.0, 0.0), vec3(0.0, 0.0, 0.0)
        for q in ti.static(DUNAVANT7):
            psi = vec3(q[0], q[1], q[2])
            d = x - (q[0] * p0 + q[1] * p1 + q[2] * p2)
            r = d.norm()
            w = q[3] * area * quarter_pi / r
            s += w * psi
            k += w * d.dot(normal) / (r * r) * psi
        return ti.Matrix.rows([s, k])

    @ti.func
    def edge(x, m, w, g):
        """[s, k] for one corner of an edge with midpoint m: weight w = Σ A_f/6 and area-normal
        g = Σ A_f n_f/6 over the edge's faces."""
        d = x - m
        inv_r = 1.0 / d.norm()
        return ti.Vector([w * inv_r, d.dot(g) * inv_r * inv_r * inv_r]) * quarter_pi

    @ti.func
    def midpoint(x, p0, p1, p2, normal, area):
        """The edge-midpoint rule on one triangle (what `edge` sums over the whole mesh)."""
        s, k = vec3(0.0, 0.0, 0.0), vec3(0.0, 0.0, 0.0)
        for e in ti.static(range(3)):
            a, b = ti.static(e, (e + 1) % 3)
            ends = vec3(0.0, 0.0, 0.0)
            ends[a], ends[b] = 1.0, 1.0
            sk = edge(x, 0.5 * ((p0, p1, p2)[a] + (p0, p1, p2)[b]), area / 6.0, area / 6.0 * normal)
            s += sk[0] * ends
            k += sk[1] * ends
        return ti.Matrix.rows([s, k])

    return singular, near, far, midpoint, edge
