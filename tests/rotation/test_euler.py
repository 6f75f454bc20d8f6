"""Euler angles (bridge.rotation.euler): scipy as the oracle for all 24 sequences, lock, round trips."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from bridge.rotation import quaternion as qt
from bridge.rotation.conversions import from_axis_angle, to_matrix
from bridge.rotation.euler import DEFAULT_LOCK_TOLERANCE, SEQUENCES, from_euler, to_euler

PI = math.pi
_coord = st.floats(-1.0, 1.0, allow_nan=False).map(lambda c: 0.0 if abs(c) < 1e-100 else c)
quats = st.tuples(_coord, _coord, _coord, _coord).filter(lambda q: math.hypot(*q) > 1e-3)
unit_quats = quats.map(qt.normalize)
sequences = st.sampled_from(SEQUENCES)
angle = st.floats(-PI, PI, allow_nan=False)
SETTINGS = settings(max_examples=150, deadline=None)


def _proper(seq: str) -> bool:
    return seq[0].lower() == seq[2].lower()


def _lock_values(seq: str) -> tuple[float, float]:
    return (0.0, PI) if _proper(seq) else (PI / 2, -PI / 2)


def _angle_diff(a: object, b: object) -> float:
    """Largest difference of angle arrays, modulo 2 pi (pi and -pi are the same angle)."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    return float(np.max(np.abs((d + PI) % (2 * PI) - PI)))


def _scipy_from_euler(seq: str, angles: np.ndarray) -> np.ndarray:
    return np.roll(Rotation.from_euler(seq, angles).as_quat(), 1, axis=-1)


def _scipy_as_euler(q: np.ndarray, seq: str) -> np.ndarray:
    r = Rotation.from_quat(np.roll(q, -1, axis=-1))
    result: np.ndarray = r.as_euler(seq, suppress_warnings=True)
    return result


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ---------------------------------------------------------------------------------------------------
# exact values and the lecture's products


def test_sequences_are_the_24_valid_strings() -> None:
    assert len(SEQUENCES) == 24 == len(set(SEQUENCES))
    assert sum(s.isupper() for s in SEQUENCES) == 12
    assert {s.lower() for s in SEQUENCES} == {s.lower() for s in SEQUENCES if s.isupper()}
    assert sum(_proper(s) for s in SEQUENCES) == 12  # 6 proper Euler x intrinsic/extrinsic


def test_single_quarter_turns() -> None:
    qz = from_axis_angle((0.0, 0.0, 1.0), PI / 2)
    assert from_euler("ZYX", (PI / 2, 0.0, 0.0)) == pytest.approx(qz, abs=3e-16)
    assert from_euler("xyz", (0.0, 0.0, PI / 2)) == pytest.approx(qz, abs=3e-16)
    assert to_euler(qz, "ZYX") == pytest.approx((PI / 2, 0.0, 0.0), abs=3e-16)
    assert to_euler(qz, "xyz") == pytest.approx((0.0, 0.0, PI / 2), abs=3e-16)
    qx = from_axis_angle((1.0, 0.0, 0.0), -PI / 2)
    assert to_euler(qx, "XYZ") == pytest.approx((-PI / 2, 0.0, 0.0), abs=3e-16)


def test_intrinsic_and_extrinsic_products() -> None:
    a, b, c = 0.3, -0.7, 1.1
    # the lecture's Rz Ry Rx: "ZYX" (intrinsic, angles in product order) = "xyz" (extrinsic, reversed)
    rz_ry_rx = _rz(a) @ _ry(b) @ _rx(c)
    assert np.allclose(to_matrix(from_euler("ZYX", (a, b, c))), rz_ry_rx, rtol=0, atol=1e-15)
    assert np.allclose(to_matrix(from_euler("xyz", (c, b, a))), rz_ry_rx, rtol=0, atol=1e-15)
    # the lecture's Rx Ry Rz: "XYZ" = "zyx" reversed
    rx_ry_rz = _rx(a) @ _ry(b) @ _rz(c)
    assert np.allclose(to_matrix(from_euler("XYZ", (a, b, c))), rx_ry_rz, rtol=0, atol=1e-15)
    assert np.allclose(to_matrix(from_euler("zyx", (c, b, a))), rx_ry_rz, rtol=0, atol=1e-15)
    # proper Euler: Rz Rx Rz
    assert np.allclose(to_matrix(from_euler("ZXZ", (a, b, c))), _rz(a) @ _rx(b) @ _rz(c), rtol=0, atol=1e-15)
    assert np.allclose(to_matrix(from_euler("zxz", (a, b, c))), _rz(c) @ _rx(b) @ _rz(a), rtol=0, atol=1e-15)


def test_pan_tilt_is_zyx_with_minus_tilt() -> None:
    pan, tilt = math.radians(30.0), math.radians(20.0)
    q = from_euler("ZYX", (pan, -tilt, 0.0))
    dx, dy, dz = qt.rotate(q, (1.0, 0.0, 0.0))
    assert math.atan2(dy, dx) == pytest.approx(pan, abs=3e-16)
    assert math.atan2(dz, math.hypot(dx, dy)) == pytest.approx(tilt, abs=3e-16)
    assert to_euler(q, "ZYX") == pytest.approx((pan, -tilt, 0.0), abs=3e-16)


# ---------------------------------------------------------------------------------------------------
# gimbal lock: scipy's choice (third angle zero), no warning


@pytest.mark.parametrize(
    ("seq", "angles", "expected"),
    [
        ("ZYX", (0.3, PI / 2, 0.5), (-0.2, PI / 2, 0.0)),
        ("ZYX", (0.3, -PI / 2, 0.5), (0.8, -PI / 2, 0.0)),
        ("XYZ", (0.3, PI / 2, 0.5), (0.8, PI / 2, 0.0)),
        ("xyz", (0.3, PI / 2, 0.5), (-0.2, PI / 2, 0.0)),
        ("ZXZ", (0.3, 0.0, 0.5), (0.8, 0.0, 0.0)),
        ("ZXZ", (0.3, PI, 0.5), (-0.2, PI, 0.0)),
        ("zxz", (0.3, PI, 0.5), (-0.2, PI, 0.0)),
        ("xyx", (0.3, 0.0, 0.5), (0.8, 0.0, 0.0)),
    ],
)
def test_gimbal_lock_sets_the_third_angle_to_zero(
    seq: str, angles: tuple[float, float, float], expected: tuple[float, float, float]
) -> None:
    q = from_euler(seq, angles)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = to_euler(q, seq)
        batch = to_euler(np.array([q, q]), seq)
    assert got == pytest.approx(expected, abs=2e-15)
    assert got[2] == 0.0
    assert np.all(batch[:, 2] == 0.0)
    assert _angle_diff(batch, [got, got]) <= 2e-15
    assert qt.angle_between(from_euler(seq, got), q) < 2e-15
    assert _angle_diff(got, _scipy_as_euler(np.array(q), seq)) < 2e-15


def test_lock_band_and_exact_round_trip_without_it() -> None:
    angles = (0.3, PI / 2 - 1e-9, 0.5)  # 1e-9 rad from lock: inside scipy's 1e-7 band
    q = from_euler("ZYX", angles)
    banded = to_euler(q, "ZYX")
    assert banded[2] == 0.0
    assert qt.angle_between(from_euler("ZYX", banded), q) < 2 * DEFAULT_LOCK_TOLERANCE
    exact = to_euler(q, "ZYX", lock_tolerance=0.0)
    assert exact[2] != 0.0
    assert qt.angle_between(from_euler("ZYX", exact), q) < 2e-15
    batch = to_euler(np.array([q]), "ZYX", lock_tolerance=0.0)
    assert qt.angle_between(from_euler("ZYX", batch[0]), np.array(q)) < 2e-15


# ---------------------------------------------------------------------------------------------------
# scipy as the oracle


@pytest.mark.parametrize("seq", SEQUENCES)
def test_from_euler_matches_scipy(seq: str) -> None:
    rng = np.random.default_rng([ord(c) for c in seq])
    angles = rng.uniform(-2 * PI, 2 * PI, size=(400, 3))
    expected = _scipy_from_euler(seq, angles)
    assert float(np.max(np.abs(from_euler(seq, angles) - expected))) < 1e-15  # same sign as scipy
    scalar = np.array([from_euler(seq, tuple(a)) for a in angles[:50]])
    assert float(np.max(np.abs(scalar - expected[:50]))) < 1e-15


@pytest.mark.parametrize("seq", SEQUENCES)
def test_to_euler_matches_scipy(seq: str) -> None:
    rng = np.random.default_rng([1, *map(ord, seq)])
    generic = rng.normal(size=(400, 4))
    # inputs at the lock, inside the 1e-7 band, and just outside it
    angles = rng.uniform(-PI, PI, size=(300, 3))
    angles[:, 1] = rng.choice(_lock_values(seq), 300)
    angles[100:200, 1] += rng.uniform(-5e-8, 5e-8, 100)
    offset = rng.choice([-1.0, 1.0], 100) * rng.uniform(1e-6, 1e-3, 100)
    angles[200:, 1] += offset
    locked = from_euler(seq, angles)
    for q in (generic, locked[:200]):
        got = to_euler(q, seq)
        assert _angle_diff(got, _scipy_as_euler(q, seq)) < 4e-15
        scalar = np.array([to_euler(tuple(row), seq) for row in q[:60]])
        assert _angle_diff(scalar, got[:60]) < 2e-15
    # just outside the band the first and third angles are ill-conditioned (~ eps / offset)
    near = locked[200:]
    tol = 4e-15 + 1e-15 / np.abs(offset)
    diff = to_euler(near, seq) - _scipy_as_euler(near, seq)
    assert np.all(np.abs((diff + PI) % (2 * PI) - PI).max(axis=1) < tol)
    # the lock rule: inside the band the third angle is zero, outside it is not
    got = to_euler(locked, seq)
    assert np.all(got[:200, 2] == 0.0)
    assert np.all(got[200:, 2] != 0.0)


@pytest.mark.parametrize("seq", ["ZYX", "xyz", "ZXZ", "yzy"])
def test_ranges_match_scipy_at_the_edges(seq: str) -> None:
    # angles of +-pi, half turns and the identity: the [-pi, pi] end points as scipy returns them
    edge = [0.0, PI, -PI, PI / 2, -PI / 2]
    grid = np.array([(a, b, c) for a in edge for b in edge for c in edge])
    q = from_euler(seq, grid)
    got = to_euler(q, seq)
    ref = _scipy_as_euler(q, seq)
    assert float(np.max(np.abs(got - ref))) < 4e-15  # exactly the same end points, not just mod 2 pi


# ---------------------------------------------------------------------------------------------------
# properties


@SETTINGS
@given(unit_quats, sequences)
def test_ranges(q: qt.Quat, seq: str) -> None:
    a, b, c = to_euler(q, seq)
    assert -PI <= a <= PI
    assert -PI <= c <= PI
    if _proper(seq):
        assert 0.0 <= b <= PI
    else:
        assert -PI / 2 <= b <= PI / 2


@SETTINGS
@given(quats, sequences)
def test_to_euler_round_trips_the_rotation(q: qt.Quat, seq: str) -> None:
    exact = to_euler(q, seq, lock_tolerance=0.0)
    assert qt.angle_between(from_euler(seq, exact), q) < 3e-15
    banded = to_euler(q, seq)
    assert qt.angle_between(from_euler(seq, banded), q) < 2 * DEFAULT_LOCK_TOLERANCE + 3e-15
    assert _angle_diff(to_euler(tuple(3.0 * c for c in q), seq), banded) < 3e-15  # scale-free


@SETTINGS
@given(sequences, angle, st.floats(0.01, PI - 0.01), angle)
def test_angles_round_trip_away_from_lock(seq: str, a: float, b: float, c: float) -> None:
    mid = b if _proper(seq) else b - PI / 2
    got = to_euler(from_euler(seq, (a, mid, c)), seq)
    assert _angle_diff(got, (a, mid, c)) < 1e-13


@SETTINGS
@given(st.lists(quats, min_size=1, max_size=6), sequences)
def test_scalar_and_batch_paths_agree(qs: list[qt.Quat], seq: str) -> None:
    def each(f: Callable[..., Any], rows: Sequence[Any]) -> np.ndarray:
        return np.array([f(r) for r in rows])

    assert _angle_diff(to_euler(np.array(qs), seq), each(lambda q: to_euler(q, seq), qs)) < 2e-15
    angles = each(lambda q: to_euler(q, seq), qs)
    assert (
        float(np.max(np.abs(from_euler(seq, angles) - each(lambda a: from_euler(seq, a), list(angles)))))
        < 1e-15
    )


def test_batch_shapes() -> None:
    angles = np.zeros((2, 5, 3))
    assert from_euler("ZYX", angles).shape == (2, 5, 4)
    assert to_euler(from_euler("ZYX", angles), "zxz").shape == (2, 5, 3)
    assert to_euler(np.array([1.0, 0.0, 0.0, 0.0]), "XYZ").shape == (3,)


# ---------------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    ("seq", "message"),
    [
        ("XY", r"Euler sequence must be 3 axis letters, got 'XY'"),
        ("XYZX", r"Euler sequence must be 3 axis letters, got 'XYZX'"),
        ("XYz", r"Euler sequence 'XYz': use axes from 'xyz' \(extrinsic\) or 'XYZ' \(intrinsic\), not mixed"),
        ("abc", r"Euler sequence 'abc': use axes from 'xyz'"),
        ("XXY", r"Euler sequence 'XXY': consecutive axes must differ"),
        ("zyy", r"Euler sequence 'zyy': consecutive axes must differ"),
    ],
)
def test_bad_sequences(seq: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        from_euler(seq, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=message):
        to_euler(qt.IDENTITY, seq)


def test_bad_angles_and_quaternions() -> None:
    with pytest.raises(ValueError, match="expected 3 Euler angles, got 2"):
        from_euler("ZYX", (0.0, 1.0))
    with pytest.raises(ValueError, match=r"expected Euler angles of shape \(\.\.\., 3\), got \(4, 2\)"):
        from_euler("ZYX", np.zeros((4, 2)))
    with pytest.raises(ValueError, match="the zero quaternion is no rotation"):
        to_euler((0.0, 0.0, 0.0, 0.0), "ZYX")
    with pytest.raises(ValueError, match=r"the zero quaternion is no rotation \(batch\)"):
        to_euler(np.array([qt.IDENTITY, (0.0, 0.0, 0.0, 0.0)]), "ZYX")
    with pytest.raises(ValueError, match=r"expected quaternions of shape \(\.\.\., 4\), got \(3,\)"):
        to_euler(np.zeros(3), "ZYX")
