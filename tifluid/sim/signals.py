"""SIGINT and SIGTERM handed to a handler for the length of a block: what the CLI (any command)
and a run (its own stop) both do."""
import os
import signal
import threading
from contextlib import contextmanager


@contextmanager
def handled_by(handler):
    """SIGINT and SIGTERM call `handler(signum, frame)` inside the block, the previous handlers come
    back after it. Only the main thread may set handlers: elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def interrupt(signum, frame):
    """SIGINT and SIGTERM: KeyboardInterrupt (exit 130, one line), but never inside an import.

    A library that imports its optional parts under `except BaseException` (trimesh does) would
    swallow the interrupt or turn it into an ImportError; during an import the signal is sent
    again 50 ms later instead. A run's step loop installs its own handlers (runner.stop_on_signals).
    """
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            retry = threading.Timer(0.05, os.kill, (os.getpid(), signum))
            retry.daemon = True
            retry.start()
            return
        frame = frame.f_back
    raise KeyboardInterrupt
