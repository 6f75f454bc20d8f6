"""Profile generator of a Dynamixel X-series servo, as the ROBOTIS e-manual describes it.

Pure code: no I/O, no clock. Times are seconds (the caller passes ``start_time``), positions are encoder
pulses and velocities pulses/s, all as floats in the *physical* frame of the shaft (the motor model maps
them to register values with Homing Offset and Drive Mode reverse).

Sources (stored e-manual, ``ROBOTIS-GIT/emanual``):

* ``_includes/en/dxl/profile_description.md`` and ``control_table_profile_velocity.md``:
  "V_PRFL(112) = 0 -> Profile not used (Step Instruction); (V_PRFL(112) != 0) & (A_PRF(108) = 0) ->
  Rectangular Profile; (V_PRFL(112) != 0) & (A_PRF(108) != 0) -> Trapezoidal Profile";
  "Velocity-based Profile: t1 = 64 * {Profile Velocity(112) / Profile Acceleration(108)}";
  "Time-based Profile: t1 = Profile Acceleration(108)"; "If Time-based Profile is selected, Profile
  Velocity(112) is used to set the time span of the Profile (t3), while Profile Acceleration(108) sets
  allowed accelerating time (t1) in millisecond [ms]. Profile Acceleration(108) will not exceed 50% of
  the configured Profile Velocity(112) value."
* ``control_table_moving_status.md`` (Moving Status(123) bits 5:4): "11 : Trapezoidal Profile,
  10 : Triangular Profile, 01 : Rectangular Profile, 00 : Profile not used"; "Triangular velocity
  profile is configured when Rectangular velocity profile cannot reach to the Profile Velocity(112)."
* Velocity Override: "When DYNAMIXEL receives updated desired position from a new Goal Position(116)
  while it is moving toward the previous Goal Position(116), velocity smoothly varies for the new desired
  velocity trajectory. Maintaining velocity continuity while updating desired velocity trajectory is
  called Velocity Override." -> :func:`plan_velocity_based` and :func:`plan_time_based` start from the
  present position *and* velocity.
* Velocity Control Mode: "only uses Profile Acceleration(108). Step and Trapezoidal Profiles are
  supported." -> :func:`plan_velocity_ramp`.

Units. The firmware's factor 64 is exact in its own units: one Profile Velocity unit is 1/64 pulse/ms
(= 60000 / (64 * 4096) = 0.228882 rev/min, printed as 0.229 rev/min) and one Profile Acceleration unit is
1/4096 pulse/ms^2 (= 3.6e9 / 4096^2 = 214.577 rev/min^2). With these, for a rest-to-rest move of
``dPos`` pulses the velocity-based trapezoid has t1 = 64 * Vp / Ap ms (acceleration time),
t2 = 64 * dPos / Vp ms (deceleration starts), t3 = t1 + t2 (arrival), and it is triangular when t2 < t1
(the move is too short to reach Vp; then t1 = t2 = 64 * sqrt(dPos / Ap) and t3 = 2 * t1).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field, replace
from enum import IntEnum

#: One Profile Velocity / Goal Velocity / Present Velocity unit, rev/min (e-manual: "0.229 [rev/min]").
VELOCITY_UNIT_RPM = 60000.0 / (64 * 4096)
#: One Profile Acceleration unit, rev/min^2 (e-manual: "214.577 [rev/min^2]").
ACCELERATION_UNIT_RPM2 = 3.6e9 / (4096 * 4096)


def velocity_unit(pulses_per_rev: int = 4096) -> float:
    """Pulses/s of one raw velocity unit (15.625 at 4096 pulses/rev)."""
    return pulses_per_rev * VELOCITY_UNIT_RPM / 60.0


def acceleration_unit(pulses_per_rev: int = 4096) -> float:
    """Pulses/s^2 of one raw Profile Acceleration unit (244.140625 at 4096 pulses/rev)."""
    return pulses_per_rev * ACCELERATION_UNIT_RPM2 / 3600.0


class ProfileType(IntEnum):
    """Moving Status(123) bits 5:4."""

    STEP = 0b00
    RECTANGLE = 0b01
    TRIANGLE = 0b10
    TRAPEZOID = 0b11


@dataclass(frozen=True)
class Segment:
    """Constant acceleration from ``start`` (seconds after the profile's start) until the next segment."""

    start: float
    position: float
    velocity: float
    acceleration: float


@dataclass(frozen=True)
class Profile:
    """A planned trajectory: piecewise constant acceleration; the last segment lasts forever.

    Position profiles end in a hold at ``target`` (velocity 0); velocity-mode ramps end cruising at the
    goal velocity. ``duration`` is when the last segment starts (the profile is "ongoing" before it).
    """

    kind: ProfileType
    start_time: float
    segments: tuple[Segment, ...]
    duration: float
    target: float | None
    _starts: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.segments:
            raise ValueError("a profile needs at least one segment")
        object.__setattr__(self, "_starts", tuple(s.start for s in self.segments))

    @property
    def end_time(self) -> float:
        """Absolute time at which the profile is complete (arrival, or end of the velocity ramp)."""
        return self.start_time + self.duration

    def ongoing(self, t: float) -> bool:
        return t < self.end_time

    def sample(self, t: float) -> tuple[float, float]:
        """(position, velocity) at absolute time ``t``; before the start, the initial state."""
        dt = t - self.start_time
        segs = self.segments
        if dt <= 0.0:
            s0 = segs[0]
            return s0.position, s0.velocity
        s = segs[-1] if t >= self.end_time else segs[bisect_right(self._starts, dt) - 1]
        tau = dt - s.start
        return (
            s.position + s.velocity * tau + 0.5 * s.acceleration * tau * tau,
            s.velocity + s.acceleration * tau,
        )

    def shifted(self, delta: float) -> Profile:
        """The same profile moved by ``delta`` pulses (multi-turn re-basing)."""
        return replace(
            self,
            segments=tuple(replace(s, position=s.position + delta) for s in self.segments),
            target=None if self.target is None else self.target + delta,
        )


class _Builder:
    """Accumulates segments from an initial state; velocity and position may jump (step/rectangle)."""

    def __init__(self, position: float, velocity: float) -> None:
        self.t = 0.0
        self.p = position
        self.v = velocity
        self.segs: list[Segment] = []

    def ramp(self, acceleration: float, duration: float, v_end: float | None = None) -> None:
        if duration <= 0.0:
            if v_end is not None:
                self.v = v_end
            return
        self.segs.append(Segment(self.t, self.p, self.v, acceleration))
        self.p += self.v * duration + 0.5 * acceleration * duration * duration
        self.v = self.v + acceleration * duration if v_end is None else v_end
        self.t += duration

    def cruise(self, duration: float) -> None:
        self.ramp(0.0, duration)

    def hold(self, kind: ProfileType, start_time: float, target: float) -> Profile:
        self.segs.append(Segment(self.t, target, 0.0, 0.0))
        return Profile(kind, start_time, tuple(self.segs), self.t, target)

    def keep_cruising(self, kind: ProfileType, start_time: float) -> Profile:
        self.segs.append(Segment(self.t, self.p, self.v, 0.0))
        return Profile(kind, start_time, tuple(self.segs), self.t, None)


def hold(start_time: float, position: float) -> Profile:
    """Standing still at ``position`` (torque just enabled, or stopped by the watchdog)."""
    return Profile(ProfileType.STEP, start_time, (Segment(0.0, position, 0.0, 0.0),), 0.0, position)


def plan_step(start_time: float, goal: float) -> Profile:
    """Profile not used (Profile Velocity(112) = 0): the desired position jumps to the goal."""
    return hold(start_time, goal)


def plan_rectangle(start_time: float, position: float, goal: float, max_velocity: float) -> Profile:
    """Rectangular profile: infinite acceleration, cruise at ``max_velocity`` (> 0), infinite braking."""
    dist = abs(goal - position)
    b = _Builder(position, 0.0)
    if dist > 0.0:
        b.v = math.copysign(max_velocity, goal - position)
        b.cruise(dist / max_velocity)
    return b.hold(ProfileType.RECTANGLE, start_time, goal)


def plan_velocity_based(
    start_time: float,
    position: float,
    velocity: float,
    goal: float,
    max_velocity: float,
    acceleration: float,
) -> Profile:
    """Velocity-based profile from (``position``, ``velocity``) to rest at ``goal``.

    ``max_velocity`` (pulses/s) = Profile Velocity(112); 0 means a step. ``acceleration`` (pulses/s^2) =
    Profile Acceleration(108); 0 means infinite (rectangular). Acceleration and deceleration are equal,
    as in the e-manual figure. With a non-zero initial velocity (Velocity Override) the plan keeps the
    velocity continuous: if the servo is moving away from the goal, or cannot stop before it, it first
    brakes to rest at ``acceleration`` and then makes a rest-to-rest move back.
    """
    if max_velocity <= 0.0:
        return plan_step(start_time, goal)
    if acceleration <= 0.0 or math.isinf(acceleration):
        return plan_rectangle(start_time, position, goal, max_velocity)
    a = acceleration
    b = _Builder(position, velocity)
    d = goal - position
    s = math.copysign(1.0, d) if d != 0.0 else math.copysign(1.0, velocity)
    u = s * velocity
    if u < 0.0 or u * u / (2.0 * a) > abs(d) + 1e-9:
        b.ramp(-math.copysign(a, velocity), abs(velocity) / a, v_end=0.0)
        d = goal - b.p
        s = math.copysign(1.0, d)
        u = 0.0
    dist = abs(d)
    peak_sq = a * dist + 0.5 * u * u
    reaches = peak_sq >= max_velocity * max_velocity
    peak = max_velocity if reaches else math.sqrt(peak_sq)
    t_acc = abs(peak - u) / a
    b.ramp(math.copysign(a, peak - u) * s, t_acc, v_end=s * peak)
    d_acc = 0.5 * (u + peak) * t_acc
    d_dec = peak * peak / (2.0 * a)
    if peak > 0.0:
        b.cruise(max(0.0, dist - d_acc - d_dec) / peak)
    b.ramp(-s * a, peak / a, v_end=0.0)
    return b.hold(ProfileType.TRAPEZOID if reaches else ProfileType.TRIANGLE, start_time, goal)


def plan_time_based(
    start_time: float,
    position: float,
    velocity: float,
    goal: float,
    total_time: float,
    accel_time: float,
) -> Profile:
    """Time-based profile (Drive Mode bit 2): arrive at ``goal`` exactly ``total_time`` s from now.

    ``total_time`` = Profile Velocity(112) (t3), 0 means a step; ``accel_time`` = Profile
    Acceleration(108) (t1), limited to 50 % of t3 as the e-manual says; t1 = 0 gives a rectangle and
    t1 = t3 / 2 a triangle. The acceleration phase goes linearly from the present velocity to the cruise
    velocity ``vc`` (Velocity Override) and the deceleration phase from ``vc`` to 0, each lasting t1, so
    ``dPos = v0 * t1 / 2 + vc * (t3 - t1)``.
    """
    if total_time <= 0.0:
        return plan_step(start_time, goal)
    t1 = min(max(accel_time, 0.0), 0.5 * total_time)
    d = goal - position
    b = _Builder(position, velocity)
    if t1 == 0.0:
        b.v = d / total_time
        b.cruise(total_time)
        return b.hold(ProfileType.RECTANGLE, start_time, goal)
    vc = (d - 0.5 * velocity * t1) / (total_time - t1)
    b.ramp((vc - velocity) / t1, t1, v_end=vc)
    b.cruise(total_time - 2.0 * t1)
    b.ramp(-vc / t1, t1, v_end=0.0)
    kind = ProfileType.TRIANGLE if 2.0 * t1 >= total_time else ProfileType.TRAPEZOID
    return b.hold(kind, start_time, goal)


def plan_velocity_ramp(
    start_time: float,
    position: float,
    velocity: float,
    target_velocity: float,
    acceleration: float | None = None,
    ramp_time: float | None = None,
) -> Profile:
    """Velocity Control Mode: ramp from ``velocity`` to ``target_velocity`` and keep it.

    Give ``acceleration`` (pulses/s^2, velocity-based; 0 = step) or ``ramp_time`` (seconds, time-based:
    t1 = Profile Acceleration(108) ms; 0 = step). Profile type: Trapezoidal, or Step without a ramp.
    """
    dv = target_velocity - velocity
    if ramp_time is not None and ramp_time > 0.0:
        kind, duration = ProfileType.TRAPEZOID, (ramp_time if dv != 0.0 else 0.0)
    elif ramp_time is None and acceleration is not None and acceleration > 0.0:
        kind, duration = ProfileType.TRAPEZOID, abs(dv) / acceleration
    else:
        kind, duration = ProfileType.STEP, 0.0
    b = _Builder(position, velocity)
    if duration > 0.0:
        b.ramp(dv / duration, duration, v_end=target_velocity)
    b.v = target_velocity
    return b.keep_cruising(kind, start_time)


@dataclass(frozen=True)
class ProfileTimes:
    """The e-manual's t1 (acceleration ends), t2 (deceleration starts), t3 (arrival), in ms."""

    t1: float
    t2: float
    t3: float
    kind: ProfileType


def velocity_based_times(delta_pos: int, profile_velocity: int, profile_acceleration: int) -> ProfileTimes:
    """The e-manual's formulas for a rest-to-rest velocity-based move of ``delta_pos`` pulses (raw units).

    t1 = 64 * Vp / Ap, t2 = 64 * dPos / Vp, t3 = t1 + t2; triangular when t2 < t1 (the move cannot reach
    Vp; exact integer test dPos * Ap < Vp^2), then t1 = t2 = 64 * sqrt(dPos / Ap), t3 = 2 * t1.
    Rectangular (Ap = 0): t1 = 0, t2 = t3 = 64 * dPos / Vp. Step (Vp = 0): all 0.
    """
    dpos = abs(delta_pos)
    vp, ap = profile_velocity, profile_acceleration
    if vp == 0:
        return ProfileTimes(0.0, 0.0, 0.0, ProfileType.STEP)
    if ap == 0:
        t = 64.0 * dpos / vp
        return ProfileTimes(0.0, t, t, ProfileType.RECTANGLE)
    if dpos * ap < vp * vp:
        t1 = 64.0 * math.sqrt(dpos / ap)
        return ProfileTimes(t1, t1, 2.0 * t1, ProfileType.TRIANGLE)
    t1 = 64.0 * vp / ap
    t2 = 64.0 * dpos / vp
    return ProfileTimes(t1, t2, t1 + t2, ProfileType.TRAPEZOID)


def time_based_times(profile_velocity: int, profile_acceleration: int) -> ProfileTimes:
    """Time-based (Drive Mode bit 2): t3 = Profile Velocity ms, t1 = min(Profile Acceleration, t3 / 2)."""
    t3 = float(profile_velocity)
    if t3 == 0.0:
        return ProfileTimes(0.0, 0.0, 0.0, ProfileType.STEP)
    t1 = min(float(profile_acceleration), 0.5 * t3)
    if t1 == 0.0:
        return ProfileTimes(0.0, t3, t3, ProfileType.RECTANGLE)
    kind = ProfileType.TRIANGLE if 2.0 * t1 >= t3 else ProfileType.TRAPEZOID
    return ProfileTimes(t1, t3 - t1, t3, kind)


def plan_goal_position(
    start_time: float,
    position: float,
    velocity: float,
    goal: float,
    profile_velocity: int,
    profile_acceleration: int,
    time_based: bool,
    pulses_per_rev: int = 4096,
) -> Profile:
    """Plan a Goal Position(116) move from raw Profile Velocity(112) / Profile Acceleration(108)."""
    if time_based:
        return plan_time_based(
            start_time, position, velocity, goal, profile_velocity / 1000.0, profile_acceleration / 1000.0
        )
    return plan_velocity_based(
        start_time,
        position,
        velocity,
        goal,
        profile_velocity * velocity_unit(pulses_per_rev),
        profile_acceleration * acceleration_unit(pulses_per_rev),
    )
