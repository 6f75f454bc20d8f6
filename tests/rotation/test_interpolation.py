"""Behaviour of bridge.rotation.interpolation: slerp, nlerp, blend, squad, rotate_towards, rigid."""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from bridge.rotation.conversions import make_transform, split_transform, to_matrix
from bridge.rotation.interpolation import (
    blend,
    interpolate_rigid,
    make_continuous,
    nlerp,
    rotate_towards,
    slerp,
    squad,
    squad_controls,
)
from bridge.rotation.quaternion import (
    Quat,
    angle_between,
    canonical,
    conjugate,
    dot,
    inverse,
    log,
    multiply,
    norm,
    normalize,
    power,
)

SETTINGS = settings(max_examples=100, deadline=None)

component = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
scale = st.floats(1e-3, 1e3)


@st.composite
def quats(draw: st.DrawFn) -> Quat:
    """Any rotation, with an arbitrary norm in [1e-3, 1e3] (the functions normalize)."""
    q = tuple(draw(component) for _ in range(4))
    n = math.hypot(*q)
    if n < 1e-3:
        q = (1.0, 0.0, 0.0, 0.0)
        n = 1.0
    s = draw(scale) / n
    return (q[0] * s, q[1] * s, q[2] * s, q[3] * s)


unit_t = st.floats(0.0, 1.0)
any_t = st.floats(-3.0, 4.0)


def neg(q: Sequence[float]) -> Quat:
    return (-q[0], -q[1], -q[2], -q[3])


def is_unit(q: Sequence[float], tol: float = 4e-16) -> bool:
    return abs(math.hypot(*q) - 1.0) <= tol


def axis_angle(axis: Sequence[float], angle: float) -> Quat:
    n = math.hypot(*axis)
    s = math.sin(0.5 * angle) / n
    return (math.cos(0.5 * angle), s * axis[0], s * axis[1], s * axis[2])


# --------------------------------------------------------------------------------------------------
# slerp


@SETTINGS
@given(quats(), quats())
def test_slerp_endpoints_are_exact(q0: Quat, q1: Quat) -> None:
    b = normalize(q1)
    assert slerp(q0, q1, 0.0) == normalize(q0)
    end = slerp(q0, q1, 1.0)
    assert end == b or end == neg(b)
    assert dot(normalize(q0), end) >= 0.0


@SETTINGS
@given(quats(), quats(), unit_t)
def test_slerp_constant_angular_speed(q0: Quat, q1: Quat, t: float) -> None:
    total = angle_between(q0, q1)
    assert angle_between(q0, slerp(q0, q1, t)) == pytest.approx(t * total, abs=1e-13)


@SETTINGS
@given(quats(), quats(), unit_t)
def test_slerp_stays_on_the_short_geodesic(q0: Quat, q1: Quat, t: float) -> None:
    s = slerp(q0, q1, t)
    assert angle_between(q0, s) + angle_between(s, q1) == pytest.approx(angle_between(q0, q1), abs=1e-13)


@SETTINGS
@given(quats(), quats(), any_t)
def test_slerp_never_nan_and_unit(q0: Quat, q1: Quat, t: float) -> None:
    s = slerp(q0, q1, t)
    assert all(math.isfinite(x) for x in s)
    assert is_unit(s, 1e-15)
    out = slerp(np.array([q0, q1]), np.array([q1, q0]), np.array([t, t]))
    assert np.all(np.isfinite(out))


@SETTINGS
@given(quats(), quats(), any_t)
def test_slerp_equals_gortler_power_form(q0: Quat, q1: Quat, t: float) -> None:
    r = canonical(multiply(q1, inverse(q0)))
    expected = multiply(power(r, t), normalize(q0))
    assert angle_between(slerp(q0, q1, t), expected) <= 1e-14


@SETTINGS
@given(quats(), quats(), st.lists(any_t, min_size=1, max_size=8))
def test_slerp_batch_paths_agree_with_scalar(q0: Quat, q1: Quat, ts: list[float]) -> None:
    T = np.array(ts)
    pair = slerp(np.array(q0), np.array(q1), T)
    many = slerp(np.array([q0] * len(ts)), np.array([q1] * len(ts)), T)
    assert pair.shape == many.shape == (len(ts), 4)
    for i, t in enumerate(ts):
        s = slerp(q0, q1, t)
        tol = 2e-15 * (1.0 + abs(t))  # extrapolation scales the rounding with the weights
        assert angle_between(tuple(pair[i]), s) <= tol
        assert angle_between(tuple(many[i]), s) <= tol


@SETTINGS
@given(quats(), quats(), unit_t)
def test_slerp_agrees_with_scipy(q0: Quat, q1: Quat, t: float) -> None:
    if angle_between(q0, q1) > math.pi - 1e-6:
        return  # 180 degrees: both directions are shortest, each library picks one
    rot = Rotation.from_quat(np.array([q0, q1]), scalar_first=True)
    ref = Slerp([0.0, 1.0], rot)([t]).as_quat(scalar_first=True)[0]
    assert angle_between(slerp(q0, q1, t), tuple(ref)) <= 1e-13
    assert angle_between(tuple(slerp(np.array(q0), np.array(q1), np.array([t]))[0]), tuple(ref)) <= 1e-13


def test_slerp_against_scipy_on_a_batch_of_random_pairs() -> None:
    rng = np.random.default_rng(7)
    Q = rng.normal(size=(200, 2, 4))
    T = rng.random(200)
    ours = slerp(Q[:, 0], Q[:, 1], T)
    for i in range(200):
        rot = Rotation.from_quat(Q[i], scalar_first=True)
        ref = Slerp([0.0, 1.0], rot)([T[i]]).as_quat(scalar_first=True)[0]
        assert angle_between(tuple(ours[i]), tuple(ref)) <= 1e-13


def test_slerp_takes_the_short_way_for_a_sign_flipped_partner() -> None:
    q0 = axis_angle((0.0, 0.0, 1.0), 0.0)
    q1 = neg(axis_angle((0.0, 0.0, 1.0), 0.2))  # same rotation as +0.2 rad about z, opposite sign
    mid = slerp(q0, q1, 0.5)
    assert angle_between(mid, axis_angle((0.0, 0.0, 1.0), 0.1)) <= 1e-16
    assert mid[0] > 0.99


def test_slerp_of_opposite_signs_stays_put() -> None:
    q = normalize((0.3, -0.2, 0.9, 0.1))
    for t in (-1.0, 0.0, 0.3, 0.5, 1.0, 2.0):
        assert slerp(q, neg(q), t) == q
    out = slerp(np.array(q), np.array(neg(q)), np.array([0.25, 0.5]))
    assert np.array_equal(out, np.array([q, q]))


def test_slerp_exactly_half_a_turn_uses_the_cn_tie_rule() -> None:
    # q1 q0^-1 = (0, -1, 0, 0): cn makes it (0, 1, 0, 0), so the path turns +x (both signs of q1 agree)
    q0 = (1.0, 0.0, 0.0, 0.0)
    half = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
    for q1 in ((0.0, -1.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0)):
        assert angle_between(slerp(q0, q1, 0.5), half) <= 4e-16
        assert angle_between(tuple(slerp(np.array(q0), np.array(q1), np.array([0.5]))[0]), half) <= 4e-16
        assert angle_between(tuple(slerp(np.array([q0]), np.array([q1]), 0.5)[0]), half) <= 4e-16
        assert slerp(q0, q1, 1.0) == (0.0, 1.0, 0.0, 0.0)


def test_slerp_extrapolates_along_the_same_circle() -> None:
    q0 = normalize((0.9, 0.1, -0.3, 0.2))
    q1 = multiply(axis_angle((1.0, 2.0, -0.5), 0.4), q0)
    r = canonical(multiply(q1, conjugate(q0)))
    assert angle_between(slerp(q0, q1, 2.0), multiply(r, multiply(r, q0))) <= 1e-15
    assert angle_between(slerp(q0, q1, -1.0), multiply(conjugate(r), q0)) <= 1e-15
    assert angle_between(q0, slerp(q0, q1, -0.5)) == pytest.approx(0.2, abs=1e-15)


def test_slerp_broadcasts() -> None:
    rng = np.random.default_rng(3)
    Q0 = rng.normal(size=(3, 1, 4))
    Q1 = rng.normal(size=(1, 2, 4))
    T = rng.random((3, 2))
    out = slerp(Q0, Q1, T)
    assert out.shape == (3, 2, 4)
    for i in range(3):
        for j in range(2):
            s = slerp(tuple(Q0[i, 0]), tuple(Q1[0, j]), float(T[i, j]))
            assert angle_between(tuple(out[i, j]), s) <= 1e-15
    assert slerp(Q0[0, 0], Q1[0, 0], 0.5).shape == (4,)
    assert slerp(Q0[:, 0], Q1[0, 0], 0.5).shape == (3, 4)
    assert slerp(tuple(Q0[0, 0]), tuple(Q1[0, 0]), np.zeros((2, 5))).shape == (2, 5, 4)


def test_slerp_batch_handles_tiny_and_huge_norms() -> None:
    q0 = np.array([[1e-200, 2e-200, 0.0, 0.0], [3e200, 0.0, 1e200, 0.0]])
    q1 = np.array([[0.0, 1e-200, 1e-200, 0.0], [1.0, 0.0, 0.0, 1.0]])
    out = slerp(q0, q1, np.array([0.3, 0.6]))
    for i, t in enumerate((0.3, 0.6)):
        assert angle_between(tuple(out[i]), slerp(tuple(q0[i]), tuple(q1[i]), t)) <= 4e-16


def test_slerp_rejects_the_zero_quaternion() -> None:
    with pytest.raises(ValueError, match="cannot normalize"):
        slerp((0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), 0.5)
    with pytest.raises(ValueError, match="zero or non-finite"):
        slerp(np.zeros((2, 4)), np.ones((2, 4)), 0.5)
    with pytest.raises(ValueError, match="shape"):
        slerp(np.zeros(3), np.ones(4), 0.5)


# --------------------------------------------------------------------------------------------------
# nlerp and blend


@SETTINGS
@given(quats(), quats(), unit_t)
def test_nlerp_on_the_short_geodesic_and_exact_at_ends(q0: Quat, q1: Quat, t: float) -> None:
    s = nlerp(q0, q1, t)
    assert is_unit(s)
    assert angle_between(q0, s) + angle_between(s, q1) == pytest.approx(angle_between(q0, q1), abs=1e-13)
    assert nlerp(q0, q1, 0.0) == normalize(q0)
    assert nlerp(q0, q1, 1.0) == slerp(q0, q1, 1.0)
    assert angle_between(nlerp(q0, q1, 0.5), slerp(q0, q1, 0.5)) <= 1e-15


def test_nlerp_is_not_constant_speed_but_close_for_small_steps() -> None:
    q0 = (1.0, 0.0, 0.0, 0.0)
    q1 = axis_angle((0.0, 1.0, 0.0), 2.0)
    err = angle_between(nlerp(q0, q1, 0.25), slerp(q0, q1, 0.25))
    assert 1e-3 < err < 0.1
    q1 = axis_angle((0.0, 1.0, 0.0), 2e-3)
    assert angle_between(nlerp(q0, q1, 0.25), slerp(q0, q1, 0.25)) < 1e-10


def test_nlerp_short_way_and_batch() -> None:
    q0 = (1.0, 0.0, 0.0, 0.0)
    q1 = neg(axis_angle((0.0, 0.0, 1.0), 0.5))
    assert angle_between(nlerp(q0, q1, 0.5), axis_angle((0.0, 0.0, 1.0), 0.25)) <= 4e-16
    T = np.array([0.0, 0.3, 1.0])
    out = nlerp(np.array(q0), np.array(q1), T)
    for i, t in enumerate(T):
        assert angle_between(tuple(out[i]), nlerp(q0, q1, float(t))) <= 4e-16
    assert np.array_equal(out[0], np.array(q0))
    assert np.array_equal(out[2], -normalize(np.array(q1)))


@SETTINGS
@given(quats(), quats(), st.floats(0.0, 0.5))
def test_blend_of_two_is_nlerp(q0: Quat, q1: Quat, t: float) -> None:
    assert angle_between(blend([q0, q1], [1.0 - t, t]), nlerp(q0, q1, t)) <= 1e-15


@SETTINGS
@given(st.lists(quats(), min_size=1, max_size=5), st.data())
def test_blend_ignores_signs_and_weight_scale(qs: list[Quat], data: st.DataObject) -> None:
    ws = data.draw(st.lists(st.floats(0.01, 1.0), min_size=len(qs), max_size=len(qs)))
    flips = data.draw(st.lists(st.booleans(), min_size=len(qs), max_size=len(qs)))
    flipped = [neg(q) if f else q for q, f in zip(qs, flips, strict=True)]
    ref = blend(qs, ws)
    assert is_unit(ref)
    assert angle_between(blend(flipped, ws), ref) <= 1e-15
    assert angle_between(blend(qs, [3.0 * w for w in ws]), ref) <= 1e-15
    out = blend(np.array(flipped), np.array(ws))
    assert angle_between(tuple(out), ref) <= 1e-15


def test_blend_aligns_to_the_heaviest() -> None:
    a = (1.0, 0.0, 0.0, 0.0)
    b = neg(axis_angle((1.0, 0.0, 0.0), 0.6))
    out = blend([a, b], [0.25, 0.75])
    assert dot(out, b) > 0.0
    assert angle_between(out, slerp(a, b, 0.75)) < 1e-3
    assert blend([b], [2.0]) == normalize(b)


def test_blend_batch_shape_and_values() -> None:
    rng = np.random.default_rng(11)
    Q = rng.normal(size=(6, 3, 4))
    W = rng.random((6, 3))
    out = blend(Q, W)
    assert out.shape == (6, 4)
    for i in range(6):
        ref = blend([tuple(q) for q in Q[i]], list(W[i]))
        assert angle_between(tuple(out[i]), ref) <= 1e-15


def test_blend_errors() -> None:
    q = (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="at least one"):
        blend([], [])
    with pytest.raises(ValueError, match="2 quaternions but 1 weights"):
        blend([q, q], [1.0])
    with pytest.raises(ValueError, match="finite"):
        blend([q], [math.nan])
    with pytest.raises(ValueError, match="zero quaternion"):
        blend([q, q], [1.0, -1.0])
    with pytest.raises(ValueError, match="zero quaternion"):
        blend(np.array([[q, q]]), np.array([[0.0, 0.0]]))
    with pytest.raises(ValueError, match="do not fit"):
        blend(np.array([q, q]), np.array([1.0, 2.0, 3.0]))


# --------------------------------------------------------------------------------------------------
# make_continuous, squad


def _track(n: int, seed: int, step: float = 0.6) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = normalize(tuple(float(x) for x in rng.normal(size=4)))
    keys = [q]
    for _ in range(n - 1):
        q = normalize(multiply(axis_angle(tuple(float(x) for x in rng.normal(size=3)), step), q))
        keys.append(q)
    return make_continuous(np.array(keys))


def test_make_continuous_flips_only_signs() -> None:
    keys = _track(8, 1)
    raw = keys * np.array([1, -1, -1, 1, -1, 1, 1, -1])[:, None]
    fixed = make_continuous(raw)
    assert np.array_equal(fixed, keys)
    assert np.all(np.einsum("ij,ij->i", fixed[1:], fixed[:-1]) >= 0.0)
    assert np.array_equal(raw[0], fixed[0])
    assert np.array_equal(make_continuous(fixed), fixed)
    assert np.array_equal(make_continuous([tuple(q) for q in raw]), keys)
    assert not np.array_equal(raw, fixed)  # the input is not modified in place
    assert make_continuous(np.zeros((0, 4))).shape == (0, 4)
    with pytest.raises(ValueError, match=r"\(\.\.\., n, 4\)"):
        make_continuous(np.zeros(4))


def _eval_squad(keys: np.ndarray, ctrl: np.ndarray, i: int, h: float) -> Quat:
    return squad(tuple(keys[i]), tuple(keys[i + 1]), tuple(ctrl[i]), tuple(ctrl[i + 1]), h)


def test_squad_passes_through_keys() -> None:
    keys = _track(6, 2)
    ctrl = squad_controls(keys)
    assert np.array_equal(ctrl[0], normalize(keys)[0])
    assert np.array_equal(ctrl[-1], normalize(keys)[-1])
    for i in range(5):
        assert _eval_squad(keys, ctrl, i, 0.0) == normalize(tuple(keys[i]))
        assert _eval_squad(keys, ctrl, i, 1.0) == normalize(tuple(keys[i + 1]))
    signs = np.array([1.0, -1.0, 1.0, 1.0, -1.0, -1.0])
    raw = keys * signs[:, None]
    for i in range(5):
        # the end is the next key with the sign that continues the segment's start (the short way)
        assert _eval_squad(raw, ctrl, i, 1.0) == normalize(tuple(signs[i] * keys[i + 1]))


def _velocity(qa: Sequence[float], qb: Sequence[float], dt: float) -> np.ndarray:
    """Body-frame angular velocity (rad per unit) from qa to qb: 2 log(qa^-1 qb) / dt."""
    r = canonical(multiply(conjugate(qa), qb))
    return 2.0 * np.array(log(r)[1:]) / dt


def _key_velocity_jump(keys: np.ndarray, ctrl: np.ndarray, durations: Sequence[float], h: float) -> float:
    """Largest relative jump of the angular velocity (per second) at the inner keys.

    One-sided differences over h and h/2, Richardson-extrapolated (error O(h^2) instead of O(h)).
    """
    worst = 0.0
    for i in range(1, len(keys) - 1):
        key = normalize(tuple(keys[i]))
        v = []
        for hh in (h, 0.5 * h):
            left = _eval_squad(keys, ctrl, i - 1, 1.0 - hh)
            right = _eval_squad(keys, ctrl, i, hh)
            v.append((_velocity(left, key, hh * durations[i - 1]), _velocity(key, right, hh * durations[i])))
        v_left = 2.0 * v[1][0] - v[0][0]
        v_right = 2.0 * v[1][1] - v[0][1]
        worst = max(worst, float(np.linalg.norm(v_left - v_right)) / float(np.linalg.norm(v_right)))
    return worst


def test_squad_is_c1_at_keys_for_uniform_spacing() -> None:
    keys = _track(7, 3)
    ctrl = squad_controls(keys)
    ones = [1.0] * 6
    assert _key_velocity_jump(keys, ctrl, ones, 1e-4) < 1e-6
    # the same measure sees the corners of plain slerp (controls = keys)
    assert _key_velocity_jump(keys, keys, ones, 1e-4) > 0.1


def test_squad_with_key_times_is_c1_in_time() -> None:
    keys = _track(6, 4)
    times = np.array([0.0, 0.5, 2.0, 2.3, 4.0, 4.4])
    durations = list(np.diff(times))
    timed = squad_controls(keys, times)
    assert _key_velocity_jump(keys, timed, durations, 1e-4) < 1e-6
    # without the times the velocity (per second) jumps at the keys
    assert _key_velocity_jump(keys, squad_controls(keys), durations, 1e-4) > 0.1
    # equal spacing gives the uniform controls
    assert np.allclose(squad_controls(keys, [0.7 * k for k in range(6)]), squad_controls(keys), atol=1e-15)


def test_squad_takes_the_short_way_when_keys_flip_sign() -> None:
    keys = _track(6, 5)
    raw = keys * np.array([1, -1, 1, -1, -1, 1])[:, None]
    ctrl_raw = squad_controls(raw)
    ctrl = squad_controls(keys)
    assert np.allclose(ctrl_raw, ctrl, atol=0.0)
    hs = np.linspace(0.0, 1.0, 41)
    length = 0.0
    for i in range(5):
        prev = None
        for h in hs:
            q_raw = _eval_squad(raw, ctrl_raw, i, float(h))
            q = _eval_squad(keys, ctrl, i, float(h))
            assert angle_between(q_raw, q) <= 1e-15
            if prev is not None:
                length += angle_between(prev, q_raw)
            prev = q_raw
    keys_length = sum(angle_between(tuple(keys[i]), tuple(keys[i + 1])) for i in range(5))
    assert keys_length <= length < 1.3 * keys_length  # a detour would add ~2 pi per flipped segment


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.05, 2.5), st.lists(st.booleans(), min_size=5, max_size=5))
def test_squad_properties_on_random_tracks(seed: int, step: float, flips: list[bool]) -> None:
    keys = _track(5, seed, step)
    raw = keys * np.where(flips, -1.0, 1.0)[:, None]
    ctrl = squad_controls(raw)
    for i in range(4):
        assert angle_between(_eval_squad(raw, ctrl, i, 0.0), tuple(keys[i])) <= 1e-15
        assert angle_between(_eval_squad(raw, ctrl, i, 1.0), tuple(keys[i + 1])) <= 1e-15
        mid = _eval_squad(raw, ctrl, i, 0.5)
        # never a detour: the middle of a segment stays near the keys' geodesic
        gap = angle_between(tuple(keys[i]), tuple(keys[i + 1]))
        assert angle_between(mid, tuple(keys[i])) <= gap
        assert angle_between(mid, tuple(keys[i + 1])) <= gap
    assert _key_velocity_jump(raw, ctrl, [1.0] * 4, 1e-4) < 1e-5


def test_squad_batch_matches_scalar() -> None:
    keys = _track(5, 6)
    ctrl = squad_controls(keys)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, 4, size=50)
    H = rng.random(50)
    H[:2] = (0.0, 1.0)
    out = squad(keys[idx], keys[idx + 1], ctrl[idx], ctrl[idx + 1], H)
    assert out.shape == (50, 4)
    for k in range(50):
        ref = _eval_squad(keys, ctrl, int(idx[k]), float(H[k]))
        assert angle_between(tuple(out[k]), ref) <= 2e-16 * 8
    assert np.array_equal(out[0], keys[idx[0]])
    assert np.array_equal(out[1], keys[idx[1] + 1])


def test_squad_with_two_keys_is_slerp() -> None:
    keys = _track(2, 8)
    ctrl = squad_controls(keys)
    for h in (0.1, 0.5, 0.8):
        assert angle_between(_eval_squad(keys, ctrl, 0, h), slerp(keys[0], keys[1], h)) <= 1e-15


def test_squad_controls_errors() -> None:
    with pytest.raises(ValueError, match="no keyframes"):
        squad_controls(np.zeros((0, 4)))
    with pytest.raises(ValueError, match="expected 3 key times"):
        squad_controls(_track(3, 1), [0.0, 1.0])
    with pytest.raises(ValueError, match=r"must increase \(key 2: 1.0 after 1.0\)"):
        squad_controls(_track(3, 1), [0.0, 1.0, 1.0])


# --------------------------------------------------------------------------------------------------
# rotate_towards


@SETTINGS
@given(quats(), quats(), st.floats(0.0, 4.0))
def test_rotate_towards_step_and_arrival(current: Quat, target: Quat, max_angle: float) -> None:
    theta = angle_between(current, target)
    out = rotate_towards(current, target, max_angle)
    if theta <= max_angle:
        assert out == slerp(current, target, 1.0)  # exact arrival, short-way signed
    else:
        assert angle_between(current, out) == pytest.approx(max_angle, abs=1e-15)
        assert angle_between(current, out) + angle_between(out, target) == pytest.approx(theta, abs=1e-13)
    assert is_unit(out, 1e-15)


@SETTINGS
@given(quats(), quats(), st.floats(0.01, 1.0))
def test_rotate_towards_is_monotone_and_arrives(current: Quat, target: Quat, step: float) -> None:
    theta = angle_between(current, target)
    q = normalize(current)
    n = 0
    while True:
        remaining = angle_between(q, target)
        q_next = rotate_towards(q, target, step)
        n += 1
        if remaining <= step:
            assert q_next == slerp(q, target, 1.0)  # arrives exactly, in the step that can reach it
            break
        assert angle_between(q_next, target) == pytest.approx(remaining - step, abs=1e-13)
        assert angle_between(q_next, target) < remaining
        q = q_next
        assert n < 400
    assert math.ceil(theta / step - 1e-9) <= n <= max(1, math.ceil(theta / step + 1e-9))


def test_rotate_towards_no_snapping_band() -> None:
    q0 = (1.0, 0.0, 0.0, 0.0)
    q1 = axis_angle((0.0, 1.0, 0.0), 1e-9)
    out = rotate_towards(q0, q1, 0.4e-9)
    assert angle_between(q0, out) == pytest.approx(0.4e-9, rel=1e-6)
    assert angle_between(out, q1) == pytest.approx(0.6e-9, rel=1e-6)
    assert rotate_towards(q0, q1, 1e-9) == q1


def test_rotate_towards_opposite_sign_target_is_already_there() -> None:
    q = (0.2, 0.5, -0.1, 0.8)
    assert rotate_towards(q, neg(q), 0.0) == normalize(q)
    assert rotate_towards(q, q, 0.0) == normalize(q)
    out = rotate_towards(np.array([q]), np.array([neg(q)]), 0.0)
    assert np.array_equal(out[0], normalize(np.array(q)))


def test_rotate_towards_zero_limit_stays() -> None:
    q0 = (0.2, 0.5, -0.1, 0.8)
    q1 = (0.9, 0.1, 0.1, 0.0)
    assert rotate_towards(q0, q1, 0.0) == normalize(q0)


def test_rotate_towards_batch_matches_scalar() -> None:
    rng = np.random.default_rng(12)
    C = rng.normal(size=(40, 4))
    G = rng.normal(size=(40, 4))
    M = rng.random(40) * 3.5
    out = rotate_towards(C, G, M)
    for i in range(40):
        ref = rotate_towards(tuple(C[i]), tuple(G[i]), float(M[i]))
        assert angle_between(tuple(out[i]), ref) <= 1e-15
    assert rotate_towards(C, G, 0.5).shape == (40, 4)
    assert rotate_towards(tuple(C[0]), tuple(G[0]), np.array([0.1, 0.2])).shape == (2, 4)


def test_rotate_towards_rejects_negative_limits() -> None:
    q = (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"max_angle must be >= 0 rad, got -0\.1"):
        rotate_towards(q, q, -0.1)
    with pytest.raises(ValueError, match="max_angle must be >= 0 rad, got nan"):
        rotate_towards(q, q, math.nan)
    with pytest.raises(ValueError, match="max_angle must be >= 0"):
        rotate_towards(np.array(q), np.array(q), np.array([0.1, -1.0]))


# --------------------------------------------------------------------------------------------------
# rigid transforms


def test_interpolate_rigid_lerps_translation_and_slerps_rotation() -> None:
    q0 = normalize((0.9, 0.1, -0.3, 0.2))
    q1 = multiply(axis_angle((1.0, 2.0, -0.5), 2.5), q0)
    p0 = (1.0, -2.0, 0.5)
    p1 = (-3.0, 4.0, 2.5)
    T0 = make_transform(q0, p0)
    T1 = make_transform(neg(q1), p1)
    for t in (0.0, 0.25, 0.5, 1.0, 1.5):
        T = interpolate_rigid(T0, T1, t)
        q, p = split_transform(T)
        assert p == tuple((1.0 - t) * a + t * b for a, b in zip(p0, p1, strict=True))
        assert angle_between(q, slerp(q0, q1, t)) <= 1e-15
        assert T[3] == (0.0, 0.0, 0.0, 1.0)
        assert np.allclose(np.array(T)[:3, :3], np.array(to_matrix(slerp(q0, q1, t))), atol=1e-15)
    assert np.allclose(np.array(interpolate_rigid(T0, T1, 0.0)), np.array(T0), atol=1e-15)
    assert np.allclose(np.array(interpolate_rigid(T0, T1, 1.0)), np.array(T1), atol=1e-15)


def test_interpolate_rigid_batch() -> None:
    rng = np.random.default_rng(5)
    Q = rng.normal(size=(2, 10, 4))
    P = rng.normal(size=(2, 10, 3))
    T0 = make_transform(Q[0], P[0])
    T1 = make_transform(Q[1], P[1])
    ts = rng.random(10)
    out = interpolate_rigid(T0, T1, ts)
    assert out.shape == (10, 4, 4)
    for i in range(10):
        ref = interpolate_rigid(T0[i].tolist(), T1[i].tolist(), float(ts[i]))
        assert np.allclose(out[i], np.array(ref), atol=1e-15)
    assert interpolate_rigid(T0[0], T1[0], ts).shape == (10, 4, 4)


def test_interpolate_rigid_rejects_a_bad_matrix() -> None:
    T = make_transform((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    bad = (T[0], T[1], T[2], (0.0, 0.0, 1.0, 1.0))
    with pytest.raises(ValueError):
        interpolate_rigid(T, bad, 0.5)


# --------------------------------------------------------------------------------------------------
# import weight


def test_importing_interpolation_pulls_in_neither_scipy_nor_matplotlib() -> None:
    code = (
        "import sys, bridge.rotation.interpolation; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'matplotlib')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_norm_of_results_is_one() -> None:
    q0 = (2.0, 0.0, 0.0, 0.0)
    q1 = (0.0, 0.0, 0.0, 3.0)
    for f in (slerp, nlerp):
        assert norm(f(q0, q1, 0.3)) == pytest.approx(1.0, abs=2e-16)
