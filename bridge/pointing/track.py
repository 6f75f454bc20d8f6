"""Sampling a moving target into the ``(t, az, el)`` track the pass planner takes (pure: the positions
come from the callable given, the times from the caller)."""

from __future__ import annotations

import math
from collections.abc import Callable
from datetime import datetime, timedelta

from bridge.pointing.geodesy import AzEl
from bridge.pointing.planner import Sample

__all__ = ["sample_track"]


def sample_track(
    azel_at: Callable[[datetime], AzEl],
    start: datetime,
    *,
    t0: float,
    duration_s: float,
    step_s: float = 1.0,
) -> list[Sample]:
    """``(t0 + k * step_s, az, el)`` for ``k = 0 ..`` until ``duration_s`` is covered (the last sample at
    or past it): ``azel_at`` is asked for the instants ``start + k * step_s``. ``t0`` is ``start`` on the
    caller's time base (the daemon's clock), so the plan's times are that clock's."""
    if not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f"duration_s: {duration_s!r} is not a non-negative number of seconds")
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise ValueError(f"step_s: {step_s!r} is not a positive number of seconds")
    count = math.ceil(duration_s / step_s - 1e-9) + 1
    out: list[Sample] = []
    for k in range(count):
        where = azel_at(start + timedelta(seconds=k * step_s))
        out.append((t0 + k * step_s, where.az, where.el))
    return out
