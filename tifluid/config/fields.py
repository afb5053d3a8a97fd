"""`spec`: how a preset key is declared (its default, range or choices, and doc). The preset schema
(tifluid.config.schema) and every model's own keys (tifluid.models.registry) are written with it."""
from __future__ import annotations

from dataclasses import field


def spec(default, *, range=None, choices=None, auto=False, doc=""):
    """A preset key: its default, allowed range (lo, hi) or choices, and whether a word stands for
    None: `auto=True` allows "auto", `auto="converge"` allows that word."""
    factory = (lambda: list(default)) if isinstance(default, list) else None
    meta = dict(range=range, choices=choices, auto="auto" if auto is True else auto, doc=doc)
    return field(default_factory=factory, metadata=meta) if factory else field(default=default, metadata=meta)
