"""Each transport fault, injected over the control socket, as the real dynamixel-sdk sees it."""

from __future__ import annotations

import errno
import os
import termios
from collections.abc import Callable

import dynamixel_sdk as sdk
import pytest
import serial

from .conftest import PatientPort, SdkRig

OK = sdk.COMM_SUCCESS
A_TORQUE, A_HW_ERROR, A_PRESENT_VOLTAGE, A_PRESENT_TEMPERATURE = 64, 70, 144, 146
PING_STATUS_LEN = 14

RigFactory = Callable[..., SdkRig]


def test_a_dropped_reply_is_a_timeout(make_rig: RigFactory) -> None:
    rig = make_rig()
    with rig.sim.control() as ctl:
        assert ctl.send({"cmd": "drop_rate", "value": 1.0})["ok"]
        with rig.port.impatient():
            assert rig.packet.ping(rig.port, 1) == (0, sdk.COMM_RX_TIMEOUT, 0)
        assert ctl.send({"cmd": "drop_rate", "value": 0.0})["ok"]
        assert rig.packet.ping(rig.port, 1) == (1060, OK, 0)
        assert ctl.send({"cmd": "state"})["stats"]["dropped"] == 1


def test_a_corrupted_reply_is_rx_corrupt(make_rig: RigFactory) -> None:
    rig = make_rig(seed=11)
    with rig.sim.control() as ctl:
        assert ctl.send({"cmd": "corrupt_rate", "value": 1.0})["ok"]
        _, comm, _ = rig.packet.read4ByteTxRx(rig.port, 1, 132)
        assert comm == sdk.COMM_RX_CORRUPT
        assert ctl.send({"cmd": "corrupt_rate", "value": 0.0})["ok"]
        assert rig.packet.read4ByteTxRx(rig.port, 1, 132) == (2048, OK, 0)


def test_a_reply_delayed_past_the_host_timeout_times_out_then_arrives_late(make_rig: RigFactory) -> None:
    rig = make_rig()
    with rig.sim.control() as ctl:
        assert ctl.send({"cmd": "delay", "seconds": 0.06})["ok"]  # the SDK waits ~34 ms at 57600
        with rig.port.impatient():
            assert rig.packet.ping(rig.port, 1) == (0, sdk.COMM_RX_TIMEOUT, 0)
        rig.port.ser.timeout = 2.0
        late = rig.port.ser.read(PING_STATUS_LEN)
        rig.port.ser.timeout = 0
        assert late == bytes.fromhex("ff ff fd 00 01 07 00 55 00") + late[9:]  # the ping's status, too late
        assert ctl.send({"cmd": "delay", "seconds": 0})["ok"]
        assert rig.packet.ping(rig.port, 1) == (1060, OK, 0)


def test_garbage_before_a_reply_and_between_transactions_is_skipped_by_the_host(make_rig: RigFactory) -> None:
    rig = make_rig()
    with rig.sim.control() as ctl:
        assert ctl.send({"cmd": "garbage", "bytes": "ff ff 00 fd 12 ff", "when": "next_reply"})["ok"]
        assert rig.packet.read4ByteTxRx(rig.port, 2, 132) == (2048, OK, 0)
        assert ctl.send({"cmd": "garbage", "bytes": "ff ff fd 00 01"})["ok"]  # a broken header on its own
        assert rig.packet.ping(rig.port, 2) == (1020, OK, 0)
        assert ctl.send({"cmd": "state"})["stats"]["garbage_bytes"] == 11


def test_a_baud_mismatch_gets_no_answer(make_rig: RigFactory) -> None:
    rig = make_rig(baud=1_000_000)  # servos at 1 Mbps
    assert rig.port.setBaudRate(57600)  # host at 57600
    with rig.port.impatient():
        assert rig.packet.ping(rig.port, 1) == (0, sdk.COMM_RX_TIMEOUT, 0)
    assert rig.port.setBaudRate(1_000_000)
    assert rig.packet.ping(rig.port, 1) == (1060, OK, 0)


def test_the_bus_vanishes_and_comes_back(make_rig: RigFactory) -> None:
    rig = make_rig()
    path = str(rig.sim.path)
    with rig.sim.control() as ctl:
        assert ctl.send({"cmd": "vanish"})["ok"]
        assert not os.path.lexists(path)
        with pytest.raises(termios.error) as err:
            rig.packet.ping(rig.port, 1)  # the open port hangs up: EIO, as an unplugged adapter gives
        assert err.value.args[0] == errno.EIO
        assert rig.port.is_using  # the SDK leaves its busy flag set after the exception
        assert rig.packet.ping(rig.port, 1) == (0, sdk.COMM_PORT_BUSY, 0)
        with pytest.raises(serial.SerialException):
            sdk.PortHandler(path).openPort()  # and PATH is gone
        assert ctl.send({"cmd": "appear"})["generation"] == 2
    port = PatientPort(path)  # reconnect: a fresh PortHandler on the same PATH
    assert port.openPort() and port.setBaudRate(57600)
    try:
        assert rig.packet.ping(port, 1) == (1060, OK, 0)
        assert rig.packet.ping(port, 2) == (1020, OK, 0)
    finally:
        port.closePort()


def test_servo_faults_from_the_control_channel_reach_the_host(make_rig: RigFactory) -> None:
    rig = make_rig()
    p, port = rig.packet, rig.port
    assert p.write1ByteTxRx(port, 1, A_TORQUE, 1) == (OK, 0)
    with rig.sim.control() as ctl:
        assert ctl.send({"cmd": "voltage", "id": 2, "raw": 118})["ok"]
        assert ctl.send({"cmd": "temperature", "id": 2, "celsius": 41})["ok"]
        assert ctl.send({"cmd": "hardware_error", "id": 1, "kind": "overload"})["ok"]
        reply = ctl.send({"cmd": "temperature", "id": 2, "celsius": 300})
    assert reply == {"ok": False, "error": "temperature: field 'celsius' must be in [0, 255], got 300"}
    assert p.read2ByteTxRx(port, 2, A_PRESENT_VOLTAGE) == (118, OK, 0)
    assert p.read1ByteTxRx(port, 2, A_PRESENT_TEMPERATURE) == (41, OK, 0)
    assert p.read1ByteTxRx(port, 1, A_HW_ERROR) == (0x20, OK, sdk.ERRBIT_ALERT)  # overload bit, Alert set
    assert p.read1ByteTxRx(port, 1, A_TORQUE) == (0, OK, sdk.ERRBIT_ALERT)  # shut down
