"""Somlo's model: Fruchterman-Reingold relaxation of the whole scene (tifluid.kernels.solver's step).

Every droplet's vertices live in one Simulation, so the all-pairs repulsion also acts between
droplets: by the paper's formula they push each other apart and never merge. The box clamp is
the scene's BoxClamp collider. Constants (kg, ke, maxdisp) are the scene's, one set for all.
"""
from __future__ import annotations

import numpy as np

from tifluid.core.errors import BadInput
from tifluid.kernels.solver import Simulation
from tifluid.models import Integrator


class PaperRelaxation(Integrator):
    converged = False  # a relaxation runs its steps; it has no convergence test
    multi_step = True  # step(state, n) makes n steps and reads the positions back once

    def __init__(self, scene, state, constants, dtype="f32", arch="cpu", repulsion="direct", theta=0.5,
                 threads=None):
        box = scene.box
        self.sim = Simulation(state.x, scene.topology.faces, kg=constants.kg, ke=constants.ke,
                              maxdisp=constants.maxdisp, box=(1e9,) * 3 if box is None else [2 * h for h in box.half],
                              dtype=dtype, arch=arch, edge_inv_ke=constants.edge_inv_ke, repulsion=repulsion,
                              theta=theta, threads=threads)

    def step(self, state, n: int = 1) -> None:
        """n relaxation steps; the state's positions are read back once, at the end."""
        self.sim.step_count = state.step
        try:
            self.sim.step(n)
        finally:  # a divergence leaves the half-applied step in the state, as the Simulation has it
            state.x, state.step = self.sim.vertices, self.sim.step_count

    def rebuild(self, scene, state) -> None:
        """The paper's model keeps its start mesh (its constants are that mesh's): the same faces go
        on from `state`; others are refused."""
        if not np.array_equal(scene.topology.faces, self.sim.faces):
            raise BadInput(f"the paper's model keeps its start mesh of {len(self.sim.faces)} faces; expected it, "
                           f"got {len(scene.topology.faces)} faces")
        self.load(state)

    def load(self, state) -> None:
        """Take positions from the state (a reset, a poke, a resumed checkpoint)."""
        self.sim.set_vertices(state.x)
        self.sim.step_count = state.step

    def metrics(self, state) -> dict:
        return {}

    def close(self) -> None:
        self.sim.close()

    @property
    def constants(self) -> dict:
        return {"kg": self.sim.kg, "ke": self.sim.ke, "maxdisp": self.sim.maxdisp}
