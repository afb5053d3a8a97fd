"""Physical models, one subpackage each, every one a plugin (tifluid.models.registry): its
package's `MODEL` (a registry.Model) names it, declares its preset keys and capabilities, and
builds its integrator. `paper` is Somlo's relaxation; `tension` least area at fixed volume
(`surface-tension`); `liquid` potential flow.

Every integrator has the same interface (`Integrator` below gives the defaults):

    integrator, state = MODEL.build(preset, scene, state)  # the start state may be the model's own
    integrator.step(state)        # advance `state` (tifluid.core.state.State) by one step, in place;
    integrator.step(state, n)     #   with `multi_step = True`: n steps at once (fewer if it stops);
                                  #   it also writes its persistent numbers into the state: per-vertex
                                  #   arrays into `state.extra`, everything else into `state.held`
    integrator.rebuild(scene, state)   # the scene's topology changed (remesh, merge, split)
    integrator.accepts(scene)     # whether it can rebuild for that scene (else the model builds
                                  #   another from the state: a liquid drop landing on a wall)
    integrator.load(state)        # go on from another state on the same topology (a reset, a poke,
                                  #   a checkpoint), reading its numbers back from `state.held` and
                                  #   `state.extra` (afresh where they are missing); by default a
                                  #   rebuild on the same scene
    integrator.metrics(state)     # dict of the model's own metric columns (may be empty)
    integrator.converged          # statics: True once the convergence test passed (else False)
    integrator.dt                 # seconds per step for a timed model; None for an untimed one
    integrator.constants          # dict of its constants that run.json records (may be empty)
    integrator.merge_gap          # the gap (mean edge lengths) at which its drops merge or stop;
                                  #   None: the preset's [forces] merge_gap
    integrator.close()            # free Taichi memory

An integrator sees a Scene and a State; it never reads presets or writes files (its factory
reads the preset). Whatever it needs to go on exactly where it was is in the State after every
step, so a checkpoint taken at any step resumes it exactly (see tifluid.core.state).
"""


class Integrator:
    """The defaults of the integrator interface above: an untimed model without constants or a
    convergence test, stepping once per call."""
    multi_step = False
    converged = False
    dt = None
    merge_gap = None

    @property
    def constants(self) -> dict:
        return {}

    def accepts(self, scene) -> bool:
        return True

    def rebuild(self, scene, state) -> None:
        raise NotImplementedError

    def load(self, state) -> None:
        self.rebuild(self.scene, state)

    def metrics(self, state) -> dict:
        return {}

    def close(self) -> None:
        pass
