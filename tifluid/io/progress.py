"""Progress on stderr (stdout is for data): a tqdm bar on a terminal, a few plain lines elsewhere
(a log file, CI), or nothing. Shared by a run (tifluid.sim.runner) and a report's members."""
from __future__ import annotations

import sys
import time

from tqdm import tqdm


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


class _NoProgress:
    def update(self, n):
        pass

    def close(self):
        pass


def progress_bar(enabled: bool, total: int, initial: int = 0, desc: str | None = None):
    """A tqdm bar on stderr (stdout is for data), or one that does nothing."""
    if not enabled:
        return _NoProgress()
    if not sys.stderr.isatty():  # a log file or CI: a line every 10%, not \r updates
        return PlainProgress(total, initial, desc)
    return tqdm(total=total, initial=initial, desc=desc, file=sys.stderr, unit="step", dynamic_ncols=True,
                leave=False)
