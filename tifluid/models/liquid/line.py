"""A contact line with friction (a wall's `line_friction` ζ > 0, Pa·s): the molecular-kinetic /
de Gennes line, which moves along the wall at

    v = (γ/ζ)(cos θ_Y − cos θ)

(θ its local angle), the unbalanced Young force per unit length spent on a friction ζv² per unit
length, never on the flow. The line carries no mass: in each step of the flow it is held (its
vertices take their neighbours' pressure, and their neighbours sweep the volume its flow sweeps,
as a pinned line's), then moved by one implicit step of that law (`frictional_line`): each line
vertex i, on its outward normal ν_i in the wall, by the d_i that minimises

    E(x + d ν)/γ + Σ c_i d_i²/2,      c_i = 2 ζ ℓ_i / (γ dt)

(E the mirrored drop's surface energy at its volume, ℓ_i the line's length at i, twice over the
mirror's two halves): backward Euler for ζ ℓ_i ḋ_i = −∂E/∂d_i, a proximal step, so the surface
energy falls by at least the friction's Σ ζ ℓ_i d_i²/dt in every step, however stiff the line is
(the explicit law is stable only for dt below ζℓ/(γ k), k the line's stiffness, which a fresh
touchdown's line near 180° breaks by orders of magnitude). The volume the move sweeps is taken back
by the line's neighbours off it (`with_volume_kept`), so it trades no volume at a pressure the
line does not feel; the energy's gradient is taken at constant volume for that (less κ̄∇V, κ̄ the
neighbours' mean curvature). No line vertex moves more than MOVE of its edges to its neighbours in a
step: the move is a descent of the proximal objective, so cutting it short keeps the energy falling.
"""
import numpy as np

from tifluid.geometry import operators

MOVE = 0.25      # the most a line vertex moves in one step, in its mean edge to its off-line neighbours
ITERATIONS = 3   # Newton steps on the proximal objective per step
PROBE = 1e-3     # the finite-difference step of the line's stiffness, in those edges


def outward(gv, line, normal) -> np.ndarray:
    """(L, 3) each line vertex's unit outward normal in the wall: its ∇V, in the plane."""
    g = gv[line] - np.outer(gv[line] @ normal, normal)
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def line_force(gradients, curvature, line, directions) -> np.ndarray:
    """(L,) ∂E/∂d_i over γ at constant volume: the energy's gradient along each line vertex's
    outward normal less its neighbours' pressure's share (`curvature` (L,) their κ̄); positive
    pulls the line in."""
    ga, gv = gradients
    return np.einsum("ij,ij->i", ga[line] - curvature[:, None] * gv[line], directions)


def neighbour_curvature(gradients, off, count) -> np.ndarray:
    """(L,) the mean curvature κ = ∇E·∇V/|∇V|² of each line vertex's neighbours off the line."""
    return (off @ operators.curvature(*gradients)) / count


def line_lengths(x, line) -> np.ndarray:
    """(L,) each line vertex's share of the closed line's length: half its two edges."""
    p = x[line]
    edge = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
    return 0.5 * (edge + np.roll(edge, 1))


def frictional_line(x, mirror, gradients_of, friction: float, gamma: float, dt: float) -> np.ndarray:
    """The mirrored positions x after one implicit step of the line's friction law (the module's
    objective, by ITERATIONS Newton steps with a finite-difference stiffness, its negative part
    dropped: c_i alone keeps each step a descent); `gradients_of(x)` gives (∇E/γ, ∇V); the volume
    it sweeps taken back next to it, the mirror half rebuilt."""
    line, normal = mirror.line, np.asarray(mirror.normal, np.float64)
    off, count = mirror.off_line_neighbours
    x = np.array(x, np.float64)
    reach = line_reach(x, mirror)
    cost = 2.0 * friction * line_lengths(x, line) / (gamma * dt)
    gradients = gradients_of(x)
    kappa, nu = neighbour_curvature(gradients, off, count), outward(gradients[1], line, normal)
    gv0, moved = gradients[1], np.zeros(len(line))
    for _ in range(ITERATIONS):
        force = line_force(gradients, kappa, line, nu)
        probe = PROBE * reach
        x[line] += probe[:, None] * nu
        stiffness = (line_force(gradients_of(x), kappa, line, nu) - force) / probe
        x[line] -= probe[:, None] * nu
        step = -(force + cost * moved) / (np.maximum(stiffness, 0.0) + cost)
        step = np.clip(step, -reach - moved, reach - moved)
        x[line] += step[:, None] * nu
        moved += step
        gradients = gradients_of(x)
    kept = with_volume_kept(x, mirror, np.einsum("ij,ij->i", gv0[line], nu) * moved, gradients[1])
    return mirror.mirrored(kept[:mirror.n])


def with_volume_kept(x, mirror, swept, gv) -> np.ndarray:
    """x with the volume `swept` (L,) by the line's move taken back by its neighbours off the line
    (each line vertex's share alike, along their ∇V): the line's move trades no volume with the
    rest of the drop at a pressure it does not feel (a global projection would, and make energy)."""
    off, count = mirror.off_line_neighbours
    volume = (off.T @ (swept / count))[:mirror.n]
    rows = np.flatnonzero(volume)
    g = gv[rows]
    x = np.array(x, np.float64)
    x[rows] -= (volume[rows] / np.einsum("ij,ij->i", g, g))[:, None] * g
    return x


def line_reach(x, mirror) -> np.ndarray:
    """(L,) MOVE of each line vertex's mean edge to its neighbours off the line."""
    off, count = mirror.off_line_neighbours
    coo = off.tocoo()
    lengths = np.linalg.norm(x[mirror.line][coo.row] - x[coo.col], axis=1)
    return MOVE * np.bincount(coo.row, lengths, minlength=len(mirror.line)) / count
