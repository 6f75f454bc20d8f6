"""VISCA's units and signs, and the project's radians.

Positions are signed 16-bit counts: ``pan_units_per_deg`` / ``tilt_units_per_deg`` counts per degree
(14.4 by default, as the Sony EVI-D100 and PTZOptics cameras count). Tilt counts up. Pan counts to the
right when ``pan_positive`` is ``"right"`` (Sony's sign, the default) or to the left with ``"left"``; in
the project pan is positive to the LEFT (counter-clockwise seen from above), so with ``"right"`` a
VISCA pan of +144 is a project pan of -10 deg. Drive directions are physical: left is counter-clockwise
whatever ``pan_positive`` says. A speed VV (1-18h) is ``VV / 18h`` of ``drive_speed_deg_s``; above 18h
counts as 18h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from bridge.frontends.visca.messages import MAX_SPEED, PanDirection, PanTiltDrive, TiltDirection

__all__ = ["INT16_MAX", "INT16_MIN", "ViscaUnits"]

INT16_MIN = -32768
INT16_MAX = 32767


@dataclass(frozen=True)
class ViscaUnits:
    """The conversion between VISCA values and the project's radians (see the module's text)."""

    pan_units_per_deg: float = 14.4
    tilt_units_per_deg: float = 14.4
    pan_positive: Literal["right", "left"] = "right"
    drive_speed_deg_s: float = 60.0

    @property
    def _pan_sign(self) -> float:
        return -1.0 if self.pan_positive == "right" else 1.0

    def pan_rad(self, units: int) -> float:
        """The project pan (rad) of a VISCA pan count."""
        return math.radians(self._pan_sign * units / self.pan_units_per_deg)

    def tilt_rad(self, units: int) -> float:
        """The tilt (rad) of a VISCA tilt count."""
        return math.radians(units / self.tilt_units_per_deg)

    def pan_units(self, pan: float) -> int | None:
        """The VISCA pan count (rounded) of a project pan (rad); ``None`` beyond signed 16 bits."""
        return _fit(self._pan_sign * math.degrees(pan) * self.pan_units_per_deg)

    def tilt_units(self, tilt: float) -> int | None:
        """The VISCA tilt count (rounded) of a tilt (rad); ``None`` beyond signed 16 bits."""
        return _fit(math.degrees(tilt) * self.tilt_units_per_deg)

    def speed_rad_s(self, speed: int) -> float:
        """The angular speed (rad/s) of a VISCA speed (1-18h; above 18h counts as 18h)."""
        return math.radians(self.drive_speed_deg_s * min(speed, MAX_SPEED) / MAX_SPEED)

    def drive_rates(self, drive: PanTiltDrive) -> tuple[float, float]:
        """Pan-tiltDrive's (pan, tilt) rates in rad/s, in the project's signs (left and up positive)."""
        pan_sign = {PanDirection.LEFT: 1.0, PanDirection.RIGHT: -1.0, PanDirection.STOP: 0.0}[drive.pan]
        tilt_sign = {TiltDirection.UP: 1.0, TiltDirection.DOWN: -1.0, TiltDirection.STOP: 0.0}[drive.tilt]
        pan = pan_sign * self.speed_rad_s(drive.pan_speed) if pan_sign else 0.0
        tilt = tilt_sign * self.speed_rad_s(drive.tilt_speed) if tilt_sign else 0.0
        return pan, tilt


def _fit(value: float) -> int | None:
    if not math.isfinite(value):
        return None
    n = round(value)
    return n if INT16_MIN <= n <= INT16_MAX else None
