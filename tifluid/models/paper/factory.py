"""The paper's model built from a preset: its constants (kg, ke, maxdisp, per-edge 1/ke) from
[forces], the repulsion kind, and the PaperRelaxation over a scene. Taichi loads only in `build`
and `simulation`."""
from __future__ import annotations

import sys

import numpy as np

import tifluid.models.paper.constants as model

BARNES_HUT_FROM = 6000  # "auto" repulsion: Barnes-Hut from here (measured: 0.4x at 2562, 1.9x at 10242)
PAIRS_PER_SECOND = 4e9  # the direct kernel on this project's 2-core machine, measured generously


def constants(preset, vertices, faces) -> model.Constants:
    """kg, ke, maxdisp (and per-edge 1/ke) from the preset's [forces], for one droplet's mesh."""
    f = preset.forces
    sigma = model.default_sigma(faces) if f.sigma is None else f.sigma
    if f.mode == "raw":
        c = model.Constants(kg=f.kg, ke=f.ke, maxdisp=f.maxdisp)
    else:
        c = model.normalised(vertices, faces, sigma=sigma, mu=f.mu)
    if f.per_edge:
        w = model.per_edge_inv_ke(vertices, faces, c.kg**2, project=f.per_edge_project)
        scale = model.stable_scale(vertices, faces, w, sigma)
        c = model.Constants(kg=c.kg * np.sqrt(scale), ke=c.ke, maxdisp=c.maxdisp, edge_inv_ke=w * scale)
    return c


def scene_constants(preset, scene, state) -> model.Constants:
    """The paper's constants for the whole scene: droplet 0's kg, ke and maxdisp (one set for all);
    per-edge stiffness is solved droplet by droplet and concatenated."""
    top = scene.topology
    per_droplet = [constants(preset, *top.droplet_mesh(d, state.x)) for d in range(top.n_droplets)]
    first = per_droplet[0]
    if first.edge_inv_ke is None or top.n_droplets == 1:
        return first
    # meshes.edges sorts (low, high) pairs, and droplets are numbered one after another, so the
    # scene's edge list is the droplets' edge lists concatenated in order.
    return model.Constants(first.kg, first.ke, first.maxdisp, np.concatenate([c.edge_inv_ke for c in per_droplet]))


def repulsion(preset, n: int) -> str:
    kind = preset.forces.repulsion
    return ("barnes-hut" if n >= BARNES_HUT_FROM else "direct") if kind == "auto" else kind


def _warn_long_step(n: int, kind: str) -> None:
    seconds = n * n / PAIRS_PER_SECOND
    if kind == "direct" and seconds > 10:
        print(f"tifluid: warning: one step of the direct all-pairs repulsion at {n} vertices takes about "
              f"{seconds:.0f} s here; [forces] repulsion = \"auto\" (Barnes-Hut) is far faster", file=sys.stderr)


def build(preset, scene, state):
    """(PaperRelaxation, the start state unchanged)."""
    from tifluid.models.paper.relaxation import PaperRelaxation

    r, kind = preset.run, repulsion(preset, len(state.x))
    _warn_long_step(len(state.x), kind)
    return PaperRelaxation(scene, state, scene_constants(preset, scene, state), dtype=r.dtype, arch=r.arch,
                           repulsion=kind, theta=preset.forces.theta, threads=r.threads or None), state


def simulation(preset, vertices, faces):
    """A tifluid.Simulation (the public facade) of one droplet's mesh under the preset."""
    from tifluid.kernels.solver import Simulation

    c, r = constants(preset, vertices, faces), preset.run
    return Simulation(vertices, faces, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp, box=r.box, dtype=r.dtype,
                      arch=r.arch, edge_inv_ke=c.edge_inv_ke, repulsion=repulsion(preset, len(vertices)),
                      theta=preset.forces.theta, threads=r.threads or None)


def retune(integrator, preset, scene, x) -> bool:
    """A slider moved: when only kg and maxdisp change (one droplet, no per-edge stiffness), set
    them in the running Simulation, plain numbers as a fresh build has; False: build again."""
    if preset.forces.per_edge or scene.topology.n_droplets != 1:
        return False
    c = constants(preset, x, scene.topology.faces)
    if c.ke != integrator.sim.ke:
        return False
    integrator.sim.set_constants(kg=c.kg, maxdisp=c.maxdisp)
    return True
