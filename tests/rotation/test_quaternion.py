"""Properties of the quaternion algebra (bridge.rotation.quaternion), scalar and batch paths."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from bridge.rotation import quaternion as qt
from bridge.rotation.conversions import from_axis_angle, to_matrix

# ---------------------------------------------------------------------------------------------------
# strategies

# Components below 1e-100 are mapped to 0: the batch norms (sqrt of a sum of squares) underflow for
# components below ~1e-154 and the scalar log/power overflow for vector parts below ~1e-308; both are
# reported to the owner of quaternion.py and left out of these properties until fixed.
_coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False).map(
    lambda c: 0.0 if abs(c) < 1e-100 else c
)
quats = st.tuples(_coord, _coord, _coord, _coord).filter(lambda q: math.hypot(*q) > 1e-3)
unit_quats = quats.map(qt.normalize)
vecs = st.tuples(*(st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False),) * 3)
exponents = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
quat_batches = st.lists(quats, min_size=1, max_size=6)

EPS = 1e-15  # the scalar/batch agreement bound for results of size <= ~1
SETTINGS = settings(max_examples=150, deadline=None)


def _close(a: object, b: object, tol: float) -> bool:
    """Max-norm distance within ``tol``, relative to the size of ``b`` when that exceeds 1."""
    A = np.asarray(a, dtype=float)
    B = np.asarray(b, dtype=float)
    return bool(np.max(np.abs(A - B)) <= tol * max(1.0, float(np.max(np.abs(B)))))


# ---------------------------------------------------------------------------------------------------
# exact values


def test_unit_products_follow_hamilton() -> None:
    i, j, k = (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0)
    assert qt.multiply(i, j) == k
    assert qt.multiply(j, k) == i
    assert qt.multiply(k, i) == j
    assert qt.multiply(j, i) == (0.0, 0.0, 0.0, -1.0)
    assert qt.multiply(i, i) == (-1.0, 0.0, 0.0, 0.0)
    assert qt.multiply(qt.multiply(i, j), k) == (-1.0, 0.0, 0.0, 0.0)  # ijk = -1


def test_rotate_quarter_turn_about_z_takes_x_to_y() -> None:
    q = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    assert qt.rotate(q, (1.0, 0.0, 0.0)) == pytest.approx((0.0, 1.0, 0.0), abs=4.5e-16)
    assert qt.rotate(q, (0.0, 1.0, 0.0)) == pytest.approx((-1.0, 0.0, 0.0), abs=4.5e-16)
    assert qt.rotate(q, (0.0, 0.0, 2.5)) == (0.0, 0.0, 2.5)


def test_conjugate_norm_inverse_exact() -> None:
    assert qt.conjugate((1.0, 2.0, -3.0, 4.0)) == (1.0, -2.0, 3.0, -4.0)
    assert qt.norm((1.0, 2.0, 2.0, 4.0)) == 5.0
    assert qt.inverse((0.0, 2.0, 0.0, 0.0)) == (0.0, -0.5, 0.0, 0.0)
    assert qt.dot((1.0, 2.0, 3.0, 4.0), (4.0, 3.0, 2.0, 1.0)) == 20.0


def test_canonical_picks_w_positive_then_first_nonzero() -> None:
    assert qt.canonical((-0.5, 0.5, 0.5, 0.5)) == (0.5, -0.5, -0.5, -0.5)
    assert qt.canonical((0.0, -1.0, 0.0, 0.0)) == (-0.0, 1.0, -0.0, -0.0)
    assert qt.canonical((0.0, 0.0, -0.6, 0.8)) == (-0.0, -0.0, 0.6, -0.8)
    assert qt.canonical((0.0, 0.0, 0.0, -1.0)) == (-0.0, -0.0, -0.0, 1.0)


def test_log_exp_power_of_a_quarter_turn() -> None:
    q = from_axis_angle((0.0, 0.0, 1.0), math.pi / 2)
    assert qt.log(q) == pytest.approx((0.0, 0.0, 0.0, math.pi / 4), abs=4.5e-16)
    half = qt.power(q, 0.5)
    assert half == pytest.approx(from_axis_angle((0.0, 0.0, 1.0), math.pi / 4), abs=4.5e-16)
    assert qt.exp((0.0, 0.0, 0.0, math.pi / 4)) == pytest.approx(q, abs=4.5e-16)
    # log of -1: the axis is undefined, +x is chosen
    assert qt.log((-1.0, 0.0, 0.0, 0.0)) == (0.0, math.pi, 0.0, 0.0)


def test_angle_between_exact_cases() -> None:
    a = qt.IDENTITY
    assert qt.angle_between(a, a) == 0.0
    assert qt.angle_between(a, (-1.0, 0.0, 0.0, 0.0)) == 0.0
    assert qt.angle_between(a, (0.0, 0.0, 1.0, 0.0)) == pytest.approx(math.pi, abs=4e-16)
    tiny = from_axis_angle((1.0, 0.0, 0.0), 1e-12)
    assert qt.angle_between(a, tiny) == pytest.approx(1e-12, rel=1e-15)


# ---------------------------------------------------------------------------------------------------
# algebraic properties


@SETTINGS
@given(quats, quats, quats)
def test_multiply_is_associative(a: qt.Quat, b: qt.Quat, c: qt.Quat) -> None:
    assert _close(qt.multiply(qt.multiply(a, b), c), qt.multiply(a, qt.multiply(b, c)), 1e-15)


@SETTINGS
@given(quats)
def test_inverse_is_two_sided(q: qt.Quat) -> None:
    tol = 4e-16 * (1.0 + 1.0 / qt.norm(q))
    assert _close(qt.multiply(q, qt.inverse(q)), qt.IDENTITY, tol)
    assert _close(qt.multiply(qt.inverse(q), q), qt.IDENTITY, tol)


@SETTINGS
@given(quats, quats)
def test_conjugate_reverses_products(a: qt.Quat, b: qt.Quat) -> None:
    assert qt.conjugate(qt.conjugate(a)) == tuple(a)
    assert _close(qt.conjugate(qt.multiply(a, b)), qt.multiply(qt.conjugate(b), qt.conjugate(a)), 5e-16)
    # q q* = |q|^2, a real number
    w, x, y, z = qt.multiply(a, qt.conjugate(a))
    assert w == pytest.approx(qt.norm(a) ** 2, rel=1e-15)
    assert (x, y, z) == pytest.approx((0.0, 0.0, 0.0), abs=4.5e-16)


@SETTINGS
@given(quats, quats)
def test_norm_is_multiplicative(a: qt.Quat, b: qt.Quat) -> None:
    assert qt.norm(qt.multiply(a, b)) == pytest.approx(qt.norm(a) * qt.norm(b), rel=1e-15)


@SETTINGS
@given(quats)
def test_normalize_gives_unit_norm_and_same_direction(q: qt.Quat) -> None:
    n = qt.normalize(q)
    assert qt.norm(n) == pytest.approx(1.0, abs=2.3e-16)
    assert _close(np.asarray(n) * qt.norm(q), q, 5e-16)


@SETTINGS
@given(quats, vecs)
def test_rotate_equals_matrix_times_vector(q: qt.Quat, v: qt.Vec3) -> None:
    M = np.array(to_matrix(q))
    assert _close(qt.rotate(q, v), M @ np.array(v), 1e-14)
    # and the same matrix as scipy's (the independent oracle), scalar-last there
    S = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    assert _close(qt.rotate(q, v), S @ np.array(v), 2e-14)


@SETTINGS
@given(quats, vecs)
def test_rotate_keeps_length_and_is_scale_free(q: qt.Quat, v: qt.Vec3) -> None:
    r = qt.rotate(q, v)
    assert math.hypot(*r) == pytest.approx(math.hypot(*v), rel=1e-15, abs=1e-14)
    assert _close(qt.rotate(tuple(3.0 * c for c in q), v), r, 1e-14)


@SETTINGS
@given(quats, quats, vecs)
def test_rotate_composition_is_multiply(a: qt.Quat, b: qt.Quat, v: qt.Vec3) -> None:
    assert _close(qt.rotate(a, qt.rotate(b, v)), qt.rotate(qt.multiply(a, b), v), 1e-13)


@SETTINGS
@given(quats)
def test_exp_inverts_log(q: qt.Quat) -> None:
    # relative error of a few ulp times (1 + |ln|q|| + angle)
    assert _close(qt.exp(qt.log(q)), q, 3e-15 * qt.norm(q))


@SETTINGS
@given(st.tuples(*(st.floats(-3.0, 3.0, allow_nan=False),) * 4))
def test_log_inverts_exp_on_the_principal_branch(p: qt.Quat) -> None:
    # log(exp(p)) == p while the vector part has length < pi (principal branch)
    if math.hypot(p[1], p[2], p[3]) >= math.pi - 1e-6:
        p = (p[0], 0.5 * p[1], 0.5 * p[2], 0.5 * p[3])
    assert _close(qt.log(qt.exp(p)), p, 2e-15)


@SETTINGS
@given(unit_quats, exponents, exponents)
def test_power_adds_exponents_for_canonical_q(q: qt.Quat, a: float, b: float) -> None:
    c = qt.canonical(q)
    assert _close(qt.multiply(qt.power(c, a), qt.power(c, b)), qt.power(c, a + b), 4e-15)


@SETTINGS
@given(quats)
def test_power_special_exponents(q: qt.Quat) -> None:
    assert _close(qt.power(q, 0.0), qt.IDENTITY, 0.0)
    assert _close(qt.power(q, 1.0), q, 1e-15)
    assert _close(qt.power(q, -1.0), qt.inverse(q), 2e-15 / qt.norm(q))
    assert _close(qt.power(q, 2.0), qt.multiply(q, q), 4e-15)


@SETTINGS
@given(unit_quats, exponents)
def test_power_scales_the_rotation_angle(q: qt.Quat, a: float) -> None:
    c = qt.canonical(q)
    # angle of c in [0, pi]; the angle of c**a is |a| times that, folded into [0, pi]
    theta = 2.0 * math.atan2(math.hypot(c[1], c[2], c[3]), c[0])
    expected = abs(a) * theta % (2 * math.pi)
    expected = min(expected, 2 * math.pi - expected)
    assert qt.angle_between(qt.IDENTITY, qt.power(c, a)) == pytest.approx(expected, abs=2e-14)


@SETTINGS
@given(quats, quats)
def test_angle_between_is_symmetric_and_sign_blind(a: qt.Quat, b: qt.Quat) -> None:
    d = qt.angle_between(a, b)
    assert 0.0 <= d <= math.pi
    assert qt.angle_between(b, a) == d
    neg_a = tuple(-c for c in a)
    neg_b = tuple(-c for c in b)
    assert qt.angle_between(neg_a, b) == d
    assert qt.angle_between(a, neg_b) == d
    assert qt.angle_between(tuple(2.0 * c for c in a), b) == pytest.approx(d, abs=1e-15)


@SETTINGS
@given(unit_quats, unit_quats)
def test_angle_between_is_the_angle_of_the_relative_rotation(a: qt.Quat, b: qt.Quat) -> None:
    rel = qt.multiply(b, qt.conjugate(a))
    expected = Rotation.from_quat([rel[1], rel[2], rel[3], rel[0]]).magnitude()
    assert qt.angle_between(a, b) == pytest.approx(expected, abs=1e-14)


@SETTINGS
@given(quats)
def test_canonical_is_idempotent_and_same_rotation(q: qt.Quat) -> None:
    c = qt.canonical(q)
    assert qt.canonical(c) == c
    assert c in (tuple(q), tuple(-v for v in q))
    assert c[0] >= 0.0
    assert qt.canonical(tuple(-v for v in q)) == c or c[0] == 0.0 == q[1] == q[2] == q[3]


# ---------------------------------------------------------------------------------------------------
# scalar path == batch path


def _rows(f: Callable[..., Any], *columns: Sequence[Any]) -> np.ndarray:
    return np.array([f(*args) for args in zip(*columns, strict=True)])


@SETTINGS
@given(quat_batches, quat_batches, st.lists(vecs, min_size=6, max_size=6), exponents)
def test_scalar_and_batch_paths_agree(
    qa: list[qt.Quat], qb: list[qt.Quat], vs: list[qt.Vec3], a: float
) -> None:
    n = min(len(qa), len(qb))
    qa, qb, vs = qa[:n], qb[:n], vs[:n]
    A, B, V = np.array(qa), np.array(qb), np.array(vs)
    assert _close(qt.multiply(A, B), _rows(qt.multiply, qa, qb), EPS)
    assert np.array_equal(qt.conjugate(A), _rows(qt.conjugate, qa))
    assert _close(qt.norm(A), _rows(qt.norm, qa), EPS)
    assert _close(qt.dot(A, B), _rows(qt.dot, qa, qb), EPS)
    assert _close(qt.normalize(A), _rows(qt.normalize, qa), EPS)
    assert _close(qt.inverse(A) * qt.norm(A)[:, None] ** 2, _rows(qt.conjugate, qa), 4 * EPS)
    assert np.array_equal(qt.canonical(A), _rows(qt.canonical, qa))
    assert _close(qt.exp(A), _rows(qt.exp, qa), 3 * EPS)
    assert _close(qt.log(A), _rows(qt.log, qa), 3 * EPS)
    assert _close(qt.power(A, a), _rows(lambda q: qt.power(q, a), qa), 3 * EPS)
    assert _close(qt.rotate(A, V), _rows(qt.rotate, qa, vs), 10 * EPS)  # |v| <= 17
    assert _close(qt.angle_between(A, B), _rows(qt.angle_between, qa, qb), 2 * EPS)


def test_batch_path_broadcasts_and_keeps_leading_shape() -> None:
    rng = np.random.default_rng(7)
    A = rng.normal(size=(2, 3, 4))
    b = (0.5, 0.5, 0.5, 0.5)
    out = qt.multiply(A, b)
    assert out.shape == (2, 3, 4)
    assert _close(out[1, 2], qt.multiply(tuple(A[1, 2]), b), EPS)
    v = qt.rotate(A, np.array([1.0, 2.0, 3.0]))
    assert v.shape == (2, 3, 3)
    p = qt.power(A[0, 0], np.array([0.0, 0.5, 1.0]))
    assert p.shape == (3, 4)
    assert _close(p[1], qt.power(tuple(A[0, 0]), 0.5), EPS)


def test_batch_shape_errors() -> None:
    with pytest.raises(ValueError, match=r"expected quaternions of shape \(\.\.\., 4\), got \(3,\)"):
        qt.normalize(np.zeros(3))
    with pytest.raises(ValueError, match=r"expected vectors of shape \(\.\.\., 3\), got \(2, 4\)"):
        qt.rotate(np.ones((2, 4)), np.ones((2, 4)))


# ---------------------------------------------------------------------------------------------------
# the zero quaternion is no rotation

ZERO = (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "call",
    [
        lambda q: qt.normalize(q),
        lambda q: qt.inverse(q),
        lambda q: qt.log(q),
        lambda q: qt.power(q, 0.5),
        lambda q: qt.rotate(q, (1.0, 0.0, 0.0)),
        lambda q: qt.angle_between(q, qt.IDENTITY),
        lambda q: qt.angle_between(qt.IDENTITY, q),
    ],
    ids=["normalize", "inverse", "log", "power", "rotate", "angle_between_a", "angle_between_b"],
)
@pytest.mark.parametrize("batch", [False, True], ids=["scalar", "batch"])
def test_zero_quaternion_raises(call: Callable[[Any], object], batch: bool) -> None:
    q: object = np.array([ZERO, qt.IDENTITY]) if batch else ZERO
    with pytest.raises(ValueError):
        call(q)


def test_normalize_rejects_non_finite() -> None:
    with pytest.raises(ValueError, match="cannot normalize quaternion"):
        qt.normalize((math.inf, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="cannot normalize quaternion"):
        qt.normalize((math.nan, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="zero or non-finite"):
        qt.normalize(np.array([[1.0, 0.0, 0.0, math.nan]]))


def test_rotate_by_tiny_and_huge_quaternions_on_both_paths() -> None:
    # |q|^2 under- or overflows: the rotation of q / |q| all the same, scalar and batch alike
    v = (0.3, 0.2, 0.1)
    base = (1.0, 2.0, 0.0, 0.1)
    expected = qt.rotate(base, v)
    for scale in (1e-200, 1e-250, 1e200, 1e300):
        q = tuple(scale * c for c in base)
        assert qt.rotate(q, v) == pytest.approx(expected, abs=1e-15)
        batch = qt.rotate(np.array([q, base]), np.array(v))
        assert batch[0].tolist() == pytest.approx(expected, abs=1e-15)
        assert batch[1].tolist() == list(expected)
    with pytest.raises(ValueError, match="cannot rotate by the zero quaternion"):
        qt.rotate(np.zeros((2, 4)), np.array(v))
    with pytest.raises(ValueError, match="cannot rotate by the zero quaternion"):
        qt.rotate(np.array([[math.inf, 0.0, 0.0, 0.0]]), np.array(v))
