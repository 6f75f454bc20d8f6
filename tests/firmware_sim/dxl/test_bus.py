"""The bus end to end through ``Bus.feed``: exact reply bytes, broadcast and status-return rules, group
reads parsed by the real dynamixel-sdk's code (its packet handler and group classes on an in-memory port),
faults and the watchdog on a fake clock."""

from __future__ import annotations

from typing import Any

import dynamixel_sdk as sdk
import pytest
from firmware_sim.dxl.bus import Bus, Reply
from firmware_sim.dxl.control_table import XL430_W250, XM430_W350
from firmware_sim.dxl.protocol2 import (
    StatusPacket,
    decode_fast_status,
    decode_status,
    encode_instruction,
)
from firmware_sim.dxl.servo import HardwareError, Servo
from hypothesis import given, settings
from hypothesis import strategies as st


def h(text: str) -> bytes:
    return bytes.fromhex(text)


def i32(v: int) -> bytes:
    return v.to_bytes(4, "little", signed=True)


def statuses(replies: list[Reply]) -> list[StatusPacket]:
    return [decode_status(r.data) for r in replies]


class BusPort:
    """Stands in for the SDK's ``PortHandler``: what the SDK writes goes into ``Bus.feed`` at the fake
    clock ``now``; the replies are what its reads return. Nothing else is faked: packet building, CRC,
    parsing and the group classes are the SDK's own."""

    def __init__(self, bus: Bus, baud: int = 57600) -> None:
        self.bus = bus
        self.baud = baud
        self.now = 0.0
        self.is_using = False
        self.rx = bytearray()
        self.sent: list[bytes] = []

    def clearPort(self) -> None:
        self.rx.clear()

    def writePort(self, packet: Any) -> int:
        data = bytes(packet)
        self.sent.append(data)
        for reply in self.bus.feed(data, self.now, self.baud):
            self.rx += reply.data
        return len(data)

    def readPort(self, length: int) -> bytes:
        out = bytes(self.rx[:length])
        del self.rx[:length]
        return out

    def isPacketTimeout(self) -> bool:
        return not self.rx  # every reply is already here; nothing more will come

    def setPacketTimeout(self, packet_length: int) -> None:
        """No timeout to arm: every reply is already in memory."""

    def setPacketTimeoutMillis(self, msec: float) -> None:
        """No timeout to arm: every reply is already in memory."""

    def getBaudRate(self) -> int:
        return self.baud


@pytest.fixture
def bus() -> Bus:
    return Bus.create([1, 2], "XL430-W250")


PH = sdk.PacketHandler(2.0)


# ------------------------------------------------------------------ exact bytes
def test_ping_read_write_exact_replies(bus: Bus) -> None:
    assert bus.feed(h("ff ff fd 00 01 03 00 01 19 4e"), 0.0) == [
        Reply(1, h("ff ff fd 00 01 07 00 55 00 24 04 30 ba df"), 500e-6)
    ]
    [r] = bus.feed(h("ff ff fd 00 01 07 00 02 84 00 04 00 1d 15"), 0.01)  # Present Position
    assert r.data == h("ff ff fd 00 01 08 00 55 00 00 08 00 00 1c 38")
    [r] = bus.feed(h("ff ff fd 00 01 09 00 03 74 00 00 02 00 00 ca 89"), 0.02)  # Goal Position 512
    assert r.data == h("ff ff fd 00 01 04 00 55 00 a1 0c")  # the e-manual's empty status
    assert bus.servos[1].value("Goal Position") == 512


EMPTY_STATUS_1 = h("ff ff fd 00 01 04 00 55 00 a1 0c")


def test_e_manual_exchanges_byte_for_byte() -> None:
    """The e-manual's instruction packets, sent to servos in the e-manual's stated conditions, get its
    status packets back exactly."""
    one = Servo(XM430_W350, servo_id=1, initial_position=166)
    two = Servo(XM430_W350, servo_id=2, initial_position=2079)
    bus = Bus([one, two])
    one.set_input_voltage(119)
    two.set_temperature(36)

    def exchange(packet: str, now: float = 0.0) -> list[bytes]:
        return [r.data for r in bus.feed(h(packet), now)]

    assert exchange("ff ff fd 00 01 07 00 02 84 00 04 00 1d 15") == [
        h("ff ff fd 00 01 08 00 55 00 a6 00 00 00 8c c0")
    ]
    assert exchange("ff ff fd 00 fe 09 00 82 84 00 04 00 01 02 ce fa") == [
        h("ff ff fd 00 01 08 00 55 00 a6 00 00 00 8c c0"),
        h("ff ff fd 00 02 08 00 55 00 1f 08 00 00 ba be"),
    ]
    assert exchange("ff ff fd 00 fe 0d 00 92 01 90 00 02 00 02 92 00 01 00 1a 05") == [
        h("ff ff fd 00 01 06 00 55 00 77 00 c3 69"),
        h("ff ff fd 00 02 05 00 55 00 24 8b a9"),
    ]
    assert exchange("ff ff fd 00 01 09 00 03 74 00 00 02 00 00 ca 89") == [EMPTY_STATUS_1]  # write 512
    assert exchange("ff ff fd 00 01 09 00 04 68 00 c8 00 00 00 ae 8e") == [EMPTY_STATUS_1]  # reg write
    assert one.value("Registered Instruction") == 1
    assert exchange("ff ff fd 00 01 03 00 05 02 ce") == [EMPTY_STATUS_1]  # action
    assert one.value("Goal Velocity") == 200
    assert exchange("ff ff fd 00 01 08 00 10 01 44 58 4c 22 b1 dc") == [EMPTY_STATUS_1]  # clear
    assert exchange("ff ff fd 00 01 03 00 08 2f 4e") == [EMPTY_STATUS_1]  # reboot
    assert exchange("ff ff fd 00 01 04 00 06 01 a1 e6") == []  # restarting: not listening yet
    assert exchange("ff ff fd 00 01 04 00 06 01 a1 e6", 1.0) == [EMPTY_STATUS_1]  # factory reset
    packet = "ff ff fd 00 fe 11 00 83 74 00 04 00 01 96 00 00 00 02 aa 00 00 00 82 87"  # sync write
    assert exchange(packet, 2.0) == []
    assert (one.value("Goal Position"), two.value("Goal Position")) == (150, 170)
    assert one.write(32, (150).to_bytes(2, "little"), 2.0) == 0 and two.write(31, b"\x46", 2.0) == 0
    assert exchange("ff ff fd 00 fe 10 00 93 01 20 00 02 00 a0 00 02 1f 00 01 00 50 b7 68", 2.0) == []
    assert (one.value("Max Voltage Limit"), two.value("Temperature Limit")) == (160, 80)


def test_replies_are_parsed_by_the_sdk(bus: Bus) -> None:
    port = BusPort(bus)
    assert PH.ping(port, 2) == (1060, sdk.COMM_SUCCESS, 0)
    assert PH.read2ByteTxRx(port, 1, 0) == (1060, sdk.COMM_SUCCESS, 0)
    assert PH.read1ByteTxRx(port, 1, 9) == (250, sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxRx(port, 1, 65, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH.write2ByteTxRx(port, 1, 36, 600) == (sdk.COMM_SUCCESS, 0)
    assert PH.read2ByteTxRx(port, 1, 36) == (600, sdk.COMM_SUCCESS, 0)
    assert PH.ping(port, 7)[1] == sdk.COMM_RX_TIMEOUT


def test_goal_value_needing_stuffing_is_read_back_intact() -> None:
    bus = Bus.create([1], "XL430-W250")
    port = BusPort(bus)
    assert PH.write1ByteTxRx(port, 1, 11, 4) == (sdk.COMM_SUCCESS, 0)  # extended position
    goal = -131073  # bytes ff ff fd ff
    assert PH.write4ByteTxRx(port, 1, 116, goal & 0xFFFFFFFF) == (sdk.COMM_SUCCESS, 0)
    # dynamixel-sdk 4.1 (Python) drops the result of addStuffing(): the packet goes out unstuffed, framed
    # by its LEN. The firmware frames by LEN too, so it takes it, as a real servo does.
    assert port.sent[-1][:14] == h("ff ff fd 00 01 09 00 03 74 00 ff ff fd ff")
    assert bus.servos[1].value("Goal Position") == goal
    # the properly stuffed form (what the e-manual specifies) is taken as well
    [r] = bus.feed(encode_instruction(1, 3, h("74 00") + i32(goal)), 0.0)
    assert decode_status(r.data).error == 0
    assert encode_instruction(1, 3, h("74 00") + i32(goal))[:15] == h(
        "ff ff fd 00 01 0a 00 03 74 00 ff ff fd fd ff"
    )
    assert PH.read4ByteTxRx(port, 1, 116) == (goal & 0xFFFFFFFF, sdk.COMM_SUCCESS, 0)
    [r] = bus.feed(encode_instruction(1, 2, h("74 00 04 00")), 0.1)
    assert r.data[5:7] == h("09 00") and r.data[9:14] == h("ff ff fd fd ff")  # stuffed on the way out


def test_access_range_and_limit_errors_on_the_wire(bus: Bus) -> None:
    port = BusPort(bus)
    assert PH.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxRx(port, 1, 9, 0) == (sdk.COMM_SUCCESS, 7)  # EEPROM with torque on
    assert port.rx == b""
    [r] = bus.feed(encode_instruction(1, 3, h("09 00 00")), 1.0)
    assert r.data == h("ff ff fd 00 01 04 00 55 07 b0 8c")
    assert PH.write1ByteTxRx(port, 1, 68, 3) == (sdk.COMM_SUCCESS, 4)  # Data Range
    assert PH.write4ByteTxRx(port, 1, 116, 5000) == (sdk.COMM_SUCCESS, 6)  # Data Limit
    assert PH.write2ByteTxRx(port, 1, 116, 10) == (sdk.COMM_SUCCESS, 5)  # Data Length
    assert PH.write1ByteTxRx(port, 1, 0, 1) == (sdk.COMM_SUCCESS, 7)  # read-only
    assert PH.readTxRx(port, 1, 661, 4)[1:] == (sdk.COMM_SUCCESS, 7)  # past the end
    assert PH.action(port, 1) == sdk.COMM_SUCCESS
    [r] = bus.feed(encode_instruction(1, 0x05), 1.0)
    assert decode_status(r.data) == StatusPacket(1, 2, b"")  # Action without Reg Write
    [r] = bus.feed(encode_instruction(1, 0x77), 1.0)
    assert decode_status(r.data) == StatusPacket(1, 2, b"")  # undefined instruction


def test_crc_error_is_answered_with_error_3(bus: Bus) -> None:
    bad = bytearray(h("ff ff fd 00 01 07 00 02 84 00 04 00 1d 15"))
    bad[-1] ^= 0xFF
    assert bus.feed(bytes(bad), 0.0) == [Reply(1, h("ff ff fd 00 01 04 00 55 03 ab 0c"), 500e-6)]
    bad[4] = 0xFE  # broadcast: nobody answers
    assert bus.feed(bytes(bad), 0.0) == []
    assert statuses(bus.feed(encode_instruction(1, 1), 0.0))[0].params == h("24 04 30")  # resynced


def test_status_return_level(bus: Bus) -> None:
    port = BusPort(bus)
    # the write that sets level 0 is not answered: the level is checked after the instruction ran
    assert PH.write1ByteTxRx(port, 1, 68, 0) == (sdk.COMM_RX_TIMEOUT, 0)
    assert bus.feed(encode_instruction(1, 2, h("84 00 04 00")), 0.0) == []
    assert bus.feed(encode_instruction(1, 3, h("41 00 01")), 0.0) == []
    assert bus.servos[1].value("LED") == 1
    assert len(bus.feed(encode_instruction(1, 1), 0.0)) == 1  # ping always
    bus.feed(encode_instruction(1, 3, h("44 00 01")), 0.0)
    assert len(bus.feed(encode_instruction(1, 2, h("84 00 04 00")), 0.0)) == 1
    assert bus.feed(encode_instruction(1, 3, h("41 00 00")), 0.0) == []
    assert bus.feed(encode_instruction(1, 0x08), 0.0) == []  # reboot: no status at level 1
    port.now = 0.05
    assert PH.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT  # restarting
    port.now = 1.0
    assert PH.ping(port, 1) == (1060, sdk.COMM_SUCCESS, 0)
    assert PH.read1ByteTxRx(port, 1, 68) == (2, sdk.COMM_SUCCESS, 0)  # RAM back to defaults


def test_broadcast_rules() -> None:
    bus = Bus.create([3, 1, 2], "XL430-W250", models_of={2: "XM430-W350"})
    replies = bus.feed(h("ff ff fd 00 fe 03 00 01 31 42"), 0.0)
    assert [r.servo_id for r in replies] == [1, 2, 3]  # in ID order
    assert statuses(replies)[1] == StatusPacket(2, 0, h("fc 03 30"))  # model 1020
    assert bus.feed(encode_instruction(0xFE, 3, h("41 00 01")), 0.0) == []
    assert [s.value("LED") for s in bus.servos.values()] == [1, 1, 1]
    assert bus.feed(encode_instruction(0xFE, 2, h("41 00 01 00")), 0.0) == []
    assert bus.feed(encode_instruction(0xFE, 4, h("41 00 00")), 0.0) == []
    assert [s.value("Registered Instruction") for s in bus.servos.values()] == [1, 1, 1]
    assert bus.feed(encode_instruction(0xFE, 5), 0.0) == []
    assert [s.value("LED") for s in bus.servos.values()] == [0, 0, 0]
    assert bus.feed(encode_instruction(0xFE, 6, h("ff")), 0.0) == []  # reset-all ignored on broadcast
    assert sorted(bus.servos) == [1, 2, 3]
    assert bus.feed(encode_instruction(0xFE, 8), 0.0) == []
    assert bus.feed(encode_instruction(0xFE, 1), 0.05) == []  # all restarting
    assert len(bus.feed(encode_instruction(0xFE, 1), 0.2)) == 3


def test_sdk_broadcast_ping() -> None:
    bus = Bus.create([5, 1], "XC330-M288")
    port = BusPort(bus)
    assert PH.broadcastPing(port) == ({1: [1240, 52], 5: [1240, 52]}, sdk.COMM_SUCCESS)


# ------------------------------------------------------------------ group reads and writes
def test_sync_write_then_sync_read_with_the_sdk(bus: Bus) -> None:
    port = BusPort(bus)
    for sid in (1, 2):
        assert PH.write1ByteTxRx(port, sid, 64, 1) == (sdk.COMM_SUCCESS, 0)
    sw = sdk.GroupSyncWrite(port, PH, 116, 4)
    assert sw.addParam(1, list(i32(1000))) and sw.addParam(2, list(i32(3000)))
    assert sw.txPacket() == sdk.COMM_SUCCESS
    assert port.rx == b""  # sync write: no reply
    port.now = 10.0
    sr = sdk.GroupSyncRead(port, PH, 132, 4)
    assert sr.addParam(2) and sr.addParam(1)
    assert sr.txRxPacket() == sdk.COMM_SUCCESS
    assert (sr.getData(1, 132, 4), sr.getData(2, 132, 4)) == (1000, 3000)
    port.now = 10.1
    assert sr.fastSyncRead() == sdk.COMM_SUCCESS
    assert (sr.getData(1, 132, 4), sr.getData(2, 132, 4)) == (1000, 3000)


def test_sync_read_replies_in_list_order_and_skips_missing(bus: Bus) -> None:
    replies = bus.feed(encode_instruction(0xFE, 0x82, h("84 00 04 00 02 09 01")), 0.0)
    assert [r.servo_id for r in replies] == [2, 1]
    assert statuses(replies) == [StatusPacket(2, 0, i32(2048)), StatusPacket(1, 0, i32(2048))]


def test_fast_sync_read_is_one_packet_with_running_crcs(bus: Bus) -> None:
    [r] = bus.feed(encode_instruction(0xFE, 0x8A, h("84 00 04 00 02 01")), 0.0)
    assert (r.servo_id, r.return_delay_s) == (2, 500e-6)
    assert r.data[:8] == h("ff ff fd 00 fe 11 00 55")
    assert decode_fast_status(r.data, [4, 4]) == [
        StatusPacket(2, 0, i32(2048)),
        StatusPacket(1, 0, i32(2048)),
    ]
    # a listed servo that is missing: the packet stops before its block, LEN still counts it
    [r] = bus.feed(encode_instruction(0xFE, 0x8A, h("84 00 04 00 01 09 02")), 0.0)
    assert r.data[5:7] == h("19 00") and len(r.data) == 8 + 8
    port = BusPort(bus)
    sr = sdk.GroupSyncRead(port, PH, 132, 4)
    sr.addParam(1)
    sr.addParam(9)
    assert sr.fastSyncRead() == sdk.COMM_RX_CORRUPT


def test_bulk_read_normal_and_fast_with_the_sdk() -> None:
    bus = Bus.create([1, 2], "XM430-W350")
    port = BusPort(bus)
    bus.servos[2].set_temperature(36)
    bus.servos[1].set_input_voltage(119)
    br = sdk.GroupBulkRead(port, PH)
    assert br.addParam(1, 144, 2) and br.addParam(2, 146, 1)
    assert port.sent == []
    assert br.txRxPacket() == sdk.COMM_SUCCESS
    assert port.sent[-1] == h("ff ff fd 00 fe 0d 00 92 01 90 00 02 00 02 92 00 01 00 1a 05")  # e-manual
    assert (br.getData(1, 144, 2), br.getData(2, 146, 1)) == (119, 36)
    br2 = sdk.GroupBulkRead(port, PH)
    assert br2.addParam(1, 132, 4) and br2.addParam(2, 144, 2)
    assert br2.fastBulkRead() == sdk.COMM_SUCCESS
    assert (br2.getData(1, 132, 4), br2.getData(2, 144, 2)) == (2048, 120)
    [r] = bus.feed(encode_instruction(0xFE, 0x9A, h("01 84 00 04 00 02 90 00 02 00")), 0.0)
    assert decode_fast_status(r.data, [4, 2]) == [
        StatusPacket(1, 0, i32(2048)),
        StatusPacket(2, 0, h("78 00")),
    ]


def test_bulk_write_e_manual_example() -> None:
    bus = Bus.create([1, 2], "XM430-W350")
    packet = h("ff ff fd 00 fe 10 00 93 01 20 00 02 00 a0 00 02 1f 00 01 00 50 b7 68")
    bus.servos[1].write(32, (150).to_bytes(2, "little"), 0.0)
    bus.servos[2].write(31, bytes((70,)), 0.0)
    assert bus.feed(packet, 0.0) == []
    assert (bus.servos[1].value("Max Voltage Limit"), bus.servos[2].value("Temperature Limit")) == (160, 80)


def test_group_read_error_byte_carries_alert(bus: Bus) -> None:
    bus.servos[2].inject_hardware_error(HardwareError.OVERLOAD)
    replies = bus.feed(encode_instruction(0xFE, 0x82, h("46 00 01 00 01 02")), 0.0)
    assert statuses(replies) == [StatusPacket(1, 0, h("00")), StatusPacket(2, 0x80, h("20"))]
    [r] = bus.feed(encode_instruction(0xFE, 0x8A, h("46 00 01 00 01 02")), 0.0)
    assert [p.error for p in decode_fast_status(r.data, [1, 1])] == [0, 0x80]


# ------------------------------------------------------------------ instructions with state
def test_reg_write_and_action_through_the_sdk(bus: Bus) -> None:
    port = BusPort(bus)
    assert PH.regWriteTxRx(port, 1, 65, 1, [1]) == (sdk.COMM_SUCCESS, 0)
    assert PH.read1ByteTxRx(port, 1, 69) == (1, sdk.COMM_SUCCESS, 0)
    assert PH.read1ByteTxRx(port, 1, 65) == (0, sdk.COMM_SUCCESS, 0)
    assert PH.action(port, 0xFE) == sdk.COMM_SUCCESS
    assert PH.read1ByteTxRx(port, 1, 65) == (1, sdk.COMM_SUCCESS, 0)


def test_factory_reset_and_id_change(bus: Bus) -> None:
    port = BusPort(bus)
    assert PH.write1ByteTxRx(port, 2, 7, 9) == (sdk.COMM_SUCCESS, 0)  # status under the old ID
    assert sorted(bus.servos) == [1, 9]
    assert PH.ping(port, 9) == (1060, sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxRx(port, 9, 9, 0) == (sdk.COMM_SUCCESS, 0)
    assert PH.factoryReset(port, 9, 0x01) == (sdk.COMM_SUCCESS, 0)
    port.now = 1.0
    assert PH.read1ByteTxRx(port, 9, 9) == (250, sdk.COMM_SUCCESS, 0)
    assert PH.factoryReset(port, 9, 0xFF) == (sdk.COMM_SUCCESS, 0)
    port.now = 2.0
    assert sorted(bus.servos) == [1]  # two servos now share ID 1
    assert len(bus.all_servos) == 2
    assert len(bus.feed(encode_instruction(1, 1), 2.0)) == 2  # both answer: a collision on a real bus


def test_reboot_clears_a_shutdown_through_the_sdk(bus: Bus) -> None:
    port = BusPort(bus)
    assert PH.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    bus.servos[1].inject_hardware_error(HardwareError.OVERHEATING)
    assert PH.read1ByteTxRx(port, 1, 70) == (0x04, sdk.COMM_SUCCESS, 0x80)
    assert PH.read1ByteTxRx(port, 1, 64) == (0, sdk.COMM_SUCCESS, 0x80)
    assert PH.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0x80)
    assert PH.read1ByteTxRx(port, 1, 64) == (0, sdk.COMM_SUCCESS, 0x80)
    assert PH.ping(port, 2) == (1060, sdk.COMM_SUCCESS, 0)  # the other servo is fine
    assert PH.reboot(port, 1) == (sdk.COMM_SUCCESS, 0x80)
    port.now = 0.5
    assert PH.read1ByteTxRx(port, 1, 70) == (0, sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH.read1ByteTxRx(port, 1, 64) == (1, sdk.COMM_SUCCESS, 0)


def test_clear_multi_turn_through_the_sdk(bus: Bus) -> None:
    port = BusPort(bus)
    assert PH.write1ByteTxRx(port, 1, 11, 4) == (sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH.write4ByteTxRx(port, 1, 116, 2 * 4096 + 10) == (sdk.COMM_SUCCESS, 0)
    port.now = 0.01
    assert PH.clearMultiTurn(port, 1) == (sdk.COMM_SUCCESS, 1)  # moving: Result Fail
    port.now = 30.0
    assert PH.read4ByteTxRx(port, 1, 132) == (2 * 4096 + 10, sdk.COMM_SUCCESS, 0)
    assert PH.clearMultiTurn(port, 1) == (sdk.COMM_SUCCESS, 0)
    assert port.sent[-1] == h("ff ff fd 00 01 08 00 10 01 44 58 4c 22 b1 dc")
    assert PH.read4ByteTxRx(port, 1, 132) == (10, sdk.COMM_SUCCESS, 0)


def test_bus_watchdog_on_a_fake_clock(bus: Bus) -> None:
    port = BusPort(bus)
    assert PH.write1ByteTxRx(port, 1, 11, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH.write4ByteTxRx(port, 1, 104, 50) == (sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxRx(port, 1, 98, 5) == (sdk.COMM_SUCCESS, 0)  # 100 ms
    for k in range(1, 10):  # traffic every 90 ms keeps it fed
        port.now = 0.09 * k
        assert PH.read1ByteTxRx(port, 1, 98) == (5, sdk.COMM_SUCCESS, 0)
    bus.advance(0.81 + 0.099)
    assert bus.servos[1].value("Bus Watchdog") == 5
    bus.advance(0.81 + 0.101)
    assert bus.servos[1].value("Bus Watchdog") == -1
    port.now = 1.0
    assert PH.read4ByteTxRx(port, 1, 128) == (0, sdk.COMM_SUCCESS, 0)  # stopped
    assert PH.read1ByteTxRx(port, 1, 98) == (0xFF, sdk.COMM_SUCCESS, 0)
    assert PH.write4ByteTxRx(port, 1, 104, 150) == (sdk.COMM_SUCCESS, 4)
    assert PH.write1ByteTxRx(port, 1, 98, 0) == (sdk.COMM_SUCCESS, 0)
    assert PH.write4ByteTxRx(port, 1, 104, 150) == (sdk.COMM_SUCCESS, 0)


def test_baud_mismatch_servo_neither_sees_nor_answers() -> None:
    bus = Bus.create([1, 2], "XL430-W250", baud=1_000_000)
    assert bus.feed(encode_instruction(1, 1), 0.0, host_baud=57600) == []
    assert bus.feed(encode_instruction(1, 3, h("41 00 01")), 0.0, host_baud=57600) == []
    assert bus.servos[1].value("LED") == 0
    assert len(bus.feed(encode_instruction(1, 1), 0.0, host_baud=1_000_000)) == 1
    port = BusPort(bus, baud=1_000_000)
    assert PH.write1ByteTxRx(port, 2, 8, 4) == (sdk.COMM_SUCCESS, 0)  # ID 2 -> 2 Mbps
    assert PH.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    port.baud = 2_000_000
    assert PH.ping(port, 2) == (1060, sdk.COMM_SUCCESS, 0)
    assert PH.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT


def test_secondary_id_executes_without_a_reply(bus: Bus) -> None:
    for s in bus.servos.values():
        assert s.write(12, b"\x10", 0.0) == 0
    assert bus.feed(encode_instruction(0x10, 3, h("41 00 01")), 0.0) == []
    assert [s.value("LED") for s in bus.servos.values()] == [1, 1]
    assert bus.feed(encode_instruction(0x10, 3, h("09 00 00")), 0.0) == []  # EEPROM: not via Secondary ID
    assert [s.value("Return Delay Time") for s in bus.servos.values()] == [250, 250]
    bus.servos[2].write(12, b"\x01", 0.0)  # Secondary ID = another servo's ID: ID 1 answers, both act
    replies = bus.feed(encode_instruction(1, 3, h("41 00 00")), 0.0)
    assert [r.servo_id for r in replies] == [1]
    assert [s.value("LED") for s in bus.servos.values()] == [0, 0]


def test_protocol_1_servo_ignores_protocol_2(bus: Bus) -> None:
    assert bus.servos[2].write(13, b"\x01", 0.0) == 0
    assert bus.feed(encode_instruction(2, 1), 0.0) == []


def test_create_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="servo ID 253 is not 0-252"):
        Bus.create([253], "XL430-W250")
    with pytest.raises(ValueError, match="servo ID 1 given twice"):
        Bus.create([1, 1], "XL430-W250")
    with pytest.raises(ValueError, match=r"baud 4500000 is not a XC330-M288 baud rate"):
        Bus.create([1], "XC330-M288", baud=4_500_000)
    with pytest.raises(ValueError, match="unknown Dynamixel model 'XL999'"):
        Bus.create([1, 2], "XL430-W250", models_of={2: "XL999"})
    with pytest.raises(ValueError, match="model given for ID 3, which is not on the bus"):
        Bus.create([1], "XL430-W250", models_of={3: "XM430-W350"})
    assert Bus.create([1], "XL430-W250", baud=4_500_000).servos[1].baud_index == 7


def test_bus_of_servo_objects_and_eeprom_state() -> None:
    s = Servo(XL430_W250, servo_id=4)
    s.write(9, b"\x00", 0.0)
    bus = Bus([Servo(XL430_W250, servo_id=4, eeprom=s.eeprom_bytes())])
    [r] = bus.feed(encode_instruction(4, 1), 0.0)
    assert r.return_delay_s == 0.0


# ------------------------------------------------------------------ robustness
_ADDRESSES = [7, 8, 9, 10, 11, 12, 13, 20, 63, 64, 65, 68, 98, 100, 104, 108, 116, 132, 168, 224, 660, 661]
_INSTRUCTIONS = [
    0x01,
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
    0x08,
    0x10,
    0x20,
    0x55,
    0x82,
    0x83,
    0x8A,
    0x92,
    0x93,
    0x9A,
    0x77,
]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from([0, 1, 2, 3, 0xFE]),
            st.sampled_from(_INSTRUCTIONS),
            st.one_of(
                st.binary(max_size=24),
                st.tuples(st.sampled_from(_ADDRESSES), st.binary(max_size=12)).map(
                    lambda t: t[0].to_bytes(2, "little") + t[1]
                ),
            ),
            st.booleans(),
        ),
        max_size=12,
    ),
    st.binary(max_size=16),
)
def test_any_packet_sequence_is_handled_without_raising(
    packets: list[tuple[int, int, bytes, bool]], garbage: bytes
) -> None:
    bus = Bus.create([1, 2], "XM430-W350")
    now = 0.0
    for sid, inst, params, corrupt in packets:
        data = bytearray(encode_instruction(sid, inst, params))
        if corrupt:
            data[-1] ^= 0x5A
        now += 0.003
        for r in bus.feed(garbage + bytes(data), now):
            if r.data[4] == 0xFE:
                continue  # a fast read reply: checked in its own tests
            status = decode_status(r.data)  # every reply is a well-formed status packet
            assert status.servo_id == r.servo_id
        bus.advance(now + 0.001)
    for s in bus.all_servos:
        assert len(s.mem) == s.spec.table_size
