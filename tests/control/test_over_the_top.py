"""A tilt joint that reaches past 90 deg (0..180): the step commands the joints of a flipped pose
unclamped, and the projection of an orientation keeps the branch (direct or flipped) it was on, so a
drag of the ball from a pose the look planner flipped does not swing the pan by a half-turn."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.control.events import Goto, Motion, Present
from bridge.control.kinematics import Limits, forward, project, quat_from_joints
from bridge.control.params import Params
from bridge.control.step import initial_state, step
from bridge.rotation.gimbal import JointLimits
from bridge.rotation.quaternion import multiply

R = math.radians
OVER = Limits(JointLimits.from_degrees(-170.0, 170.0, 0.0, 180.0))
PLAIN = Limits(JointLimits.from_degrees(-170.0, 170.0, -60.0, 85.0))


def ry(a: float) -> tuple[float, float, float, float]:
    return (math.cos(a / 2), 0.0, math.sin(a / 2), 0.0)


def test_a_flipped_goto_is_commanded_as_joints_unclamped() -> None:
    params = Params(limits=OVER)
    s = initial_state(params, 0.0)
    s, _ = step(s, [Present((0.0, 0.0))], 0.0, params)
    s, _ = step(s, [Goto(pan=0.0, tilt=R(170.0))], 0.005, params)
    for k in range(2, 400):
        s, cmd = step(s, [], 0.005 * k, params)
    assert s.target == (0.0, R(170.0), 0.0) and cmd.goals == pytest.approx((0.0, R(170.0)), abs=1e-12)


def test_a_drag_from_a_flipped_pose_stays_flipped() -> None:
    params = Params(limits=OVER)
    s = initial_state(params, 0.0)
    s, _ = step(s, [Present((0.0, R(150.0)))], 0.0, params)  # where a look over the top left it
    s, _ = step(s, [Motion(counts=((0, -40),))], 0.01, params)  # the ball rolled away: the picture's up
    pan, tilt = s.target[0], s.target[1]
    # the camera is upside down: up in its picture is down in the world, the tilt joint going on past 150;
    # the pan stays (the direct pose of the same direction would be pan 180, tilt 30: a half-turn away)
    assert abs(pan) < 1e-9 and R(150.0) < tilt < R(155.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(-2.8, 2.8), st.floats(0.05, 3.09), st.floats(-0.05, 0.05), st.floats(-0.05, 0.05))
def test_the_projection_keeps_the_branch_of_the_previous_pose(
    pan: float, tilt: float, dp: float, dt: float
) -> None:
    previous = (pan, tilt, 0.0)
    q = multiply(quat_from_joints((pan + dp, 0.0, 0.0)), ry(-(tilt + dt)))
    joints, clamped = project(q, OVER, previous)
    if not (-R(170.0) <= pan + dp <= R(170.0) and 0.0 <= tilt + dt <= math.pi):
        return
    assert not clamped
    assert abs(joints[0] - (pan + dp)) < 1e-7 and abs(joints[1] - (tilt + dt)) < 1e-7
    f, g = forward(q), forward(quat_from_joints(joints))
    assert max(abs(a - b) for a, b in zip(f, g, strict=True)) < 1e-9


def test_limits_within_90_behave_as_before() -> None:
    q = quat_from_joints((0.3, R(80.0), 0.0))
    joints, clamped = project(q, PLAIN, (0.3 + math.pi, R(100.0), 0.0))  # a previous pose it cannot have
    assert not clamped and joints[0] == pytest.approx(0.3) and joints[1] == pytest.approx(R(80.0))
    # behind the pan limit on a 0..180 tilt the flip is exact where the direct pose is not
    q = quat_from_joints((math.pi, R(10.0), 0.0))
    joints, clamped = project(q, OVER, (0.0, 0.0, 0.0))
    assert not clamped and joints[0] == pytest.approx(0.0, abs=1e-12) and joints[1] == pytest.approx(R(170.0))
