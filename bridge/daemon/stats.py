"""The loop's figures, in structures whose size does not grow with the uptime.

- :class:`Histogram`: counts of durations in log-spaced bins (each 2.2 % wide, from 100 ns to half an
  hour) with the exact count, minimum and maximum. A percentile is read in O(bins) -- a few microseconds
  whatever the run's length -- and is within one bin (2.2 %) of the exact nearest-rank value, never below
  the minimum nor above the maximum (so one sample, or p100, is exact).
- :class:`Samples`: the newest N samples in a buffer allocated once (benchmarks and tests that want the
  raw values of the recent past).
- :class:`LoopStats`: counters and both of the above for tick lateness (jitter) and input-to-wire latency.

These are written by the loop and read by other threads (the ``stats`` reply, the summary): a reader
sees counters that may be one sample apart from each other, never a torn value (the interpreter's lock).
"""

from __future__ import annotations

import math
import time
from array import array
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Histogram", "LoopStats", "Samples", "percentile"]


def percentile(values: list[float], p: float) -> float:
    """The ``p``-th percentile (nearest rank) of ``values``; NaN when empty (benchmarks)."""
    if not values:
        return math.nan
    s = sorted(values)
    k = max(0, min(len(s) - 1, math.ceil(p / 100.0 * len(s)) - 1))
    return s[k]


class Histogram:
    """Durations (s) in log-spaced bins; see the module docstring."""

    SUB = 32  # bins per octave: each bin is 2^(1/32) - 1 = 2.2 % wide
    LOW = 1e-7  # bin 0 holds everything up to 100 ns
    OCTAVES = 34  # up to 1e-7 * 2^34 = 1718 s; longer ones go in the last bin

    __slots__ = ("_bins", "count", "max", "min", "total")

    def __init__(self) -> None:
        self._bins = array("q", bytes(8 * (self.SUB * self.OCTAVES + 1)))
        self.count = 0
        self.min = math.inf
        self.max = -math.inf
        self.total = 0.0

    def add(self, x: float) -> None:
        top = len(self._bins) - 1
        i = min(int(math.log2(x / self.LOW) * self.SUB) + 1, top) if x > self.LOW else 0  # NaN: bin 0
        self._bins[i] += 1
        self.count += 1
        self.total += x
        if x < self.min:
            self.min = x
        if x > self.max:
            self.max = x

    def __len__(self) -> int:
        return self.count

    def _upper(self, i: int) -> float:
        return float(self.LOW * 2.0 ** (i / self.SUB))

    def percentile(self, p: float) -> float | None:
        """The ``p``-th percentile (nearest rank), within one bin; ``None`` when empty."""
        n = self.count
        if n == 0:
            return None
        rank = max(1, min(n, math.ceil(p / 100.0 * n)))
        if rank == n:
            return self.max
        seen = 0
        c: int
        for i, c in enumerate(self._bins):
            seen += c
            if seen >= rank:
                value: float = min(max(self._upper(i), self.min), self.max)
                return value
        return self.max  # (not reached: the bins sum to count)


class Samples:
    """The newest ``capacity`` samples (floats), in a buffer allocated once at 8 bytes a sample.

    Indexing and iteration go oldest first.
    """

    __slots__ = ("_buf", "_n", "_next")

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self._buf = array("d", bytes(8 * capacity))  # written now: resident from the start
        self._next = 0
        self._n = 0

    def append(self, x: float) -> None:
        buf = self._buf
        i = self._next
        buf[i] = x
        i += 1
        self._next = 0 if i == len(buf) else i
        if self._n < len(buf):
            self._n += 1

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, k: int) -> float:
        n = self._n
        if not -n <= k < n:
            raise IndexError("sample index out of range")
        start = self._next - n  # the oldest (negative: wrapped)
        return self._buf[(start + (k % n)) % len(self._buf)]

    def __iter__(self) -> Iterator[float]:
        return iter(self.values())

    def values(self) -> list[float]:
        """The samples, oldest first."""
        buf, n, i = self._buf, self._n, self._next
        if n < len(buf):
            return buf[:n].tolist()
        return buf[i:].tolist() + buf[:i].tolist()


class Figure:
    """One measured quantity: a histogram over the whole run and the newest samples."""

    __slots__ = ("hist", "recent")

    def __init__(self, recent: int) -> None:
        self.hist = Histogram()
        self.recent = Samples(recent)

    def append(self, x: float) -> None:
        self.hist.add(x)
        self.recent.append(x)

    def __len__(self) -> int:
        return self.hist.count

    def __getitem__(self, k: int) -> float:
        return self.recent[k]

    def __iter__(self) -> Iterator[float]:
        return iter(self.recent)

    def values(self) -> list[float]:
        """The newest samples (up to the window), oldest first."""
        return self.recent.values()

    def ms(self, p: float | None) -> float | None:
        """The ``p``-th percentile (``None``: the maximum) in ms; ``None`` (JSON null) when empty."""
        h = self.hist
        if h.count == 0:
            return None
        v = h.max if p is None else h.percentile(p)
        assert v is not None
        return v * 1e3


RECENT = 8192  # newest samples kept raw (40 s of ticks at 200 Hz)


@dataclass
class LoopStats:
    """Counters and figures of one run (the demo's summary, the ``stats`` reply, the benchmarks)."""

    ticks: int = 0
    steps: int = 0
    writes: int = 0
    overruns: int = 0
    input_batches: int = 0
    messages: int = 0
    bad_messages: int = 0
    refused_steering: int = 0  # remote input from a client that does not hold the lease
    started_at: float = 0.0
    cpu_start: float = 0.0
    jitter: Figure = field(default_factory=lambda: Figure(RECENT))
    latency: Figure = field(default_factory=lambda: Figure(RECENT))
    worst_tracking: float = 0.0  # rad, |goal - present| over the run (after the first reading)
    limit_violations: int = 0  # goals outside the joint limits (must stay 0)
    read_gap_max: float = 0.0  # s, the longest time between two readings with positions
    last_read_ok: float | None = None  # clock time of the last reading with positions
    process_time: Callable[[], float] = time.process_time

    def summary(self, now: float) -> dict[str, Any]:
        """The figures as JSON values; cheap at any uptime (O(bins), no sort)."""
        wall = max(now - self.started_at, 1e-9)
        cpu = self.process_time() - self.cpu_start
        jit, lat = self.jitter, self.latency
        return {
            "ticks": self.ticks,
            "duration_s": wall,
            "rate_hz": self.ticks / wall,
            "overruns": self.overruns,
            "jitter_p50_ms": jit.ms(50),
            "jitter_p99_ms": jit.ms(99),
            "jitter_max_ms": jit.ms(None),
            "latency_count": len(lat),
            "latency_p50_ms": lat.ms(50),
            "latency_p99_ms": lat.ms(99),
            "latency_max_ms": lat.ms(None),
            "worst_tracking_deg": math.degrees(self.worst_tracking),
            "cpu_share": cpu / wall,
            "writes": self.writes,
            "limit_violations": self.limit_violations,
            "read_gap_max_ms": self.read_gap_max * 1e3,
            "messages": self.messages,
            "bad_messages": self.bad_messages,
            "refused_steering": self.refused_steering,
        }
