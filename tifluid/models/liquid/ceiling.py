"""The liquid's energy ceiling, a part of `flow.Liquid` (its methods, over the Liquid's flow).

Potential flow keeps its energy, but the discrete flow does not quite: where the surface bends
sharply (a fresh merge's neck: ~0.2% of the energy per ms made at any dt, the same at 1e-5 s as at
2e-4 s, so no time step cures it; a hard collision's flattened drop grows a burst of short waves)
it makes energy out of nothing. So every step ends at most at the energy of the start, or of the
last merge or remesh, plus ENERGY_SLACK of the oscillation energy (symplectic Euler's own swing).

What a step made above that is taken from the short waves first: r = φ' − (the neighbour mean of
φ'), the vertex-scale part of the motion relative to each droplet's translation, is scaled down
as far as that goes (its energy is quadratic in the scale: one more DtN solve); only the rest, if
any, scales all of φ'. The wobble the user watches is left whole where the excess lives in short
waves (a merge's seam). `removed` is what the ceiling took, and past REMOVABLE times the
oscillation energy the flow is not followed any more (Diverged).
"""
import numpy as np

from tifluid.core.errors import Diverged
from tifluid.geometry import operators
from tifluid.models.liquid import motion

ENERGY_SLACK = 0.05  # the energy may rise this fraction of the oscillation energy above that after a topology change
REMOVABLE = 1.0  # the ceiling may take away at most this many times the largest oscillation energy it saw; more: Diverged


class EnergyCeiling:
    """`Liquid`'s energy ceiling, a mixin of its methods: they use the Liquid's flow (kinetic_energies,
    relative_energies, surface_energies, split_translation, translation, its parts and solve cache,
    its DtN, its neighbour mean) and keep its ceiling, allowance and removed."""

    def energy_ceiling(self, x, phi) -> float:
        """The most total energy a step may end with: the energy now (at the start, or after a merge
        or a remesh where that is lower than the ceiling before) plus ENERGY_SLACK of the oscillation
        energy (symplectic Euler's energy swings by about 2% of it over a period of a wobble at the
        capillary step, and must be left alone)."""
        return self.total_energy(x, phi) + ENERGY_SLACK * self.oscillation_energy(x, phi)

    def oscillation_energy(self, x, phi) -> float:
        """The droplets' oscillation energy: kinetic energy relative to each one's translation plus
        γ(A − the area of the sphere of its volume) (motion.oscillation_energies), summed."""
        return float(self.oscillation_energies(x, self.kinetic_energies(x, phi)[1]).sum())

    def within_ceiling(self, x, phi, step: int = 0) -> np.ndarray:
        """φ with each droplet's motion relative to its translation, φ', scaled down by one factor so
        that the total energy is at most the `energy_ceiling`, after its short waves took what they
        could (`short_waves_within_ceiling`). The translations (½MU², exact) are left whole; a
        rescaled φ' keeps its zero momentum, and its DtN is the solve's times the same factor."""
        total = self.total_energy(x, phi)
        if total <= self.ceiling:
            return phi
        phi = self.short_waves_within_ceiling(x, phi, total)
        relative = float(self.kinetic_energies(x, phi)[1].sum())
        after = self.total_energy(x, phi)
        self.removed += total - after
        factor = motion.energy_factor(relative, after, self.ceiling)
        if factor < 1.0:
            phi = self._with_flow(x, phi - (1.0 - factor) * self.split_translation(x, phi)[1], factor * self._solved[2])
            self.removed += (1.0 - factor**2) * relative
        if self.removed > self.allowance:  # past making up for a seam's discretisation: not this flow any more
            raise Diverged(f"liquid: the discrete flow made {self.removed:.3g} J of energy out of nothing (taken away "
                           f"to keep the energy from growing), more than the {self.allowance:.3g} J the drops had to "
                           "oscillate with: the model cannot follow this event (a collision too hard for the mesh)",
                           step)
        return phi

    def short_waves_within_ceiling(self, x, phi, total: float) -> np.ndarray:
        """φ with its short waves, r = φ' − (neighbour mean of φ') less any momentum, scaled by the
        largest s ≤ 1 that brings the `total` energy to the ceiling (0: not far enough alone). The
        energy is quadratic in s (one more DtN solve, for r), and the wobble is left whole."""
        _, rest, q_rest, gv = self.parts   # of (x, φ): the caller's energy has just flowed it
        rough = rest - self._neighbour_mean @ rest
        rough -= np.einsum("ij,ij->i", x, self.translation(x, rough, gv)[self._droplet])
        q_rough = self.dtn.solve(rough, np.zeros_like(rough))
        mass = operators.lumped_mass(x, self._faces)
        energy = lambda f, q: float(self.relative_energies(mass, f, q).sum())   # noqa: E731
        smooth, q_smooth = rest - rough, q_rest - q_rough
        s = motion.short_wave_factor(energy(rough, q_rough), energy(smooth, q_rough) + energy(rough, q_smooth),
                                     total - energy(rest, q_rest) + energy(smooth, q_smooth), self.ceiling)
        return self._with_flow(x, phi - (1.0 - s) * rough, q_smooth + s * q_rough)

    def total_energy(self, x, phi) -> float:
        """The scene's kinetic and surface energy."""
        translating, relative = self.kinetic_energies(x, phi)
        return float(translating.sum() + relative.sum() + self.surface_energies(x).sum())

    def _with_flow(self, x, phi, q_rest) -> np.ndarray:
        """φ, with DtN(φ') = q_rest (known: a combination of solves at x) set as the solve's cache and
        the next warm start, so that its energies need no new assembly at x."""
        self._solved = (np.array(x, np.float64), self.split_translation(x, phi)[1], q_rest)
        self.dtn.q, self.q_rest, self._flowed = q_rest.copy(), q_rest, None
        return phi
