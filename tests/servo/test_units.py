"""Units: ticks <-> angles per model and joint, limits as ticks, velocity and profile units, values with
their meaning. The one place ticks exist."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.config import Config, JointConfig
from bridge.servo.control_table import AX_12A, XL430_W250, XM430_W350
from bridge.servo.units import (
    JointUnits,
    RigUnits,
    UnitsError,
    describe,
    parse_value,
    physical,
    profile_acceleration_raw,
    profile_velocity_raw,
    shutdown_mask,
)

PAN, TILT = Config().joints


def test_default_rig_tick_formula() -> None:
    """tick = 2048 + angle_deg / (360/4096), exactly, both ways."""
    u = JointUnits.of(PAN)
    for deg in (-170.0, -90.0, -45.0, 0.0, 0.087890625, 45.0, 90.0, 170.0):
        assert u.ticks(math.radians(deg)) == round(2048 + deg / (360 / 4096))
    assert u.ticks(math.radians(90.0)) == 3072
    assert u.angle(3072) == math.pi / 2
    assert u.angle(2048) == 0.0
    assert u.angle(0) == -math.pi


def test_limits_become_ticks_rounded_inward() -> None:
    pan, tilt = JointUnits.of(PAN), JointUnits.of(TILT, 1)
    # -170 deg = tick 113.78 -> 114; 170 deg = 3982.22 -> 3982
    assert (pan.min_tick, pan.max_tick) == (114, 3982)
    # -60 deg = 1365.33 -> 1366; 85 deg = 3015.11 -> 3015
    assert (tilt.min_tick, tilt.max_tick) == (1366, 3015)
    assert math.degrees(pan.angle(pan.min_tick)) >= -170.0
    assert math.degrees(pan.angle(pan.max_tick)) <= 170.0


def test_direction_and_zero_tick() -> None:
    j = JointConfig(name="pan", id=1, direction=-1, zero_tick=1000, min_deg=-30.0, max_deg=80.0)
    u = JointUnits.of(j)
    assert u.ticks(math.radians(90.0)) == 1000 - 1024
    assert u.angle(1000 - 1024) == math.pi / 2
    # direction -1: max_deg is the lowest tick
    assert (u.min_tick, u.max_tick) == (math.ceil(1000 - 80 * 4096 / 360), math.floor(1000 + 30 * 4096 / 360))


def test_limit_out_of_the_position_range_names_the_key() -> None:
    j = JointConfig(name="pan", id=1, zero_tick=100, min_deg=-170.0, max_deg=170.0)
    with pytest.raises(UnitsError) as exc:
        JointUnits.of(j, 0)
    assert exc.value.key == "joints[0].min_deg"
    assert str(exc.value) == (
        "joints[0].min_deg: -170 deg is tick -1834 with zero_tick 100, outside 0..4095 of position mode "
        "on the XL430-W250"
    )


def test_extended_position_is_multi_turn() -> None:
    j = JointConfig(name="pan", id=1, mode="extended_position", min_deg=-720.0, max_deg=720.0)
    u = JointUnits.of(j)
    assert (u.min_tick, u.max_tick) == (2048 - 8192, 2048 + 8192)
    assert u.ticks(math.radians(-720.0)) == 2048 - 8192
    assert u.angle(2048 + 4096 * 3) == pytest.approx(6 * math.pi, rel=0, abs=1e-12)


def test_ax12a_is_1024_ticks_per_300_degrees() -> None:
    j = JointConfig(name="pan", id=1, model="AX-12A", zero_tick=512, min_deg=-150.0, max_deg=149.0)
    u = JointUnits.of(j)
    assert u.ticks(math.radians(-300 / 1024)) == 511  # one tick is 300/1024 deg
    assert u.ticks(math.radians(90.0)) == 512 + round(90 * 1024 / 300)
    assert u.angle(512 + 1024) == pytest.approx(math.radians(300.0), abs=1e-12)
    assert (u.min_tick, u.max_tick) == (0, 512 + math.floor(149 * 1024 / 300))
    with pytest.raises(UnitsError, match="no extended position mode"):
        JointUnits.of(JointConfig(name="pan", id=1, model="AX-12A", mode="extended_position"))


def test_rig_goals_clamp_count_and_refuse_nan() -> None:
    rig = RigUnits([JointUnits.of(PAN), JointUnits.of(TILT, 1)], ["pan", "tilt"])
    ticks, clamped = rig.goals([math.radians(10.0), math.radians(-10.0)])
    assert (ticks, clamped) == ([2048 + round(10 * 4096 / 360), 2048 - round(10 * 4096 / 360)], 0)
    ticks, clamped = rig.goals([math.radians(200.0), math.radians(-90.0)])
    assert (ticks, clamped) == ([3982, 1366], 2)
    with pytest.raises(ValueError, match="goal of joint tilt is not finite: nan"):
        rig.goals([0.0, math.nan])
    with pytest.raises(ValueError, match="expected 2 goals, got 1"):
        rig.goals([0.0])
    assert rig.angles([3072, 1024]) == (math.pi / 2, -math.pi / 2)
    # 0.229 rpm per unit = 0.229 * 2 pi / 60 rad/s
    assert rig.rates([100, -100]) == pytest.approx((100 * 0.229 * math.pi / 30, -100 * 0.229 * math.pi / 30))


@given(st.floats(-170.0, 170.0))
def test_goal_ticks_are_within_limits_and_half_a_tick_of_the_angle(deg: float) -> None:
    rig = RigUnits([JointUnits.of(PAN)], ["pan"])
    (tick,), _ = rig.goals([math.radians(deg)])
    assert 114 <= tick <= 3982
    assert abs(math.degrees(rig.angles([tick])[0]) - deg) <= 360 / 4096 / 2 + 1e-9 or tick in (114, 3982)


def test_profile_units() -> None:
    # 0.229 rpm = 1.374 deg/s per unit; 214.577 rev/min^2 = 21.4577 deg/s^2 per unit
    assert profile_velocity_raw(0.0, "XL430-W250") == 0
    assert profile_velocity_raw(137.4, "XL430-W250") == 100
    assert profile_velocity_raw(0.1, "XL430-W250") == 1
    assert profile_acceleration_raw(2145.77, "XL430-W250") == 100
    assert profile_acceleration_raw(1000.0, "AX-12A") == 0
    assert profile_velocity_raw(66.6, "AX-12A") == 100  # 0.111 rpm per unit


def test_shutdown_masks() -> None:
    assert shutdown_mask(["overheating", "electrical_shock", "overload"]) == 0x34  # the factory value
    assert shutdown_mask(["input_voltage", "encoder"]) == 0x09
    assert shutdown_mask(["overheating", "electrical_shock", "overload"], protocol=1) == 0x24  # no shock bit


def test_values_with_their_meaning() -> None:
    t = XL430_W250
    assert describe(t.item("Present Position"), 2048, t) == "2048 (180.00 deg)"
    assert describe(t.item("Baud Rate"), 3, t) == "3 (1000000 bit/s)"
    assert describe(t.item("Operating Mode"), 4, t) == "4 (extended position)"
    assert describe(t.item("Return Delay Time"), 250, t) == "250 (500 us)"
    assert describe(t.item("Hardware Error Status"), 0x24, t) == "36 (overheating, overload)"
    assert describe(t.item("Shutdown"), 0, t) == "0 (none)"
    assert describe(t.item("Bus Watchdog"), -1, t) == "-1 (tripped)"
    assert describe(t.item("Bus Watchdog"), 5, t) == "5 (100 ms)"
    assert describe(t.item("Present Input Voltage"), 111, t) == "111 (11.1 V)"
    assert describe(t.item("Present Velocity"), -10, t) == "-10 (-2.29 rpm)"
    assert describe(t.item("Model Number"), 1060, t) == "1060"
    assert describe(t.item("Drive Mode"), 5, t) == "5 (reverse, time-based profile)"
    assert describe(XM430_W350.item("Present Current"), 100, XM430_W350) == "100 (269 mA)"
    assert physical(t.item("Torque Enable"), 1, t) == ("on", "")
    assert describe(AX_12A.item("Present Position"), 512, AX_12A) == "512 (150.00 deg)"
    assert describe(AX_12A.item("Shutdown"), 0x24, AX_12A) == "36 (overheating, overload)"


def test_parse_value_raw_or_with_the_unit() -> None:
    t = XL430_W250
    assert parse_value(t.item("Goal Position"), "2048", t) == 2048
    assert parse_value(t.item("Goal Position"), "0x800", t) == 2048
    assert parse_value(t.item("Goal Position"), "90deg", t) == 1024
    assert parse_value(t.item("Return Delay Time"), "20us", t) == 10
    assert parse_value(t.item("Max Voltage Limit"), "12.5 V", t) == 125
    assert parse_value(t.item("Bus Watchdog"), "100ms", t) == 5
    with pytest.raises(ValueError, match="not an integer or a number of deg"):
        parse_value(t.item("Goal Position"), "90rad", t)
    with pytest.raises(ValueError, match="not an integer"):
        parse_value(t.item("LED"), "on", t)
