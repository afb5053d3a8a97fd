"""The simulation loop: a preset built into a scene, a state and an integrator (build), stepping
with topology changes (driver), saved and restored whole (checkpoint), and run into a run folder
with outputs, signals and timings (runner, signals)."""
