"""Conversions between unit quaternions and matrices, axis-angle, rotation vectors and rigid transforms.

Same convention as :mod:`bridge.rotation.quaternion`: scalar-first ``(w, x, y, z)``; every function takes
either one item (plain sequences of floats: the *scalar path*, plain ``math``, returns tuples) or a numpy
batch (the *batch path*, returns ``ndarray``):

==========================  =========================  ==========================
object                      scalar path                batch path
==========================  =========================  ==========================
quaternion                  4 floats                   ``(..., 4)``
vector / axis / point       3 floats                   ``(..., 3)``
3x3 rotation matrix         3 rows of 3 floats         ``(..., 3, 3)``
4x4 homogeneous matrix      4 rows of 4 floats         ``(..., 4, 4)``
==========================  =========================  ==========================

Matrices are row-major and act on column vectors: ``to_matrix(q) @ v == rotate(q, v)``. The columns of
``to_matrix(q)`` are the camera axes expressed in the world frame (``q`` maps camera -> world).

Quaternions in are treated as the rotation ``q / |q|`` (no need to be exactly unit); the zero quaternion
raises ``ValueError``. Quaternions out are unit; those recovered from matrices, axis-angle or rotation
vectors are sign-canonical (see :func:`bridge.rotation.quaternion.canonical`). Angles are radians and come
from ``atan2``, so they are accurate near 0 and near pi. Pure: no I/O, no clock, no logging.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeAlias, overload

import numpy as np

from bridge.rotation._vec import as_quats, as_vecs, inner, norm3, norm4, unit3, unit3_batch
from bridge.rotation.quaternion import Array, Quat, QuatIn, Vec3, canonical

__all__ = [
    "Mat3",
    "Mat4",
    "MatIn",
    "axis_angle_matrix",
    "from_axis_angle",
    "from_matrix",
    "from_matrix4",
    "from_rotvec",
    "make_transform",
    "rotation_about_axis_through_point",
    "split_transform",
    "to_axis_angle",
    "to_matrix",
    "to_matrix4",
    "to_rotvec",
]

Mat3: TypeAlias = tuple[Vec3, Vec3, Vec3]
Row4: TypeAlias = tuple[float, float, float, float]
Mat4: TypeAlias = tuple[Row4, Row4, Row4, Row4]
MatIn: TypeAlias = Sequence[Sequence[float]]
VecIn: TypeAlias = Sequence[float]

#: Tolerance (absolute) on the fixed entries of a 4x4 matrix: bottom row ``(0, 0, 0, 1)`` and, for
#: :func:`from_matrix4`, a zero translation column.
HOMOGENEOUS_TOL = 1e-12

# below _TINY a vector part is scaled by _HUGE_POW2 (exactly) before it is divided by its norm
_TINY = 1e-290
_HUGE_POW2 = 2.0**600

_sqrt = math.sqrt
_atan2 = math.atan2
_sin = math.sin
_cos = math.cos


# --------------------------------------------------------------------------------------------------
# input checks (batch path)


def _mat_batch(m: Array | MatIn, n: int) -> Array:
    a = np.asarray(m, dtype=np.float64)
    if a.shape[-2:] != (n, n):
        raise ValueError(f"expected matrices of shape (..., {n}, {n}), got {a.shape}")
    return a


def _unit_axis(axis: VecIn) -> Vec3:
    return unit3(axis, "rotation axis")


def _unit_axis_batch(A: Array) -> Array:
    return unit3_batch(A, "rotation axis must be a non-zero finite vector (batch)")


# --------------------------------------------------------------------------------------------------
# 3x3 matrices


@overload
def to_matrix(q: QuatIn) -> Mat3: ...
@overload
def to_matrix(q: Array) -> Array: ...
def to_matrix(q: Array | QuatIn) -> Mat3 | Array:
    """The 3x3 rotation matrix of ``q`` (of ``q/|q|``): ``to_matrix(q) @ v == rotate(q, v)``."""
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        n2 = w * w + x * x + y * y + z * z
        if not (1e-200 < n2 < 1e200):  # rescale first: the squares would under- or overflow
            n = math.hypot(w, x, y, z)
            if not (n > 0.0) or n == math.inf:
                raise ValueError(f"the quaternion {tuple(q)!r} is no rotation")
            w, x, y, z = w / n, x / n, y / n, z / n
            n2 = w * w + x * x + y * y + z * z
        s = 2.0 / n2
        xs, ys, zs = x * s, y * s, z * s
        wx, wy, wz = w * xs, w * ys, w * zs
        xx, xy, xz = x * xs, x * ys, x * zs
        yy, yz, zz = y * ys, y * zs, z * zs
        return (
            (1.0 - (yy + zz), xy - wz, xz + wy),
            (xy + wz, 1.0 - (xx + zz), yz - wx),
            (xz - wy, yz + wx, 1.0 - (xx + yy)),
        )
    return _to_matrix_batch(as_quats(q))


def _to_matrix_batch(Q: Array) -> Array:
    N = norm4(Q)
    if not np.all((N > 0.0) & np.isfinite(N)):
        raise ValueError("a zero or non-finite quaternion in the batch is no rotation")
    Q = Q / N[..., None]
    S = 2.0 / inner(Q, Q)
    w, x, y, z = Q[..., 0], Q[..., 1], Q[..., 2], Q[..., 3]
    xs, ys, zs = x * S, y * S, z * S
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    M = np.empty((*Q.shape[:-1], 3, 3))
    M[..., 0, 0] = 1.0 - (yy + zz)
    M[..., 0, 1] = xy - wz
    M[..., 0, 2] = xz + wy
    M[..., 1, 0] = xy + wz
    M[..., 1, 1] = 1.0 - (xx + zz)
    M[..., 1, 2] = yz - wx
    M[..., 2, 0] = xz - wy
    M[..., 2, 1] = yz + wx
    M[..., 2, 2] = 1.0 - (xx + yy)
    return M


@overload
def from_matrix(m: MatIn) -> Quat: ...
@overload
def from_matrix(m: Array) -> Array: ...
def from_matrix(m: Array | MatIn) -> Quat | Array:
    """The canonical unit quaternion of a 3x3 rotation matrix (Shepperd / Markley).

    Of the four candidate quaternions (one built around each of ``1 + trace`` and the three diagonal
    entries) the one with the largest pivot is used, so no square root or division of a small number
    happens: exact to rounding for every proper rotation, including 180 degree turns (trace = -1).
    A matrix slightly off orthogonal gives the quaternion of a nearby rotation (the result is
    normalized). A singular, improper (det <= 0) or non-finite matrix raises ``ValueError``.
    """
    if not isinstance(m, np.ndarray):
        if len(m) != 3 or any(len(row) != 3 for row in m):
            raise ValueError("expected a 3x3 matrix (3 rows of 3 numbers)")
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
        det = m00 * (m11 * m22 - m12 * m21) - m01 * (m10 * m22 - m12 * m20) + m02 * (m10 * m21 - m11 * m20)
        if not (det > 0.0) or det == math.inf:
            raise ValueError(f"not a proper rotation matrix (determinant {det})")
        trace = m00 + m11 + m22
        if trace >= m00 and trace >= m11 and trace >= m22:
            w, x, y, z = 1.0 + trace, m21 - m12, m02 - m20, m10 - m01
        elif m00 >= m11 and m00 >= m22:
            w, x, y, z = m21 - m12, 1.0 + m00 - m11 - m22, m01 + m10, m02 + m20
        elif m11 >= m22:
            w, x, y, z = m02 - m20, m01 + m10, 1.0 + m11 - m00 - m22, m12 + m21
        else:
            w, x, y, z = m10 - m01, m02 + m20, m12 + m21, 1.0 + m22 - m00 - m11
        n = math.hypot(w, x, y, z)
        return canonical((w / n, x / n, y / n, z / n))
    return _from_matrix_batch(_mat_batch(m, 3))


def _from_matrix_batch(M: Array) -> Array:
    det = np.linalg.det(M) if M.size else np.zeros(M.shape[:-2])
    if not np.all((det > 0.0) & np.isfinite(det)):
        raise ValueError("not a proper rotation matrix (determinant <= 0 or non-finite) in the batch")
    m00, m01, m02 = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    m10, m11, m12 = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    m20, m21, m22 = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    trace = m00 + m11 + m22
    # candidates[..., c, :] is the (unnormalized) quaternion built around pivot c
    candidates = np.stack(
        (
            np.stack((1.0 + trace, m21 - m12, m02 - m20, m10 - m01), axis=-1),
            np.stack((m21 - m12, 1.0 + m00 - m11 - m22, m01 + m10, m02 + m20), axis=-1),
            np.stack((m02 - m20, m01 + m10, 1.0 + m11 - m00 - m22, m12 + m21), axis=-1),
            np.stack((m10 - m01, m02 + m20, m12 + m21, 1.0 + m22 - m00 - m11), axis=-1),
        ),
        axis=-2,
    )
    # the same tie-breaking as the scalar path: first maximum of (trace, m00, m11, m22)
    choice = np.argmax(np.stack((trace, m00, m11, m22), axis=-1), axis=-1)
    Q = np.take_along_axis(candidates, choice[..., None, None], axis=-2)[..., 0, :]
    Q = Q / np.linalg.norm(Q, axis=-1, keepdims=True)
    result: Array = canonical(Q)
    return result


# --------------------------------------------------------------------------------------------------
# 4x4 homogeneous matrices and rigid transforms


@overload
def to_matrix4(q: QuatIn) -> Mat4: ...
@overload
def to_matrix4(q: Array) -> Array: ...
def to_matrix4(q: Array | QuatIn) -> Mat4 | Array:
    """Gortler's 4x4 matrix ``M^q``: the rotation of ``q`` in the upper-left block, no translation."""
    if not isinstance(q, np.ndarray):
        return make_transform(q, (0.0, 0.0, 0.0))
    Q = as_quats(q)
    return _make_transform_batch(Q, np.zeros((*Q.shape[:-1], 3)))


def _check_bottom_row(r: Sequence[float]) -> None:
    if len(r) != 4 or not (
        abs(r[0]) <= HOMOGENEOUS_TOL
        and abs(r[1]) <= HOMOGENEOUS_TOL
        and abs(r[2]) <= HOMOGENEOUS_TOL
        and abs(r[3] - 1.0) <= HOMOGENEOUS_TOL
    ):
        raise ValueError(f"not a rigid transform: bottom row {tuple(r)!r} is not (0, 0, 0, 1)")


def _check_bottom_row_batch(T: Array) -> None:
    if not np.all(np.abs(T[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])) <= HOMOGENEOUS_TOL):
        raise ValueError("not a rigid transform: a bottom row in the batch is not (0, 0, 0, 1)")


def _check_4x4(T: MatIn) -> None:
    if len(T) != 4 or any(len(row) != 4 for row in T):
        raise ValueError("expected a 4x4 matrix (4 rows of 4 numbers)")


@overload
def from_matrix4(m: MatIn) -> Quat: ...
@overload
def from_matrix4(m: Array) -> Array: ...
def from_matrix4(m: Array | MatIn) -> Quat | Array:
    """Inverse of :func:`to_matrix4`: the canonical quaternion of a 4x4 pure rotation ``M^q``.

    The bottom row must be ``(0, 0, 0, 1)`` and the translation column zero (both within
    ``HOMOGENEOUS_TOL``); a transform with a translation raises ``ValueError`` (use
    :func:`split_transform` for those).
    """
    if not isinstance(m, np.ndarray):
        _check_4x4(m)
        _check_bottom_row(m[3])
        t = (m[0][3], m[1][3], m[2][3])
        if not all(abs(c) <= HOMOGENEOUS_TOL for c in t):
            raise ValueError(f"not a pure rotation: translation {t!r} is not zero (use split_transform)")
        return from_matrix((m[0][:3], m[1][:3], m[2][:3]))
    T = _mat_batch(m, 4)
    _check_bottom_row_batch(T)
    if not np.all(np.abs(T[..., :3, 3]) <= HOMOGENEOUS_TOL):
        raise ValueError("not a pure rotation: a translation in the batch is not zero (use split_transform)")
    return _from_matrix_batch(T[..., :3, :3])


@overload
def make_transform(q: QuatIn, t: VecIn) -> Mat4: ...
@overload
def make_transform(q: Array, t: Array | VecIn) -> Array: ...
@overload
def make_transform(q: QuatIn, t: Array) -> Array: ...
def make_transform(q: Array | QuatIn, t: Array | VecIn) -> Mat4 | Array:
    """The 4x4 rigid-body transform ``[[R(q), t], [0, 0, 0, 1]]``: ``p -> R(q) p + t``.

    (Gortler's RBT ``T R``: rotate first, then translate.)
    """
    if not isinstance(q, np.ndarray) and not isinstance(t, np.ndarray):
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = to_matrix(q)
        tx, ty, tz = t
        return (
            (r00, r01, r02, float(tx)),
            (r10, r11, r12, float(ty)),
            (r20, r21, r22, float(tz)),
            (0.0, 0.0, 0.0, 1.0),
        )
    Q = as_quats(q)
    P = as_vecs(t, "translations")
    shape = np.broadcast_shapes(Q.shape[:-1], P.shape[:-1])
    return _make_transform_batch(np.broadcast_to(Q, (*shape, 4)), np.broadcast_to(P, (*shape, 3)))


def _make_transform_batch(Q: Array, P: Array) -> Array:
    T = np.zeros((*Q.shape[:-1], 4, 4))
    T[..., :3, :3] = _to_matrix_batch(Q)
    T[..., :3, 3] = P
    T[..., 3, 3] = 1.0
    return T


@overload
def split_transform(T: MatIn) -> tuple[Quat, Vec3]: ...
@overload
def split_transform(T: Array) -> tuple[Array, Array]: ...
def split_transform(T: Array | MatIn) -> tuple[Quat, Vec3] | tuple[Array, Array]:
    """Inverse of :func:`make_transform`: ``(q, t)`` with ``q`` canonical.

    The bottom row must be ``(0, 0, 0, 1)`` within ``HOMOGENEOUS_TOL`` and the upper-left block a proper
    rotation, else ``ValueError``.
    """
    if not isinstance(T, np.ndarray):
        _check_4x4(T)
        _check_bottom_row(T[3])
        q = from_matrix((T[0][:3], T[1][:3], T[2][:3]))
        return q, (float(T[0][3]), float(T[1][3]), float(T[2][3]))
    A = _mat_batch(T, 4)
    _check_bottom_row_batch(A)
    return _from_matrix_batch(A[..., :3, :3]), A[..., :3, 3].copy()


# --------------------------------------------------------------------------------------------------
# axis-angle


@overload
def from_axis_angle(axis: VecIn, angle: float) -> Quat: ...
@overload
def from_axis_angle(axis: Array, angle: float | Array) -> Array: ...
@overload
def from_axis_angle(axis: VecIn, angle: Array) -> Array: ...
def from_axis_angle(axis: Array | VecIn, angle: float | Array) -> Quat | Array:
    """``(cos(angle/2), sin(angle/2) n)`` with ``n = axis/|axis|``: the rotation by ``angle`` (right hand).

    Any real angle is accepted and the result is *not* sign-canonicalized (an angle in ``(pi, 3 pi)``
    gives ``w < 0``), so a continuous angle gives a continuous quaternion. A zero axis raises
    ``ValueError``.
    """
    if not isinstance(axis, np.ndarray) and not isinstance(angle, np.ndarray):
        x, y, z = _unit_axis(axis)
        h = 0.5 * angle
        s = _sin(h)
        return (_cos(h), s * x, s * y, s * z)
    N = _unit_axis_batch(as_vecs(axis, "axes"))
    H = 0.5 * np.asarray(angle, dtype=np.float64)
    N, H = np.broadcast_arrays(N, H[..., None])
    return np.concatenate((np.cos(H[..., :1]), np.sin(H) * N), axis=-1)


@overload
def to_axis_angle(q: QuatIn) -> tuple[Vec3, float]: ...
@overload
def to_axis_angle(q: Array) -> tuple[Array, Array]: ...
def to_axis_angle(q: Array | QuatIn) -> tuple[Vec3, float] | tuple[Array, Array]:
    """``(axis, angle)`` with ``angle = 2 atan2(|v|, |w|)`` in ``[0, pi]`` and ``axis`` unit.

    The sign is canonicalized first (the short way). The identity gives axis ``+x`` and angle 0. At
    exactly pi both axes are valid; the one of the canonical quaternion is returned. Zero raises
    ``ValueError``.
    """
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        r = math.hypot(x, y, z)
        if not (r > 0.0 or w != 0.0):
            raise ValueError(f"the zero quaternion {tuple(q)!r} is no rotation")
        if r == 0.0:
            return (1.0, 0.0, 0.0), 0.0
        cw, cx, cy, cz = canonical((w, x, y, z))
        theta = 2.0 * _atan2(r, cw)
        if r < _TINY:  # subnormal range: scale up exactly (a power of two) before dividing
            cx, cy, cz = cx * _HUGE_POW2, cy * _HUGE_POW2, cz * _HUGE_POW2
            r = math.hypot(cx, cy, cz)
        return (cx / r, cy / r, cz / r), theta
    Q = _canonical_nonzero(as_quats(q))
    V = Q[..., 1:]
    R = norm3(V)
    angle: Array = 2.0 * np.arctan2(R, Q[..., 0])
    tiny = R < _TINY
    if np.any(tiny):  # subnormal range: scale up exactly (a power of two) before dividing
        V = np.where(tiny[..., None], V * _HUGE_POW2, V)
        R = norm3(V)
    has_axis = R > 0.0
    axis: Array = np.where(
        has_axis[..., None], V / np.where(has_axis, R, 1.0)[..., None], np.array([1.0, 0.0, 0.0])
    )
    return axis, angle


def _canonical_nonzero(Q: Array) -> Array:
    if not np.all(np.any(Q != 0.0, axis=-1)):
        raise ValueError("the zero quaternion is no rotation (batch)")
    result: Array = canonical(Q)
    return result


@overload
def axis_angle_matrix(axis: VecIn, angle: float) -> Mat3: ...
@overload
def axis_angle_matrix(axis: Array, angle: float | Array) -> Array: ...
@overload
def axis_angle_matrix(axis: VecIn, angle: Array) -> Array: ...
def axis_angle_matrix(axis: Array | VecIn, angle: float | Array) -> Mat3 | Array:
    """Rodrigues: ``R = I + sin(a) K + (1 - cos(a)) K^2`` with ``K`` the cross-product matrix of the unit
    axis. ``1 - cos(a)`` is evaluated as ``2 sin^2(a/2)`` (no cancellation for small angles). Equals
    ``to_matrix(from_axis_angle(axis, angle))``.
    """
    if not isinstance(axis, np.ndarray) and not isinstance(angle, np.ndarray):
        x, y, z = _unit_axis(axis)
        s = _sin(angle)
        h = _sin(0.5 * angle)
        c1 = 2.0 * h * h
        xy, xz, yz = c1 * x * y, c1 * x * z, c1 * y * z
        sx, sy, sz = s * x, s * y, s * z
        return (
            (1.0 - c1 * (y * y + z * z), xy - sz, xz + sy),
            (xy + sz, 1.0 - c1 * (x * x + z * z), yz - sx),
            (xz - sy, yz + sx, 1.0 - c1 * (x * x + y * y)),
        )
    N = _unit_axis_batch(as_vecs(axis, "axes"))
    A = np.asarray(angle, dtype=np.float64)
    N, A = np.broadcast_arrays(N, A[..., None])
    A = A[..., 0]
    S = np.sin(A)
    Hs = np.sin(0.5 * A)
    C1 = 2.0 * Hs * Hs
    X, Y, Z = N[..., 0], N[..., 1], N[..., 2]
    M = np.empty((*A.shape, 3, 3))
    M[..., 0, 0] = 1.0 - C1 * (Y * Y + Z * Z)
    M[..., 0, 1] = C1 * X * Y - S * Z
    M[..., 0, 2] = C1 * X * Z + S * Y
    M[..., 1, 0] = C1 * X * Y + S * Z
    M[..., 1, 1] = 1.0 - C1 * (X * X + Z * Z)
    M[..., 1, 2] = C1 * Y * Z - S * X
    M[..., 2, 0] = C1 * X * Z - S * Y
    M[..., 2, 1] = C1 * Y * Z + S * X
    M[..., 2, 2] = 1.0 - C1 * (X * X + Y * Y)
    return M


@overload
def rotation_about_axis_through_point(axis: VecIn, angle: float, point: VecIn) -> Mat4: ...
@overload
def rotation_about_axis_through_point(axis: Array | VecIn, angle: float | Array, point: Array) -> Array: ...
@overload
def rotation_about_axis_through_point(axis: Array, angle: float | Array, point: Array | VecIn) -> Array: ...
@overload
def rotation_about_axis_through_point(axis: VecIn, angle: Array, point: Array | VecIn) -> Array: ...
def rotation_about_axis_through_point(
    axis: Array | VecIn, angle: float | Array, point: Array | VecIn
) -> Mat4 | Array:
    """The 4x4 rotation by ``angle`` about the line through ``point`` along ``axis``:
    ``T(p0) R T(-p0) = [[R, p0 - R p0], [0, 0, 0, 1]]``. Points on the line stay fixed.
    """
    if (
        not isinstance(axis, np.ndarray)
        and not isinstance(angle, np.ndarray)
        and not isinstance(point, np.ndarray)
    ):
        R = axis_angle_matrix(axis, angle)
        px, py, pz = point
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        return (
            (r00, r01, r02, px - (r00 * px + r01 * py + r02 * pz)),
            (r10, r11, r12, py - (r10 * px + r11 * py + r12 * pz)),
            (r20, r21, r22, pz - (r20 * px + r21 * py + r22 * pz)),
            (0.0, 0.0, 0.0, 1.0),
        )
    Rb = axis_angle_matrix(as_vecs(axis, "axes"), np.asarray(angle, dtype=np.float64))
    P = as_vecs(point, "points")
    shape = np.broadcast_shapes(Rb.shape[:-2], P.shape[:-1])
    Rb = np.broadcast_to(Rb, (*shape, 3, 3))
    P = np.broadcast_to(P, (*shape, 3))
    T = np.zeros((*shape, 4, 4))
    T[..., :3, :3] = Rb
    T[..., :3, 3] = P - np.einsum("...ij,...j->...i", Rb, P)
    T[..., 3, 3] = 1.0
    return T


# --------------------------------------------------------------------------------------------------
# rotation vectors (scipy's ``as_rotvec`` / ``from_rotvec``: axis * angle, angle in [0, pi])


@overload
def from_rotvec(v: VecIn) -> Quat: ...
@overload
def from_rotvec(v: Array) -> Array: ...
def from_rotvec(v: Array | VecIn) -> Quat | Array:
    """The rotation by ``|v|`` about ``v/|v|`` (``v = 0``: the identity). Not sign-canonicalized, like
    :func:`from_axis_angle`; accurate for tiny vectors (``sin(|v|/2)/|v|`` needs no series)."""
    if not isinstance(v, np.ndarray):
        x, y, z = v
        theta = math.hypot(x, y, z)
        s = _sin(0.5 * theta) / theta if theta > 0.0 else 0.5
        return (_cos(0.5 * theta), s * x, s * y, s * z)
    V = as_vecs(v, "rotation vectors")
    TH = norm3(V)
    nz = TH > 0.0
    S = np.where(nz, np.sin(0.5 * TH) / np.where(nz, TH, 1.0), 0.5)
    return np.concatenate((np.cos(0.5 * TH)[..., None], S[..., None] * V), axis=-1)


@overload
def to_rotvec(q: QuatIn) -> Vec3: ...
@overload
def to_rotvec(q: Array) -> Array: ...
def to_rotvec(q: Array | QuatIn) -> Vec3 | Array:
    """``angle * axis`` of the canonical ``q`` (``|result|`` in ``[0, pi]``). Zero raises ``ValueError``."""
    if not isinstance(q, np.ndarray):
        w, x, y, z = q
        r = math.hypot(x, y, z)
        if r == 0.0:
            if w == 0.0:
                raise ValueError(f"the zero quaternion {tuple(q)!r} is no rotation")
            return (0.0, 0.0, 0.0)
        cw, cx, cy, cz = canonical((w, x, y, z))
        angle = 2.0 * _atan2(r, cw)
        v = (angle * (cx / r), angle * (cy / r), angle * (cz / r))
        n = math.hypot(*v)
        if n > math.pi:  # a half turn whose axis rounded to a length of 1 + 1 ulp: back onto the bound
            k = math.pi / n
            v = (v[0] * k, v[1] * k, v[2] * k)
        return v
    Q = _canonical_nonzero(as_quats(q))
    V = Q[..., 1:]
    R = norm3(V)
    nz = R > 0.0
    U = V / np.where(nz, R, 1.0)[..., None]
    result: Array = (2.0 * np.arctan2(R, Q[..., 0]))[..., None] * U
    N = norm3(result)
    over = math.pi < N
    if np.any(over):
        result = result * np.where(over, math.pi / np.where(over, N, 1.0), 1.0)[..., None]
    return result
