"""Control tables as data: checked against the e-manual values and the SDK's own address lists."""

from __future__ import annotations

from pathlib import Path

import dynamixel_sdk
import pytest
from firmware_sim.dxl.control_table import (
    MODELS,
    MODELS_BY_NUMBER,
    XC330_M288,
    XL430_W250,
    XM430_W350,
    Access,
    ModelSpec,
    model_spec,
)

# the address lists shipped in the dynamixel-sdk 4.1 wheel (package dynamixel_easy_sdk, next to dynamixel_sdk)
SDK_TABLES = Path(dynamixel_sdk.__file__).parent.parent / "dynamixel_easy_sdk" / "control_table"
# The X330 layout changed with firmware 52 (20 indirect items, data at 208; before: 28, data at 224); the
# simulated XC330 runs firmware 52, like the current e-manual page.
SDK_FILE = {
    "XL430-W250": "xl430_w250.model",
    "XM430-W350": "xm430_w350.model",
    "XC330-M288": "xc330_m288_fw52.model",
    "XL330-M288": "xl330_m288_fw52.model",
    "XL330-M077": "xl330_m077_fw52.model",
}
# the SDK's easy-API aliases (two names for the same indirect ranges), not control-table items
_SDK_ALIASES = {
    "Indirect Address Write",
    "Indirect Data Write",
    "Indirect Address Read",
    "Indirect Data Read",
}
_SDK_RENAMES = {"Secondary(Shadow) ID": "Secondary ID"}


def _sdk_items(filename: str) -> dict[str, tuple[int, int]]:
    lines = (SDK_TABLES / filename).read_text().splitlines()
    start = lines.index("[control table]") + 2
    out = {}
    for line in lines[start:]:
        if not line.strip():
            continue
        addr, size, name = line.split("\t")
        if name in _SDK_ALIASES:
            continue
        out[_SDK_RENAMES.get(name, name)] = (int(addr), int(size))
    return out


@pytest.mark.parametrize("name", list(MODELS))
def test_every_sdk_item_has_the_sdk_address_and_size(name: str) -> None:
    spec = MODELS[name]
    for item_name, (addr, size) in _sdk_items(SDK_FILE[name]).items():
        it = spec.item(item_name)
        assert (it.address, it.size) == (addr, size), item_name


def test_model_numbers_match_the_sdk_model_list() -> None:
    listed = {}
    for line in (SDK_TABLES / "dynamixel.model").read_text().splitlines()[1:]:
        number, filename = line.split("\t")
        listed[filename] = int(number)
    for name, filename in SDK_FILE.items():
        assert MODELS[name].model_number == listed[filename.replace("_fw52", "")]
    assert XC330_M288.firmware_version == 52
    assert XC330_M288.model_number == 1240  # 1200 is the XL330-M288


def test_xl430_values_from_the_emanual() -> None:
    s = XL430_W250
    expect = {
        "Model Number": (0, 2, Access.R, 1060, None, None),
        "ID": (7, 1, Access.RW, 1, 0, 252),
        "Baud Rate": (8, 1, Access.RW, 1, 0, 7),
        "Return Delay Time": (9, 1, Access.RW, 250, 0, 254),
        "Drive Mode": (10, 1, Access.RW, 0, 0, 13),
        "Homing Offset": (20, 4, Access.RW, 0, -1_044_479, 1_044_479),
        "Moving Threshold": (24, 4, Access.RW, 10, 0, 1023),
        "Temperature Limit": (31, 1, Access.RW, 72, 0, 100),
        "Max Voltage Limit": (32, 2, Access.RW, 140, 60, 140),
        "Min Voltage Limit": (34, 2, Access.RW, 60, 60, 140),
        "PWM Limit": (36, 2, Access.RW, 885, 0, 885),
        "Velocity Limit": (44, 4, Access.RW, 265, 0, 1023),
        "Max Position Limit": (48, 4, Access.RW, 4095, 0, 4095),
        "Min Position Limit": (52, 4, Access.RW, 0, 0, 4095),
        "Shutdown": (63, 1, Access.RW, 52, 0, 255),
        "Torque Enable": (64, 1, Access.RW, 0, 0, 1),
        "Status Return Level": (68, 1, Access.RW, 2, 0, 2),
        "Registered Instruction": (69, 1, Access.R, 0, None, None),
        "Hardware Error Status": (70, 1, Access.R, 0, None, None),
        "Velocity I Gain": (76, 2, Access.RW, 1000, 0, 16383),
        "Velocity P Gain": (78, 2, Access.RW, 100, 0, 16383),
        "Position D Gain": (80, 2, Access.RW, 4000, 0, 16383),
        "Position P Gain": (84, 2, Access.RW, 640, 0, 16383),
        "Bus Watchdog": (98, 1, Access.RW, 0, 0, 127),
        "Profile Acceleration": (108, 4, Access.RW, 0, 0, 32767),
        "Profile Velocity": (112, 4, Access.RW, 0, 0, 32767),
        "Realtime Tick": (120, 2, Access.R, 0, None, None),
        "Present Load": (126, 2, Access.R, 0, -1000, 1000),
        "Present Position": (132, 4, Access.R, 0, None, None),
        "Indirect Address 1": (168, 2, Access.RW, 224, 64, 661),
        "Indirect Address 56": (632, 2, Access.RW, 661, 64, 661),
        "Indirect Data 56": (661, 1, Access.RW, 0, 0, 255),
    }
    for name, (addr, size, access, default, lo, hi) in expect.items():
        it = s.item(name)
        assert (it.address, it.size, it.access, it.default, it.minimum, it.maximum) == (
            addr,
            size,
            access,
            default,
            lo,
            hi,
        ), name
    assert not s.has("Current Limit") and not s.has("Goal Current") and not s.has("Present Current")
    assert s.operating_modes == frozenset({1, 3, 4, 16})
    assert s.table_size == 662


def test_xm430_and_xc330_differences() -> None:
    assert XM430_W350.item("Current Limit").default == 1193
    assert XM430_W350.item("Temperature Limit").default == 80
    assert (XM430_W350.item("Max Voltage Limit").default, XM430_W350.item("Min Voltage Limit").default) == (
        160,
        95,
    )
    assert XM430_W350.item("Velocity Limit").default == 350
    assert XM430_W350.item("Velocity I Gain").default == 1920
    assert XM430_W350.item("Position P Gain").default == 800
    assert XM430_W350.item("Present Current").signed
    assert XM430_W350.operating_modes == frozenset({0, 1, 3, 4, 5, 16})
    c = XC330_M288
    assert (c.item("Max Voltage Limit").default, c.item("Min Voltage Limit").default) == (70, 35)
    assert (c.item("Max Voltage Limit").minimum, c.item("Max Voltage Limit").maximum) == (31, 70)
    assert c.item("Current Limit").default == 2352
    assert c.item("Velocity Limit").maximum == 2047
    assert c.item("PWM Slope").default == 140
    assert c.item("Baud Rate").maximum == 6 and 7 not in c.baud_rates
    assert c.item("Indirect Address 20").address == 206 and c.item("Indirect Data 20").address == 227
    assert c.table_size == 228
    assert c.units.current_ma == 1.0 and XM430_W350.units.current_ma == 2.69


@pytest.mark.parametrize("spec", list(MODELS.values()), ids=list(MODELS))
def test_defaults_image_holds_every_default(spec: ModelSpec) -> None:
    mem = spec.defaults()
    assert len(mem) == spec.table_size
    for it in spec.items:
        assert int.from_bytes(mem[it.address : it.end], "little", signed=it.signed) == it.default, it.name
    assert mem[0] | mem[1] << 8 == spec.model_number
    # undefined gaps are 0 and owned by no item
    for gap in (14, 19, 28, 30, 71, 75, 92, 99, 148):
        assert spec.item_at(gap) is None and mem[gap] == 0, gap
    assert (spec.item_at(62) is None) == (spec.fast_sync_read_firmware == 45)  # PWM Slope only on the X330
    assert spec.item_at(spec.table_size) is None


def test_units_the_motion_model_needs() -> None:
    for spec in MODELS.values():
        u = spec.units
        assert (u.position_per_rev, u.velocity_rpm, u.acceleration_rpm2) == (4096, 0.229, 214.577)
        assert (u.voltage_v, u.return_delay_s, u.bus_watchdog_s, u.realtime_tick_wrap) == (
            0.1,
            2e-6,
            0.02,
            32768,
        )


def test_model_lookup_by_name() -> None:
    assert model_spec("xl430-w250") is XL430_W250
    assert model_spec("XM430-W350-T") is XM430_W350
    assert model_spec(" XC330-M288 ") is XC330_M288
    assert MODELS_BY_NUMBER[1020] is XM430_W350
    with pytest.raises(KeyError, match=r"unknown Dynamixel model 'AX-12A' \(known: XL430-W250, XM430-W350"):
        model_spec("AX-12A")
