"""Control tables of the simulated X-series servos, as data.

Sources: e-manual ``docs/en/dxl/x/xl430-w250.md``, ``xm430-w350.md``, ``xc330-m288.md``, ``xl330-m288.md``,
``xl330-m077.md`` (ROBOTIS-GIT/emanual)
and the address lists shipped in dynamixel-sdk 4.1 (``dynamixel_easy_sdk/control_table/*.model``).
Addresses 0-63 are EEPROM (persisted, locked while Torque Enable is 1), 64 and up RAM.

``minimum``/``maximum`` are the static range of the register (a write outside it is a Data Range error);
limits that depend on other registers (Goal Position within Min/Max Position Limit, Goal Velocity within
Velocity Limit, ...) are applied by the servo and answered with a Data Limit error.

Note: the XC330-M288 model number is 1240 (e-manual and the SDK's ``dynamixel.model``); 1200 is the
XL330-M288.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum

EEPROM_END = 64  # first RAM address


class Access(Enum):
    R = "R"
    RW = "RW"


@dataclass(frozen=True, slots=True)
class Item:
    name: str
    address: int
    size: int
    access: Access
    default: int  # initial value; 0 where the e-manual gives "-" (the servo fills live values)
    minimum: int | None = None  # static range; None = no check beyond the register size
    maximum: int | None = None
    signed: bool = False
    unit: str = ""

    @property
    def eeprom(self) -> bool:
        return self.address < EEPROM_END

    @property
    def end(self) -> int:
        return self.address + self.size

    @property
    def writable(self) -> bool:
        return self.access is Access.RW


@dataclass(frozen=True, slots=True)
class Units:
    """Physical meaning of one raw unit, per model (what the motion model and telemetry need)."""

    position_per_rev: int = 4096  # pulses per revolution (0.088 deg/pulse)
    velocity_rpm: float = 0.229  # Goal/Present Velocity, Profile Velocity, Velocity Limit
    acceleration_rpm2: float = 214.577  # Profile Acceleration (velocity-based profile)
    voltage_v: float = 0.1  # voltage limits and Present Input Voltage
    pwm_percent: float = 0.113
    current_ma: float | None = None  # None: the model has no current sensing (XL430: load in 0.1 %)
    load_percent: float | None = None
    return_delay_s: float = 2e-6  # Return Delay Time (9)
    bus_watchdog_s: float = 0.020  # Bus Watchdog (98)
    realtime_tick_wrap: int = 32768  # Realtime Tick (120) counts ms modulo this
    nominal_voltage_raw: int = 120  # what Present Input Voltage reads on a healthy supply
    idle_temperature_c: int = 30  # what Present Temperature reads at rest
    # the motor (spec sheets, at the nominal voltage; approximate): what the forces model scales by
    stall_torque_nm: float = 1.4
    stall_current_ma: float = 1400.0
    no_load_rpm: float = 57.0


BAUD_RATES: Mapping[int, int] = {
    0: 9600,
    1: 57600,
    2: 115200,
    3: 1_000_000,
    4: 2_000_000,
    5: 3_000_000,
    6: 4_000_000,
    7: 4_500_000,
}


@dataclass(frozen=True)
class ModelSpec:
    name: str
    model_number: int
    firmware_version: int
    items: tuple[Item, ...]
    operating_modes: frozenset[int]
    baud_rates: Mapping[int, int]
    units: Units
    indirect_address: tuple[tuple[int, int, int], ...] = ()  # (first address item, first data item, count)
    #: the first firmware with Fast Sync/Bulk Read (and Drive Mode bit 3): 45 on X430, 46 on X330
    fast_sync_read_firmware: int = 45
    _by_name: dict[str, Item] = field(init=False, repr=False, compare=False)
    _owner: tuple[Item | None, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_name = {it.name: it for it in self.items}
        size = max(it.end for it in self.items)
        owner: list[Item | None] = [None] * size
        for it in self.items:
            for a in range(it.address, it.end):
                if owner[a] is not None:
                    raise ValueError(f"{self.name}: {it.name} overlaps {owner[a]}")
                owner[a] = it
        object.__setattr__(self, "_by_name", by_name)
        object.__setattr__(self, "_owner", tuple(owner))

    @property
    def table_size(self) -> int:
        return len(self._owner)

    def item(self, name: str) -> Item:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"{self.name} has no control table item {name!r}") from None

    def has(self, name: str) -> bool:
        return name in self._by_name

    def item_at(self, address: int) -> Item | None:
        """The item covering ``address`` (None for an undefined gap or past the end)."""
        if 0 <= address < len(self._owner):
            return self._owner[address]
        return None

    def defined_in(self, start: int, end: int) -> bool:
        """True when any address in ``start..end-1`` belongs to an item."""
        owner = self._owner
        return any(owner[a] is not None for a in range(max(0, start), min(end, len(owner))))

    def defaults(self) -> bytearray:
        """The memory image after a factory reset (live values left 0)."""
        mem = bytearray(self.table_size)
        for it in self.items:
            mem[it.address : it.end] = it.default.to_bytes(it.size, "little", signed=it.default < 0)
        return mem


R, RW = Access.R, Access.RW


def _indirect(
    first_addr: int, first_data: int, count: int, target_max: int, first_number: int = 1
) -> list[Item]:
    out = []
    for i in range(count):
        n = first_number + i
        out.append(Item(f"Indirect Address {n}", first_addr + 2 * i, 2, RW, first_data + i, 64, target_max))
    for i in range(count):
        out.append(Item(f"Indirect Data {first_number + i}", first_data + i, 1, RW, 0, 0, 255))
    return out


def _x_series(
    *,
    model_number: int,
    temperature_limit: int,
    voltage_limits: tuple[int, int, int, int],  # max default, min default, range lo, range hi
    velocity_limit: tuple[int, int],  # default, range max
    gains: tuple[int, int, int, int, int],  # velocity I, velocity P, position D, I, P
    current_limit: int | None,
    drive_mode_max: int,
    baud_max: int,
    protocol_range: tuple[int, int],
    pwm_slope: bool,
    shutdown: int = 52,
) -> list[Item]:
    vmax, vmin, vlo, vhi = voltage_limits
    vel_default, vel_max = velocity_limit
    vi, vp, pd, pi, pp = gains
    items = [
        Item("Model Number", 0, 2, R, model_number),
        Item("Model Information", 2, 4, R, 0),
        Item("Firmware Version", 6, 1, R, 0),
        Item("ID", 7, 1, RW, 1, 0, 252),
        Item("Baud Rate", 8, 1, RW, 1, 0, baud_max),
        Item("Return Delay Time", 9, 1, RW, 250, 0, 254, unit="2 us"),
        Item("Drive Mode", 10, 1, RW, 0, 0, drive_mode_max),
        Item("Operating Mode", 11, 1, RW, 3, 0, 16),
        Item("Secondary ID", 12, 1, RW, 255, 0, 255),
        Item("Protocol Type", 13, 1, RW, 2, *protocol_range),
        Item("Homing Offset", 20, 4, RW, 0, -1_044_479, 1_044_479, signed=True, unit="pulse"),
        Item("Moving Threshold", 24, 4, RW, 10, 0, 1023, unit="0.229 rpm"),
        Item("Temperature Limit", 31, 1, RW, temperature_limit, 0, 100, unit="degC"),
        Item("Max Voltage Limit", 32, 2, RW, vmax, vlo, vhi, unit="0.1 V"),
        Item("Min Voltage Limit", 34, 2, RW, vmin, vlo, vhi, unit="0.1 V"),
        Item("PWM Limit", 36, 2, RW, 885, 0, 885, unit="0.113 %"),
        Item("Velocity Limit", 44, 4, RW, vel_default, 0, vel_max, unit="0.229 rpm"),
        Item("Max Position Limit", 48, 4, RW, 4095, 0, 4095, unit="pulse"),
        Item("Min Position Limit", 52, 4, RW, 0, 0, 4095, unit="pulse"),
        Item("Startup Configuration", 60, 1, RW, 0, 0, 3),
        Item("Shutdown", 63, 1, RW, shutdown, 0, 255),
        Item("Torque Enable", 64, 1, RW, 0, 0, 1),
        Item("LED", 65, 1, RW, 0, 0, 1),
        Item("Status Return Level", 68, 1, RW, 2, 0, 2),
        Item("Registered Instruction", 69, 1, R, 0),
        Item("Hardware Error Status", 70, 1, R, 0),
        Item("Velocity I Gain", 76, 2, RW, vi, 0, 16383),
        Item("Velocity P Gain", 78, 2, RW, vp, 0, 16383),
        Item("Position D Gain", 80, 2, RW, pd, 0, 16383),
        Item("Position I Gain", 82, 2, RW, pi, 0, 16383),
        Item("Position P Gain", 84, 2, RW, pp, 0, 16383),
        Item("Feedforward 2nd Gain", 88, 2, RW, 0, 0, 16383),
        Item("Feedforward 1st Gain", 90, 2, RW, 0, 0, 16383),
        Item("Bus Watchdog", 98, 1, RW, 0, 0, 127, signed=True, unit="20 ms"),
        Item("Goal PWM", 100, 2, RW, 885, -885, 885, signed=True, unit="0.113 %"),
        Item("Goal Velocity", 104, 4, RW, 0, -vel_max, vel_max, signed=True, unit="0.229 rpm"),
        Item("Profile Acceleration", 108, 4, RW, 0, 0, 32767, unit="214.577 rev/min^2 or ms"),
        Item("Profile Velocity", 112, 4, RW, 0, 0, 32767, unit="0.229 rpm or ms"),
        Item("Goal Position", 116, 4, RW, 0, -1_048_575, 1_048_575, signed=True, unit="pulse"),
        Item("Realtime Tick", 120, 2, R, 0, unit="ms"),
        Item("Moving", 122, 1, R, 0),
        Item("Moving Status", 123, 1, R, 0),
        Item("Present PWM", 124, 2, R, 0, signed=True, unit="0.113 %"),
        Item("Present Velocity", 128, 4, R, 0, signed=True, unit="0.229 rpm"),
        Item("Present Position", 132, 4, R, 0, signed=True, unit="pulse"),
        Item("Velocity Trajectory", 136, 4, R, 0, signed=True, unit="0.229 rpm"),
        Item("Position Trajectory", 140, 4, R, 0, signed=True, unit="pulse"),
        Item("Present Input Voltage", 144, 2, R, 0, unit="0.1 V"),
        Item("Present Temperature", 146, 1, R, 0, unit="degC"),
        Item("Backup Ready", 147, 1, R, 0),
    ]
    if current_limit is not None:
        items.append(Item("Current Limit", 38, 2, RW, current_limit, 0, current_limit))
        items.append(
            Item("Goal Current", 102, 2, RW, current_limit, -current_limit, current_limit, signed=True)
        )
        items.append(Item("Present Current", 126, 2, R, 0, signed=True))
    else:
        items.append(Item("Present Load", 126, 2, R, 0, -1000, 1000, signed=True, unit="0.1 %"))
    if pwm_slope:
        items.append(Item("PWM Slope", 62, 1, RW, 140, 1, 255, unit="1.977 mV/ms"))
    return items


def _x430_indirect() -> list[Item]:
    return _indirect(168, 224, 28, 661) + _indirect(578, 634, 28, 661, first_number=29)


_X430_MODES = frozenset({0, 1, 3, 4, 5, 16})

XL430_W250 = ModelSpec(
    name="XL430-W250",
    model_number=1060,
    firmware_version=48,
    items=tuple(
        _x_series(
            model_number=1060,
            temperature_limit=72,
            voltage_limits=(140, 60, 60, 140),
            velocity_limit=(265, 1023),
            gains=(1000, 100, 4000, 0, 640),
            current_limit=None,
            drive_mode_max=13,
            baud_max=7,
            protocol_range=(1, 2),
            pwm_slope=False,
        )
        + _x430_indirect()
    ),
    operating_modes=frozenset({1, 3, 4, 16}),  # no current sensing: no modes 0 and 5
    baud_rates=BAUD_RATES,
    units=Units(load_percent=0.1, nominal_voltage_raw=111, stall_torque_nm=1.4, stall_current_ma=1400.0),
    indirect_address=((168, 224, 28), (578, 634, 28)),
)

XM430_W350 = ModelSpec(
    name="XM430-W350",
    model_number=1020,
    firmware_version=48,
    items=tuple(
        _x_series(
            model_number=1020,
            temperature_limit=80,
            voltage_limits=(160, 95, 95, 160),
            velocity_limit=(350, 1023),
            gains=(1920, 100, 0, 0, 800),
            current_limit=1193,
            drive_mode_max=13,
            baud_max=7,
            protocol_range=(1, 2),
            pwm_slope=False,
        )
        + _x430_indirect()
    ),
    operating_modes=_X430_MODES,
    baud_rates=BAUD_RATES,
    units=Units(current_ma=2.69, nominal_voltage_raw=120, stall_torque_nm=4.1, stall_current_ma=2300.0),
    indirect_address=((168, 224, 28), (578, 634, 28)),
)

XC330_M288 = ModelSpec(
    name="XC330-M288",
    model_number=1240,
    firmware_version=52,
    items=tuple(
        _x_series(
            model_number=1240,
            temperature_limit=70,
            voltage_limits=(70, 35, 31, 70),
            velocity_limit=(350, 2047),
            gains=(1600, 50, 500, 0, 1100),
            current_limit=2352,
            drive_mode_max=5,
            baud_max=6,
            protocol_range=(2, 22),
            pwm_slope=True,
        )
        + _indirect(168, 208, 20, 227)
    ),
    operating_modes=_X430_MODES,
    baud_rates={k: v for k, v in BAUD_RATES.items() if k <= 6},
    units=Units(
        current_ma=1.0,
        nominal_voltage_raw=50,
        stall_torque_nm=0.93,
        stall_current_ma=1800.0,
        no_load_rpm=103.0,
    ),
    indirect_address=((168, 208, 20),),
    fast_sync_read_firmware=46,
)


def _xl330(
    name: str, number: int, velocity_limit: int, gains: tuple[int, int, int, int, int], units: Units
) -> ModelSpec:
    """XL330-M288 / XL330-M077 (e-manual ``xl330-m288.md``, ``xl330-m077.md``): 5 V, current in 1 mA,
    current-based position mode, Shutdown 53 (input voltage too)."""
    return ModelSpec(
        name=name,
        model_number=number,
        firmware_version=52,
        items=tuple(
            _x_series(
                model_number=number,
                temperature_limit=70,
                voltage_limits=(70, 35, 31, 70),
                velocity_limit=(velocity_limit, 2047),
                gains=gains,
                current_limit=1750,
                drive_mode_max=5,
                baud_max=6,
                protocol_range=(2, 22),
                pwm_slope=True,
                shutdown=53,
            )
            + _indirect(168, 208, 20, 227)
        ),
        operating_modes=_X430_MODES,
        baud_rates={k: v for k, v in BAUD_RATES.items() if k <= 6},
        units=units,
        indirect_address=((168, 208, 20),),
        fast_sync_read_firmware=46,
    )


XL330_M288 = _xl330(
    "XL330-M288",
    1200,
    445,
    (1600, 180, 0, 0, 400),
    Units(
        current_ma=1.0,
        nominal_voltage_raw=50,
        stall_torque_nm=0.52,
        stall_current_ma=1470.0,
        no_load_rpm=103.0,
    ),
)
XL330_M077 = _xl330(
    "XL330-M077",
    1190,
    1620,
    (400, 40, 0, 400, 400),
    Units(
        current_ma=1.0,
        nominal_voltage_raw=50,
        stall_torque_nm=0.215,
        stall_current_ma=1470.0,
        no_load_rpm=383.0,
    ),
)

MODELS: Mapping[str, ModelSpec] = {
    m.name: m for m in (XL430_W250, XM430_W350, XC330_M288, XL330_M288, XL330_M077)
}
MODELS_BY_NUMBER: Mapping[int, ModelSpec] = {m.model_number: m for m in MODELS.values()}


def model_spec(name: str) -> ModelSpec:
    """Look a model up by name, case-insensitively, with or without a ``-T``/``-R`` suffix."""
    key = name.strip().upper()
    for suffix in ("-T", "-R"):
        if key.endswith(suffix) and key[: -len(suffix)] in MODELS:
            key = key[: -len(suffix)]
    try:
        return MODELS[key]
    except KeyError:
        known = ", ".join(MODELS)
        raise KeyError(f"unknown Dynamixel model {name!r} (known: {known})") from None
