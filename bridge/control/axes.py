"""Axis devices' deflections -> angular rates: the dead zone, expo and the rate at full deflection.

A multi-axis controller (SpaceMouse), joystick or game pad reports absolute deflections; the HID layer
(:func:`bridge.hid.axes.stick_of`) turns the device's axes, in the frames of the HID Usage Tables, into
one signed deflection per joint, ``stick = (pan, tilt, roll)`` in [-1, 1], whose sign is the rate's
(pan + = left, tilt + = up, roll + = right side down). What is done with it here is the same for every
device (and every profile can change it, ``mapping.axis_*``):

- dead zone (:func:`dead_zone`): ``|d| <= zone`` gives 0; beyond it ``sign(d) (|d| - zone) / (1 - zone)``,
  so full deflection is still 1 (default 0.1);
- expo (:func:`expo`): ``r = (1 - e) d + e d^3``, e in [0, 1] (default 0.3);
- the rate: ``max_rate * r`` (``mapping.rate_max_deg_s`` times the held fine/coarse factor), pan and tilt
  reversed by ``invert_x`` / ``invert_y`` (:func:`stick_rates`).

Every deflection inside the dead zone gives exactly 0.0: no drift. Pure: no I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "DEFAULT_DEADZONE",
    "DEFAULT_EXPO",
    "DEFAULT_SHAPING",
    "AngularRates",
    "AxisShaping",
    "dead_zone",
    "expo",
    "stick_rates",
]

DEFAULT_DEADZONE = 0.1
DEFAULT_EXPO = 0.3

Stick = tuple[float, float, float]
"""Signed deflections ``(pan, tilt, roll)`` in [-1, 1], + = the rate's + sign."""


def dead_zone(d: float, zone: float) -> float:
    """0 when ``|d| <= zone``; beyond it ``sign(d) * (|d| - zone) / (1 - zone)``, so +-1 stays +-1.

    ``zone`` in [0, 1); a ValueError otherwise.
    """
    if not 0.0 <= zone < 1.0:
        raise ValueError(f"dead zone {zone} is outside [0, 1)")
    a = abs(d)
    if a <= zone:
        return 0.0
    r = (a - zone) / (1.0 - zone)
    r = 1.0 if r > 1.0 else r
    return r if d > 0 else -r


def expo(d: float, e: float) -> float:
    """``(1 - e) d + e d^3``: linear at ``e = 0``, cubic at ``e = 1``; ``e`` outside [0, 1]: ValueError."""
    if not 0.0 <= e <= 1.0:
        raise ValueError(f"expo {e} is outside [0, 1]")
    return (1.0 - e) * d + e * d * d * d


@dataclass(frozen=True, slots=True)
class AxisShaping:
    """Dead zone then expo, applied to a deflection: ``shaping(d) = expo(dead_zone(d, deadzone), expo)``.

    ``deadzone`` in [0, 1) (default 0.1, ``mapping.axis_deadzone``); ``expo`` in [0, 1] (default 0.3,
    ``mapping.axis_expo``). Bad values are a ValueError naming them.
    """

    deadzone: float = DEFAULT_DEADZONE
    expo: float = DEFAULT_EXPO

    def __post_init__(self) -> None:
        if not 0.0 <= self.deadzone < 1.0:
            raise ValueError(f"dead zone {self.deadzone} is outside [0, 1)")
        if not 0.0 <= self.expo <= 1.0:
            raise ValueError(f"expo {self.expo} is outside [0, 1]")

    def __call__(self, d: float) -> float:
        return expo(dead_zone(d, self.deadzone), self.expo)


DEFAULT_SHAPING = AxisShaping()


@dataclass(frozen=True, slots=True)
class AngularRates:
    """Angular rates in rad/s: ``pan`` + = counter-clockwise seen from above (LEFT), ``tilt`` + = up,
    ``roll`` + = the right side going down, rolling right (for a rig with a roll joint)."""

    pan: float = 0.0
    tilt: float = 0.0
    roll: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.pan == 0.0 and self.tilt == 0.0 and self.roll == 0.0


def stick_rates(
    stick: Stick,
    max_rate: float,
    shaping: AxisShaping = DEFAULT_SHAPING,
    *,
    invert_pan: bool = False,
    invert_tilt: bool = False,
) -> AngularRates:
    """The rates (rad/s) of signed deflections ``stick = (pan, tilt, roll)``: ``max_rate * shaping(d)``
    each, pan / tilt reversed by ``invert_pan`` / ``invert_tilt``. Inside the dead zone exactly 0.0."""
    pan, tilt, roll = (shaping(d) for d in stick)
    pan = max_rate * pan if pan != 0.0 else 0.0
    tilt = max_rate * tilt if tilt != 0.0 else 0.0
    roll = max_rate * roll if roll != 0.0 else 0.0
    if invert_pan and pan != 0.0:
        pan = -pan
    if invert_tilt and tilt != 0.0:
        tilt = -tilt
    return AngularRates(pan, tilt, roll)
