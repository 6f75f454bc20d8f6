"""Profile generator against the e-manual formulas (t1 = 64 Vp/Ap, t2 = 64 dPos/Vp, t3 = t1 + t2, ...)."""

from __future__ import annotations

import math

import pytest
from firmware_sim.dxl.profile import (
    Profile,
    ProfileType,
    acceleration_unit,
    plan_goal_position,
    plan_time_based,
    plan_velocity_based,
    plan_velocity_ramp,
    time_based_times,
    velocity_based_times,
    velocity_unit,
)
from hypothesis import given, settings
from hypothesis import strategies as st

VU = velocity_unit()  # pulses/s per 0.229 rpm unit
AU = acceleration_unit()  # pulses/s^2 per 214.577 rev/min^2 unit
MS = 1e-3


def plan_raw(dpos: int, vp: int, ap: int, *, time_based: bool = False, start: float = 0.0) -> Profile:
    return plan_goal_position(start, 0.0, 0.0, float(dpos), vp, ap, time_based)


def test_units_are_the_firmware_units_behind_the_e_manual_roundings() -> None:
    assert VU == 15.625  # 1/64 pulse/ms
    assert AU == 244.140625  # 1/4096 pulse/ms^2
    assert round(VU * 60 / 4096, 3) == 0.229
    assert round(AU * 3600 / 4096, 3) == 214.577


def test_emanual_formulas_trapezoid() -> None:
    t = velocity_based_times(2000, 100, 10)
    assert (t.t1, t.t2, t.t3, t.kind) == (640.0, 1280.0, 1920.0, ProfileType.TRAPEZOID)


def test_emanual_formulas_triangle_rectangle_step() -> None:
    tri = velocity_based_times(500, 100, 10)  # 500 * 10 < 100^2
    assert tri.kind is ProfileType.TRIANGLE
    assert tri.t1 == tri.t2 == pytest.approx(64 * math.sqrt(50))
    assert tri.t3 == pytest.approx(128 * math.sqrt(50))
    assert velocity_based_times(1000, 100, 10).kind is ProfileType.TRAPEZOID  # t1 == t2 exactly
    assert velocity_based_times(-640, 100, 0) == velocity_based_times(640, 100, 0)
    rect = velocity_based_times(640, 100, 0)
    assert (rect.t1, rect.t3, rect.kind) == (0.0, 409.6, ProfileType.RECTANGLE)
    assert velocity_based_times(640, 0, 10).kind is ProfileType.STEP


def test_time_based_formulas() -> None:
    t = time_based_times(1000, 300)
    assert (t.t1, t.t2, t.t3, t.kind) == (300.0, 700.0, 1000.0, ProfileType.TRAPEZOID)
    clamped = time_based_times(1000, 800)  # "will not exceed 50% of Profile Velocity(112)"
    assert (clamped.t1, clamped.t3, clamped.kind) == (500.0, 1000.0, ProfileType.TRIANGLE)
    assert time_based_times(1000, 0).kind is ProfileType.RECTANGLE
    assert time_based_times(0, 300).kind is ProfileType.STEP


def test_trapezoid_shape_matches_the_formulas() -> None:
    p = plan_raw(2000, 100, 10)
    t = velocity_based_times(2000, 100, 10)
    assert p.kind is ProfileType.TRAPEZOID
    assert p.duration == pytest.approx(t.t3 * MS, abs=1e-12)
    vmax, a = 100 * VU, 10 * AU
    # acceleration phase: v = a t, x = a t^2 / 2
    for ms in (0, 100, 320, 639):
        pos, vel = p.sample(ms * MS)
        assert vel == pytest.approx(a * ms * MS)
        assert pos == pytest.approx(0.5 * a * (ms * MS) ** 2)
    # cruise between t1 and t2 at Profile Velocity
    for ms in (640, 900, 1280):
        pos, vel = p.sample(ms * MS)
        assert vel == pytest.approx(vmax)
        assert pos == pytest.approx(500.0 + vmax * (ms - 640) * MS)
    # deceleration, symmetric
    for ms in (1281, 1600, 1919):
        pos, vel = p.sample(ms * MS)
        assert vel == pytest.approx(a * (1920 - ms) * MS)
        assert pos == pytest.approx(2000.0 - 0.5 * a * ((1920 - ms) * MS) ** 2)
    assert p.sample(1.920) == (2000.0, 0.0)
    assert p.sample(5.0) == (2000.0, 0.0)


def test_arrival_on_a_one_ms_grid_is_within_one_step_of_t3() -> None:
    for dpos, vp, ap in ((2000, 100, 10), (500, 100, 10), (3000, 77, 0), (12345, 250, 33), (7, 300, 100)):
        p = plan_raw(dpos, vp, ap)
        t3 = velocity_based_times(dpos, vp, ap).t3
        arrival_ms = next(ms for ms in range(0, 100_000) if not p.ongoing(ms * MS))
        assert t3 <= arrival_ms < t3 + 1, (dpos, vp, ap)
        assert p.sample(arrival_ms * MS) == (float(dpos), 0.0)


def test_triangle_peak_velocity() -> None:
    p = plan_raw(500, 100, 10)
    assert p.kind is ProfileType.TRIANGLE
    half = p.duration / 2
    pos, vel = p.sample(half)
    assert vel / VU == pytest.approx(math.sqrt(500 * 10))  # peak = sqrt(dPos * Ap) in raw units
    assert pos == pytest.approx(250.0)
    assert vel < 100 * VU


def test_rectangle_and_step() -> None:
    r = plan_raw(-640, 100, 0)
    assert r.kind is ProfileType.RECTANGLE
    assert r.sample(1e-9)[1] == -100 * VU
    assert r.sample(0.2048) == pytest.approx((-320.0, -100 * VU))
    assert r.duration == pytest.approx(0.4096)
    s = plan_raw(640, 0, 10)
    assert s.kind is ProfileType.STEP
    assert s.sample(0.0) == (640.0, 0.0)
    assert s.duration == 0.0


def test_time_based_trapezoid_triangle_and_rectangle() -> None:
    p = plan_raw(1400, 1000, 300, time_based=True, start=5.0)
    assert p.kind is ProfileType.TRAPEZOID
    assert p.end_time == pytest.approx(6.0)
    vc = 1400 / 0.7
    assert p.sample(5.3)[1] == pytest.approx(vc)
    assert p.sample(5.5) == pytest.approx((0.5 * vc * 0.3 + vc * 0.2, vc))
    assert p.sample(6.0) == (1400.0, 0.0)
    tri = plan_raw(1000, 1000, 900, time_based=True)
    assert tri.kind is ProfileType.TRIANGLE
    assert tri.sample(0.5) == pytest.approx((500.0, 2000.0))
    rect = plan_raw(1000, 400, 0, time_based=True)
    assert rect.kind is ProfileType.RECTANGLE
    assert rect.sample(0.2) == pytest.approx((500.0, 2500.0))


def test_velocity_mode_ramp_t1() -> None:
    p = plan_velocity_ramp(0.0, 100.0, 0.0, 200 * VU, acceleration=10 * AU)
    assert p.kind is ProfileType.TRAPEZOID
    assert p.duration == pytest.approx(64 * 200 / 10 * MS)  # t1 = 64 * Goal Velocity / Accel
    assert p.sample(0.64)[1] == pytest.approx(100 * VU)
    assert p.sample(1.28)[1] == 200 * VU
    assert p.sample(2.28) == pytest.approx((100.0 + 0.5 * 200 * VU * 1.28 + 200 * VU, 200 * VU))
    step = plan_velocity_ramp(0.0, 0.0, 10.0, -50.0, acceleration=0.0)
    assert step.kind is ProfileType.STEP and step.sample(0.0) == (0.0, -50.0)
    timed = plan_velocity_ramp(0.0, 0.0, 0.0, 300.0, ramp_time=0.25)
    assert timed.duration == 0.25 and timed.sample(0.125)[1] == pytest.approx(150.0)


def test_replan_mid_move_keeps_position_and_velocity() -> None:
    first = plan_raw(4000, 200, 20)
    for t_switch, goal in ((0.3, 1000.0), (1.0, 500.0), (0.5, -2000.0), (1.3, 4200.0), (1.1, 9000.0)):
        p0, v0 = first.sample(t_switch)
        second = plan_velocity_based(t_switch, p0, v0, goal, 200 * VU, 20 * AU)
        assert second.sample(t_switch) == (p0, v0)
        p1, v1 = second.sample(t_switch + 1e-6)
        assert abs(p1 - p0) < 1e-2 and abs(v1 - v0) <= 20 * AU * 1e-6 + 1e-6
        assert second.sample(second.end_time) == (goal, 0.0)
        _assert_bounded(second, 200 * VU, 20 * AU, v0)


def test_replan_while_moving_away_brakes_then_returns() -> None:
    p = plan_velocity_based(0.0, 0.0, -500.0, 100.0, 1000.0, 1000.0)
    assert p.sample(0.5) == pytest.approx((-125.0, 0.0))  # braked to rest after 0.5 s
    assert p.sample(p.end_time) == (100.0, 0.0)
    assert min(p.sample(k * 0.01)[0] for k in range(200)) == pytest.approx(-125.0, abs=1e-3)


def test_override_faster_than_the_new_profile_velocity_slows_down_to_it() -> None:
    vp, a = 100 * VU, 10 * AU
    p = plan_velocity_based(0.0, 0.0, 300 * VU, 100_000.0, vp, a)
    assert p.kind is ProfileType.TRAPEZOID
    t_slow = (300 - 100) * VU / a  # = 64 * 200 / 10 ms
    assert t_slow == pytest.approx(1.28)
    assert p.sample(0.64)[1] == pytest.approx(200 * VU)
    assert p.sample(t_slow + 1.0)[1] == pytest.approx(vp)
    assert p.sample(p.end_time) == (100_000.0, 0.0)


def test_time_based_replan_with_initial_velocity() -> None:
    p = plan_time_based(2.0, 100.0, 800.0, 1100.0, 1.0, 0.25)
    assert p.sample(2.0) == (100.0, 800.0)
    assert p.sample(3.0) == (1100.0, 0.0)
    _, v_after = p.sample(2.0 + 1e-6)
    assert v_after == pytest.approx(800.0, abs=1.0)


def _assert_bounded(p: Profile, vmax: float, amax: float, v0: float = 0.0) -> None:
    n = 400
    h = max(p.duration, 1e-3) / n
    prev_p, prev_v = p.sample(p.start_time)
    vcap = max(vmax, abs(v0)) * (1 + 1e-9) + 1e-9
    for k in range(1, n + 1):
        pos, vel = p.sample(p.start_time + k * h)
        assert abs(vel) <= vcap
        assert abs(vel - prev_v) <= amax * h * (1 + 1e-9) + 1e-6
        assert abs(pos - prev_p) <= vcap * h + 1e-6
        prev_p, prev_v = pos, vel


@settings(max_examples=150, deadline=None)
@given(
    start=st.integers(-1_000_000, 1_000_000),
    dpos=st.integers(-100_000, 100_000),
    vp=st.integers(1, 1000),
    ap=st.integers(1, 2000),
)
def test_rest_to_rest_is_monotone_never_overshoots_and_arrives_at_t3(
    start: int, dpos: int, vp: int, ap: int
) -> None:
    goal = float(start + dpos)
    p = plan_goal_position(10.0, float(start), 0.0, goal, vp, ap, False)
    t = velocity_based_times(dpos, vp, ap)
    assert p.kind is t.kind
    assert p.duration * 1000 == pytest.approx(t.t3, rel=1e-9, abs=1e-9)
    lo, hi = sorted((float(start), goal))
    last = float(start)
    for k in range(0, 201):
        pos, vel = p.sample(10.0 + p.duration * k / 200)
        assert lo - 1e-6 <= pos <= hi + 1e-6
        assert (pos - last) * math.copysign(1.0, dpos or 1) >= -1e-6
        assert vel * (dpos or 1) >= -1e-9
        last = pos
    assert p.sample(10.0 + p.duration) == (goal, 0.0)
    _assert_bounded(p, vp * VU, ap * AU)


@settings(max_examples=150, deadline=None)
@given(
    dpos=st.integers(-50_000, 50_000),
    v0_raw=st.integers(-1500, 1500),
    vp=st.integers(1, 1000),
    ap=st.integers(1, 2000),
)
def test_override_from_any_velocity_is_continuous_bounded_and_arrives(
    dpos: int, v0_raw: int, vp: int, ap: int
) -> None:
    v0 = v0_raw * VU
    p = plan_velocity_based(0.0, 0.0, v0, float(dpos), vp * VU, ap * AU)
    assert p.sample(0.0) == (0.0, v0)
    assert p.sample(p.end_time) == (float(dpos), 0.0)
    _assert_bounded(p, vp * VU, ap * AU, v0)
    if v0 * dpos >= 0 and v0 * v0 / (2 * ap * AU) <= abs(dpos):  # can stop in time: no overshoot
        s = math.copysign(1.0, dpos or 1)
        for k in range(0, 101):
            assert s * (p.sample(p.duration * k / 100)[0] - dpos) <= 1e-6


@settings(max_examples=100, deadline=None)
@given(
    dpos=st.integers(-50_000, 50_000),
    v0=st.floats(-5000, 5000),
    t3_ms=st.integers(1, 32737),
    t1_ms=st.integers(0, 32737),
)
def test_time_based_always_arrives_at_t3(dpos: int, v0: float, t3_ms: int, t1_ms: int) -> None:
    p = plan_time_based(1.0, 0.0, v0, float(dpos), t3_ms / 1000, t1_ms / 1000)
    assert p.end_time == pytest.approx(1.0 + t3_ms / 1000)
    assert p.sample(p.end_time) == (float(dpos), 0.0)
    eps = 1e-9
    end_p, end_v = p.sample(p.end_time - eps)  # continuous at arrival: covers at most |v| * eps
    assert abs(end_p - dpos) <= abs(end_v) * eps * (1 + 1e-6) + 1e-6
