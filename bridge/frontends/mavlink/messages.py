"""The MAVLink messages the rig sends, built with pymavlink's generated ``common`` dialect (MAVLink 2)
from plain values: HEARTBEAT, GIMBAL_MANAGER_INFORMATION (280), GIMBAL_MANAGER_STATUS (281),
GIMBAL_DEVICE_INFORMATION (283), GIMBAL_DEVICE_ATTITUDE_STATUS (285), COMMAND_ACK (77) and, on request,
SYS_STATUS (1) with the link's error counters.

The rig is ONE component that is both gimbal manager and gimbal device, so ``gimbal_device_id`` is 1
in every message (MAVLink: 1-6 where manager and device share a component). Limits are radians in
MAVLink's FRD: ``pitch_min/max`` are the tilt limits, ``yaw_min = -(pan max)`` and
``yaw_max = -(pan min)``, roll the roll joint's (0 and 0 on a pan-tilt: it cannot roll).

pymavlink is an optional extra (``uv sync --extra mavlink``); :func:`dialect` says how to install it
when it is missing. Building a message is pure; packing it (``msg.pack(mav)``) needs a
``MAVLink(None, srcSystem, srcComponent)`` object and no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from bridge.errors import InputError
from bridge.frontends.mavlink.frames import angular_velocity_frd, quaternion_from_pan_tilt
from bridge.frontends.steering import Limits, Pose

__all__ = [
    "DEVICE_ID",
    "INSTALL_HINT",
    "GimbalIdentity",
    "LinkCounts",
    "attitude_status",
    "cap_flags",
    "command_ack",
    "device_information",
    "dialect",
    "heartbeat",
    "manager_information",
    "manager_status",
    "sys_status",
]

#: ``gimbal_device_id`` of the rig's one gimbal (manager and device are one component).
DEVICE_ID = 1

INSTALL_HINT = (
    "MAVLink needs pymavlink, an optional extra: install it with `uv sync --extra mavlink` "
    "(or, from the checkout, `pip install '.[mavlink]'`)"
)

# The numbers of common.xml used here (pymavlink's constants, kept here so the manager's logic and its
# tests read them without the dialect).
MAV_TYPE_GIMBAL = 26
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
GIMBAL_CAP_HAS_ROLL_AXIS = 4
GIMBAL_CAP_HAS_PITCH_AXIS = 32
GIMBAL_CAP_HAS_YAW_AXIS = 256
GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME = 32
GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME = 32
GIMBAL_DEVICE_ERROR_FLAGS_AT_PITCH_LIMIT = 2
GIMBAL_DEVICE_ERROR_FLAGS_AT_YAW_LIMIT = 4
GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR = 32
GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR = 128


def dialect() -> ModuleType:
    """pymavlink's MAVLink 2 ``common`` dialect; :class:`InputError` with :data:`INSTALL_HINT` when
    pymavlink is not installed."""
    try:
        from pymavlink.dialects.v20 import common
    except ImportError:
        raise InputError(INSTALL_HINT) from None
    module: ModuleType = common
    return module


@dataclass(frozen=True)
class GimbalIdentity:
    """The names and versions GIMBAL_DEVICE_INFORMATION reports (MAVLink: up to 32 characters each;
    versions as ``(Dev & 0xff) << 24 | (Patch & 0xff) << 16 | (Minor & 0xff) << 8 | (Major & 0xff)``)."""

    vendor_name: str = "bridge"
    model_name: str = "Dynamixel pan-tilt"
    custom_name: str = ""
    firmware_version: int = 0
    hardware_version: int = 0
    uid: int = 0


@dataclass(frozen=True)
class LinkCounts:
    """What the link took in: frames decoded, frames dropped as malformed (bad framing, length or
    checksum), frames refused for their signature (unsigned, or signed with another key or an old
    timestamp, while signing is on), and messages dropped beyond the per-peer rate."""

    received: int = 0
    malformed: int = 0
    refused_signature: int = 0
    over_rate: int = 0


def cap_flags(limits: Limits) -> int:
    """HAS_PITCH_AXIS | HAS_YAW_AXIS, and HAS_ROLL_AXIS on a three-axis rig (the same bits in the
    manager's and the device's flags)."""
    flags = GIMBAL_CAP_HAS_PITCH_AXIS | GIMBAL_CAP_HAS_YAW_AXIS
    return flags | GIMBAL_CAP_HAS_ROLL_AXIS if limits.has_roll else flags


def _frd_limits(limits: Limits) -> tuple[float, float, float, float, float, float]:
    roll_min = limits.roll_min if limits.roll_min is not None else 0.0
    roll_max = limits.roll_max if limits.roll_max is not None else 0.0
    return roll_min, roll_max, limits.tilt_min, limits.tilt_max, -limits.pan_max, -limits.pan_min


def heartbeat(system_status: int = MAV_STATE_ACTIVE) -> Any:
    """HEARTBEAT: MAV_TYPE_GIMBAL, MAV_AUTOPILOT_INVALID, no mode, ``system_status`` (MAV_STATE_*)."""
    c = dialect()
    return c.MAVLink_heartbeat_message(MAV_TYPE_GIMBAL, MAV_AUTOPILOT_INVALID, 0, 0, system_status, 3)


def manager_information(limits: Limits, time_boot_ms: int) -> Any:
    """GIMBAL_MANAGER_INFORMATION (280)."""
    c = dialect()
    return c.MAVLink_gimbal_manager_information_message(
        _ms(time_boot_ms), cap_flags(limits), DEVICE_ID, *_frd_limits(limits)
    )


def manager_status(
    time_boot_ms: int, primary: tuple[int, int], secondary: tuple[int, int], flags: int | None = None
) -> Any:
    """GIMBAL_MANAGER_STATUS (281): who is in primary and secondary control ``(sysid, compid)``."""
    c = dialect()
    f = GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME if flags is None else flags
    return c.MAVLink_gimbal_manager_status_message(
        _ms(time_boot_ms), f, DEVICE_ID, primary[0], primary[1], secondary[0], secondary[1]
    )


def device_information(limits: Limits, time_boot_ms: int, identity: GimbalIdentity | None = None) -> Any:
    """GIMBAL_DEVICE_INFORMATION (283)."""
    c = dialect()
    ident = identity or GimbalIdentity()
    flags = cap_flags(limits)
    return c.MAVLink_gimbal_device_information_message(
        _ms(time_boot_ms),
        _name(ident.vendor_name),
        _name(ident.model_name),
        _name(ident.custom_name),
        ident.firmware_version & 0xFFFF_FFFF,
        ident.hardware_version & 0xFFFF_FFFF,
        ident.uid & 0xFFFF_FFFF_FFFF_FFFF,
        flags & 0xFFFF,
        0,
        *_frd_limits(limits),
        DEVICE_ID,
        flags,
    )


def attitude_status(pose: Pose, time_boot_ms: int, failure_flags: int = 0) -> Any:
    """GIMBAL_DEVICE_ATTITUDE_STATUS (285), broadcast: the quaternion of the servos' PRESENT position
    (never the target) with YAW_IN_VEHICLE_FRAME, the angular velocity where the present rates are
    known (else NaN), ``failure_flags`` (GIMBAL_DEVICE_ERROR_FLAGS_*), delta_yaw unknown (NaN)."""
    c = dialect()
    q = quaternion_from_pan_tilt(pose.present_pan, pose.present_tilt, pose.present_roll)
    w: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    if pose.present_pan_rate is not None and pose.present_tilt_rate is not None:
        roll_rate = pose.present_roll_rate or 0.0
        w = angular_velocity_frd(
            pose.present_pan, pose.present_pan_rate, pose.present_tilt, pose.present_tilt_rate, roll_rate
        )
    return c.MAVLink_gimbal_device_attitude_status_message(
        0,
        0,
        _ms(time_boot_ms),
        GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME,
        list(q),
        *w,
        failure_flags & 0xFFFF_FFFF,
        math.nan,
        math.nan,
        DEVICE_ID,
    )


def sys_status(counts: LinkCounts) -> Any:
    """SYS_STATUS (1), sent on request: no sensors and no battery (UINT16_MAX / -1: not sent);
    ``errors_comm`` the malformed frames received, ``drop_rate_comm`` their share of all frames in
    c% (0-10000), ``errors_count1`` the frames refused for their signature, ``errors_count2`` the
    messages dropped beyond the rate (each saturating at 65535)."""
    c = dialect()
    total = counts.received + counts.malformed + counts.refused_signature
    drop = 0 if total == 0 else round(10000 * counts.malformed / total)
    return c.MAVLink_sys_status_message(
        0, 0, 0, 0, 0xFFFF, -1, -1, drop, _u16(counts.malformed), _u16(counts.refused_signature),
        _u16(counts.over_rate), 0, 0,
    )  # fmt: skip


def command_ack(command: int, result: int, target_system: int, target_component: int) -> Any:
    """COMMAND_ACK of ``command`` with ``result`` (MAV_RESULT_*), to the sender."""
    c = dialect()
    return c.MAVLink_command_ack_message(command, result, 0, 0, target_system, target_component)


def _ms(t: int) -> int:
    return int(t) & 0xFFFF_FFFF


def _u16(n: int) -> int:
    return min(max(int(n), 0), 0xFFFF)


def _name(text: str) -> bytes:
    return text.encode("utf-8")[:32]
