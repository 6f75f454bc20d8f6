"""Protocol 1.0 codec (e-manual examples) and the simulated AX-12A through the bus and the real SDK."""

from __future__ import annotations

from typing import Any

import dynamixel_sdk as sdk
import pytest
from firmware_sim.dxl import protocol1 as p1
from firmware_sim.dxl.bus import Bus
from firmware_sim.dxl.protocol2 import InstructionPacket, PacketError, encode_instruction


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# docs/en/dxl/protocol1.md (ROBOTIS-GIT/emanual)
INSTRUCTIONS = [
    ("ping ID 1", 0x01, 0x01, "", "ff ff 01 02 01 fb"),
    ("read Present Temperature", 0x01, 0x02, "2b 01", "ff ff 01 04 02 2b 01 cc"),
    ("broadcast write ID 1", 0xFE, 0x03, "03 01", "ff ff fe 04 03 03 01 f6"),
    ("reg write Goal Position 500", 0x01, 0x04, "1e f4 01", "ff ff 01 05 04 1e f4 01 e2"),
    ("broadcast action", 0xFE, 0x05, "", "ff ff fe 02 05 fa"),
    ("factory reset ID 0", 0x00, 0x06, "", "ff ff 00 02 06 f7"),
    (
        "sync write",
        0xFE,
        0x83,
        "1e 04 00 10 00 50 01 01 20 02 60 03",
        "ff ff fe 0e 83 1e 04 00 10 00 50 01 01 20 02 60 03 67",
    ),
    ("bulk read", 0xFE, 0x92, "00 02 01 1e 02 02 24", "ff ff fe 09 92 00 02 01 1e 02 02 24 1d"),
]
STATUSES = [
    ("ping status", 0x01, 0, "", "ff ff 01 02 00 fc"),
    ("temperature 32", 0x01, 0, "20", "ff ff 01 03 00 20 db"),
    ("factory reset status", 0x00, 0, "", "ff ff 00 02 00 fd"),
    ("bulk read ID 1", 0x01, 0, "00 80", "ff ff 01 04 00 00 80 7a"),
    ("bulk read ID 2", 0x02, 0, "00 80", "ff ff 02 04 00 00 80 79"),
]


@pytest.mark.parametrize(("name", "sid", "inst", "params", "packet"), INSTRUCTIONS)
def test_instruction_examples(name: str, sid: int, inst: int, params: str, packet: str) -> None:
    assert p1.encode_instruction(sid, inst, h(params)) == h(packet)
    assert p1.decode_instruction(h(packet)) == InstructionPacket(sid, inst, h(params))
    assert p1.Protocol1Parser().feed(h("00 ff") + h(packet)) == [InstructionPacket(sid, inst, h(params))]


@pytest.mark.parametrize(("name", "sid", "err", "params", "packet"), STATUSES)
def test_status_examples(name: str, sid: int, err: int, params: str, packet: str) -> None:
    assert p1.encode_status(sid, err, h(params)) == h(packet)
    assert p1.decode_status(h(packet)) == p1.Status1(sid, err, h(params))


def test_decode_errors() -> None:
    with pytest.raises(PacketError, match="checksum is 0xfa, expected 0xfb"):
        p1.decode_instruction(h("ff ff 01 02 01 fa"))
    with pytest.raises(PacketError, match="LEN field says 3 but 2 bytes follow it"):
        p1.decode_instruction(h("ff ff 01 03 01 fb"))


def test_parser_resyncs_and_ignores_protocol_2() -> None:
    parser = p1.Protocol1Parser()
    stream = h("ff ff ff 01 02 01 fb")  # an extra FF before the header
    stream += encode_instruction(1, 1)  # a Protocol 2.0 packet: not Protocol 1.0
    stream += h("ff ff 01 02 01 00")  # bad checksum
    stream += h("ff ff 02 02 01 fa")
    got = parser.feed(stream[:5]) + parser.feed(stream[5:])
    assert got == [
        InstructionPacket(1, 1, b""),
        InstructionPacket(1, 1, b"", crc_ok=False),
        InstructionPacket(2, 1, b""),
    ]


class BusPort:
    """The SDK's PortHandler replaced by the bus at a fake clock (see test_bus.py)."""

    def __init__(self, bus: Bus, baud: int = 1_000_000) -> None:
        self.bus, self.baud, self.now = bus, baud, 0.0
        self.is_using = False
        self.rx = bytearray()

    def clearPort(self) -> None:
        self.rx.clear()

    def writePort(self, packet: Any) -> int:
        for reply in self.bus.feed(bytes(packet), self.now, self.baud):
            self.rx += reply.data
        return len(packet)

    def readPort(self, length: int) -> bytes:
        out = bytes(self.rx[:length])
        del self.rx[:length]
        return out

    def isPacketTimeout(self) -> bool:
        return not self.rx

    def setPacketTimeout(self, packet_length: int) -> None:
        """No timeout to arm: every reply is already in memory."""

    def setPacketTimeoutMillis(self, msec: float) -> None:
        """No timeout to arm: every reply is already in memory."""

    def getBaudRate(self) -> int:
        return self.baud


PH1 = sdk.PacketHandler(1.0)


def test_ax12a_with_the_sdk() -> None:
    bus = Bus.create([1, 2], "AX-12A", baud=1_000_000)
    port = BusPort(bus)
    assert PH1.ping(port, 1) == (12, sdk.COMM_SUCCESS, 0)
    assert PH1.read2ByteTxRx(port, 2, 36) == (512, sdk.COMM_SUCCESS, 0)
    assert PH1.read1ByteTxRx(port, 1, 5) == (250, sdk.COMM_SUCCESS, 0)
    assert PH1.write1ByteTxRx(port, 1, 25, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH1.write1ByteTxRx(port, 1, 3, 254) == (sdk.COMM_SUCCESS, p1.ErrorBit.RANGE)
    assert PH1.write2ByteTxRx(port, 1, 36, 0) == (sdk.COMM_SUCCESS, p1.ErrorBit.RANGE)  # read-only
    assert PH1.write2ByteTxRx(port, 1, 8, 800) == (sdk.COMM_SUCCESS, 0)  # CCW Angle Limit
    assert PH1.write2ByteTxRx(port, 1, 30, 900) == (sdk.COMM_SUCCESS, p1.ErrorBit.ANGLE_LIMIT)
    assert PH1.ping(port, 3)[1] == sdk.COMM_RX_TIMEOUT
    sw = sdk.GroupSyncWrite(port, PH1, 30, 4)  # Goal Position + Moving Speed
    assert sw.addParam(1, [0x20, 0x03, 0x00, 0x01]) and sw.addParam(2, [0x00, 0x01, 0x00, 0x00])
    assert sw.txPacket() == sdk.COMM_SUCCESS
    port.now = 0.05
    assert PH1.read1ByteTxRx(port, 1, 46) == (1, sdk.COMM_SUCCESS, 0)  # moving
    assert PH1.read1ByteTxRx(port, 1, 24) == (1, sdk.COMM_SUCCESS, 0)  # a goal turned torque on
    port.now = 10.0
    assert PH1.read2ByteTxRx(port, 1, 36) == (800, sdk.COMM_SUCCESS, 0)
    assert PH1.read2ByteTxRx(port, 2, 36) == (256, sdk.COMM_SUCCESS, 0)
    assert PH1.read1ByteTxRx(port, 1, 46) == (0, sdk.COMM_SUCCESS, 0)


def test_ax12a_moving_speed_sets_the_travel_time() -> None:
    bus = Bus.create([1], "AX-12A", baud=1_000_000)
    ax = bus.servos[1]
    assert isinstance(ax, p1.AxServo)
    # 300 positions at Moving Speed 300 (33.3 rpm = 0.555 rev/s = 682 positions/s): about 0.44 s
    bus.feed(p1.encode_instruction(1, 3, h("1e 20 03 2c 01")), 0.0)  # goal 800, speed 300
    bus.advance(0.2)
    mid = ax.value("Present Position")
    assert 512 + 0.2 * 600 < mid < 512 + 0.2 * 760
    assert ax.value("Present Speed") == pytest.approx(300, abs=3)
    bus.advance(0.5)
    assert ax.value("Present Position") == 800


def test_ax12a_wheel_mode_and_status_rules() -> None:
    bus = Bus.create([1], "AX-12A", baud=1_000_000)
    ax = bus.servos[1]
    assert isinstance(ax, p1.AxServo)
    bus.feed(p1.encode_instruction(1, 3, h("08 00 00")), 0.0)  # CCW limit 0 too: wheel mode
    bus.feed(p1.encode_instruction(1, 3, h("20 c8 04")), 0.0)  # CW at 200
    bus.advance(1.0)
    assert ax.value("Present Speed") == pytest.approx(0x400 | 200, abs=2)
    # a bad checksum addressed to the servo: Checksum error bit
    [r] = bus.feed(h("ff ff 01 02 01 00"), 1.0)
    assert r.data == p1.encode_status(1, 0x10)
    [r] = bus.feed(p1.encode_instruction(1, 0x08), 1.0)  # no Reboot in Protocol 1.0
    assert r.data == p1.encode_status(1, 0x40)
    bus.feed(p1.encode_instruction(1, 3, h("10 01")), 1.0)  # Status Return Level 1
    assert bus.feed(p1.encode_instruction(1, 3, h("19 01")), 1.0) == []
    assert len(bus.feed(p1.encode_instruction(1, 2, h("19 01")), 1.0)) == 1
    assert bus.feed(p1.encode_instruction(0xFE, 1), 1.0) == []  # broadcast: no status


def test_ax12a_overload_shutdown_and_torque_limit_recovery() -> None:
    bus = Bus.create([1], "AX-12A", baud=1_000_000)
    ax = bus.servos[1]
    port = BusPort(bus)
    assert PH1.write1ByteTxRx(port, 1, 24, 1) == (sdk.COMM_SUCCESS, 0)
    ax.inject_hardware_error(5)
    assert PH1.read2ByteTxRx(port, 1, 34) == (0, sdk.COMM_SUCCESS, 0x20)  # Torque Limit 0
    assert PH1.read1ByteTxRx(port, 1, 24) == (0, sdk.COMM_SUCCESS, 0x20)
    assert PH1.write2ByteTxRx(port, 1, 34, 1023) == (sdk.COMM_SUCCESS, 0)
    assert PH1.write1ByteTxRx(port, 1, 24, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH1.read1ByteTxRx(port, 1, 24) == (1, sdk.COMM_SUCCESS, 0)
    ax.set_input_voltage(170)  # above Max Voltage 14.0 V: bit 0, not in the default Shutdown 0x24
    assert PH1.read1ByteTxRx(port, 1, 24) == (1, sdk.COMM_SUCCESS, 0x01)


def test_mixed_bus_and_baud_matching() -> None:
    bus = Bus.create([1, 2], "XL430-W250", models_of={2: "AX-12A"}, baud=57600)
    ax = bus.servos[2]
    assert isinstance(ax, p1.AxServo) and ax.baud == 57143  # 2 Mbps / 35, within the UART tolerance
    assert len(bus.feed(encode_instruction(1, 1), 0.0, host_baud=57600)) == 1
    assert bus.feed(encode_instruction(2, 1), 0.0, host_baud=57600) == []  # the AX does not speak 2.0
    [r] = bus.feed(p1.encode_instruction(2, 1), 0.0, host_baud=57600)
    assert r.data == h("ff ff 02 02 00 fb")
    assert bus.feed(p1.encode_instruction(2, 1), 0.0, host_baud=115200) == []
    with pytest.raises(ValueError, match="baud 4500000 is not an AX-12A baud rate"):
        Bus.create([1], "AX-12A", baud=4_500_000)


def test_ax12a_eeprom_round_trip() -> None:
    a = p1.AxServo(servo_id=7)
    assert a.write(5, b"\x00", 0.0) == 0
    b = p1.AxServo()
    b.load_eeprom(a.eeprom_bytes())
    assert (b.id, b.return_delay_s) == (7, 0.0)
    with pytest.raises(ValueError, match="EEPROM image is 64 bytes, expected 24"):
        b.load_eeprom(bytes(64))
    image = bytearray(a.eeprom_bytes())
    image[16] = 3
    with pytest.raises(
        ValueError, match=r"Status Return Level \(address 16\) = 3 is not valid for an AX-12A"
    ):
        b.load_eeprom(bytes(image))
