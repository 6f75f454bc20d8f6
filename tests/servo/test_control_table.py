"""Control tables by name: addresses from the e-manual, no overlaps, names in any spelling."""

from __future__ import annotations

import pytest

from bridge.config import MODELS as CONFIG_MODELS
from bridge.servo.control_table import (
    AX_12A,
    MODELS,
    XC330_M288,
    XL430_W250,
    XM430_W350,
    decode_hardware_error,
    model_name,
    table_for,
    with_article,
)
from bridge.servo.timing import reply_timeout_s, wire_time_s


@pytest.mark.parametrize("table", list(MODELS.values()), ids=list(MODELS))
def test_items_do_not_overlap_and_eeprom_is_below_ram(table: object) -> None:
    from bridge.servo.control_table import ModelTable

    assert isinstance(table, ModelTable)
    owner: dict[int, str] = {}
    for it in table.items:
        for a in range(it.address, it.end):
            assert a not in owner, f"{it.name} overlaps {owner[a]}"
            owner[a] = it.name
        assert it.eeprom == (it.address < table.eeprom_end)


def test_every_config_model_has_a_table() -> None:
    assert set(CONFIG_MODELS) == set(MODELS)


def test_x_series_addresses() -> None:
    t = XL430_W250
    expect = {
        "Model Number": (0, 2),
        "ID": (7, 1),
        "Baud Rate": (8, 1),
        "Return Delay Time": (9, 1),
        "Drive Mode": (10, 1),
        "Operating Mode": (11, 1),
        "Max Position Limit": (48, 4),
        "Min Position Limit": (52, 4),
        "Shutdown": (63, 1),
        "Torque Enable": (64, 1),
        "Hardware Error Status": (70, 1),
        "Bus Watchdog": (98, 1),
        "Profile Acceleration": (108, 4),
        "Profile Velocity": (112, 4),
        "Goal Position": (116, 4),
        "Present Velocity": (128, 4),
        "Present Position": (132, 4),
        "Present Temperature": (146, 1),
    }
    assert {n: (t.item(n).address, t.item(n).size) for n in expect} == expect
    assert t.has("Present Load") and not t.has("Present Current")
    assert XM430_W350.item("Present Current").address == 126
    assert XC330_M288.item("PWM Slope").address == 62
    assert AX_12A.item("Goal Position").address == 30
    assert AX_12A.item("Present Position").address == 36


def test_names_in_any_spelling_and_suggestions() -> None:
    t = XL430_W250
    assert t.item("present_position") is t.item("Present Position") is t.item("PRESENT-POSITION")
    with pytest.raises(KeyError, match="did you mean 'Goal Position'"):
        t.item("goal_positon")


def test_models_and_bauds() -> None:
    assert (model_name(1060), model_name(1020), model_name(12), model_name(4242)) == (
        "XL430-W250",
        "XM430-W350",
        "AX-12A",
        "unknown (4242)",
    )
    assert table_for(1060) is XL430_W250 and table_for(12, 1) is AX_12A and table_for(12) is None
    assert with_article("XM430-W350") == "an XM430-W350" and with_article("MX-28") == "an MX-28"
    assert (
        with_article("unknown (250)") == "an unknown (250)" and with_article("XC330-M288") == "an XC330-M288"
    )
    assert XL430_W250.baud_index(1_000_000) == 3 and XL430_W250.baud_index(4_500_000) == 7
    assert XC330_M288.baud_index(4_500_000) is None
    assert AX_12A.baud_index(57600) == 34  # 2 Mbit/s / 35 = 57143, within 3 %
    assert decode_hardware_error(0x24) == ("overheating", "overload")
    assert decode_hardware_error(0x42) == ("bit1", "bit6")


def test_reply_timeout_formula() -> None:
    """(tx + rx) x 10 / baud + replies x RDT + 2 x USB latency + slack."""
    assert wire_time_s(64, 1_000_000) == pytest.approx(640e-6)
    # a Fast Sync Read of two positions after the Sync Write of their goals, 1 Mbit/s, 1 ms, RDT 0
    t = reply_timeout_s(
        baud=1_000_000, tx_bytes=24 + 16, rx_bytes=24, return_delay_s=0.0, usb_latency_s=0.001
    )
    assert t == pytest.approx(0.00464)
    t = reply_timeout_s(
        baud=57600,
        tx_bytes=10,
        rx_bytes=14,
        return_delay_s=500e-6,
        usb_latency_s=0.016,
        replies=2,
        slack_s=0.0,
    )
    assert t == pytest.approx(24 * 10 / 57600 + 2 * 500e-6 + 0.032)
