"""Files written whole: to a temporary name in the same folder, then renamed into place.

A reader (a video player, a browser, a resumed run) never sees half a PNG, PLY, CSV or JSON.
"""
from __future__ import annotations

import contextlib
import itertools
import json
import os
from pathlib import Path

_serial = itertools.count()  # next() on it is atomic under the GIL


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside `path`; rename it onto `path` only if the block succeeds."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(21, "is a folder; expected a file name", str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    # A fresh name per call: two threads or processes writing the same path never share one.
    tmp = path.with_name(f".{path.stem}.{os.getpid()}-{next(_serial)}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def write_text(path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def write_json(path, obj) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")
