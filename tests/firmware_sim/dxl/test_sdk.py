"""The real dynamixel-sdk against the simulator over the pty, opening the real PATH.

The SDK busy-spins while it waits for a reply, so these tests are few and each transaction short; waits
for the servos are bounded loops of real transactions, never sleeps.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import dynamixel_sdk as sdk
import pytest

from .conftest import SdkRig

A_BAUD, A_RETURN_DELAY, A_OPERATING_MODE, A_HOMING_OFFSET = 8, 9, 11, 20
A_TORQUE, A_LED, A_P_GAIN = 64, 65, 84
A_PROFILE_ACCELERATION, A_PROFILE_VELOCITY, A_GOAL_POSITION = 108, 112, 116
A_MOVING, A_PRESENT_POSITION = 122, 132

OK = sdk.COMM_SUCCESS

RigFactory = Callable[..., SdkRig]


def s32(value: int) -> int:
    return value - (1 << 32) if value >= 1 << 31 else value


def u32(value: int) -> int:
    return value & 0xFFFFFFFF


def test_ping_reports_each_model_and_a_missing_id_times_out(make_rig: RigFactory) -> None:
    rig = make_rig()
    assert rig.packet.ping(rig.port, 1) == (1060, OK, 0)
    assert rig.packet.ping(rig.port, 2) == (1020, OK, 0)
    with rig.port.impatient():
        assert rig.packet.ping(rig.port, 3) == (0, sdk.COMM_RX_TIMEOUT, 0)


def test_read_and_write_of_one_two_and_four_bytes(make_rig: RigFactory) -> None:
    rig = make_rig()
    p, port = rig.packet, rig.port
    assert p.write1ByteTxRx(port, 1, A_LED, 1) == (OK, 0)
    assert p.read1ByteTxRx(port, 1, A_LED) == (1, OK, 0)
    assert p.write2ByteTxRx(port, 2, A_P_GAIN, 1234) == (OK, 0)
    assert p.read2ByteTxRx(port, 2, A_P_GAIN) == (1234, OK, 0)
    assert p.write4ByteTxRx(port, 1, A_PROFILE_VELOCITY, 30000) == (OK, 0)
    assert p.read4ByteTxRx(port, 1, A_PROFILE_VELOCITY) == (30000, OK, 0)
    assert p.read4ByteTxRx(port, 1, A_PRESENT_POSITION) == (2048, OK, 0)
    # the firmware's own refusals reach the host as status errors
    assert p.write1ByteTxRx(port, 1, A_TORQUE, 1) == (OK, 0)
    assert p.write1ByteTxRx(port, 1, A_RETURN_DELAY, 0) == (OK, sdk.ERRNUM_ACCESS)  # EEPROM, torque on


def test_a_goal_whose_bytes_need_stuffing_is_read_back_intact(make_rig: RigFactory) -> None:
    rig = make_rig()
    p, port = rig.packet, rig.port
    goal = -131073  # little-endian FF FF FD FF: stuffed in the instruction and in the status packet
    assert goal.to_bytes(4, "little", signed=True) == b"\xff\xff\xfd\xff"
    assert p.write1ByteTxRx(port, 1, A_OPERATING_MODE, 4) == (OK, 0)  # extended position: +-1,048,575
    assert p.write4ByteTxRx(port, 1, A_GOAL_POSITION, u32(goal)) == (OK, 0)
    value, comm, err = p.read4ByteTxRx(port, 1, A_GOAL_POSITION)
    assert (s32(value), comm, err) == (goal, OK, 0)
    assert p.write4ByteTxRx(port, 2, A_HOMING_OFFSET, u32(goal)) == (OK, 0)  # an EEPROM item too
    value, comm, err = p.read4ByteTxRx(port, 2, A_HOMING_OFFSET)
    assert (s32(value), comm, err) == (goal, OK, 0)


def test_set_baud_rate_closes_and_reopens_the_port_and_the_servos_follow(make_rig: RigFactory) -> None:
    rig = make_rig()
    p, port = rig.packet, rig.port
    for servo_id in (1, 2):
        assert p.write1ByteTxRx(port, servo_id, A_BAUD, 3) == (OK, 0)  # answered at 57600, then 1 Mbps
    serial_before = port.ser
    assert port.setBaudRate(1_000_000)
    assert port.ser is not serial_before  # a new file descriptor on the same PATH
    assert p.ping(port, 1) == (1060, OK, 0)
    assert p.ping(port, 2) == (1020, OK, 0)
    assert rig.sim.server.host_baud() == 1_000_000


def test_group_sync_write_then_sync_read_normal_and_fast(make_rig: RigFactory) -> None:
    rig = make_rig()
    p, port = rig.packet, rig.port
    write = sdk.GroupSyncWrite(port, p, A_GOAL_POSITION, 4)
    assert write.addParam(1, list((1000).to_bytes(4, "little")))
    assert write.addParam(2, list((3000).to_bytes(4, "little")))
    assert write.txPacket() == OK
    for fast in (False, True):
        read = sdk.GroupSyncRead(port, p, A_GOAL_POSITION, 4)
        assert read.addParam(1) and read.addParam(2)
        assert (read.fastSyncRead() if fast else read.txRxPacket()) == OK
        assert read.isAvailable(1, A_GOAL_POSITION, 4) and read.isAvailable(2, A_GOAL_POSITION, 4)
        assert (read.getData(1, A_GOAL_POSITION, 4), read.getData(2, A_GOAL_POSITION, 4)) == (1000, 3000)


def test_group_bulk_read_normal_and_fast(make_rig: RigFactory) -> None:
    rig = make_rig()
    p, port = rig.packet, rig.port
    assert p.write1ByteTxRx(port, 2, A_LED, 1) == (OK, 0)
    for fast in (False, True):
        read = sdk.GroupBulkRead(port, p)
        assert read.addParam(1, A_PRESENT_POSITION, 4)
        assert read.addParam(2, A_LED, 1)
        assert (read.fastBulkRead() if fast else read.txRxPacket()) == OK
        assert read.getData(1, A_PRESENT_POSITION, 4) == 2048
        assert read.getData(2, A_LED, 1) == 1


def test_reboot_resets_ram_and_factory_reset_restores_eeprom(make_rig: RigFactory) -> None:
    rig = make_rig()
    for servo in rig.bus.all_servos:
        servo.boot_time_s = 0.0  # no restart window, so the test need not wait for it
    p, port = rig.packet, rig.port
    assert p.write1ByteTxRx(port, 1, A_LED, 1) == (OK, 0)
    assert p.write1ByteTxRx(port, 1, A_RETURN_DELAY, 0) == (OK, 0)
    assert p.reboot(port, 1) == (OK, 0)
    assert p.read1ByteTxRx(port, 1, A_LED) == (0, OK, 0)  # RAM back to defaults
    assert p.read1ByteTxRx(port, 1, A_RETURN_DELAY) == (0, OK, 0)  # EEPROM kept
    assert p.factoryReset(port, 1, 0x02) == (OK, 0)  # all but ID and baud
    assert p.read1ByteTxRx(port, 1, A_RETURN_DELAY) == (250, OK, 0)


def test_a_real_time_move_ends_at_the_goal_within_one_tick(make_rig: RigFactory) -> None:
    rig = make_rig(ids=(1,))
    p, port = rig.packet, rig.port
    assert p.write4ByteTxRx(port, 1, A_PROFILE_ACCELERATION, 100) == (OK, 0)
    assert p.write4ByteTxRx(port, 1, A_PROFILE_VELOCITY, 300) == (OK, 0)  # ~4.7 ticks/ms
    assert p.write1ByteTxRx(port, 1, A_TORQUE, 1) == (OK, 0)
    goal = 2048 + 400
    assert p.write4ByteTxRx(port, 1, A_GOAL_POSITION, goal) == (OK, 0)
    moving_seen = False
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        moving, comm, err = p.read1ByteTxRx(port, 1, A_MOVING)
        assert (comm, err) == (OK, 0)
        moving_seen = moving_seen or moving == 1
        if moving_seen and moving == 0:
            break
    else:
        pytest.fail("the move did not finish within 5 s")
    present, comm, err = p.read4ByteTxRx(port, 1, A_PRESENT_POSITION)
    assert (comm, err) == (OK, 0)
    assert abs(s32(present) - goal) <= 1
