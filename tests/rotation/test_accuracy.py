"""Accuracy of slerp, power and rotate_towards against a 50-digit mpmath reference.

The reference slerp is Gortler's form itself in high precision: normalize, ``r = cn(q1 q0^-1)``,
``r**t q0`` with ``r**t = (cos(t theta), sin(t theta) k)`` (``theta = atan2(|r_v|, r_w)``); a second
reference, the sine-weight form ``Omega = 2 atan2(|b - a|, |b + a|)``, must agree with it to 1e-40. The
metric is the rotation angle between our (double) result and the unrounded reference, computed in mpmath
(so it depends on nothing under test). Cases: relative rotation
angles from 1e-12 rad to pi, sign-flipped partners, antipodal pairs (``q1 = -q0``: stay put) and inputs
whose norm is off by 1e-6.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import mpmath as mp
import numpy as np
import pytest

from bridge.rotation.interpolation import rotate_towards, slerp
from bridge.rotation.quaternion import (
    Quat,
    angle_between,
    canonical,
    inverse,
    multiply,
    normalize,
    power,
)

mp.mp.dps = 50
TOL = 1e-14
MPQ = list[mp.mpf]

# --------------------------------------------------------------------------------------------------
# the high-precision reference


def _mp(q: Sequence[float]) -> MPQ:
    return [mp.mpf(float(x)) for x in q]


def _mp_norm(q: MPQ) -> mp.mpf:
    return mp.sqrt(sum(x * x for x in q))


def _mp_unit(q: MPQ) -> MPQ:
    n = _mp_norm(q)
    return [x / n for x in q]


def _mp_mul(a: MPQ, b: MPQ) -> MPQ:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]


def _mp_conj(q: MPQ) -> MPQ:
    return [q[0], -q[1], -q[2], -q[3]]


def _mp_cn_flips(q: MPQ) -> bool:
    if q[0] != 0:
        return bool(q[0] < 0)
    first = next((x for x in q[1:] if x != 0), mp.mpf(0))
    return bool(first < 0)


def _mp_short_pair(q0: Sequence[float], q1: Sequence[float]) -> tuple[MPQ, MPQ]:
    a = _mp_unit(_mp(q0))
    b = _mp_unit(_mp(q1))
    if _mp_cn_flips(_mp_mul(b, _mp_conj(a))):
        b = [-x for x in b]
    return a, b


def _mp_pow_unit(r: MPQ, t: mp.mpf) -> MPQ:
    rv = mp.sqrt(r[1] ** 2 + r[2] ** 2 + r[3] ** 2)
    theta = mp.atan2(rv, r[0])
    if rv == 0:  # r = +1 (r = -1 cannot occur after cn)
        return [mp.mpf(1), mp.mpf(0), mp.mpf(0), mp.mpf(0)]
    s = mp.sin(t * theta) / rv
    return [mp.cos(t * theta), s * r[1], s * r[2], s * r[3]]


def mp_slerp(q0: Sequence[float], q1: Sequence[float], t: float) -> MPQ:
    """Gortler: ``(cn(q1 q0^-1))**t q0`` on the normalized inputs."""
    a, b = _mp_short_pair(q0, q1)
    return _mp_mul(_mp_pow_unit(_mp_mul(b, _mp_conj(a)), mp.mpf(t)), a)


def mp_slerp_sines(q0: Sequence[float], q1: Sequence[float], t: float) -> MPQ:
    """The same curve in the sine-weight form (cross-check of the reference)."""
    a, b = _mp_short_pair(q0, q1)
    dm = _mp_norm([y - x for x, y in zip(a, b, strict=True)])
    dp = _mp_norm([y + x for x, y in zip(a, b, strict=True)])
    omega = 2 * mp.atan2(dm, dp)
    if omega == 0:
        return a
    tt = mp.mpf(t)
    s = mp.sin(omega)
    w0 = mp.sin((1 - tt) * omega) / s
    w1 = mp.sin(tt * omega) / s
    return [w0 * x + w1 * y for x, y in zip(a, b, strict=True)]


def mp_power(q: Sequence[float], t: float) -> MPQ:
    w, x, y, z = _mp(q)
    r = mp.sqrt(x * x + y * y + z * z)
    n = mp.sqrt(w * w + r * r)
    theta = mp.atan2(r, w)
    tt = mp.mpf(t)
    scale = n**tt
    if r == 0:
        return [scale * mp.cos(tt * theta), scale * mp.sin(tt * theta), mp.mpf(0), mp.mpf(0)]
    s = scale * mp.sin(tt * theta) / r
    return [scale * mp.cos(tt * theta), s * x, s * y, s * z]


def mp_rotate_towards(current: Sequence[float], target: Sequence[float], max_angle: float) -> MPQ:
    a, b = _mp_short_pair(current, target)
    r = _mp_mul(b, _mp_conj(a))
    rv = mp.sqrt(r[1] ** 2 + r[2] ** 2 + r[3] ** 2)
    theta = 2 * mp.atan2(rv, r[0])
    m = mp.mpf(max_angle)
    if theta <= m:
        return b
    step = [mp.cos(m / 2)] + [mp.sin(m / 2) * v / rv for v in r[1:]]
    return _mp_mul(step, a)


def mp_angle(q0: Sequence[float], q1: Sequence[float]) -> float:
    """The rotation angle between two float quaternions, in high precision (then rounded)."""
    a, b = _mp_short_pair(q0, q1)
    dm = _mp_norm([y - x for x, y in zip(a, b, strict=True)])
    dp = _mp_norm([y + x for x, y in zip(a, b, strict=True)])
    return float(4 * mp.atan2(dm, dp))


def _f(q: MPQ) -> Quat:
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def err(ours: Sequence[float], ref: MPQ) -> float:
    """Rotation angle (rad) between our double result and the unrounded reference, in mpmath."""
    a = _mp_unit(_mp(ours))
    b = _mp_unit(ref)
    dm = _mp_norm([y - x for x, y in zip(a, b, strict=True)])
    dp = _mp_norm([y + x for x, y in zip(a, b, strict=True)])
    return float(4 * mp.atan2(min(dm, dp), max(dm, dp)))


# --------------------------------------------------------------------------------------------------
# the cases

ANGLES = [
    1e-12,
    1e-10,
    3e-9,
    1e-7,
    1e-5,
    1e-3,
    0.0316,
    0.3,
    1.0,
    2.0,
    3.0,
    math.pi - 1e-4,
    math.pi - 1e-7,
    math.pi - 1e-9,
]
TS = [0.0, 1e-9, 0.1, 0.25, 0.5, 0.9, 1.0 - 1e-9, 1.0, -0.5, 1.5]


def _axis_angle(axis: Sequence[float], angle: float) -> Quat:
    n = math.hypot(*axis)
    s = math.sin(0.5 * angle) / n
    return (math.cos(0.5 * angle), s * axis[0], s * axis[1], s * axis[2])


def _scaled(q: Quat, rel: Sequence[float]) -> Quat:
    """``q_i (1 + rel_i)`` per component (norm and direction off by about ``rel``)."""
    w, x, y, z = (c * (1.0 + float(d)) for c, d in zip(q, rel, strict=True))
    return (w, x, y, z)


def _pairs() -> Iterator[tuple[str, Quat, Quat]]:
    rng = np.random.default_rng(20240613)
    for angle in ANGLES:
        for k in range(3):
            q0 = normalize(tuple(float(x) for x in rng.normal(size=4)))
            axis = tuple(float(x) for x in rng.normal(size=3))
            q1 = multiply(_axis_angle(axis, angle), q0)
            tag = f"{angle:.3g}#{k}"
            yield f"plain {tag}", q0, q1
            yield f"flipped {tag}", q0, (-q1[0], -q1[1], -q1[2], -q1[3])
            e = 1e-6 * rng.choice([-1.0, 1.0], size=(2, 4)) * (1.0 + rng.random((2, 4)))
            q0n = _scaled(q0, e[0])
            q1n = _scaled(q1, e[1])
            yield f"off-norm {tag}", q0n, q1n
            yield f"off-norm flipped {tag}", q0n, _scaled(q1n, [-2.0] * 4)
    for k in range(3):
        q0 = normalize(tuple(float(x) for x in rng.normal(size=4)))
        yield f"antipodal #{k}", q0, (-q0[0], -q0[1], -q0[2], -q0[3])
        yield f"equal #{k}", q0, q0
        yield f"antipodal off-norm #{k}", q0, _scaled(q0, [-2.000001] * 4)
    # exactly pi apart (dot == 0 exactly): the cn tie rule decides the direction
    yield "pi exact +", (0.5, 0.5, 0.5, 0.5), (0.5, -0.5, 0.5, -0.5)
    yield "pi exact -", (0.5, 0.5, 0.5, 0.5), (-0.5, 0.5, -0.5, 0.5)
    yield "pi exact axis", (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, -1.0, 0.0)


PAIRS = list(_pairs())
IDS = [p[0] for p in PAIRS]


def _worst(errors: list[float]) -> float:
    assert errors
    assert all(math.isfinite(e) for e in errors)
    return max(errors)


# --------------------------------------------------------------------------------------------------
# slerp


def test_the_two_references_agree() -> None:
    for _name, q0, q1 in PAIRS:
        for t in TS:
            a = mp_slerp(q0, q1, t)
            b = mp_slerp_sines(q0, q1, t)
            assert max(abs(x - y) for x, y in zip(a, b, strict=True)) < mp.mpf(10) ** -40


def test_the_metric_can_see_an_error_of_1e_14() -> None:
    q = normalize((0.3, -0.2, 0.9, 0.1))
    bad = multiply(_axis_angle((0.0, 0.0, 1.0), 2e-14), q)
    assert 1.9e-14 < err(bad, _mp(q)) < 2.1e-14
    assert err((-q[0], -q[1], -q[2], -q[3]), _mp(q)) == 0.0


@pytest.mark.parametrize(("name", "q0", "q1"), PAIRS, ids=IDS)
def test_slerp_scalar_matches_reference(name: str, q0: Quat, q1: Quat) -> None:
    errs = [err(slerp(q0, q1, t), mp_slerp(q0, q1, t)) for t in TS]
    assert _worst(errs) <= TOL, (name, errs)


@pytest.mark.parametrize(("name", "q0", "q1"), PAIRS, ids=IDS)
def test_slerp_batch_one_pair_matches_reference(name: str, q0: Quat, q1: Quat) -> None:
    out = slerp(np.array(q0), np.array(q1), np.array(TS))
    errs = [err(out[i].tolist(), mp_slerp(q0, q1, t)) for i, t in enumerate(TS)]
    assert _worst(errs) <= TOL, (name, errs)


def test_slerp_batch_many_pairs_matches_reference() -> None:
    Q0 = np.array([p[1] for p in PAIRS for _ in TS])
    Q1 = np.array([p[2] for p in PAIRS for _ in TS])
    T = np.array([t for _ in PAIRS for t in TS])
    out = slerp(Q0, Q1, T)
    errs = [err(out[i].tolist(), mp_slerp(Q0[i], Q1[i], T[i])) for i in range(len(T))]
    assert _worst(errs) <= TOL


@pytest.mark.parametrize(("name", "q0", "q1"), PAIRS, ids=IDS)
def test_slerp_exact_at_both_ends(name: str, q0: Quat, q1: Quat) -> None:
    a = normalize(q0)
    b = _f(mp_slerp(q0, q1, 1.0))  # the short-way signed q1, to see which sign is expected
    b_unit = normalize(q1)
    sign = 1.0 if sum(x * y for x, y in zip(b, b_unit, strict=True)) > 0 else -1.0
    assert slerp(q0, q1, 0.0) == a
    assert slerp(q0, q1, 1.0) == tuple(sign * x for x in b_unit) or name.startswith(("antipodal", "equal"))
    out = slerp(np.array(q0), np.array(q1), np.array([0.0, 1.0]))
    assert np.array_equal(out[0], normalize(np.array(q0)))
    many = slerp(np.array([q0, q0]), np.array([q1, q1]), np.array([0.0, 1.0]))
    assert np.array_equal(many[0], normalize(np.array([q0]))[0])
    if not name.startswith(("antipodal", "equal")):
        assert np.array_equal(out[1], sign * normalize(np.array(q1)))
        assert np.array_equal(many[1], sign * normalize(np.array([q1]))[0])


@pytest.mark.parametrize(("name", "q0", "q1"), PAIRS, ids=IDS)
def test_antipodal_and_equal_stay_put(name: str, q0: Quat, q1: Quat) -> None:
    if not name.startswith(("antipodal", "equal")):
        return
    for t in TS:
        assert angle_between(slerp(q0, q1, t), q0) <= 1e-15


# --------------------------------------------------------------------------------------------------
# power (Gortler's form built from quaternion.power)


@pytest.mark.parametrize(("name", "q0", "q1"), PAIRS, ids=IDS)
def test_power_of_cn_relative_rotation_matches_reference(name: str, q0: Quat, q1: Quat) -> None:
    r = canonical(multiply(q1, inverse(q0)))
    errs = [err(power(r, t), mp_power(r, t)) for t in TS]
    assert _worst(errs) <= TOL, (name, errs)
    R = power(np.array([r] * len(TS)), np.array(TS))
    errs = [err(R[i].tolist(), mp_power(r, t)) for i, t in enumerate(TS)]
    assert _worst(errs) <= TOL, (name, errs)


@pytest.mark.parametrize(("name", "q0", "q1"), PAIRS, ids=IDS)
def test_gortler_form_with_power_matches_reference_slerp(name: str, q0: Quat, q1: Quat) -> None:
    r = canonical(multiply(q1, inverse(q0)))
    errs = [err(multiply(power(r, t), q0), mp_slerp(q0, q1, t)) for t in TS]
    assert _worst(errs) <= TOL, (name, errs)


# --------------------------------------------------------------------------------------------------
# rotate_towards


def _max_angles(q0: Quat, q1: Quat) -> list[float]:
    theta = mp_angle(q0, q1)
    return sorted({0.0, theta / 3.0, theta * (1.0 - 1e-9), theta, theta * (1.0 + 1e-9), 0.5, math.pi})


@pytest.mark.parametrize(("name", "q0", "q1"), PAIRS, ids=IDS)
def test_rotate_towards_matches_reference(name: str, q0: Quat, q1: Quat) -> None:
    ms = _max_angles(q0, q1)
    errs = [err(rotate_towards(q0, q1, m), mp_rotate_towards(q0, q1, m)) for m in ms]
    assert _worst(errs) <= TOL, (name, errs)
    out = rotate_towards(np.array([q0] * len(ms)), np.array(q1), np.array(ms))
    errs = [err(out[i].tolist(), mp_rotate_towards(q0, q1, m)) for i, m in enumerate(ms)]
    assert _worst(errs) <= TOL, (name, errs)


@pytest.mark.parametrize(("name", "q0", "q1"), PAIRS, ids=IDS)
def test_rotate_towards_step_is_exactly_min_of_angle_and_limit(name: str, q0: Quat, q1: Quat) -> None:
    theta = mp_angle(q0, q1)
    for m in _max_angles(q0, q1):
        step = mp_angle(q0, rotate_towards(q0, q1, m))
        assert abs(step - min(theta, m)) <= 1e-15 * max(1.0, theta), (name, m, step, theta)
