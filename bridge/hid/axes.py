"""Absolute axes: deflection, the hat switch, shaping (dead zone, expo) and the angular rates they command.

Pure functions, no I/O, no clock. Radians inside: rates are rad/s.

Deflection (:func:`deflection`): ``d = (v - c) / h`` with ``c = (lmin + lmax) / 2`` and
``h = (lmax - lmin) / 2``, clamped to [-1, 1]; from the field's LOGICAL range, never its size.

Shaping (:class:`AxisShaping`): a dead zone (|d| at or below it gives 0; beyond it, d is rescaled so
that full deflection is still 1), then expo ``r = (1 - e) d + e d^3``.

Rates (:func:`axis_rates`), in the frames of the HID Usage Tables (+X right, +Y toward the user, +Z
down, right-handed rotations), with this project's signs (pan + = counter-clockwise seen from above,
i.e. LEFT; tilt + = up; roll + = about the camera's forward axis, the right side going DOWN: rolls
right, ``Rx(roll)`` in :mod:`bridge.control.kinematics`):

==============================  ====================  ======================================
device                          axis                  rate
==============================  ====================  ======================================
multi-axis (SpaceMouse)         Rz (twist clockwise   ``pan' = -max * r(Rz)`` (pans right)
                                seen from above: +)
                                Rx (front down: -)    ``tilt' = +max * r(Rx)`` (tilts down)
                                Ry (right edge        ``roll' = -max * r(Ry)`` (rolls right)
                                down: -)
                                X, Y, Z (translation) nothing
joystick / game pad             X (right of centre:   ``pan' = -max * r(X)`` (pans right)
(first stick)                   +)
                                Y (pushed up or       ``tilt' = -max * r(Y)`` (tilts up)
                                forward: -)
==============================  ====================  ======================================
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from .kind import DeviceKind

__all__ = [
    "DEFAULT_DEADZONE",
    "DEFAULT_EXPO",
    "HAT_CENTRED",
    "HAT_NAMES",
    "MULTI_AXIS_RATE_AXES",
    "STICK_RATE_AXES",
    "AngularRates",
    "AxisShaping",
    "axis_rates",
    "dead_zone",
    "deflection",
    "expo",
    "hat_direction",
    "hat_vector",
]

DEFAULT_DEADZONE = 0.1
DEFAULT_EXPO = 0.3

#: Hat directions: 0 is centred (the Null State), then clockwise from up, as Linux hid-input numbers them.
HAT_CENTRED = 0
HAT_NAMES = ("centred", "up", "up-right", "right", "down-right", "down", "down-left", "left", "up-left")
_HAT_VECTORS = ((0, 0), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))

#: rate -> (axis, sign): ``rate = sign * max * r(axis)``.
MULTI_AXIS_RATE_AXES: Mapping[str, tuple[str, int]] = {
    "pan": ("rz", -1),
    "tilt": ("rx", 1),
    "roll": ("ry", -1),
}
STICK_RATE_AXES: Mapping[str, tuple[str, int]] = {"pan": ("x", -1), "tilt": ("y", -1)}


def deflection(value: int, logical_min: int, logical_max: int) -> float:
    """``(v - c) / h`` clamped to [-1, 1], ``c``/``h`` the centre and half-width of the LOGICAL range.

    A range of one value (``lmax <= lmin``) has no deflection: 0.0.
    """
    h = (logical_max - logical_min) / 2.0
    if h <= 0.0:
        return 0.0
    d = (value - (logical_min + logical_max) / 2.0) / h
    return 1.0 if d > 1.0 else -1.0 if d < -1.0 else d


def hat_direction(value: int, logical_min: int, positions: int) -> int:
    """The direction of a Hat Switch value: 0 centred, 1 up, 2 up-right, ... 8 up-left (clockwise).

    ``positions`` = ``lmax - lmin + 1`` values clockwise from up (4 or 8 on most hats); a value outside
    the logical range is the Null State: centred. Linux hid-input's rule
    (``(v - lmin) * 8 / positions + 1``), so a 4-position hat gives up, right, down, left.
    """
    if positions <= 0:
        return HAT_CENTRED
    index = value - logical_min
    if not 0 <= index < positions:
        return HAT_CENTRED
    return index * 8 // positions + 1


def hat_vector(direction: int) -> tuple[int, int]:
    """``(x, y)`` of a hat direction, each -1, 0 or 1; x + = right, y + = UP (not HID's downward Y)."""
    return _HAT_VECTORS[direction] if 0 <= direction < len(_HAT_VECTORS) else (0, 0)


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


def axis_rates(
    kind: DeviceKind,
    axes: Mapping[str, float],
    max_rate: float,
    shaping: AxisShaping = AxisShaping(),
    *,
    invert_pan: bool = False,
    invert_tilt: bool = False,
) -> AngularRates:
    """The (pan, tilt, roll) rates, rad/s, that the deflections ``axes`` command (see the module table).

    ``axes``: deflections in [-1, 1] by axis name, as :attr:`bridge.hid.source.InputBatch.axes` holds
    them; a missing axis counts as centred. ``max_rate``: rad/s at full deflection (after the fine and
    coarse factors). ``invert_pan`` / ``invert_tilt`` reverse pan / tilt (``mapping.invert_x`` /
    ``invert_y``). With every axis inside the dead zone all three rates are exactly 0.0.
    A pointer device has no deflections: ValueError.
    """
    if kind is DeviceKind.MULTI_AXIS:
        table = MULTI_AXIS_RATE_AXES
    elif kind in (DeviceKind.JOYSTICK, DeviceKind.GAMEPAD):
        table = STICK_RATE_AXES
    else:
        raise ValueError(f"a {kind.value} device has no absolute axes to command rates")
    out = {"pan": 0.0, "tilt": 0.0, "roll": 0.0}
    for rate, (axis, sign) in table.items():
        r = shaping(axes.get(axis, 0.0))
        if r != 0.0:
            out[rate] = sign * max_rate * r
    if invert_pan and out["pan"] != 0.0:
        out["pan"] = -out["pan"]
    if invert_tilt and out["tilt"] != 0.0:
        out["tilt"] = -out["tilt"]
    return AngularRates(out["pan"], out["tilt"], out["roll"])
