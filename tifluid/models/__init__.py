"""Physical models, one file each. A model file provides an integrator class:

    integrator = Model(scene, dtype=..., **its own parameters)   # built by tifluid.sim.build
    integrator.step(state)        # advance `state` (tifluid.core.state.State) by one step, in place
    integrator.rebuild(scene, state)   # the scene's topology changed (remesh, merge, split)
    integrator.load(state)        # optional: go on from another state on the same topology (a
                                  # reset, a poke, a checkpoint); without it the driver rebuilds
    integrator.metrics(state)     # dict of the model's own metric columns (may be empty)
    integrator.converged          # statics: True once the convergence test passed
    integrator.close()            # free Taichi memory

An integrator sees a Scene and a State; it never reads presets or writes files.
`paper` is Somlo's relaxation; `tension` least area at fixed volume; `liquid` potential flow.
"""
