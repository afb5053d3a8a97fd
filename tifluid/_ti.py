"""The one place that starts Taichi.

Everything else imports `taichi` through here so that the environment is set before
Taichi loads (no banner, no version check over the network) and `ti.init` runs once.
"""
from __future__ import annotations

import contextlib
import os

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")

import taichi as ti  # noqa: E402

_state: dict = {}

DTYPES = {"f32": ti.f32, "f64": ti.f64}


def init(arch: str = "cpu", threads: int | None = None) -> str:
    """Start Taichi once per process and return the arch it really runs on ("x64", "cuda", ...).

    A later call with the same arch, and the same or no thread count, is free. A call asking
    for another arch or thread count restarts Taichi, which invalidates every field made
    before: only do that between jobs.
    """
    if _state and not threads and _state["want"][0] == arch:
        return _state["arch"]  # no thread count asked for: whatever is running will do
    want = (arch, threads or 0)
    if _state.get("want") == want:
        return _state["arch"]
    if _state:
        ti.reset()
    kwargs = dict(arch=ti.gpu if arch == "gpu" else ti.cpu, offline_cache=True,
                  default_fp=ti.f32, log_level=ti.WARN)
    if threads:
        kwargs["cpu_max_num_threads"] = int(threads)
    # ti.init prints "[Taichi] Starting on arch=..." to stdout, which is for data; the arch
    # it starts on is returned (and recorded in run.json) instead.
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        ti.init(**kwargs)
    _state.update(want=want, arch=ti.lang.impl.current_cfg().arch.name)
    return _state["arch"]


def current_arch() -> str | None:
    return _state.get("arch")


def threads() -> int:
    """Threads the CPU backend uses (what run.json records)."""
    n = _state.get("want", ("cpu", 0))[1]
    return n or (os.cpu_count() or 1)
