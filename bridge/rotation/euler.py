"""Euler angles in all 12 axis sequences, intrinsic and extrinsic, with scipy's conventions.

A sequence is a string of three axis letters, consecutive letters different:

* upper case (``"ZYX"``, ``"XYZ"``, ``"ZXZ"``, ...): **intrinsic**, each rotation about an axis of the
  frame already rotated by the previous ones. ``from_euler("ZYX", (a, b, c)) = Rz(a) * Ry(b) * Rx(c)``.
* lower case (``"xyz"``, ``"zxz"``, ...): **extrinsic**, each rotation about a fixed world axis.
  ``from_euler("xyz", (a, b, c)) = Rz(c) * Ry(b) * Rx(a)``; so ``"xyz"`` with angles ``(a, b, c)`` is the
  same rotation as ``"ZYX"`` with ``(c, b, a)``.

(Products of quaternions or of matrices acting on column vectors: the rightmost is applied first.) The
lecture's matrix products are two of these: ``Rz(a) Ry(b) Rx(c)`` is ``"ZYX"`` with ``(a, b, c)``
(= ``"xyz"`` with ``(c, b, a)``: yaw-pitch-roll), ``Rx(a) Ry(b) Rz(c)`` is ``"XYZ"`` with ``(a, b, c)``
(= ``"zyx"`` with ``(c, b, a)``). The gimbal's ``q(pan, tilt) = Rz(pan) Ry(-tilt)`` is
``from_euler("ZYX", (pan, -tilt, 0))``.

Same results as ``scipy.spatial.transform.Rotation.from_euler(seq, angles)`` (with scalar-first
quaternions, the same sign) and ``Rotation.as_euler(seq)``, which uses the same algorithm
(Bernardes & Viollet 2022, "Quaternion to Euler angles conversion: a direct, general and computationally
efficient method", PLoS ONE 17(11): e0276302). Ranges of :func:`to_euler`:

* first and third angle in ``[-pi, pi]``;
* second angle in ``[0, pi]`` for proper Euler sequences (first axis = third axis, e.g. ``"ZXZ"``) and in
  ``[-pi/2, pi/2]`` for Tait-Bryan sequences (three different axes, e.g. ``"ZYX"``).

Gimbal lock (second angle within ``lock_tolerance`` (default 1e-7 rad, scipy's value) of 0 or pi for proper
Euler, of +-pi/2 for Tait-Bryan): the first and third angles are not separately defined; as scipy does, the
**third angle is set to zero** and the first carries the whole rotation about the common axis. Unlike scipy
there is no warning: lock is a normal state (a pan-tilt head looking at the zenith). Inside the lock band
the returned angles reproduce the rotation only to about ``lock_tolerance`` rad (the price of scipy's
choice); pass ``lock_tolerance=0.0`` for an exact round trip everywhere (angles then split arbitrarily at
an exact lock).

Scalar path: three floats in, a tuple out (plain ``math``); batch path: ``(..., 3)`` arrays of angles,
``(..., 4)`` quaternions. Pure: no I/O, no clock, no logging.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import overload

import numpy as np

from bridge.rotation._vec import as_quats, mul, mul4
from bridge.rotation.quaternion import Array, Quat, QuatIn, Vec3

__all__ = [
    "DEFAULT_LOCK_TOLERANCE",
    "SEQUENCES",
    "from_euler",
    "to_euler",
]

#: Half-width (rad) of the gimbal-lock band of :func:`to_euler`; scipy's ``as_euler`` uses the same 1e-7.
DEFAULT_LOCK_TOLERANCE = 1e-7

#: All 24 accepted sequences: 12 intrinsic (upper case), then the same 12 extrinsic (lower case).
SEQUENCES: tuple[str, ...] = tuple(
    s.upper() if intrinsic else s
    for intrinsic in (True, False)
    for s in ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz")
)

_PI = math.pi
_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi
_atan2 = math.atan2
_hypot = math.hypot
_sin = math.sin
_cos = math.cos


class _Seq:
    """A parsed sequence: the elementary axes and the constants of the Bernardes-Viollet algorithm."""

    __slots__ = ("axes", "extrinsic", "i", "j", "k", "proper", "sign")

    def __init__(self, seq: str) -> None:
        if not isinstance(seq, str) or len(seq) != 3:
            raise ValueError(f"Euler sequence must be 3 axis letters, got {seq!r}")
        if all(c in "XYZ" for c in seq):
            extrinsic = False
        elif all(c in "xyz" for c in seq):
            extrinsic = True
        else:
            raise ValueError(
                f"Euler sequence {seq!r}: use axes from 'xyz' (extrinsic) or 'XYZ' (intrinsic), not mixed"
            )
        if seq[0] == seq[1] or seq[1] == seq[2]:
            raise ValueError(f"Euler sequence {seq!r}: consecutive axes must differ")
        axes = tuple("xyz".index(c) for c in seq.lower())
        self.axes: tuple[int, int, int] = (axes[0], axes[1], axes[2])
        self.extrinsic = extrinsic
        # The algorithm is written for extrinsic sequences; an intrinsic sequence is the extrinsic one
        # with the axes (and the angles) reversed.
        i, j, k = self.axes if extrinsic else self.axes[::-1]
        self.proper = i == k
        if self.proper:
            k = 3 - i - j
        self.sign = (i - j) * (j - k) * (k - i) // 2  # +1 for an even permutation of (x, y, z), -1 odd
        self.i, self.j, self.k = i, j, k


_PARSED: dict[str, _Seq] = {}


def _parse(seq: str) -> _Seq:
    p = _PARSED.get(seq)
    if p is None:
        p = _PARSED[seq] = _Seq(seq)
    return p


def _elementary(axis: int, angle: float) -> Quat:
    h = 0.5 * angle
    s = _sin(h)
    c = _cos(h)
    if axis == 0:
        return (c, s, 0.0, 0.0)
    if axis == 1:
        return (c, 0.0, s, 0.0)
    return (c, 0.0, 0.0, s)


@overload
def from_euler(seq: str, angles: Sequence[float]) -> Quat: ...
@overload
def from_euler(seq: str, angles: Array) -> Array: ...
def from_euler(seq: str, angles: Array | Sequence[float]) -> Quat | Array:
    """The unit quaternion of three elementary rotations (rad) in the sequence ``seq``.

    Intrinsic (upper case): ``q = R_seq[0](a0) * R_seq[1](a1) * R_seq[2](a2)``; extrinsic (lower case):
    ``q = R_seq[2](a2) * R_seq[1](a1) * R_seq[0](a0)``. The sign is that of this product (not
    canonicalized), as in scipy. A bad sequence raises ``ValueError``.
    """
    p = _parse(seq)
    i0, i1, i2 = p.axes
    if not isinstance(angles, np.ndarray):
        if len(angles) != 3:
            raise ValueError(f"expected 3 Euler angles, got {len(angles)}")
        a0, a1, a2 = angles
        q0 = _elementary(i0, a0)
        q1 = _elementary(i1, a1)
        q2 = _elementary(i2, a2)
        if p.extrinsic:
            return mul4(q2, mul4(q1, q0))
        return mul4(mul4(q0, q1), q2)
    A = np.asarray(angles, dtype=np.float64)
    if A.shape[-1:] != (3,):
        raise ValueError(f"expected Euler angles of shape (..., 3), got {A.shape}")
    H = 0.5 * A
    S = np.sin(H)
    C = np.cos(H)
    parts = []
    for n, axis in enumerate(p.axes):
        e = np.zeros((*A.shape[:-1], 4))
        e[..., 0] = C[..., n]
        e[..., axis + 1] = S[..., n]
        parts.append(e)
    if p.extrinsic:
        return mul(parts[2], mul(parts[1], parts[0]))
    return mul(mul(parts[0], parts[1]), parts[2])


def _wrap(a: float) -> float:
    # scipy's rule: map into [-pi, pi] keeping both ends (atan2 sums lie in [-2 pi, 2 pi])
    if a < -_PI:
        return a + _TWO_PI
    if a > _PI:
        return a - _TWO_PI
    return a


@overload
def to_euler(q: QuatIn, seq: str, *, lock_tolerance: float = DEFAULT_LOCK_TOLERANCE) -> Vec3: ...
@overload
def to_euler(q: Array, seq: str, *, lock_tolerance: float = DEFAULT_LOCK_TOLERANCE) -> Array: ...
def to_euler(q: Array | QuatIn, seq: str, *, lock_tolerance: float = DEFAULT_LOCK_TOLERANCE) -> Vec3 | Array:
    """The Euler angles (rad) of ``q`` in the sequence ``seq``: ``from_euler(seq, to_euler(q, seq))`` is
    the rotation of ``q``. Ranges and the gimbal-lock rule: see the module docstring (scipy's).

    ``q`` need not be unit (the algorithm is scale-free); the zero quaternion raises ``ValueError``.
    """
    p = _parse(seq)
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        if w == 0.0 and x == 0.0 and y == 0.0 and z == 0.0:
            raise ValueError("the zero quaternion is no rotation")
        v = (x, y, z)
        qi = v[p.i]
        qj = v[p.j]
        qk = v[p.k] * p.sign
        if p.proper:
            a, b, c, d = w, qi, qj, qk
        else:
            a, b, c, d = w - qj, qi + qk, qj + w, qk - qi
        mid = 2.0 * _atan2(_hypot(c, d), _hypot(a, b))
        half_sum = _atan2(b, a)
        half_diff = _atan2(d, c)
        if abs(mid) <= lock_tolerance:
            first, third = 2.0 * half_sum, 0.0
            if not (p.extrinsic or p.proper):
                first *= p.sign
        elif abs(mid - _PI) <= lock_tolerance:
            first, third = (-2.0 * half_diff if p.extrinsic else 2.0 * half_diff), 0.0
            if not (p.extrinsic or p.proper):
                first *= p.sign
        else:
            first, third = half_sum - half_diff, half_sum + half_diff
            if not p.proper:
                third *= p.sign
            if not p.extrinsic:
                first, third = third, first
        if not p.proper:
            mid -= _HALF_PI
        return (_wrap(first), mid, _wrap(third))
    return _to_euler_batch(as_quats(q), p, lock_tolerance)


def _to_euler_batch(Q: Array, p: _Seq, tol: float) -> Array:
    if not np.all(np.any(Q != 0.0, axis=-1)):
        raise ValueError("the zero quaternion is no rotation (batch)")
    w = Q[..., 0]
    qi = Q[..., p.i + 1]
    qj = Q[..., p.j + 1]
    qk = Q[..., p.k + 1] * p.sign
    if p.proper:
        a, b, c, d = w, qi, qj, qk
    else:
        a, b, c, d = w - qj, qi + qk, qj + w, qk - qi
    mid = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    half_sum = np.arctan2(b, a)
    half_diff = np.arctan2(d, c)
    lock0 = np.abs(mid) <= tol
    lock_pi = np.abs(mid - np.pi) <= tol
    regular = ~(lock0 | lock_pi)
    locked_first = np.where(lock0, 2.0 * half_sum, (-2.0 if p.extrinsic else 2.0) * half_diff)
    if not (p.extrinsic or p.proper):
        locked_first = locked_first * p.sign
    reg_first = half_sum - half_diff
    reg_third = half_sum + half_diff
    if not p.proper:
        reg_third = reg_third * p.sign
    if not p.extrinsic:
        reg_first, reg_third = reg_third, reg_first
    first = np.where(regular, reg_first, locked_first)
    third = np.where(regular, reg_third, 0.0)
    if not p.proper:
        mid = mid - _HALF_PI
    out = np.stack((first, mid, third), axis=-1)
    out[..., 0::2] = np.where(out[..., 0::2] < -np.pi, out[..., 0::2] + _TWO_PI, out[..., 0::2])
    out[..., 0::2] = np.where(out[..., 0::2] > np.pi, out[..., 0::2] - _TWO_PI, out[..., 0::2])
    return out
