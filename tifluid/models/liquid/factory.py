"""The liquid built from a preset: Liquid with [fluid] γ, ρ, ν, the [run] time step, and its start
(relaxed to its discrete equilibrium, then the [mesh] mode and the [fluid] squeeze added). The
viewer's poke: a velocity impulse. Taichi loads only in `build`."""
from __future__ import annotations

import math


def build(preset, scene, state):
    """(Liquid, its start): a saved state (φ given) is its own start, momentum included; a capsule
    (a thread) starts as built, its perturbation included. A drop resting on a wall (an open
    mesh, its rim on the wall) is on_wall.WallLiquid's."""
    from tifluid.kernels import runtime

    r, fl, spec = preset.run, preset.fluid, preset.droplet_specs()[0]
    runtime.init(r.arch, r.threads or None)
    from tifluid.models.liquid.flow import Liquid

    keywords = dict(dtype=runtime.DTYPES[r.dtype], surface_tension=fl.surface_tension, density=fl.density,
                    viscosity=fl.viscosity, dt=r.dt, cfl=r.cfl, filter=fl.filter, follow=preset.forces.follow,
                    contact_gap=preset.forces.contact_gap)
    if scene.topology.open_droplets:  # a drop resting on a wall
        from tifluid.models.liquid.on_wall import WallLiquid

        liquid = WallLiquid(scene, state.x, **keywords)
    else:
        liquid = Liquid(scene, **keywords)
    if state.phi is not None:
        liquid.load(state)
        return liquid, state
    if spec.kind == "capsule":
        return liquid, liquid.initial_state(state.x, relax=False)
    return liquid, liquid.initial_state(state.x, mode=spec.mode, amplitude=spec.amplitude,
                                        squeeze_mode=fl.squeeze_mode, squeeze_speed=fl.squeeze_speed)


def poke(state, preset, bump, size: float, sign: float, rng, strength: float = 1.0):
    """A velocity impulse added to φ, `bump` shaped, whose peak surface speed is about R·ω₂ (Rayleigh's
    l = 2) times `strength`, so the drop wobbles; the positions stay."""
    f = preset.fluid
    omega2 = math.sqrt(8 * f.surface_tension / (f.density * size**3))
    state.phi = state.phi + sign * strength * rng.uniform(0.1, 0.2) * size**2 * omega2 * bump
    return state
