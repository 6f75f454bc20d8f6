"""Virtual balls: viewport normalization, projection onto the ball, Shoemake's arcball, the lecture's
trackball, constraint axes, and the fixed map from the eye frame to our camera frame.

Ball units: origin at the ball centre, x to the screen right, y to the screen *up* (pixel y, which grows
downward, is flipped), z toward the viewer; the ball radius is 1. This is the *eye frame* (what the camera
sees: screen right = camera right, screen up = camera up). A rotation formed here is turned into a
camera-frame rotation by :func:`eye_to_camera` (a fixed change of axes) and, with the design's default feel
(the camera turns toward the cursor), by :func:`camera_delta`, to be applied on the camera side:
``q_new = q * camera_delta(q_eye)``.

Mappings (gain = rotation for a centre-to-rim drag; see ``docs/rotation-balls.md``):

- ``arcball(p0, p1)`` (Shoemake): ``[u0 . u1, u0 x u1]`` on the unit vectors: twice the arc angle, path
  independent (the products telescope). Centre to rim: 180 deg; on the Bell sheet at distance 1: 126.87 deg.
- ``trackball(p0, p1)`` (Gortler's single angle): the arc angle about ``u0 x u1``: the surface point under
  the cursor follows the cursor, path dependent. Centre to rim: 90 deg; on the Bell sheet: 63.43 deg.

Scalar tuples on the per-event path (plain ``math``), numpy batches ``(..., 2|3)`` where natural. Pure: no
I/O, no clock, no logging.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import overload

import numpy as np

from bridge.rotation._vec import as_quats, as_vecs, cross, inner, norm3, unit3, unit3_batch
from bridge.rotation.quaternion import Array, Quat, QuatIn, Vec3

__all__ = [
    "EYE_TO_CAMERA",
    "EYE_TO_CAMERA_MATRIX",
    "arcball",
    "camera_delta",
    "constrain_to_axis",
    "eye_to_camera",
    "nearest_constraint_axis",
    "project_bell",
    "project_sphere",
    "trackball",
    "viewport_to_ball",
]

EYE_TO_CAMERA_MATRIX: tuple[Vec3, Vec3, Vec3] = (
    (0.0, 0.0, -1.0),
    (-1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
)
"""``v_camera = M v_eye``: eye x (screen right) -> camera -y (right), eye y (screen up) -> camera +z (up),
eye z (toward the viewer) -> camera -x (backward). A proper rotation (det +1)."""

EYE_TO_CAMERA: Quat = (0.5, 0.5, -0.5, -0.5)
"""The unit quaternion of ``EYE_TO_CAMERA_MATRIX`` (120 deg about (1, -1, -1)/sqrt 3); a rotation
``q_eye`` becomes ``EYE_TO_CAMERA * q_eye * conj(EYE_TO_CAMERA)`` in the camera frame."""

_sqrt = math.sqrt
_hypot = math.hypot


_unit = unit3


def _unit_batch(V: Array | Sequence[float], what: str) -> Array:
    return unit3_batch(as_vecs(V, what), f"{what} must be non-zero finite vectors")


# --- viewport -------------------------------------------------------------------------------------------


@overload
def viewport_to_ball(
    px: float, py: float, width: float, height: float, radius: float = 1.0
) -> tuple[float, float]: ...
@overload
def viewport_to_ball(
    px: Array, py: Array | float, width: float, height: float, radius: float = 1.0
) -> tuple[Array, Array]: ...
@overload
def viewport_to_ball(
    px: float, py: Array, width: float, height: float, radius: float = 1.0
) -> tuple[Array, Array]: ...
def viewport_to_ball(
    px: Array | float, py: Array | float, width: float, height: float, radius: float = 1.0
) -> tuple[float, float] | tuple[Array, Array]:
    """Pixel ``(px, py)`` of a ``width x height`` viewport (y down) -> ball units ``(x, y)`` (y up).

    The viewport spans ``[0, width] x [0, height]`` (pass ``px + 0.5`` for the centre of an integer pixel);
    its centre maps to ``(0, 0)``. The scale is isotropic: the ball radius is ``radius * min(width,
    height) / 2`` pixels (``radius = 1``: the ball touches the shorter sides; Shoemake's demo used 0.75),
    so the ball is a circle on any aspect ratio. Non-positive sizes raise ``ValueError``.
    """
    for name, value in (("width", width), ("height", height), ("radius", radius)):
        if not (value > 0.0) or value == math.inf:
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    s = 0.5 * radius * min(width, height)
    if not isinstance(px, np.ndarray) and not isinstance(py, np.ndarray):
        return ((px - 0.5 * width) / s, (0.5 * height - py) / s)
    X = (np.asarray(px, dtype=np.float64) - 0.5 * width) / s
    Y = (0.5 * height - np.asarray(py, dtype=np.float64)) / s
    return (X, Y)


# --- projection onto the ball ---------------------------------------------------------------------------


@overload
def project_sphere(x: float, y: float) -> Vec3: ...
@overload
def project_sphere(x: Array, y: Array | float) -> Array: ...
@overload
def project_sphere(x: float, y: Array) -> Array: ...
def project_sphere(x: Array | float, y: Array | float) -> Vec3 | Array:
    """Shoemake's ``MouseOnSphere``: the unit sphere point over ``(x, y)``; outside the ball the rim point
    ``(x, y) / |(x, y)|, z = 0`` (dragging there rolls about the view axis). Always a unit vector."""
    if not isinstance(x, np.ndarray) and not isinstance(y, np.ndarray):
        d2 = x * x + y * y
        if d2 > 1.0:
            d = _sqrt(d2)
            return (x / d, y / d, 0.0)
        return (x, y, _sqrt(1.0 - d2))
    X, Y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    D2 = X * X + Y * Y
    outside = D2 > 1.0
    S = np.where(outside, 1.0 / np.sqrt(np.where(outside, D2, 1.0)), 1.0)
    Z = np.where(outside, 0.0, np.sqrt(np.maximum(1.0 - D2, 0.0)))
    return np.stack((X * S, Y * S, Z), axis=-1)


@overload
def project_bell(x: float, y: float) -> Vec3: ...
@overload
def project_bell(x: Array, y: Array | float) -> Array: ...
@overload
def project_bell(x: float, y: Array) -> Array: ...
def project_bell(x: Array | float, y: Array | float) -> Vec3 | Array:
    """Bell's projection: the sphere ``z = sqrt(1 - d^2)`` for ``d <= 1/sqrt 2``, beyond it the hyperbolic
    sheet ``z = 1 / (2 d)`` (meets the sphere at 45 deg with the same slope). Not unit off the sphere:
    :func:`arcball` and :func:`trackball` normalize their inputs (which keeps the arcball path
    independent)."""
    if not isinstance(x, np.ndarray) and not isinstance(y, np.ndarray):
        d2 = x * x + y * y
        if d2 <= 0.5:
            return (x, y, _sqrt(1.0 - d2))
        return (x, y, 0.5 / _sqrt(d2))
    X, Y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    D2 = X * X + Y * Y
    sheet = D2 > 0.5
    Z = np.where(sheet, 0.5 / np.sqrt(np.where(sheet, D2, 1.0)), np.sqrt(np.maximum(1.0 - D2, 0.0)))
    return np.stack((X, Y, Z), axis=-1)


# --- rotations from two ball points ---------------------------------------------------------------------


@overload
def arcball(p0: Sequence[float], p1: Sequence[float]) -> Quat: ...
@overload
def arcball(p0: Array | Sequence[float], p1: Array) -> Array: ...
@overload
def arcball(p0: Array, p1: Array | Sequence[float]) -> Array: ...
def arcball(p0: Array | Sequence[float], p1: Array | Sequence[float]) -> Quat | Array:
    """Shoemake's ``Qt_FromBallPoints``: ``q = [u0 . u1, u0 x u1]`` with ``u = p / |p|`` (eye frame).

    The rotation by twice the arc angle from ``u0`` to ``u1`` (``q = u1 u0*`` as pure quaternions), so
    ``arcball(p1, p2) * arcball(p0, p1) == arcball(p0, p2)``: path independent. Use it absolutely within
    a drag, ``q = arcball(p_down, p_now) * q_down`` (eye side). Antipodal points give ``-identity`` (a full
    turn). The result is renormalized. Zero points raise ``ValueError``.
    """
    if not isinstance(p0, np.ndarray) and not isinstance(p1, np.ndarray):
        ax, ay, az = _unit(p0, "ball point p0")
        bx, by, bz = _unit(p1, "ball point p1")
        w = ax * bx + ay * by + az * bz
        x = ay * bz - az * by
        y = az * bx - ax * bz
        z = ax * by - ay * bx
        n = _hypot(w, x, y, z)
        return (w / n, x / n, y / n, z / n)
    A = _unit_batch(p0, "ball points p0")
    B = _unit_batch(p1, "ball points p1")
    A, B = np.broadcast_arrays(A, B)
    W = inner(A, B)
    Q = np.concatenate((W[..., None], cross(A, B)), axis=-1)
    result: Array = Q / np.sqrt(inner(Q, Q))[..., None]
    return result


@overload
def trackball(p0: Sequence[float], p1: Sequence[float]) -> Quat: ...
@overload
def trackball(p0: Array | Sequence[float], p1: Array) -> Array: ...
@overload
def trackball(p0: Array, p1: Array | Sequence[float]) -> Array: ...
def trackball(p0: Array | Sequence[float], p1: Array | Sequence[float]) -> Quat | Array:
    """Gortler's trackball: rotate by ``theta = angle(u0, u1)`` about ``u0 x u1 / |u0 x u1|`` (eye frame).

    Computed as ``normalize(|u0 + u1|^2 / 2, u0 x u1)`` (no trigonometry): ``|u0 + u1|^2 / 2`` is
    ``1 + u0 . u1`` without its cancellation near antipodal points (the sum of two near-opposite
    components is exact; ``1 + u0 . u1`` lost ~1e-16 of a w of ~1e-5, 2e-12 deg of the angle). It
    carries ``u0`` onto ``u1`` (the point under the cursor follows it), is meant to be composed per
    event, ``q = trackball(p_prev, p_now) * q``, and is path dependent. Exactly antipodal points (a jump
    across the rim) turn by 180 deg about the eye z axis when it is normal to ``u0``, else about
    ``u0 x x``. Zero points raise ``ValueError``.
    """
    if not isinstance(p0, np.ndarray) and not isinstance(p1, np.ndarray):
        ax, ay, az = _unit(p0, "ball point p0")
        bx, by, bz = _unit(p1, "ball point p1")
        sx, sy, sz = ax + bx, ay + by, az + bz
        w = 0.5 * (sx * sx + sy * sy + sz * sz)
        x = ay * bz - az * by
        y = az * bx - ax * bz
        z = ax * by - ay * bx
        n = _hypot(w, x, y, z)
        if n == 0.0 or w <= 0.0:
            return _half_turn_normal_to(ax, ay, az)
        return (w / n, x / n, y / n, z / n)
    A = _unit_batch(p0, "ball points p0")
    B = _unit_batch(p1, "ball points p1")
    A, B = np.broadcast_arrays(A, B)
    S = A + B
    W = 0.5 * inner(S, S)
    Q = np.concatenate((W[..., None], cross(A, B)), axis=-1)
    N = np.sqrt(inner(Q, Q))
    bad = (N == 0.0) | (W <= 0.0)
    result: Array = Q / np.where(bad, 1.0, N)[..., None]
    if np.any(bad):
        for idx in zip(*np.nonzero(bad), strict=True):
            result[idx] = _half_turn_normal_to(*(float(c) for c in A[idx]))
    return result


def _half_turn_normal_to(ax: float, ay: float, az: float) -> Quat:
    if abs(az) < 0.5:
        # (0, 0, 1) made normal to u: Gram-Schmidt (exactly (0, 0, 1) for a rim point)
        vx, vy, vz = -az * ax, -az * ay, 1.0 - az * az
    else:
        # u x (1, 0, 0)
        vx, vy, vz = 0.0, az, -ay
    n = _hypot(vx, vy, vz)
    return (0.0, vx / n, vy / n, vz / n)


# --- constraint axes ------------------------------------------------------------------------------------


_TINY = 2.0**-500
_UPSCALE = 2.0**600


@overload
def constrain_to_axis(p: Sequence[float], axis: Sequence[float]) -> Vec3: ...
@overload
def constrain_to_axis(p: Array, axis: Sequence[float] | Array) -> Array: ...
@overload
def constrain_to_axis(p: Sequence[float], axis: Array) -> Array: ...
def constrain_to_axis(p: Array | Sequence[float], axis: Array | Sequence[float]) -> Vec3 | Array:
    """Shoemake's ``ConstrainToAxis``: ``p`` projected onto the plane normal to ``axis``, normalized and
    flipped to ``z >= 0`` (the visible half). Arcballs between constrained points rotate about ``axis``
    only. If ``p`` lies on the axis: ``(1, 0, 0)`` for an axis along z, else ``(-a_y, a_x, 0)/|..|``.
    ``axis`` need not be unit (zero raises ``ValueError``).

    The projection is taken twice (``o -= (a . o) a`` again): once, a point near the axis keeps a
    component along it of a few ulps of ``|p|``, which the normalization magnifies by ``1/|o|``; the
    second pass leaves a few ulps of ``|o|``, so arcballs between constrained points turn about ``axis``
    to a few ulps however close to it the points are. The scalar and batch paths add in the same order.
    """
    if not isinstance(p, np.ndarray) and not isinstance(axis, np.ndarray):
        ax, ay, az = _unit(axis, "constraint axis")
        px, py, pz = p
        d = ax * px + ay * py + az * pz
        ox, oy, oz = px - d * ax, py - d * ay, pz - d * az
        d = ax * ox + ay * oy + az * oz
        ox, oy, oz = ox - d * ax, oy - d * ay, oz - d * az
        n = _hypot(ox, oy, oz)
        if 0.0 < n < _TINY:
            # Subnormal components lose bits in the division: rescale exactly by a power of two first.
            ox, oy, oz = ox * _UPSCALE, oy * _UPSCALE, oz * _UPSCALE
            n = _hypot(ox, oy, oz)
        if n > 0.0:
            if oz < 0.0:
                n = -n
            return (ox / n, oy / n, oz / n)
        h = _hypot(ax, ay)
        if h == 0.0:
            return (1.0, 0.0, 0.0)
        return (-ay / h, ax / h, 0.0)
    A = _unit_batch(axis, "constraint axis")
    P = as_vecs(p, "ball points")
    P, A = np.broadcast_arrays(P, A)
    O = P
    for _ in range(2):
        D = A[..., 0] * O[..., 0] + A[..., 1] * O[..., 1] + A[..., 2] * O[..., 2]  # the scalar path's order
        O = O - D[..., None] * A
    N = norm3(O)  # no underflow, like the scalar path
    tiny = (N > 0.0) & (N < _TINY)
    if np.any(tiny):
        O = np.where(tiny[..., None], O * _UPSCALE, O)
        N = norm3(O)
    N = np.where(O[..., 2] < 0.0, -N, N)
    H = np.hypot(A[..., 0], A[..., 1])
    Hs = np.where(H == 0.0, 1.0, H)
    fallback = np.where(
        (H == 0.0)[..., None],
        np.array([1.0, 0.0, 0.0]),
        np.stack((-A[..., 1] / Hs, A[..., 0] / Hs, np.zeros_like(H)), axis=-1),
    )
    ok = N != 0.0
    result: Array = np.where(ok[..., None], O / np.where(ok, N, 1.0)[..., None], fallback)
    return result


def nearest_constraint_axis(p: Sequence[float], axes: Sequence[Sequence[float]]) -> int:
    """Shoemake's ``NearestConstraintAxis``: the index of the axis whose constrained point is closest to
    ``p`` (largest dot product; ties: the first). Choose it while not dragging. Empty ``axes`` raise."""
    if len(axes) == 0:
        raise ValueError("nearest_constraint_axis needs at least one axis")
    px, py, pz = p
    best = -math.inf
    nearest = 0
    for i, axis in enumerate(axes):
        cx, cy, cz = constrain_to_axis(p, axis)
        d = cx * px + cy * py + cz * pz
        if d > best:
            best = d
            nearest = i
    return nearest


# --- eye frame -> camera frame --------------------------------------------------------------------------


@overload
def eye_to_camera(q_eye: QuatIn) -> Quat: ...
@overload
def eye_to_camera(q_eye: Array) -> Array: ...
def eye_to_camera(q_eye: Array | QuatIn) -> Quat | Array:
    """An eye-frame rotation expressed in the camera frame: ``EYE_TO_CAMERA * q * conj(EYE_TO_CAMERA)``.

    The same angle about the axis ``M v`` (``M = EYE_TO_CAMERA_MATRIX``): ``(w, x, y, z) -> (w, -z, -x,
    y)``, a signed permutation, so it is exact. Applied on the camera side (``q_new = q * eye_to_camera(
    q_eye)``) it turns the camera the way the arcball turns the *object*: that is "grab the world" (drag
    right, the scene follows the cursor, the camera pans left). The default feel is :func:`camera_delta`.
    """
    if not isinstance(q_eye, np.ndarray):
        w, x, y, z = q_eye
        return (w, -z, -x, y)
    Q = as_quats(q_eye)
    return np.stack((Q[..., 0], -Q[..., 3], -Q[..., 1], Q[..., 2]), axis=-1)


@overload
def camera_delta(q_eye: QuatIn, *, grab_world: bool = False) -> Quat: ...
@overload
def camera_delta(q_eye: Array, *, grab_world: bool = False) -> Array: ...
def camera_delta(q_eye: Array | QuatIn, *, grab_world: bool = False) -> Quat | Array:
    """The camera-side increment for an eye-frame ball rotation: ``q_new = q * camera_delta(q_eye)``.

    Default feel (design): the camera turns toward the cursor: cursor right -> pans right, cursor up ->
    tilts up. That is the inverse of the ball rotation, ``conj(eye_to_camera(q_eye)) = (w, z, x, -y)``.
    ``grab_world=True`` gives :func:`eye_to_camera` itself (the scene follows the cursor). Inverting
    keeps the arcball's telescoping: ``q0 * d(p0, p1) * d(p1, p2) == q0 * d(p0, p2)``.
    """
    if grab_world:
        return eye_to_camera(q_eye)
    if not isinstance(q_eye, np.ndarray):
        w, x, y, z = q_eye
        return (w, z, x, -y)
    Q = as_quats(q_eye)
    return np.stack((Q[..., 0], Q[..., 3], Q[..., 1], -Q[..., 2]), axis=-1)
