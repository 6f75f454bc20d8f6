"""Interpolation of orientations: slerp, nlerp, weighted blend, squad, rotate-towards, rigid transforms.

Same convention as :mod:`bridge.rotation.quaternion`: scalar-first unit quaternions ``(w, x, y, z)``;
every function takes either single quaternions (sequences of four floats: the *scalar path*, plain
``math`` on Python floats, returns tuples) or numpy batches ``(..., 4)`` (the *batch path*, broadcasting
like numpy, returns ``ndarray``). Inputs are treated as the rotations ``q / |q|`` (they are normalized
first, so a norm error of 1e-6 changes nothing); the zero quaternion raises ``ValueError``.

Shortest path: ``q`` and ``-q`` are one orientation, so :func:`slerp`, :func:`nlerp` and
:func:`rotate_towards` first give ``q1`` the sign of Gortler's ``cn(q1 q0^-1)`` (``dot(q0, q1) >= 0``;
for ``dot == 0`` exactly, the tie rule of :func:`bridge.rotation.quaternion.canonical` applied to
``q1 q0^-1``). ``q1 = -q0`` is therefore "stay put", never a 360 degree turn.

Angles come from ``atan2`` of chord lengths or vector parts, never ``acos`` of a dot product, so the
results stay accurate (to ~1e-16 rad) for angles down to 1e-12 rad and up to pi. There is no threshold
band anywhere (no switch to nlerp for small angles, no snapping in :func:`rotate_towards`).

See ``docs/rotation-interpolation.md`` for the accuracy figures and the edge cases. Pure: no I/O, no
clock, no logging.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import overload

import numpy as np

from bridge.rotation._vec import as_quats as _batch
from bridge.rotation._vec import inner as _inner
from bridge.rotation._vec import unit4 as _unit
from bridge.rotation.conversions import Mat4, MatIn, make_transform, split_transform
from bridge.rotation.quaternion import (
    Array,
    Quat,
    QuatIn,
    canonical,
    conjugate,
    exp,
    log,
    multiply,
    normalize,
)

__all__ = [
    "blend",
    "interpolate_rigid",
    "make_continuous",
    "nlerp",
    "rotate_towards",
    "slerp",
    "squad",
    "squad_controls",
]

_hypot = math.hypot
_sqrt = math.sqrt
_ndarray = np.ndarray
_atan2 = math.atan2
_sin = math.sin
_cos = math.cos
_INF = math.inf
#: Below this 4-D angle the sine weights equal the linear ones to double precision (relative Omega^2).
_TINY = 1e-150


# --------------------------------------------------------------------------------------------------
# helpers (scalar path)


def _tie_flips(a: Quat, b: Quat) -> bool:
    """For ``dot(a, b) == 0``: does ``cn(b a^-1)`` negate ``b a^-1`` (first non-zero of its vector < 0)?"""
    r = multiply(b, conjugate(a))
    return canonical(r) != r


def _check_angle(max_angle: float) -> None:
    if not (max_angle >= 0.0):
        raise ValueError(f"max_angle must be >= 0 rad, got {max_angle!r}")


# --------------------------------------------------------------------------------------------------
# helpers (batch path)


def _unit_batch(q: Array | QuatIn) -> Array:
    # quaternion.normalize (hypot norms: no under/overflow), so batch ends equal normalize(q) bit for bit
    result: Array = normalize(_batch(q))
    return result


def _fast_norm(Q: Array) -> Array | None:
    """``sqrt(sum q_i^2)``: 3x cheaper than the hypot chain; None where squares could under/overflow."""
    N = np.sqrt(_inner(Q, Q))
    if np.all((N > 1e-150) & (N < 1e150)):
        return N
    return None


def _short_signs(A: Array, B: Array, D: Array) -> Array:
    """+1 or -1 per pair: the sign that makes ``B`` the short-way partner of ``A`` (``cn`` tie rule)."""
    signs: Array = np.where(D < 0.0, -1.0, 1.0)
    tie = D == 0.0
    if np.any(tie):
        A_, B_ = np.broadcast_arrays(A, B)
        R = multiply(B_[tie], conjugate(A_[tie]))
        signs[tie] = np.where(np.any(canonical(R) != R, axis=-1), -1.0, 1.0)
    return signs


def _fix_ends(out: Array, A: Array, B: Array, T: Array) -> Array:
    """``t == 0`` gives ``A``, ``t == 1`` gives ``B`` bit for bit (a vector ``sin`` may differ by an ulp)."""
    for value, Q in ((0.0, A), (1.0, B)):
        mask = np.equal(T, value)
        if np.any(mask):
            mask = np.broadcast_to(mask, out.shape[:-1])
            out[mask] = np.broadcast_to(Q, out.shape)[mask]
    return out


def _as_t(t: float | Array) -> Array:
    return np.asarray(t, dtype=np.float64)


# --------------------------------------------------------------------------------------------------
# slerp


@overload
def slerp(q0: QuatIn, q1: QuatIn, t: float) -> Quat: ...
@overload
def slerp(q0: Array, q1: Array | QuatIn, t: float | Array) -> Array: ...
@overload
def slerp(q0: QuatIn, q1: Array, t: float | Array) -> Array: ...
@overload
def slerp(q0: QuatIn, q1: QuatIn, t: Array) -> Array: ...
def slerp(q0: Array | QuatIn, q1: Array | QuatIn, t: float | Array) -> Quat | Array:
    """Spherical linear interpolation, shortest path: Gortler's ``(cn(q1 q0^-1))**t q0``.

    ``t = 0`` gives ``q0 / |q0|`` exactly, ``t = 1`` gives ``q1 / |q1|`` exactly (with the short-way sign,
    i.e. possibly negated); ``t`` outside ``[0, 1]`` extrapolates along the same great circle at the same
    angular speed. The rotation from ``q0`` at ``t`` is ``t`` times the rotation angle between the two
    (``<= pi``).

    Computed in the closed form of the same curve: with ``a = q0/|q0|``, ``b = ±q1/|q1|`` (short way) and
    the 4-D angle ``Omega = 2 atan2(|b - a|, |b + a|)`` (half the relative rotation angle),
    ``slerp = (sin((1-t) Omega) a + sin(t Omega) b) / sin(Omega)``. Since ``(cn(b a^-1))**t a =
    cos(t Omega) a + sin(t Omega) k a`` and ``b = cos(Omega) a + sin(Omega) k a``, the two are equal; this
    form needs no quaternion product, is exact at both ends, and keeps full accuracy for ``Omega`` from
    1e-300 to pi/2. Never NaN for finite inputs (``q0 == q1`` gives ``q0``; ``q1 == -q0`` gives ``q0``).

    Batch: ``q0``, ``q1`` of shape ``(..., 4)`` or ``(4,)`` and ``t`` of shape ``(...)`` broadcast. One
    pair with many ``t`` (``q0`` and ``q1`` both ``(4,)``) computes the angle once: two ``sin`` and
    a weighted sum of the two per sample.
    """
    if not isinstance(q0, _ndarray) and not isinstance(q1, _ndarray) and not isinstance(t, _ndarray):
        # the hot path: everything inlined (normalization as in quaternion.normalize, bit for bit)
        aw, ax, ay, az = q0
        n = _hypot(aw, ax, ay, az)
        if not (0.0 < n < _INF):
            raise ValueError(f"cannot normalize quaternion {tuple(q0)!r} (norm {n})")
        aw, ax, ay, az = aw / n, ax / n, ay / n, az / n
        bw, bx, by, bz = q1
        n = _hypot(bw, bx, by, bz)
        if not (0.0 < n < _INF):
            raise ValueError(f"cannot normalize quaternion {tuple(q1)!r} (norm {n})")
        bw, bx, by, bz = bw / n, bx / n, by / n, bz / n
        d = aw * bw + ax * bx + ay * by + az * bz
        if d < 0.0 or (d == 0.0 and _tie_flips((aw, ax, ay, az), (bw, bx, by, bz))):
            bw, bx, by, bz = -bw, -bx, -by, -bz
        cw, cx, cy, cz = bw - aw, bx - ax, by - ay, bz - az
        dm2 = cw * cw + cx * cx + cy * cy + cz * cz
        if dm2 > 1e-290:
            dm = _sqrt(dm2)
        else:  # equal, or so close that the squares underflow: hypot keeps the tiny differences
            dm = _hypot(cw, cx, cy, cz)
            if dm == 0.0:
                return (aw, ax, ay, az)
        cw, cx, cy, cz = bw + aw, bx + ax, by + ay, bz + az
        omega = 2.0 * _atan2(dm, _sqrt(cw * cw + cx * cx + cy * cy + cz * cz))  # |b + a| >= sqrt(2)
        if omega > _TINY:
            s = _sin(omega)
            w0 = _sin((1.0 - t) * omega) / s
            w1 = _sin(t * omega) / s
        else:  # the sine weights are 1 - t and t to within Omega^2 ~ 1e-300
            w0 = 1.0 - t
            w1 = t
        rw, rx, ry, rz = w0 * aw + w1 * bw, w0 * ax + w1 * bx, w0 * ay + w1 * by, w0 * az + w1 * bz
        if 0.0 <= t <= 1.0:
            return (rw, rx, ry, rz)
        # Extrapolating, the weights grow and cancel: renormalize (the norm drifts by ~|t| ulp otherwise).
        n = _hypot(rw, rx, ry, rz)
        return (rw / n, rx / n, ry / n, rz / n)
    return _slerp_batch(_batch(q0), _batch(q1), _as_t(t))


def _slerp_batch(Q0: Array, Q1: Array, T: Array) -> Array:
    if Q0.ndim == 1 and Q1.ndim == 1:
        return _slerp_pair(_unit_batch(Q0), _unit_batch(Q1), T)
    # Many pairs. The norms are folded into the weights instead of normalizing the inputs (saves two
    # passes over (..., 4)); the 4-D angle comes from the normalized dot d. Its rounding (up to ~1e-8 rad
    # when d rounds to 1) barely moves the result: the sine weights depend on Omega only to second
    # order for small Omega (w1 = t (1 - (1 - t^2) Omega^2 / 6 + ...)), so the error stays ~1e-16 rad.
    NA = _fast_norm(Q0)
    if NA is None:
        Q0 = _unit_batch(Q0)  # raises for zero / non-finite input
        NA = np.ones(Q0.shape[:-1])
    NB = _fast_norm(Q1)
    if NB is None:
        Q1 = _unit_batch(Q1)
        NB = np.ones(Q1.shape[:-1])
    D = _inner(Q0, Q1) / (NA * NB)
    SG = _short_signs(Q0, Q1, D)
    AD = np.minimum(np.abs(D), 1.0)
    S = np.sqrt((1.0 - AD) * (1.0 + AD))
    OMEGA = np.arctan2(S, AD)
    TO = T * OMEGA
    W1 = np.sin(TO)
    W0 = np.sin(OMEGA - TO)
    same = S == 0.0  # d rounds to 1: Omega < 1.5e-8, where the weights are 1 - t and t to ~1e-16
    if np.any(same):
        W0 = np.where(same, 1.0 - T, W0)
        W1 = np.where(same, T, W1)
        S = np.where(same, 1.0, S)
    K0 = W0 / (S * NA)
    K1 = W1 * SG / (S * NB)
    out: Array = Q0 * K0[..., None]
    out += Q1 * K1[..., None]
    return _fix_ends_raw(out, Q0, Q1, SG, T)


def _fix_ends_raw(out: Array, Q0: Array, Q1: Array, SG: Array, T: Array) -> Array:
    """``t == 0`` gives ``normalize(q0)``, ``t == 1`` gives ``±normalize(q1)`` bit for bit."""
    lead = out.shape[:-1]
    at0 = np.equal(T, 0.0)
    if np.any(at0):
        m = np.broadcast_to(at0, lead)
        out[m] = _unit_batch(np.broadcast_to(Q0, out.shape)[m])
    at1 = np.equal(T, 1.0)
    if np.any(at1):
        m = np.broadcast_to(at1, lead)
        out[m] = _unit_batch(np.broadcast_to(Q1, out.shape)[m]) * np.broadcast_to(SG, lead)[m][:, None]
    return out


def _slerp_pair(a: Array, b: Array, T: Array) -> Array:
    """One pair, many ``t``: the sign and the angle once, then two ``sin`` and a (2, 4) product per sample."""
    aq: Quat = (float(a[0]), float(a[1]), float(a[2]), float(a[3]))
    bq: Quat = (float(b[0]), float(b[1]), float(b[2]), float(b[3]))
    d = aq[0] * bq[0] + aq[1] * bq[1] + aq[2] * bq[2] + aq[3] * bq[3]
    if d < 0.0 or (d == 0.0 and _tie_flips(aq, bq)):
        b = -b
    dm = _hypot(*(b - a).tolist())
    if dm == 0.0:
        return np.broadcast_to(a, (*T.shape, 4)).copy()
    omega = 2.0 * _atan2(dm, _hypot(*(b + a).tolist()))
    X = np.empty((2, T.size))
    if omega > _TINY:
        np.multiply(T.reshape(-1), omega, out=X[1])
        np.subtract(omega, X[1], out=X[0])
        np.sin(X, out=X)
        # rows of M: a / sin(Omega), b / sin(Omega); out = [sin((1-t) Omega), sin(t Omega)] @ M
        M = np.stack((a, b)) / _sin(omega)
    else:
        X[1] = T.reshape(-1)
        np.subtract(1.0, X[1], out=X[0])
        M = np.stack((a, b))
    # einsum, not a BLAS product: the (2, 4) matrix is too small to gain from threads, and OpenBLAS's
    # spinning threads slow everything down on a busy 2-core machine
    out: Array = np.einsum("kn,ki->ni", X, M).reshape(*T.shape, 4)
    return _fix_ends(out, a, b, T)


# --------------------------------------------------------------------------------------------------
# nlerp and blend


@overload
def nlerp(q0: QuatIn, q1: QuatIn, t: float) -> Quat: ...
@overload
def nlerp(q0: Array, q1: Array | QuatIn, t: float | Array) -> Array: ...
@overload
def nlerp(q0: QuatIn, q1: Array, t: float | Array) -> Array: ...
@overload
def nlerp(q0: QuatIn, q1: QuatIn, t: Array) -> Array: ...
def nlerp(q0: Array | QuatIn, q1: Array | QuatIn, t: float | Array) -> Quat | Array:
    """Normalized linear interpolation, short way: ``normalize((1-t) a + t b)``.

    ``a = q0/|q0|``, ``b = ±q1/|q1|`` with the sign of :func:`slerp`. Same path as slerp but not constant
    speed: the angle error against slerp grows like ``Omega^3`` (2e-11 rad at Omega = 1e-3, 2e-2 at 1);
    fine for small per-tick steps, not for keyframe spans. Exact at ``t = 0`` and ``t = 1``. Never the
    zero quaternion (after the sign choice ``a`` and ``b`` are never opposite), so never NaN.
    """
    if not isinstance(q0, np.ndarray) and not isinstance(q1, np.ndarray) and not isinstance(t, np.ndarray):
        aw, ax, ay, az = _unit(q0)
        bw, bx, by, bz = _unit(q1)
        d = aw * bw + ax * bx + ay * by + az * bz
        if d < 0.0 or (d == 0.0 and _tie_flips((aw, ax, ay, az), (bw, bx, by, bz))):
            bw, bx, by, bz = -bw, -bx, -by, -bz
        if t == 0.0:
            return (aw, ax, ay, az)
        if t == 1.0:
            return (bw, bx, by, bz)
        u = 1.0 - t
        return _unit((u * aw + t * bw, u * ax + t * bx, u * ay + t * by, u * az + t * bz))
    A = _unit_batch(q0)
    B = _unit_batch(q1)
    T = _as_t(t)
    B = B * _short_signs(A, B, _inner(A, B))[..., None]
    M = (1.0 - T)[..., None] * A + T[..., None] * B
    out: Array = M / np.sqrt(_inner(M, M))[..., None]
    return _fix_ends(out, A, B, T)


@overload
def blend(quats: Sequence[QuatIn], weights: Sequence[float]) -> Quat: ...
@overload
def blend(quats: Array, weights: Array | Sequence[float]) -> Array: ...
def blend(quats: Array | Sequence[QuatIn], weights: Array | Sequence[float]) -> Quat | Array:
    """Weighted nlerp of n rotations: ``normalize(sum_i w_i s_i q_i / |q_i|)``.

    The signs ``s_i = ±1`` put every ``q_i`` on the side of the reference rotation, the one with the
    largest weight (the first of equal ones), with slerp's short-way rule (including its tie rule for
    quaternions exactly 180 degrees from the reference), so ``q`` and ``-q`` blend as the same
    orientation. Weights
    need not sum to one (only their ratios matter) and may be negative (extrapolation). ``blend([a, b],
    [1-t, t])`` equals ``nlerp(a, b, t)`` for ``t <= 1/2`` (the reference is then ``a``). An empty list,
    a weights/quaternions length mismatch, non-finite weights or a zero sum raise ``ValueError``.

    Batch: ``quats`` of shape ``(..., n, 4)`` and ``weights`` broadcastable to ``(..., n)``; the result
    has shape ``(..., 4)``.
    """
    if not isinstance(quats, np.ndarray) and not isinstance(weights, np.ndarray):
        n = len(quats)
        if n == 0:
            raise ValueError("blend needs at least one quaternion")
        if len(weights) != n:
            raise ValueError(f"blend got {n} quaternions but {len(weights)} weights")
        ws = [float(w) for w in weights]
        if not all(math.isfinite(w) for w in ws):
            raise ValueError(f"blend weights must be finite, got {ws!r}")
        units = [_unit(q) for q in quats]
        ref = units[max(range(n), key=lambda i: (ws[i], -i))]
        sw = sx = sy = sz = 0.0
        for q, k in zip(units, ws, strict=True):
            w, x, y, z = q
            d = w * ref[0] + x * ref[1] + y * ref[2] + z * ref[3]
            if d < 0.0 or (d == 0.0 and _tie_flips(ref, q)):
                k = -k
            sw += k * w
            sx += k * x
            sy += k * y
            sz += k * z
        try:
            return _unit((sw, sx, sy, sz))
        except ValueError:
            raise ValueError("blend: the weighted sum is the zero quaternion (weights cancel)") from None
    Q = _unit_batch(np.asarray(quats, dtype=np.float64))
    if Q.ndim < 2 or Q.shape[-2] == 0:
        raise ValueError(f"blend needs quaternions of shape (..., n, 4) with n >= 1, got {Q.shape}")
    W = np.asarray(weights, dtype=np.float64)
    try:
        W = np.broadcast_to(W, Q.shape[:-1])
    except ValueError:
        raise ValueError(f"blend weights of shape {W.shape} do not fit quaternions {Q.shape}") from None
    if not np.all(np.isfinite(W)):
        raise ValueError("blend weights must be finite")
    REF = np.take_along_axis(Q, np.argmax(W, axis=-1)[..., None, None], axis=-2)
    signs = _short_signs(REF, Q, _inner(Q, REF))
    M = np.einsum("...n,...ni->...i", W * signs, Q)
    N = np.sqrt(_inner(M, M))
    if not np.all(N > 0.0):
        raise ValueError("blend: the weighted sum is the zero quaternion (weights cancel) in the batch")
    result: Array = M / N[..., None]
    return result


# --------------------------------------------------------------------------------------------------
# keyframe tracks: sign continuity and squad


def make_continuous(quats: Array | Sequence[QuatIn]) -> Array:
    """Flip signs along a track so that consecutive quaternions have ``dot >= 0``.

    ``quats`` has shape ``(n, 4)`` (or ``(..., n, 4)``, the track along axis -2). The first one keeps
    its sign; the values are otherwise unchanged (not normalized). Returns a new array. Fix this before
    anything that interpolates between more than two keys (squad, splines, finite differences).
    """
    Q = np.array(quats, dtype=np.float64)
    if Q.ndim < 2 or Q.shape[-1] != 4:
        raise ValueError(f"expected a track of quaternions of shape (..., n, 4), got {Q.shape}")
    if Q.shape[-2] < 2:
        return Q
    negative = _inner(Q[..., 1:, :], Q[..., :-1, :]) < 0.0
    odd = (np.cumsum(negative, axis=-1) % 2).astype(bool)
    Q[..., 1:, :][odd] *= -1.0
    return Q


def _times(times: Array | Sequence[float], n: int) -> Array:
    T = np.asarray(times, dtype=np.float64)
    if T.shape != (n,):
        raise ValueError(f"squad_controls: expected {n} key times, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError("squad_controls: key times must be finite")
    if n > 1 and not np.all(np.diff(T) > 0.0):
        i = int(np.argmin(np.diff(T) > 0.0)) + 1
        raise ValueError(
            f"squad_controls: key times must increase (key {i}: {float(T[i])!r} after {float(T[i - 1])!r})"
        )
    return T


def squad_controls(quats: Array | Sequence[QuatIn], times: Array | Sequence[float] | None = None) -> Array:
    """Shoemake's squad control points ``s_i`` for the keyframes ``q_i`` (shape ``(n, 4)`` in and out).

    The keys are normalized and made sign-continuous first (:func:`make_continuous`); then
    ``s_i = q_i exp(-(log(q_i^-1 q_i+1) + log(q_i^-1 q_i-1)) / 4)`` for the inner keys and
    ``s_0 = q_0``, ``s_n-1 = q_n-1``. With these, :func:`squad` through the keys is C1 *in the segment
    parameter*: for uniformly spaced key times the angular velocity is continuous at every key, and
    equals ``(L+ - L-) / 2`` per segment (``L± = log(q_i^-1 q_i±1)``, a central difference).

    Non-uniform key times: pass ``times`` (``n`` increasing values). The tangents are then scaled so the
    velocity in *time* is continuous: ``log(q_i^-1 s_i) = -(h_i L- + h_i-1 L+) / (2 (h_i-1 + h_i))`` with
    the segment durations ``h_i-1 = t_i - t_i-1``, ``h_i = t_i+1 - t_i``; the angular velocity at key i
    is then ``2 (L+ - L-) / (h_i-1 + h_i)`` from both sides. (For equal spacing this is the formula
    above.) Without ``times`` a track with unequal spacing is continuous in orientation but its angular
    velocity jumps at the keys by the ratio of the neighbouring durations.

    The returned controls have the signs of the continuous keys; :func:`squad` aligns signs itself, so
    the original (unflipped) keys can be passed to it.
    """
    Q = make_continuous(_unit_batch(np.asarray(quats, dtype=np.float64)))
    if Q.ndim != 2:
        raise ValueError(f"squad_controls: expected keyframes of shape (n, 4), got {Q.shape}")
    n = Q.shape[0]
    if n == 0:
        raise ValueError("squad_controls: no keyframes")
    S = Q.copy()
    T = _times(times, n) if times is not None else None
    if n < 3:
        return S
    inv = conjugate(Q[1:-1])
    L_next = log(multiply(inv, Q[2:]))
    L_prev = log(multiply(inv, Q[:-2]))
    L_next[..., 0] = 0.0  # |q_i^-1 q_i+1| = 1: only rounding lives in the scalar part of the log
    L_prev[..., 0] = 0.0
    if T is None:
        X = -0.25 * (L_next + L_prev)
    else:
        H = np.diff(T)
        h_prev, h_next = H[:-1, None], H[1:, None]
        X = -(h_next * L_prev + h_prev * L_next) / (2.0 * (h_prev + h_next))
    S[1:-1] = normalize(multiply(Q[1:-1], exp(X)))
    return S


def _slerp_plain_scalar(a: Quat, b: Quat, t: float) -> Quat:
    """``(b a^-1)**t a`` for unit ``a``, ``b`` without the short-way sign choice (squad's inner slerp).

    ``b = -a`` exactly (any great circle) uses the +x axis like :func:`quaternion.power`. ``t = 0`` gives
    ``a`` and ``t = 1`` gives ``b`` exactly.
    """
    if t == 1.0:
        return b
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    # r = b * conj(a)
    rw = bw * aw + bx * ax + by * ay + bz * az
    rx = -bw * ax + bx * aw - by * az + bz * ay
    ry = -bw * ay + bx * az + by * aw - bz * ax
    rz = -bw * az - bx * ay + by * ax + bz * aw
    rv = _hypot(rx, ry, rz)
    if rv > 0.0:
        kx, ky, kz = rx / rv, ry / rv, rz / rv
    else:
        kx, ky, kz = 1.0, 0.0, 0.0
    theta = _atan2(rv, rw)
    c = _cos(t * theta)
    s = _sin(t * theta)
    # p = (0, k) * a
    pw = -kx * ax - ky * ay - kz * az
    px = kx * aw + ky * az - kz * ay
    py = -kx * az + ky * aw + kz * ax
    pz = kx * ay - ky * ax + kz * aw
    return (c * aw + s * pw, c * ax + s * px, c * ay + s * py, c * az + s * pz)


def _slerp_plain_batch(A: Array, B: Array, T: Array) -> Array:
    R = multiply(B, conjugate(A))
    RV = np.sqrt(_inner(R[..., 1:], R[..., 1:]))
    has_axis = RV > 0.0
    K = np.where(has_axis[..., None], R[..., 1:] / np.where(has_axis, RV, 1.0)[..., None], [1.0, 0.0, 0.0])
    P = multiply(np.concatenate((np.zeros((*K.shape[:-1], 1)), K), axis=-1), A)
    TH = T * np.arctan2(RV, R[..., 0])
    out: Array = np.cos(TH)[..., None] * A + np.sin(TH)[..., None] * P
    return _fix_ends(out, A, B, T)


@overload
def squad(q0: QuatIn, q1: QuatIn, s0: QuatIn, s1: QuatIn, t: float) -> Quat: ...
@overload
def squad(
    q0: Array, q1: Array | QuatIn, s0: Array | QuatIn, s1: Array | QuatIn, t: float | Array
) -> Array: ...
@overload
def squad(q0: QuatIn, q1: Array | QuatIn, s0: Array | QuatIn, s1: Array | QuatIn, t: Array) -> Array: ...
def squad(
    q0: Array | QuatIn, q1: Array | QuatIn, s0: Array | QuatIn, s1: Array | QuatIn, t: float | Array
) -> Quat | Array:
    """Shoemake's squad on one segment: ``slerp(slerp(q0, q1, t), slerp(s0, s1, t), 2t(1-t))``.

    ``q0``, ``q1`` are neighbouring keys and ``s0``, ``s1`` their controls from :func:`squad_controls`.
    Signs are aligned first (``q1`` to ``q0``, the short way; each control to its key), so a track whose
    keys flip sign between neighbours still takes the short way; the three slerps then run without a
    further sign choice, as Shoemake defines them (that is what makes the track C1). Exact at ``t = 0``
    (``q0/|q0|``) and ``t = 1`` (``±q1/|q1|``). See :func:`squad_controls` for the key spacing.

    Batch: all five arguments broadcast (``(..., 4)`` and ``t`` of shape ``(...)``).
    """
    if (
        not isinstance(q0, np.ndarray)
        and not isinstance(q1, np.ndarray)
        and not isinstance(s0, np.ndarray)
        and not isinstance(s1, np.ndarray)
        and not isinstance(t, np.ndarray)
    ):
        a = _unit(q0)
        b = _unit(q1)
        c = _unit(s0)
        d = _unit(s1)
        if a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] < 0.0:
            b = (-b[0], -b[1], -b[2], -b[3])
        if a[0] * c[0] + a[1] * c[1] + a[2] * c[2] + a[3] * c[3] < 0.0:
            c = (-c[0], -c[1], -c[2], -c[3])
        if b[0] * d[0] + b[1] * d[1] + b[2] * d[2] + b[3] * d[3] < 0.0:
            d = (-d[0], -d[1], -d[2], -d[3])
        h = 2.0 * t * (1.0 - t)
        return _slerp_plain_scalar(_slerp_plain_scalar(a, b, t), _slerp_plain_scalar(c, d, t), h)
    A = _unit_batch(q0)
    B = _unit_batch(q1)
    C = _unit_batch(s0)
    D = _unit_batch(s1)
    T = _as_t(t)
    B = B * np.where(_inner(A, B) < 0.0, -1.0, 1.0)[..., None]
    C = C * np.where(_inner(A, C) < 0.0, -1.0, 1.0)[..., None]
    D = D * np.where(_inner(B, D) < 0.0, -1.0, 1.0)[..., None]
    shape = np.broadcast_shapes(A.shape[:-1], B.shape[:-1], C.shape[:-1], D.shape[:-1], T.shape)
    A, B, C, D = (np.broadcast_to(X, (*shape, 4)) for X in (A, B, C, D))
    T = np.broadcast_to(T, shape)
    inner = _slerp_plain_batch(A, B, T)
    return _slerp_plain_batch(inner, _slerp_plain_batch(C, D, T), 2.0 * T * (1.0 - T))


# --------------------------------------------------------------------------------------------------
# rotate towards


@overload
def rotate_towards(current: QuatIn, target: QuatIn, max_angle: float) -> Quat: ...
@overload
def rotate_towards(current: Array, target: Array | QuatIn, max_angle: float | Array) -> Array: ...
@overload
def rotate_towards(current: QuatIn, target: Array, max_angle: float | Array) -> Array: ...
@overload
def rotate_towards(current: QuatIn, target: QuatIn, max_angle: Array) -> Array: ...
def rotate_towards(current: Array | QuatIn, target: Array | QuatIn, max_angle: float | Array) -> Quat | Array:
    """Rotate from ``current`` toward ``target`` by at most ``max_angle`` rad, along the shortest path.

    ``a = current/|current|``, ``b = ±target/|target|`` with the short-way sign of :func:`slerp`, and the
    remaining angle ``theta = 4 atan2(|b - a|, |b + a|)`` in ``[0, pi]`` (the formula of
    :func:`quaternion.angle_between`; equal to ``2 atan2(|r_v|, r_w)`` of ``r = b a^-1`` but exactly 0
    for equal inputs). If ``theta <= max_angle`` the result is ``b`` (exact arrival; no snapping band:
    arrival happens only when the remaining angle really is within the step). Otherwise it is
    ``(cos(max_angle/2), sin(max_angle/2) r_v/|r_v|) a``, a step of exactly ``max_angle`` along the slerp
    geodesic (its direction comes from ``r_v``; the angle never goes through ``acos``). ``target =
    -current`` is already there. ``max_angle`` must be ``>= 0`` (``ValueError`` otherwise, also NaN).

    Batch: ``current``, ``target`` ``(..., 4)`` and ``max_angle`` ``(...)`` broadcast.
    """
    if (
        not isinstance(current, np.ndarray)
        and not isinstance(target, np.ndarray)
        and not isinstance(max_angle, np.ndarray)
    ):
        if not (max_angle >= 0.0):
            _check_angle(max_angle)
        aw, ax, ay, az = _unit(current)
        bw, bx, by, bz = _unit(target)
        # r = b * conj(a); its scalar part is dot(a, b)
        rw = bw * aw + bx * ax + by * ay + bz * az
        rx = -bw * ax + bx * aw - by * az + bz * ay
        ry = -bw * ay + bx * az + by * aw - bz * ax
        rz = -bw * az - bx * ay + by * ax + bz * aw
        if rw < 0.0 or (rw == 0.0 and canonical((rw, rx, ry, rz))[1:] != (rx, ry, rz)):
            rx, ry, rz = -rx, -ry, -rz
            bw, bx, by, bz = -bw, -bx, -by, -bz
        dm = _hypot(bw - aw, bx - ax, by - ay, bz - az)
        dp = _hypot(bw + aw, bx + ax, by + ay, bz + az)
        theta = 4.0 * _atan2(dm, dp) if dm <= dp else 4.0 * _atan2(dp, dm)
        rv = _hypot(rx, ry, rz)
        if theta <= max_angle or rv == 0.0:  # rv == 0 < theta: a and b differ by rounding only
            return (bw, bx, by, bz)
        half = 0.5 * max_angle
        c = _cos(half)
        s = _sin(half) / rv
        return multiply((c, s * rx, s * ry, s * rz), (aw, ax, ay, az))
    M = np.asarray(max_angle, dtype=np.float64)
    if not np.all(M >= 0.0):
        raise ValueError("max_angle must be >= 0 rad (batch)")
    A = _unit_batch(current)
    B = _unit_batch(target)
    R = multiply(B, conjugate(A))
    sign = _short_signs(A, B, R[..., 0])[..., None]
    R = R * sign
    B = B * sign
    DM = np.sqrt(_inner(B - A, B - A))
    DP = np.sqrt(_inner(B + A, B + A))
    THETA = 4.0 * np.arctan2(np.minimum(DM, DP), np.maximum(DM, DP))
    RV = np.sqrt(_inner(R[..., 1:], R[..., 1:]))
    arrive = (THETA <= M) | (RV == 0.0)
    HALF = np.broadcast_to(0.5 * M, arrive.shape)
    S = np.sin(HALF) / np.where(arrive, 1.0, RV)
    step = np.concatenate((np.cos(HALF)[..., None], S[..., None] * R[..., 1:]), axis=-1)
    out: Array = np.where(arrive[..., None], B, multiply(step, A))
    return out


# --------------------------------------------------------------------------------------------------
# rigid transforms


@overload
def interpolate_rigid(T0: MatIn, T1: MatIn, t: float) -> Mat4: ...
@overload
def interpolate_rigid(T0: Array, T1: Array | MatIn, t: float | Array) -> Array: ...
@overload
def interpolate_rigid(T0: MatIn, T1: Array, t: float | Array) -> Array: ...
@overload
def interpolate_rigid(T0: MatIn, T1: MatIn, t: Array) -> Array: ...
def interpolate_rigid(T0: Array | MatIn, T1: Array | MatIn, t: float | Array) -> Mat4 | Array:
    """Rigid-body interpolation of 4x4 transforms ``[[R, p], [0, 0, 0, 1]]``.

    The translation is lerped, ``(1-t) p0 + t p1`` (exact at both ends), the rotation slerped (short way,
    :func:`slerp`); the result is rebuilt with :func:`bridge.rotation.conversions.make_transform`. The
    rotation blocks go through quaternions (``from_matrix``), so the ends reproduce ``T0``, ``T1`` to
    rounding (~1e-16), not bit for bit. Bad matrices raise ``ValueError`` (see ``split_transform``).

    Batch: ``T0``, ``T1`` ``(..., 4, 4)`` and ``t`` ``(...)`` broadcast.
    """
    if not isinstance(T0, np.ndarray) and not isinstance(T1, np.ndarray) and not isinstance(t, np.ndarray):
        q0, (x0, y0, z0) = split_transform(T0)
        q1, (x1, y1, z1) = split_transform(T1)
        u = 1.0 - t
        return make_transform(slerp(q0, q1, t), (u * x0 + t * x1, u * y0 + t * y1, u * z0 + t * z1))
    Q0, P0 = split_transform(np.asarray(T0, dtype=np.float64))
    Q1, P1 = split_transform(np.asarray(T1, dtype=np.float64))
    T = _as_t(t)
    P = (1.0 - T)[..., None] * P0 + T[..., None] * P1
    return make_transform(slerp(Q0, Q1, T), P)
