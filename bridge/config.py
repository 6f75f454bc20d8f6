"""The rig configuration: one TOML file, read here and nowhere else.

Every table and key is a field of a frozen dataclass below; the field's metadata holds its documentation,
its unit and its valid range, and :func:`load_config` checks a file against them. An unknown key (with the
nearest valid key as a suggestion), a wrong type, a value out of range or broken TOML is an
:class:`~bridge.errors.InputError` naming the file and the key (``rig.toml: joints[1].max_deg: 200 is
above the limit 180``), raised before any device is opened. Angles are degrees in the file and radians in
the objects' derived properties (``*_rad``); the Dynamixel ticks are the servo layer's business.

The defaults are the simulator rig of ``configs/default.toml`` (two XL430-W250 on one bus at 1 Mbit/s,
pan ID 1 and tilt ID 2); a test keeps that file and these defaults equal. ``docs/config.md`` documents
every key, as the example configs do.
"""

from __future__ import annotations

import dataclasses
import difflib
import ipaddress
import math
import os
import tomllib
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin

from bridge.errors import InputError

__all__ = [
    "ACTIONS",
    "HAT_BUTTON_BASE",
    "HAT_DIRECTIONS",
    "MODELS",
    "AllowList",
    "BusConfig",
    "Config",
    "DaemonConfig",
    "DeviceMatch",
    "InputConfig",
    "JointConfig",
    "MappingConfig",
    "MavlinkConfig",
    "MotionConfig",
    "PolicyConfig",
    "PresetConfig",
    "ProfileConfig",
    "RemoteConfig",
    "RotatorConfig",
    "SiteConfig",
    "SocketConfig",
    "ViscaConfig",
    "WebConfig",
    "default_config_path",
    "dump_config",
    "key_expr_problem",
    "load_config",
    "parse_action",
    "parse_allow",
    "parse_bind",
    "parse_config",
    "parse_device_match",
]

#: The largest config file read (a config is a few kB; anything this big is not one).
MAX_CONFIG_BYTES = 1 << 20

#: Servo models the bus knows (control table, ticks per turn), with the protocol each speaks.
MODEL_PROTOCOLS: dict[str, int] = {
    "XL430-W250": 2,
    "XM430-W350": 2,
    "XC330-M288": 2,
    "XL330-M288": 2,
    "XL330-M077": 2,
    "AX-12A": 1,
}
MODELS = tuple(MODEL_PROTOCOLS)

Axis = Literal["pan", "tilt", "roll"]
Mode = Literal["arcball", "trackball", "rate", "euler"]
MAPPING_MODES: tuple[str, ...] = get_args(Mode)

#: Button and wheel actions (``docs/config.md``). ``NAME`` is a preset name, ``AXIS`` x, y or z.
ACTIONS = (
    "none",  # nothing
    "drag",  # held: steer (with mapping.drag = "button")
    "recenter",  # end the drag; the virtual cursor returns to the centre (the camera stays)
    "home",  # glide to the home pose
    "hold",  # toggle: ignore motion until pressed again
    "fine",  # held: gain x mapping.fine_factor
    "coarse",  # held: gain x mapping.coarse_factor
    "next_mapping",  # cycle arcball -> trackball -> rate -> euler
    "mapping:MODE",  # switch to that mapping
    "store:NAME",  # store the current orientation as preset NAME
    "recall:NAME",  # glide to preset NAME
    "euler:AXIS",  # held: euler mapping turns about world x, y or z
)


def parse_action(text: str) -> tuple[str, str]:
    """``"recall:a"`` -> ``("recall", "a")``, ``"home"`` -> ``("home", "")``; ``ValueError`` if unknown."""
    kind, sep, arg = text.partition(":")
    plain = {a for a in ACTIONS if ":" not in a}
    with_arg = {a.partition(":")[0] for a in ACTIONS if ":" in a}
    if not sep and kind in plain:
        return kind, ""
    if sep and kind in with_arg and arg:
        if kind == "mapping" and arg not in MAPPING_MODES:
            raise ValueError(f"unknown mapping {arg!r} (one of {', '.join(MAPPING_MODES)})")
        if kind == "euler" and arg not in ("x", "y", "z"):
            raise ValueError(f"euler axis must be x, y or z, got {arg!r}")
        return kind, arg
    hint = _suggest(text, [a for a in ACTIONS])
    raise ValueError(f"unknown action {text!r}{hint} (one of {', '.join(ACTIONS)})")


# --- field metadata -------------------------------------------------------------------------------------


def _f(
    default: Any,
    doc: str,
    *,
    unit: str = "",
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    check: Callable[[Any], str | None] | None = None,
    required: bool = False,
    overrides: type | None = None,
) -> Any:
    """A config field: ``default``, its one-line ``doc``, ``unit`` and range ``[lo, hi]`` (``lo_open``:
    ``lo`` excluded), and ``check`` returning an error text for a bad value. A ``required`` key must be
    given whenever its table is (the default then only fills the built-in instance). ``overrides``: the
    value is a table of some keys of that config table (each checked as there), e.g. a profile's mapping."""
    meta: dict[str, Any] = {"doc": doc, "unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "check": check}
    if required:
        meta["required"] = True
    if overrides is not None:
        meta["overrides"] = overrides
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: default.copy(), metadata=meta)
    if dataclasses.is_dataclass(default):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


def _check_model(text: str) -> str | None:
    if text in MODELS:
        return None
    return f"unknown model {text!r}{_suggest(text, MODELS)} (one of {', '.join(MODELS)})"


def _check_action(text: str) -> str | None:
    try:
        parse_action(text)
    except ValueError as exc:
        return str(exc)
    return None


def _check_watchdog(ms: int) -> str | None:
    return None if ms % 20 == 0 else f"{ms} is not a multiple of 20 ms (the Bus Watchdog counts 20 ms units)"


def _check_return_delay(us: int) -> str | None:
    return None if us % 2 == 0 else f"{us} is odd (Return Delay Time counts 2 us units)"


def _check_direction(d: int) -> str | None:
    return None if d in (1, -1) else f"must be 1 or -1, got {d}"


def _check_port(port: str) -> str | None:
    return None if port else "must not be empty (a serial device such as /dev/ttyUSB0)"


def _check_socket_mode(mode: int) -> str | None:
    if mode & 0o007:
        return f"{mode:#o} gives other users access; the control socket is for its owner and group only"
    return None


# --- the tables -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BusConfig:
    """``[bus]``: the serial bus the servos are on."""

    port: str = _f(
        "/tmp/dxl0", "serial device or pyserial URL (spy://..., rfc2217://...) of the bus", check=_check_port
    )
    baud: int = _f(
        1_000_000,
        "bit rate of the bus (the servos' Baud Rate must match)",
        unit="bit/s",
        lo=9600,
        hi=4_500_000,
    )
    protocol: int = _f(2, "Dynamixel protocol version: 2 (X-series) or 1 (AX-series)", lo=1, hi=2)
    usb_latency_ms: float = _f(
        1.0,
        "USB adapter latency timer (FTDI: 16 by default, 1 with the udev rule)",
        unit="ms",
        lo=0.0,
        hi=255.0,
    )
    return_delay_us: int = _f(
        0,
        "Return Delay Time written to every servo at setup",
        unit="us",
        lo=0,
        hi=508,
        check=_check_return_delay,
    )
    watchdog_ms: int = _f(
        100,
        "Bus Watchdog: servos stop when the host is silent this long (0 = off)",
        unit="ms",
        lo=0,
        hi=2540,
        check=_check_watchdog,
    )
    fast_read: bool = _f(True, "read present state with Fast Sync Read (falls back to Sync Read)")
    fallback_after: int = _f(
        3, "consecutive failed Fast Sync Reads before falling back to Sync Read", lo=1, hi=1000
    )
    retry_fast_after_s: float = _f(
        10.0, "after a fallback, try Fast Sync Read again after this long", unit="s", lo=0.1, hi=3600.0
    )
    error_poll_hz: float = _f(
        5.0,
        "how often Hardware Error Status is polled (group reads drop the Alert bit)",
        unit="Hz",
        lo=0.1,
        hi=100.0,
    )
    reconnect_max_s: float = _f(
        2.0, "longest wait between reconnect attempts after the port vanished", unit="s", lo=0.05, hi=2.0
    )


@dataclass(frozen=True)
class JointConfig:
    """``[[joints]]``: one servo and the joint it drives."""

    name: str = _f("pan", "name of the joint (in logs, telemetry and `bridge servo`)")
    id: int = _f(1, "servo ID on the bus", lo=0, hi=252)
    axis: Axis = _f("pan", "which rotation the joint makes: pan, tilt or roll")
    model: str = _f(
        "XL430-W250", "servo model (checked against the model number at setup)", check=_check_model
    )
    direction: int = _f(
        1, "+1: a positive angle is a positive tick change; -1 reverses", check=_check_direction
    )
    zero_tick: int = _f(2048, "tick at joint angle 0", lo=-1_048_575, hi=1_048_575)
    min_deg: float = _f(-170.0, "lowest joint angle ever commanded", unit="deg", lo=-92160.0, hi=92160.0)
    max_deg: float = _f(170.0, "highest joint angle ever commanded", unit="deg", lo=-92160.0, hi=92160.0)
    mode: Literal["position", "extended_position"] = _f(
        "position", "operating mode: position (one turn) or extended_position (multi-turn, +-256 turns)"
    )
    profile_velocity_deg_s: float = _f(
        0.0,
        "servo's own Profile Velocity (0 = none: the daemon shapes motion)",
        unit="deg/s",
        lo=0.0,
        hi=10000.0,
    )
    profile_acceleration_deg_s2: float = _f(
        0.0, "servo's own Profile Acceleration (0 = none)", unit="deg/s^2", lo=0.0, hi=1e6
    )
    shutdown: list[str] = _f(
        ["overheating", "electrical_shock", "overload"],
        "hardware errors that switch the servo's torque off (Shutdown register)",
    )

    @property
    def min_rad(self) -> float:
        return _rad(self.min_deg)

    @property
    def max_rad(self) -> float:
        return _rad(self.max_deg)


SHUTDOWN_BITS = {"input_voltage": 0, "overheating": 2, "encoder": 3, "electrical_shock": 4, "overload": 5}


def _default_joints() -> list[JointConfig]:
    return [
        JointConfig(name="pan", id=1, axis="pan", min_deg=-170.0, max_deg=170.0),
        JointConfig(name="tilt", id=2, axis="tilt", min_deg=-60.0, max_deg=85.0),
    ]


@dataclass(frozen=True)
class MotionConfig:
    """``[motion]``: the control loop and the limits the command obeys."""

    rate_hz: float = _f(200.0, "control rate: ticks per second between reports", unit="Hz", lo=1.0, hi=2000.0)
    max_speed_deg_s: float = _f(
        180.0, "highest angular speed of the camera", unit="deg/s", lo=0.0, hi=100000.0, lo_open=True
    )
    max_accel_deg_s2: float = _f(
        1440.0, "highest angular acceleration of the camera", unit="deg/s^2", lo=0.0, hi=1e7, lo_open=True
    )
    approach_speed_deg_s: float = _f(
        45.0,
        "replay: speed of the ramp to the first keyframe",
        unit="deg/s",
        lo=0.0,
        hi=100000.0,
        lo_open=True,
    )
    arrival_timeout_s: float = _f(
        3.0, "replay: how long to wait for the servos to arrive at the end", unit="s", lo=0.0, hi=600.0
    )
    home_pan_deg: float = _f(0.0, "pan of the home pose", unit="deg", lo=-92160.0, hi=92160.0)
    home_tilt_deg: float = _f(0.0, "tilt of the home pose", unit="deg", lo=-180.0, hi=180.0)
    home_at_start: bool = _f(False, "glide to the home pose at start (else start where the servos are)")


@dataclass(frozen=True)
class MappingConfig:
    """``[mapping]``: how ball motion becomes a target orientation."""

    mode: Mode = _f("arcball", "arcball (Shoemake), trackball (Gortler/Bell), rate (spring stick) or euler")
    counts_per_unit: float = _f(
        4000.0, "counts that move the virtual cursor one ball radius (gain)", unit="counts", lo=1.0, hi=1e7
    )
    projection: Literal["sphere", "bell"] = _f("sphere", "ball projection: sphere (Shoemake) or bell (Bell)")
    frame: Literal["auto", "level", "eye"] = _f(
        "auto",
        "arcball/trackball: level (horizontal turns about world up, the horizon kept) or eye (about the "
        "camera's own axes); auto: level without a roll joint, eye with one",
    )
    invert_x: bool = _f(False, "reverse horizontal motion")
    invert_y: bool = _f(False, "reverse vertical motion")
    grab_world: bool = _f(False, "the scene follows the ball (drag right: camera pans left)")
    deadband: int = _f(
        1, "per report, an axis moving this many counts or fewer is ignored", unit="counts", lo=0, hi=1000
    )
    curve: float = _f(
        1.0, "acceleration curve exponent: 1 linear; above 1 fast motion turns more", lo=0.2, hi=4.0
    )
    curve_ref_counts_s: float = _f(
        2000.0, "ball speed at which the curve's factor is 1", unit="counts/s", lo=1.0, hi=1e7
    )
    drag: Literal["idle", "button"] = _f("idle", "what starts a drag: idle (any motion) or button (held)")
    idle_end_s: float = _f(0.3, "a drag ends after this long without motion", unit="s", lo=0.01, hi=60.0)
    anchor_radius: float = _f(
        0.8, "re-anchor the drag before the cursor reaches this radius (ball units)", lo=0.05, hi=0.99
    )
    fine_factor: float = _f(0.25, "gain factor while a 'fine' button is held", lo=0.001, hi=1000.0)
    coarse_factor: float = _f(3.0, "gain factor while a 'coarse' button is held", lo=0.001, hi=1000.0)
    rate_max_deg_s: float = _f(
        90.0,
        "rate mode and axis devices: angular speed at full stick",
        unit="deg/s",
        lo=0.0,
        hi=100000.0,
        lo_open=True,
    )
    rate_return_s: float = _f(
        0.15, "rate mode: time constant of the stick's spring back to centre", unit="s", lo=0.001, hi=60.0
    )
    rate_deadzone: float = _f(
        0.05, "rate mode: stick offset (ball units) that still means zero speed", lo=0.0, hi=0.9
    )
    axis_deadzone: float = _f(
        0.1,
        "axis devices (SpaceMouse, joystick, game pad): a deflection up to this gives no rate",
        lo=0.0,
        hi=0.95,
    )
    axis_expo: float = _f(
        0.3, "axis devices: expo e of r = (1 - e) d + e d^3 (0 linear, 1 cubic)", lo=0.0, hi=1.0
    )
    axis_timeout_s: float = _f(
        0.2,
        "axis devices: the deadman; deflected, a device silent this long stops (one reporting only on "
        "change is held while connected)",
        unit="s",
        lo=0.05,
        hi=10.0,
    )
    axis_reports: Literal["auto", "stream", "change"] = _f(
        "auto",
        "axis devices: stream (reports while held still: silence is a fault), change (reports only on "
        "change) or auto (stream for a SpaceMouse or once seen repeating a report)",
    )


#: Hat switch directions, clockwise from up (Linux hid-input numbers them 1 to 8): the keys of ``[hat]``.
HAT_DIRECTIONS = ("up", "up-right", "right", "down-right", "down", "down-left", "left", "up-left")
#: In the control step, hat direction ``n`` (1 up ... 8 up-left) is button ``HAT_BUTTON_BASE + n``
#: (33 to 40): held while the hat points there, so every button action works on it.
HAT_BUTTON_BASE = 32

_PROFILE_USAGES: dict[str, tuple[int, int]] = {
    "mouse": (0x01, 0x02),
    "pointer": (0x01, 0x01),
    "multi-axis": (0x01, 0x08),
    "joystick": (0x01, 0x04),
    "gamepad": (0x01, 0x05),
}


@dataclass(frozen=True)
class DeviceMatch:
    """Which devices a profile applies to: a USB vendor and product ID, or a top-level collection's usage
    page and usage (:func:`parse_device_match`). ``None`` fields match anything."""

    vendor_id: int | None = None
    product_id: int | None = None
    usage_page: int | None = None
    usage: int | None = None

    def matches(self, vendor_id: int, product_id: int, usage_page: int, usage: int) -> bool:
        return (
            self.vendor_id in (None, vendor_id)
            and self.product_id in (None, product_id)
            and self.usage_page in (None, usage_page)
            and self.usage in (None, usage)
        )


def _number(text: str, what: str, bits: int) -> int:
    try:
        value = int(text, 0)
    except ValueError:
        raise ValueError(f"{what} {text!r} is not a number (0x hex or decimal)") from None
    if not 0 <= value < 1 << bits:
        raise ValueError(f"{what} {text!r} is outside 0 to 0x{(1 << bits) - 1:x}")
    return value


def parse_device_match(text: str) -> DeviceMatch:
    """``"046d:c626"`` (vendor:product, hex as ``lsusb`` prints them), ``"usage:multi-axis"`` (mouse,
    pointer, multi-axis, joystick, gamepad) or ``"usage:0x01:0x08"`` (page:usage); ``ValueError`` names the
    problem."""
    if text.startswith("usage:"):
        rest = text[len("usage:") :]
        if rest in _PROFILE_USAGES:
            page, usage = _PROFILE_USAGES[rest]
            return DeviceMatch(usage_page=page, usage=usage)
        page_text, sep, usage_text = rest.partition(":")
        if not sep:
            names = ", ".join(_PROFILE_USAGES)
            raise ValueError(f"{text!r}: usage must be {names} or PAGE:USAGE (e.g. 0x01:0x08)")
        return DeviceMatch(
            usage_page=_number(page_text, "usage page", 16), usage=_number(usage_text, "usage", 16)
        )
    vid, sep, pid = text.partition(":")
    hexdigits = "0123456789abcdefABCDEF"
    if sep and all(0 < len(x) <= 4 and all(c in hexdigits for c in x) for x in (vid, pid)):
        return DeviceMatch(vendor_id=int(vid, 16), product_id=int(pid, 16))
    raise ValueError(
        f"{text!r} is not VID:PID (4 hex digits each, e.g. 046d:c626) or usage:multi-axis|joystick|gamepad|"
        "mouse|PAGE:USAGE"
    )


def _check_match(text: str) -> str | None:
    try:
        parse_device_match(text)
    except ValueError as exc:
        return str(exc)
    return None


@dataclass(frozen=True)
class ProfileConfig:
    """``[[input.profiles]]``: settings for the devices one profile matches, over the top-level ones."""

    match: str = _f(
        "usage:multi-axis",
        "the devices: VID:PID (hex), or usage:mouse|multi-axis|joystick|gamepad|PAGE:USAGE",
        check=_check_match,
        required=True,
    )
    mapping: dict[str, Any] = _f(
        {}, "[mapping] keys these devices use instead (any key of [mapping])", overrides=MappingConfig
    )
    buttons: dict[str, str] = _f({}, "[buttons] entries these devices use instead (the others stay)")
    hat: dict[str, str] = _f({}, "[hat] entries these devices use instead (the others stay)")

    @property
    def device_match(self) -> DeviceMatch:
        return parse_device_match(self.match)


@dataclass(frozen=True)
class InputConfig:
    """``[input]``: the trackball (or SpaceMouse, joystick, game pad) and the per-device profiles."""

    device: str = _f(
        "usage:mouse",
        "HID selector: VID:PID[:SERIAL], serial:S, path:/dev/hidrawN, name:N, usage:mouse|multi-axis|"
        "joystick|gamepad",
    )
    profiles: list[ProfileConfig] = _f(
        [], "per-device settings, [[input.profiles]] tables: each overrides keys for the devices it matches"
    )


@dataclass(frozen=True)
class PresetConfig:
    """``[presets.NAME]``: a named pose to recall."""

    pan_deg: float = _f(0.0, "pan of the preset", unit="deg", lo=-92160.0, hi=92160.0)
    tilt_deg: float = _f(0.0, "tilt of the preset", unit="deg", lo=-180.0, hi=180.0)
    roll_deg: float = _f(0.0, "roll of the preset (three-axis rigs)", unit="deg", lo=-92160.0, hi=92160.0)


@dataclass(frozen=True)
class PolicyConfig:
    """``[policy]``: what the daemon does when things go wrong, and when it stops."""

    input_lost: Literal["hold", "neutral"] = _f(
        "hold", "trackball gone: hold, or glide to home after a timeout"
    )
    input_lost_timeout_s: float = _f(
        1.0, "with input_lost = neutral: how long before gliding home", unit="s", lo=0.0, hi=3600.0
    )
    hardware_error: Literal["hold", "reboot"] = _f(
        "hold", "a servo reports a hardware error: hold the other joints, or reboot it (rate-limited)"
    )
    reboot_min_interval_s: float = _f(
        30.0, "at most one reboot per servo in this time", unit="s", lo=1.0, hi=86400.0
    )
    shutdown: Literal["hold", "torque_off"] = _f(
        "hold", "on SIGINT/SIGTERM: hold position or switch torque off"
    )
    lease_ttl_s: float = _f(
        5.0,
        "a remote, web or socket controller keeps control this long after its last message",
        unit="s",
        lo=0.1,
        hi=3600.0,
    )
    rate_timeout_s: float = _f(
        0.5,
        "a rate command (an angular velocity) stops after this long without a new one: the deadman",
        unit="s",
        lo=0.01,
        hi=60.0,
    )


@dataclass(frozen=True)
class SocketConfig:
    """``[socket]``: the local control and telemetry socket (Unix socket, JSON lines)."""

    enabled: bool = _f(True, "serve the control socket")
    path: str = _f(
        "", "socket path; empty: $XDG_RUNTIME_DIR/bridge/control.sock, else /tmp/bridge-UID/control.sock"
    )
    mode: int = _f(
        0o660, "file mode of the socket (owner and group only)", lo=0, hi=0o777, check=_check_socket_mode
    )
    telemetry_hz: float = _f(
        50.0, "rate of the telemetry stream (`bridge ctl watch`)", unit="Hz", lo=0.1, hi=1000.0
    )

    def resolved_path(self) -> Path:
        """The socket path, with the empty default resolved for this user."""
        if self.path:
            return Path(self.path).expanduser()
        runtime = os.environ.get("XDG_RUNTIME_DIR")
        if runtime:
            return Path(runtime) / "bridge" / "control.sock"
        return Path(f"/tmp/bridge-{os.getuid()}") / "control.sock"


def key_expr_problem(key: str, *, wildcards: bool = False) -> str | None:
    """What is wrong with ``key`` as a Zenoh key expression of rigs (``None``: nothing). Chunks are
    separated by ``/``, non-empty, without ``#``, ``?``, ``$`` or spaces; ``*`` and ``**`` (whole chunks
    only) are wildcards, allowed only with ``wildcards``."""
    if not key:
        return "must not be empty"
    if len(key) > 256:
        return "longer than 256 characters"
    for chunk in key.split("/"):
        if not chunk:
            return f"{key!r} has an empty chunk (a leading, trailing or doubled '/')"
        if chunk in ("*", "**"):
            if not wildcards:
                return f"{key!r} has a wildcard; a rig's key names one rig"
            continue
        if any(c in "#?$*" or c.isspace() or not c.isprintable() for c in chunk):
            return f"{key!r}: chunk {chunk!r} may not contain # ? $ * or spaces"
    return None


def _check_rig_key(key: str) -> str | None:
    return None if not key else key_expr_problem(key)


def _check_endpoints(endpoints: list[str]) -> str | None:
    for i, e in enumerate(endpoints):
        proto, sep, address = e.partition("/")
        if not (sep and proto and address) or any(c.isspace() for c in e):
            return f"[{i}]: {e!r} is not a Zenoh endpoint (PROTOCOL/ADDRESS, e.g. tcp/192.168.1.5:7447)"
    return None


def _check_client(name: str) -> str | None:
    if len(name) > 64 or not all(c.isalnum() or c in "-_.:@" for c in name):
        return "up to 64 letters, digits and - _ . : @"
    return None


@dataclass(frozen=True)
class RemoteConfig:
    """``[remote]``: remote operation over Zenoh (``docs/remote.md``); off unless ``key`` or ``--remote``."""

    key: str = _f(
        "", "key expression of this rig (bridge run); empty: remote operation off", check=_check_rig_key
    )
    mode: Literal["peer", "client"] = _f("peer", "Zenoh mode: peer (direct links) or client (via a router)")
    listen: list[str] = _f(
        [], "endpoints to listen on, e.g. tls/0.0.0.0:7447 (plain tcp/ only on a trusted network)"
    )
    connect: list[str] = _f([], "endpoints to connect to (a peer or a router)")
    multicast_scouting: bool = _f(False, "find peers by UDP multicast on the LAN (off: only the endpoints)")
    zenoh_config: str = _f("", "Zenoh JSON5 config file (TLS, access control); the keys above apply on top")
    heartbeat_s: float = _f(
        0.1, "operator: send the input state at least this often", unit="s", lo=0.01, hi=10.0
    )
    input_timeout_s: float = _f(
        0.5,
        "gimbal: an operator silent this long has lost its input (policy.input_lost applies)",
        unit="s",
        lo=0.02,
        hi=60.0,
    )
    telemetry_hz: float = _f(
        25.0, "gimbal: telemetry published on KEY/telemetry at most this often", unit="Hz", lo=0.1, hi=1000.0
    )
    client: str = _f(
        "", "operator/ctl name in the lease; empty: operate:USER@HOST, ctl:USER@HOST", check=_check_client
    )


def parse_bind(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` -> ``(host, port)``: ``8080`` is ``127.0.0.1:8080``, ``0.0.0.0:8080`` every IPv4
    interface, ``[::1]:8080`` an IPv6 address; port 0 picks a free one. ``ValueError`` names the problem."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host = "127.0.0.1"
    elif host.startswith("[") and host.endswith("]") and ":" in host:
        host = host[1:-1]
    elif ":" in host or "[" in host or "]" in host:
        raise ValueError("an IPv6 address goes in brackets, e.g. [::1]:8080")
    elif not host:
        raise ValueError("give HOST:PORT, or only the port for 127.0.0.1")
    if not (port_text.isascii() and port_text.isdigit()) or int(port_text) > 65535:
        raise ValueError(f"the port must be a number from 0 to 65535, got {port_text!r}")
    if any(c.isspace() or not c.isprintable() or c in "/?#@" for c in host):
        raise ValueError(f"{host!r} is not a host name or address")
    return host, int(port_text)


def _check_bind(text: str) -> str | None:
    if not text:
        return None
    try:
        parse_bind(text)
    except ValueError as exc:
        return f"{text!r}: {exc}"
    return None


def _check_token(token: str) -> str | None:
    if not token:
        return None
    if len(token) < 16:
        return "a token needs at least 16 characters (bridge run generates one when this is empty)"
    if not all(c.isascii() and (c.isalnum() or c in "-_.~") for c in token):
        return "a token is letters, digits and - _ . ~ (it travels in a URL)"
    return None


def _check_cpus(cpus: list[int]) -> str | None:
    for c in cpus:
        if not isinstance(c, int) or isinstance(c, bool) or not 0 <= c < 1024:
            return f"{c!r} is not a CPU number (0-1023)"
    if len(set(cpus)) != len(cpus):
        return "a CPU is given twice"
    return None


@dataclass(frozen=True)
class DaemonConfig:
    """``[daemon]``: how the loop runs on the machine (docs/daemon.md, Real-time operation)."""

    realtime_priority: int = _f(
        0,
        "run the loop and the trackball reader under SCHED_FIFO at this priority (1-99); 0: off",
        lo=0,
        hi=99,
    )
    lock_memory: bool = _f(True, "with real-time on: lock the process's memory (mlockall), no page faults")
    cpu: list[int] = _f([], "with real-time on: the CPUs the loop may run on (empty: any)", check=_check_cpus)


@dataclass(frozen=True)
class WebConfig:
    """``[web]``: the web console (``docs/web.md``); off unless ``bind`` is set or ``bridge run --web``."""

    bind: str = _f(
        "",
        "[HOST:]PORT the web console listens on (a bare port: 127.0.0.1); empty: off unless --web",
        check=_check_bind,
    )
    token: str = _f(
        "",
        "access token of the page; empty: none on localhost, generated and printed for other binds",
        check=_check_token,
    )
    telemetry_hz: float = _f(
        30.0, "telemetry sent to each page at most this often (latest wins)", unit="Hz", lo=1.0, hi=200.0
    )
    max_clients: int = _f(8, "pages connected at once; more are refused", lo=1, hi=256)


# --- protocol servers: VISCA over IP, rotctld, MAVLink ------------------------------------------------

#: Who may talk to a protocol server that has no authentication of its own: loopback only.
LOOPBACK_ONLY = ["127.0.0.0/8", "::1/128"]

IPNetwork = ipaddress.IPv4Network | ipaddress.IPv6Network


@dataclass(frozen=True)
class AllowList:
    """Source networks a server takes packets from (:func:`parse_allow`)."""

    networks: tuple[IPNetwork, ...]

    def permits(self, address: str) -> bool:
        """Whether the source ``address`` (an IPv4 or IPv6 address as a socket reports it; an IPv4
        address mapped into IPv6, ``::ffff:a.b.c.d``, counts as the IPv4 one; a zone ``%eth0`` is
        ignored) lies in one of the networks. An address that is not one is not permitted."""
        try:
            ip = ipaddress.ip_address(address.split("%", 1)[0])
        except ValueError:
            return False
        if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
            ip = ip.ipv4_mapped
        return any(ip.version == n.version and ip in n for n in self.networks)


def parse_allow(entries: Sequence[str]) -> AllowList:
    """Networks in CIDR notation (``192.168.1.0/24``, ``fd00::/8``) or single addresses
    (``10.0.0.5``: a /32), as an :class:`AllowList`. ``ValueError`` names the entry: not an address or
    network, host bits set (``192.168.1.5/24``: give ``192.168.1.0/24``), or an empty list."""
    if not entries:
        raise ValueError('empty: nobody could connect (give networks, e.g. ["127.0.0.0/8"])')
    networks: list[IPNetwork] = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, str) or entry != entry.strip() or not entry:
            raise ValueError(f"[{i}]: {entry!r} is not an address or a network")
        try:
            networks.append(ipaddress.ip_network(entry))
        except ValueError as exc:
            try:
                loose = ipaddress.ip_network(entry, strict=False)
            except ValueError:
                raise ValueError(f"[{i}]: {entry!r} is not an address or a network (CIDR)") from None
            raise ValueError(f"[{i}]: {entry!r} has host bits set (did you mean {str(loose)!r}?)") from exc
    return AllowList(tuple(networks))


@dataclass(frozen=True)
class ViscaConfig:
    """``[visca]``: the VISCA over IP server (``docs/visca.md``); off unless ``bind`` or ``--visca``."""

    bind: str = _f(
        "",
        "[HOST:]PORT (UDP) the VISCA server listens on (a bare port: 127.0.0.1; usual 52381); empty: off",
        check=_check_bind,
    )
    allow: list[str] = _f(
        LOOPBACK_ONLY,
        "source networks (CIDR) whose packets are read; all others are dropped unread",
    )
    pan_units_per_deg: float = _f(
        14.4,
        "VISCA pan position units per degree (Sony EVI-D100, PTZOptics: 14.4)",
        lo=0.0,
        hi=10000.0,
        lo_open=True,
    )
    tilt_units_per_deg: float = _f(
        14.4, "VISCA tilt position units per degree", lo=0.0, hi=10000.0, lo_open=True
    )
    pan_positive: Literal["right", "left"] = _f(
        "right", "the way a positive VISCA pan turns: right (Sony) or left"
    )
    drive_speed_deg_s: float = _f(
        60.0,
        "angular speed at VISCA speed 18h (lower speeds in proportion)",
        unit="deg/s",
        lo=0.0,
        hi=100000.0,
        lo_open=True,
    )


@dataclass(frozen=True)
class RotatorConfig:
    """``[rotator]``: the rotctld server, hamlib's NET rotator protocol (``docs/rotctld.md``); off
    unless ``bind`` or ``--rotctld``."""

    bind: str = _f(
        "",
        "[HOST:]PORT (TCP) the rotctld server listens on (a bare port: 127.0.0.1; usual 4533); empty: off",
        check=_check_bind,
    )
    allow: list[str] = _f(
        LOOPBACK_ONLY,
        "source networks (CIDR) that may connect; all others are closed unread",
    )
    move_speed_deg_s: float = _f(
        30.0, "angular speed of rotctld's M at speed 100", unit="deg/s", lo=0.0, hi=100000.0, lo_open=True
    )
    north_pan_deg: float | None = _f(
        None,
        "pan at which the rig faces north (az = north_pan_deg - pan); unset: site.north_pan_deg, or 0 "
        "without a [site]",
        unit="deg",
        lo=-360.0,
        hi=360.0,
    )

    def north_pan_rad(self, site: SiteConfig | None) -> float:
        """The pan (rad) that faces north: this table's ``north_pan_deg``, else the site's, else 0."""
        if self.north_pan_deg is not None:
            return math.radians(self.north_pan_deg)
        return site.north_pan_rad if site is not None else 0.0


def _check_mavlink_url(url: str) -> str | None:
    if url and (url != url.strip() or any(c.isspace() for c in url)):
        return f"{url!r} has spaces (give udpin:HOST:PORT, udpout:..., tcp:..., tcpin:... or DEVICE[,BAUD])"
    return None


def _check_signing_key_file(path: str) -> str | None:
    if path and (path != path.strip() or "\n" in path):
        return f"{path!r} is not a file path"
    return None


@dataclass(frozen=True)
class MavlinkConfig:
    """``[mavlink]``: the MAVLink Gimbal Protocol v2 server (``docs/mavlink.md``); on with
    ``bridge run --mavlink URL``."""

    url: str = _f(
        "",
        "the link: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or DEVICE[,BAUD]; "
        "empty: off unless --mavlink",
        check=_check_mavlink_url,
    )
    system_id: int = _f(1, "MAVLink system id of the rig", lo=1, hi=255)
    component_id: int = _f(154, "MAVLink component id of the rig (154: MAV_COMP_ID_GIMBAL)", lo=1, hi=255)
    heartbeat_hz: float = _f(1.0, "HEARTBEAT rate", unit="Hz", lo=0.1, hi=50.0)
    attitude_status_hz: float = _f(10.0, "GIMBAL_DEVICE_ATTITUDE_STATUS rate", unit="Hz", lo=0.1, hi=200.0)
    manager_status_hz: float = _f(5.0, "GIMBAL_MANAGER_STATUS rate", unit="Hz", lo=0.1, hi=50.0)
    controller_timeout_s: float = _f(
        3.0,
        "a controller not heard from this long (its heartbeats included) loses gimbal control, and a "
        "rate it holds ends",
        unit="s",
        lo=0.5,
        hi=3600.0,
    )
    signing_key_file: str = _f(
        "",
        "MAVLink 2 signing: file with the passphrase (key = its SHA-256, as MAVProxy's `signing setup`); "
        "empty: unsigned",
        check=_check_signing_key_file,
    )
    accept_unsigned: bool = _f(False, "with signing on: still take unsigned messages (a migration aid)")


@dataclass(frozen=True)
class SiteConfig:
    """``[site]``: where the rig stands and which way it faces (``docs/look-at.md``); absent: unknown."""

    lat_deg: float = _f(
        0.0,
        "geodetic latitude of the rig (WGS84), north positive",
        unit="deg",
        lo=-90.0,
        hi=90.0,
        required=True,
    )
    lon_deg: float = _f(
        0.0, "longitude of the rig (WGS84), east positive", unit="deg", lo=-180.0, hi=180.0, required=True
    )
    alt_m: float = _f(
        0.0,
        "height of the rig above the WGS84 ellipsoid (not above sea level)",
        unit="m",
        lo=-11000.0,
        hi=1e5,
    )
    north_pan_deg: float = _f(
        0.0,
        "pan at which the camera faces true north (rotctld's rotator.north_pan_deg defaults to it)",
        unit="deg",
        lo=-360.0,
        hi=360.0,
    )

    @property
    def lat_rad(self) -> float:
        return _rad(self.lat_deg)

    @property
    def lon_rad(self) -> float:
        return math.radians(self.lon_deg)

    @property
    def north_pan_rad(self) -> float:
        return math.radians(self.north_pan_deg)


@dataclass(frozen=True)
class Config:
    """The whole file. ``source`` is where it came from (``<defaults>`` when built in)."""

    bus: BusConfig = _f(BusConfig(), "the serial bus")
    joints: list[JointConfig] = _f(_default_joints(), "the joints, one table per servo")
    motion: MotionConfig = _f(MotionConfig(), "control rate and limits")
    input: InputConfig = _f(InputConfig(), "the trackball")
    mapping: MappingConfig = _f(MappingConfig(), "how motion becomes orientation")
    buttons: dict[str, str] = _f(
        {"1": "fine", "2": "home", "3": "hold", "4": "store:a", "5": "recall:a"},
        "HID button number -> action",
        check=None,
    )
    wheel: dict[str, str] = _f(
        {"up": "none", "down": "none", "left": "none", "right": "none"},
        "wheel direction (up, down, left, right) -> action",
    )
    hat: dict[str, str] = _f(
        {d: {"up": "recall:a", "down": "home"}.get(d, "none") for d in HAT_DIRECTIONS},
        "hat direction (up, up-right, right, ... up-left) of a joystick or game pad -> action",
    )
    presets: dict[str, PresetConfig] = _f({}, "named poses (home is [motion] home_*)")
    policy: PolicyConfig = _f(PolicyConfig(), "fault and shutdown policies")
    socket: SocketConfig = _f(SocketConfig(), "control and telemetry socket")
    web: WebConfig = _f(WebConfig(), "the web console")
    daemon: DaemonConfig = _f(DaemonConfig(), "how the loop runs: real-time scheduling")
    remote: RemoteConfig = _f(RemoteConfig(), "remote operation over Zenoh")
    site: SiteConfig | None = _f(None, "where the rig stands (look and track); absent: unknown")
    visca: ViscaConfig = _f(ViscaConfig(), "the VISCA over IP server")
    rotator: RotatorConfig = _f(RotatorConfig(), "the rotctld server")
    mavlink: MavlinkConfig = _f(MavlinkConfig(), "the MAVLink gimbal server")
    source: str = field(default="<defaults>", compare=False, metadata={"internal": True})

    def joint(self, axis: str) -> JointConfig | None:
        """The joint driving ``axis`` (pan, tilt or roll), if the rig has one."""
        return next((j for j in self.joints if j.axis == axis), None)

    @property
    def has_roll(self) -> bool:
        return self.joint("roll") is not None

    @property
    def north_pan_deg(self) -> float:
        """The pan at which the camera faces true north: ``site.north_pan_deg`` where a ``[site]`` is
        given, else 0 (a look in azimuth/elevation needs no site). The one key for it; rotctld's
        ``rotator.north_pan_deg`` defaults to this."""
        return self.site.north_pan_deg if self.site is not None else 0.0

    def for_device(self, vendor_id: int, product_id: int, usage_page: int, usage: int) -> Config:
        """The config a device uses: every ``[[input.profiles]]`` table that matches it applies, in the
        file's order (a later one wins a key both name): its ``mapping`` keys replace those of
        ``[mapping]``, its ``buttons`` and ``hat`` entries those of ``[buttons]`` and ``[hat]``."""
        cfg = self
        for profile in self.input.profiles:
            if not profile.device_match.matches(vendor_id, product_id, usage_page, usage):
                continue
            cfg = dataclasses.replace(
                cfg,
                mapping=dataclasses.replace(cfg.mapping, **profile.mapping),
                buttons={**cfg.buttons, **profile.buttons},
                hat={**cfg.hat, **profile.hat},
            )
        return cfg

    def with_overrides(self, *, port: str | None = None, baud: int | None = None) -> Config:
        """The config with the CLI's ``--port``/``--baud`` applied (checked like the file's values)."""
        bus = self.bus
        if port is not None:
            if not port:
                raise InputError("--port: must not be empty")
            bus = dataclasses.replace(bus, port=port)
        if baud is not None:
            _check_range(baud, BusConfig, "baud", "--baud")
            bus = dataclasses.replace(bus, baud=baud)
        return dataclasses.replace(self, bus=bus)


_WHEEL_KEYS = ("up", "down", "left", "right")


def _rad(deg: float) -> float:
    """Degrees -> rad, with +-90 and +-180 exactly +-pi/2 and +-pi (a tilt limit of 90 is the zenith)."""
    if deg == 90.0:
        return math.pi / 2
    if deg == -90.0:
        return -math.pi / 2
    if abs(deg) == 180.0:
        return math.copysign(math.pi, deg)
    return math.radians(deg)


# --- loading --------------------------------------------------------------------------------------------


def default_config_path() -> Path | None:
    """``configs/default.toml`` of the checkout this package runs from, or of the working directory."""
    here = Path(__file__).resolve().parent.parent / "configs" / "default.toml"
    if here.is_file():
        return here
    cwd = Path.cwd() / "configs" / "default.toml"
    return cwd if cwd.is_file() else None


def load_config(path: str | os.PathLike[str]) -> Config:
    """Read and check the TOML file at ``path``; :class:`InputError` names the file and the key."""
    p = Path(path)
    name = os.fspath(path)
    try:
        if p.is_dir():
            raise InputError(f"{name}: is a directory, not a config file")
        with p.open("rb") as fh:
            data = fh.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise InputError(f"{name}: no such file") from None
    except OSError as exc:
        raise InputError(f"{name}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_CONFIG_BYTES:
        raise InputError(f"{name}: larger than {MAX_CONFIG_BYTES} bytes; not a config file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{name}: not UTF-8 text (byte {exc.start})") from None
    return parse_config(text, name)


def parse_config(text: str, source: str = "<config>") -> Config:
    """Parse and check config text; ``source`` names it in errors."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    except ValueError as exc:  # tomllib's int() of an integer longer than Python converts (4300 digits)
        raise InputError(f"{source}: not valid TOML: {str(exc).split(';')[0]}") from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise InputError(f"{source}: not valid TOML: arrays or tables nested too deeply") from None
    cfg = _build(Config, raw, source, "")
    cfg = dataclasses.replace(cfg, source=source)
    _check_whole(cfg, source)
    return cfg


T = TypeVar("T")


def _suggest(key: str, valid: Sequence[str]) -> str:
    near = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
    return f" (did you mean {near[0]!r}?)" if near else ""


def _where(source: str, path: str) -> str:
    return f"{source}: {path}" if path else source


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is types.UnionType or origin is typing.Union:
        return " or ".join(_type_name(a) for a in get_args(tp) if a is not type(None))
    if origin is Literal:
        return " or ".join(repr(a) for a in get_args(tp))
    if origin in (list, Sequence):
        return "an array"
    if origin in (dict, Mapping):
        return "a table"
    if dataclasses.is_dataclass(tp):
        return "a table"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(tp, str(tp))


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, str):
        return f"the string {value!r}"
    return repr(value)


def _build(cls: type[T], raw: Any, source: str, path: str) -> T:
    if not isinstance(raw, dict):
        raise InputError(f"{_where(source, path)}: expected a table, got {_describe(raw)}")
    hints = typing.get_type_hints(cls)
    schema: Any = cls  # a dataclass type (T is unbounded: dataclasses.fields wants a DataclassInstance)
    fields = {f.name: f for f in dataclasses.fields(schema) if not f.metadata.get("internal")}
    for key in raw:
        if key not in fields:
            where = _where(source, f"{path}.{key}" if path else key)
            raise InputError(f"{where}: unknown key{_suggest(key, list(fields))}")
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in raw:
            if f.metadata.get("required"):
                where = _where(source, f"{path}.{name}" if path else name)
                raise InputError(f"{where}: missing (a [{path}] table needs it)")
            continue
        key_path = f"{path}.{name}" if path else name
        values[name] = _value(hints[name], raw[name], source, key_path, f)
    return cls(**values)


def _value(tp: Any, value: Any, source: str, path: str, f: dataclasses.Field[Any] | None) -> Any:
    where = _where(source, path)
    if f is not None and f.metadata.get("overrides") is not None:
        return _overrides(f.metadata["overrides"], value, source, path)
    origin = get_origin(tp)
    if origin is types.UnionType or origin is typing.Union:
        present = [a for a in get_args(tp) if a is not type(None)]
        if len(present) == 1:  # an optional table or key (TOML has no null: a given value is one)
            return _value(present[0], value, source, path, f)
        raise TypeError(f"unsupported config type at {path}")
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return _build(tp, value, source, path)
    if origin is list:
        (item,) = get_args(tp)
        if not isinstance(value, list):
            raise InputError(f"{where}: expected {_type_name(tp)}, got {_describe(value)}")
        return [_value(item, v, source, f"{path}[{i}]", None) for i, v in enumerate(value)]
    if origin is dict:
        _, item = get_args(tp)
        if not isinstance(value, dict):
            raise InputError(f"{where}: expected a table, got {_describe(value)}")
        return {k: _value(item, v, source, f"{path}.{k}", None) for k, v in value.items()}
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices or isinstance(value, bool):
            hint = _suggest(value, [str(c) for c in choices]) if isinstance(value, str) else ""
            raise InputError(
                f"{where}: {_describe(value)} is not one of {', '.join(map(str, choices))}{hint}"
            )
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(f"{where}: expected true or false, got {_describe(value)}")
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{where}: expected an integer, got {_describe(value)}")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where}: expected a number, got {_describe(value)}")
        try:
            value = float(value)
        except OverflowError:  # an integer beyond the float range
            raise InputError(
                f"{where}: expected a finite number, got an integer of {len(str(value))} digits"
            ) from None
        if not math.isfinite(value):
            raise InputError(f"{where}: expected a finite number, got {value!r}")
    elif tp is str:
        if not isinstance(value, str):
            raise InputError(f"{where}: expected a string, got {_describe(value)}")
    else:
        raise TypeError(f"unsupported config type {tp!r} at {path}")
    if f is not None:
        _check_meta(value, f.metadata, where)
    return value


def _overrides(cls: type, raw: Any, source: str, path: str) -> dict[str, Any]:
    """Some keys of the config table ``cls`` (a profile's mapping), each checked as in that table."""
    if not isinstance(raw, dict):
        raise InputError(f"{_where(source, path)}: expected a table, got {_describe(raw)}")
    hints = typing.get_type_hints(cls)
    schema: Any = cls
    fields = {f.name: f for f in dataclasses.fields(schema) if not f.metadata.get("internal")}
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key not in fields:
            raise InputError(f"{_where(source, f'{path}.{key}')}: unknown key{_suggest(key, list(fields))}")
        out[key] = _value(hints[key], value, source, f"{path}.{key}", fields[key])
    return out


def _check_meta(value: Any, meta: Mapping[str, Any], where: str) -> None:
    lo, hi, unit = meta.get("lo"), meta.get("hi"), meta.get("unit") or ""
    u = f" {unit}" if unit else ""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
            rel = "must be above" if meta.get("lo_open") else "is below the minimum"
            raise InputError(f"{where}: {value!r}{u} {rel} {lo!r}{u}")
        if hi is not None and value > hi:
            raise InputError(f"{where}: {value!r}{u} is above the maximum {hi!r}{u}")
    check = meta.get("check")
    if check is not None:
        problem = check(value)
        if problem:
            raise InputError(f"{where}: {problem}")


def _check_range(value: Any, cls: type, name: str, where: str) -> None:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    _check_meta(value, f.metadata, where)


def _check_whole(cfg: Config, source: str) -> None:
    """Rules across keys: joints, actions, presets."""
    if not cfg.joints:
        raise InputError(f"{source}: joints: at least one joint is needed")
    for what in ("id", "name", "axis"):
        first: dict[object, int] = {}
        for i, j in enumerate(cfg.joints):
            value = getattr(j, what)
            if value in first:
                raise InputError(
                    f"{source}: joints[{i}].{what}: {value!r} is already used by joints[{first[value]}]"
                )
            first[value] = i
    for i, j in enumerate(cfg.joints):
        where = f"{source}: joints[{i}]"
        if not j.min_deg < j.max_deg:
            raise InputError(f"{where}.min_deg: {j.min_deg!r} must be below max_deg {j.max_deg!r}")
        if j.axis == "tilt" and not (j.min_deg >= -180.0 and j.max_deg <= 180.0):
            raise InputError(
                f"{where}: a tilt joint's limits must lie within [-180, 180] deg (tilt is elevation; past "
                "+-90 the camera looks back over the top)"
            )
        if j.mode == "position" and j.max_deg - j.min_deg > 360.0:
            raise InputError(
                f"{where}.max_deg: limits span {j.max_deg - j.min_deg:g} deg, more than the one turn of "
                'position mode; use mode = "extended_position"'
            )
        if MODEL_PROTOCOLS[j.model] != cfg.bus.protocol:
            raise InputError(
                f"{where}.model: {j.model} speaks Protocol {MODEL_PROTOCOLS[j.model]} but "
                f"bus.protocol is {cfg.bus.protocol}"
            )
        if j.model == "AX-12A" and j.mode != "position":
            raise InputError(f"{where}.mode: the AX-12A has no extended position mode")
        for k, name in enumerate(j.shutdown):
            if name not in SHUTDOWN_BITS:
                hint = _suggest(name, list(SHUTDOWN_BITS))
                raise InputError(
                    f"{where}.shutdown[{k}]: unknown hardware error {name!r}{hint}"
                    f" (one of {', '.join(SHUTDOWN_BITS)})"
                )
    if cfg.joint("pan") is None or cfg.joint("tilt") is None:
        raise InputError(f"{source}: joints: a pan joint and a tilt joint are needed")
    _check_buttons(cfg.buttons, f"{source}: buttons")
    for key, action in cfg.wheel.items():
        if key not in _WHEEL_KEYS:
            raise InputError(f"{source}: wheel.{key}: unknown key{_suggest(key, _WHEEL_KEYS)}")
        try:
            parse_action(action)
        except ValueError as exc:
            raise InputError(f"{source}: wheel.{key}: {exc}") from None
    _check_hat(cfg.hat, f"{source}: hat")
    for i, profile in enumerate(cfg.input.profiles):
        _check_buttons(profile.buttons, f"{source}: input.profiles[{i}].buttons")
        _check_hat(profile.hat, f"{source}: input.profiles[{i}].hat")
    for name in cfg.presets:
        if not name or not all(c.isalnum() or c in "-_" for c in name):
            raise InputError(f"{source}: presets.{name}: preset names are letters, digits, - and _")
    _check_poses(cfg, source)
    for name in ("listen", "connect"):
        problem = _check_endpoints(getattr(cfg.remote, name))
        if problem:
            raise InputError(f"{source}: remote.{name}{problem}")
    problem = _check_cpus(cfg.daemon.cpu)
    if problem:
        raise InputError(f"{source}: daemon.cpu: {problem}")
    for table, allow in (("visca", cfg.visca.allow), ("rotator", cfg.rotator.allow)):
        try:
            parse_allow(allow)
        except ValueError as exc:
            text = str(exc)
            raise InputError(f"{source}: {table}.allow{'' if text.startswith('[') else ': '}{text}") from None


def _check_buttons(buttons: Mapping[str, str], where: str) -> None:
    for key, action in buttons.items():
        if not (key.isdigit() and 1 <= int(key) <= 32):
            raise InputError(f"{where}.{key}: button numbers are 1 to 32")
        try:
            parse_action(action)
        except ValueError as exc:
            raise InputError(f"{where}.{key}: {exc}") from None


def _check_hat(hat: Mapping[str, str], where: str) -> None:
    for key, action in hat.items():
        if key not in HAT_DIRECTIONS:
            hint = _suggest(key, HAT_DIRECTIONS)
            raise InputError(f"{where}.{key}: unknown direction{hint} (one of {', '.join(HAT_DIRECTIONS)})")
        try:
            parse_action(action)
        except ValueError as exc:
            raise InputError(f"{where}.{key}: {exc}") from None


def _check_poses(cfg: Config, source: str) -> None:
    """The home pose and every preset lie within the joint limits: a pose outside them is refused,
    naming the key, as a goto to it is (it would be clamped to somewhere else without a word)."""
    poses: list[tuple[str, str, float]] = [
        ("motion.home_pan_deg", "pan", cfg.motion.home_pan_deg),
        ("motion.home_tilt_deg", "tilt", cfg.motion.home_tilt_deg),
    ]
    for name, p in cfg.presets.items():
        poses += [
            (f"presets.{name}.pan_deg", "pan", p.pan_deg),
            (f"presets.{name}.tilt_deg", "tilt", p.tilt_deg),
        ]
        poses.append((f"presets.{name}.roll_deg", "roll", p.roll_deg))
    for key, axis, deg in poses:
        joint = cfg.joint(axis)
        if joint is None:
            if axis == "roll" and deg != 0.0:
                raise InputError(f"{source}: {key}: {deg:g}: this rig has no roll joint")
            continue
        if not joint.min_deg <= deg <= joint.max_deg:
            raise InputError(
                f"{source}: {key}: {deg:g} is outside the joint limits "
                f"[{joint.min_deg:g}, {joint.max_deg:g}] of {joint.name}"
            )


# --- writing --------------------------------------------------------------------------------------------


def dump_config(cfg: Config) -> str:
    """The configuration as TOML (every key, defaults included), as ``--print-config`` shows it."""
    lines = [f"# merged configuration (from {cfg.source})"]

    def emit_table(header: str, obj: Any) -> None:
        lines.append("")
        lines.append(header)
        nested: list[tuple[str, list[Any]]] = []
        hints = typing.get_type_hints(type(obj))
        for f in dataclasses.fields(obj):
            if f.metadata.get("internal"):
                continue
            value = getattr(obj, f.name)
            if value is None:  # an optional key left unset (TOML has no null)
                lines.append(f"# {f.name}: unset ({f.metadata['doc']})")
                continue
            if _is_table_array(hints[f.name]):
                nested.append((f.name, value))  # an array of tables: written after this table's keys
                continue
            text = f"{value:#o}" if f.name == "mode" and isinstance(value, int) else _toml_value(value)
            lines.append(f"{f.name} = {text}")
        for name, tables in nested:
            for t in tables:
                emit_table(f"[[{header.strip('[]')}.{name}]]", t)

    for f in dataclasses.fields(cfg):
        if f.metadata.get("internal"):
            continue
        value = getattr(cfg, f.name)
        if value is None:  # an optional table that is absent
            continue
        if dataclasses.is_dataclass(value):
            emit_table(f"[{f.name}]", value)
        elif f.name == "joints":
            for j in value:
                emit_table("[[joints]]", j)
        elif f.name == "presets":
            for name, preset in value.items():
                emit_table(f"[presets.{_toml_key(name)}]", preset)
        else:
            lines.append("")
            lines.append(f"[{f.name}]")
            for k, v in value.items():
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


def _is_table_array(tp: Any) -> bool:
    """``list[SomeConfigTable]`` (``[[input.profiles]]``)."""
    args = get_args(tp)
    return get_origin(tp) is list and len(args) == 1 and dataclasses.is_dataclass(args[0])


#: What a TOML basic string must escape: the quote, the backslash, and control characters but tab.
_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\"} | {
    chr(c): f"\\u{c:04x}" for c in (*range(0x20), 0x7F) if c != 0x09
}


def _toml_key(k: str) -> str:
    # a bare key is ASCII letters, digits, - and _ only (a preset may be named with any letter: quoted)
    return k if k and all(c.isascii() and (c.isalnum() or c in "-_") for c in k) else _toml_value(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(_TOML_ESCAPES.get(c, c) for c in v) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")


def reference_markdown() -> str:
    """The key reference of ``docs/config.md`` (a test keeps that page equal to it): one table per
    config table, each key with its type, default, unit/range and one-line meaning."""
    out: list[str] = []
    defaults = Config()

    def num(x: float) -> str:
        return str(int(x)) if float(x).is_integer() and abs(x) < 1e7 else f"{x:g}"

    def table(title: str, obj: Any, note: str = "") -> None:
        out.extend([f"### `{title}`", ""])
        if note:
            out.extend([note, ""])
        out.extend(["| key | type | default | range / unit | meaning |", "|---|---|---|---|---|"])
        hints = typing.get_type_hints(type(obj))
        for f in dataclasses.fields(obj):
            if f.metadata.get("internal"):
                continue
            meta = f.metadata
            value = getattr(obj, f.name)
            if value is None:
                shown = "unset"
            else:
                shown = f"{value:#o}" if f.name == "mode" and isinstance(value, int) else _toml_value(value)
                shown = "required" if meta.get("required") else f"`{shown}`"
            lo, hi, unit = meta.get("lo"), meta.get("hi"), meta.get("unit") or ""
            rng = ""
            if lo is not None and hi is not None:
                rng = f"{'(' if meta.get('lo_open') else '['}{num(lo)}, {num(hi)}]"
            rng = " ".join(x for x in (rng, unit) if x)
            out.append(
                f"| `{f.name}` | {_type_name(hints[f.name])} | {shown} | {rng} | {meta.get('doc', '')} |"
            )
        out.append("")

    for f in dataclasses.fields(Config):
        value = getattr(defaults, f.name)
        if dataclasses.is_dataclass(value):
            table(f"[{f.name}]", value)
        elif f.name == "joints":
            table(
                "[[joints]]",
                JointConfig(),
                "One table per servo. The defaults below are those of a joint table; the default rig has "
                "two: pan (ID 1, -170..170 deg) and tilt (ID 2, -60..85 deg), as in configs/default.toml.",
            )
        elif f.name == "presets":
            table(
                "[presets.NAME]",
                PresetConfig(),
                "Named poses for `recall:NAME` and `bridge ctl preset NAME`.",
            )
        if f.name == "input":
            table(
                "[[input.profiles]]",
                ProfileConfig(),
                "Optional, any number: settings for some devices over the top-level ones. Every profile "
                "that matches the device opened applies, in the file's order (a later one wins a key both "
                "name); see [Per-device profiles](#per-device-profiles).",
            )
        elif f.name == "site":
            table(
                "[site]",
                SiteConfig(),
                "Optional: without it the rig's position is unknown (`look --geo` and `track` are refused). "
                "Given, it needs `lat_deg` and `lon_deg`; see docs/look-at.md.",
            )
    return "\n".join(out)
