"""Gimbal kinematics: pan/tilt <-> quaternion, pan continuity, swing-twist, limits, projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from bridge.rotation import quaternion as qt
from bridge.rotation.gimbal import (
    POLE_EPS,
    JointLimits,
    nearest_pan,
    pan_tilt_from_quat,
    project_pan_tilt,
    project_to_gimbal,
    quat_from_pan_tilt,
    swing_twist,
    unwrap_pan,
)

EPS = 2.0**-52
PI = math.pi
TAU = 2.0 * math.pi


def rz(a: float) -> qt.Quat:
    return (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))


def ry(a: float) -> qt.Quat:
    return (math.cos(a / 2), 0.0, math.sin(a / 2), 0.0)


def rx(a: float) -> qt.Quat:
    return (math.cos(a / 2), math.sin(a / 2), 0.0, 0.0)


def forward(q: qt.QuatIn) -> qt.Vec3:
    return qt.rotate(q, (1.0, 0.0, 0.0))


def close(a: tuple[float, ...], b: tuple[float, ...], tol: float) -> bool:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) <= tol


pans = st.floats(-PI, PI, exclude_min=True)
tilts = st.floats(-PI / 2, PI / 2)
unit_quats = (
    st.tuples(*[st.floats(-1.0, 1.0)] * 4)
    .filter(lambda v: math.hypot(*v) > 0.1)
    .map(lambda v: qt.normalize(v))
)


# --- quat_from_pan_tilt -------------------------------------------------------------------------------


def test_quat_from_pan_tilt_is_rz_pan_times_ry_minus_tilt() -> None:
    for pan, tilt in [(0.3, 0.2), (-2.5, -1.1), (PI, 0.7), (1.0, PI / 2), (-0.4, -PI / 2)]:
        expected = qt.multiply(rz(pan), ry(-tilt))
        assert close(quat_from_pan_tilt(pan, tilt), expected, 2 * EPS)


def test_exact_angles_of_the_axes() -> None:
    h = math.sqrt(0.5)
    assert quat_from_pan_tilt(0.0, 0.0) == (1.0, 0.0, 0.0, 0.0)
    # pan +90 deg: about world +z, camera now looks along +y (left)
    assert close(quat_from_pan_tilt(PI / 2, 0.0), (h, 0.0, 0.0, h), EPS)
    assert close(forward(quat_from_pan_tilt(PI / 2, 0.0)), (0.0, 1.0, 0.0), 2 * EPS)
    # tilt +90 deg looks up (+z), -90 deg looks down
    assert close(quat_from_pan_tilt(0.0, PI / 2), (h, 0.0, -h, 0.0), EPS)
    assert close(forward(quat_from_pan_tilt(0.0, PI / 2)), (0.0, 0.0, 1.0), 2 * EPS)
    assert close(forward(quat_from_pan_tilt(0.0, -PI / 2)), (0.0, 0.0, -1.0), 2 * EPS)
    # pan 180: looks along -x
    assert close(forward(quat_from_pan_tilt(PI, 0.0)), (-1.0, 0.0, 0.0), 2 * EPS)


@settings(max_examples=200)
@given(pans, tilts)
def test_forward_vector_is_cos_t_cos_p_cos_t_sin_p_sin_t(pan: float, tilt: float) -> None:
    q = quat_from_pan_tilt(pan, tilt)
    assert abs(qt.norm(q) - 1.0) <= 2 * EPS
    expected = (math.cos(tilt) * math.cos(pan), math.cos(tilt) * math.sin(pan), math.sin(tilt))
    assert close(forward(q), expected, 4 * EPS)


def test_batch_matches_scalar_and_broadcasts() -> None:
    rng = np.random.default_rng(3)
    P = rng.uniform(-PI, PI, 50)
    T = rng.uniform(-PI / 2, PI / 2, 50)
    Q = quat_from_pan_tilt(P, T)
    assert Q.shape == (50, 4)
    for i in range(50):  # numpy's sin/cos may differ from math's by an ulp
        np.testing.assert_allclose(Q[i], quat_from_pan_tilt(float(P[i]), float(T[i])), rtol=0, atol=2 * EPS)
    assert quat_from_pan_tilt(P.reshape(5, 10), 0.25).shape == (5, 10, 4)
    PT = pan_tilt_from_quat(Q)
    assert PT.shape == (50, 2)
    for i in range(50):
        np.testing.assert_allclose(
            PT[i], pan_tilt_from_quat(tuple(float(c) for c in Q[i])), rtol=0, atol=4 * EPS
        )


# --- pan_tilt_from_quat -------------------------------------------------------------------------------


@settings(max_examples=200)
@given(pans, st.floats(-1.3, 1.3))
def test_round_trip_to_1e15_rad(pan: float, tilt: float) -> None:
    p, t = pan_tilt_from_quat(quat_from_pan_tilt(pan, tilt))
    assert abs(p - pan) <= 1e-15
    assert abs(t - tilt) <= 1e-15


@settings(max_examples=200)
@given(pans, st.floats(1.3, PI / 2), st.sampled_from([1.0, -1.0]))
def test_round_trip_near_the_poles_is_limited_by_the_rounding_of_q(pan: float, tilt: float, s: float) -> None:
    # Rounding q moves its forward vector sideways by ~1e-16, which moves the pan by ~1e-16 / cos(tilt):
    # inherent to the forward-vector definition (docs/rotation-gimbal.md). Inside the pole band the
    # camera-up pan is used, which is exact for roll-free inputs.
    p, t = pan_tilt_from_quat(quat_from_pan_tilt(pan, s * tilt))
    c = math.cos(tilt)
    bound = 2 * EPS + (3 * EPS / c if c > POLE_EPS else 0.0)
    assert abs(p - pan) <= bound
    assert abs(t - s * tilt) <= 2 * EPS


def test_pan_range_is_minus_pi_exclusive_to_pi_inclusive() -> None:
    assert pan_tilt_from_quat(quat_from_pan_tilt(PI, 0.3))[0] == PI
    assert pan_tilt_from_quat(quat_from_pan_tilt(-PI, 0.3))[0] == PI
    assert pan_tilt_from_quat((0.0, 0.0, 0.0, 1.0)) == (PI, 0.0)
    assert pan_tilt_from_quat((0.0, 0.0, 0.0, -1.0)) == (PI, 0.0)
    assert pan_tilt_from_quat(np.array([0.0, 0.0, 0.0, 1.0]))[0] == PI


def test_half_open_false_keeps_atan2s_minus_pi() -> None:
    q = quat_from_pan_tilt(-PI, 0.3)
    assert pan_tilt_from_quat(q, half_open=False)[0] == -PI
    assert pan_tilt_from_quat(np.array([q, q]), half_open=False)[:, 0].tolist() == [-PI, -PI]
    assert pan_tilt_from_quat(quat_from_pan_tilt(PI, 0.3), half_open=False)[0] == PI
    assert pan_tilt_from_quat(q, half_open=False)[1] == pan_tilt_from_quat(q)[1]


def test_non_unit_and_negated_quaternions_give_the_same_angles() -> None:
    q = quat_from_pan_tilt(-2.2, 0.9)
    p, t = pan_tilt_from_quat(q)
    for scale in (3.7, 1e-6, -1.0, -250.0):
        p2, t2 = pan_tilt_from_quat(tuple(scale * c for c in q))
        assert abs(p2 - p) <= 2 * EPS and abs(t2 - t) <= 2 * EPS


def test_roll_is_ignored() -> None:
    for roll in (0.3, -2.0, PI):
        q = qt.multiply(quat_from_pan_tilt(1.1, -0.6), rx(roll))
        p, t = pan_tilt_from_quat(q)
        assert abs(p - 1.1) <= 4 * EPS and abs(t + 0.6) <= 4 * EPS


def test_zero_quaternion_is_an_error() -> None:
    with pytest.raises(ValueError, match="no orientation"):
        pan_tilt_from_quat((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="no orientation"):
        pan_tilt_from_quat(np.zeros((2, 4)))


# --- the poles ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("pan", [0.3, -2.0, 3.0, PI])
@pytest.mark.parametrize("tilt", [PI / 2, -PI / 2])
def test_at_the_pole_the_pan_of_a_roll_free_orientation_comes_back(pan: float, tilt: float) -> None:
    p, t = pan_tilt_from_quat(quat_from_pan_tilt(pan, tilt))
    assert abs(p - pan) <= 2 * EPS
    assert abs(t - tilt) <= 2 * EPS


def test_at_the_pole_roll_turns_into_pan_from_the_camera_up_vector() -> None:
    roll = 0.4
    up = qt.multiply(quat_from_pan_tilt(0.3, PI / 2), rx(roll))
    down = qt.multiply(quat_from_pan_tilt(0.3, -PI / 2), rx(roll))
    # looking up, a camera roll r equals a pan of +r; looking down, of -r
    assert abs(pan_tilt_from_quat(up)[0] - 0.7) <= 4 * EPS
    assert abs(pan_tilt_from_quat(down)[0] - (-0.1)) <= 4 * EPS
    # so the projection at a pole loses nothing: the orientation is reachable and comes back
    for q in (up, down):
        assert qt.angle_between(project_to_gimbal(q), q) <= 1e-15


def test_pole_band_uses_camera_up_inside_and_forward_outside() -> None:
    roll = 0.5
    for delta, expected_pan in ((0.5 * POLE_EPS, 1.0 + roll), (20 * POLE_EPS, 1.0)):
        q = qt.multiply(quat_from_pan_tilt(1.0, PI / 2 - delta), rx(roll))
        assert abs(pan_tilt_from_quat(q)[0] - expected_pan) <= 1e-6
        assert abs(pan_tilt_from_quat(np.array(q))[0] - expected_pan) <= 1e-6


def test_pole_noise_does_not_produce_a_random_pan() -> None:
    # straight up reached by composing rotations: d_x, d_y are rounding noise, the pan stays meaningful
    q: qt.Quat = quat_from_pan_tilt(0.8, 0.0)
    for _ in range(90):
        q = qt.multiply(q, ry(-PI / 180))
    assert abs(forward(q)[2] - 1.0) <= 1e-14
    assert abs(pan_tilt_from_quat(q)[0] - 0.8) <= 1e-13


# --- nearest_pan / unwrap_pan -------------------------------------------------------------------------


def test_nearest_pan_crosses_180() -> None:
    assert nearest_pan(math.radians(-179.0), math.radians(179.0)) == math.radians(-179.0) + TAU
    assert nearest_pan(math.radians(179.0), math.radians(-179.0)) == math.radians(179.0) - TAU
    assert nearest_pan(0.25, 0.0) == 0.25
    assert nearest_pan(0.25, 5 * TAU) == 0.25 + 5 * TAU


def test_nearest_pan_ties_go_to_the_larger_value() -> None:
    assert nearest_pan(PI, 0.0) == PI
    assert nearest_pan(-PI, 0.0) == PI
    assert nearest_pan(0.0, PI) == TAU


@settings(max_examples=200)
@given(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0))
def test_nearest_pan_is_an_equivalent_within_half_a_turn(pan: float, previous: float) -> None:
    r = nearest_pan(pan, previous)
    k = (r - pan) / TAU
    assert abs(k - round(k)) <= 1e-12
    assert -PI - 1e-12 <= r - previous <= PI + 1e-12
    assert float(nearest_pan(np.array([pan]), previous)[0]) == r


def test_unwrap_pan_recovers_a_multi_turn_sweep() -> None:
    truth = np.linspace(-7.0, 9.0, 1001)
    wrapped = [float(pan_tilt_from_quat(quat_from_pan_tilt(float(a), 0.2))[0]) for a in truth]
    assert max(abs(p) for p in wrapped) <= PI
    as_list = unwrap_pan(wrapped, previous=-7.0)
    as_array = unwrap_pan(np.array(wrapped), previous=-7.0)
    assert isinstance(as_list, list)
    assert np.max(np.abs(np.array(as_list) - truth)) <= 1e-13
    assert np.max(np.abs(as_array - truth)) <= 1e-13
    assert np.max(np.abs(as_array - np.array(as_list))) <= 1e-13


def test_unwrap_pan_starts_near_previous() -> None:
    assert unwrap_pan([0.1, 0.2], previous=TAU + 0.05) == [0.1 + TAU, 0.2 + TAU]
    np.testing.assert_array_equal(
        unwrap_pan(np.array([0.1, 0.2]), previous=TAU + 0.05), [0.1 + TAU, 0.2 + TAU]
    )
    assert unwrap_pan([]) == []
    assert unwrap_pan(np.zeros((2, 0))).shape == (2, 0)


def test_unwrap_pan_along_the_last_axis() -> None:
    rows = np.array([[3.0, -3.0, 3.0], [0.0, 1.0, 2.0]])
    out = unwrap_pan(rows)
    np.testing.assert_allclose(out, [[3.0, TAU - 3.0, 3.0], [0.0, 1.0, 2.0]], rtol=0, atol=1e-15)


# --- swing_twist ---------------------------------------------------------------------------------------


axes = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda v: math.hypot(*v) > 0.1)


@settings(max_examples=200)
@given(unit_quats, axes)
@example((5e-324, 0.0, 5e-324, 1.0), (0.0, 1.0, 0.0))  # subnormal w and v.a: scaled before normalizing
def test_swing_twist_recomposes_and_splits_about_the_axis(q: qt.Quat, axis: qt.Vec3) -> None:
    swing, twist = swing_twist(q, axis)
    assert close(qt.multiply(swing, twist), q, 4 * EPS)
    a = [c / math.hypot(*axis) for c in axis]
    # twist about the axis: vector part parallel to a; swing: vector part normal to a, w >= 0
    tv = twist[1:]
    cross = (tv[1] * a[2] - tv[2] * a[1], tv[2] * a[0] - tv[0] * a[2], tv[0] * a[1] - tv[1] * a[0])
    assert max(abs(c) for c in cross) <= 4 * EPS
    assert abs(sum(s * c for s, c in zip(swing[1:], a, strict=True))) <= 4 * EPS
    assert swing[0] >= 0.0
    assert abs(qt.norm(twist) - 1.0) <= 2 * EPS


def test_swing_twist_recovers_known_factors() -> None:
    s_in = qt.multiply(rz(0.7), ry(0.0))  # about z: normal to x
    t_in = rx(-1.2)
    swing, twist = swing_twist(qt.multiply(s_in, t_in), (2.0, 0.0, 0.0))
    assert close(swing, s_in, 2 * EPS)
    assert close(twist, t_in, 2 * EPS)


def test_swing_twist_degenerate_half_turn_swing() -> None:
    # 180 deg about y, twist axis x: every twist angle is a valid split; the twist is the identity
    q = (0.0, 0.0, 1.0, 0.0)
    assert swing_twist(q, (1.0, 0.0, 0.0)) == (q, (1.0, 0.0, 0.0, 0.0))
    swing, twist = swing_twist(np.array([q, rx(0.5)]), np.array([1.0, 0.0, 0.0]))
    np.testing.assert_array_equal(swing[0], q)
    np.testing.assert_array_equal(twist[0], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(twist[1], rx(0.5), rtol=0, atol=2 * EPS)


def test_swing_twist_non_unit_input_recomposes_and_batch_matches() -> None:
    q = (2.0, -1.0, 0.5, 3.0)
    swing, twist = swing_twist(q, (0.0, 1.0, 1.0))
    assert close(qt.multiply(swing, twist), q, 8 * EPS)
    rng = np.random.default_rng(5)
    Q = rng.normal(size=(20, 4))
    A = rng.normal(size=(20, 3))
    S, T = swing_twist(Q, A)
    for i in range(20):
        s, t = swing_twist(tuple(Q[i]), tuple(A[i]))
        np.testing.assert_allclose(S[i], s, rtol=0, atol=8 * EPS)
        np.testing.assert_allclose(T[i], t, rtol=0, atol=8 * EPS)
    S1, T1 = swing_twist(Q, np.array([0.0, 0.0, 1.0]))
    assert S1.shape == T1.shape == (20, 4)


def test_swing_twist_zero_axis_is_an_error() -> None:
    with pytest.raises(ValueError, match="non-zero finite vector"):
        swing_twist((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="non-zero finite vector"):
        swing_twist(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))


# --- JointLimits ----------------------------------------------------------------------------------------


def test_joint_limits_validate_each_field() -> None:
    with pytest.raises(ValueError, match=r"^pan_min: 1\.0 is above pan_max 0\.5$"):
        JointLimits(1.0, 0.5)
    with pytest.raises(ValueError, match=r"^tilt_max: 3\.5 rad is outside \[-pi, pi\]$"):
        JointLimits(tilt_max=3.5)
    assert JointLimits(tilt_max=2.0).over_the_top  # a tilt past the zenith: the head looks back over the top
    assert not JointLimits().over_the_top
    with pytest.raises(ValueError, match=r"^tilt_min: 0\.5 is above tilt_max 0\.2$"):
        JointLimits(tilt_min=0.5, tilt_max=0.2)
    with pytest.raises(ValueError, match=r"^pan_max: expected a number of radians, got nan$"):
        JointLimits(pan_max=math.nan)
    with pytest.raises(ValueError, match=r"^tilt_min: expected a number of radians, got '1'$"):
        JointLimits(tilt_min="1")  # deliberately not a float


def test_joint_limits_clamp_contains_and_degrees() -> None:
    lim = JointLimits.from_degrees(-170.0, 170.0, -30.0, 90.0)
    assert lim.tilt_max == PI / 2
    assert lim.pan_min == math.radians(-170.0)
    assert lim.clamp(4.0, -1.0) == (math.radians(170.0), math.radians(-30.0))
    assert lim.clamp(0.1, 0.2) == (0.1, 0.2)
    assert lim.contains(0.1, PI / 2)
    assert not lim.contains(0.1, PI / 2 + 1e-12)
    assert not lim.contains(-3.0, 0.0)
    with pytest.raises(AttributeError):
        lim.pan_min = 0.0  # frozen: assignment must fail


def test_choose_pan_multi_turn_range_follows_the_reference() -> None:
    lim = JointLimits.from_degrees(-270.0, 270.0)
    p = math.radians(-170.0)
    assert lim.choose_pan(p, math.radians(150.0)) == p + TAU
    assert lim.choose_pan(p, math.radians(-100.0)) == p
    # the equivalent nearest the reference would be at -530 deg: out of range, the nearest in range wins
    assert lim.choose_pan(math.radians(170.0), math.radians(-400.0)) == math.radians(170.0) - TAU


def test_choose_pan_in_the_gap_goes_to_the_angularly_nearest_limit() -> None:
    lim = JointLimits.from_degrees(-90.0, 90.0)
    assert lim.choose_pan(math.radians(170.0)) == math.radians(90.0)
    assert lim.choose_pan(math.radians(-100.0)) == math.radians(-90.0)
    # exactly opposite the middle: equally far from both, the one nearer the reference
    assert lim.choose_pan(PI, 1.0) == math.radians(90.0)
    assert lim.choose_pan(PI, -1.0) == math.radians(-90.0)


# --- project_to_gimbal ----------------------------------------------------------------------------------


@settings(max_examples=200)
@given(pans, st.floats(-1.5, 1.5), st.floats(-PI, PI))
def test_projection_drops_roll_exactly(pan: float, tilt: float, roll: float) -> None:
    reachable = quat_from_pan_tilt(pan, tilt)
    q = qt.multiply(reachable, rx(roll))
    out = project_to_gimbal(q)
    assert qt.angle_between(out, reachable) <= 1e-15 / math.cos(tilt) + 4 * EPS
    assert close(forward(out), forward(q), 6 * EPS)


@settings(max_examples=200)
@given(unit_quats)
def test_projection_is_roll_free_and_idempotent(q: qt.Quat) -> None:
    out = project_to_gimbal(q)
    again = project_to_gimbal(out)
    p, t = pan_tilt_from_quat(out)
    tol = 2e-15 + 4 * EPS / max(math.cos(t), POLE_EPS)  # pan conditioning near the poles
    assert qt.angle_between(out, again) <= tol
    assert qt.angle_between(quat_from_pan_tilt(p, t), out) <= tol
    assert abs(qt.norm(out) - 1.0) <= 2 * EPS


def test_projection_clamps_to_the_limits() -> None:
    lim = JointLimits.from_degrees(-90.0, 90.0, -20.0, 45.0)
    pan, tilt = project_pan_tilt(quat_from_pan_tilt(math.radians(120.0), math.radians(60.0)), lim)
    assert abs(pan - math.radians(90.0)) <= 4 * EPS
    assert tilt == math.radians(45.0)
    pan, tilt = project_pan_tilt(quat_from_pan_tilt(math.radians(-30.0), math.radians(-80.0)), lim)
    assert abs(pan - math.radians(-30.0)) <= 4 * EPS
    assert tilt == math.radians(-20.0)
    out = project_to_gimbal(quat_from_pan_tilt(math.radians(120.0), math.radians(60.0)), lim)
    assert qt.angle_between(out, quat_from_pan_tilt(math.radians(90.0), math.radians(45.0))) <= 1e-15


def test_projection_keeps_the_pan_continuous_with_previous_pan() -> None:
    previous = math.radians(179.0)
    q = quat_from_pan_tilt(math.radians(-179.0), 0.1)
    pan, _ = project_pan_tilt(q, previous_pan=previous)
    assert abs(pan - math.radians(181.0)) <= 1e-14
    pan0, _ = project_pan_tilt(q)
    assert abs(pan0 - math.radians(-179.0)) <= 1e-14
    # same orientation either way
    assert qt.angle_between(project_to_gimbal(q, previous_pan=previous), project_to_gimbal(q)) <= 1e-15


# --- over the top: holding at the tilt limit ------------------------------------------------------------


def test_pushing_past_the_zenith_swings_pan_without_previous_tilt_and_holds_with_it() -> None:
    lim = JointLimits()  # tilt limits +-90 deg
    state = (0.3, PI / 2)
    target = qt.multiply(quat_from_pan_tilt(*state), ry(-0.05))  # tilt on by 0.05 rad, past the zenith
    pan, tilt = project_pan_tilt(target, lim, previous_pan=state[0])
    assert abs(pan - (0.3 + PI)) <= 1e-14 and abs(tilt - (PI / 2 - 0.05)) <= 1e-14
    pan, tilt = project_pan_tilt(target, lim, previous_pan=state[0], previous_tilt=state[1])
    assert abs(pan - 0.3) <= 1e-14 and tilt == PI / 2


def test_pushing_past_a_lower_tilt_limit_holds_there() -> None:
    lim = JointLimits.from_degrees(-180.0, 180.0, -60.0, 60.0)
    state = (0.3, math.radians(60.0))
    target = quat_from_pan_tilt(0.3, math.radians(100.0))  # the target went over the top
    pan, tilt = project_pan_tilt(target, lim, previous_pan=state[0])
    assert abs(pan - (0.3 - PI)) <= 1e-14 and tilt == math.radians(60.0)
    pan, tilt = project_pan_tilt(target, lim, *state)
    assert abs(pan - 0.3) <= 1e-14 and tilt == math.radians(60.0)
    out = project_to_gimbal(target, lim, *state)
    assert qt.angle_between(out, quat_from_pan_tilt(*state)) <= 1e-15
    # and past the nadir
    target = quat_from_pan_tilt(-1.0, math.radians(-95.0))
    pan, tilt = project_pan_tilt(target, lim, -1.0, math.radians(-60.0))
    assert abs(pan + 1.0) <= 1e-14 and tilt == math.radians(-60.0)


def test_a_tilt_that_reaches_past_the_zenith_goes_on_over_the_top_exactly() -> None:
    lim = JointLimits.from_degrees(-170.0, 170.0, 0.0, 180.0)
    assert lim.tilt_max == PI
    state = (0.3, PI / 2)
    target = qt.multiply(quat_from_pan_tilt(*state), ry(-0.05))  # 0.05 rad past the zenith
    pan, tilt = project_pan_tilt(target, lim, *state)
    assert abs(pan - 0.3) <= 1e-14 and abs(tilt - (PI / 2 + 0.05)) <= 1e-14  # no half-turn of the pan
    assert qt.angle_between(project_to_gimbal(target, lim, *state), quat_from_pan_tilt(pan, tilt)) <= 1e-15


@settings(max_examples=200)
@given(pans, st.floats(-1.3, 1.3), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), unit_quats)
def test_ordinary_moves_keep_the_forward_vector_with_previous_tilt(
    pan0: float, tilt0: float, dp: float, dt: float, roll_q: qt.Quat
) -> None:
    roll = 2 * math.atan2(roll_q[1], roll_q[0])
    target = qt.multiply(quat_from_pan_tilt(pan0 + dp, tilt0 + dt), rx(roll))
    with_state = project_pan_tilt(target, None, pan0, tilt0)
    assert with_state == project_pan_tilt(target, None, pan0)
    assert abs(with_state[0] - (pan0 + dp)) <= 1e-13 and abs(with_state[1] - (tilt0 + dt)) <= 1e-13


def test_previous_tilt_needs_previous_pan() -> None:
    with pytest.raises(ValueError, match="previous_tilt needs previous_pan"):
        project_pan_tilt(qt.IDENTITY, None, None, 0.0)
