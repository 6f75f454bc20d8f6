"""The one clock interface: every component that needs time takes a :class:`Clock`.

:class:`SystemClock` is ``time.monotonic``/``time.sleep``; :class:`FakeClock` moves only when told to
(``sleep`` advances it), so a 10-second run is a millisecond test with exact times.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol

__all__ = ["Clock", "FakeClock", "InterruptibleClock", "SystemClock"]


class Clock(Protocol):
    def monotonic(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class SystemClock:
    """The real monotonic clock."""

    def monotonic(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


class InterruptibleClock(SystemClock):
    """The real clock whose ``sleep`` ends early when ``stop`` is set (a reader thread that sleeps
    between rescans of a missing device notices a stop request at once)."""

    def __init__(self, stop: threading.Event) -> None:
        self._stop = stop

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self._stop.wait(seconds)


class FakeClock:
    """A monotonic clock that moves only when told to (``sleep`` advances it)."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = start
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self._now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.advance(max(seconds, 0.0))

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError(f"cannot go back in time ({seconds} s)")
        self._now += seconds

    def advance_to(self, t: float) -> None:
        self._now = max(self._now, t)
