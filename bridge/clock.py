"""The one clock interface: every component that needs time takes a :class:`Clock`.

:class:`SystemClock` is ``time.monotonic``/``time.sleep``; :class:`FakeClock` moves only when told to
(``sleep`` advances it), so a 10-second run is a millisecond test with exact times.

Where the true time of day matters (SGP4 at the true UTC instant, ``bridge.daemon.track``), a clock also
tells it: :func:`utc_now` is ``clock.utc()`` (POSIX seconds, UTC) where the clock has one -- the system's
``time.time``, or a fake clock's fixed epoch plus its time --, else the system's.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol

__all__ = ["Clock", "FakeClock", "InterruptibleClock", "SystemClock", "utc_now"]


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

    def utc(self) -> float:
        """POSIX seconds (UTC) now."""
        return time.time()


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

    def __init__(self, start: float = 0.0, *, utc_at_zero: float = 1.5e9) -> None:
        self._now = start
        self.sleeps: list[float] = []
        self.utc_at_zero = utc_at_zero  # the UTC instant (POSIX s) at monotonic time 0

    def utc(self) -> float:
        """POSIX seconds (UTC): ``utc_at_zero`` plus the fake time."""
        return self.utc_at_zero + self._now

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


def utc_now(clock: Clock) -> float:
    """POSIX seconds (UTC) now, on ``clock`` where it tells the time of day, else the system's."""
    utc = getattr(clock, "utc", None)
    return float(utc()) if callable(utc) else time.time()
