"""Gimbal kinematics of the 2-axis pan-tilt head: pan/tilt <-> quaternion, pan continuity, swing-twist,
joint limits and the projection of any orientation onto what the head can reach.

Conventions (``docs/conventions.md``, binding): world x forward, y left, z up; the camera looks along
its +x; quaternions are scalar-first ``(w, x, y, z)`` and map camera -> world.

- ``q(pan, tilt) = Rz(pan) * Ry(-tilt)``: pan about world +z (positive toward +y), tilt positive looks up.
- pan and tilt of any orientation come from its forward vector ``d = q * (1, 0, 0)``:
  ``pan = atan2(d_y, d_x)``, ``tilt = atan2(d_z, hypot(d_x, d_y))``. Roll (a rotation about ``d``) is
  what a pan-tilt cannot show; it is dropped.
- At the poles (``hypot(d_x, d_y) <= POLE_EPS``: looking straight up or down) the forward vector gives no
  pan. There the pan comes from the camera-up vector ``u = q * (0, 0, 1)``: ``pan = atan2(-u_y, -u_x)``
  looking up, ``atan2(u_y, u_x)`` looking down. That is the pan whose ``q(pan, +-pi/2)`` equals ``q``
  exactly (at a pole every orientation is reachable, roll and pan are the same motion), it needs no
  history, and for roll-free inputs it agrees with the forward-vector pan on both sides of the band edge.

Every function takes one value (plain floats / a tuple: the per-tick scalar path, ``math`` only) or numpy
arrays (the batch path). Pure: no I/O, no clock, no logging. Details and accuracy figures:
``docs/rotation-gimbal.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np

from bridge.rotation._vec import as_quats, inner, unit3
from bridge.rotation.quaternion import Array, Quat, QuatIn, conjugate, multiply

__all__ = [
    "POLE_EPS",
    "JointLimits",
    "nearest_pan",
    "pan_tilt_from_quat",
    "project_pan_tilt",
    "project_to_gimbal",
    "quat_from_pan_tilt",
    "swing_twist",
    "unwrap_pan",
]

POLE_EPS = 1e-9
"""Below this horizontal length of the forward vector (``cos(tilt)``; |tilt| within ~1e-9 rad of 90 deg)
the pan is taken from the camera-up vector. Rounding puts ~1e-16 of noise into ``d_x, d_y``, so just
outside the band the forward-vector pan is still good to ~1e-7 rad (well below one servo tick)."""

_TAU = 2.0 * math.pi
_PI = math.pi
_HALF_PI = 0.5 * math.pi
_atan2 = math.atan2
_sin = math.sin
_cos = math.cos
_hypot = math.hypot
_floor = math.floor


@overload
def quat_from_pan_tilt(pan: float, tilt: float) -> Quat: ...
@overload
def quat_from_pan_tilt(pan: Array | float, tilt: Array) -> Array: ...
@overload
def quat_from_pan_tilt(pan: Array, tilt: Array | float) -> Array: ...
def quat_from_pan_tilt(pan: Array | float, tilt: Array | float) -> Quat | Array:
    """``Rz(pan) * Ry(-tilt)`` (rad) as a unit quaternion.

    Closed form ``(cp ct, sp st, -cp st, sp ct)`` with ``cp, sp = cos, sin(pan/2)`` and
    ``ct, st = cos, sin(tilt/2)``: one rounding per component. Arrays broadcast to ``(..., 4)``.
    """
    if not isinstance(pan, np.ndarray) and not isinstance(tilt, np.ndarray):
        hp = 0.5 * pan
        ht = 0.5 * tilt
        cp = _cos(hp)
        sp = _sin(hp)
        ct = _cos(ht)
        st = _sin(ht)
        return (cp * ct, sp * st, -cp * st, sp * ct)
    P, T = np.broadcast_arrays(np.asarray(pan, dtype=np.float64), np.asarray(tilt, dtype=np.float64))
    CP = np.cos(0.5 * P)
    SP = np.sin(0.5 * P)
    CT = np.cos(0.5 * T)
    ST = np.sin(0.5 * T)
    return np.stack((CP * CT, SP * ST, -CP * ST, SP * CT), axis=-1)


@overload
def pan_tilt_from_quat(q: QuatIn, *, half_open: bool = True) -> tuple[float, float]: ...
@overload
def pan_tilt_from_quat(q: Array, *, half_open: bool = True) -> Array: ...
def pan_tilt_from_quat(q: Array | QuatIn, *, half_open: bool = True) -> tuple[float, float] | Array:
    """``(pan, tilt)`` in ``(-pi, pi] x [-pi/2, pi/2]`` (rad) of the forward vector of ``q``.

    ``half_open=False`` keeps ``atan2``'s own result in ``[-pi, pi]`` (``-pi`` when ``d_y`` is ``-0.0`` or a
    negative rounding residue, e.g. for a key written at pan -180 deg) instead of folding ``-pi`` to ``pi``.

    ``q`` need not be unit (the forward vector is computed from the homogeneous quadratic form, so the
    result is that of ``q / |q|``). Roll is ignored. At a pole (see ``POLE_EPS``) the pan comes from the
    camera-up vector. A batch ``(..., 4)`` gives ``(..., 2)``. Zero raises ``ValueError``.
    """
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        ww = w * w
        xx = x * x
        yy = y * y
        zz = z * z
        n2 = ww + xx + yy + zz
        if not (n2 > 0.0) or n2 == math.inf:
            raise ValueError(f"no orientation for quaternion {tuple(q)!r}")
        dx = (ww + xx) - (yy + zz)
        dy = 2.0 * (x * y + w * z)
        dz = 2.0 * (x * z - w * y)
        h = _hypot(dx, dy)
        tilt = _atan2(dz, h)
        if h > POLE_EPS * n2:
            pan = _atan2(dy, dx)
        else:
            # camera up u = q * (0, 0, 1); pan = azimuth of -u looking up, of +u looking down
            ux = 2.0 * (x * z + w * y)
            uy = 2.0 * (y * z - w * x)
            pan = _atan2(-uy, -ux) if dz > 0.0 else _atan2(uy, ux)
        if pan == -_PI and half_open:
            pan = _PI
        return (pan, tilt)
    return _pan_tilt_batch(as_quats(q), half_open)


def _pan_tilt_batch(Q: Array, half_open: bool = True) -> Array:
    W, X, Y, Z = Q[..., 0], Q[..., 1], Q[..., 2], Q[..., 3]
    WW, XX, YY, ZZ = W * W, X * X, Y * Y, Z * Z
    N2 = WW + XX + YY + ZZ
    if not np.all((N2 > 0.0) & np.isfinite(N2)):
        raise ValueError("no orientation for a zero or non-finite quaternion in the batch")
    DX = (WW + XX) - (YY + ZZ)
    DY = 2.0 * (X * Y + W * Z)
    DZ = 2.0 * (X * Z - W * Y)
    H = np.hypot(DX, DY)
    tilt = np.arctan2(DZ, H)
    pan = np.arctan2(DY, DX)
    pole = ~(H > POLE_EPS * N2)
    if np.any(pole):
        UX = 2.0 * (X * Z + W * Y)
        UY = 2.0 * (Y * Z - W * X)
        up = DZ > 0.0
        pan_up = np.arctan2(-UY, -UX)
        pan_down = np.arctan2(UY, UX)
        pan = np.where(pole, np.where(up, pan_up, pan_down), pan)
    if half_open:
        pan = np.where(pan == -_PI, _PI, pan)
    return np.stack((pan, tilt), axis=-1)


@overload
def nearest_pan(pan: float, previous: float) -> float: ...
@overload
def nearest_pan(pan: Array | float, previous: Array) -> Array: ...
@overload
def nearest_pan(pan: Array, previous: Array | float) -> Array: ...
def nearest_pan(pan: Array | float, previous: Array | float) -> float | Array:
    """The angle equal to ``pan`` modulo 2 pi that is nearest to ``previous``.

    The result ``r = pan + 2 pi k`` lies in ``(previous - pi, previous + pi]`` (ties exactly pi apart go
    to the larger value, matching the ``(-pi, pi]`` range of ``pan_tilt_from_quat`` for
    ``previous = 0``). Keeps a pan signal continuous across +-180 deg. ``k = 0`` returns ``pan`` itself.
    """
    if not isinstance(pan, np.ndarray) and not isinstance(previous, np.ndarray):
        k = _floor((previous - pan) / _TAU + 0.5)
        return pan + k * _TAU if k else pan
    P = np.asarray(pan, dtype=np.float64)
    K = np.floor((np.asarray(previous, dtype=np.float64) - P) / _TAU + 0.5)
    result: Array = P + K * _TAU
    return result


@overload
def unwrap_pan(pans: Array, previous: float | None = None) -> Array: ...
@overload
def unwrap_pan(pans: Sequence[float], previous: float | None = None) -> list[float]: ...
def unwrap_pan(pans: Array | Sequence[float], previous: float | None = None) -> Array | list[float]:
    """A pan sequence made continuous: each value replaced by ``nearest_pan`` of the one before.

    The first value is kept (or, with ``previous``, made nearest to it). A list gives a list back (plain
    floats, one ``nearest_pan`` per element), a 1-D array an array (vectorised: the 2 pi steps are
    accumulated from the raw differences, which equals the scalar recursion except at exact ties). An
    array unwraps along its last axis.
    """
    if not isinstance(pans, np.ndarray):
        out: list[float] = []
        prev = previous
        for p in pans:
            p = float(p)
            cur = p if prev is None else nearest_pan(p, prev)
            out.append(cur)
            prev = cur
        return out
    P = np.asarray(pans, dtype=np.float64)
    if P.shape[-1] == 0:
        return P.copy()
    steps = np.floor((P[..., :-1] - P[..., 1:]) / _TAU + 0.5)
    first = np.zeros((*P.shape[:-1], 1))
    if previous is not None:
        first[...] = np.floor((previous - P[..., :1]) / _TAU + 0.5)
    K = np.cumsum(np.concatenate((first, steps), axis=-1), axis=-1)
    result: Array = P + K * _TAU
    return result


@overload
def swing_twist(q: QuatIn, axis: Sequence[float]) -> tuple[Quat, Quat]: ...
@overload
def swing_twist(q: Array, axis: Sequence[float] | Array) -> tuple[Array, Array]: ...
@overload
def swing_twist(q: QuatIn, axis: Array) -> tuple[Array, Array]: ...
def swing_twist(q: Array | QuatIn, axis: Array | Sequence[float]) -> tuple[Quat, Quat] | tuple[Array, Array]:
    """Split ``q = swing * twist``: ``twist`` rotates about ``axis``, ``swing`` about an axis normal to it.

    ``twist`` acts first, so ``axis`` is in the frame ``q`` maps from (the camera frame for our
    orientations: ``axis = (1, 0, 0)`` splits off the roll about the optical axis). ``twist`` is
    ``normalize(w, (v . a) a)`` and carries the sign of ``q``; ``swing = q * conj(twist)`` has ``w >= 0``
    and carries ``|q|`` (so ``swing * twist`` recomposes ``q`` to rounding, unit or not).

    Degenerate case: when ``q`` is a 180 deg rotation about an axis normal to ``axis`` (``w = 0`` and
    ``v . a = 0``: a pure half-turn swing) every twist angle is a valid split; the twist is then the
    identity and ``swing = q``. ``axis`` need not be unit; a zero axis raises ``ValueError``.

    Note: the swing about the camera x axis is the *shortest* rotation taking +x to the forward vector,
    not the pan-tilt rotation ``Rz(pan) Ry(-tilt)`` (whose axis is not normal to x); use
    :func:`pan_tilt_from_quat` for the head.
    """
    if not isinstance(q, np.ndarray) and not isinstance(axis, np.ndarray):
        ax, ay, az = unit3(axis, "swing-twist axis")
        w, x, y, z = q
        s = x * ax + y * ay + z * az
        m = max(abs(w), abs(s))
        if m == 0.0:
            return ((w, x, y, z), (1.0, 0.0, 0.0, 0.0))
        tw = w / m  # scaled first: exact-ish even when w and s are subnormal
        ts = s / m
        n = _hypot(tw, ts)
        tw /= n
        ts /= n
        tx, ty, tz = ts * ax, ts * ay, ts * az
        # swing = q * conj(twist)
        sw = w * tw + x * tx + y * ty + z * tz
        sx = -w * tx + x * tw - y * tz + z * ty
        sy = -w * ty + x * tz + y * tw - z * tx
        sz = -w * tz - x * ty + y * tx + z * tw
        return ((sw, sx, sy, sz), (tw, tx, ty, tz))
    return _swing_twist_batch(np.asarray(q, dtype=np.float64), np.asarray(axis, dtype=np.float64))


def _swing_twist_batch(Q: Array, A: Array) -> tuple[Array, Array]:
    if Q.shape[-1:] != (4,) or A.shape[-1:] != (3,):
        raise ValueError(f"expected quaternions (..., 4) and axes (..., 3), got {Q.shape} and {A.shape}")
    AN = np.sqrt(inner(A, A))
    if not np.all((AN > 0.0) & np.isfinite(AN)):
        raise ValueError("swing-twist axis must be a non-zero finite vector")
    shape = np.broadcast_shapes(Q.shape[:-1], A.shape[:-1])
    Q = np.broadcast_to(Q, (*shape, 4))
    U = np.broadcast_to(A / AN[..., None], (*shape, 3))
    S = inner(Q[..., 1:], U)
    M = np.maximum(np.abs(Q[..., 0]), np.abs(S))
    degenerate = M == 0.0
    MS = np.where(degenerate, 1.0, M)
    TW = np.where(degenerate, 1.0, Q[..., 0] / MS)
    TS = np.where(degenerate, 0.0, S / MS)
    N = np.hypot(TW, TS)
    TW = TW / N
    TS = TS / N
    twist = np.concatenate((TW[..., None], TS[..., None] * U), axis=-1)
    swing = np.where(degenerate[..., None], Q, multiply(Q, conjugate(twist)))
    return swing, twist


@dataclass(frozen=True)
class JointLimits:
    """Joint ranges of the head in rad (defaults: pan unlimited, tilt the full [-pi/2, pi/2]).

    ``pan_min``/``pan_max`` may be infinite and may span more than one turn (e.g. +-270 deg); tilt must lie
    in [-pi, pi]. Tilt is elevation up to +-pi/2; a head whose tilt goes past it (e.g. 0..pi) can look
    over the top: the pose ``(pan + pi, pi - tilt)`` points where ``(pan, tilt)`` does, upside down
    (``over_the_top``). Bad values raise ``ValueError`` naming the field.
    """

    pan_min: float = -math.inf
    pan_max: float = math.inf
    tilt_min: float = -_HALF_PI
    tilt_max: float = _HALF_PI

    def __post_init__(self) -> None:
        for name in ("pan_min", "pan_max", "tilt_min", "tilt_max"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or math.isnan(value):
                raise ValueError(f"{name}: expected a number of radians, got {value!r}")
        if self.pan_min > self.pan_max:
            raise ValueError(f"pan_min: {self.pan_min!r} is above pan_max {self.pan_max!r}")
        if self.tilt_min > self.tilt_max:
            raise ValueError(f"tilt_min: {self.tilt_min!r} is above tilt_max {self.tilt_max!r}")
        for name in ("tilt_min", "tilt_max"):
            value = getattr(self, name)
            if not (-_PI <= value <= _PI):
                raise ValueError(f"{name}: {value!r} rad is outside [-pi, pi]")

    @property
    def over_the_top(self) -> bool:
        """Whether the tilt reaches past the zenith or the nadir (the flipped pose exists somewhere)."""
        return self.tilt_max > _HALF_PI or self.tilt_min < -_HALF_PI

    @classmethod
    def from_degrees(
        cls, pan_min: float, pan_max: float, tilt_min: float = -90.0, tilt_max: float = 90.0
    ) -> JointLimits:
        """Limits given in degrees (config files); +-90 and +-180 deg tilt map exactly onto +-pi/2, +-pi."""

        def rad(d: float) -> float:
            exact = {90.0: _HALF_PI, -90.0: -_HALF_PI, 180.0: _PI, -180.0: -_PI}
            return exact.get(d, math.radians(d))

        return cls(rad(pan_min), rad(pan_max), rad(tilt_min), rad(tilt_max))

    def clamp(self, pan: float, tilt: float) -> tuple[float, float]:
        """``(pan, tilt)`` each clamped into its range (no wrapping; see ``project_pan_tilt``)."""
        return (min(max(pan, self.pan_min), self.pan_max), min(max(tilt, self.tilt_min), self.tilt_max))

    def contains(self, pan: float, tilt: float) -> bool:
        """Whether ``(pan, tilt)`` lies within the ranges (bounds included)."""
        return self.pan_min <= pan <= self.pan_max and self.tilt_min <= tilt <= self.tilt_max

    def choose_pan(self, pan: float, reference: float = 0.0) -> float:
        """The angle equal to ``pan`` mod 2 pi within ``[pan_min, pan_max]`` nearest to ``reference``.

        When no equivalent of ``pan`` is in range (a pan range narrower than a turn and ``pan`` in the
        gap), the limit angularly nearest to ``pan`` (ties: the one nearer ``reference``, then ``pan_min``).
        """
        lo, hi = self.pan_min, self.pan_max
        k = _floor((reference - pan) / _TAU + 0.5)
        if lo > -math.inf:
            k_lo = math.ceil((lo - pan) / _TAU)
            if hi < math.inf and k_lo > _floor((hi - pan) / _TAU):
                return self._nearest_limit(pan, reference)
            k = max(k, k_lo)
        if hi < math.inf:
            k = min(k, _floor((hi - pan) / _TAU))
        r = pan + k * _TAU if k else pan
        return min(max(r, lo), hi)

    def _nearest_limit(self, pan: float, reference: float) -> float:
        lo, hi = self.pan_min, self.pan_max
        d_lo = abs(math.remainder(lo - pan, _TAU))
        d_hi = abs(math.remainder(hi - pan, _TAU))
        if d_lo < d_hi:
            return lo
        if d_hi < d_lo:
            return hi
        return hi if abs(hi - reference) < abs(lo - reference) else lo


def project_pan_tilt(
    q: QuatIn,
    limits: JointLimits | None = None,
    previous_pan: float | None = None,
    previous_tilt: float | None = None,
) -> tuple[float, float]:
    """Joint angles ``(pan, tilt)`` (rad) of the reachable orientation for ``q``.

    Roll is dropped (the forward vector is kept), the pan is taken nearest to ``previous_pan`` (else to 0)
    among its 2 pi equivalents inside the pan range, and tilt is clamped. See ``pan_tilt_from_quat`` for
    the poles.

    With ``previous_tilt`` as well (the joint state of the last tick), a target that went over the top
    (forward vector past the zenith or nadir, e.g. pushing on against the tilt limit) does not swing the
    pan by ~180 deg: the over-the-top solution ``(pan + pi, +-pi - tilt)``, clamped to the tilt limit, is
    taken instead when it needs less joint travel ``|d pan| + |d tilt|`` from the previous state (strictly
    less; the forward-keeping solution wins ties). With tilt limits within +-pi/2 the head then holds at
    the limit until the target comes back; with limits past them (``over_the_top``) that solution may be
    exact. Without ``previous_tilt`` the forward vector always wins.
    """
    pan, tilt = pan_tilt_from_quat(q)
    lim = limits if limits is not None else _FULL
    ref = 0.0 if previous_pan is None else previous_pan
    pan_a = lim.choose_pan(pan, ref)
    tilt_a = min(max(tilt, lim.tilt_min), lim.tilt_max)
    if previous_tilt is None:
        return (pan_a, tilt_a)
    if previous_pan is None:
        raise ValueError("previous_tilt needs previous_pan (the joint state of the last tick)")
    # over the top: same forward vector, tilt beyond +-pi/2, hence always clamped to a tilt limit
    tilt_b = min(_PI - tilt, lim.tilt_max) if tilt >= 0.0 else max(-_PI - tilt, lim.tilt_min)
    pan_b = lim.choose_pan(pan + _PI if pan <= 0.0 else pan - _PI, ref)
    cost_a = abs(pan_a - ref) + abs(tilt_a - previous_tilt)
    cost_b = abs(pan_b - ref) + abs(tilt_b - previous_tilt)
    if cost_b < cost_a:
        return (pan_b, tilt_b)
    return (pan_a, tilt_a)


def project_to_gimbal(
    q: QuatIn,
    limits: JointLimits | None = None,
    previous_pan: float | None = None,
    previous_tilt: float | None = None,
) -> Quat:
    """The orientation the head can reach for ``q``: ``q(pan, tilt)`` of :func:`project_pan_tilt`.

    Exact on reachable inputs (``q(pan, tilt)`` within the limits comes back to rounding, up to the sign
    of the quaternion); on any input the result has no roll (``pan_tilt_from_quat`` of the result gives
    the joint angles back) and, unless a limit or the over-the-top hold applies, the same forward vector.
    """
    pan, tilt = project_pan_tilt(q, limits, previous_pan, previous_tilt)
    return quat_from_pan_tilt(pan, tilt)


_FULL = JointLimits()
