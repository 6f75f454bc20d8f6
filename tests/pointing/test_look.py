"""Poses of a direction and the look planner: the nearest pose within the limits, the flip, multi-turn
pans, refusals naming the joint limits."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from bridge.config import Config
from bridge.pointing import (
    Aim,
    MotionLimits,
    PanTiltLimits,
    Pose,
    Unreachable,
    azel_of_pose,
    direct_pose,
    flipped_pose,
    plan_look,
)
from bridge.pointing.planner import reachable_elevations

R = math.radians
D = math.degrees
DEFAULT = PanTiltLimits.from_config(Config())  # pan -170..170, tilt -60..85
OVER = PanTiltLimits.from_degrees(-170.0, 170.0, 0.0, 180.0)  # the flip on a 0..180 tilt
WRAP = PanTiltLimits.from_degrees(-270.0, 270.0, -30.0, 90.0)  # extended_position pan, no flip


def aim(az: float, el: float, current: tuple[float, float], limits: PanTiltLimits, north: float = 0.0) -> Aim:
    got = plan_look(
        R(az), R(el), current=Pose(R(current[0]), R(current[1])), limits=limits, north_pan=R(north)
    )
    assert isinstance(got, Aim), got
    return got


def test_the_angle_conventions() -> None:
    # pan = north_pan - az (pan positive left, azimuth clockwise), tilt = el; flipped: pan + 180, 180 - el
    assert direct_pose(R(90.0), R(10.0)) == (R(-90.0), R(10.0))
    assert direct_pose(R(90.0), R(10.0), north_pan=R(30.0)) == pytest.approx((R(-60.0), R(10.0)))
    assert flipped_pose(R(90.0), R(10.0)) == pytest.approx((R(90.0), R(170.0)))
    assert azel_of_pose(R(-90.0), R(10.0)) == pytest.approx((R(90.0), R(10.0)))
    assert azel_of_pose(R(90.0), R(170.0)) == pytest.approx((R(90.0), R(10.0)))
    assert azel_of_pose(R(30.0), R(0.0), north_pan=R(30.0))[0] == 0.0  # faces north at pan = north_pan


@given(st.floats(-720.0, 720.0), st.floats(-180.0, 180.0), st.floats(-360.0, 360.0))
def test_pose_azel_round_trip(pan: float, tilt: float, north: float) -> None:
    assume(abs(abs(tilt) - 90.0) > 1e-6)
    az, el = azel_of_pose(R(pan), R(tilt), R(north))
    assert 0.0 <= az < math.tau and -math.pi / 2 <= el <= math.pi / 2
    upright = abs(tilt) <= 90.0
    pose = direct_pose(az, el, R(north)) if upright else flipped_pose(az, el, R(north))
    if not upright and tilt < 0:  # the flip through the nadir: tilt -180 - el
        pose = Pose(pose.pan, pose.tilt - math.tau)
    assert abs(math.remainder(pose.pan - R(pan), math.tau)) < 1e-9
    assert pose.tilt == pytest.approx(R(tilt), abs=1e-9)


def test_a_target_within_the_limits_is_the_direct_pose() -> None:
    got = aim(45.0, 20.0, (0.0, 0.0), DEFAULT)
    assert got == (pytest.approx(R(-45.0)), R(20.0), False)


def test_the_refusal_names_the_joint_limits() -> None:
    got = plan_look(R(180.0), R(10.0), current=Pose(0.0, 0.0), limits=DEFAULT)
    assert isinstance(got, Unreachable)
    assert got.reason == "pan"
    assert got.refusal() == (
        "look: azimuth 180, elevation 10 is outside the joint limits (pan -170..170 deg, tilt -60..85 deg)"
    )
    low = plan_look(R(0.0), R(-70.0), current=Pose(0.0, 0.0), limits=DEFAULT)
    assert isinstance(low, Unreachable) and low.reason == "below"
    assert low.hold_note() == "below every reachable pose"
    assert low.refusal("track") == (
        "track: azimuth 0, elevation -70 is outside the joint limits (pan -170..170 deg, tilt -60..85 deg)"
    )
    high = plan_look(R(0.0), R(88.0), current=Pose(0.0, 0.0), limits=DEFAULT)
    assert isinstance(high, Unreachable) and high.reason == "above"


def test_the_flip_where_the_direct_pan_is_outside_the_limits() -> None:
    # behind the rig (az 180): the direct pan 180 is outside -170..170; over the top at pan 0 reaches it
    got = aim(180.0, 10.0, (0.0, 0.0), OVER)
    assert got == (pytest.approx(0.0, abs=1e-12), pytest.approx(R(170.0)), True)
    # within the limits the direct pose is nearer and wins
    assert aim(150.0, 10.0, (-140.0, 0.0), OVER) == (pytest.approx(R(-150.0)), R(10.0), False)
    # from a pose high over the top, a target just behind is nearer flipped than by a half-turn
    assert aim(170.0, 80.0, (0.0, 80.0), OVER) == (pytest.approx(R(10.0)), pytest.approx(R(100.0)), True)


def test_a_tilt_that_reaches_180_sees_every_elevation_from_0() -> None:
    assert reachable_elevations(OVER) == (0.0, math.pi / 2)
    assert reachable_elevations(DEFAULT) == pytest.approx((R(-60.0), R(85.0)))
    assert reachable_elevations(PanTiltLimits.from_degrees(0, 1, 100.0, 120.0)) == pytest.approx(
        (R(60.0), R(80.0))
    )


def test_a_multi_turn_pan_takes_the_equivalent_nearest_the_current_pan() -> None:
    # az 100: pan -100 or 260 on -270..270; from 200 the nearest is 260, from -200 it is -100
    assert aim(100.0, 0.0, (200.0, 0.0), WRAP).pan == pytest.approx(R(260.0))
    assert aim(100.0, 0.0, (-200.0, 0.0), WRAP).pan == pytest.approx(R(-100.0))
    # never a full turn: from 265 a target at az 94 (pan -94 or 266) is a degree away, not 359
    assert aim(94.0, 0.0, (265.0, 0.0), WRAP).pan == pytest.approx(R(266.0))
    # past the limit (az 80: pan 280 is outside): the equivalent within, -80
    assert aim(80.0, 0.0, (265.0, 0.0), WRAP).pan == pytest.approx(R(-80.0))


def test_north_pan_turns_the_frame() -> None:
    # the camera faces north at pan 90: east (az 90) is pan 0
    assert aim(90.0, 5.0, (0.0, 0.0), DEFAULT, north=90.0).pan == pytest.approx(0.0, abs=1e-12)


def test_straight_up_keeps_the_pan() -> None:
    assert aim(123.0, 90.0, (37.0, 10.0), OVER) == (pytest.approx(R(37.0)), math.pi / 2, False)
    assert aim(0.0, 90.0, (250.0, 10.0), PanTiltLimits.from_degrees(-170, 170, 0, 90)).pan == R(170.0)


def test_motion_limits_move_time() -> None:
    m = MotionLimits(R(180.0), R(1440.0))
    assert m.move_time(R(180.0)) == pytest.approx(1.0 + 0.125)  # 1 s cruise + the ramps
    assert m.move_time(R(10.0)) == pytest.approx(2 * math.sqrt(10.0 / 1440.0))  # a triangle
    assert MotionLimits.from_config(Config().motion) == m


# --- nearest pose within limits: brute force as the oracle ------------------------------------------------


def brute(
    az: float, el: float, cur: Pose, lim: PanTiltLimits, north: float
) -> list[tuple[float, float, bool]]:
    out = []
    for base, tilt, flip in (
        (north - az, el, False),
        (north - az + math.pi, math.pi - el, True),
        (north - az + math.pi, -math.pi - el, True),
    ):
        if not lim.tilt_min - 1e-9 <= tilt <= lim.tilt_max + 1e-9:
            continue
        for k in range(-60, 61):
            p = base + k * math.tau
            if lim.pan_min - 1e-9 <= p <= lim.pan_max + 1e-9:
                out.append((p, tilt, flip))
    return out


limits_st = st.builds(
    lambda p0, width, t0, twidth: PanTiltLimits.from_degrees(p0, p0 + width, t0, min(180.0, t0 + twidth)),
    st.floats(-900.0, 200.0),
    st.floats(10.0, 1200.0),
    st.floats(-180.0, 80.0),
    st.floats(5.0, 270.0),
)


@given(
    st.floats(0.0, 360.0, exclude_max=True),
    st.floats(-89.9, 89.9),
    limits_st,
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(-360.0, 360.0),
)
def test_the_look_is_the_nearest_pose_within_the_limits(
    az: float, el: float, lim: PanTiltLimits, fp: float, ft: float, north: float
) -> None:
    cur = Pose(
        lim.pan_min + fp * (lim.pan_max - lim.pan_min), lim.tilt_min + ft * (lim.tilt_max - lim.tilt_min)
    )
    got = plan_look(R(az), R(el), current=cur, limits=lim, north_pan=R(north))
    poses = brute(R(az), R(el), cur, lim, R(north))
    if not poses:
        assert isinstance(got, Unreachable)
        return
    assert isinstance(got, Aim)
    assert lim.contains(got.pan, got.tilt)
    best = min(abs(p - cur.pan) + abs(t - cur.tilt) for p, t, _ in poses)
    assert abs(got.pan - cur.pan) + abs(got.tilt - cur.tilt) == pytest.approx(best, abs=1e-9)
    a, e = azel_of_pose(got.pan, got.tilt, R(north))
    assert e == pytest.approx(R(el), abs=1e-9)
    assert abs(math.remainder(a - R(az), math.tau)) < 1e-9
    assert got.flipped == (got.tilt > math.pi / 2 or got.tilt < -math.pi / 2)
    # of its branch's equivalents within the limits, the one nearest the current pan: never a full turn
    same = [p for p, t, _ in poses if t == pytest.approx(got.tilt, abs=1e-9)]
    assert abs(got.pan - cur.pan) <= min(abs(p - cur.pan) for p in same) + 1e-9
    if lim.pan_max - lim.pan_min >= math.tau:
        assert abs(got.pan - cur.pan) < math.tau
