"""Core: what a simulation is made of, as plain data (no Taichi): Topology, State, Scene, errors."""
