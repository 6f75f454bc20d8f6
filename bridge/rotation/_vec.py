"""Private helpers shared by the rotation modules (not public API).

Shape checks for batches, overflow-safe norms, dot and cross products on ``(..., 3)`` / ``(..., 4)``
arrays, the Hamilton product on arrays, and unit vectors / quaternions on the scalar path. Each one is
the single copy of code the modules used to repeat; results are bit for bit what those copies gave.
Pure: no I/O, no clock, no logging.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array: TypeAlias = NDArray[np.float64]
Quat: TypeAlias = tuple[float, float, float, float]
Vec3: TypeAlias = tuple[float, float, float]

_hypot = math.hypot
_INF = math.inf


# --------------------------------------------------------------------------------------------------
# batch path


def as_quats(q: ArrayLike) -> Array:
    """``q`` as a float64 array of shape ``(..., 4)``; any other shape raises ``ValueError``."""
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1:] != (4,):
        raise ValueError(f"expected quaternions of shape (..., 4), got {a.shape}")
    return a


def as_vecs(v: ArrayLike, what: str = "vectors") -> Array:
    """``v`` as a float64 array of shape ``(..., 3)``; another shape raises ``ValueError`` naming ``what``."""
    a = np.asarray(v, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"expected {what} of shape (..., 3), got {a.shape}")
    return a


def norm3(V: Array) -> Array:
    """``|v|`` over the last axis of ``(..., 3)`` by a hypot chain (no under/overflow of the squares)."""
    result: Array = np.hypot(np.hypot(V[..., 0], V[..., 1]), V[..., 2])
    return result


def norm4(Q: Array) -> Array:
    """``|q|`` over the last axis of ``(..., 4)`` by a hypot chain (no under/overflow of the squares)."""
    result: Array = np.hypot(np.hypot(Q[..., 0], Q[..., 1]), np.hypot(Q[..., 2], Q[..., 3]))
    return result


def inner(A: Array, B: Array) -> Array:
    """Dot product over the last axis (``einsum``; broadcasts)."""
    result: Array = np.einsum("...i,...i->...", A, B)
    return result


def cross(a: Array, b: Array) -> Array:
    """Cross product of ``(..., 3)`` arrays, broadcasting (``np.cross`` is slow on small batches)."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx), axis=-1)


def mul(A: Array, B: Array) -> Array:
    """Hamilton product ``A * B`` of ``(..., 4)`` arrays, broadcasting."""
    aw, ax, ay, az = A[..., 0], A[..., 1], A[..., 2], A[..., 3]
    bw, bx, by, bz = B[..., 0], B[..., 1], B[..., 2], B[..., 3]
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=-1,
    )


def unit3_batch(V: Array, message: str) -> Array:
    """``V / |V|`` over the last axis; a zero or non-finite norm raises ``ValueError(message)``."""
    N = norm3(V)
    if not np.all((N > 0.0) & np.isfinite(N)):
        raise ValueError(message)
    result: Array = V / N[..., None]
    return result


# --------------------------------------------------------------------------------------------------
# scalar path (plain floats)


def mul4(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product ``a * b`` of two quaternions as plain floats (``quaternion.multiply`` inlines the
    same expression on its scalar path to spare the tick a call)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def unit4(q: Sequence[float]) -> Quat:
    """``q / |q|`` (``math.hypot`` norm). A zero or non-finite norm raises ``ValueError``."""
    w, x, y, z = q
    n = _hypot(w, x, y, z)
    if not (n > 0.0) or n == _INF:
        raise ValueError(f"cannot normalize quaternion {tuple(q)!r} (norm {n})")
    return (w / n, x / n, y / n, z / n)


def unit3(v: Sequence[float], what: str) -> Vec3:
    """``v / |v|`` (``math.hypot`` norm); a zero or non-finite norm raises ``ValueError`` naming ``what``."""
    x, y, z = v
    n = _hypot(x, y, z)
    if not (n > 0.0) or n == _INF:
        raise ValueError(f"{what} must be a non-zero finite vector, got {tuple(v)!r}")
    return (x / n, y / n, z / n)
