"""What the control step consumes: input reports, pointer drags, commands and servo readings.

Counts are raw HID signs (``dy > 0``: the ball rolled toward you); the step turns them into cursor
motion (cursor up = ball rolled away). Angles are rad, joints ``(pan, tilt, roll)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from bridge.rotation.quaternion import Quat

__all__ = [
    "ClearHold",
    "Deflection",
    "Event",
    "Forget",
    "Goto",
    "Home",
    "InputDevice",
    "InputLost",
    "InputResumed",
    "Motion",
    "Pointer",
    "Present",
    "Rate",
    "Recall",
    "Recenter",
    "SetHold",
    "SetMapping",
    "Stop",
    "Store",
]


@dataclass(frozen=True, slots=True)
class Motion:
    """One batch of trackball reports: per-report ``(dx, dy)`` counts, the summed wheels, the button
    state after the batch (bit n-1 = button n) and the buttons that went down/up within it."""

    counts: tuple[tuple[int, int], ...] = ()
    wheel: int = 0
    hwheel: int = 0
    buttons: int = 0
    pressed: int = 0
    released: int = 0


@dataclass(frozen=True, slots=True)
class Pointer:
    """An absolute pointer on a virtual ball (a browser drag), in ball units (radius 1, y up)."""

    phase: Literal["down", "move", "up"]
    x: float = 0.0
    y: float = 0.0


@dataclass(frozen=True, slots=True)
class InputLost:
    """The trackball went away (unplugged, or the remote operator's heartbeat stopped)."""


@dataclass(frozen=True, slots=True)
class InputResumed:
    """The trackball is back."""


@dataclass(frozen=True, slots=True)
class InputDevice:
    """The local input device that was opened (at start, and again on each resume): what the
    ``[[input.profiles]]`` are matched against (``Params.for_device``). USB vendor and product IDs, and the
    usage page and usage of the top-level collection it is read by."""

    vendor_id: int
    product_id: int
    usage_page: int
    usage: int


@dataclass(frozen=True, slots=True)
class Deflection:
    """An axis device's (SpaceMouse, joystick, game pad) deflections after a batch of its reports.

    ``stick``: one signed deflection per joint, ``(pan, tilt, roll)`` in [-1, 1], + = the rate's + (pan
    left, tilt up, roll right: :func:`bridge.hid.axes.stick_of` made them from the device's axes); the
    step shapes them into rates (``mapping.axis_deadzone``, ``axis_expo``, ``rate_max_deg_s``, the
    fine/coarse factors, ``invert_x``/``invert_y``) that turn the target, as a rate command does.

    The deadman: the rates hold until ``mapping.axis_timeout_s`` after the device last confirmed them.
    ``t_report`` is the read time of the last report; ``t`` when this event was made (later than
    ``t_report`` when the reader re-asserts the state of a device that is silent but still connected).
    ``streams``: the device is known to keep reporting while held still (a multi-axis controller, or a
    device seen to repeat an identical report), so its silence is a fault and only ``t_report`` counts;
    a device that reports only on change is held by ``t`` (``mapping.axis_reports`` can force either)."""

    stick: tuple[float, float, float]
    t_report: float
    t: float
    streams: bool = True


@dataclass(frozen=True, slots=True)
class Present:
    """A servo reading: joint angles in config joint order (``None``: this read failed).

    ``restarted``: setup ran again (reconnect, reboot): target and command restart from here.
    ``faulted``: config joint indices that are shut down by a hardware error.
    """

    positions: tuple[float, ...] | None
    restarted: bool = False
    faulted: frozenset[int] = frozenset()


@dataclass(frozen=True, slots=True)
class Goto:
    """Set the target: joints (any of pan/tilt/roll; ``None`` keeps that joint's target) or a quaternion.
    ``speed`` (rad/s): glide there no faster than this (within ``motion.max_speed``) until it arrives or
    the target changes again; ``None``: at the motion limits."""

    pan: float | None = None
    tilt: float | None = None
    roll: float | None = None
    q: Quat | None = None
    speed: float | None = None


@dataclass(frozen=True, slots=True)
class Rate:
    """Turn at these joint rates (rad/s, ``(pan, tilt, roll)``) until ``until`` (clock time, s): the
    deadman. The target moves at the rates, held at the joint limits (no wind-up); a rate of zero on every
    axis, the deadman's time, or any other target stops the motion where it is."""

    rates: tuple[float, float, float]
    until: float


@dataclass(frozen=True, slots=True)
class Stop:
    """Stop where it is: rates end, the target becomes the command (the follower brakes)."""


@dataclass(frozen=True, slots=True)
class Home:
    """Glide to the home pose."""


@dataclass(frozen=True, slots=True)
class Recall:
    name: str


@dataclass(frozen=True, slots=True)
class Store:
    name: str


@dataclass(frozen=True, slots=True)
class Forget:
    """Forget preset ``name`` (nothing when there is none); a preset of the config file comes back when
    the config is re-read."""

    name: str


@dataclass(frozen=True, slots=True)
class Recenter:
    """End the drag; the virtual cursor returns to the centre."""


@dataclass(frozen=True, slots=True)
class SetHold:
    """Hold on/off (``None`` toggles): while held, ball motion is ignored and the camera stays."""

    on: bool | None = None


@dataclass(frozen=True, slots=True)
class ClearHold:
    """Leave the fault hold (after the faulted servos were rebooted)."""


@dataclass(frozen=True, slots=True)
class SetMapping:
    mode: str  # arcball, trackball, rate, euler, or "next"


Event = (
    Motion
    | Pointer
    | InputLost
    | InputResumed
    | InputDevice
    | Deflection
    | Present
    | Goto
    | Rate
    | Stop
    | Home
    | Recall
    | Store
    | Forget
    | Recenter
    | SetHold
    | ClearHold
    | SetMapping
)
