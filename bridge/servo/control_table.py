"""Control tables of the servo models the bus knows, by name: pure data, no I/O.

Sources: the e-manual pages ``docs/en/dxl/x/xl430-w250.md``, ``xm430-w350.md``, ``xc330-m288.md``,
``xl330-m288.md``, ``xl330-m077.md`` and ``docs/en/dxl/ax/ax-12a.md`` (ROBOTIS-GIT/emanual), and the
address lists dynamixel-sdk 4.1 ships (``dynamixel_easy_sdk/control_table/*.model``); model numbers
from its ``dynamixel.model``. Each item has a ``kind`` that :mod:`bridge.servo.units` turns into a
physical value (ticks are that module's business).

Names are the e-manual's ("Present Position"); :func:`find_item` also takes ``present_position``,
``present-position`` or any case.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = [
    "AX_12A",
    "HARDWARE_ERROR_BITS",
    "MODELS",
    "MODEL_NAMES",
    "XC330_M288",
    "XL330_M077",
    "XL330_M288",
    "XL430_W250",
    "XM430_W350",
    "Item",
    "ModelTable",
    "baud_supported",
    "decode_hardware_error",
    "find_item",
    "model_name",
    "table_for",
    "with_article",
]

#: Hardware Error Status (70) / Shutdown (63) bits on X-series servos.
HARDWARE_ERROR_BITS: Mapping[str, int] = {
    "input_voltage": 0,
    "overheating": 2,
    "encoder": 3,
    "electrical_shock": 4,
    "overload": 5,
}

#: Protocol 1.0 status error / Alarm LED / Shutdown bits on the AX-12A.
AX_ERROR_BITS: Mapping[str, int] = {
    "input_voltage": 0,
    "angle_limit": 1,
    "overheating": 2,
    "range": 3,
    "checksum": 4,
    "overload": 5,
    "instruction": 6,
}
#: The AX-12A status bits that are hardware conditions (the rest are errors in the instruction).
AX_HARDWARE_MASK = 0x01 | 0x04 | 0x20


def decode_hardware_error(bits: int, protocol: int = 2) -> tuple[str, ...]:
    """Names of the set bits: ``0x24`` -> ``("overheating", "overload")`` (the protocol's strategy)."""
    from bridge.servo.protocols import protocol_of

    return protocol_of(protocol).decode_hardware_error(bits)


@dataclass(frozen=True, slots=True)
class Item:
    """One control-table item. ``kind`` names its unit for :mod:`bridge.servo.units`."""

    name: str
    address: int
    size: int
    writable: bool
    eeprom: bool
    kind: str = "raw"
    signed: bool = False
    minimum: int | None = None
    maximum: int | None = None

    @property
    def access(self) -> str:
        return "RW" if self.writable else "R"

    @property
    def end(self) -> int:
        return self.address + self.size

    @property
    def key(self) -> str:
        """``present_position``: the name as a CLI/JSON key."""
        return _key(self.name)


@dataclass(frozen=True)
class ModelTable:
    """A model's control table and the facts about it the bus needs."""

    name: str
    model_number: int
    protocol: int
    items: tuple[Item, ...]
    eeprom_end: int  # first RAM address
    baud_rates: Mapping[int, int]  # Baud Rate register value -> bit/s
    operating_modes: frozenset[int] = frozenset()
    #: the first firmware version with Fast Sync Read (0x8A): 45 on X430/X540, 46 on X330 (e-manual)
    fast_sync_read_firmware: int = 45
    _by_key: dict[str, Item] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_key", {it.key: it for it in self.items})

    def item(self, name: str) -> Item:
        """The item called ``name`` (any case, spaces, ``_`` or ``-``); KeyError with a suggestion."""
        key = _key(name)
        try:
            return self._by_key[key]
        except KeyError:
            near = difflib.get_close_matches(key, list(self._by_key), n=1, cutoff=0.6)
            hint = f" (did you mean {self._by_key[near[0]].name!r}?)" if near else ""
            raise KeyError(f"{self.name} has no control table item {name!r}{hint}") from None

    def has(self, name: str) -> bool:
        return _key(name) in self._by_key

    @property
    def table_end(self) -> int:
        return max(it.end for it in self.items)

    def baud_index(self, baud: int) -> int | None:
        """The Baud Rate register value for ``baud`` bit/s (within 3 %, the UART tolerance), if any."""
        best = min(self.baud_rates, key=lambda k: abs(self.baud_rates[k] - baud))
        return best if abs(self.baud_rates[best] - baud) <= 0.03 * baud else None


def _key(name: str) -> str:
    return "_".join(name.lower().replace("-", " ").replace("_", " ").split())


X_BAUD_RATES: Mapping[int, int] = {
    0: 9600,
    1: 57600,
    2: 115200,
    3: 1_000_000,
    4: 2_000_000,
    5: 3_000_000,
    6: 4_000_000,
    7: 4_500_000,
}


def baud_supported(baud: int, protocol: int) -> bool:
    """Whether servos on ``protocol`` can run at ``baud`` (:meth:`BusProtocol.baud_supported`)."""
    from bridge.servo.protocols import protocol_of

    return protocol_of(protocol).baud_supported(baud)


# --- X-series -----------------------------------------------------------------------------------------


def _x_series(
    *,
    voltage_range: tuple[int, int],
    velocity_max: int,
    current_limit: bool,
    pwm_slope: bool,
    drive_mode_max: int,
    baud_max: int,
) -> tuple[Item, ...]:
    def ee(
        name: str,
        address: int,
        size: int,
        kind: str = "raw",
        *,
        signed: bool = False,
        minimum: int | None = None,
        maximum: int | None = None,
    ) -> Item:
        return Item(name, address, size, True, True, kind, signed, minimum, maximum)

    def rw(
        name: str,
        address: int,
        size: int,
        kind: str = "raw",
        *,
        signed: bool = False,
        minimum: int | None = None,
        maximum: int | None = None,
    ) -> Item:
        return Item(name, address, size, True, False, kind, signed, minimum, maximum)

    def ro(
        name: str, address: int, size: int, kind: str = "raw", *, eeprom: bool = False, signed: bool = False
    ) -> Item:
        return Item(name, address, size, False, eeprom, kind, signed)

    vlo, vhi = voltage_range
    items = [
        ro("Model Number", 0, 2, eeprom=True),
        ro("Model Information", 2, 4, eeprom=True),
        ro("Firmware Version", 6, 1, eeprom=True),
        ee("ID", 7, 1, minimum=0, maximum=252),
        ee("Baud Rate", 8, 1, "baud", minimum=0, maximum=baud_max),
        ee("Return Delay Time", 9, 1, "return_delay", minimum=0, maximum=254),
        ee("Drive Mode", 10, 1, "drive_mode", minimum=0, maximum=drive_mode_max),
        ee("Operating Mode", 11, 1, "operating_mode", minimum=0, maximum=16),
        ee("Secondary ID", 12, 1, minimum=0, maximum=255),
        ee("Protocol Type", 13, 1, minimum=1, maximum=22),
        ee("Homing Offset", 20, 4, "position", signed=True, minimum=-1_044_479, maximum=1_044_479),
        ee("Moving Threshold", 24, 4, "velocity", minimum=0, maximum=1023),
        ee("Temperature Limit", 31, 1, "temperature", minimum=0, maximum=100),
        ee("Max Voltage Limit", 32, 2, "voltage", minimum=vlo, maximum=vhi),
        ee("Min Voltage Limit", 34, 2, "voltage", minimum=vlo, maximum=vhi),
        ee("PWM Limit", 36, 2, "pwm", minimum=0, maximum=885),
        ee("Velocity Limit", 44, 4, "velocity", minimum=0, maximum=velocity_max),
        ee("Max Position Limit", 48, 4, "position", minimum=0, maximum=4095),
        ee("Min Position Limit", 52, 4, "position", minimum=0, maximum=4095),
        ee("Startup Configuration", 60, 1, minimum=0, maximum=3),
        ee("Shutdown", 63, 1, "hardware_error", minimum=0, maximum=255),
        rw("Torque Enable", 64, 1, "bool", minimum=0, maximum=1),
        rw("LED", 65, 1, "bool", minimum=0, maximum=1),
        rw("Status Return Level", 68, 1, minimum=0, maximum=2),
        ro("Registered Instruction", 69, 1, "bool"),
        ro("Hardware Error Status", 70, 1, "hardware_error"),
        rw("Velocity I Gain", 76, 2, minimum=0, maximum=16383),
        rw("Velocity P Gain", 78, 2, minimum=0, maximum=16383),
        rw("Position D Gain", 80, 2, minimum=0, maximum=16383),
        rw("Position I Gain", 82, 2, minimum=0, maximum=16383),
        rw("Position P Gain", 84, 2, minimum=0, maximum=16383),
        rw("Feedforward 2nd Gain", 88, 2, minimum=0, maximum=16383),
        rw("Feedforward 1st Gain", 90, 2, minimum=0, maximum=16383),
        rw("Bus Watchdog", 98, 1, "watchdog", signed=True, minimum=0, maximum=127),
        rw("Goal PWM", 100, 2, "pwm", signed=True, minimum=-885, maximum=885),
        rw("Goal Velocity", 104, 4, "velocity", signed=True, minimum=-velocity_max, maximum=velocity_max),
        rw("Profile Acceleration", 108, 4, "profile_acceleration", minimum=0, maximum=32767),
        rw("Profile Velocity", 112, 4, "profile_velocity", minimum=0, maximum=32767),
        rw("Goal Position", 116, 4, "position", signed=True, minimum=-1_048_575, maximum=1_048_575),
        ro("Realtime Tick", 120, 2, "ms"),
        ro("Moving", 122, 1, "bool"),
        ro("Moving Status", 123, 1, "moving_status"),
        ro("Present PWM", 124, 2, "pwm", signed=True),
        ro("Present Velocity", 128, 4, "velocity", signed=True),
        ro("Present Position", 132, 4, "position", signed=True),
        ro("Velocity Trajectory", 136, 4, "velocity", signed=True),
        ro("Position Trajectory", 140, 4, "position", signed=True),
        ro("Present Input Voltage", 144, 2, "voltage"),
        ro("Present Temperature", 146, 1, "temperature"),
    ]
    if current_limit:
        items.append(ee("Current Limit", 38, 2, "current", minimum=0, maximum=32767))
        items.append(rw("Goal Current", 102, 2, "current", signed=True, minimum=-32767, maximum=32767))
        items.append(ro("Present Current", 126, 2, "current", signed=True))
    else:
        items.append(ro("Present Load", 126, 2, "load", signed=True))
    if pwm_slope:
        items.append(ee("PWM Slope", 62, 1, minimum=1, maximum=255))
    return tuple(sorted(items, key=lambda it: it.address))


XL430_W250 = ModelTable(
    "XL430-W250",
    1060,
    2,
    _x_series(
        voltage_range=(60, 140),
        velocity_max=1023,
        current_limit=False,
        pwm_slope=False,
        drive_mode_max=13,
        baud_max=7,
    ),
    64,
    X_BAUD_RATES,
    frozenset({1, 3, 4, 16}),
)
XM430_W350 = ModelTable(
    "XM430-W350",
    1020,
    2,
    _x_series(
        voltage_range=(95, 160),
        velocity_max=1023,
        current_limit=True,
        pwm_slope=False,
        drive_mode_max=13,
        baud_max=7,
    ),
    64,
    X_BAUD_RATES,
    frozenset({0, 1, 3, 4, 5, 16}),
)
XC330_M288 = ModelTable(
    "XC330-M288",
    1240,
    2,
    _x_series(
        voltage_range=(31, 70),
        velocity_max=2047,
        current_limit=True,
        pwm_slope=True,
        drive_mode_max=5,
        baud_max=6,
    ),
    64,
    {k: v for k, v in X_BAUD_RATES.items() if k <= 6},
    frozenset({0, 1, 3, 4, 5, 16}),
    46,
)


def _xl330(name: str, number: int) -> ModelTable:
    """XL330-M288 (1200) and XL330-M077 (1190): 5 V, current sensing in 1 mA, current-based position."""
    return ModelTable(
        name,
        number,
        2,
        _x_series(
            voltage_range=(31, 70),
            velocity_max=2047,
            current_limit=True,
            pwm_slope=True,
            drive_mode_max=5,
            baud_max=6,
        ),
        64,
        {k: v for k, v in X_BAUD_RATES.items() if k <= 6},
        frozenset({0, 1, 3, 4, 5, 16}),
        46,
    )


XL330_M288 = _xl330("XL330-M288", 1200)
XL330_M077 = _xl330("XL330-M077", 1190)


# --- AX-12A (Protocol 1.0) ----------------------------------------------------------------------------


def _ax12a() -> tuple[Item, ...]:
    def ee(name: str, address: int, size: int, kind: str = "raw", lo: int = 0, hi: int = 255) -> Item:
        return Item(name, address, size, True, True, kind, False, lo, hi)

    def rw(name: str, address: int, size: int, kind: str = "raw", lo: int = 0, hi: int = 255) -> Item:
        return Item(name, address, size, True, False, kind, False, lo, hi)

    def ro(name: str, address: int, size: int, kind: str = "raw", eeprom: bool = False) -> Item:
        return Item(name, address, size, False, eeprom, kind)

    return (
        ro("Model Number", 0, 2, eeprom=True),
        ro("Firmware Version", 2, 1, eeprom=True),
        ee("ID", 3, 1, lo=0, hi=253),
        ee("Baud Rate", 4, 1, "baud", 0, 254),
        ee("Return Delay Time", 5, 1, "return_delay", 0, 254),
        ee("CW Angle Limit", 6, 2, "position", 0, 1023),
        ee("CCW Angle Limit", 8, 2, "position", 0, 1023),
        ee("Temperature Limit", 11, 1, "temperature", 0, 99),
        ee("Min Voltage Limit", 12, 1, "voltage", 50, 160),
        ee("Max Voltage Limit", 13, 1, "voltage", 50, 160),
        ee("Max Torque", 14, 2, "raw", 0, 1023),
        ee("Status Return Level", 16, 1, "raw", 0, 2),
        ee("Alarm LED", 17, 1, "ax_error", 0, 127),
        ee("Shutdown", 18, 1, "ax_error", 0, 127),
        rw("Torque Enable", 24, 1, "bool", 0, 1),
        rw("LED", 25, 1, "bool", 0, 1),
        rw("CW Compliance Margin", 26, 1),
        rw("CCW Compliance Margin", 27, 1),
        rw("CW Compliance Slope", 28, 1, "raw", 0, 254),
        rw("CCW Compliance Slope", 29, 1, "raw", 0, 254),
        rw("Goal Position", 30, 2, "position", 0, 1023),
        rw("Moving Speed", 32, 2, "velocity", 0, 2047),
        rw("Torque Limit", 34, 2, "raw", 0, 1023),
        ro("Present Position", 36, 2, "position"),
        ro("Present Speed", 38, 2, "ax_speed"),
        ro("Present Load", 40, 2, "ax_speed"),
        ro("Present Voltage", 42, 1, "voltage"),
        ro("Present Temperature", 43, 1, "temperature"),
        ro("Registered", 44, 1, "bool"),
        ro("Moving", 46, 1, "bool"),
        rw("Lock", 47, 1, "bool", 0, 1),
        rw("Punch", 48, 2, "raw", 0, 1023),
    )


AX_12A = ModelTable(
    "AX-12A",
    12,
    1,
    _ax12a(),
    24,
    {n: round(2_000_000 / (n + 1)) for n in range(255)},
)

#: Models whose control table the bus knows, by the names the config uses.
MODELS: Mapping[str, ModelTable] = {
    m.name: m for m in (XL430_W250, XM430_W350, XC330_M288, XL330_M288, XL330_M077, AX_12A)
}
_BY_NUMBER: Mapping[tuple[int, int], ModelTable] = {(m.protocol, m.model_number): m for m in MODELS.values()}

#: Model numbers -> names, for `bridge scan` (from dynamixel-sdk 4.1's dynamixel.model, Protocol 2.0;
#: the AX/MX/RX numbers from the e-manual).
MODEL_NAMES: Mapping[int, str] = {
    12: "AX-12A",
    18: "AX-18A",
    300: "AX-12W",
    29: "MX-28",
    30: "MX-28(2.0)",
    310: "MX-64",
    311: "MX-64(2.0)",
    320: "MX-106",
    321: "MX-106(2.0)",
    350: "XL-320",
    1000: "XH430-W350",
    1001: "XD430-T350",
    1010: "XH430-W210",
    1011: "XD430-T210",
    1020: "XM430-W350",
    1030: "XM430-W210",
    1040: "XH430-V350",
    1050: "XH430-V210",
    1060: "XL430-W250",
    1070: "XC430-W150",
    1080: "XC430-W240",
    1090: "2XL430-W250",
    1100: "XH540-W270",
    1101: "XD540-T270",
    1110: "XH540-W150",
    1111: "XD540-T150",
    1120: "XM540-W270",
    1130: "XM540-W150",
    1140: "XH540-V270",
    1150: "XH540-V150",
    1160: "2XC430-W250",
    1170: "XW540-T260",
    1180: "XW540-T140",
    1190: "XL330-M077",
    1200: "XL330-M288",
    1210: "XC330-T181",
    1220: "XC330-T288",
    1230: "XC330-M181",
    1240: "XC330-M288",
    1270: "XW430-T333",
    1310: "XW540-H260",
    2000: "PH42-020-S300",
    2010: "PH54-100-S500",
    2020: "PH54-200-S500",
    2100: "PM42-010-S260",
    2110: "PM54-040-S250",
    2120: "PM54-060-S250",
    35074: "RH-P12-RN",
}


def model_name(model_number: int) -> str:
    """``1060`` -> ``"XL430-W250"``; an unknown number -> ``"unknown (1234)"``."""
    return MODEL_NAMES.get(model_number, f"unknown ({model_number})")


def with_article(name: str) -> str:
    """``"an XM430-W350"``, ``"an MX-28"``, ``"an unknown (250)"``: a model name as a sentence needs it
    (a model's letters as they are read aloud, a word by its first vowel)."""
    first = name[:1]
    if first.islower():
        return f"{'an' if first in 'aeiou' else 'a'} {name}"
    return f"{'an' if first.upper() in 'AEFHILMNORSX' else 'a'} {name}"


def table_for(model_number: int, protocol: int = 2) -> ModelTable | None:
    """The control table of a model number the bus knows, else None."""
    return _BY_NUMBER.get((protocol, model_number))


def find_item(table: ModelTable, name: str) -> Item:
    """:meth:`ModelTable.item` as a function."""
    return table.item(name)
