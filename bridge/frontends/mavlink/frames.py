"""MAVLink's gimbal frame and the project's.

MAVLink's Gimbal Protocol v2 gives attitudes in FRD (x forward, y right, z down) relative to the
vehicle -- for this rig, relative to its fixed base; there is no earth frame. Yaw is positive to the
RIGHT (clockwise seen from above), pitch positive up, roll positive rolling right. The project's frame
is FLU (x forward, y left, z up) with pan positive to the LEFT. So::

    pan = -yaw        tilt = pitch        roll = roll

The quaternion (w, x, y, z) of an attitude is ``Rz(yaw) * Ry(pitch) * Rx(roll)`` in FRD (MAVLink's
Euler 3-2-1), which is the project's FLU quaternion ``Rz(pan) * Ry(-tilt) * Rx(roll)`` conjugated by the
half turn about x that maps FLU to FRD: ``(w, x, y, z)_FRD = (w, x, -y, -z)_FLU``. Angles are read
back from the camera's forward vector, as the project reads pan and tilt (a roll the gimbal cannot show
does not disturb them).

Angular velocity in GIMBAL_DEVICE_ATTITUDE_STATUS is the camera's angular velocity vector in the
vehicle (base) FRD frame: ``yaw_rate * z + pitch_rate * (the pitch axis, turned by the yaw) + roll_rate
* (the forward axis)``. In the setpoints (GIMBAL_MANAGER_SET_ATTITUDE's ``angular_velocity_y/z``,
SET_PITCHYAW's rates, DO_GIMBAL_MANAGER_PITCHYAW's params) a rate is a pitch or yaw rate, as the
autopilots read them.

Pure math, radians.
"""

from __future__ import annotations

import math

__all__ = [
    "Quaternion",
    "angular_velocity_frd",
    "pan_tilt_from_quaternion",
    "quaternion_from_pan_tilt",
]

Quaternion = tuple[float, float, float, float]


def _mul(a: Quaternion, b: Quaternion) -> Quaternion:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quaternion_from_pan_tilt(pan: float, tilt: float, roll: float = 0.0) -> Quaternion:
    """The FRD attitude quaternion ``Rz(yaw) Ry(pitch) Rx(roll)`` of a project pan/tilt/roll (rad)."""
    yaw, pitch = -pan, tilt
    qz = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    qy = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
    qx = (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)
    return _mul(_mul(qz, qy), qx)


def pan_tilt_from_quaternion(q: Quaternion) -> tuple[float, float] | None:
    """The project (pan, tilt) in rad that an FRD attitude quaternion points the camera at, from its
    forward vector ``q * (1, 0, 0)``; ``None`` for a quaternion that is not finite or has no length
    (it is normalised first)."""
    if not all(math.isfinite(c) for c in q):
        return None
    n = math.sqrt(math.fsum(c * c for c in q))
    if not n > 1e-9 or not math.isfinite(n):
        return None
    w, x, y, z = (c / n for c in q)
    # forward vector in FRD: first column of the rotation matrix
    fx = 1.0 - 2.0 * (y * y + z * z)
    fy = 2.0 * (x * y + w * z)
    fz = 2.0 * (x * z - w * y)
    yaw = math.atan2(fy, fx)
    pitch = math.atan2(-fz, math.hypot(fx, fy))
    return -yaw, pitch


def angular_velocity_frd(
    pan: float, pan_rate: float, tilt: float, tilt_rate: float, roll_rate: float = 0.0
) -> tuple[float, float, float]:
    """The camera's angular velocity (rad/s) in the base's FRD frame at pan/tilt (rad) turning at
    pan_rate/tilt_rate/roll_rate (rad/s)."""
    yaw, yaw_rate, pitch = -pan, -pan_rate, tilt
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    # pitch axis after the yaw: Rz(yaw) * (0, 1, 0); forward axis: Rz(yaw) Ry(pitch) * (1, 0, 0)
    wx = tilt_rate * -sy + roll_rate * cy * cp
    wy = tilt_rate * cy + roll_rate * sy * cp
    wz = yaw_rate + roll_rate * -sp
    return wx, wy, wz
