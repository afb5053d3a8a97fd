"""Progress for a stderr that is not a terminal (a log file, CI): a few plain lines, not `\\r` updates."""
from __future__ import annotations

import sys
import time


class PlainProgress:
    """tqdm's update/close, printing one line at every tenth of `total` (and at the end)."""

    def __init__(self, total: int, initial: int = 0, desc: str | None = None, file=None, every: float = 0.1):
        self.total, self.n, self.desc = max(int(total), 0), int(initial), desc or "progress"
        self.file = file or sys.stderr
        self.step = max(1, round(self.total * every))
        self.next = (self.n // self.step + 1) * self.step
        self.started = time.perf_counter()

    def update(self, n: int = 1) -> None:
        self.n += n
        if self.n >= self.next or self.n >= self.total:
            self.next = (self.n // self.step + 1) * self.step
            percent = 100 * self.n // self.total if self.total else 100
            elapsed = time.perf_counter() - self.started
            print(f"{self.desc}: {self.n}/{self.total} steps ({percent}%, {elapsed:.1f} s)", file=self.file, flush=True)
            if self.n >= self.total:
                self.next = float("inf")

    def close(self) -> None:
        pass
