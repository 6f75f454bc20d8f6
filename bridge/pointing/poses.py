"""Pan and tilt of a direction, the joint and motion limits they are planned within.

The rig frame is the design's world frame (x forward at pan 0, z up, pan positive counter-clockwise seen
from above) set level on the site's geodetic horizon, with its forward axis at azimuth ``north_pan``
(the pan at which the camera faces true north). Then a direction at azimuth ``az`` (clockwise from north)
and elevation ``el`` is reached by

- the direct pose: ``pan = north_pan - az (+ k * 2 pi)``, ``tilt = el``;
- the flipped pose: ``pan + pi``, ``tilt = pi - el`` (over the top: the camera looks back past the
  zenith, its picture upside down), where the tilt limits allow.

Radians and rad/s throughout; degrees only in :meth:`PanTiltLimits.describe` (for messages).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from bridge.config import Config, MotionConfig

__all__ = [
    "MotionLimits",
    "PanTiltLimits",
    "Pose",
    "angle_between",
    "azel_of_pose",
    "direct_pose",
    "enu_of_pose",
    "flipped_pose",
]

_HALF_PI = math.pi / 2


class Pose(NamedTuple):
    """Joint angles (rad): ``pan`` about the vertical (positive left), ``tilt`` up from the horizon
    (beyond pi/2: over the top)."""

    pan: float
    tilt: float


def direct_pose(az: float, el: float, north_pan: float = 0.0) -> Pose:
    """``(north_pan - az, el)``: the upright pose for azimuth ``az`` and elevation ``el`` (no wrapping)."""
    return Pose(north_pan - az, el)


def flipped_pose(az: float, el: float, north_pan: float = 0.0) -> Pose:
    """``(north_pan - az + pi, pi - el)``: the over-the-top pose for the same direction."""
    return Pose(north_pan - az + math.pi, math.pi - el)


def enu_of_pose(pan: float, tilt: float, north_pan: float = 0.0) -> tuple[float, float, float]:
    """The unit east-north-up vector the camera looks along at ``pan``, ``tilt``."""
    heading = north_pan - pan  # azimuth of the tilt plane's forward half
    ct = math.cos(tilt)
    return (ct * math.sin(heading), ct * math.cos(heading), math.sin(tilt))


def azel_of_pose(pan: float, tilt: float, north_pan: float = 0.0) -> tuple[float, float]:
    """Azimuth in [0, 2 pi) and elevation in [-pi/2, pi/2] the camera looks at (inverse of both poses;
    straight up or down gives azimuth 0)."""
    e, n, u = enu_of_pose(pan, tilt, north_pan)
    h = math.hypot(e, n)
    if h < 1e-15:
        return (0.0, math.copysign(_HALF_PI, u))
    az = math.atan2(e, n) % math.tau
    return (0.0 if az == math.tau else az, math.atan2(u, h))


def angle_between(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """The angle (rad) between two vectors (robust for tiny and near-opposite angles)."""
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


def _deg(x: float) -> str:
    text = f"{math.degrees(x):.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


@dataclass(frozen=True)
class PanTiltLimits:
    """Joint ranges (rad). The pan range may span several turns (``extended_position``, e.g. +-270 deg)
    and may be infinite (a slip ring); the tilt range lies within [-pi, pi] and reaches past pi/2 where
    the head can look over the top (then the flipped pose is available)."""

    pan_min: float
    pan_max: float
    tilt_min: float
    tilt_max: float

    def __post_init__(self) -> None:
        for name in ("pan_min", "pan_max", "tilt_min", "tilt_max"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
                raise ValueError(f"{name}: expected a number of radians, got {value!r}")
        if not self.pan_min <= self.pan_max:
            raise ValueError(f"pan_min: {self.pan_min!r} is above pan_max {self.pan_max!r}")
        if not self.tilt_min <= self.tilt_max:
            raise ValueError(f"tilt_min: {self.tilt_min!r} is above tilt_max {self.tilt_max!r}")
        for name in ("tilt_min", "tilt_max"):
            if not -math.pi <= getattr(self, name) <= math.pi:
                raise ValueError(f"{name}: {getattr(self, name)!r} rad is outside [-pi, pi]")

    @classmethod
    def from_degrees(cls, pan_min: float, pan_max: float, tilt_min: float, tilt_max: float) -> PanTiltLimits:
        """Limits given in degrees (+-90 and +-180 map exactly onto +-pi/2 and +-pi)."""
        return cls(_rad(pan_min), _rad(pan_max), _rad(tilt_min), _rad(tilt_max))

    @classmethod
    def from_config(cls, cfg: Config) -> PanTiltLimits:
        """The ``min_deg``/``max_deg`` of the config's pan and tilt joints."""
        pan, tilt = cfg.joint("pan"), cfg.joint("tilt")
        if pan is None or tilt is None:
            raise ValueError("the config has no pan or no tilt joint")
        return cls.from_degrees(pan.min_deg, pan.max_deg, tilt.min_deg, tilt.max_deg)

    def contains(self, pan: float, tilt: float) -> bool:
        """Whether ``(pan, tilt)`` lies within the ranges (bounds included)."""
        return self.pan_min <= pan <= self.pan_max and self.tilt_min <= tilt <= self.tilt_max

    @property
    def over_the_top(self) -> bool:
        """Whether the tilt reaches past the zenith (or the nadir): the flipped pose exists somewhere."""
        return self.tilt_max > _HALF_PI or self.tilt_min < -_HALF_PI

    def describe(self) -> str:
        """``pan -170..170 deg, tilt -60..85 deg`` (for messages)."""
        return (
            f"pan {_deg(self.pan_min)}..{_deg(self.pan_max)} deg, "
            f"tilt {_deg(self.tilt_min)}..{_deg(self.tilt_max)} deg"
        )


@dataclass(frozen=True)
class MotionLimits:
    """The highest joint speed (rad/s) and acceleration (rad/s^2) a plan may ask of each joint."""

    max_speed: float
    max_accel: float

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
                raise ValueError(f"{name}: expected a positive number, got {value!r}")

    @classmethod
    def from_config(cls, motion: MotionConfig) -> MotionLimits:
        """``motion.max_speed_deg_s`` and ``motion.max_accel_deg_s2``, applied to each joint."""
        return cls(math.radians(motion.max_speed_deg_s), math.radians(motion.max_accel_deg_s2))

    def move_time(self, distance: float) -> float:
        """Seconds a joint needs to turn ``|distance|`` rad from rest to rest (trapezoidal profile)."""
        d = abs(distance)
        v, a = self.max_speed, self.max_accel
        if d * a <= v * v:  # triangular: never reaches full speed
            return 2.0 * math.sqrt(d / a)
        return d / v + v / a


def _rad(deg: float) -> float:
    exact = {90.0: _HALF_PI, -90.0: -_HALF_PI, 180.0: math.pi, -180.0: -math.pi}
    return exact.get(deg, math.radians(deg))
