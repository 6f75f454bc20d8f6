"""The pass planner: over the top by the flip at the zenith, the keyhole, cable wrap unwound before the
pass, the flip where the direct pan is outside the limits, holds, and the overrun report."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.errors import InputError
from bridge.pointing import MotionLimits, PanTiltLimits, Pose, joint_keyframes, plan_pass
from bridge.pointing.planner import KEYHOLE_TOLERANCE, SWING, PlannedPose, Sample
from bridge.pointing.poses import angle_between, enu_of_pose
from tests.pointing.passes import great_circle_pass

R = math.radians
D = math.degrees
FAST = MotionLimits(R(180.0), R(1440.0))
OVER = PanTiltLimits.from_degrees(-170.0, 170.0, 0.0, 180.0)  # the flip on a 0..180 tilt
NO_FLIP = PanTiltLimits.from_degrees(-270.0, 270.0, -30.0, 90.0)


def enu(az: float, el: float) -> tuple[float, float, float]:
    return (math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el))


def pointing_errors(plan_poses: Sequence[PlannedPose], samples: Sequence[Sample]) -> list[float]:
    return [
        angle_between(enu_of_pose(p.pan, p.tilt), enu(az, el))
        for p, (_, az, el) in zip(plan_poses, samples, strict=True)
    ]


def test_a_pass_across_the_zenith_goes_over_the_top_with_the_pan_steady() -> None:
    samples = great_circle_pass(0.0, aos_az_deg=30.0)
    plan = plan_pass(samples, current=Pose(R(-30.0), 0.0), limits=OVER, motion=FAST)
    pans = [p.pan for p in plan.poses]
    assert max(pans) - min(pans) < 1e-9 and pans[0] == pytest.approx(R(-30.0))
    tilts = [D(p.tilt) for p in plan.poses]
    assert tilts[0] == pytest.approx(1.0) and tilts[-1] == pytest.approx(179.0)
    assert all(b > a for a, b in itertools.pairwise(tilts))  # up through 90 and on over the top
    kinds = [p.kind for p in plan.poses]
    assert kinds == ["direct"] * kinds.index("flipped") + ["flipped"] * (len(kinds) - kinds.index("flipped"))
    assert max(pointing_errors(plan.poses, samples)) < 1e-9
    assert plan.overruns == ()


def test_a_pass_that_misses_the_zenith_narrowly_holds_the_pan_through_the_keyhole() -> None:
    samples = great_circle_pass(0.5, aos_az_deg=30.0)
    plan = plan_pass(samples, current=Pose(R(-30.0), 0.0), limits=OVER, motion=FAST)
    pans = [D(p.pan) for p in plan.poses]
    assert max(pans) - min(pans) < 2.0  # no half-turn swing
    assert D(max(p.tilt for p in plan.poses)) == pytest.approx(179.0, abs=0.1)
    errors = pointing_errors(plan.poses, samples)
    assert max(errors) == pytest.approx(R(0.5), abs=R(0.01))  # the miss, and no more
    assert all(p.error == pytest.approx(e, abs=1e-9) for p, e in zip(plan.poses, errors, strict=True))
    assert {p.kind for p in plan.poses} == {"direct", "keyhole", "flipped"}
    assert plan.overruns == ()


def test_a_pass_beyond_the_keyhole_tolerance_is_tracked_exactly_with_its_swing() -> None:
    samples = great_circle_pass(5.0, aos_az_deg=30.0)
    plan = plan_pass(samples, current=Pose(R(-30.0), 0.0), limits=OVER, motion=FAST)
    assert max(pointing_errors(plan.poses, samples)) < 1e-9
    assert D(plan.poses[-1].pan - plan.poses[0].pan) == pytest.approx(-180.0, abs=1.0)  # a half-turn
    assert plan.overruns == ()  # 11.5 deg/s at most: the head keeps up


def test_without_the_flip_the_zenith_swings_the_pan_and_the_plan_says_it_outruns() -> None:
    samples = great_circle_pass(0.0, aos_az_deg=30.0)
    slow = MotionLimits(R(90.0), R(1440.0))
    plan = plan_pass(samples, current=Pose(R(-30.0), 0.0), limits=NO_FLIP, motion=slow)
    assert D(plan.poses[0].pan) == pytest.approx(-30.0) and D(plan.poses[-1].pan) == pytest.approx(-210.0)
    assert max(p.tilt for p in plan.poses) <= math.pi / 2
    speed = [o for o in plan.overruns if o.kind == "speed"]
    assert len(speed) == 1
    o = speed[0]
    assert (o.joint, o.t_end - o.t_start, D(o.needed), D(o.limit)) == ("pan", 1.0, pytest.approx(180.0), 90.0)
    assert o.t_start in (88.0, 89.0)
    assert o.describe() == f"pan needs 180 deg/s from t={o.t_start:g} to {o.t_end:g} s (limit 90 deg/s)"


def test_a_multi_turn_pan_unwinds_before_the_pass_not_during_it() -> None:
    # the pan is wound to 250 (limits -270..270, no flip); the pass runs from az 120 to az 20 at el 20,
    # the pan from 240 to 340 in the nearest equivalent: past 270. It starts at -120 instead.
    samples = [(float(t), R(120.0 - t), R(20.0)) for t in range(101)]
    plan = plan_pass(samples, current=Pose(R(250.0), R(20.0)), limits=NO_FLIP, motion=FAST)
    pans = [D(p.pan) for p in plan.poses]
    assert pans[0] == pytest.approx(-120.0) and pans[-1] == pytest.approx(-20.0)
    assert max(abs(b - a) for a, b in itertools.pairwise(pans)) == pytest.approx(1.0)
    assert plan.slew_s == pytest.approx(FAST.move_time(R(370.0)))
    assert plan.overruns == ()
    # with the pass a second away, the slew cannot finish in time: reported
    late = plan_pass(samples, current=Pose(R(250.0), R(20.0)), limits=NO_FLIP, motion=FAST, now=-1.0)
    assert late.overruns[0].kind == "slew" and late.overruns[0].joint == "pan"
    assert late.overruns[0].needed == pytest.approx(FAST.move_time(R(370.0)))
    # a pass that fits where the pan is keeps the wound equivalent: never a full turn
    fits = plan_pass(samples[:21], current=Pose(R(250.0), R(20.0)), limits=NO_FLIP, motion=FAST)
    assert D(fits.poses[0].pan) == pytest.approx(240.0) and D(fits.poses[-1].pan) == pytest.approx(260.0)


def test_the_flip_where_the_direct_pan_is_outside_the_limits() -> None:
    # behind the rig, az 150 -> 210 at el 30: the direct pan -150 -> -210 leaves -170..170 at -170
    samples = [(float(t), R(150.0 + t), R(30.0)) for t in range(61)]
    plan = plan_pass(samples, current=Pose(0.0, 0.0), limits=OVER, motion=FAST)
    assert {p.kind for p in plan.poses} == {"flipped"}
    assert D(plan.poses[0].pan) == pytest.approx(30.0) and D(plan.poses[-1].pan) == pytest.approx(-30.0)
    assert all(D(p.tilt) == pytest.approx(150.0) for p in plan.poses)
    # with a tilt that stops at 90, the gap behind the rig is unreachable: held and said so
    plain = plan_pass(
        samples, current=Pose(0.0, 0.0), limits=PanTiltLimits.from_degrees(-170, 170, 0, 90), motion=FAST
    )
    gap = [p for p in plain.poses if p.kind == "unreachable"]
    assert [p.t for p in gap] == [float(t) for t in range(21, 40)]
    assert gap[0].unreachable is not None and gap[0].unreachable.hold_note() == "outside the joint limits"


def test_a_target_below_every_reachable_pose_holds_and_says_so() -> None:
    limits = PanTiltLimits.from_degrees(-170.0, 170.0, 10.0, 85.0)
    samples = [(float(t), R(40.0), R(5.0 + t)) for t in range(11)]  # rising from el 5 to 15
    plan = plan_pass(samples, current=Pose(R(12.0), R(30.0)), limits=limits, motion=FAST)
    held = [p for p in plan.poses if p.kind == "unreachable"]
    assert [p.t for p in held] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert all(p.pose == (R(12.0), R(30.0)) for p in held)
    assert held[0].unreachable is not None
    assert held[0].unreachable.hold_note() == "below every reachable pose"
    assert held[0].error == pytest.approx(angle_between(enu_of_pose(R(12.0), R(30.0)), enu(R(40.0), R(5.0))))
    assert plan.poses[5].pose == (pytest.approx(R(-40.0)), pytest.approx(R(10.0)))


def test_a_fast_pass_outruns_the_speed_and_the_acceleration() -> None:
    # still for 3 s, then the azimuth turns at 60 deg/s for 2 s: beyond 45 deg/s, and 60 deg/s gained
    # within one second's sample (beyond 50 deg/s^2)
    still = [(float(t), R(10.0), R(20.0)) for t in range(3)]
    samples = [*still, (3.0, R(70.0), R(20.0)), (4.0, R(130.0), R(20.0))]
    motion = MotionLimits(R(45.0), R(50.0))
    plan = plan_pass(samples, current=Pose(R(-10.0), R(20.0)), limits=NO_FLIP, motion=motion)
    assert [D(p.pan) for p in plan.poses] == pytest.approx([-10.0, -10.0, -10.0, -70.0, -130.0])
    got = [
        (o.kind, o.joint, o.t_start, o.t_end, round(D(o.needed), 9), round(D(o.limit), 9))
        for o in plan.overruns
    ]
    assert got == [("accel", "pan", 1.0, 3.0, 60.0, 50.0), ("speed", "pan", 2.0, 4.0, 60.0, 45.0)]
    assert plan.overruns[0].describe() == "pan needs 60 deg/s^2 from t=1 to 3 s (limit 50 deg/s^2)"


def test_the_plan_interpolates_between_samples() -> None:
    samples = [(0.0, R(10.0), R(20.0)), (2.0, R(20.0), R(30.0))]
    plan = plan_pass(samples, current=Pose(0.0, 0.0), limits=NO_FLIP, motion=FAST)
    assert plan.at(-5.0) == pytest.approx((R(-10.0), R(20.0)))
    assert plan.at(0.5) == pytest.approx((R(-12.5), R(22.5)))
    assert plan.at(9.0) == pytest.approx((R(-20.0), R(30.0)))
    assert plan.joint_targets() == [
        (0.0, pytest.approx(R(-10.0)), R(20.0)),
        (2.0, pytest.approx(R(-20.0)), R(30.0)),
    ]


def test_re_planning_inside_the_keyhole_keeps_the_hold() -> None:
    samples = great_circle_pass(0.5, aos_az_deg=30.0)
    whole = plan_pass(samples, current=Pose(R(-30.0), 0.0), limits=OVER, motion=FAST)
    k = next(i for i, p in enumerate(whole.poses) if p.kind == "keyhole") + 20
    again = plan_pass(samples[k:], current=whole.poses[k].pose, limits=OVER, motion=FAST)
    pans = [D(p.pan) for p in again.poses]
    assert max(pans) - min(pans) < 2.0
    assert again.poses[0].pose == pytest.approx(whole.poses[k].pose)


def test_joint_keyframes() -> None:
    keys = [(0.0, R(0.0), R(10.0)), (5.0, R(90.0), R(45.0)), (10.0, R(180.0), R(10.0))]
    got = joint_keyframes(keys, current=Pose(0.0, 0.0), limits=OVER, motion=FAST)
    assert got[0] == (0.0, pytest.approx(0.0, abs=1e-12), R(10.0))
    # az 180 is outside -170..170 directly: the tour takes the flip (pan 0, tilt 170) or pan -90 at 45
    assert [t for t, _, _ in got] == [0.0, 5.0, 10.0]
    assert all(OVER.contains(p, t) for _, p, t in got)
    with pytest.raises(InputError) as err:
        joint_keyframes(
            keys,
            current=Pose(0.0, 0.0),
            limits=PanTiltLimits.from_degrees(-170, 170, 0, 90),
            motion=FAST,
            where=["a.csv:2", "a.csv:3", "a.csv:4"],
        )
    assert (
        str(err.value)
        == "a.csv:4: azimuth 180, elevation 10 is outside the joint limits (pan -170..170 deg, tilt 0..90 "
        "deg)"
    )


def test_bad_samples_are_refused() -> None:
    with pytest.raises(ValueError, match="at least one sample"):
        plan_pass([], current=Pose(0.0, 0.0), limits=OVER, motion=FAST)
    with pytest.raises(ValueError, match=r"sample 1: time 0.0 does not increase"):
        plan_pass([(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)], current=Pose(0.0, 0.0), limits=OVER, motion=FAST)


def test_constants() -> None:
    assert (math.pi / 2, R(2.0)) == (SWING, KEYHOLE_TOLERANCE)


@given(
    st.floats(0.0, 20.0),
    st.floats(0.0, 360.0),
    st.floats(0.3, 3.0),
    st.floats(-400.0, 100.0),
    st.floats(30.0, 700.0),
    st.floats(-60.0, 10.0),
    st.floats(80.0, 180.0),
    st.floats(0.0, 1.0),
)
@settings(max_examples=40)
def test_every_planned_pose_is_within_the_limits_and_on_target(
    miss: float, aos: float, rate: float, p0: float, width: float, t0: float, t1: float, f: float
) -> None:
    samples = great_circle_pass(miss, aos_az_deg=aos, rate_deg_s=rate, step_s=2.0)
    limits = PanTiltLimits.from_degrees(p0, p0 + width, t0, t1)
    current = Pose(R(p0 + f * width), 0.0)
    plan = plan_pass(samples, current=current, limits=limits, motion=FAST)
    errors = pointing_errors(plan.poses, samples)
    for p, e in zip(plan.poses, errors, strict=True):
        assert p.error == pytest.approx(e, abs=1e-9)
        if p.kind == "unreachable":
            assert p.unreachable is not None
            continue
        assert limits.contains(p.pan, p.tilt)
        assert e <= (KEYHOLE_TOLERANCE + 1e-9 if p.kind == "keyhole" else 1e-9)
        if p.kind != "keyhole" and abs(p.tilt - math.pi / 2) > 1e-6:
            assert (p.kind == "flipped") == (p.tilt > math.pi / 2)


@settings(max_examples=100, deadline=None)
@given(st.floats(-5.0, 400.0), st.integers(0, 400))
def test_a_track_plan_locates_any_time_from_any_hint(t: float, hint: int) -> None:
    from bridge.pointing.track import plan_track

    samples = great_circle_pass(0.0)
    plan = plan_track(samples, current=Pose(R(-30.0), 0.0), limits=OVER, motion=FAST)
    i = plan.locate(t, hint)
    times = plan.t
    assert (i == 0 and t < times[0]) or times[i] <= t
    assert i == len(times) - 1 or t < times[i + 1]
    pan, tilt = plan.pose(t, i)
    j = min(max(i, 0), len(times) - 2)
    f = min(max((t - times[j]) / (times[j + 1] - times[j]), 0.0), 1.0)
    assert pan == pytest.approx(plan.pan[j] + f * (plan.pan[j + 1] - plan.pan[j]), abs=1e-12)
    assert tilt == pytest.approx(plan.tilt[j] + f * (plan.tilt[j + 1] - plan.tilt[j]), abs=1e-12)


def test_a_track_waits_at_the_rising_point_and_reports_a_slew_that_cannot_make_it() -> None:
    from bridge.pointing.track import plan_track

    # 30 samples below the horizon (azimuth 30, elevation -5), then the pass rises there
    below = [(float(k), R(30.0), R(-5.0)) for k in range(30)]
    samples = below + [(t + 30.0, az, el) for t, az, el in great_circle_pass(0.0)]
    plan = plan_track(samples, current=Pose(R(100.0), 0.0), limits=OVER, motion=FAST, now=0.0)
    rise = 30
    assert plan.kind[:rise] == ("hold",) * rise and plan.kind[rise] == "direct"
    assert set(plan.hold[:rise]) == {"below every reachable pose"} and plan.hold[rise] is None
    assert {(p, t) for p, t in zip(plan.pan[:rise], plan.tilt[:rise], strict=True)} == {
        (plan.pan[rise], plan.tilt[rise])
    }  # waiting where it rises, not where it was
    assert plan.pan[rise] == pytest.approx(R(-30.0)) and plan.overruns == ()  # no jump at the rise
    assert plan.error[0] == pytest.approx(R(6.0), abs=1e-9)  # 5 deg below, seen from 1 deg up
    # half a second before the rise, the slew of 130 deg of pan (0.85 s) cannot make it
    late = plan_track(samples[rise - 1 :], current=Pose(R(100.0), 0.0), limits=OVER, motion=FAST, now=29.5)
    assert late.overruns[0].kind == "slew" and late.overruns[0].joint == "pan"
    assert late.overruns[0].needed == pytest.approx(FAST.move_time(R(130.0)))
    assert (late.overruns[0].t_start, late.overruns[0].t_end) == (29.5, 30.0)
