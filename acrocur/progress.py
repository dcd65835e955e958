"""Progress of long work on a terminal: trials, successes, rate, time left; silent in a pipe."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    def __init__(self, total: int, *, stream: TextIO | None = None, enabled: bool | None = None):
        self.total = total
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.start = time.monotonic()
        self.done = 0
        self._last = 0.0
        self._first: int | None = None  # trials already done when this process started

    def __call__(self, skill: str, phase: str, done: int, successes: int) -> None:
        if self._first is None:
            self._first = done
        self.done = done
        now = time.monotonic()
        if not self.enabled or (now - self._last < 0.2 and done < self.total):
            return
        self._last = now
        rate = self.rate
        left = (self.total - done) / rate if rate > 0 else float("nan")
        self.stream.write(
            f"\r{skill:<10} {phase:<10} {done:>7}/{self.total} trials  {successes:>7} ok  "
            f"{rate:6.1f} trials/s  {_clock(left)} left "
        )
        self.stream.flush()

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.start

    @property
    def rate(self) -> float:
        """Trials per second simulated by this process (replayed batches do not count)."""
        fresh = self.done - (self._first or 0)
        return fresh / self.elapsed if self.elapsed > 0 else 0.0

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _clock(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"
