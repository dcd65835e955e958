"""Progress of long work: trials, successes, rate, time left.

On a terminal one line rewritten in place; in a file or pipe (an overnight run's log) a line of
its own at each new skill or phase, every ``LINE_EVERY`` seconds, and at the end.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

LINE_EVERY = 30.0  # s between progress lines in a file or pipe


class Progress:
    def __init__(self, total: int, *, stream: TextIO | None = None, enabled: bool | None = None):
        self.total = total
        self.stream = stream or sys.stderr
        self.enabled = True if enabled is None else enabled
        self.terminal = self.stream.isatty()
        self._stage: tuple[str, str] | None = None  # the skill and phase last shown
        self.start = time.monotonic()
        self.done = 0
        self._last = 0.0
        self._first: int | None = None  # trials already done when this process started
        self.offset = 0  # trials of the run that are not this work's (see count_from)

    def count_from(self, trials: int) -> None:
        """Count this work's trials from the run's ``trials``-th: a phase by hand on a run
        that holds trials already shows its own (its ``--trials`` is the total), not the
        run's."""
        self.offset = trials

    def __call__(self, skill: str, phase: str, done: int, successes: int) -> None:
        """``done``: the run's trials so far (shown from ``count_from``); ``successes``: as
        the caller counts them."""
        if self._first is None:
            self._first = done
        done -= self.offset
        self.done = done
        now = time.monotonic()
        if not self.enabled:
            return
        # a phase's first word: "recovery 3/40" is the recovery fit's third generation
        stage = (skill, phase.split()[0])
        every = 0.2 if self.terminal else LINE_EVERY
        if stage == self._stage and now - self._last < every and done < self.total:
            return
        self._last, self._stage = now, stage
        rate = self.rate
        left = (self.total - done) / rate if rate > 0 else float("nan")
        line = (
            f"{skill:<10} {phase:<10} {done:>7}/{self.total} trials  {successes:>7} ok  "
            f"{rate:6.1f} trials/s  {_clock(left)} left"
        )
        self.stream.write(f"\r{line} " if self.terminal else f"{line}\n")
        self.stream.flush()

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.start

    @property
    def rate(self) -> float:
        """Trials per second simulated by this process (replayed batches do not count)."""
        fresh = self.done - ((self._first or 0) - self.offset)
        return fresh / self.elapsed if self.elapsed > 0 else 0.0

    def close(self) -> None:
        if self.enabled and self.terminal:
            self.stream.write("\n")
            self.stream.flush()


def _clock(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"
