"""The liquid's energy ceiling (tifluid.models.liquid.ceiling): a step never ends above the energy
of the start (or of the last merge or remesh) by more than a twentieth of the oscillation energy,
taken from the motion relative to each droplet's translation alone, its short waves first.

References from outside the code under test: the relative kinetic energy is quadratic in φ', so a
factor c on it scales that energy by c² (c² = 1 − excess / relative energy by hand); a fresh
integrator (no cached solve) for the energies of a rescaled state; the area of the sphere of the
drop's volume, 4π(3V/4π)^(2/3)."""
import numpy as np
import pytest

from tifluid.core.errors import Diverged

from tifluid.kernels import runtime
from tifluid.geometry import meshes
from tifluid.kernels import surface
from tifluid.core.scene import Droplet, Scene
from tifluid.core.topology import Topology

runtime.init("cpu")
from tifluid.models.liquid import motion  # noqa: E402
from tifluid.models.liquid.ceiling import ENERGY_SLACK  # noqa: E402
from tifluid.models.liquid.flow import Liquid  # noqa: E402

VOLUME = 4 * np.pi / 3
U = (0.2, -0.1, 0.05)


def squeezed():
    """A 162-vertex drop translating at U with an l = 2 squeeze: a liquid and its state."""
    v, f = meshes.icosphere(2)
    scene = Scene(Topology.of(f, len(v)), (Droplet(0, VOLUME, U),))
    liquid = Liquid(scene, surface_tension=1.0, density=1.0)
    return liquid, liquid.initial_state(v, mode=2, amplitude=0.1, squeeze_mode=2, squeeze_speed=0.3)


def total(liquid, state, phi=None):
    phi = state.phi if phi is None else phi
    return liquid.kinetic_energy(state.x, phi) + float(surface.areas_volumes(state.x, liquid.topology)[0].sum())


def test_the_factor_brings_the_total_down_to_the_ceiling():
    assert motion.energy_factor(2.0, 10.0, 9.0) ** 2 == pytest.approx(0.5)   # 2c² + 8 = 9
    assert motion.energy_factor(2.0, 10.0, 10.5) == 1.0                      # below it: untouched
    assert motion.energy_factor(2.0, 10.0, 7.0) == 0.0                       # more than the motion holds
    assert motion.energy_factor(0.0, 10.0, 9.0) == 1.0                       # nothing to scale


def test_the_short_wave_factor_solves_the_quadratic():
    assert motion.short_wave_factor(2.0, 0.0, 1.0, 1.5) == pytest.approx(0.5)        # 1 + 2s² = 1.5
    assert motion.short_wave_factor(1.0, 1.0, 1.0, 1.75) == pytest.approx(1 / 2)     # 1 + s + s² = 1.75
    assert motion.short_wave_factor(2.0, 0.0, 1.0, 4.0) == 1.0                       # below it at s = 1
    assert motion.short_wave_factor(2.0, 0.0, 1.0, 0.5) == 0.0                       # not far enough alone


def test_an_excess_goes_from_the_short_waves_first():
    """A squeezed drop with vertex-scale noise added to its φ: an excess smaller than the noise's
    energy is taken from the noise; the squeeze, φ's projection on the clean φ, stays whole, where
    one factor on all of it (the check below) would scale it by √0.9."""
    liquid, state = squeezed()
    _, clean, _ = liquid.split_translation(state.x, state.phi)
    noise = 0.02 * np.random.default_rng(1).standard_normal(len(clean))
    noise -= np.einsum("ij,ij->i", state.x, liquid.translation(state.x, noise)[liquid.topology.droplet])
    noisy = state.phi + noise
    relative = float(liquid.kinetic_energies(state.x, noisy)[1].sum())
    noise_energy = relative - float(liquid.kinetic_energies(state.x, state.phi)[1].sum())
    assert 0.15 * relative < noise_energy < 0.6 * relative
    liquid.ceiling, liquid.allowance = total(liquid, state, noisy) - 0.1 * relative, relative
    phi = liquid.within_ceiling(state.x, noisy)
    fresh, _ = squeezed()
    assert total(fresh, state, phi) == pytest.approx(liquid.ceiling, rel=1e-9)
    _, rest, _ = fresh.split_translation(state.x, phi)
    assert rest @ clean / (clean @ clean) == pytest.approx(1.0, abs=0.01)        # the squeeze kept
    assert np.linalg.norm(rest - clean) < 0.9 * np.linalg.norm(noise)          # the noise cut
    assert liquid.removed == pytest.approx(0.1 * relative, rel=1e-8)


def test_an_excess_is_taken_from_the_relative_motion_only():
    liquid, state = squeezed()
    translating, relative = (float(a.sum()) for a in liquid.kinetic_energies(state.x, state.phi))
    assert relative > 0.1 * translating
    liquid.ceiling, liquid.allowance = total(liquid, state) - 0.25 * relative, relative
    phi = liquid.within_ceiling(state.x, state.phi)
    fresh, _ = squeezed()       # no cached solve: the energies of the rescaled φ from scratch
    t_new, r_new = (float(a.sum()) for a in fresh.kinetic_energies(state.x, phi))
    assert r_new == pytest.approx(0.75 * relative, rel=1e-8)
    assert t_new == pytest.approx(translating, rel=1e-12)
    assert total(fresh, state, phi) == pytest.approx(liquid.ceiling, rel=1e-10)
    np.testing.assert_allclose(fresh.translation(state.x, phi), fresh.translation(state.x, state.phi), atol=1e-12)
    assert liquid.removed == pytest.approx(0.25 * relative, rel=1e-8)
    assert total(liquid, state, phi) == pytest.approx(liquid.ceiling, rel=1e-10)    # its cache agrees


def test_below_the_ceiling_nothing_changes():
    liquid, state = squeezed()
    liquid.ceiling = total(liquid, state) * 1.001
    assert liquid.within_ceiling(state.x, state.phi) is state.phi and liquid.removed == 0.0


def test_the_first_step_sets_the_ceiling_and_a_rebuild_only_lowers_it():
    liquid, state = squeezed()
    area = float(surface.areas_volumes(state.x, liquid.topology)[0].sum())
    relative = float(liquid.kinetic_energies(state.x, state.phi)[1].sum())
    oscillation = relative + area - 4 * np.pi * (3 * VOLUME / (4 * np.pi)) ** (2 / 3)
    expected = total(liquid, state) + ENERGY_SLACK * oscillation
    liquid.step(state)
    assert liquid.ceiling == pytest.approx(expected, rel=1e-12)
    assert total(liquid, state) <= liquid.ceiling
    liquid.ceiling = 10 * expected                     # a remesh below a high ceiling brings it down
    liquid.rebuild(liquid.scene, state)
    assert liquid.ceiling < 1.01 * expected
    high = liquid.ceiling
    liquid.ceiling = 0.5 * expected                    # ... and never raises a low one
    liquid.rebuild(liquid.scene, state)
    assert liquid.ceiling == 0.5 * expected < high


def test_taking_more_than_the_oscillation_energy_away_stops_the_run_as_diverged():
    """The ceiling makes up for a seam's discretisation error; a flow that makes more energy out
    of nothing than the drops had to oscillate with is not followed any more: Diverged, never a
    run that goes on with its motion scaled away."""
    liquid, state = squeezed()
    liquid.step(state)  # sets the ceiling and the allowance from the start's oscillation energy
    assert liquid.allowance == pytest.approx(liquid.oscillation_energy(state.x, state.phi), rel=0.05)
    relative = float(liquid.kinetic_energies(state.x, state.phi)[1].sum())
    liquid.ceiling = total(liquid, state) - 0.5 * relative
    liquid.removed = liquid.allowance - 0.25 * relative  # this scaling takes 0.5: past the allowance
    with pytest.raises(Diverged, match="made .* J of energy out of nothing"):
        liquid.within_ceiling(state.x, state.phi, state.step)
