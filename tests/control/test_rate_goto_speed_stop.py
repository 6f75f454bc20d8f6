"""The command layer's motion commands in the pure step: a rate with its deadman, a goto with a speed,
and stop -- exact on the step's 200 Hz clock, within the speed and acceleration bounds."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.control.events import Goto, Motion, Rate, Stop
from tests.control.test_step import Driver, check_bounds, params


def test_a_rate_moves_the_target_at_the_rate_until_the_deadman() -> None:
    d = Driver(params())
    d.send(Rate((math.radians(20.0), math.radians(-10.0), 0.0), until=d.t + 0.005 + 0.5))
    d.idle(0.25)
    # from the moment it was set (the step that took it), 50 steps: 0.25 s of turning, exactly
    assert d.target_deg == pytest.approx((20.0 * 0.25, -10.0 * 0.25), abs=1e-9)
    d.idle(0.3)  # past the deadman: stopped where it was
    assert d.s.rate == (0.0, 0.0, 0.0)
    stopped = d.s.target
    d.idle(1.0)
    assert d.s.target == stopped and d.s.command == stopped and d.s.velocity == (0.0, 0.0, 0.0)


def test_the_deadman_counts_only_the_time_before_it() -> None:
    d = Driver(params())
    until = d.t + 0.005 + 0.0125  # ends 2.5 ms into a step
    d.send(Rate((math.radians(40.0), 0.0, 0.0), until=until))
    d.idle(0.1)
    # turned for exactly 0.0125 s, then the deadman; the command brakes to stop (target = command then)
    assert d.s.rate == (0.0, 0.0, 0.0)
    assert d.s.target == d.s.command


def test_a_rate_holds_at_the_limit_and_reverses_at_once() -> None:
    d = Driver(params())
    d.send(Rate((math.radians(180.0), 0.0, 0.0), until=d.t + 10.0))
    d.idle(2.0)  # 360 deg of rate into a limit at 170: held there, no wind-up
    assert d.target_deg[0] == pytest.approx(170.0, abs=1e-9)
    d.send(Rate((-math.radians(10.0), 0.0, 0.0), until=d.t + 10.0))
    d.idle(0.1)
    assert d.target_deg[0] < 170.0 - 0.9  # back off the limit within 0.1 s


def test_a_rate_of_zero_and_stop_stop_where_it_is() -> None:
    # a stop holds where the command was (and comes back to it after braking); a rate's end brakes to
    # rest where the camera can stop, without going past it and back
    for ending in (Rate((0.0, 0.0, 0.0), until=1e9), Stop()):
        d = Driver(params())
        d.send(Rate((math.radians(60.0), 0.0, 0.0), until=d.t + 10.0))
        d.idle(0.5)
        before = d.s.command
        d.send(ending)
        assert d.s.rate == (0.0, 0.0, 0.0)
        rest = d.s.target
        if isinstance(ending, Stop):
            assert rest == before
        else:
            assert before[0] < rest[0] < before[0] + math.radians(2.0)  # the braking distance ahead
        furthest = d.s.command[0]
        for _ in range(200):  # the command brakes within the acceleration bound and comes to rest
            d.send()
            furthest = max(furthest, d.s.command[0])
        assert d.s.velocity == (0.0, 0.0, 0.0) and d.s.command == rest
        if not isinstance(ending, Stop):
            assert furthest <= rest[0] + 2e-3  # (the follower's own overshoot when the step lands)


def test_any_other_target_ends_a_rate() -> None:
    d = Driver(params())
    d.send(Rate((math.radians(30.0), 0.0, 0.0), until=d.t + 10.0))
    d.idle(0.1)
    d.send(Goto(pan=math.radians(-20.0)))
    assert d.s.rate == (0.0, 0.0, 0.0)
    d.idle(2.0)
    assert d.target_deg[0] == pytest.approx(-20.0, abs=1e-12)
    d.send(Rate((math.radians(30.0), 0.0, 0.0), until=d.t + 10.0))
    d.roll(200, 0)  # the trackball moves the target: the rate ends
    assert d.s.rate == (0.0, 0.0, 0.0)


def test_a_goto_with_a_speed_glides_no_faster_and_then_is_done() -> None:
    d = Driver(params())
    d.send(Goto(pan=math.radians(90.0), speed=math.radians(30.0)))
    top = 0.0
    for _ in range(round(4.0 / 0.005)):
        d.send()
        top = max(top, math.hypot(*d.s.velocity))
    assert top == pytest.approx(math.radians(30.0), rel=1e-12)
    assert d.target_deg[0] == pytest.approx(90.0, abs=1e-12) and d.s.command == d.s.target
    assert d.s.speed_cap is None  # arrived: the next goto glides at the motion limits again
    d.send(Goto(pan=0.0))
    d.idle(0.3)
    assert max(abs(v) for v in d.s.velocity) > math.radians(100.0)


def test_a_lower_speed_under_way_brakes_within_the_acceleration_bound() -> None:
    d = Driver(params())
    d.send(Goto(pan=math.radians(160.0)))
    d.idle(0.3)  # at full speed (180 deg/s)
    d.send(Goto(pan=math.radians(160.0), speed=math.radians(10.0)))
    accel = params().max_accel
    prev = math.hypot(*d.s.velocity)
    for _ in range(100):
        d.send()
        v = math.hypot(*d.s.velocity)
        assert prev - v <= accel * 0.005 * (1 + 1e-9) + 1e-12  # never a jump
        prev = v
    assert prev == pytest.approx(math.radians(10.0), rel=1e-9)


motion = st.one_of(
    st.builds(
        lambda p, t, dt: ("rate", (math.radians(p), math.radians(t), 0.0), dt),
        st.floats(-180, 180),
        st.floats(-180, 180),
        st.floats(0.0, 1.0),
    ),
    st.builds(lambda p, s: ("goto", p, s), st.floats(-2.9, 2.9), st.one_of(st.none(), st.floats(0.01, 3.1))),
    st.just(("stop",)),
    st.builds(lambda dx: ("roll", dx), st.integers(-500, 500)),
)


@settings(max_examples=150)
@given(seq=st.lists(st.tuples(st.sampled_from([0.005, 0.0007, 0.013, 0.1]), motion), max_size=60))
def test_any_mix_of_rates_gotos_and_stops_keeps_every_bound(seq: list[tuple[float, tuple]]) -> None:
    d = Driver(params())
    events: list[tuple[float, list[object]]] = []
    t = 0.0
    for dt, m in seq:
        t += dt
        if m[0] == "rate":
            ev: object = Rate(m[1], until=t + m[2])
        elif m[0] == "goto":
            ev = Goto(pan=m[1], speed=m[2])
        elif m[0] == "stop":
            ev = Stop()
        else:
            ev = Motion(counts=((m[1], 0),))
        events.append((dt, [ev]))
    check_bounds(d, events)
