"""Kernels: everything that imports Taichi (the runtime, the paper step, Barnes-Hut, boundary
elements, surface gradients, sparse solves). The rest of the package sees numpy arrays."""
