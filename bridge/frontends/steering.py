"""What a protocol front end (VISCA, rotctld, MAVLink) asks the daemon's command layer for, and what it
needs to know of the rig to decide: plain values in the project's frame and units.

Frame (``docs/conventions.md``): pan is the rotation about world +z, positive counter-clockwise seen
from above (to the LEFT); tilt is elevation, positive up. Radians and rad/s. Each protocol's pure
translator turns its requests into one of the steering values below, already checked against the joint
limits (a refused request is never clamped into them); the adapter that serves the protocol maps each
value onto one call of the command layer, under the lease, and answers from the outcome.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "ClearPreset",
    "Goto",
    "Home",
    "Limits",
    "Pose",
    "Rate",
    "RecallPreset",
    "Steering",
    "Stop",
    "StorePreset",
    "within",
]

#: Slack (rad) when a target is compared with a joint limit, so that a target computed exactly at a
#: limit (170 deg from degrees, a VISCA unit count) is not refused for a rounding error.
LIMIT_SLACK = 1e-9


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

    ``deadman``: the command layer's rate deadman applies (the client must repeat it); ``False``: the
    rate runs until replaced (rotctld's ``M`` and VISCA's Pan-tiltDrive, which the protocols define so).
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


def within(x: float, lo: float, hi: float) -> bool:
    """``lo <= x <= hi`` to :data:`LIMIT_SLACK`, and ``x`` finite."""
    return math.isfinite(x) and lo - LIMIT_SLACK <= x <= hi + LIMIT_SLACK
