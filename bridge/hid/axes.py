"""Absolute axes: deflection, the hat switch, shaping (dead zone, expo) and the angular rates they command.

Pure functions, no I/O, no clock. Radians inside: rates are rad/s.

Deflection (:func:`deflection`): ``d = (v - c) / h`` with ``c = (lmin + lmax) / 2`` and
``h = (lmax - lmin) / 2``, clamped to [-1, 1]; from the field's LOGICAL range, never its size.

Shaping (:class:`AxisShaping`, defined once in :mod:`bridge.control.axes`, which the control step uses,
and re-exported here): a dead zone (|d| at or below it gives 0; beyond it, d is rescaled so that full
deflection is still 1), then expo ``r = (1 - e) d + e d^3``.

The device's axes become one signed deflection per joint (:func:`stick_of`, the table below: this is
where the Usage Tables' frames are known); the step turns those into rates (``stick_rates``).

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

from bridge.control.axes import (
    DEFAULT_DEADZONE,
    DEFAULT_EXPO,
    DEFAULT_SHAPING,
    AngularRates,
    AxisShaping,
    dead_zone,
    expo,
    stick_rates,
)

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
    "stick_of",
]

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


def stick_of(kind: DeviceKind, axes: Mapping[str, float]) -> tuple[float, float, float]:
    """The signed deflections ``(pan, tilt, roll)`` that a device's axes command (the module table):
    ``sign * d(axis)``, so that + is the rate's + (pan left, tilt up, roll right); a missing axis counts
    as centred. What becomes of them (dead zone, expo, the rate) is :func:`bridge.control.axes.stick_rates`.
    A pointer device has no deflections: ValueError."""
    if kind is DeviceKind.MULTI_AXIS:
        table = MULTI_AXIS_RATE_AXES
    elif kind in (DeviceKind.JOYSTICK, DeviceKind.GAMEPAD):
        table = STICK_RATE_AXES
    else:
        raise ValueError(f"a {kind.value} device has no absolute axes to command rates")
    out = [0.0, 0.0, 0.0]
    for i, rate in enumerate(("pan", "tilt", "roll")):
        entry = table.get(rate)
        if entry is not None:
            d = axes.get(entry[0], 0.0)
            out[i] = entry[1] * d if d != 0.0 else 0.0
    return (out[0], out[1], out[2])


def axis_rates(
    kind: DeviceKind,
    axes: Mapping[str, float],
    max_rate: float,
    shaping: AxisShaping = DEFAULT_SHAPING,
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
    return stick_rates(
        stick_of(kind, axes), max_rate, shaping, invert_pan=invert_pan, invert_tilt=invert_tilt
    )
