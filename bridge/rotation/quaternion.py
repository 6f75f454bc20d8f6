"""Quaternion algebra: scalar-first ``(w, x, y, z)``, Hamilton product.

Every function takes either one quaternion (a tuple or list of four floats: the *scalar path*, plain
``math`` on Python floats, ~50x cheaper per call than numpy on a ``(4,)`` array) or a numpy batch of
shape ``(..., 4)`` (the *batch path*, broadcasting like numpy). A scalar input gives a tuple back, a batch
input an ``ndarray``. Vectors follow the same rule with 3 components.

Unit quaternions map camera frame -> world frame (see ``docs/conventions.md``). Functions that need a
rotation (``rotate``, ``power`` of a rotation, ``angle_between``) accept inputs that are off unit norm
and treat ``q`` as the rotation ``q / |q|``; they never assume ``|q| = 1``.

Angles are recovered with ``atan2(|v|, w)``, never ``acos(w)``, so they keep full precision near 0 and
near pi. Pure: no I/O, no clock, no logging.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeAlias, overload

import numpy as np

from bridge.rotation._vec import Array as Array
from bridge.rotation._vec import Quat as Quat
from bridge.rotation._vec import Vec3 as Vec3
from bridge.rotation._vec import as_quats, as_vecs, cross, inner, mul, norm3, norm4, unit4

QuatIn: TypeAlias = Sequence[float]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)

_sqrt = math.sqrt
_atan2 = math.atan2
_sin = math.sin
_cos = math.cos
_batch = as_quats
_vec_batch = as_vecs
_multiply_batch = mul


@overload
def multiply(a: QuatIn, b: QuatIn) -> Quat: ...
@overload
def multiply(a: Array, b: Array | QuatIn) -> Array: ...
@overload
def multiply(a: QuatIn, b: Array) -> Array: ...
def multiply(a: Array | QuatIn, b: Array | QuatIn) -> Quat | Array:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``, when both act on vectors)."""
    if not isinstance(a, np.ndarray) and not isinstance(b, np.ndarray):
        aw, ax, ay, az = a
        bw, bx, by, bz = b
        return (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        )
    return _multiply_batch(_batch(a), _batch(b))


@overload
def conjugate(q: QuatIn) -> Quat: ...
@overload
def conjugate(q: Array) -> Array: ...
def conjugate(q: Array | QuatIn) -> Quat | Array:
    """``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion."""
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        return (w, -x, -y, -z)
    result: Array = _batch(q) * np.array([1.0, -1.0, -1.0, -1.0])
    return result


@overload
def norm(q: QuatIn) -> float: ...
@overload
def norm(q: Array) -> Array: ...
def norm(q: Array | QuatIn) -> float | Array:
    """Euclidean norm ``|q|`` (overflow-safe for the scalar path via ``math.hypot``)."""
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        return math.hypot(w, x, y, z)
    return norm4(_batch(q))


@overload
def dot(a: QuatIn, b: QuatIn) -> float: ...
@overload
def dot(a: Array, b: Array | QuatIn) -> Array: ...
@overload
def dot(a: QuatIn, b: Array) -> Array: ...
def dot(a: Array | QuatIn, b: Array | QuatIn) -> float | Array:
    """4-D dot product; for unit quaternions the cosine of half the relative rotation angle."""
    if not isinstance(a, np.ndarray) and not isinstance(b, np.ndarray):
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    return inner(*np.broadcast_arrays(_batch(a), _batch(b)))


@overload
def normalize(q: QuatIn) -> Quat: ...
@overload
def normalize(q: Array) -> Array: ...
def normalize(q: Array | QuatIn) -> Quat | Array:
    """``q / |q|``. A zero (or non-finite) quaternion raises ``ValueError``: it is no rotation."""
    if not isinstance(q, np.ndarray):
        return unit4(q)
    Q = _batch(q)
    N = norm4(Q)
    if not np.all((N > 0.0) & np.isfinite(N)):
        raise ValueError("cannot normalize a zero or non-finite quaternion in the batch")
    result: Array = Q / N[..., None]
    return result


@overload
def inverse(q: QuatIn) -> Quat: ...
@overload
def inverse(q: Array) -> Array: ...
def inverse(q: Array | QuatIn) -> Quat | Array:
    """``conj(q) / |q|^2`` (equals the conjugate for unit quaternions). Zero raises ``ValueError``."""
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        n2 = w * w + x * x + y * y + z * z
        if not (n2 > 0.0):
            raise ValueError(f"cannot invert quaternion {tuple(q)!r}")
        return (w / n2, -x / n2, -y / n2, -z / n2)
    Q = _batch(q)
    N2 = inner(Q, Q)
    if not np.all(N2 > 0.0):
        raise ValueError("cannot invert a zero quaternion in the batch")
    result: Array = conjugate(Q) / N2[..., None]
    return result


@overload
def canonical(q: QuatIn) -> Quat: ...
@overload
def canonical(q: Array) -> Array: ...
def canonical(q: Array | QuatIn) -> Quat | Array:
    """The sign-canonical form: ``w > 0``, or for ``w == 0`` the first non-zero of x, y, z positive.

    ``q`` and ``-q`` are the same rotation; this picks one of them (Gortler's ``cn``, made total).
    """
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        if w > 0.0:
            return (w, x, y, z)
        if w < 0.0:
            return (-w, -x, -y, -z)
        first = x if x != 0.0 else (y if y != 0.0 else z)
        if first < 0.0:
            return (-w, -x, -y, -z)
        return (w, x, y, z)
    return _canonical_batch(_batch(q))


def _canonical_batch(Q: Array) -> Array:
    W, X, Y, Z = Q[..., 0], Q[..., 1], Q[..., 2], Q[..., 3]
    first = np.where(X != 0.0, X, np.where(Y != 0.0, Y, Z))
    flip = (W < 0.0) | ((W == 0.0) & (first < 0.0))
    result: Array = np.where(flip[..., None], -Q, Q)
    return result


@overload
def exp(q: QuatIn) -> Quat: ...
@overload
def exp(q: Array) -> Array: ...
def exp(q: Array | QuatIn) -> Quat | Array:
    """Quaternion exponential: ``exp((w, v)) = e^w (cos|v|, sin|v| v/|v|)``.

    For a pure quaternion ``(0, theta/2 * axis)`` this is the unit quaternion of the rotation by
    ``theta`` about ``axis``. ``sin|v|/|v|`` is evaluated without cancellation near 0.
    """
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        r = math.hypot(x, y, z)
        ew = math.exp(w)
        s = ew * (_sin(r) / r) if r > 1e-300 else ew
        return (ew * _cos(r), s * x, s * y, s * z)
    return _exp_batch(_batch(q))


def _exp_batch(Q: Array) -> Array:
    V = Q[..., 1:]
    R = norm3(V)
    EW = np.exp(Q[..., 0])
    safe = np.where(R > 1e-300, R, 1.0)
    S = EW * np.where(R > 1e-300, np.sin(safe) / safe, 1.0)
    return np.concatenate(((EW * np.cos(R))[..., None], S[..., None] * V), axis=-1)


@overload
def log(q: QuatIn) -> Quat: ...
@overload
def log(q: Array) -> Array: ...
def log(q: Array | QuatIn) -> Quat | Array:
    """Quaternion logarithm (principal value): ``(ln|q|, atan2(|v|, w) v/|v|)``.

    For a unit quaternion of a rotation by ``theta`` (``0 <= theta <= 2 pi`` in the 4-D sense) the
    vector part is ``theta/2 * axis``. For a negative real quaternion (``v = 0``, ``w < 0``) the axis is
    undefined; +x is chosen. Zero raises ``ValueError``.
    """
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        r = math.hypot(x, y, z)
        n = math.hypot(w, r)
        if not (n > 0.0):
            raise ValueError("log of the zero quaternion is undefined")
        half = _atan2(r, w)
        if r > 0.0:
            # half * (x / r), not (half / r) * x: r may be subnormal.
            return (math.log(n), half * (x / r), half * (y / r), half * (z / r))
        return (math.log(n), half, 0.0, 0.0)
    return _log_batch(_batch(q))


def _log_batch(Q: Array) -> Array:
    V = Q[..., 1:]
    R = norm3(V)
    N = np.hypot(Q[..., 0], R)
    if not np.all(N > 0.0):
        raise ValueError("log of the zero quaternion is undefined")
    half = np.arctan2(R, Q[..., 0])
    has_axis = R > 0.0
    vec = np.where(has_axis[..., None], half[..., None] * (V / np.where(has_axis, R, 1.0)[..., None]), 0.0)
    vec[..., 0] = np.where(has_axis, vec[..., 0], half)
    return np.concatenate((np.log(N)[..., None], vec), axis=-1)


@overload
def power(q: QuatIn, a: float) -> Quat: ...
@overload
def power(q: Array, a: float | Array) -> Array: ...
def power(q: Array | QuatIn, a: float | Array) -> Quat | Array:
    """``q ** a``: for ``q = |q| (cos t, sin t k)`` gives ``|q|^a (cos(a t), sin(a t) k)``.

    ``t = atan2(|v|, w)`` in ``[0, pi]`` (Gortler ch. 7). No sign canonicalisation happens here: apply
    :func:`canonical` first for the short way. For a negative real ``q`` the axis is +x (any axis is a
    valid root). ``q ** 0`` is the identity (times ``|q|^0 = 1``), ``q ** 1`` is ``q`` up to rounding.
    """
    if not isinstance(q, np.ndarray) and not isinstance(a, np.ndarray):
        w, x, y, z = q
        r = math.hypot(x, y, z)
        n = math.hypot(w, r)
        if not (n > 0.0):
            raise ValueError("power of the zero quaternion is undefined")
        t = _atan2(r, w)
        scale = n**a
        at = a * t
        if r > 0.0:
            s = scale * _sin(at)
            return (scale * _cos(at), s * (x / r), s * (y / r), s * (z / r))
        return (scale * _cos(at), scale * _sin(at), 0.0, 0.0)
    return _power_batch(_batch(q), np.asarray(a, dtype=np.float64))


def _power_batch(Q: Array, A: Array) -> Array:
    V = Q[..., 1:]
    R = norm3(V)
    N = np.hypot(Q[..., 0], R)
    if not np.all(N > 0.0):
        raise ValueError("power of the zero quaternion is undefined")
    T = np.arctan2(R, Q[..., 0])
    scale = N**A
    AT = A * T
    has_axis = R > 0.0
    S = scale * np.sin(AT)
    vec = np.where(has_axis[..., None], S[..., None] * (V / np.where(has_axis, R, 1.0)[..., None]), 0.0)
    vec[..., 0] = np.where(has_axis, vec[..., 0], scale * np.sin(AT))
    return np.concatenate(((scale * np.cos(AT))[..., None], vec), axis=-1)


@overload
def rotate(q: QuatIn, v: Sequence[float]) -> Vec3: ...
@overload
def rotate(q: Array | QuatIn, v: Array) -> Array: ...
@overload
def rotate(q: Array, v: Sequence[float] | Array) -> Array: ...
def rotate(q: Array | QuatIn, v: Array | Sequence[float]) -> Vec3 | Array:
    """Rotate vector(s) ``v`` by the rotation of ``q``: ``q (0, v) q^-1``.

    Uses ``v' = v + (2/|q|^2) (w (u x v) + u x (u x v))`` with ``q = (w, u)``: exact for non-unit ``q``
    (the rotation of ``q/|q|``), no trigonometry, no temporaries on the scalar path.
    """
    if not isinstance(q, np.ndarray) and not isinstance(v, np.ndarray):
        w, x, y, z = q
        px, py, pz = v
        n2 = w * w + x * x + y * y + z * z
        if not (1e-200 < n2 < 1e200):
            # |q|^2 under- or overflows: rescale q first (the rotation does not depend on |q|).
            n = math.hypot(w, x, y, z)
            if not (n > 0.0) or n == math.inf:
                raise ValueError("cannot rotate by the zero quaternion")
            w, x, y, z = w / n, x / n, y / n, z / n
            n2 = 1.0
        k = 2.0 / n2
        # c = u x p
        cx = y * pz - z * py
        cy = z * px - x * pz
        cz = x * py - y * px
        # d = u x c
        dx = y * cz - z * cy
        dy = z * cx - x * cz
        dz = x * cy - y * cx
        return (px + k * (w * cx + dx), py + k * (w * cy + dy), pz + k * (w * cz + dz))
    return _rotate_batch(_batch(q), _vec_batch(v))


def _rotate_batch(Q: Array, P: Array) -> Array:
    N2 = inner(Q, Q)[..., None]
    if not np.all((N2 > 1e-200) & (N2 < 1e200)):
        # as on the scalar path: |q|^2 under- or overflows, so rescale those q first
        N = norm4(Q)
        if not np.all((N > 0.0) & np.isfinite(N)):
            raise ValueError("cannot rotate by the zero quaternion")
        Q = np.where(((N2 > 1e-200) & (N2 < 1e200)), Q, Q / N[..., None])
        N2 = inner(Q, Q)[..., None]
    W = Q[..., 0:1]
    U = Q[..., 1:]
    C = cross(U, P)
    D = cross(U, C)
    result: Array = P + (2.0 / N2) * (W * C + D)
    return result


@overload
def angle_between(a: QuatIn, b: QuatIn) -> float: ...
@overload
def angle_between(a: Array, b: Array | QuatIn) -> Array: ...
@overload
def angle_between(a: QuatIn, b: Array) -> Array: ...
def angle_between(a: Array | QuatIn, b: Array | QuatIn) -> float | Array:
    """The rotation angle in ``[0, pi]`` (rad) that takes orientation ``a`` to orientation ``b``.

    Sign-blind (``q`` and ``-q`` are 0 apart) and accurate at both ends: with unit ``a``, ``b`` it is
    ``4 atan2(min(|b-a|, |b+a|), max(|b-a|, |b+a|))``; the chord ``|b-a|`` of nearly equal inputs is
    computed without cancellation.
    """
    if not isinstance(a, np.ndarray) and not isinstance(b, np.ndarray):
        aw, ax, ay, az = normalize(a)
        bw, bx, by, bz = normalize(b)
        dm = math.hypot(bw - aw, bx - ax, by - ay, bz - az)
        dp = math.hypot(bw + aw, bx + ax, by + ay, bz + az)
        return 4.0 * _atan2(dm, dp) if dm <= dp else 4.0 * _atan2(dp, dm)
    return _angle_between_batch(normalize(_batch(a)), normalize(_batch(b)))


def _angle_between_batch(A: Array, B: Array) -> Array:
    DM = np.linalg.norm(B - A, axis=-1)
    DP = np.linalg.norm(B + A, axis=-1)
    result: Array = 4.0 * np.arctan2(np.minimum(DM, DP), np.maximum(DM, DP))
    return result
