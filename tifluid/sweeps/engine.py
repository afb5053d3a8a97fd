"""Where a sweep's points run: Dask (dask.distributed), or this process.

- `workers == 1`, no scheduler: each point runs here, in turn, straight into its folder. Taichi
  starts once per process, so a point asking for another run.arch or run.threads than the first
  one fails (its BadInput is its row's message) and the others go on.
- a LocalCluster: `workers` processes on 127.0.0.1 (scheduler, workers and dashboard), one point
  at a time each (nthreads = 1), each process's BLAS threads set before it imports numpy
  (OMP/OPENBLAS/MKL_NUM_THREADS) and its Taichi threads by the point's run.threads;
- in this process and in each worker of the local cluster, the first point runs one step into a
  scratch folder before the points start (`warm_up`: imports, Taichi, the model's kernels),
  counted with the cluster's start (`start_s`), so that no point's time holds a process's start;
- `scheduler`: an existing cluster at that address (reached within CONNECT_S, else BadInput);
  its worker threads when reached are the engine's `workers` (for the overhead per point).

Every point runs with the same Taichi and BLAS threads (the sweep's `threads`) in all three, so its
metrics.csv has the same bytes whichever ran it.

No shared filesystem: on a worker a point runs in a scratch folder whose files come back to the
client as bytes (`run_point`'s "files"). Dask runs a lost worker's points again. Interrupted (a
KeyboardInterrupt while waiting), the sweep cancels its own tasks and closes a cluster it
started; it never stops workers it did not start.
"""
from __future__ import annotations

import io
import logging
import os
import shutil
import signal
import socket
import tempfile
import threading
import time
from contextlib import contextmanager, redirect_stderr, suppress
from dataclasses import dataclass, replace
from pathlib import Path

from tifluid.core.errors import BadInput
from tifluid.config import presets
from tifluid.sim import signals

CONNECT_S = 10.0
START_S = 120.0  # the local cluster's workers are up within this, or the sweep ends (TimeoutError)
WARM_PREFIX = "tifluid-warm-"  # warm_up's scratch folder (inside --out in this process)
GRACE_S = 0.6  # a closing cluster's busy workers get this long before they are killed
# Dask's own sampling, off or slowed on the local cluster (every core runs a point): a worker's
# statistical profiler takes the GIL every 10 ms and its GIL monitor every 1 ms from the one
# thread that runs the point, and each nanny reads its worker's memory every 100 ms
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.gil.enabled": False,
                 "distributed.admin.system-monitor.interval": "2s", "distributed.worker.memory.monitor-interval": "1s"}
BLAS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")


@dataclass(frozen=True)
class Job:
    """One point, as a worker needs it (plain data, pickled to the worker)."""
    index: int
    folder: str            # its folder's name under DIR/points
    data: dict             # the point's whole preset data
    source: str            # for messages: the sweep file and the point
    base_dir: str
    threads: int           # Taichi (run.threads) and BLAS threads


def worker_name() -> str:
    """This worker's Dask address, or host:pid outside a worker."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def read_tree(folder: Path) -> dict:
    """{relative path: bytes} of every file under `folder` (the lock file aside)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != ".lock"}


def run_point(job: Job, folder: str | None = None) -> dict:
    """Run one point into `folder`, or (on a worker) into a scratch folder whose files it returns.
    Never raises for the point's own failure: {"index", "status", "message", "wall_s", "worker",
    "files"}. A KeyboardInterrupt (here, in this process) passes."""
    from threadpoolctl import threadpool_limits

    from tifluid.sim import runner

    started = time.perf_counter()
    scratch = None if folder else Path(tempfile.mkdtemp(prefix="tifluid-sweep-"))
    out = Path(folder) if folder else scratch / "run"
    result = {"index": job.index, "status": "failed", "message": "", "worker": worker_name(), "files": {}}
    try:
        with threadpool_limits(limits=job.threads):
            preset = presets.from_dict(job.data, source=job.source, base_dir=job.base_dir)
            ran = runner.run(preset, out, overwrite=True, progress=False)
        result.update(status=ran.status, message=ran.message)
    except BadInput as exc:
        result["message"] = str(exc)
    except Exception as exc:  # one point's failure (a full scratch disk, a bug) is its row, not the sweep's end
        result["message"] = f"{type(exc).__name__}: {exc}"
    finally:
        result["wall_s"] = time.perf_counter() - started
        if scratch is not None:
            try:
                if out.is_dir():
                    result["files"] = read_tree(out)
            finally:
                shutil.rmtree(scratch, ignore_errors=True)
    return result


def warm_up(job: Job, parent: str | None = None) -> None:
    """Run `job`'s point for one step into a scratch folder (under `parent`, else the system's
    temporary folder) that is then removed: a process's start-up (imports, Taichi started with the
    points' arch and threads, the model's kernels compiled or loaded from Taichi's cache), paid
    once per process. A point that fails here fails again, with its message, when it runs."""
    scratch = Path(tempfile.mkdtemp(prefix=WARM_PREFIX, dir=parent))
    try:
        data = presets.merge(job.data, {"run": {"max_steps": 1}, "output": {"frames": False, "video": False,
                                                                             "gif": False}})
        with redirect_stderr(io.StringIO()):  # its "not converged within 1 step" is not the sweep's to say
            ran = run_point(replace(job, data=data), str(scratch / "run"))
        if ran["status"] == "interrupted":  # SIGINT while warming (the run took it): the sweep stops
            raise KeyboardInterrupt
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def blas_env(threads: int) -> dict:
    return {name: str(threads) for name in BLAS}


class Engine:
    """Runs jobs and hands each result to a callback as it comes: here, on a LocalCluster it
    starts, or on a scheduler it is given (`workers` None: count the scheduler's)."""

    def __init__(self, workers: int | None, scheduler: str | None, threads: int, say=print):
        self.workers, self.scheduler, self.threads, self.say = workers, scheduler, threads, say
        self.client = self.cluster = None
        self.address, self.dashboard, self.start_s = None, None, 0.0

    @property
    def in_process(self) -> bool:
        return self.workers == 1 and not self.scheduler

    def start(self) -> None:
        """Reach the scheduler, or start the local cluster (BadInput if a scheduler cannot be reached)."""
        t = time.perf_counter()
        if self.in_process:
            return
        from distributed import Client

        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout=CONNECT_S, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise BadInput(f"--scheduler {self.scheduler}: cannot reach a Dask scheduler within "
                               f"{CONNECT_S:g} s ({type(exc).__name__}); expected e.g. tcp://HOST:8786") from None
            self.address = self.scheduler
            self.workers = max(1, sum(self.client.nthreads().values()))  # the points it runs at once
        else:
            import dask
            from distributed import LocalCluster

            # no workers until the cluster is ours to close: a Ctrl-C while they start is then
            # a KeyboardInterrupt that close() follows by stopping every worker already spawned
            with dask.config.set(QUIET_WORKERS):  # the nannies hand this config to the worker processes they start
                self.cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                            silence_logs=logging.ERROR, env=blas_env(self.threads))
                self.client = Client(self.cluster, set_as_default=False)
                self.cluster.scale(self.workers)
                self.client.wait_for_workers(self.workers, timeout=START_S)
            self.address = self.cluster.scheduler_address
            self.dashboard = self.cluster.dashboard_link
            self.say(f"tifluid: sweep: local cluster of {self.workers} workers at {self.address}; dashboard: "
                     f"{self.dashboard}" + ("" if has_bokeh() else " (its pages need bokeh: pip install bokeh)"))
        self.start_s = time.perf_counter() - t

    def warm(self, job: Job, here: Path) -> None:
        """`warm_up` with `job` in this process (its scratch folder under `here`, inside --out) or
        on each worker of the local cluster (a remote cluster's workers are not ours to warm),
        counted in `start_s`: the points' own times then hold no process's start-up."""
        t = time.perf_counter()
        if self.in_process:
            warm_up(job, str(here))
        elif self.cluster is not None:
            self.client.run(warm_up, job)
        self.start_s += time.perf_counter() - t

    def run(self, jobs: list, points_dir: Path, on_result) -> None:
        """Run every job; on_result(result) on this thread as each ends (any order)."""
        if self.in_process:
            for job in jobs:
                result = run_point(job, str(points_dir / job.folder))
                on_result(result)
                if result["status"] == "interrupted":  # the run stopped on SIGINT: so does the sweep
                    raise KeyboardInterrupt
            return
        from distributed import as_completed

        futures = {self.client.submit(run_point, job, key=f"tifluid-point-{job.index}-{os.getpid()}-{time.time_ns()}",
                                      pure=False): job for job in jobs}
        try:
            for future in as_completed(futures, loop=self.client.loop):
                if future.status == "finished":
                    on_result(future.result())
                else:  # an error (a worker lost too often) or cancelled (by the scheduler, or another client)
                    on_result(lost(futures[future], future))
        finally:
            with ignored_signals():
                self.client.cancel([f for f in futures if not f.done()], force=True)

    def close(self) -> None:
        """Close the client, and the cluster if this engine started it (never a remote one's
        workers). A worker busy in a step cannot be told to stop: a worker process of our own
        cluster still there after GRACE_S is killed, so the sweep ends within 2 s."""
        with ignored_signals():
            if self.client is not None:
                with suppress(OSError, RuntimeError):
                    self.client.close(timeout=1)
            if self.cluster is not None:
                pids = [n.pid for n in self.cluster.workers.values() if getattr(n, "pid", None)]
                closing = threading.Thread(target=self.cluster.close, kwargs={"timeout": 5}, daemon=True)
                closing.start()
                closing.join(GRACE_S)
                if closing.is_alive():
                    for pid in pids:
                        with suppress(ProcessLookupError, PermissionError):
                            os.kill(pid, signal.SIGKILL)
                    closing.join(GRACE_S)
        self.client = self.cluster = None


def lost(job: Job, future) -> dict:
    """The failed row of a point whose task did not finish: its error, or how it ended."""
    why = future.exception() if future.status == "error" else future.status
    return {"index": job.index, "status": "failed", "message": f"lost: {why}", "wall_s": 0.0, "worker": "",
            "files": {}}


def has_bokeh() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


@contextmanager
def ignored_signals():
    """A second Ctrl-C while the sweep cleans up does not cut the clean-up short."""

    with signals.handled_by(lambda *_: None):
        yield
