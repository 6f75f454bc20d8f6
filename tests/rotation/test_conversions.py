"""Conversions (bridge.rotation.conversions): exact cases, scipy as the oracle, round trips, both paths."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from bridge.rotation import conversions as cv
from bridge.rotation import quaternion as qt

# Components below 1e-100 are mapped to 0: the algebra's sqrt-of-squares batch norms underflow there
# (reported to the lead); the conversions themselves are tested down to subnormals separately.
_coord = st.floats(-1.0, 1.0, allow_nan=False).map(lambda c: 0.0 if abs(c) < 1e-100 else c)
quats = st.tuples(_coord, _coord, _coord, _coord).filter(lambda q: math.hypot(*q) > 1e-3)
unit_quats = quats.map(qt.normalize)
axes = st.tuples(_coord, _coord, _coord).filter(lambda v: math.hypot(*v) > 1e-3)
angles = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
points = st.tuples(*(st.floats(-10.0, 10.0, allow_nan=False),) * 3)
SETTINGS = settings(max_examples=150, deadline=None)

SQ = math.sqrt(0.5)
ULP = 2.3e-16


def _scipy(q: object) -> Rotation:
    a = np.asarray(q, dtype=float)
    return Rotation.from_quat(np.roll(a, -1, axis=-1))


def _scipy_quat(r: Rotation) -> np.ndarray:
    return np.roll(r.as_quat(), 1, axis=-1)


def _maxdiff(a: object, b: object) -> float:
    return float(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))))


def _signless(a: object, b: object) -> float:
    """Distance of two quaternions up to sign (canonical signs may differ when w is ~0)."""
    A = np.asarray(a, dtype=float)
    B = np.asarray(b, dtype=float)
    return min(_maxdiff(A, B), _maxdiff(A, -B))


def _canon(q: object) -> np.ndarray:
    return np.asarray(qt.canonical(qt.normalize(np.asarray(q, dtype=float))))


def _random_quats(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, 4))


# ---------------------------------------------------------------------------------------------------
# exact values


def test_quarter_turn_about_z_matrix() -> None:
    q = (SQ, 0.0, 0.0, SQ)
    M = cv.to_matrix(q)
    assert np.allclose(M, [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], rtol=0, atol=ULP)
    assert cv.from_matrix(((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))) == pytest.approx(q, abs=ULP)


@pytest.mark.parametrize(
    ("matrix", "quat"),
    [
        (((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), (1.0, 0.0, 0.0, 0.0)),
        (((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)), (0.0, 1.0, 0.0, 0.0)),
        (((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)), (0.0, 0.0, 1.0, 0.0)),
        (((-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0)), (0.0, 0.0, 0.0, 1.0)),
        # half turn about (1, 1, 0)/sqrt(2): swaps x and y, negates z
        (((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)), (0.0, SQ, SQ, 0.0)),
        # a third of a turn about (1, 1, 1): cycles the axes x -> y -> z
        (((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)), (0.5, 0.5, 0.5, 0.5)),
    ],
    ids=["identity", "half-x", "half-y", "half-z", "half-xy", "third-xyz"],
)
def test_from_matrix_exact_cases(matrix: cv.Mat3, quat: qt.Quat) -> None:
    assert cv.from_matrix(matrix) == pytest.approx(quat, abs=ULP)
    assert np.allclose(cv.to_matrix(quat), matrix, rtol=0, atol=2 * ULP)
    assert np.allclose(cv.from_matrix(np.array(matrix)), quat, rtol=0, atol=ULP)


def test_half_turns_give_the_canonical_sign() -> None:
    # -q is the same rotation; the canonical one (first non-zero component positive) comes back
    assert cv.from_matrix(cv.to_matrix((0.0, -SQ, SQ, 0.0))) == pytest.approx((0.0, SQ, -SQ, 0.0), abs=ULP)


def test_axis_angle_exact_cases() -> None:
    assert cv.from_axis_angle((0.0, 0.0, 2.0), math.pi / 2) == (
        math.cos(math.pi / 4),
        0.0,
        0.0,
        math.sin(math.pi / 4),
    )
    assert cv.to_axis_angle(qt.IDENTITY) == ((1.0, 0.0, 0.0), 0.0)
    assert cv.to_axis_angle((-3.0, 0.0, 0.0, 0.0)) == ((1.0, 0.0, 0.0), 0.0)
    assert cv.to_axis_angle((0.0, 0.0, -1.0, 0.0)) == ((-0.0, 1.0, -0.0), math.pi)
    axis, angle = cv.to_axis_angle((SQ, 0.0, 0.0, -SQ))  # -90 deg about z == 90 deg about -z
    assert axis == (0.0, 0.0, -1.0)
    assert angle == pytest.approx(math.pi / 2, abs=ULP)
    # w < 0 is canonicalized first: the short way
    axis, angle = cv.to_axis_angle(cv.from_axis_angle((1.0, 0.0, 0.0), 1.5 * math.pi))
    assert axis == pytest.approx((-1.0, 0.0, 0.0), abs=ULP)
    assert angle == pytest.approx(0.5 * math.pi, abs=4 * ULP)


def test_from_axis_angle_keeps_the_sign_of_long_angles() -> None:
    q = cv.from_axis_angle((1.0, 0.0, 0.0), 2 * math.pi)
    assert q == pytest.approx((-1.0, 0.0, 0.0, 0.0), abs=ULP)


def test_axis_angle_accuracy_near_zero_and_pi() -> None:
    for angle in (1e-300, 1e-12, 1e-6, math.pi - 1e-6, math.pi - 1e-12, math.pi):
        axis, got = cv.to_axis_angle(cv.from_axis_angle((1.0, 2.0, 2.0), angle))
        assert got == pytest.approx(angle, rel=1e-15, abs=0)
        assert axis == pytest.approx((1 / 3, 2 / 3, 2 / 3), abs=ULP)


def test_rotvec_exact_and_tiny() -> None:
    assert cv.from_rotvec((0.0, 0.0, 0.0)) == (1.0, 0.0, 0.0, 0.0)
    assert cv.to_rotvec((1.0, 0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)
    assert cv.from_rotvec((0.0, math.pi, 0.0)) == pytest.approx((0.0, 0.0, 1.0, 0.0), abs=ULP)
    tiny = cv.from_rotvec((1e-200, -2e-200, 0.0))
    assert tiny == (1.0, 5e-201, -1e-200, 0.0)
    assert cv.to_rotvec(tiny) == pytest.approx((1e-200, -2e-200, 0.0), rel=1e-15, abs=0)
    # a pure-vector quaternion of subnormal size still is a half turn
    assert cv.to_rotvec((0.0, 1e-320, 0.0, 0.0)) == (math.pi, 0.0, 0.0)


def test_tiny_and_huge_quaternions_are_rotations() -> None:
    for scale in (1e-160, 1e-310, 1e160):
        q = (scale, 0.0, 0.0, scale)  # 90 deg about z
        M = cv.to_matrix(q)
        assert np.allclose(M, cv.to_matrix((SQ, 0.0, 0.0, SQ)), rtol=0, atol=2 * ULP)
        assert np.allclose(cv.to_matrix(np.array(q)), M, rtol=0, atol=2 * ULP)
        axis, angle = cv.to_axis_angle(np.array([q]))
        assert np.allclose(axis, [[0.0, 0.0, 1.0]], rtol=0, atol=ULP)
        assert np.allclose(angle, [math.pi / 2], rtol=0, atol=2 * ULP)


def test_rotation_about_axis_through_point_exact() -> None:
    # 90 deg about the vertical line through (1, 0, 0): the origin goes to (1, -1, 0)
    T = np.array(cv.rotation_about_axis_through_point((0.0, 0.0, 1.0), math.pi / 2, (1.0, 0.0, 0.0)))
    assert np.allclose(T @ [0.0, 0.0, 0.0, 1.0], [1.0, -1.0, 0.0, 1.0], rtol=0, atol=2 * ULP)
    assert np.allclose(T @ [1.0, 0.0, 5.0, 1.0], [1.0, 0.0, 5.0, 1.0], rtol=0, atol=2 * ULP)
    assert np.allclose(T @ [2.0, 0.0, 0.0, 1.0], [1.0, 1.0, 0.0, 1.0], rtol=0, atol=2 * ULP)
    assert tuple(T[3]) == (0.0, 0.0, 0.0, 1.0)


def test_make_transform_exact() -> None:
    T = cv.make_transform((SQ, 0.0, 0.0, SQ), (1.0, 2.0, 3.0))
    assert T[3] == (0.0, 0.0, 0.0, 1.0)
    assert (T[0][3], T[1][3], T[2][3]) == (1.0, 2.0, 3.0)
    q, t = cv.split_transform(T)
    assert q == pytest.approx((SQ, 0.0, 0.0, SQ), abs=ULP)
    assert t == (1.0, 2.0, 3.0)
    assert cv.to_matrix4(qt.IDENTITY) == (
        (1.0, 0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0, 0.0),
        (0.0, 0.0, 1.0, 0.0),
        (0.0, 0.0, 0.0, 1.0),
    )


# ---------------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    ("matrix", "message"),
    [
        (
            ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),
            r"not a proper rotation matrix \(determinant -1.0\)",
        ),
        (((0.0, 0.0, 0.0),) * 3, r"not a proper rotation matrix \(determinant 0.0\)"),
        (
            ((math.nan, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            r"not a proper rotation matrix \(determinant nan\)",
        ),
        (((1.0, 0.0), (0.0, 1.0)), r"expected a 3x3 matrix \(3 rows of 3 numbers\)"),
    ],
    ids=["reflection", "singular", "nan", "2x2"],
)
def test_from_matrix_rejects_non_rotations(matrix: cv.MatIn, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        cv.from_matrix(matrix)


def test_from_matrix_batch_rejects_non_rotations() -> None:
    with pytest.raises(ValueError, match=r"determinant <= 0 or non-finite\) in the batch"):
        cv.from_matrix(np.array([np.eye(3), np.diag([1.0, 1.0, -1.0])]))
    with pytest.raises(ValueError, match=r"expected matrices of shape \(\.\.\., 3, 3\), got \(4, 4\)"):
        cv.from_matrix(np.eye(4))


def test_zero_quaternion_and_zero_axis_raise() -> None:
    zero = (0.0, 0.0, 0.0, 0.0)
    for f in (cv.to_matrix, cv.to_matrix4, cv.to_axis_angle, cv.to_rotvec):
        with pytest.raises(ValueError, match="is no rotation"):
            f(zero)
        with pytest.raises(ValueError, match="is no rotation"):
            f(np.array([qt.IDENTITY, zero]))
    with pytest.raises(
        ValueError, match=r"rotation axis must be a non-zero finite vector, got \(0.0, 0.0, 0.0\)"
    ):
        cv.from_axis_angle((0.0, 0.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="rotation axis must be a non-zero finite vector"):
        cv.axis_angle_matrix(np.zeros((2, 3)), 1.0)


def test_4x4_checks() -> None:
    T = [list(row) for row in cv.make_transform(qt.IDENTITY, (1.0, 0.0, 0.0))]
    with pytest.raises(ValueError, match=r"not a pure rotation: translation \(1.0, 0.0, 0.0\) is not zero"):
        cv.from_matrix4(T)
    with pytest.raises(ValueError, match="not a pure rotation: a translation in the batch"):
        cv.from_matrix4(np.array([T]))
    T[3] = [0.0, 0.0, 0.5, 1.0]
    with pytest.raises(ValueError, match=r"not a rigid transform: bottom row \(0.0, 0.0, 0.5, 1.0\)"):
        cv.split_transform(T)
    with pytest.raises(ValueError, match="not a rigid transform: a bottom row in the batch"):
        cv.split_transform(np.array([T]))
    with pytest.raises(ValueError, match=r"expected a 4x4 matrix"):
        cv.split_transform([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


# ---------------------------------------------------------------------------------------------------
# scipy as the oracle


def test_to_matrix_matches_scipy_and_is_scale_free() -> None:
    qs = _random_quats(2000, 1)
    assert _maxdiff(cv.to_matrix(qs), _scipy(qs).as_matrix()) < 2e-15
    assert _maxdiff(cv.to_matrix(7.0 * qs), cv.to_matrix(qs)) < 2e-15


def test_from_matrix_matches_scipy() -> None:
    qs = _random_quats(2000, 2)
    M = _scipy(qs).as_matrix()
    expected = _canon(_scipy_quat(_scipy(qs)))
    assert _maxdiff(cv.from_matrix(M), expected) < 1e-15
    assert np.all(cv.from_matrix(M)[:, 0] >= 0.0)


def test_from_matrix_near_and_at_half_turns() -> None:
    rng = np.random.default_rng(3)
    axis = rng.normal(size=(2000, 3))
    angle = math.pi - 10.0 ** rng.uniform(-16, 0, size=2000)
    angle[:500] = math.pi
    q = cv.from_axis_angle(axis, angle)
    back = cv.from_matrix(cv.to_matrix(q))
    assert float(np.max(qt.angle_between(q, back))) < 2e-15
    assert (
        float(np.max(qt.angle_between(back, _canon(_scipy_quat(Rotation.from_matrix(cv.to_matrix(q)))))))
        < 2e-15
    )


def test_axis_angle_and_rotvec_match_scipy() -> None:
    rng = np.random.default_rng(4)
    rv = rng.normal(size=(2000, 3)) * rng.uniform(0, 1.2, size=(2000, 1))
    ref = _scipy_quat(Rotation.from_rotvec(rv))
    assert _maxdiff(cv.from_rotvec(rv), ref) < 1e-15
    axis = rv / np.linalg.norm(rv, axis=1, keepdims=True)
    angle = np.linalg.norm(rv, axis=1)
    assert _maxdiff(cv.from_axis_angle(axis, angle), ref) < 1e-15
    assert _maxdiff(cv.axis_angle_matrix(axis, angle), Rotation.from_rotvec(rv).as_matrix()) < 2e-15
    qs = _random_quats(2000, 5)
    assert _maxdiff(cv.to_rotvec(qs), _scipy(qs).as_rotvec()) < 4e-15
    a, th = cv.to_axis_angle(qs)
    assert _maxdiff(th, _scipy(qs).magnitude()) < 2e-15
    assert _maxdiff(np.linalg.norm(a, axis=1), 1.0) < 3e-16


# ---------------------------------------------------------------------------------------------------
# round trips and properties


@SETTINGS
@given(quats)
def test_matrix_round_trip(q: qt.Quat) -> None:
    M = cv.to_matrix(q)
    A = np.array(M)
    assert _maxdiff(A @ A.T, np.eye(3)) < 2e-15
    assert np.linalg.det(A) == pytest.approx(1.0, abs=2e-15)
    back = cv.from_matrix(M)
    assert back[0] >= 0.0
    assert _signless(back, qt.normalize(q)) < 1e-15
    assert _maxdiff(cv.to_matrix(cv.from_matrix(M)), M) < 2e-15


@SETTINGS
@given(quats, points)
def test_matrix_acts_like_rotate(q: qt.Quat, v: qt.Vec3) -> None:
    assert _maxdiff(np.array(cv.to_matrix(q)) @ v, qt.rotate(q, v)) < 1e-14


@SETTINGS
@given(quats, quats)
def test_matrix_of_product_is_product_of_matrices(a: qt.Quat, b: qt.Quat) -> None:
    lhs = np.array(cv.to_matrix(qt.multiply(a, b)))
    assert _maxdiff(lhs, np.array(cv.to_matrix(a)) @ np.array(cv.to_matrix(b))) < 3e-15


@SETTINGS
@given(quats)
def test_matrix4_round_trip(q: qt.Quat) -> None:
    M4 = cv.to_matrix4(q)
    assert M4[3] == (0.0, 0.0, 0.0, 1.0)
    assert (M4[0][3], M4[1][3], M4[2][3]) == (0.0, 0.0, 0.0)
    assert _maxdiff(np.array(M4)[:3, :3], cv.to_matrix(q)) == 0.0
    assert _signless(cv.from_matrix4(M4), qt.normalize(q)) < 1e-15


@SETTINGS
@given(axes, angles)
def test_axis_angle_round_trip(axis: qt.Vec3, angle: float) -> None:
    q = cv.from_axis_angle(axis, angle)
    assert qt.norm(q) == pytest.approx(1.0, abs=3e-16)
    a, th = cv.to_axis_angle(q)
    assert 0.0 <= th <= math.pi
    assert math.hypot(*a) == pytest.approx(1.0, abs=3e-16)
    assert qt.angle_between(cv.from_axis_angle(a, th), q) < 2e-15
    # the folded angle: |angle| mod 2 pi, reflected into [0, pi]
    folded = abs(angle) % (2 * math.pi)
    assert th == pytest.approx(min(folded, 2 * math.pi - folded), abs=4e-15)


@SETTINGS
@given(axes, angles)
def test_rodrigues_equals_matrix_of_axis_angle(axis: qt.Vec3, angle: float) -> None:
    assert _maxdiff(cv.axis_angle_matrix(axis, angle), cv.to_matrix(cv.from_axis_angle(axis, angle))) < 2e-15


@SETTINGS
@example(q=(0.0, 0.7421087397429074, 0.7421087397429074, 0.08212531864923783))  # |axis| = 1 + 1 ulp
@given(quats)
def test_rotvec_round_trip(q: qt.Quat) -> None:
    rv = cv.to_rotvec(q)
    assert math.hypot(*rv) <= math.pi + 4e-16
    assert qt.angle_between(cv.from_rotvec(rv), q) < 2e-15


@SETTINGS
@given(axes, angles, points, points)
def test_rotation_about_axis_through_point(axis: qt.Vec3, angle: float, p0: qt.Vec3, v: qt.Vec3) -> None:
    T = np.array(cv.rotation_about_axis_through_point(axis, angle, p0))
    R = np.array(cv.axis_angle_matrix(axis, angle))

    def translation(t: Sequence[float] | np.ndarray) -> np.ndarray:
        M = np.eye(4)
        M[:3, 3] = t
        return M

    R4 = np.eye(4)
    R4[:3, :3] = R
    assert _maxdiff(T, translation(p0) @ R4 @ translation(-np.array(p0))) < 1e-14
    # the points of the axis line stay where they are
    n = np.array(axis) / math.hypot(*axis)
    on_line = np.append(np.array(p0) + 3.0 * n, 1.0)
    assert _maxdiff(T @ on_line, on_line) < 5e-14
    # and any other point turns about the line: distance to the line is kept
    image = (T @ np.append(v, 1.0))[:3]

    def dist(x: np.ndarray) -> float:
        d = x - np.array(p0)
        return float(np.linalg.norm(d - (d @ n) * n))

    assert dist(image) == pytest.approx(dist(np.array(v)), abs=5e-14)


@SETTINGS
@given(quats, points, quats, points, points)
def test_rigid_transforms(qa: qt.Quat, ta: qt.Vec3, qb: qt.Quat, tb: qt.Vec3, p: qt.Vec3) -> None:
    A = np.array(cv.make_transform(qa, ta))
    B = np.array(cv.make_transform(qb, tb))
    # acts as p -> R p + t
    expected = np.array(qt.rotate(qa, p)) + ta
    assert _maxdiff((A @ np.append(p, 1.0))[:3], expected) < 1e-13
    # composition: (qa, ta) (qb, tb) = (qa qb, qa tb + ta)
    q, t = cv.split_transform(A @ B)
    assert qt.angle_between(q, qt.multiply(qa, qb)) < 4e-15
    assert _maxdiff(t, np.array(qt.rotate(qa, tb)) + ta) < 1e-13
    q, t = cv.split_transform(cv.make_transform(qa, ta))
    assert _signless(q, qt.normalize(qa)) < 1e-15
    assert t == tuple(ta)


# ---------------------------------------------------------------------------------------------------
# scalar path == batch path


@SETTINGS
@given(st.lists(st.tuples(quats, axes, angles, points), min_size=1, max_size=5))
def test_scalar_and_batch_paths_agree(rows: list[tuple[qt.Quat, qt.Vec3, float, qt.Vec3]]) -> None:
    qs = [r[0] for r in rows]
    ax = [r[1] for r in rows]
    an = [r[2] for r in rows]
    pt = [r[3] for r in rows]
    QS, AX, AN, PT = np.array(qs), np.array(ax), np.array(an), np.array(pt)
    eps = 1e-15

    def each(f: Callable[..., Any], *cols: Sequence[Any]) -> np.ndarray:
        return np.array([f(*args) for args in zip(*cols, strict=True)])

    assert _maxdiff(cv.to_matrix(QS), each(cv.to_matrix, qs)) < eps
    mats = each(cv.to_matrix, qs)
    assert _maxdiff(cv.from_matrix(mats), each(lambda m: cv.from_matrix(m.tolist()), list(mats))) < eps
    assert _maxdiff(cv.to_matrix4(QS), each(cv.to_matrix4, qs)) < eps
    m4 = each(cv.to_matrix4, qs)
    assert _maxdiff(cv.from_matrix4(m4), each(lambda m: cv.from_matrix4(m.tolist()), list(m4))) < eps
    assert _maxdiff(cv.from_axis_angle(AX, AN), each(cv.from_axis_angle, ax, an)) < eps
    axis_b, angle_b = cv.to_axis_angle(QS)
    pairs = [cv.to_axis_angle(q) for q in qs]
    assert _maxdiff(axis_b, [p[0] for p in pairs]) < eps
    assert _maxdiff(angle_b, [p[1] for p in pairs]) < 2 * eps
    assert _maxdiff(cv.axis_angle_matrix(AX, AN), each(cv.axis_angle_matrix, ax, an)) < 2 * eps
    rv = each(cv.to_rotvec, qs)
    assert _maxdiff(cv.to_rotvec(QS), rv) < 2 * eps
    assert _maxdiff(cv.from_rotvec(rv), each(cv.from_rotvec, list(rv))) < eps
    T = cv.rotation_about_axis_through_point(AX, AN, PT)
    assert _maxdiff(T, each(cv.rotation_about_axis_through_point, ax, an, pt)) < 20 * eps  # |p| <= 17
    MT = cv.make_transform(QS, PT)
    assert _maxdiff(MT, each(cv.make_transform, qs, pt)) < eps
    qb, tb = cv.split_transform(MT)
    split = [cv.split_transform(m.tolist()) for m in MT]
    assert _maxdiff(qb, [s[0] for s in split]) < eps
    assert _maxdiff(tb, [s[1] for s in split]) == 0.0


def test_batch_shapes_broadcast() -> None:
    q = _random_quats(6, 9).reshape(2, 3, 4)
    assert cv.to_matrix(q).shape == (2, 3, 3, 3)
    assert cv.from_matrix(cv.to_matrix(q)).shape == (2, 3, 4)
    assert cv.to_matrix4(q).shape == (2, 3, 4, 4)
    assert cv.from_axis_angle((0.0, 0.0, 1.0), np.linspace(0, 1, 5)).shape == (5, 4)
    assert cv.axis_angle_matrix(np.eye(3), 0.5).shape == (3, 3, 3)
    T = cv.make_transform(q, (1.0, 2.0, 3.0))
    assert T.shape == (2, 3, 4, 4)
    assert cv.make_transform(qt.IDENTITY, np.zeros((5, 3))).shape == (5, 4, 4)
    qs, ts = cv.split_transform(T)
    assert qs.shape == (2, 3, 4)
    assert ts.shape == (2, 3, 3)
    assert cv.rotation_about_axis_through_point((0.0, 0.0, 1.0), 1.0, np.zeros((4, 3))).shape == (4, 4, 4)
    axis, angle = cv.to_axis_angle(q)
    assert axis.shape == (2, 3, 3)
    assert angle.shape == (2, 3)
    assert cv.to_rotvec(q).shape == (2, 3, 3)
    assert cv.from_rotvec(np.zeros((2, 3, 3))).shape == (2, 3, 4)
