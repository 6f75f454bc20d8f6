"""Servo units: the one place in the project where raw Dynamixel ticks exist. Pure code.

Per model (:class:`ModelUnits`): X-series servos count 4096 ticks per turn (0.088 deg/tick), the AX-12A
1024 ticks per 300 degrees on Protocol 1.0; velocity is 0.229 rpm per unit on X-series (0.111 rpm on the
AX-12A's Moving Speed), Profile Acceleration 214.577 rev/min^2 per unit.

Per joint (:class:`JointUnits`): ``tick = zero_tick + direction * angle / (360 deg / ticks_per_turn)``,
rounded to the nearest tick; the default rig's ``tick = 2048 + angle_deg / (360/4096)``. Extended position
mode (multi-turn) uses the same formula over +-256 turns; position mode is one turn, 0..4095. The joint's
limits become the tick range ``[min_tick, max_tick]``, rounded inward so a tick in range is never an angle
out of range; these are also the Min/Max Position Limit written to the servo.

:class:`RigUnits` converts every joint at once for the per-tick path (goals to ticks with clamping,
present ticks and velocities to radians). :func:`describe` and :func:`parse_value` give a control-table
value its physical meaning for ``bridge servo``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from bridge.config import JointConfig
from bridge.errors import InputError
from bridge.servo.control_table import Item, ModelTable, decode_hardware_error
from bridge.servo.protocols import protocol_of

__all__ = [
    "MODEL_UNITS",
    "JointUnits",
    "ModelUnits",
    "RigUnits",
    "UnitsError",
    "describe",
    "parse_value",
    "physical",
    "profile_acceleration_raw",
    "profile_velocity_raw",
    "shutdown_mask",
]

_EPS = 1e-9


class UnitsError(InputError, ValueError):
    """A joint the model cannot represent; ``key`` is the config key at fault (``joints[0].min_deg``)."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key


@dataclass(frozen=True)
class ModelUnits:
    """What one raw unit means on a model."""

    name: str
    ticks_per_turn: float
    position_range: tuple[int, int]  # valid ticks in (single-turn) position mode
    extended_range: tuple[int, int] | None  # valid ticks in extended position mode (None: no such mode)
    velocity_rpm: float  # Present/Goal Velocity (X), Moving Speed (AX)
    profile_acceleration_rpm2: float | None
    current_ma: float | None = None
    profile_velocity_max: int = 32767  # Profile Velocity (X); Moving Speed's 1023 on the AX-12A

    @property
    def degrees_per_tick(self) -> float:
        return 360.0 / self.ticks_per_turn

    @property
    def ticks_per_rad(self) -> float:
        return self.ticks_per_turn / (2.0 * math.pi)

    @property
    def rad_per_tick(self) -> float:
        return (2.0 * math.pi) / self.ticks_per_turn


_X_EXTENDED = (-1_048_575, 1_048_575)
MODEL_UNITS: Mapping[str, ModelUnits] = {
    "XL430-W250": ModelUnits("XL430-W250", 4096.0, (0, 4095), _X_EXTENDED, 0.229, 214.577),
    "XM430-W350": ModelUnits("XM430-W350", 4096.0, (0, 4095), _X_EXTENDED, 0.229, 214.577, 2.69),
    "XC330-M288": ModelUnits("XC330-M288", 4096.0, (0, 4095), _X_EXTENDED, 0.229, 214.577, 1.0),
    "XL330-M288": ModelUnits("XL330-M288", 4096.0, (0, 4095), _X_EXTENDED, 0.229, 214.577, 1.0),
    "XL330-M077": ModelUnits("XL330-M077", 4096.0, (0, 4095), _X_EXTENDED, 0.229, 214.577, 1.0),
    # 1024 ticks span 300 degrees: 1228.8 per turn
    "AX-12A": ModelUnits("AX-12A", 1024 * 360 / 300, (0, 1023), None, 0.111, None, None, 1023),
}


def _deg_to_rpm(deg_s: float) -> float:
    return deg_s / 6.0


def profile_velocity_raw(deg_s: float, model: str) -> int:
    """Profile Velocity (X) or Moving Speed (AX) for ``deg_s``; 0 stays 0 (no profile / full speed)."""
    u = MODEL_UNITS[model]
    if deg_s <= 0:
        return 0
    raw = max(1, round(_deg_to_rpm(deg_s) / u.velocity_rpm))
    return min(raw, u.profile_velocity_max)


def profile_acceleration_raw(deg_s2: float, model: str) -> int:
    """Profile Acceleration for ``deg_s2`` (rev/min^2 = deg/s^2 * 10); 0 stays 0. AX-12A: always 0."""
    u = MODEL_UNITS[model]
    if deg_s2 <= 0 or u.profile_acceleration_rpm2 is None:
        return 0
    return min(32767, max(1, round(deg_s2 * 10.0 / u.profile_acceleration_rpm2)))


def shutdown_mask(names: Sequence[str], protocol: int = 2) -> int:
    """The Shutdown register for these hardware-error names (Protocol 1.0: the AX bits that exist)."""
    return protocol_of(protocol).shutdown_mask(tuple(names))


@dataclass(frozen=True)
class JointUnits:
    """Angle <-> tick for one joint (``direction`` +1/-1, ``zero_tick`` = the tick at angle 0)."""

    model: ModelUnits
    direction: int
    zero_tick: int
    extended: bool
    min_rad: float
    max_rad: float
    min_tick: int
    max_tick: int

    @classmethod
    def of(cls, joint: JointConfig, index: int = 0) -> JointUnits:
        """The joint's units; :class:`UnitsError` when its limits are outside what the servo can reach."""
        model = MODEL_UNITS[joint.model]
        extended = joint.mode == "extended_position"
        if extended and model.extended_range is None:
            raise UnitsError(f"joints[{index}].mode", f"the {model.name} has no extended position mode")
        lo_valid, hi_valid = (
            model.extended_range if extended and model.extended_range else model.position_range
        )
        per_deg = model.ticks_per_turn / 360.0
        a = joint.zero_tick + joint.direction * joint.min_deg * per_deg
        b = joint.zero_tick + joint.direction * joint.max_deg * per_deg
        lo_f, hi_f = min(a, b), max(a, b)
        min_tick, max_tick = math.ceil(lo_f - _EPS), math.floor(hi_f + _EPS)
        lo_key, hi_key = ("min_deg", "max_deg") if joint.direction > 0 else ("max_deg", "min_deg")
        mode = "extended position mode" if extended else "position mode"
        if min_tick < lo_valid:
            deg = joint.min_deg if lo_key == "min_deg" else joint.max_deg
            raise UnitsError(
                f"joints[{index}].{lo_key}",
                f"{deg:g} deg is tick {min_tick} with zero_tick {joint.zero_tick}, outside "
                f"{lo_valid}..{hi_valid} of {mode} on the {model.name}",
            )
        if max_tick > hi_valid:
            deg = joint.max_deg if hi_key == "max_deg" else joint.min_deg
            raise UnitsError(
                f"joints[{index}].{hi_key}",
                f"{deg:g} deg is tick {max_tick} with zero_tick {joint.zero_tick}, outside "
                f"{lo_valid}..{hi_valid} of {mode} on the {model.name}",
            )
        return cls(
            model,
            joint.direction,
            joint.zero_tick,
            extended,
            joint.min_rad,
            joint.max_rad,
            min_tick,
            max_tick,
        )

    def ticks(self, angle: float) -> int:
        """The nearest tick to joint angle ``angle`` (rad), not clamped."""
        return round(self.zero_tick + self.direction * angle * self.model.ticks_per_rad)

    def angle(self, tick: int) -> float:
        """The joint angle (rad) at ``tick``."""
        return (tick - self.zero_tick) * self.direction * self.model.rad_per_tick

    def rate(self, raw_velocity: int) -> float:
        """A velocity register value (0.229 rpm units on X-series) as joint rad/s."""
        return raw_velocity * self.direction * self.model.velocity_rpm * (2.0 * math.pi / 60.0)

    def clamp_tick(self, tick: int) -> int:
        return self.min_tick if tick < self.min_tick else self.max_tick if tick > self.max_tick else tick


class RigUnits:
    """Every joint's conversions at once, for the per-tick path."""

    def __init__(self, joints: Sequence[JointUnits], names: Sequence[str]) -> None:
        self.joints = tuple(joints)
        self.names = tuple(names)
        self._zero = tuple(j.zero_tick for j in self.joints)
        self._per_rad = tuple(j.direction * j.model.ticks_per_rad for j in self.joints)
        self._per_tick = tuple(j.direction * j.model.rad_per_tick for j in self.joints)
        self._rad_s = tuple(j.direction * j.model.velocity_rpm * (2.0 * math.pi / 60.0) for j in self.joints)
        self._limits = tuple(
            (j.min_rad, j.max_rad, j.min_tick, j.max_tick, j.zero_tick, j.direction * j.model.ticks_per_rad)
            for j in self.joints
        )

    def goals(self, angles: Sequence[float]) -> tuple[list[int], int]:
        """Goal ticks for joint angles (rad), each clamped into its joint's limits; and how many were."""
        if len(angles) != len(self._limits):
            raise ValueError(f"expected {len(self._limits)} goals, got {len(angles)}")
        ticks = []
        clamped = 0
        for k, a in enumerate(angles):
            lo, hi, tlo, thi, zero, per_rad = self._limits[k]
            if a - a:  # not 0.0: inf or NaN (cheaper than math.isfinite on the per-tick path)
                raise ValueError(f"goal of joint {self.names[k]} is not finite: {a!r}")
            if a < lo:
                a = lo
                clamped += 1
            elif a > hi:
                a = hi
                clamped += 1
            t = round(zero + a * per_rad)
            ticks.append(tlo if t < tlo else thi if t > thi else t)
        return ticks, clamped

    def clamp(self, ticks: Sequence[int]) -> list[int]:
        """Ticks clamped into each joint's tick range (a present position outside the limits, as a goal)."""
        return [
            tlo if t < tlo else thi if t > thi else t
            for t, (_, _, tlo, thi, _, _) in zip(ticks, self._limits, strict=True)
        ]

    def angles(self, ticks: Sequence[int]) -> tuple[float, ...]:
        return tuple([(t - z) * k for t, z, k in zip(ticks, self._zero, self._per_tick)])  # noqa: B905 (as rates)

    def rates(self, raw: Sequence[int]) -> tuple[float, ...]:
        return tuple([v * k for v, k in zip(raw, self._rad_s)])  # noqa: B905 (lengths checked by callers)


# --- control-table values with their physical meaning (bridge servo) ------------------------------------

_OPERATING_MODES = {
    0: "current",
    1: "velocity",
    3: "position",
    4: "extended position",
    5: "current-based position",
    16: "PWM",
}
_MOVING_STATUS = {0: "in position", 1: "profile ongoing", 3: "following error"}
_PROFILE_TYPES = {0x30: "trapezoidal", 0x20: "triangular", 0x10: "rectangular", 0x00: "no profile"}

#: kind -> (unit per raw value, unit name) for the kinds that are plain scales
_SCALES: Mapping[str, tuple[float, str]] = {
    "temperature": (1.0, "degC"),
    "voltage": (0.1, "V"),
    "return_delay": (2.0, "us"),
    "pwm": (0.113, "%"),
    "load": (0.1, "%"),
    "ms": (1.0, "ms"),
    "profile_acceleration": (214.577, "rev/min^2"),
}


def _scale(item: Item, table: ModelTable) -> tuple[float, str] | None:
    kind = item.kind
    u = MODEL_UNITS.get(table.name)
    if kind == "position" and u is not None:
        return u.degrees_per_tick, "deg"
    if kind in ("velocity", "profile_velocity") and u is not None:
        return u.velocity_rpm, "rpm"
    if kind == "current" and u is not None and u.current_ma is not None:
        return u.current_ma, "mA"
    if kind == "watchdog":
        return 20.0, "ms"
    return _SCALES.get(kind)


def _bits(value: int, names: Mapping[int, str]) -> str:
    set_names = [names.get(b, f"bit{b}") for b in range(8) if value & (1 << b)]
    return ", ".join(set_names) if set_names else "none"


def physical(item: Item, raw: int, table: ModelTable) -> tuple[float | str | None, str]:
    """``(value, unit)`` of a raw register value: ``(180.0, "deg")``, ``("position", "")``; ``(None, "")``
    when the raw number is all there is."""
    kind = item.kind
    if kind == "watchdog":
        if raw < 0:
            return "tripped", ""
        if raw == 0:
            return "off", ""
    if kind == "profile_velocity" and raw == 0:
        return "no profile", ""
    if kind == "velocity" and item.name == "Moving Speed" and raw == 0:  # the AX-12A's
        return "full speed", ""
    scale = _scale(item, table)
    if scale is not None:
        return raw * scale[0], scale[1]
    if kind == "baud":
        rate = table.baud_rates.get(raw)
        return (float(rate), "bit/s") if rate is not None else ("unknown", "")
    if kind == "operating_mode":
        return _OPERATING_MODES.get(raw, "unknown"), ""
    if kind == "drive_mode":
        parts = ["reverse" if raw & 1 else "normal"]
        parts.append("time-based profile" if raw & 4 else "velocity-based profile")
        if raw & 8:
            parts.append("torque on by goal update")
        return ", ".join(parts), ""
    if kind == "hardware_error":
        return ", ".join(decode_hardware_error(raw)) or "none", ""
    if kind == "ax_error":
        return ", ".join(decode_hardware_error(raw, 1)) or "none", ""
    if kind == "bool":
        return ("on" if raw else "off"), ""
    if kind == "moving_status":
        profile = _PROFILE_TYPES.get(raw & 0x30, "")
        flags = _bits(raw & 0x0F, _MOVING_STATUS)
        return f"{flags}; {profile}", ""
    if kind == "ax_speed":
        turn = "CW" if raw & 0x400 else "CCW"
        return f"{raw & 0x3FF} ({turn})", ""
    return None, ""


def describe(item: Item, raw: int, table: ModelTable) -> str:
    """``"2048 (180.00 deg)"``, ``"3 (position)"``, ``"1060"``: a value as ``bridge servo`` prints it."""
    value, unit = physical(item, raw, table)
    if value is None:
        return str(raw)
    if isinstance(value, float):
        if unit == "bit/s":
            return f"{raw} ({value:.0f} bit/s)"
        text = f"{value:.3f}".rstrip("0").rstrip(".") if unit not in ("deg",) else f"{value:.2f}"
        return f"{raw} ({text} {unit})"
    return f"{raw} ({value})"


def parse_value(item: Item, text: str, table: ModelTable) -> int:
    """A value for ``item`` from the command line: a raw integer (``2048``, ``0x800``) or a number with
    the item's unit (``90deg``, ``11.5V``, ``20ms``); ValueError saying what was expected."""
    t = text.strip()
    try:
        return int(t, 0)
    except ValueError:
        pass
    scale = _scale(item, table)
    if scale is not None:
        factor, unit = scale
        if t.lower().endswith(unit.lower()):
            number = t[: -len(unit)].strip()
            try:
                value = float(number)
            except ValueError:
                raise ValueError(f"{text!r} is not a number of {unit}") from None
            if not math.isfinite(value) or not math.isfinite(value / factor):  # 1e308rpm: inf raw units
                raise ValueError(f"{text!r} is not a finite number")
            return round(value / factor)
        raise ValueError(f"{text!r} is not an integer or a number of {unit} (e.g. 10{unit})")
    raise ValueError(f"{text!r} is not an integer")
