"""One simulated servo: register rules, faults, watchdog, persistence, motion integration (fake clock)."""

from __future__ import annotations

import pytest
from firmware_sim.dxl.control_table import XC330_M288, XL430_W250, XM430_W350
from firmware_sim.dxl.protocol2 import ErrorNumber
from firmware_sim.dxl.servo import HardwareError, Servo
from hypothesis import given, settings
from hypothesis import strategies as st


def i32(v: int) -> bytes:
    return v.to_bytes(4, "little", signed=True)


def u16(v: int) -> bytes:
    return v.to_bytes(2, "little", signed=True)


def test_factory_state() -> None:
    s = Servo(XL430_W250, servo_id=3)
    assert (s.id, s.baud, s.status_return_level) == (3, 57600, 2)
    assert s.return_delay_s == pytest.approx(500e-6)
    assert s.ping_params() == bytes((0x24, 0x04, 48))  # model 1060, firmware 48
    assert s.value("Present Position") == 2048
    assert s.value("Goal Position") == 2048  # goal starts at the present position
    assert s.value("Goal PWM") == 885
    assert s.value("Present Input Voltage") == 111
    assert s.value("Present Temperature") == 30
    assert s.value("Hardware Error Status") == 0
    assert s.status_error(0) == 0
    assert Servo(XM430_W350).value("Goal Current") == 1193


def test_reads_gaps_as_zeros_and_refuses_undefined_areas_and_past_the_end() -> None:
    s = Servo(XL430_W250)
    assert s.read(0, 8) == (0, bytes((0x24, 0x04, 0, 0, 0, 0, 48, 1)))
    err, data = s.read(60, 8)  # 60 startup, 61-62 gap, 63 shutdown, 64 torque, 65 LED, 66-67 gap
    assert (err, data) == (0, bytes((0, 0, 0, 52, 0, 0, 0, 0)))
    assert s.read(661, 1) == (0, b"\x00")
    assert s.read(661, 2) == (ErrorNumber.ACCESS, b"")
    assert s.read(10, 0) == (ErrorNumber.DATA_LENGTH, b"")
    # wholly undefined (the gap before Indirect Address 1, the reserved 14-19): Access error
    assert s.read(148, 20) == (ErrorNumber.ACCESS, b"")
    assert s.read(14, 1) == (ErrorNumber.ACCESS, b"")
    assert s.read(14, 6) == (ErrorNumber.ACCESS, b"")
    # starting in a gap but reaching an item: answered, the gap as zeros
    assert s.read(147, 23) == (ErrorNumber.NONE, bytes(21) + bytes((224, 0)))
    assert Servo(XC330_M288).read(227, 2) == (ErrorNumber.ACCESS, b"")


def test_write_errors_in_e_manual_order() -> None:
    s = Servo(XL430_W250)
    assert s.write(0, u16(1), 0.0) == ErrorNumber.ACCESS  # Model Number is read-only
    assert s.write(132, i32(0), 0.0) == ErrorNumber.ACCESS  # Present Position is read-only
    assert s.write(14, b"\x00", 0.0) == ErrorNumber.ACCESS  # undefined address
    assert s.write(661, b"\x00\x00", 0.0) == ErrorNumber.ACCESS  # past the end
    assert s.write(116, u16(100), 0.0) == ErrorNumber.DATA_LENGTH  # 2 bytes into a 4-byte item
    assert s.write(118, u16(0), 0.0) == ErrorNumber.DATA_LENGTH  # starts inside an item
    assert s.write(7, b"\xfd", 0.0) == ErrorNumber.DATA_RANGE  # ID 253
    assert s.write(68, b"\x03", 0.0) == ErrorNumber.DATA_RANGE
    assert s.write(11, b"\x00", 0.0) == ErrorNumber.DATA_RANGE  # current mode: not on the XL430
    assert Servo(XM430_W350).write(11, b"\x00", 0.0) == ErrorNumber.NONE
    assert s.write(11, b"\x02", 0.0) == ErrorNumber.DATA_RANGE  # mode 2 does not exist
    assert s.write(116, i32(4096), 0.0) == ErrorNumber.DATA_LIMIT  # above Max Position Limit
    assert s.write(104, i32(266), 0.0) == ErrorNumber.DATA_LIMIT  # above Velocity Limit 265
    assert s.write(104, i32(1024), 0.0) == ErrorNumber.DATA_RANGE  # outside the item's own range
    assert s.write(100, u16(-886), 0.0) == ErrorNumber.DATA_RANGE
    assert s.write(36, u16(500), 0.0) == ErrorNumber.NONE
    assert s.write(100, u16(-501), 0.0) == ErrorNumber.DATA_LIMIT  # beyond the new PWM Limit
    # nothing of a refused write lands; a write spanning items is checked as a whole
    before = bytes(s.mem)
    assert s.write(112, i32(10) + i32(5000), 0.0) == ErrorNumber.DATA_LIMIT
    assert bytes(s.mem) == before
    assert s.write(112, i32(10) + i32(3000), 0.0) == ErrorNumber.NONE
    assert (s.value("Profile Velocity"), s.value("Goal Position")) == (10, 3000)


def test_eeprom_is_locked_while_torque_is_on() -> None:
    s = Servo(XL430_W250)
    assert s.write(64, b"\x01", 0.0) == 0
    assert s.write(9, b"\x00", 0.0) == ErrorNumber.ACCESS
    assert s.write(7, b"\x05", 0.0) == ErrorNumber.ACCESS
    assert s.write(64, b"\x00", 0.0) == 0
    assert s.write(9, b"\x00", 0.0) == 0
    assert s.return_delay_s == 0.0


def test_extended_position_mode_ignores_position_limits() -> None:
    s = Servo(XL430_W250)
    assert s.write(11, b"\x04", 0.0) == 0
    assert s.write(116, i32(-1_048_575), 0.0) == 0
    assert s.write(116, i32(1_048_576), 0.0) == ErrorNumber.DATA_RANGE


def test_mode_change_resets_profile_and_goal_pwm() -> None:
    s = Servo(XM430_W350)
    assert s.write(108, i32(20) + i32(100), 0.0) == 0
    assert s.write(100, u16(100) + u16(50), 0.0) == 0
    assert s.write(11, b"\x01", 0.0) == 0
    assert (s.value("Profile Acceleration"), s.value("Profile Velocity")) == (0, 0)
    assert (s.value("Goal PWM"), s.value("Goal Current")) == (885, 1193)


def test_position_move_runs_the_profile_to_the_goal() -> None:
    s = Servo(XL430_W250)
    assert s.write(108, i32(50) + i32(200), 0.0) == 0  # trapezoid
    assert s.write(64, b"\x01", 0.0) == 0
    assert s.write(116, i32(3072), 0.0) == 0
    s.advance(0.2)
    mid = s.value("Present Position")
    assert 2048 < mid < 3072
    assert s.value("Moving") == 1
    assert s.value("Moving Status") & 0x32 == 0x32  # trapezoid profile ongoing
    assert s.value("Position Trajectory") == mid  # the ideal shaft follows its trajectory
    assert s.value("Present Velocity") > 0
    assert s.value("Present PWM") > 0
    s.advance(5.0)
    assert s.value("Present Position") == 3072
    assert (s.value("Moving"), s.value("Present Velocity")) == (0, 0)
    assert s.value("Moving Status") & 0x01 == 0x01  # in position


def test_reverse_and_homing_offset_shape_present_position() -> None:
    s = Servo(XL430_W250, initial_position=1000.0)
    assert s.value("Present Position") == 1000
    assert s.write(20, i32(100), 0.0) == 0
    s.advance(0.01)
    assert s.value("Present Position") == 1100
    assert s.write(10, b"\x01", 0.01) == 0  # reverse
    s.advance(0.02)
    assert s.value("Present Position") == -1000 + 100


def test_velocity_mode_and_torque_on_by_goal_update() -> None:
    s = Servo(XL430_W250)
    assert s.write(11, b"\x01", 0.0) == 0
    assert s.write(10, b"\x08", 0.0) == 0  # Drive Mode bit 3: a goal write turns torque on
    assert s.write(104, i32(100), 0.0) == 0
    assert s.torque_enabled
    s.advance(1.0)
    assert s.value("Present Velocity") == 100
    assert s.value("Present Position") > 2048 + 1000


def test_reg_write_and_action() -> None:
    s = Servo(XL430_W250)
    assert s.action(0.0) == ErrorNumber.INSTRUCTION  # nothing registered
    assert s.reg_write(65, b"\x01") == 0
    assert (s.value("Registered Instruction"), s.value("LED")) == (1, 0)
    assert s.action(0.0) == 0
    assert (s.value("Registered Instruction"), s.value("LED")) == (0, 1)
    assert s.action(0.0) == ErrorNumber.INSTRUCTION
    assert s.reg_write(0, b"\x00\x00") == ErrorNumber.ACCESS


def test_factory_reset_options() -> None:
    s = Servo(XL430_W250, servo_id=9, baud_index=3)
    assert s.write(9, b"\x00", 0.0) == 0
    assert s.factory_reset(0x02, 0.0) == 0
    assert (s.id, s.baud_index, s.value("Return Delay Time")) == (9, 3, 250)
    assert s.factory_reset(0x01, 0.0) == 0
    assert (s.id, s.baud_index) == (9, 1)
    assert s.factory_reset(0xFF, 0.0) == 0
    assert (s.id, s.baud_index) == (1, 1)
    assert s.factory_reset(0x03, 0.0) == ErrorNumber.DATA_RANGE
    assert s.value("Firmware Version") == 48


def test_reboot_restores_ram_and_is_silent_meanwhile() -> None:
    s = Servo(XL430_W250)
    assert s.write(65, b"\x01", 0.0) == 0
    assert s.write(64, b"\x01", 0.0) == 0
    s.advance(5.0)
    s.reboot(5.0)
    assert not s.listening(5.05)
    assert s.listening(5.0 + s.boot_time_s)
    assert (s.value("LED"), s.value("Torque Enable")) == (0, 0)
    s.advance(5.5)
    assert s.value("Realtime Tick") == 500  # counts from the restart


def test_realtime_tick_wraps_at_32767() -> None:
    s = Servo(XL430_W250)
    s.advance(32.767)
    assert s.value("Realtime Tick") == 32767
    s.advance(32.768)
    assert s.value("Realtime Tick") == 0
    s.advance(40.0)
    assert s.value("Realtime Tick") == 40000 - 32768


def test_shutdown_error_turns_torque_off_until_reboot() -> None:
    s = Servo(XL430_W250)
    assert s.write(64, b"\x01", 0.0) == 0
    s.inject_hardware_error(HardwareError.OVERLOAD, now=0.1)
    assert s.value("Hardware Error Status") == 0x20
    assert not s.torque_enabled
    assert s.status_error(0) == 0x80
    assert s.status_error(ErrorNumber.ACCESS) == 0x87
    # torque cannot come back: the write is taken, torque stays off
    assert s.write(64, b"\x01", 0.2) == 0
    assert not s.torque_enabled
    s.reboot(1.0)
    assert s.value("Hardware Error Status") == 0
    assert s.write(64, b"\x01", 1.2) == 0
    assert s.torque_enabled


@pytest.mark.parametrize("kind", list(HardwareError))
@pytest.mark.parametrize("in_mask", [True, False])
def test_every_hardware_error_honours_the_shutdown_mask(kind: HardwareError, in_mask: bool) -> None:
    s = Servo(XM430_W350)
    mask = 1 << kind if in_mask else 0xFF & ~(1 << kind)
    assert s.write(63, bytes((mask,)), 0.0) == 0
    assert s.write(64, b"\x01", 0.0) == 0
    s.inject_hardware_error(kind, now=0.1)
    assert s.value("Hardware Error Status") == 1 << kind
    assert s.status_error(0) == 0x80  # Alert in every status
    assert s.torque_enabled is not in_mask
    assert s.write(64, b"\x01", 0.2) == 0
    assert s.torque_enabled is not in_mask  # only Reboot brings torque back after a shutdown
    s.reboot(1.0)
    assert (s.value("Hardware Error Status"), s.status_error(0)) == (0, 0)
    assert s.write(64, b"\x01", 1.2) == 0
    assert s.torque_enabled


def test_error_outside_the_shutdown_mask_alerts_but_keeps_torque() -> None:
    s = Servo(XL430_W250)
    assert s.write(64, b"\x01", 0.0) == 0
    s.inject_hardware_error(HardwareError.MOTOR_ENCODER)  # bit 3, not in the default mask 0x34
    assert s.value("Hardware Error Status") == 0x08
    assert s.torque_enabled
    assert s.status_error(0) == 0x80


def test_input_voltage_error_follows_the_supply_unless_masked() -> None:
    s = Servo(XL430_W250)
    assert s.write(64, b"\x01", 0.0) == 0
    s.set_input_voltage(150)  # above Max Voltage Limit 14.0 V
    assert (s.value("Present Input Voltage"), s.value("Hardware Error Status")) == (150, 0x01)
    assert s.torque_enabled  # input voltage is not in the default Shutdown mask
    s.set_input_voltage(120)
    assert s.value("Hardware Error Status") == 0
    assert s.write(64, b"\x00", 0.0) == 0
    assert s.write(63, b"\x35", 0.0) == 0  # now it is
    assert s.write(64, b"\x01", 0.0) == 0
    s.set_input_voltage(50)
    assert (s.value("Hardware Error Status"), s.torque_enabled) == (0x01, False)
    s.set_input_voltage(120)
    assert s.value("Hardware Error Status") == 0x01  # latched until reboot
    s.reboot(1.0)
    assert s.value("Hardware Error Status") == 0


def test_overheating_from_temperature() -> None:
    s = Servo(XM430_W350)
    assert s.write(64, b"\x01", 0.0) == 0
    s.set_temperature(80)
    assert s.value("Hardware Error Status") == 0  # limit 80 is allowed
    s.set_temperature(81)
    assert (s.value("Present Temperature"), s.value("Hardware Error Status")) == (81, 0x04)
    assert not s.torque_enabled
    with pytest.raises(ValueError, match="hardware error bit 8 is not 0-7"):
        s.inject_hardware_error(8)


def test_bus_watchdog_stops_the_servo_and_locks_goals() -> None:
    s = Servo(XL430_W250)
    assert s.write(11, b"\x01", 0.0) == 0
    assert s.write(64, b"\x01", 0.0) == 0
    assert s.write(104, i32(50), 0.0) == 0
    assert s.write(98, b"\x05", 0.0) == 0  # 100 ms
    s.note_instruction(0.05)
    s.advance(0.149)
    assert s.value("Bus Watchdog") == 5
    assert s.value("Present Velocity") == 50
    s.advance(0.2)
    assert s.value("Bus Watchdog") == -1
    assert s.value("Present Velocity") == 0
    assert (s.value("Profile Acceleration"), s.value("Profile Velocity")) == (0, 0)
    stopped = s.value("Present Position")
    s.advance(1.0)
    assert s.value("Present Position") == stopped  # stopped at expiry (0.15 s) and holds
    assert s.write(104, i32(150), 1.0) == ErrorNumber.DATA_RANGE
    assert s.write(98, b"\x00", 1.0) == 0
    assert s.write(104, i32(150), 1.0) == 0
    s.advance(2.0)
    assert s.value("Present Velocity") == 150


def test_watchdog_idle_with_torque_off() -> None:
    s = Servo(XL430_W250)
    assert s.write(98, b"\x01", 0.0) == 0
    s.advance(10.0)
    assert s.value("Bus Watchdog") == 1


def test_clear_multi_turn_only_when_stopped() -> None:
    s = Servo(XL430_W250)
    assert s.write(11, b"\x04", 0.0) == 0
    assert s.write(64, b"\x01", 0.0) == 0
    assert s.write(116, i32(2048 + 3 * 4096 + 100), 0.0) == 0
    s.advance(0.01)
    assert s.clear(b"\x01\x44\x58\x4c\x22", 0.01) == ErrorNumber.RESULT_FAIL
    s.advance(30.0)
    assert s.value("Present Position") == 2048 + 3 * 4096 + 100
    assert s.clear(b"\x01\x44\x58\x4c\x23", 30.0) == ErrorNumber.DATA_RANGE
    assert s.clear(b"\x01", 30.0) == ErrorNumber.DATA_LENGTH
    assert s.clear(b"\x01\x44\x58\x4c\x22", 30.0) == 0
    s.advance(30.1)
    assert s.value("Present Position") == 2148


def test_indirect_address_maps_reads_and_writes() -> None:
    s = Servo(XL430_W250, initial_position=0x0123)
    for k in range(4):
        assert s.write(168 + 2 * k, u16(132 + k), 0.0) == 0  # Indirect Data 1-4 -> Present Position
    assert s.write(176, u16(65), 0.0) == 0  # Indirect Data 5 -> LED
    assert s.read(224, 5) == (0, bytes((0x23, 0x01, 0, 0, 0)))
    assert s.write(228, b"\x01", 0.0) == 0
    assert s.value("LED") == 1
    assert s.write(168, u16(63), 0.0) == ErrorNumber.DATA_RANGE  # only RAM (64..661) can be mapped


def test_eeprom_persistence_round_trip() -> None:
    s = Servo(XM430_W350, servo_id=4)
    assert s.write(9, b"\x00", 0.0) == 0
    assert s.write(20, i32(-300), 0.0) == 0
    image = s.eeprom_bytes()
    assert len(image) == 64
    t = Servo(XM430_W350)
    t.load_eeprom(image, now=0.0)
    assert (t.id, t.value("Return Delay Time"), t.value("Homing Offset")) == (4, 0, -300)
    assert Servo(XM430_W350, eeprom=image).id == 4
    with pytest.raises(
        ValueError, match=r"EEPROM image is of model number 1020, this servo is a XL430-W250 \(1060\)"
    ):
        Servo(XL430_W250).load_eeprom(image)
    with pytest.raises(ValueError, match="EEPROM image is 10 bytes, expected 64"):
        t.load_eeprom(bytes(10))


def test_goal_position_packed_into_indirect_data_moves_the_servo() -> None:
    s = Servo(XC330_M288)  # indirect address 1-20 at 168, data at 208 (firmware 52)
    for k in range(4):
        assert s.write(168 + 2 * k, u16(116 + k), 0.0) == 0  # Indirect Data 1-4 -> Goal Position
    assert s.write(176, u16(64), 0.0) == 0  # Indirect Data 5 -> Torque Enable
    assert s.write(212, b"\x01", 0.0) == 0
    assert s.torque_enabled
    assert s.write(208, i32(5000), 0.0) == ErrorNumber.DATA_LIMIT  # the target's limit applies
    assert s.write(208, i32(3000), 0.0) == 0
    assert s.value("Goal Position") == 3000
    s.advance(5.0)
    assert s.value("Present Position") == 3000
    assert s.read(208, 4) == (0, i32(3000))
    assert s.write(210, u16(0), 0.0) == ErrorNumber.DATA_LENGTH  # half of Goal Position
    assert s.reg_write(208, i32(2500)) == 0
    assert s.action(5.0) == 0
    assert s.value("Goal Position") == 2500


def test_startup_configuration_torque_on_at_boot() -> None:
    s = Servo(XL430_W250)
    assert s.write(60, b"\x01", 0.0) == 0
    assert not s.torque_enabled  # only at the next boot
    s.reboot(1.0)
    assert s.torque_enabled
    assert s.value("Goal Position") == s.value("Present Position")
    assert Servo(XL430_W250, eeprom=s.eeprom_bytes()).torque_enabled


def test_eeprom_image_with_invalid_values_is_refused() -> None:
    image = bytearray(Servo(XL430_W250).eeprom_bytes())
    image[7] = 253
    with pytest.raises(
        ValueError, match=r"EEPROM image: ID \(address 7\) = 253 is not valid for a XL430-W250"
    ):
        Servo(XL430_W250).load_eeprom(bytes(image))
    image[7] = 1
    image[11] = 0  # current mode: the XL430 has none
    with pytest.raises(ValueError, match=r"Operating Mode \(address 11\) = 0 is not valid"):
        Servo(XL430_W250).load_eeprom(bytes(image))
    xc = bytearray(Servo(XC330_M288).eeprom_bytes())
    xc[8] = 7  # 4.5 Mbps: not on the X330
    with pytest.raises(ValueError, match=r"Baud Rate \(address 8\) = 7 is not valid for a XC330-M288"):
        Servo(XC330_M288).load_eeprom(bytes(xc))


_WRITABLE_SPOTS = [
    7,
    8,
    9,
    10,
    11,
    12,
    20,
    24,
    31,
    32,
    36,
    44,
    48,
    52,
    63,
    64,
    65,
    68,
    98,
    100,
    104,
    108,
    112,
    116,
]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from(_WRITABLE_SPOTS) | st.integers(0, 700), st.binary(min_size=1, max_size=9)),
        max_size=15,
    )
)
def test_a_refused_write_changes_nothing(writes: list[tuple[int, bytes]]) -> None:
    s = Servo(XM430_W350)
    for address, data in writes:
        before = bytes(s.mem)
        err = s.write(address, data, 0.0)
        if err:
            assert bytes(s.mem) == before, (address, data.hex(), err)
        else:
            assert s.read(address, len(data)) == (0, data) or address >= 168  # indirect data reads map
    assert s.value("ID") <= 252 and s.baud > 0
