"""What a protocol front end (VISCA, rotctld, MAVLink) asks the daemon's command layer for, and what it
reads of the rig to decide: plain values in the project's frame and units, and their one translation
into the command layer's messages.

Frame (``docs/conventions.md``): pan is the rotation about world +z, positive counter-clockwise seen
from above (to the LEFT); tilt is elevation, positive up. Radians and rad/s. Each protocol's pure
translator turns its requests into one of the steering values below, already checked against the joint
limits (a refused request is never clamped into them); :func:`message` turns that value into the
command layer's message (``docs/control-socket.md``: ``goto``, ``rate``, ``stop``, ``home``, ``store``,
``preset``, ``forget``), which the adapter serving the protocol submits under its client's name, under
the lease, answering from the reply. :meth:`Pose.of` and :meth:`Limits.of` read the daemon's own pose
(``bridge.daemon.view.Pose``: target, present, limits) into the translators' types.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from bridge.control.kinematics import Joints
from bridge.control.kinematics import Limits as JointLimits

__all__ = [
    "ClearPreset",
    "Goto",
    "Home",
    "Limits",
    "Message",
    "Pose",
    "Rate",
    "RecallPreset",
    "RigPose",
    "Steering",
    "Stop",
    "StorePreset",
    "message",
    "within",
]

#: Slack (rad) when a target is compared with a joint limit, so that a target computed exactly at a
#: limit (170 deg from degrees, a VISCA unit count) is not refused for a rounding error.
LIMIT_SLACK = 1e-9

#: A command layer message (``{"cmd": "goto", "pan_deg": ...}``).
Message = dict[str, Any]


@dataclass(frozen=True)
class Goto:
    """Glide to ``(pan, tilt)`` (rad) under the motion limits; ``speed`` (rad/s) caps the angular speed
    (``None``: the rig's own limit)."""

    pan: float
    tilt: float
    speed: float | None = None


@dataclass(frozen=True)
class Rate:
    """Turn steadily at ``pan`` / ``tilt`` rad/s (0: that axis holds) until another command or a limit.

    The command layer's rate always has its deadman (``policy.rate_timeout_s``). ``deadman``: the client
    repeats the command itself; ``False``: the rate runs until replaced (rotctld's ``M`` and VISCA's
    Pan-tiltDrive, which the protocols define so), so the adapter re-sends it, from a thread of its
    own, while the move is on.
    """

    pan: float
    tilt: float
    deadman: bool = True


@dataclass(frozen=True)
class Stop:
    """Stop where the camera is (any rate ends; a glide ends at the current command)."""


@dataclass(frozen=True)
class Home:
    """Glide to the home pose (``motion.home_pan_deg`` / ``home_tilt_deg``)."""


@dataclass(frozen=True)
class StorePreset:
    """Store the current pose as preset ``name`` (persisted as the daemon's own presets are)."""

    name: str


@dataclass(frozen=True)
class RecallPreset:
    """Glide to preset ``name``; refused (not moved) when no such preset was ever stored."""

    name: str


@dataclass(frozen=True)
class ClearPreset:
    """Forget preset ``name``."""

    name: str


Steering = Goto | Rate | Stop | Home | StorePreset | RecallPreset | ClearPreset


@dataclass(frozen=True)
class Limits:
    """The joint limits (rad) of pan and tilt, and of roll on a three-axis rig (``None``: no roll)."""

    pan_min: float
    pan_max: float
    tilt_min: float
    tilt_max: float
    roll_min: float | None = None
    roll_max: float | None = None

    @classmethod
    def from_degrees(
        cls,
        pan: tuple[float, float],
        tilt: tuple[float, float],
        roll: tuple[float, float] | None = None,
    ) -> Limits:
        r = (None, None) if roll is None else (math.radians(roll[0]), math.radians(roll[1]))
        return cls(
            math.radians(pan[0]), math.radians(pan[1]), math.radians(tilt[0]), math.radians(tilt[1]), *r
        )

    @classmethod
    def of(cls, limits: JointLimits) -> Limits:
        """The daemon's joint limits (``bridge.control.kinematics.Limits``) as these."""
        pt = limits.pan_tilt
        if limits.has_roll:
            return cls(pt.pan_min, pt.pan_max, pt.tilt_min, pt.tilt_max, limits.roll_min, limits.roll_max)
        return cls(pt.pan_min, pt.pan_max, pt.tilt_min, pt.tilt_max)

    @property
    def has_roll(self) -> bool:
        return self.roll_min is not None and self.roll_max is not None

    def admits(self, pan: float, tilt: float) -> bool:
        """Whether ``(pan, tilt)`` (rad) lies within the limits (to :data:`LIMIT_SLACK`), finite."""
        return within(pan, self.pan_min, self.pan_max) and within(tilt, self.tilt_min, self.tilt_max)


@dataclass(frozen=True)
class Pose:
    """What the translators read of the rig: the current ``target`` (where the command layer is taking
    the camera) and the ``present`` position the servos report, each ``(pan, tilt)`` in rad, with the
    present angular velocity ``(pan, tilt)`` rad/s where known, and roll on a three-axis rig."""

    target_pan: float
    target_tilt: float
    present_pan: float
    present_tilt: float
    present_pan_rate: float | None = None
    present_tilt_rate: float | None = None
    present_roll: float = 0.0
    present_roll_rate: float | None = None

    @classmethod
    def of(cls, pose: RigPose) -> Pose | None:
        """The daemon's pose (``bridge.daemon.view.Pose``) as the translators read it; ``None`` while the
        servos' position is unknown (a read failed). The present rates are not known there."""
        present = pose.present
        if present is None:
            return None
        return cls(pose.target[0], pose.target[1], present[0], present[1], present_roll=present[2])


class RigPose(Protocol):
    """What :meth:`Pose.of` reads of the daemon's pose (``bridge.daemon.view.Pose``, rad)."""

    @property
    def target(self) -> Joints: ...

    @property
    def present(self) -> Joints | None: ...


def message(steer: Steering, max_speed: float = math.inf) -> Message:
    """The command layer's message for ``steer`` (degrees at this edge, as the messages take them).
    Speeds and rates above ``max_speed`` (rad/s: ``motion.max_speed_deg_s``, which the command layer
    refuses to exceed) are sent as ``max_speed``: a protocol's top speed is the rig's top speed."""
    if isinstance(steer, Goto):
        out: Message = {
            "cmd": "goto",
            "pan_deg": math.degrees(steer.pan),
            "tilt_deg": math.degrees(steer.tilt),
        }
        if steer.speed is not None:
            out["speed_deg_s"] = math.degrees(min(steer.speed, max_speed))
        return out
    if isinstance(steer, Rate):

        def capped(r: float) -> float:
            return math.degrees(math.copysign(min(abs(r), max_speed), r)) + 0.0

        return {"cmd": "rate", "pan_deg_s": capped(steer.pan), "tilt_deg_s": capped(steer.tilt)}
    if isinstance(steer, Stop):
        return {"cmd": "stop"}
    if isinstance(steer, Home):
        return {"cmd": "home"}
    if isinstance(steer, StorePreset):
        return {"cmd": "store", "name": steer.name}
    if isinstance(steer, RecallPreset):
        return {"cmd": "preset", "name": steer.name}
    return {"cmd": "forget", "name": steer.name}


def within(x: float, lo: float, hi: float) -> bool:
    """``lo <= x <= hi`` to :data:`LIMIT_SLACK`, and ``x`` finite."""
    return math.isfinite(x) and lo - LIMIT_SLACK <= x <= hi + LIMIT_SLACK
