"""The pose planner: which pan and tilt point at a direction, and how a track is followed through a pass.

Pure: directions, limits and times in, joint targets out (radians, seconds on any time base the caller
keeps consistent). The rules (docs/look-at.md):

- **A look** takes, of the exact poses within the joint limits (the direct pose and, where the tilt
  allows, the flipped one, each at every pan equivalent ``+ k * 2 pi`` in the pan range), the one nearest
  the current pose by joint travel ``|d pan| + |d tilt|``; ties go to the direct pose. So the flip is
  taken where the direct pan is outside the limits (or where it is simply nearer), and a multi-turn pan
  takes the equivalent nearest the current pan: never a full turn. No pose: :class:`Unreachable`.
- **A pass** (a sampled track of the target) is planned as a whole, one pose per sample, by dynamic
  programming over those candidates: least joint travel, where a joint turning more than a quarter turn
  between two samples (a swing: an unwind, a branch change, a half-turn at the zenith) costs as much as
  :data:`SWING_COST` rad of travel and going faster than the speed limit costs ten times the excess. So a
  multi-turn pan unwinds in the slew before the pass, not during it, a pass across the zenith goes over
  the top by the flip with the pan steady, and within :data:`KEYHOLE_ZONE` of the zenith the pan may also
  hold (the tilt going over the top in the held plane) where the target passes within the keyhole
  tolerance of it, at a pointing error no larger than that tolerance, which avoids the half-turn swing of
  a pass that misses the zenith narrowly. The plan then reports every stretch that outruns the speed or
  acceleration limits (:class:`Overrun`). Samples no pose reaches hold the last pose.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from bridge.errors import InputError
from bridge.pointing.poses import (
    MotionLimits,
    PanTiltLimits,
    Pose,
    angle_between,
    direct_pose,
    enu_of_pose,
)

__all__ = [
    "KEYHOLE_TOLERANCE",
    "KEYHOLE_ZONE",
    "SWING",
    "SWING_COST",
    "Aim",
    "Overrun",
    "PassPlan",
    "PlannedPose",
    "Unreachable",
    "joint_keyframes",
    "plan_look",
    "plan_pass",
    "reachable_elevations",
]

Kind = Literal["direct", "flipped", "keyhole", "unreachable"]
_KINDS: tuple[Kind, ...] = ("direct", "flipped", "keyhole", "unreachable")

_HALF_PI = math.pi / 2
_EPS = 1e-9  # rad: a pose this close outside a limit counts as on it (limits come from degrees)
_POLE = 1e-12  # |cos el| below this: straight up or down, where every pan is the same direction

SWING = _HALF_PI
"""A joint turning more than this (rad) between two samples of a pass makes a swing."""
SWING_COST = 100.0
"""What a swing costs in the pass planner, in rad of joint travel."""
_SPEED_COST = 10.0  # per rad a joint is asked to move beyond its speed limit between two samples
_ERROR_COST = 0.1  # per rad s of pointing error (the keyhole hold): exact wins where travel is equal
KEYHOLE_ZONE = math.radians(30.0)
"""Within this angle of the zenith a pass may hold the pan and go over the top in the held plane."""
KEYHOLE_TOLERANCE = math.radians(2.0)
"""The default largest pointing error the keyhole hold accepts."""


def _fmt(rad: float) -> str:
    text = f"{math.degrees(rad):.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


@dataclass(frozen=True)
class Unreachable:
    """A direction no pose within the limits reaches. ``reason``: ``below`` (lower than every reachable
    elevation), ``above`` (higher than every one) or ``pan`` (the elevation is reachable, not at this
    azimuth: the pan range is narrower than a turn and the flip does not help)."""

    az: float
    el: float
    limits: PanTiltLimits
    reason: Literal["below", "above", "pan"]

    def refusal(self, verb: str = "look") -> str:
        """``look: azimuth 180, elevation 10 is outside the joint limits (pan -170..170 deg, tilt -60..85
        deg)``: the one-line refusal (the caller raises it as an InputError)."""
        return (
            f"{verb}: azimuth {_fmt(self.az % math.tau)}, elevation {_fmt(self.el)} is outside the joint "
            f"limits ({self.limits.describe()})"
        )

    def hold_note(self) -> str:
        """What a track says in its state while it holds: ``below every reachable pose`` or ``outside
        the joint limits``."""
        return "below every reachable pose" if self.reason == "below" else "outside the joint limits"


class Aim(NamedTuple):
    """A look's pose: ``pan``, ``tilt`` (rad) and whether it is the flipped one."""

    pan: float
    tilt: float
    flipped: bool

    @property
    def pose(self) -> Pose:
        return Pose(self.pan, self.tilt)


def reachable_elevations(limits: PanTiltLimits) -> tuple[float, float] | None:
    """The lowest and highest elevation (rad) some pose within the tilt limits looks at (direct or
    flipped), or ``None`` when the tilt range reaches no elevation (it cannot: every tilt is one)."""
    lo, hi = limits.tilt_min, limits.tilt_max
    spans: list[tuple[float, float]] = []
    if max(lo, -_HALF_PI) <= min(hi, _HALF_PI):
        spans.append((max(lo, -_HALF_PI), min(hi, _HALF_PI)))
    if hi >= _HALF_PI:  # tilt t in [max(lo, pi/2), hi] looks at el = pi - t
        spans.append((math.pi - hi, math.pi - max(lo, _HALF_PI)))
    if lo <= -_HALF_PI:  # tilt t in [lo, min(hi, -pi/2)] looks at el = -pi - t
        spans.append((-math.pi - min(hi, -_HALF_PI), -math.pi - lo))
    if not spans:
        return None
    return (min(s[0] for s in spans), max(s[1] for s in spans))


def _unreachable(az: float, el: float, limits: PanTiltLimits) -> Unreachable:
    span = reachable_elevations(limits)
    if span is not None and el < span[0] - _EPS:
        return Unreachable(az, el, limits, "below")
    if span is not None and el > span[1] + _EPS:
        return Unreachable(az, el, limits, "above")
    return Unreachable(az, el, limits, "pan")


def _equivalents(base: float, lo: float, hi: float) -> list[float]:
    """Every ``base + 2 pi k`` within ``[lo, hi]`` (a finite window; a hair outside counts, clamped)."""
    k0 = math.ceil((lo - _EPS - base) / math.tau)
    k1 = math.floor((hi + _EPS - base) / math.tau)
    return [min(max(base + k * math.tau, lo), hi) for k in range(k0, k1 + 1)]


def _in_tilt(tilt: float, limits: PanTiltLimits) -> float | None:
    if limits.tilt_min - _EPS <= tilt <= limits.tilt_max + _EPS:
        return min(max(tilt, limits.tilt_min), limits.tilt_max)
    return None


def _exact(
    az: float, el: float, north_pan: float, limits: PanTiltLimits, lo: float, hi: float
) -> list[tuple[float, float, Kind]]:
    """The exact poses for ``az``, ``el`` with the pan in ``[lo, hi]`` (not for straight up or down)."""
    base = direct_pose(az, el, north_pan).pan
    out: list[tuple[float, float, Kind]] = []
    tilt = _in_tilt(el, limits)
    if tilt is not None:
        out.extend((p, tilt, "direct") for p in _equivalents(base, lo, hi))
    for flipped_tilt in (math.pi - el, -math.pi - el):
        tilt = _in_tilt(flipped_tilt, limits)
        if tilt is not None:
            out.extend((p, tilt, "flipped") for p in _equivalents(base + math.pi, lo, hi))
    return out


def _window(limits: PanTiltLimits, centre: float, half_width: float) -> tuple[float, float]:
    c = min(max(centre, limits.pan_min), limits.pan_max)
    return (max(limits.pan_min, c - half_width), min(limits.pan_max, c + half_width))


def _at_pole(el: float) -> bool:
    return abs(math.cos(el)) < _POLE


def plan_look(
    az: float, el: float, *, current: Pose, limits: PanTiltLimits, north_pan: float = 0.0
) -> Aim | Unreachable:
    """The pose within ``limits`` nearest ``current`` that looks at azimuth ``az``, elevation ``el`` (rad),
    or why there is none. Straight up or down keeps the current pan (clamped into the pan range)."""
    for name, v in (("azimuth", az), ("elevation", el), ("north_pan", north_pan)):
        if not math.isfinite(v):
            raise ValueError(f"{name}: {v!r} is not a finite angle")
    if not -_HALF_PI - _EPS <= el <= _HALF_PI + _EPS:
        raise ValueError(f"elevation: {el!r} rad is outside [-pi/2, pi/2]")
    el = min(max(el, -_HALF_PI), _HALF_PI)
    if _at_pole(el):
        tilt = _in_tilt(math.copysign(_HALF_PI, el), limits)
        if tilt is None:
            return _unreachable(az, el, limits)
        return Aim(min(max(current.pan, limits.pan_min), limits.pan_max), tilt, False)
    lo, hi = _window(limits, current.pan, 3 * math.pi)
    cands = _exact(az, el, north_pan, limits, lo, hi)
    if not cands:
        return _unreachable(az, el, limits)

    def key(c: tuple[float, float, Kind]) -> tuple[float, int, float]:
        return (abs(c[0] - current.pan) + abs(c[1] - current.tilt), _KINDS.index(c[2]), c[0])

    pan, tilt, kind = min(cands, key=key)
    return Aim(pan, tilt, kind == "flipped")


# --- passes ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlannedPose:
    """One sample of a plan: time ``t`` (s), the joint target ``pan``, ``tilt`` (rad), how it reaches the
    target (``kind``: ``direct``, ``flipped``, ``keyhole`` with the pan held through the keyhole, or
    ``unreachable``: holding the last pose), the pointing error (rad: 0 for an exact pose, at most the
    keyhole tolerance for ``keyhole``, the distance to the target while holding), and for an unreachable
    sample why (``unreachable``)."""

    t: float
    pan: float
    tilt: float
    kind: Kind
    error: float = 0.0
    unreachable: Unreachable | None = None

    @property
    def pose(self) -> Pose:
        return Pose(self.pan, self.tilt)


@dataclass(frozen=True)
class Overrun:
    """A stretch of a plan beyond the motion limits: ``kind`` ``speed`` (``needed`` rad/s), ``accel``
    (rad/s^2) or ``slew`` (the move to the first pose needs ``needed`` s, more than the time before the
    first sample), for ``joint`` pan or tilt, from ``t_start`` to ``t_end`` (s); ``limit`` in the same
    unit."""

    kind: Literal["speed", "accel", "slew"]
    joint: Literal["pan", "tilt"]
    t_start: float
    t_end: float
    needed: float
    limit: float

    def describe(self) -> str:
        """``pan needs 240 deg/s from t=12 to 14 s (limit 180 deg/s)`` (one line, for the state)."""
        span = f"from t={self.t_start:g} to {self.t_end:g} s"
        if self.kind == "slew":
            return f"{self.joint} needs {self.needed:.3g} s to reach the first pose, {span} leaves less"
        unit = "deg/s" if self.kind == "speed" else "deg/s^2"
        need, lim = math.degrees(self.needed), math.degrees(self.limit)
        return f"{self.joint} needs {need:.4g} {unit} {span} (limit {lim:.4g} {unit})"


@dataclass(frozen=True)
class PassPlan:
    """Joint targets for every sample of a track, the stretches that outrun the motion limits, and the
    seconds the slew from the current pose to the first target takes at those limits."""

    poses: tuple[PlannedPose, ...]
    overruns: tuple[Overrun, ...]
    slew_s: float

    @property
    def times(self) -> tuple[float, ...]:
        return tuple(p.t for p in self.poses)

    def at(self, t: float) -> Pose:
        """The joint target at time ``t``: linear between samples, the first or last outside them."""
        times = self.times
        i = bisect.bisect_right(times, t)
        if i == 0:
            return self.poses[0].pose
        if i == len(times):
            return self.poses[-1].pose
        a, b = self.poses[i - 1], self.poses[i]
        f = (t - a.t) / (b.t - a.t)
        return Pose(a.pan + f * (b.pan - a.pan), a.tilt + f * (b.tilt - a.tilt))

    def joint_targets(self) -> list[tuple[float, float, float]]:
        """``(t, pan, tilt)`` of every sample (s, rad, rad)."""
        return [(p.t, p.pan, p.tilt) for p in self.poses]


Sample = tuple[float, float, float]
"""``(t, az, el)``: seconds, and the target's azimuth and elevation in rad."""


def _check_samples(samples: Sequence[Sample]) -> None:
    if not samples:
        raise ValueError("a pass needs at least one sample")
    prev = -math.inf
    for i, (t, az, el) in enumerate(samples):
        if not (math.isfinite(t) and math.isfinite(az) and math.isfinite(el)):
            raise ValueError(f"sample {i}: {(t, az, el)!r} is not finite")
        if not t > prev:
            raise ValueError(f"sample {i}: time {t!r} does not increase")
        if not -_HALF_PI - _EPS <= el <= _HALF_PI + _EPS:
            raise ValueError(f"sample {i}: elevation {el!r} rad is outside [-pi/2, pi/2]")
        prev = t


def _target_enu(az: float, el: float) -> tuple[float, float, float]:
    ce = math.cos(el)
    return (ce * math.sin(az), ce * math.cos(az), math.sin(el))


def _hold_candidate(
    pan: float, az: float, el: float, north_pan: float, limits: PanTiltLimits, tolerance: float
) -> tuple[float, float, float] | None:
    """Holding ``pan``: the tilt that comes nearest the target in the held tilt plane, and the error."""
    heading = north_pan - pan
    e, n, u = _target_enu(az, el)
    x = e * math.sin(heading) + n * math.cos(heading)  # along the plane's forward horizontal
    y = e * math.cos(heading) - n * math.sin(heading)  # across the plane
    error = math.asin(min(1.0, abs(y)))
    if error > tolerance:
        return None
    tilt = _in_tilt(math.atan2(u, x), limits)
    if tilt is None:
        return None
    return (pan, tilt, error)


def plan_pass(
    samples: Sequence[Sample],
    *,
    current: Pose,
    limits: PanTiltLimits,
    motion: MotionLimits,
    north_pan: float = 0.0,
    now: float | None = None,
    keyhole_tolerance: float = KEYHOLE_TOLERANCE,
) -> PassPlan:
    """Plan a whole track: one joint target per sample ``(t, az, el)`` (s, rad, rad; times increasing),
    starting from the ``current`` pose (see the module's rules). With ``now`` (the current time on the
    samples' time base) a slew to the first pose that cannot finish by the first sample is reported.
    ``keyhole_tolerance`` (rad; 0 turns it off) is the pointing error a keyhole hold may cost."""
    _check_samples(samples)
    n = len(samples)
    els = [min(max(el, -_HALF_PI), _HALF_PI) for _, _, el in samples]
    azs = [az for _, az, _ in samples]
    ts = [t for t, _, _ in samples]

    # the pan window: every equivalent a sensible plan could use (the current pan, the pass's own pan
    # travel, a turn either way)
    travel = 0.0
    prev_pan: float | None = None
    for az, el in zip(azs, els, strict=True):
        if _at_pole(el):
            continue
        p = north_pan - az
        if prev_pan is not None:
            travel += abs(math.remainder(p - prev_pan, math.tau))
        prev_pan = p
    lo, hi = _window(limits, current.pan, 3 * math.pi + travel)

    # candidates per sample: (pan, tilt, kind, error)
    cands: list[list[tuple[float, float, Kind, float]]] = []
    for az, el in zip(azs, els, strict=True):
        cands.append(
            [] if _at_pole(el) else [(p, t, k, 0.0) for p, t, k in _exact(az, el, north_pan, limits, lo, hi)]
        )
    for i, el in enumerate(els):  # straight up or down: any pan; offer those of the neighbours
        if not _at_pole(el):
            continue
        tilt = _in_tilt(math.copysign(_HALF_PI, el), limits)
        if tilt is None:
            continue
        pans = {min(max(current.pan, lo), hi)}
        for j in (i - 1, i + 1):
            if 0 <= j < n:
                pans.update(c[0] for c in cands[j])
        cands[i] = [(p, tilt, "direct", 0.0) for p in sorted(pans)]
    if keyhole_tolerance > 0.0 and limits.tilt_max > _HALF_PI:
        _add_keyhole_holds(cands, azs, els, current, north_pan, limits, keyhole_tolerance)

    # dynamic programming over the reachable samples
    dwell = [0.0] * n
    for i in range(n):
        left = ts[i] - ts[i - 1] if i > 0 else 0.0
        right = ts[i + 1] - ts[i] if i + 1 < n else 0.0
        dwell[i] = 0.5 * (left + right)
    vmax = motion.max_speed
    reach = [i for i in range(n) if cands[i]]
    choice: dict[int, int] = {}
    if reach:
        back: dict[int, np.ndarray] = {}
        first = reach[0]
        P = np.array([c[0] for c in cands[first]])
        T = np.array([c[1] for c in cands[first]])
        E = np.array([c[3] for c in cands[first]])
        cost = np.abs(P - current.pan) + np.abs(T - current.tilt) + _ERROR_COST * E * dwell[first]
        prev = first
        for i in reach[1:]:
            Pi = np.array([c[0] for c in cands[i]])
            Ti = np.array([c[1] for c in cands[i]])
            Ei = np.array([c[3] for c in cands[i]])
            dt = ts[i] - ts[prev]
            dp = np.abs(Pi[None, :] - P[:, None])
            dq = np.abs(Ti[None, :] - T[:, None])
            step = dp + dq
            step += SWING_COST * ((dp > SWING) | (dq > SWING))
            step += _SPEED_COST * (np.maximum(dp - vmax * dt, 0.0) + np.maximum(dq - vmax * dt, 0.0))
            total = cost[:, None] + step
            back[i] = np.argmin(total, axis=0)
            cost = total[back[i], np.arange(len(Pi))] + _ERROR_COST * Ei * dwell[i]
            P, T, prev = Pi, Ti, i
        j = int(np.argmin(cost))
        for i in reversed(reach):
            choice[i] = j
            if i in back:
                j = int(back[i][j])

    poses: list[PlannedPose] = []
    held = current
    for i in range(n):
        if i in choice:
            pan, tilt, kind, error = cands[i][choice[i]]
            poses.append(PlannedPose(ts[i], pan, tilt, kind, error))
            held = Pose(pan, tilt)
        else:
            why = _unreachable(azs[i], els[i], limits)
            error = angle_between(enu_of_pose(held.pan, held.tilt, north_pan), _target_enu(azs[i], els[i]))
            poses.append(PlannedPose(ts[i], held.pan, held.tilt, "unreachable", error, why))
    slew = max(motion.move_time(poses[0].pan - current.pan), motion.move_time(poses[0].tilt - current.tilt))
    overruns = _overruns(poses, motion)
    if now is not None and now + slew > ts[0]:
        joint: Literal["pan", "tilt"] = (
            "pan" if abs(poses[0].pan - current.pan) >= abs(poses[0].tilt - current.tilt) else "tilt"
        )
        overruns.insert(0, Overrun("slew", joint, now, ts[0], slew, ts[0] - now))
    return PassPlan(tuple(poses), tuple(overruns), slew)


def _add_keyhole_holds(
    cands: list[list[tuple[float, float, Kind, float]]],
    azs: Sequence[float],
    els: Sequence[float],
    current: Pose,
    north_pan: float,
    limits: PanTiltLimits,
    tolerance: float,
) -> None:
    """Within the keyhole zone, add the poses that hold the pan of the zone's entry or exit (or the
    current pan, when the pass starts inside it) with the tilt going over the top."""
    n = len(els)
    i = 0
    while i < n:
        if els[i] < _HALF_PI - KEYHOLE_ZONE:
            i += 1
            continue
        a = i
        while i < n and els[i] >= _HALF_PI - KEYHOLE_ZONE:
            i += 1
        b = i - 1
        pans: set[float] = set()
        if a == 0:
            pans.add(current.pan)
        for j in (a - 1, a, b, b + 1):
            if 0 <= j < n:
                pans.update(c[0] for c in cands[j] if c[2] != "keyhole")
        for pan in sorted(pans):
            if not limits.pan_min <= pan <= limits.pan_max:
                continue
            for j in range(a, b + 1):
                hold = _hold_candidate(pan, azs[j], els[j], north_pan, limits, tolerance)
                if hold is not None:
                    exact = hold[2] < _EPS  # the held plane holds the target: an ordinary pose
                    kind: Kind = ("direct" if hold[1] <= _HALF_PI else "flipped") if exact else "keyhole"
                    cands[j].append((hold[0], hold[1], kind, hold[2]))


def _overruns(poses: Sequence[PlannedPose], motion: MotionLimits) -> list[Overrun]:
    out: list[Overrun] = []
    for joint in ("pan", "tilt"):
        values = [p.pan if joint == "pan" else p.tilt for p in poses]
        ts = [p.t for p in poses]
        speeds = [(values[k] - values[k - 1]) / (ts[k] - ts[k - 1]) for k in range(1, len(poses))]
        # speed: over the interval between samples k-1 and k
        spans = [(ts[k - 1], ts[k], abs(v)) for k, v in enumerate(speeds, start=1)]
        out.extend(_merge("speed", joint, spans, motion.max_speed))
        accels = []
        for k in range(1, len(speeds)):
            dt = 0.5 * (ts[k + 1] - ts[k - 1])
            accels.append((ts[k - 1], ts[k + 1], abs(speeds[k] - speeds[k - 1]) / dt))
        out.extend(_merge("accel", joint, accels, motion.max_accel))
    out.sort(key=lambda o: (o.t_start, o.kind, o.joint))
    return out


def _merge(
    kind: Literal["speed", "accel"],
    joint: str,
    spans: Sequence[tuple[float, float, float]],
    limit: float,
) -> list[Overrun]:
    """Adjacent or overlapping stretches beyond ``limit`` as one overrun with their peak."""
    out: list[Overrun] = []
    j: Literal["pan", "tilt"] = "pan" if joint == "pan" else "tilt"
    for t0, t1, need in spans:
        if not need > limit * (1.0 + 1e-9):
            continue
        if out and t0 <= out[-1].t_end:
            last = out[-1]
            out[-1] = Overrun(kind, j, last.t_start, max(t1, last.t_end), max(need, last.needed), limit)
        else:
            out.append(Overrun(kind, j, t0, t1, need, limit))
    return out


# --- az/el keyframes (bridge replay) ---------------------------------------------------------------------


def joint_keyframes(
    keys: Sequence[Sample],
    *,
    current: Pose,
    limits: PanTiltLimits,
    motion: MotionLimits,
    north_pan: float = 0.0,
    where: Sequence[str] | None = None,
) -> list[tuple[float, float, float]]:
    """Keyframes ``(t, az, el)`` (s, rad, rad; times increasing) as joint keyframes ``(t, pan, tilt)``,
    planned as one pass from ``current`` (:func:`plan_pass`, so a tour across the zenith goes over the top
    and a multi-turn pan unwinds before it starts). A keyframe no pose within the limits reaches is an
    :class:`InputError` naming it by ``where[i]`` (``tour.csv:7``; else ``keyframe N``)."""
    plan = plan_pass(keys, current=current, limits=limits, motion=motion, north_pan=north_pan)
    for i, p in enumerate(plan.poses):
        if p.unreachable is not None:
            name = where[i] if where is not None and i < len(where) else f"keyframe {i + 1}"
            raise InputError(p.unreachable.refusal(name))
    return plan.joint_targets()
