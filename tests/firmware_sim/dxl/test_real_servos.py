"""Issue 16 on the simulator: firmware versions, XL330 models, forces on the shaft, and small fidelity
fixes. The firmware core in process on a fake time line, and the real dynamixel-sdk over the pty."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import dynamixel_sdk as sdk
import pytest
from firmware_sim.dxl.bus import Bus
from firmware_sim.dxl.control import ControlCommands
from firmware_sim.dxl.control_table import XL330_M077, XL330_M288, XL430_W250, XM430_W350
from firmware_sim.dxl.forces import COOL_TAU_S, FULL_EFFORT_ERROR, HEAT_RISE_C, OVERLOAD_AFTER_S
from firmware_sim.dxl.protocol2 import ErrorNumber, encode_instruction
from firmware_sim.dxl.server import clock_from_zero
from firmware_sim.dxl.servo import Servo

from .conftest import PatientPort, SimFactory

OK = sdk.COMM_SUCCESS
A_DRIVE_MODE, A_OPERATING_MODE, A_TORQUE, A_GOAL_PWM, A_GOAL_CURRENT = 10, 11, 64, 100, 102
A_GOAL_POSITION, A_MOVING, A_MOVING_STATUS, A_PRESENT_POSITION = 116, 122, 123, 132


def le(value: int, size: int) -> bytes:
    return value.to_bytes(size, "little", signed=value < 0)


def on(servo: Servo, goal: int | None = None, now: float = 0.0) -> None:
    assert servo.write(A_TORQUE, b"\x01", now) == 0
    if goal is not None:
        assert servo.write(A_GOAL_POSITION, le(goal, 4), now) == 0


def effort(servo: Servo) -> int:
    return (
        servo.value("Present Current") if servo.spec.has("Present Current") else servo.value("Present Load")
    )


# --- firmware versions ------------------------------------------------------------------------------


def sdk_bus(start_sim: SimFactory, bus: Bus) -> tuple[PatientPort, object]:
    sim = start_sim(bus, clock=clock_from_zero())
    port = PatientPort(str(sim.path))
    assert port.openPort() and port.setBaudRate(1_000_000)
    return port, sdk.PacketHandler(2.0)


def test_firmware_44_reports_itself_and_has_no_fast_sync_read(start_sim: SimFactory) -> None:
    bus = Bus.create([1, 2], "XL430-W250", baud=1_000_000, firmware=44)
    port, ph = sdk_bus(start_sim, bus)
    try:
        assert ph.read1ByteTxRx(port, 1, 6) == (44, OK, 0)  # Firmware Version
        assert ph.ping(port, 2) == (1060, OK, 0)
        group = sdk.GroupSyncRead(port, ph, A_PRESENT_POSITION, 4)
        assert group.addParam(1) and group.addParam(2)
        with port.impatient():
            assert group.fastSyncRead() == sdk.COMM_RX_TIMEOUT  # an undefined instruction: no status at all
        assert group.txRxPacket() == OK  # Sync Read works
        assert [group.getData(i, A_PRESENT_POSITION, 4) for i in (1, 2)] == [2048, 2048]
        # Drive Mode bit 3 (torque on by goal update) arrived with v45
        assert ph.write1ByteTxRx(port, 1, A_DRIVE_MODE, 8) == (OK, sdk.ERRNUM_DATA_RANGE)
        assert ph.write1ByteTxRx(port, 1, A_DRIVE_MODE, 4) == (OK, 0)  # time-based profile: from v42
    finally:
        port.closePort()


def test_firmware_versions_in_the_core() -> None:
    old = Bus.create([1], "XL430-W250", firmware=41)
    s = old.servos[1]
    assert isinstance(s, Servo)
    assert s.write(A_DRIVE_MODE, b"\x04", 0.0) == ErrorNumber.DATA_RANGE  # time-based profile from v42
    assert s.clear(b"\x01\x44\x58\x4c\x22", 0.0) == ErrorNumber.INSTRUCTION  # Clear from v42
    s.write(7, b"\x05", 0.0)  # ID 5
    old.feed(encode_instruction(0xFE, 0x06, b"\xff"), 0.0)  # broadcast reset-all: executed before v42
    assert old.all_servos[0].id == 1
    new = Bus.create([1], "XL430-W250", firmware=42)
    s2 = new.servos[1]
    assert isinstance(s2, Servo)
    s2.write(7, b"\x05", 0.0)
    new.feed(encode_instruction(0xFE, 0x06, b"\xff"), 0.0)  # ignored from v42
    assert new.all_servos[0].id == 5
    x330 = Servo(XL330_M288, firmware=45)
    assert not x330.has_fast_read and Servo(XL330_M288, firmware=46).has_fast_read
    assert Servo(XL430_W250, firmware=45).has_fast_read
    with pytest.raises(ValueError, match="firmware version 300"):
        Servo(XL430_W250, firmware=300)


def test_a_fast_sync_read_stops_at_a_servo_whose_firmware_lacks_it() -> None:
    bus = Bus([Servo(XL430_W250, 1), Servo(XL430_W250, 2, firmware=44)])
    request = encode_instruction(0xFE, 0x8A, le(A_PRESENT_POSITION, 2) + le(4, 2) + b"\x01\x02")
    (reply,) = bus.feed(request, 0.0)
    assert len(reply.data) == 8 + 8  # header, LEN, 0x55, then ID 1's block only: ID 2 never adds its own
    assert (
        bus.feed(encode_instruction(0xFE, 0x8A, le(A_PRESENT_POSITION, 2) + le(4, 2) + b"\x02\x01"), 0.1)
        == []
    )


# --- XL330 models -----------------------------------------------------------------------------------


def test_xl330_models_through_the_sdk(start_sim: SimFactory) -> None:
    bus = Bus.create([1, 2], "XL330-M288", models_of={2: "XL330-M077"}, baud=1_000_000)
    port, ph = sdk_bus(start_sim, bus)
    try:
        assert ph.ping(port, 1) == (1200, OK, 0)
        assert ph.ping(port, 2) == (1190, OK, 0)
        assert ph.read2ByteTxRx(port, 1, 38) == (1750, OK, 0)  # Current Limit, 1 mA
        assert ph.read4ByteTxRx(port, 1, 44) == (445, OK, 0)  # Velocity Limit
        assert ph.read4ByteTxRx(port, 2, 44) == (1620, OK, 0)
        assert ph.read2ByteTxRx(port, 1, 144)[0] == 50  # Present Input Voltage: 5.0 V
        assert ph.read1ByteTxRx(port, 1, 63) == (53, OK, 0)  # Shutdown: input voltage too
        assert ph.read1ByteTxRx(port, 1, 8) == (3, OK, 0)  # Baud Rate register (1 Mbit/s)
        assert ph.write1ByteTxRx(port, 1, 8, 7) == (OK, sdk.ERRNUM_DATA_RANGE)  # no 4.5 Mbit/s
        assert ph.write1ByteTxRx(port, 1, A_OPERATING_MODE, 5) == (OK, 0)  # current-based position
        assert ph.write2ByteTxRx(port, 1, A_GOAL_CURRENT, 1751) == (OK, sdk.ERRNUM_DATA_RANGE)
        assert ph.write2ByteTxRx(port, 1, A_GOAL_CURRENT, 300) == (OK, 0)
        assert ph.write1ByteTxRx(port, 1, A_TORQUE, 1) == (OK, 0)
        assert ph.read2ByteTxRx(port, 1, 126) == (0, OK, 0)  # Present Current at rest
        assert ph.read1ByteTxRx(port, 1, 6) == (52, OK, 0)
    finally:
        port.closePort()
    assert XL330_M077.units.current_ma == 1.0


# --- forces -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("spec", [XL430_W250, XM430_W350, XL330_M288])
def test_driving_into_a_hard_stop_stalls_and_a_sustained_full_effort_ends_in_overload(spec: object) -> None:
    s = Servo(spec, hard_stop=(1500, 2500))  # type: ignore[arg-type]
    on(s, 3000)
    s.advance(0.5)
    assert s.value("Present Position") == 2500
    assert s.value("Moving") == 1  # stays 1 in the stall
    assert s.value("Moving Status") & 0x08 and not s.value("Moving Status") & 0x01  # following error
    assert s.value("Present Velocity") == 0
    full = (
        1000
        if not s.spec.has("Present Current")
        else round(s.spec.units.stall_current_ma / s.spec.units.current_ma)
    )
    assert effort(s) == pytest.approx(full, abs=2)  # toward the stall value (full output here)
    assert s.value("Present PWM") == 885
    # a host polling every 10 ms: the Overload comes OVERLOAD_AFTER_S after the stall began
    s2 = Servo(spec, hard_stop=(1500, 2500))  # type: ignore[arg-type]
    on(s2, 3000)
    stalled_at = overload_at = None
    for k in range(1, 400):
        t = k * 0.01
        s2.advance(t)
        if stalled_at is None and s2.value("Present Position") == 2500:
            stalled_at = t
        if s2.value("Hardware Error Status"):
            overload_at = t
            break
    assert stalled_at is not None and overload_at is not None
    assert OVERLOAD_AFTER_S <= overload_at - stalled_at <= OVERLOAD_AFTER_S + 0.15
    s = s2
    assert s.value("Hardware Error Status") == 0x20  # Overload, in the Shutdown mask: torque off
    assert s.value("Torque Enable") == 0 and s.status_error() == 0x80
    s.advance(5.0)
    assert s.value("Present Position") == 2500 and effort(s) == 0


def test_a_stall_at_low_goal_pwm_or_goal_current_stays_low_and_never_overloads() -> None:
    s = Servo(XL430_W250, hard_stop=(1500, 2500))
    assert s.write(A_GOAL_PWM, le(221, 2), 0.0) == 0
    on(s, 1000)
    for t in (0.5, 3.0, 10.0):
        s.advance(t)
        assert s.value("Present Position") == 1500
        assert s.value("Present Load") == pytest.approx(-round(221 / 885 * 1000), abs=2)
    assert s.value("Hardware Error Status") == 0 and s.value("Moving") == 1
    c = Servo(XM430_W350, hard_stop=(1500, 2500))
    assert c.write(A_OPERATING_MODE, b"\x05", 0.0) == 0
    assert c.write(A_GOAL_CURRENT, le(200, 2), 0.0) == 0  # 538 mA of a 2300 mA stall
    on(c, 3000)
    c.advance(10.0)
    assert c.value("Present Position") == 2500
    assert c.value("Present Current") == pytest.approx(200, abs=1)
    assert c.value("Hardware Error Status") == 0


def test_the_goal_back_inside_the_stops_moves_the_shaft_again() -> None:
    s = Servo(XL430_W250, hard_stop=(1500, 2500))
    on(s, 3000)
    s.advance(0.5)
    s.write(A_GOAL_POSITION, le(2200, 4), 0.5)
    s.advance(1.5)
    assert s.value("Present Position") == 2200
    assert s.value("Moving") == 0 and s.value("Moving Status") & 0x01
    assert effort(s) == 0


def test_a_hand_turns_a_limp_shaft_freely_and_a_held_one_springs_back_with_a_current_spike() -> None:
    s = Servo(XL330_M288, hard_stop=(1000, 3000))
    s.turn(500, 0.0)
    s.advance(0.1)
    assert s.value("Present Position") == 2548 and s.value("Present Current") == 0
    s.turn(1000, 0.2)  # the stop holds it
    assert s.value("Present Position") == 3000
    on(s, now=0.3)
    assert s.value("Goal Position") == 3000
    s.turn(-200, 1.0)
    assert s.value("Present Position") == 2800
    spike = 0
    for k in range(1, 8):
        s.advance(1.0 + k * 0.01)
        spike = max(spike, s.value("Present Current"))
    assert spike > 1000  # toward the 1470 mA stall current: the servo pushes back
    s.advance(1.5)
    assert s.value("Present Position") == 3000 - 0  # returned
    assert abs(s.value("Present Current")) < 5


def test_a_steady_load_gives_a_steady_following_error_and_current() -> None:
    s = Servo(XM430_W350)
    on(s, 2048)
    s.set_load(4.1 * 0.25, 0.0)  # a quarter of the stall torque
    s.advance(1.0)
    assert s.value("Present Position") == 2048 + round(0.25 * FULL_EFFORT_ERROR)
    assert s.value("Present Current") == pytest.approx(-round(0.25 * 2300 / 2.69), abs=2)
    assert s.value("Present Velocity") == 0
    # beyond what the drive may give (Goal PWM at 10 %): the load turns the shaft
    s.write(A_GOAL_PWM, le(88, 2), 1.0)
    s.advance(1.5)
    p1 = s.value("Present Position")
    s.advance(2.0)
    assert s.value("Present Position") > p1 and s.value("Present Velocity") > 0
    with pytest.raises(ValueError, match="not within"):
        s.set_load(100.0, 2.0)


def test_temperature_follows_the_effort_coarsely() -> None:
    s = Servo(XL430_W250, hard_stop=(1500, 2500))
    assert s.write(A_GOAL_PWM, le(700, 2), 0.0) == 0
    on(s, 3000)
    for k in range(1, 121):
        s.advance(k * 1.0)
    rise = HEAT_RISE_C * (700 / 885) ** 2 * (1 - math.exp(-120 / COOL_TAU_S))  # two minutes at 79 %
    assert s.value("Present Temperature") == 30 + int(rise) == 38
    assert s.value("Hardware Error Status") == 0  # below the overload effort


def test_turn_and_load_over_the_control_channel() -> None:
    servo = Servo(XL430_W250)

    class Server:
        clock: Callable[[], float] = staticmethod(lambda: 0.0)

    commands = ControlCommands(Server(), lambda: {1: servo})  # type: ignore[arg-type]
    assert commands.handle({"cmd": "turn", "id": 1, "ticks": 100}) == {"ok": True, "id": 1, "ticks": 100}
    assert servo.value("Present Position") == 2148
    assert commands.handle({"cmd": "load", "id": 1, "torque": 0.5}) == {"ok": True, "id": 1, "torque": 0.5}
    assert commands.handle({"cmd": "turn", "id": 1, "ticks": 1.5})["error"] == (
        "turn: field 'ticks' must be an integer, got 1.5"
    )
    assert commands.handle({"cmd": "load", "id": 9, "torque": 0})["error"].startswith(
        "load: no servo with id 9"
    )


# --- fidelity ---------------------------------------------------------------------------------------


def test_goal_position_follows_present_after_clear_multi_turn(start_sim: SimFactory) -> None:
    bus = Bus.create([1], "XM430-W350", baud=1_000_000)
    port, ph = sdk_bus(start_sim, bus)
    try:
        assert ph.write1ByteTxRx(port, 1, A_OPERATING_MODE, 4) == (OK, 0)
        assert ph.write1ByteTxRx(port, 1, A_TORQUE, 1) == (OK, 0)
        assert ph.write4ByteTxRx(port, 1, A_GOAL_POSITION, 6000) == (OK, 0)
        deadline = time.monotonic() + 10.0  # a bounded loop of real transactions (about 0.4 s of motion)
        while ph.read1ByteTxRx(port, 1, A_MOVING)[0] and time.monotonic() < deadline:
            pass
        assert ph.read4ByteTxRx(port, 1, A_PRESENT_POSITION) == (6000, OK, 0)
        assert ph.clearMultiTurn(port, 1) == (OK, 0)
        present = ph.read4ByteTxRx(port, 1, A_PRESENT_POSITION)[0]
        assert present == 6000 % 4096
        assert ph.read4ByteTxRx(port, 1, A_GOAL_POSITION) == (present, OK, 0)
        assert ph.read1ByteTxRx(port, 1, A_MOVING) == (0, OK, 0)  # holds: no two-turn run back
    finally:
        port.closePort()


def test_a_refused_read_keeps_its_data_length(start_sim: SimFactory) -> None:
    bus = Bus.create([1], "XL430-W250", baud=1_000_000)
    port, ph = sdk_bus(start_sim, bus)
    try:
        data, comm, error = ph.readTxRx(port, 1, 14, 2)  # an undefined address
        assert (comm, error, data) == (OK, sdk.ERRNUM_ACCESS, [0, 0])
    finally:
        port.closePort()
