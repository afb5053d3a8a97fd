"""Small vector helpers, plain numpy: the cross-product matrix and a plane's axes."""
import numpy as np


def cross_matrix(v) -> np.ndarray:
    """[v]× (..., 3, 3): the matrix with [v]× u = v × u."""
    v = np.asarray(v)
    z = np.zeros(v.shape[:-1] + (3, 3))
    z[..., 0, 1], z[..., 0, 2], z[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    z[..., 1, 0], z[..., 2, 0], z[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return z


def plane_axes(normal) -> tuple:
    """Two unit axes (e1, e2) of the plane normal to the unit `normal`, e1 × e2 = normal: e1 is the
    world axis least along the normal (the first of x, y, z on a tie), less its part along it."""
    n = np.asarray(normal, np.float64)
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = a - n * (a @ n)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)
