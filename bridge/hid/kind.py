"""What kind of pointing device a top-level collection is, from its usage (HID Usage Tables, page 0x01).

==============  ===========  ====================================================================
kind            usage        what the bridge does with it
==============  ===========  ====================================================================
``pointer``     0x01:0x02    Mouse: relative counts (trackballs), the pointer layout
                0x01:0x01    Pointer: the same, as a fallback
``multi-axis``  0x01:0x08    Multi-axis Controller (3Dconnexion SpaceNavigator, SpaceMouse): six
                             deflections, even when the descriptor flags them Relative
``joystick``    0x01:0x04    Joystick: absolute axes (deflections), hat switch, buttons
``gamepad``     0x01:0x05    Game Pad: the same
==============  ===========  ====================================================================

Pure code: names and numbers only.
"""

from __future__ import annotations

import enum

__all__ = [
    "AXIS_KINDS",
    "GAMEPAD_USAGE",
    "JOYSTICK_USAGE",
    "KIND_OF_USAGE",
    "MOUSE_USAGE",
    "MULTI_AXIS_USAGE",
    "POINTER_USAGE",
    "DeviceKind",
    "kind_of_usage",
]

GENERIC_DESKTOP = 0x01
POINTER_USAGE = (GENERIC_DESKTOP << 16) | 0x01
MOUSE_USAGE = (GENERIC_DESKTOP << 16) | 0x02
JOYSTICK_USAGE = (GENERIC_DESKTOP << 16) | 0x04
GAMEPAD_USAGE = (GENERIC_DESKTOP << 16) | 0x05
MULTI_AXIS_USAGE = (GENERIC_DESKTOP << 16) | 0x08


class DeviceKind(enum.Enum):
    """The kind of a top-level collection; ``value`` is the name the CLI and JSON use."""

    POINTER = "pointer"
    MULTI_AXIS = "multi-axis"
    JOYSTICK = "joystick"
    GAMEPAD = "gamepad"

    @property
    def has_absolute_axes(self) -> bool:
        """Multi-axis controllers, joysticks and game pads: their axes are deflections (rate control)."""
        return self is not DeviceKind.POINTER

    def __str__(self) -> str:
        return self.value


#: The kinds whose axes are deflections.
AXIS_KINDS = frozenset({DeviceKind.MULTI_AXIS, DeviceKind.JOYSTICK, DeviceKind.GAMEPAD})

#: 32-bit usage (page << 16 | id) of a top-level collection -> its kind.
KIND_OF_USAGE: dict[int, DeviceKind] = {
    MOUSE_USAGE: DeviceKind.POINTER,
    POINTER_USAGE: DeviceKind.POINTER,
    MULTI_AXIS_USAGE: DeviceKind.MULTI_AXIS,
    JOYSTICK_USAGE: DeviceKind.JOYSTICK,
    GAMEPAD_USAGE: DeviceKind.GAMEPAD,
}

#: HID Usage Tables names of the collections above (for messages and ``describe``).
COLLECTION_NAMES: dict[int, str] = {
    POINTER_USAGE: "Pointer",
    MOUSE_USAGE: "Mouse",
    JOYSTICK_USAGE: "Joystick",
    GAMEPAD_USAGE: "Game Pad",
    MULTI_AXIS_USAGE: "Multi-axis Controller",
}


def kind_of_usage(usage_page: int, usage: int) -> DeviceKind | None:
    """The kind of a top-level collection with this usage page and usage (``None``: not a pointing device)."""
    return KIND_OF_USAGE.get(((usage_page & 0xFFFF) << 16) | (usage & 0xFFFF))
