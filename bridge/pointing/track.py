"""A moving target as a joint trajectory: sampling it into the ``(t, az, el)`` track the pass planner
takes, and the planned pass in the compact form the daemon's loop follows each tick (pure: the positions
come from the callable given, the times from the caller).

:func:`plan_track` is :func:`~bridge.pointing.planner.plan_pass` plus one rule of its own: samples no pose
reaches *before* the first one that is reachable (a satellite not risen yet) take that first reachable
pose, so the rig moves there ahead of time and waits (it unwinds a cable wrap, turns to the rising point)
instead of holding where it is until the target rises and then chasing it. Samples no pose reaches after
it hold the last pose, as in the planner. :class:`TrackPlan` is what crosses from the planner's process to
the loop: a few flat tuples, and :meth:`TrackPlan.locate` / :meth:`TrackPlan.pose` cost a microsecond or
two per tick.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Literal

from bridge.pointing.geodesy import AzEl
from bridge.pointing.planner import KEYHOLE_TOLERANCE, Overrun, Sample, _overruns, plan_pass
from bridge.pointing.poses import MotionLimits, PanTiltLimits, Pose, angle_between, enu_of_pose

__all__ = ["TrackPlan", "plan_track", "sample_track"]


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
    return [
        (t0 + k * step_s, w.az, w.el)
        for k, w in enumerate(map(azel_at, sample_instants(start, duration_s, step_s)))
    ]


def sample_instants(start: datetime, duration_s: float, step_s: float) -> list[datetime]:
    """``start + k * step_s`` for ``k = 0 ..`` until ``duration_s`` is covered (the last at or past it)."""
    if not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f"duration_s: {duration_s!r} is not a non-negative number of seconds")
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise ValueError(f"step_s: {step_s!r} is not a positive number of seconds")
    count = math.ceil(duration_s / step_s - 1e-9) + 1
    return [start + timedelta(seconds=k * step_s) for k in range(count)]


@dataclass(frozen=True)
class TrackPlan:
    """A planned track: per sample its time ``t`` (s, the daemon's clock), the joint target ``pan``,
    ``tilt`` (rad), the target's ``az``, ``el`` (rad), how the pose reaches it (``kind``: ``direct``,
    ``flipped``, ``keyhole`` or ``hold``), the pointing error (rad) and, for a hold, why (``hold``:
    ``below every reachable pose`` or ``outside the joint limits``); the stretches that outrun the motion
    limits, and the seconds the slew to the first pose takes."""

    t: tuple[float, ...]
    pan: tuple[float, ...]
    tilt: tuple[float, ...]
    az: tuple[float, ...]
    el: tuple[float, ...]
    kind: tuple[str, ...]
    error: tuple[float, ...]
    hold: tuple[str | None, ...]
    overruns: tuple[Overrun, ...] = ()
    slew_s: float = 0.0

    def __len__(self) -> int:
        return len(self.t)

    @property
    def end(self) -> float:
        return self.t[-1]

    def locate(self, t: float, hint: int = 0) -> int:
        """The sample ``i`` with ``t[i] <= t < t[i + 1]`` (0 before the first, the last after the end),
        searched forward from ``hint`` (the loop's last answer: O(1) per tick), else by bisection."""
        ts = self.t
        last = len(ts) - 1
        if not (0 <= hint <= last and ts[hint] <= t):
            return max(bisect.bisect_right(ts, t) - 1, 0)
        i = hint
        while i < last and ts[i + 1] <= t:
            if i - hint > 8:  # far from the hint (a first call, a jump): search instead
                return bisect.bisect_right(ts, t) - 1
            i += 1
        return i

    def pose(self, t: float, i: int) -> tuple[float, float]:
        """The joint target ``(pan, tilt)`` at ``t`` (rad): linear between samples ``i`` and ``i + 1``."""
        ts = self.t
        if i + 1 >= len(ts) or t <= ts[i]:
            return (self.pan[i], self.tilt[i])
        f = (t - ts[i]) / (ts[i + 1] - ts[i])
        p0, q0 = self.pan[i], self.tilt[i]
        return (p0 + f * (self.pan[i + 1] - p0), q0 + f * (self.tilt[i + 1] - q0))

    def azel(self, t: float, i: int) -> tuple[float, float]:
        """The target's azimuth in [0, 2 pi) and elevation (rad) at ``t``, between samples ``i``, ``i+1``."""
        ts = self.t
        az, el = self.az[i], self.el[i]
        if i + 1 < len(ts) and t > ts[i]:
            f = min((t - ts[i]) / (ts[i + 1] - ts[i]), 1.0)
            az += f * math.remainder(self.az[i + 1] - az, math.tau)
            el += f * (self.el[i + 1] - el)
        az %= math.tau
        return (0.0 if az == math.tau else az, el)

    def overrun_after(self, t: float) -> Overrun | None:
        """The first stretch beyond the motion limits that has not ended at ``t``."""
        return next((o for o in self.overruns if o.t_end > t), None)


def plan_track(
    samples: Sequence[Sample],
    *,
    current: Pose,
    limits: PanTiltLimits,
    motion: MotionLimits,
    north_pan: float = 0.0,
    now: float | None = None,
    keyhole_tolerance: float = KEYHOLE_TOLERANCE,
) -> TrackPlan:
    """:func:`~bridge.pointing.planner.plan_pass` over ``samples`` from ``current``, with the samples
    before the first reachable one moved to its pose (see the module docstring)."""
    plan = plan_pass(
        samples,
        current=current,
        limits=limits,
        motion=motion,
        north_pan=north_pan,
        now=now,
        keyhole_tolerance=keyhole_tolerance,
    )
    poses = plan.poses
    first = next((i for i, p in enumerate(poses) if p.kind != "unreachable"), None)
    pan = [p.pan for p in poses]
    tilt = [p.tilt for p in poses]
    kind = ["hold" if p.kind == "unreachable" else p.kind for p in poses]
    hold = [p.unreachable.hold_note() if p.unreachable is not None else None for p in poses]
    overruns = plan.overruns
    slew = plan.slew_s
    error = [p.error for p in poses]
    if first is not None and first > 0:
        for i in range(first):
            pan[i], tilt[i] = poses[first].pan, poses[first].tilt
            _, az, el = samples[i]
            target = (math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el))
            error[i] = angle_between(enu_of_pose(pan[i], tilt[i], north_pan), target)
        # the slew to the waiting pose starts now: report it if it cannot end before the target rises
        slew = max(
            motion.move_time(poses[first].pan - current.pan),
            motion.move_time(poses[first].tilt - current.tilt),
        )
        moved = [dataclasses.replace(p, pan=pan[i], tilt=tilt[i]) for i, p in enumerate(poses)]
        overruns = tuple(_overruns(moved, motion))  # the jump at the rise is gone
        if now is not None and now + slew > poses[first].t:
            d_pan, d_tilt = abs(poses[first].pan - current.pan), abs(poses[first].tilt - current.tilt)
            joint: Literal["pan", "tilt"] = "pan" if d_pan >= d_tilt else "tilt"
            lead = poses[first].t - now
            overruns = (Overrun("slew", joint, now, poses[first].t, slew, lead), *overruns)
    return TrackPlan(
        t=tuple(p.t for p in poses),
        pan=tuple(pan),
        tilt=tuple(tilt),
        az=tuple(s[1] % math.tau for s in samples),
        el=tuple(s[2] for s in samples),
        kind=tuple(kind),
        error=tuple(error),
        hold=tuple(hold),
        overruns=overruns,
        slew_s=slew,
    )
