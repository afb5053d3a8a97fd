"""The one place that starts Taichi.

Everything else imports `taichi` through here so that the environment is set before
Taichi loads (no banner, no version check over the network) and `ti.init` runs once.

Taichi's C++ core writes its own messages straight to file descriptors 1 and 2 (stdout is for
data): "libcuda.so lib not found", "RHI Error: Can not create Vulkan instance", and, with two
processes at once, "Lock .../ticache.lock failed" when the kernel cache is opened (in `ti.init`)
and written back (when Taichi shuts down). Those moments run inside `_captured`, so the user
sees at most tifluid's own line ("no GPU found: running on the CPU").

Taichi's compile-time location strings are made cheaper (`_position`, see there) on the Taichi
versions whose code it was checked against (PATCHED_TAICHI) and only while Taichi's class still
has what it relies on; TAICHI_PATCHED says whether it applies in this process. Setting the
environment variable TIFLUID_TAICHI_PATCH=0 before tifluid starts Taichi leaves Taichi as it is
(its compile errors then draw carets under the failing code again, at the cost of a slower first
compile in each process).
"""
from __future__ import annotations

import atexit
import contextlib
import inspect
import io
import os
import sys
import threading
import tempfile
import weakref

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")

import taichi as ti  # noqa: E402
try:  # Taichi's internals: a later Taichi may move them, and then it is left as it is
    from taichi.lang.ast import ast_transformer_utils as _ast_utils  # noqa: E402
except ImportError:
    _ast_utils = None

# The Taichi versions whose ASTTransformerContext (get_pos_info and the attributes it reads:
# self.file, self.lineno_offset, self.func.func.__name__, self.src) `_position` was checked
# against: taichi/lang/ast/ast_transformer_utils.py is the same file in 1.7.0 to 1.7.4, and the
# package pins >=1.7.3. Any other version keeps Taichi's own get_pos_info.
PATCHED_TAICHI = ((1, 7, 3), (1, 7, 4))
_POSITION_ATTRIBUTES = ("file", "lineno_offset", "func", "src")


def _position(self, node) -> str:
    """Where a kernel's AST node is, for Taichi's compile errors: file, line, function and the
    source line. Taichi 1.7 builds this string for every node of every kernel it compiles, drawing
    caret hints with textwrap, whether or not an error comes: that was half of its front end, which
    runs again in every process (its offline cache skips only LLVM). This keeps the location and
    drops the carets; the cache keys are unchanged (the string is not part of the IR's hash)."""
    return (f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'
            f"{self.src[node.lineno - 1]}\n")


def _position_fits(version, context) -> bool:
    """Whether `_position` may stand in for `context.get_pos_info` under Taichi `version`: a
    version in PATCHED_TAICHI, and a context class whose get_pos_info(self, node) reads, and whose
    __init__ sets, the attributes `_position` reads."""
    try:
        if tuple(version)[:3] not in PATCHED_TAICHI:
            return False
        get, init = context.get_pos_info, context.__init__
        if list(inspect.signature(get).parameters) != ["self", "node"]:
            return False
        return all(name in get.__code__.co_names and name in init.__code__.co_names
                   for name in _POSITION_ATTRIBUTES)
    except (AttributeError, TypeError, ValueError):
        return False


def _patch_taichi() -> bool:
    if os.environ.get("TIFLUID_TAICHI_PATCH", "").strip() == "0":
        return False
    context = getattr(_ast_utils, "ASTTransformerContext", None)
    if not _position_fits(getattr(ti, "__version__", ()), context):
        return False
    context.get_pos_info = _position
    return True


TAICHI_PATCHED = _patch_taichi()

from tifluid.core.errors import BadInput, Interrupted  # noqa: E402

_state: dict = {}

DTYPES = {"f32": ti.f32, "f64": ti.f64}


def init(arch: str = "cpu", threads: int | None = None) -> str:
    """Start Taichi once per process and return the arch it really runs on ("x64", "cuda", ...).

    A later call with the same arch, and the same or no thread count, is free. Taichi cannot
    change arch or threads without destroying every field made so far, so asking for another
    is a BadInput, not a silent restart.
    """
    if _state:
        if _state["want"][0] != arch or (threads and threads != _state["want"][1]):
            running = f"{_state['want'][0]} with {_state['want'][1] or 'all'} threads"
            raise BadInput(f"run.arch / run.threads: Taichi already runs on {running} in this process; "
                           f"expected the same (got {arch} with {threads or 'all'} threads)")
        return _state["arch"]
    kwargs = dict(arch=_gpu() if arch == "gpu" else ti.cpu, offline_cache=True, default_fp=ti.f32,
                  log_level=ti.WARN)
    if threads:
        kwargs["cpu_max_num_threads"] = int(threads)
    # ti.init also prints "[Taichi] Starting on arch=..."; the arch it starts on is returned
    # (and recorded in run.json) instead.
    with _captured():
        ti.init(**kwargs)
        _first_kernel()  # opens the kernel cache now, inside the capture
    atexit.register(shut_down)
    _state.update(want=(arch, threads or 0), arch=ti.lang.impl.current_cfg().arch.name)
    if arch == "gpu" and _state["arch"] not in ("cuda", "vulkan"):
        print("tifluid: no GPU found: running on the CPU", file=sys.stderr)
    return _state["arch"]


def _gpu():
    """CUDA, else Vulkan, else the CPU. Not `ti.gpu`: its OpenGL probe can crash the process on a
    machine without a GPU."""
    from taichi._lib import core

    with _captured():
        if core.with_cuda():
            return ti.cuda
        if core.with_vulkan():
            return ti.vulkan
    return ti.cpu


class Pool:
    """Taichi field sets shared by every live object of one layout.

    A kernel taking fields as template arguments compiles once per field set (0.3-1 s in each
    process), so all the Simulations, Renderers or Glasses of one layout work in one set: the
    kernels compile once however many of them are alive, and keep the compile-time sizes of the
    fields. A set holds one object's data at a time, its owner's: `claim` hands it to another
    object, and the one before is told first (by the `leave` it gave, say to keep its data on the
    host; each class says what it keeps). `make(*layout, *room)` builds a set; `share` replaces a
    set with less room than asked for by one with the room of both (the kernels then compile again,
    once; its owner's `leave` runs first, then the data in the old set is lost).
    Hold `lock` while using a set: two objects of one layout never interleave their kernels."""

    def __init__(self, make):
        self.make, self._sets = make, {}
        self.lock = threading.RLock()

    def share(self, layout: tuple, room: tuple = ()):
        """The set of `layout`, with at least `room` (a tuple of sizes)."""
        fields = self._sets.get(layout)
        if fields is not None and all(need <= have for need, have in zip(room, fields.room)):
            return fields
        if fields is not None:
            room = tuple(map(max, room, fields.room))
            owner = fields.owner[0]() if fields.owner else None
            if owner is not None and fields.owner[1] is not None:  # its owner keeps what it keeps
                fields.owner[1](owner, fields)
            fields.destroy()
        fields = self._sets[layout] = self.make(*layout, *room)
        fields.room, fields.owner = room, None
        return fields

    @staticmethod
    def claim(fields, user, leave=None) -> bool:
        """Make `user` the owner of `fields`: whether it was already (its data is still in them).
        `leave(user, fields)` is called when another object claims them."""
        if fields.owner is not None:
            owner, owner_leave = fields.owner[0](), fields.owner[1]
            if owner is user:
                return True
            if owner is not None and owner_leave is not None:
                owner_leave(owner, fields)
        fields.owner = (weakref.ref(user), leave)
        return False

    @staticmethod
    def release(fields, user) -> None:
        """`user` is done with `fields` (closed): the data in them is nobody's."""
        if fields.owner is not None and fields.owner[0]() is user:
            fields.owner = None


def _first_kernel() -> None:
    @ti.kernel
    def nothing():
        for _ in range(1):
            pass

    nothing()


@contextlib.contextmanager
def _captured():
    """Run a block with file descriptors 1 and 2 (and sys.stdout/err) pointing at a temporary
    file; if the block fails, what it wrote goes to stderr after the error's own message."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    with tempfile.TemporaryFile() as tmp:
        saved = [os.dup(fd) for fd in (1, 2)]
        try:
            for fd in (1, 2):
                os.dup2(tmp.fileno(), fd)
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                yield
        except BaseException:
            failed = True
            raise
        else:
            failed = False
        finally:
            for fd, copy in zip((1, 2), saved):
                os.dup2(copy, fd)
                os.close(copy)
            if failed:
                tmp.seek(0)
                sys.stderr.write(tmp.read().decode(errors="replace"))


def shut_down() -> None:
    """Shut Taichi down (at exit) while its messages are captured: it writes the kernel cache back
    then. Fields and ndarrays left alive are released by Taichi as having no program. Once only."""
    if not _state or _state.get("down"):
        return
    _state["down"] = True
    try:
        with _captured():
            ti.reset()
    except Exception:  # pragma: no cover - nothing useful to say at exit
        pass


_stop = threading.Event()


def request_stop() -> None:
    """Ask long kernel loops (the paper's all-pairs and Barnes-Hut terms) to stop at their next chunk."""
    _stop.set()


def stop_requested() -> bool:
    return _stop.is_set()


def clear_stop() -> None:
    _stop.clear()


def check_stop() -> None:
    """Raise Interrupted if a stop was requested: long loops call this between their chunks."""
    if _stop.is_set():
        raise Interrupted("interrupted inside a step")


def current_arch() -> str | None:
    return _state.get("arch")


def threads() -> int:
    """Threads the CPU backend uses (what run.json records)."""
    n = _state.get("want", ("cpu", 0))[1]
    return n or (os.cpu_count() or 1)
