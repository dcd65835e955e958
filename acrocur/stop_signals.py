"""Ctrl-C and SIGTERM stop a run between batches, never inside one.

While a :class:`StopOnSignals` block runs, the first SIGINT or SIGTERM only notes the request;
the curriculum checks it after each batch it has written (:meth:`check`) and ends the run
there with :class:`Interrupted`, so no trial in flight is cut off half-written and the run
resumes exactly. A second signal acts at once (the default handlers are back): what was
written stays whole, only the batch in flight is lost.
"""

from __future__ import annotations

import signal
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(Exception):
    """The run stopped on a signal after its last whole batch."""

    def __init__(self, signal_name: str, trials: int):
        super().__init__(f"stopped by {signal_name} after {trials} trials")
        self.signal_name = signal_name
        self.trials = trials  # trials in the log when it stopped


class StopOnSignals:
    def __init__(self) -> None:
        self.requested: str | None = None  # the signal's name, once one came
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopOnSignals:
        for sig in SIGNALS:
            self._previous[sig] = signal.signal(sig, self._note)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _note(self, signum: int, frame: FrameType | None) -> None:
        self.requested = signal.Signals(signum).name
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # a second signal is not held back

    def check(self, trials: int) -> None:
        """Raise :class:`Interrupted` if a stop was asked for; ``trials``: in the log now."""
        if self.requested is not None:
            raise Interrupted(self.requested, trials)
