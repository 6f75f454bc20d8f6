"""The joint-space follower: bounds, limits and exact arrival, for any targets and clock steps."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.control.follower import brake_speed, follow

VMAX = math.radians(180.0)
AMAX = math.radians(1440.0)
LO = (math.radians(-170.0), math.radians(-60.0), 0.0)
HI = (math.radians(170.0), math.radians(85.0), 0.0)


def test_arrives_exactly_and_stops() -> None:
    p, v = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    target = (math.radians(90.0), math.radians(30.0), 0.0)
    for _ in range(400):
        p, v = follow(p, v, target, 0.005, VMAX, AMAX, LO, HI)
    assert p == target
    assert v == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("after", [0.005, 0.001, 0.0001])
def test_a_landed_command_stays_on_the_target_whatever_the_next_step(after: float) -> None:
    """The landing step leaves the velocity it landed with (at most a dt); a shorter step after it (a
    tick on time after a late one, an input batch between ticks) used to carry the command past the
    target and back. The velocity runs out within the bound, the command on the target."""
    p, v = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    target = (math.radians(30.0), math.radians(10.0), 0.0)
    while p != target:
        p, v = follow(p, v, target, 0.02, VMAX, AMAX, LO, HI)
    landed = math.hypot(*v)
    assert 0.0 < landed <= AMAX * 0.02 * (1 + 1e-12)
    for _ in range(1000):
        before = v
        p, v = follow(p, v, target, after, VMAX, AMAX, LO, HI)
        assert p == target
        assert math.hypot(*(a - b for a, b in zip(v, before, strict=True))) <= AMAX * after * (1 + 1e-12)
        if v == (0.0, 0.0, 0.0):
            break
    assert v == (0.0, 0.0, 0.0)


def test_trapezoid_reaches_the_speed_limit_on_a_long_move() -> None:
    p, v = (math.radians(-160.0), 0.0, 0.0), (0.0, 0.0, 0.0)
    target = (math.radians(160.0), 0.0, 0.0)
    top = 0.0
    steps = 0
    while p != target:
        p, v = follow(p, v, target, 0.005, VMAX, AMAX, LO, HI)
        top = max(top, math.hypot(*v))
        steps += 1
    assert top == pytest.approx(VMAX)
    # 320 deg at 180 deg/s with 1440 deg/s^2 ramps: 320/180 + 180/1440 = 1.903 s
    assert steps * 0.005 == pytest.approx(320 / 180 + 180 / 1440, abs=0.02)
    # the long way round inside the limits: pan passed through 0, never through +-180
    assert p == target


def test_braking_curve_takes_one_budget_per_step() -> None:
    dt, b = 0.005, AMAX
    s = brake_speed(1.0, b, dt)
    d_next = 1.0 - s * dt + 0.0
    assert brake_speed(d_next, b, dt) == pytest.approx(s - b * dt, rel=1e-12)


joint = st.floats(-3.0, 3.0, allow_nan=False)
dts = st.sampled_from([0.005, 0.005, 0.005, 0.001, 0.0003, 0.0049, 0.0123, 0.05, 0.5, 2.0])


@given(
    steps=st.lists(st.tuples(dts, joint, st.floats(-1.1, 1.5), st.booleans()), min_size=1, max_size=200),
)
def test_bounds_hold_for_any_targets_and_clock_steps(steps: list[tuple[float, float, float, bool]]) -> None:
    p, v = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    target = p
    for dt, pan, tilt, move in steps:
        if move:  # targets always lie inside the limits (the step projects them there)
            target = (min(max(pan, LO[0]), HI[0]), min(max(tilt, LO[1]), HI[1]), 0.0)
        p2, v2 = follow(p, v, target, dt, VMAX, AMAX, LO, HI)
        assert all(math.isfinite(c) for c in (*p2, *v2))
        assert all(a <= c <= b for c, a, b in zip(p2, LO, HI, strict=True))
        assert math.hypot(*v2) <= VMAX * (1 + 1e-12)
        assert math.hypot(*(a - b for a, b in zip(v2, v, strict=True))) <= AMAX * dt * (1 + 1e-9) + 1e-15
        # the position moves by the velocity, or lands on the target, or (after a step much shorter than
        # the one before) is held at the limit the velocity still points beyond
        if p2 != target:
            for a, b, c, lo, hi in zip(p2, p, v2, LO, HI, strict=True):
                free = b + c * dt
                assert abs(a - free) <= 1e-12 or (a == lo and free < lo) or (a == hi and free > hi)
        p, v = p2, v2


def test_a_much_shorter_step_at_a_limit_holds_there_while_the_velocity_runs_out() -> None:
    lo, hi = (-1.0, 0.0, 0.0), (1.0, 1.0, 0.0)
    # a 2 s step lands on the target at the tilt limit with the speed of that step ...
    p, v = follow((0.0, 0.01, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 2.0, 0.1, 1.0, lo, hi)
    assert p == (0.0, 0.0, 0.0)
    assert v == pytest.approx((0.0, -0.005, 0.0), abs=1e-15)
    # ... then 1 ms steps: the velocity changes by 1 mrad/s a step, the command stays at the limit
    speeds = []
    for _ in range(6):
        p, v = follow(p, v, (0.0, 0.0, 0.0), 0.001, 0.1, 1.0, lo, hi)
        assert p == (0.0, 0.0, 0.0)
        speeds.append(-v[1])
    assert speeds == pytest.approx([0.004, 0.003, 0.002, 0.001, 0.0, 0.0], abs=1e-15)
