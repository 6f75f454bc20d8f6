"""An independent Protocol 2.0 client, written here from the e-manual, against the simulator on its pty.

Nothing of ``firmware_sim.dxl.protocol2`` nor of dynamixel-sdk's packet handler is used: the CRC table,
the byte stuffing, the framing and the Fast Sync/Bulk Read layout below are re-derived from
ROBOTIS-GIT/emanual ``docs/en/dxl/protocol2.md`` and ``docs/en/dxl/crc.md``, and checked first against the
e-manual's own example packets. The client talks through pyserial on the real PATH, so the simulator's
pty, parser, bus and servos are all exercised as a host would see them. Every expected reply is built
from the e-manual rules, byte for byte.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import pytest
import serial
from firmware_sim.dxl.bus import Bus
from firmware_sim.dxl.server import clock_from_zero

from .conftest import RunningSim, SimFactory

# ---------------------------------------------------------------------------------------------------
# The client (e-manual Protocol 2.0)

HEADER = bytes((0xFF, 0xFF, 0xFD, 0x00))
BROADCAST = 0xFE
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR = 1, 2, 3, 4, 5, 6, 8, 0x10
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = 0x82, 0x83, 0x8A
BULK_READ, BULK_WRITE, FAST_BULK_READ = 0x92, 0x93, 0x9A
RESULT_FAIL, INSTRUCTION_ERROR, CRC_ERROR, DATA_RANGE, DATA_LENGTH, DATA_LIMIT, ACCESS = 1, 2, 3, 4, 5, 6, 7
ALERT = 0x80


def _table() -> list[int]:
    # e-manual crc.md: CRC-16 with polynomial x^16 + x^15 + x^2 + 1 (0x8005), MSB first, initial 0
    out = []
    for i in range(256):
        acc = 0
        c = i << 8
        for _ in range(8):
            if (acc ^ c) & 0x8000:
                acc = (acc << 1) ^ 0x8005
            else:
                acc <<= 1
            c <<= 1
        out.append(acc & 0xFFFF)
    return out


CRC_TABLE = _table()


def crc(data: bytes, acc: int = 0) -> int:
    for b in data:
        i = ((acc >> 8) ^ b) & 0xFF
        acc = ((acc << 8) ^ CRC_TABLE[i]) & 0xFFFF
    return acc


def le16(v: int) -> bytes:
    return bytes((v & 0xFF, (v >> 8) & 0xFF))


def stuffing(body: bytes) -> bytes:
    """e-manual: from the instruction to the last parameter, FF FF FD becomes FF FF FD FD."""
    out = bytearray()
    for b in body:
        out.append(b)
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def unstuffing(body: bytes) -> bytes:
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if body[i : i + 4] == b"\xff\xff\xfd\xfd":
            out += b"\xff\xfd"
            i += 4
            continue
        i += 1
    return bytes(out)


def frame(packet_id: int, body: bytes) -> bytes:
    """Header, ID, LEN (after stuffing), stuffed body, CRC over everything before it."""
    stuffed = stuffing(body)
    head = HEADER + bytes((packet_id,)) + le16(len(stuffed) + 2)
    c = crc(head + stuffed)
    return head + stuffed + le16(c)


def instruction(packet_id: int, inst: int, params: bytes = b"") -> bytes:
    return frame(packet_id, bytes((inst,)) + params)


def status(packet_id: int, error: int, params: bytes = b"") -> bytes:
    return frame(packet_id, bytes((0x55, error)) + params)


def fast_status(blocks: Sequence[tuple[int, int, bytes]]) -> bytes:
    """e-manual Fast Sync/Bulk Read reply: one packet, ID 0xFE, no stuffing; the first servo's error
    in the ERR slot, then per servo ``[ERR] ID DATA CRC`` where each CRC covers every byte before it."""
    length = 1 + sum(4 + len(d) for _, _, d in blocks)
    out = bytearray(HEADER + bytes((BROADCAST,)) + le16(length) + b"\x55")
    for servo_id, error, data in blocks:
        out += bytes((error, servo_id)) + data
        out += le16(crc(bytes(out)))
    return bytes(out)


@dataclass(frozen=True)
class Status:
    packet_id: int
    error: int
    params: bytes
    raw: bytes


class Client:
    def __init__(self, path: str, baud: int = 57600) -> None:
        self.port = serial.Serial(path, baudrate=baud, timeout=0)
        self._held = b""  # bytes already read by silent(), handed out first

    def close(self) -> None:
        self.port.close()

    def send(self, data: bytes) -> None:
        self._held = b""
        self.port.reset_input_buffer()
        self.port.write(data)

    def read_exact(self, n: int, timeout: float = 2.0) -> bytes:
        deadline = time.monotonic() + timeout
        buf = bytearray(self._held[:n])
        self._held = self._held[n:]
        while len(buf) < n and time.monotonic() < deadline:
            self.port.timeout = max(0.0, deadline - time.monotonic())
            buf += self.port.read(n - len(buf))
        self.port.timeout = 0
        return bytes(buf)

    def receive(self, timeout: float = 2.0) -> Status:
        """Search the header (skipping anything before it), read LEN bytes, check the CRC, unstuff."""
        buf = bytearray()
        while True:
            b = self.read_exact(1, timeout)
            assert b, f"no status packet (got {bytes(buf).hex(' ')})"
            buf += b
            if buf.endswith(HEADER):
                break
        rest = self.read_exact(3, timeout)
        length = rest[1] | rest[2] << 8
        body = self.read_exact(length, timeout)
        assert len(body) == length, "short status packet"
        raw = HEADER + rest + body
        assert crc(raw[:-2]) == (raw[-2] | raw[-1] << 8), f"bad CRC in {raw.hex(' ')}"
        assert raw[7] == 0x55
        plain = unstuffing(raw[9:-2])
        return Status(raw[4], raw[8], plain, raw)

    def silent(self, window: float = 0.05) -> bool:
        """True when nothing at all arrives within ``window`` seconds."""
        got = self.read_exact(1, window)
        self._held = got + self._held
        return got == b""

    def txrx(self, packet_id: int, inst: int, params: bytes = b"") -> Status:
        self.send(instruction(packet_id, inst, params))
        return self.receive()

    def read(self, servo_id: int, address: int, length: int) -> Status:
        return self.txrx(servo_id, READ, le16(address) + le16(length))

    def write(self, servo_id: int, address: int, data: bytes) -> Status:
        return self.txrx(servo_id, WRITE, le16(address) + data)

    def value(self, servo_id: int, address: int, length: int) -> int:
        st = self.read(servo_id, address, length)
        assert st.error & 0x7F == 0, st
        return int.from_bytes(st.params, "little")

    def ping_until_answered(self, servo_id: int, timeout: float = 3.0) -> Status:
        """After a reboot the servo is silent a while; ping until it answers."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.send(instruction(servo_id, PING))
            if not self.silent(0.03):
                return self.receive()
        raise AssertionError(f"ID {servo_id} did not come back")


# ---------------------------------------------------------------------------------------------------
# The client checked against the e-manual's own example packets first


def test_the_client_reproduces_the_e_manual_examples() -> None:
    assert instruction(1, PING).hex(" ") == "ff ff fd 00 01 03 00 01 19 4e"
    assert instruction(BROADCAST, PING)[-2:] == bytes((0x31, 0x42))
    assert status(1, 0, bytes((0x06, 0x04, 0x26))).hex(" ") == "ff ff fd 00 01 07 00 55 00 06 04 26 65 5d"
    assert status(2, 0, bytes((0x06, 0x04, 0x26)))[-2:] == bytes((0x6F, 0x6D))
    assert instruction(1, READ, le16(132) + le16(4)).hex(" ") == "ff ff fd 00 01 07 00 02 84 00 04 00 1d 15"
    assert status(1, 0, bytes((0xA6, 0, 0, 0)))[-2:] == bytes((0x8C, 0xC0))
    assert instruction(1, WRITE, le16(116) + (512).to_bytes(4, "little"))[-2:] == bytes((0xCA, 0x89))
    assert status(1, 0).hex(" ") == "ff ff fd 00 01 04 00 55 00 a1 0c"
    assert instruction(1, REG_WRITE, le16(104) + (200).to_bytes(4, "little"))[-2:] == bytes((0xAE, 0x8E))
    assert instruction(1, ACTION)[-2:] == bytes((0x02, 0xCE))
    assert instruction(1, FACTORY_RESET, b"\x01")[-2:] == bytes((0xA1, 0xE6))
    assert instruction(1, REBOOT)[-2:] == bytes((0x2F, 0x4E))
    assert instruction(1, CLEAR, bytes((0x01, 0x44, 0x58, 0x4C, 0x22)))[-2:] == bytes((0xB1, 0xDC))
    assert instruction(BROADCAST, SYNC_READ, le16(132) + le16(4) + b"\x01\x02")[-2:] == bytes((0xCE, 0xFA))
    sync_write = le16(116) + le16(4) + b"\x01\x96\x00\x00\x00\x02\xaa\x00\x00\x00"
    assert instruction(BROADCAST, SYNC_WRITE, sync_write)[-2:] == bytes((0x82, 0x87))
    bulk_read = b"\x01" + le16(144) + le16(2) + b"\x02" + le16(146) + le16(1)
    assert instruction(BROADCAST, BULK_READ, bulk_read)[-2:] == bytes((0x1A, 0x05))
    assert status(1, 0, b"\x77\x00")[-2:] == bytes((0xC3, 0x69))
    assert status(2, 0, b"\x24")[-2:] == bytes((0x8B, 0xA9))
    bulk_write = b"\x01" + le16(32) + le16(2) + b"\xa0\x00" + b"\x02" + le16(31) + le16(1) + b"\x50"
    assert instruction(BROADCAST, BULK_WRITE, bulk_write)[-2:] == bytes((0xB7, 0x68))
    # Fast Sync Read, IDs 3, 7, 4 (XC330), Present Position 166 / 2079 / 1023
    fsr = instruction(BROADCAST, FAST_SYNC_READ, le16(132) + le16(4) + b"\x03\x07\x04")
    assert fsr.hex(" ") == "ff ff fd 00 fe 0a 00 8a 84 00 04 00 03 07 04 20 f2"
    reply = fast_status(
        [(3, 0, b"\xa6\x00\x00\x00"), (7, 0, b"\x1f\x08\x00\x00"), (4, 0, b"\xff\x03\x00\x00")]
    )
    assert reply.hex(" ") == (
        "ff ff fd 00 fe 19 00 55 00 03 a6 00 00 00 84 08 00 07 1f 08 00 00 16 ca 00 04 ff 03 00 00 d1 9e"
    )
    # Fast Bulk Read: Present Position 166 (ID 3), Present PWM 421 (ID 7), Present Temperature 31 (ID 4)
    reply = fast_status([(3, 0, b"\xa6\x00\x00\x00"), (7, 0, b"\xa5\x01"), (4, 0, b"\x1f")])
    assert (
        reply.hex(" ") == "ff ff fd 00 fe 14 00 55 00 03 a6 00 00 00 67 a4 00 07 a5 01 24 74 00 04 1f d9 c1"
    )
    # stuffing: FF FF FD in the body gains an FD, LEN counts it
    assert stuffing(b"\x03\x74\x00\xff\xff\xfd\xff") == b"\x03\x74\x00\xff\xff\xfd\xfd\xff"
    assert unstuffing(b"\x03\x74\x00\xff\xff\xfd\xfd\xff") == b"\x03\x74\x00\xff\xff\xfd\xff"


# ---------------------------------------------------------------------------------------------------
# The simulator under the client

XL430, XM430, XC330 = 1060, 1020, 1240
A_MODEL, A_FIRMWARE, A_ID, A_BAUD, A_RDT, A_OPERATING_MODE = 0, 6, 7, 8, 9, 11
A_MIN_VOLTAGE, A_MAX_POSITION = 34, 48
A_TORQUE, A_LED, A_SRL, A_REGISTERED, A_HW_ERROR = 64, 65, 68, 69, 70
A_GOAL_VELOCITY, A_GOAL_POSITION, A_MOVING, A_PRESENT_PWM = 104, 116, 122, 124
A_PRESENT_POSITION, A_PRESENT_TEMPERATURE = 132, 146


@dataclass
class Rig:
    sim: RunningSim
    bus: Bus
    host: Client

    def firmware(self, servo_id: int) -> int:
        return self.bus.servos[servo_id].mem[A_FIRMWARE]


@pytest.fixture
def rig(start_sim: SimFactory) -> Iterator[Rig]:
    """IDs 1 (XL430-W250), 2 (XM430-W350), 3 (XC330-M288) at 57600, wire timing off."""
    bus = Bus.create([1, 2, 3], "XL430-W250", models_of={2: "XM430-W350", 3: "XC330-M288"})
    sim = start_sim(bus, clock=clock_from_zero())
    host = Client(str(sim.path))
    yield Rig(sim, bus, host)
    host.close()


def ping_params(model: int, firmware: int) -> bytes:
    return le16(model) + bytes((firmware,))


def test_ping_unicast_and_broadcast_byte_for_byte(rig: Rig) -> None:
    h = rig.host
    fw = {i: rig.firmware(i) for i in (1, 2, 3)}
    h.send(instruction(1, PING))
    assert h.receive().raw == status(1, 0, ping_params(XL430, fw[1]))
    assert h.silent()
    h.send(instruction(4, PING))  # nobody has ID 4
    assert h.silent()
    # broadcast ping: every servo answers, in ID order, back to back
    h.send(instruction(BROADCAST, PING))
    expected = b"".join(status(i, 0, ping_params(m, fw[i])) for i, m in ((1, XL430), (2, XM430), (3, XC330)))
    assert h.read_exact(len(expected)) == expected
    assert h.silent()


def test_read_write_and_the_empty_status(rig: Rig) -> None:
    h = rig.host
    assert h.read(1, A_PRESENT_POSITION, 4).raw == status(1, 0, (2048).to_bytes(4, "little"))
    assert h.read(2, A_MODEL, 2).raw == status(2, 0, le16(XM430))
    assert h.read(3, A_MODEL, 2).raw == status(3, 0, le16(XC330))
    assert h.write(1, A_LED, b"\x01").raw == bytes.fromhex("ff ff fd 00 01 04 00 55 00 a1 0c")
    assert h.read(1, A_LED, 1).raw == status(1, 0, b"\x01")
    assert h.write(2, A_GOAL_POSITION, (512).to_bytes(4, "little")).raw == status(2, 0)
    assert h.read(2, A_GOAL_POSITION, 4).params == (512).to_bytes(4, "little")


def test_reg_write_waits_for_action(rig: Rig) -> None:
    h = rig.host
    assert h.txrx(1, REG_WRITE, le16(A_LED) + b"\x01").raw == status(1, 0)
    assert h.read(1, A_REGISTERED, 1).params == b"\x01"
    assert h.read(1, A_LED, 1).params == b"\x00"
    assert h.txrx(1, ACTION).raw == status(1, 0)
    assert h.read(1, A_LED, 1).params == b"\x01"
    assert h.read(1, A_REGISTERED, 1).params == b"\x00"
    # Action with nothing registered: Instruction Error
    assert h.txrx(1, ACTION).raw == status(1, INSTRUCTION_ERROR)
    # broadcast Reg Write + Action: every servo acts, nobody answers
    h.send(instruction(BROADCAST, REG_WRITE, le16(A_LED) + b"\x01"))
    assert h.silent()
    assert [h.read(i, A_LED, 1).params for i in (2, 3)] == [b"\x00", b"\x00"]
    h.send(instruction(BROADCAST, ACTION))
    assert h.silent()
    assert [h.read(i, A_LED, 1).params for i in (2, 3)] == [b"\x01", b"\x01"]


def test_reboot_answers_then_restarts_with_ram_defaults(rig: Rig) -> None:
    h = rig.host
    assert h.write(1, A_LED, b"\x01").error == 0
    assert h.write(1, A_RDT, b"\x05").error == 0  # EEPROM: kept over the reboot
    assert h.txrx(1, REBOOT).raw == status(1, 0)
    h.ping_until_answered(1)
    assert h.read(1, A_LED, 1).params == b"\x00"
    assert h.read(1, A_RDT, 1).params == b"\x05"


def test_clear_resets_the_turn_count_and_fails_while_moving(rig: Rig) -> None:
    h = rig.host
    clear = bytes((0x01, 0x44, 0x58, 0x4C, 0x22))
    assert h.txrx(1, CLEAR, clear).raw == status(1, 0)
    assert h.write(1, A_OPERATING_MODE, b"\x01").error == 0  # velocity mode
    assert h.write(1, A_TORQUE, b"\x01").error == 0
    assert h.write(1, A_GOAL_VELOCITY, (200).to_bytes(4, "little")).error == 0
    deadline = time.monotonic() + 2.0
    while h.read(1, A_MOVING, 1).params != b"\x01":
        assert time.monotonic() < deadline, "never started moving"
    assert h.txrx(1, CLEAR, clear).raw == status(1, RESULT_FAIL)  # e-manual: only when stopped


def test_factory_reset_options(start_sim: SimFactory) -> None:
    bus = Bus.create([5], "XM430-W350")
    sim = start_sim(bus, clock=clock_from_zero())
    h = Client(str(sim.path))
    try:
        # broadcast with 0xFF is ignored (firmware >= 42); nothing answers
        assert h.write(5, A_RDT, b"\x07").error == 0
        h.send(instruction(BROADCAST, FACTORY_RESET, b"\xff"))
        assert h.silent()
        assert h.read(5, A_RDT, 1).params == b"\x07"
        # 0x02: everything but ID and baud rate
        assert h.write(5, A_BAUD, b"\x03").raw == status(5, 0)  # answered at the old rate
        h.port.baudrate = 1_000_000
        assert h.txrx(5, FACTORY_RESET, b"\x02").raw == status(5, 0)
        h.ping_until_answered(5)
        assert (h.value(5, A_BAUD, 1), h.value(5, A_RDT, 1)) == (3, 250)
        # 0x01: everything but ID (the baud rate goes back to 57600)
        assert h.txrx(5, FACTORY_RESET, b"\x01").raw == status(5, 0)
        h.port.baudrate = 57600
        assert h.ping_until_answered(5).raw == status(5, 0, ping_params(XM430, bus.servos[5].mem[A_FIRMWARE]))
        # 0xFF: everything, the ID too
        assert h.txrx(5, FACTORY_RESET, b"\xff").raw == status(5, 0)
        h.ping_until_answered(1)
        assert h.value(1, A_ID, 1) == 1
        # an option the e-manual does not list
        assert h.txrx(1, FACTORY_RESET, b"\x03").error == DATA_RANGE
    finally:
        h.close()


def test_sync_read_and_bulk_read_answer_in_list_order(rig: Rig) -> None:
    h = rig.host
    h.send(instruction(BROADCAST, SYNC_READ, le16(A_MODEL) + le16(2) + b"\x03\x01\x02"))
    expected = status(3, 0, le16(XC330)) + status(1, 0, le16(XL430)) + status(2, 0, le16(XM430))
    assert h.read_exact(len(expected)) == expected
    assert h.silent()
    temp = bytes((rig.bus.servos[1].mem[A_PRESENT_TEMPERATURE],))
    bulk = b"\x02" + le16(A_MODEL) + le16(2) + b"\x01" + le16(A_PRESENT_TEMPERATURE) + le16(1)
    h.send(instruction(BROADCAST, BULK_READ, bulk))
    expected = status(2, 0, le16(XM430)) + status(1, 0, temp)
    assert h.read_exact(len(expected)) == expected
    assert h.silent()


def test_sync_write_and_bulk_write_get_no_reply(rig: Rig) -> None:
    h = rig.host
    h.send(instruction(BROADCAST, SYNC_WRITE, le16(A_LED) + le16(1) + b"\x01\x01\x03\x01"))
    assert h.silent()
    assert [h.read(i, A_LED, 1).params for i in (1, 2, 3)] == [b"\x01", b"\x00", b"\x01"]
    bulk = (
        b"\x02"
        + le16(A_LED)
        + le16(1)
        + b"\x01"
        + b"\x03"
        + le16(A_GOAL_POSITION)
        + le16(4)
        + le16(100)
        + b"\0\0"
    )
    h.send(instruction(BROADCAST, BULK_WRITE, bulk))
    assert h.silent()
    assert h.read(2, A_LED, 1).params == b"\x01"
    assert h.value(3, A_GOAL_POSITION, 4) == 100


def test_fast_sync_read_is_one_packet_with_running_crcs(rig: Rig) -> None:
    h = rig.host
    h.send(instruction(BROADCAST, FAST_SYNC_READ, le16(A_PRESENT_POSITION) + le16(4) + b"\x03\x01\x02"))
    pos = (2048).to_bytes(4, "little")
    expected = fast_status([(3, 0, pos), (1, 0, pos), (2, 0, pos)])
    assert h.read_exact(len(expected)) == expected
    assert h.silent()


def test_fast_bulk_read_is_one_packet_with_per_servo_lengths(rig: Rig) -> None:
    h = rig.host
    temp = bytes((rig.bus.servos[2].mem[A_PRESENT_TEMPERATURE],))
    params = b"\x01" + le16(A_MODEL) + le16(2) + b"\x02" + le16(A_PRESENT_TEMPERATURE) + le16(1)
    params += b"\x03" + le16(A_PRESENT_POSITION) + le16(4)
    h.send(instruction(BROADCAST, FAST_BULK_READ, params))
    expected = fast_status([(1, 0, le16(XL430)), (2, 0, temp), (3, 0, (2048).to_bytes(4, "little"))])
    assert h.read_exact(len(expected)) == expected
    assert h.silent()


def test_fast_reply_is_not_stuffed_while_a_normal_reply_is(rig: Rig) -> None:
    h = rig.host
    goal = (-131073).to_bytes(4, "little", signed=True)  # FF FF FD FF
    assert goal == b"\xff\xff\xfd\xff"
    for i in (1, 2):
        assert h.write(i, A_OPERATING_MODE, b"\x04").error == 0  # extended position: +-1,048,575
    # the write's data contains FF FF FD: the client stuffs it on the way out
    packet = instruction(1, WRITE, le16(A_GOAL_POSITION) + goal)
    assert b"\xff\xff\xfd\xfd\xff" in packet and packet[5] == 10  # LEN counts the stuffed byte
    h.send(packet)
    assert h.receive().raw == status(1, 0)
    assert h.write(2, A_GOAL_POSITION, goal).error == 0
    # a read reply that needs stuffing: the simulator stuffs it, LEN and CRC over the stuffed bytes
    st = h.read(1, A_GOAL_POSITION, 4)
    assert st.raw == status(1, 0, goal)
    assert b"\xff\xff\xfd\xfd\xff" in st.raw and st.raw[5] == 9
    assert st.params == goal
    # Fast Sync Read: no stuffing (e-manual note), the bytes go raw
    h.send(instruction(BROADCAST, FAST_SYNC_READ, le16(A_GOAL_POSITION) + le16(4) + b"\x01\x02"))
    expected = fast_status([(1, 0, goal), (2, 0, goal)])
    assert b"\xfd\xfd" not in expected
    assert h.read_exact(len(expected)) == expected


def test_broadcast_rules(rig: Rig) -> None:
    h = rig.host
    for inst, params in (
        (WRITE, le16(A_LED) + b"\x01"),
        (READ, le16(A_MODEL) + le16(2)),
        (REG_WRITE, le16(A_LED) + b"\x00"),
        (ACTION, b""),
        (CLEAR, bytes((0x01, 0x44, 0x58, 0x4C, 0x22))),
    ):
        h.send(instruction(BROADCAST, inst, params))
        assert h.silent(), f"instruction 0x{inst:02x} to the broadcast ID was answered"
    assert [h.read(i, A_LED, 1).params for i in (1, 2, 3)] == [b"\x00"] * 3
    h.send(instruction(BROADCAST, REBOOT))
    assert h.silent()
    for i in (1, 2, 3):
        h.ping_until_answered(i)


def test_status_return_level(rig: Rig) -> None:
    h = rig.host
    fw = rig.firmware(1)
    # the e-manual is silent on the Write that changes the level itself; the simulator applies the new
    # level to that write's own status (so lowering it is not answered, raising it is)
    h.send(instruction(1, WRITE, le16(A_SRL) + b"\x01"))
    assert h.silent()
    h.send(instruction(1, WRITE, le16(A_LED) + b"\x01"))
    assert h.silent()
    assert h.read(1, A_LED, 1).raw == status(1, 0, b"\x01")  # Read still answered at level 1
    h.send(instruction(1, WRITE, le16(A_SRL) + b"\x00"))
    assert h.silent()
    h.send(instruction(1, READ, le16(A_LED) + le16(1)))
    assert h.silent()
    h.send(instruction(BROADCAST, SYNC_READ, le16(A_MODEL) + le16(2) + b"\x01"))
    assert h.silent()
    assert h.txrx(1, PING).raw == status(1, 0, ping_params(XL430, fw))  # Ping always
    assert h.write(1, A_SRL, b"\x02").raw == status(1, 0)
    assert h.write(1, A_LED, b"\x00").raw == status(1, 0)


def test_status_error_numbers(rig: Rig) -> None:
    h = rig.host
    # 2: undefined instruction
    assert h.txrx(1, 0x07).raw == status(1, INSTRUCTION_ERROR)
    # 3: CRC does not match
    bad = bytearray(instruction(1, READ, le16(A_MODEL) + le16(2)))
    bad[-1] ^= 0x01
    h.send(bytes(bad))
    assert h.receive().raw == status(1, CRC_ERROR)
    assert h.read(1, A_MODEL, 2).raw == status(1, 0, le16(XL430))  # the next good packet is served
    # 4: outside the item's range (Return Delay Time 0-254, Operating Mode 2 undefined)
    assert h.write(1, A_RDT, b"\xff").raw == status(1, DATA_RANGE)
    assert h.write(2, A_OPERATING_MODE, b"\x02").raw == status(2, DATA_RANGE)
    # 5: two bytes into a four-byte item
    assert h.write(1, A_GOAL_POSITION, b"\x00\x02").raw == status(1, DATA_LENGTH)
    # 6: Goal Position beyond Max Position Limit in position mode
    assert h.write(1, A_GOAL_POSITION, (4096).to_bytes(4, "little")).raw == status(1, DATA_LIMIT)
    # 7: read-only item, EEPROM with torque on, undefined address
    assert h.write(1, A_MODEL, le16(1)).raw == status(1, ACCESS)
    assert h.write(1, A_TORQUE, b"\x01").raw == status(1, 0)
    assert h.write(1, A_RDT, b"\x00").raw == status(1, ACCESS)
    assert h.write(1, A_MAX_POSITION, (4000).to_bytes(4, "little")).raw == status(1, ACCESS)
    assert h.write(1, 14, b"\x00").raw == status(1, ACCESS)
    # a refused Read's status still carries the data asked for (zeros): the Read status's layout
    assert h.read(1, 14, 1).raw == status(1, ACCESS, b"\x00")
    assert h.read(1, 661, 8).raw == status(1, ACCESS, bytes(8))  # past the end of the table
    # nothing was changed by any refused write
    assert h.value(1, A_RDT, 1) == 250
    assert h.value(1, A_MODEL, 2) == XL430


def test_alert_bit_in_every_status_while_a_hardware_error_is_present(rig: Rig) -> None:
    h = rig.host
    fw = rig.firmware(2)
    voltage = h.value(2, 144, 2)
    # Min Voltage Limit above the supply: Input Voltage error (bit 0; not in the default Shutdown mask)
    assert h.write(2, A_MIN_VOLTAGE, le16(voltage + 1)).raw == status(2, ALERT)  # at once
    assert h.read(2, A_HW_ERROR, 1).raw == status(2, ALERT, b"\x01")
    assert h.txrx(2, PING).raw == status(2, ALERT, ping_params(XM430, fw))
    assert h.write(2, A_LED, b"\x01").raw == status(2, ALERT)
    assert h.write(2, A_RDT, b"\xff").raw == status(2, ALERT | DATA_RANGE)
    h.send(instruction(BROADCAST, FAST_SYNC_READ, le16(A_HW_ERROR) + le16(1) + b"\x01\x02"))
    expected = fast_status([(1, 0, b"\x00"), (2, ALERT, b"\x01")])
    assert h.read_exact(len(expected)) == expected
    # the condition goes away: so do the bit and the Alert (not latched, not in the Shutdown mask)
    assert h.write(2, A_MIN_VOLTAGE, le16(95)).raw == status(2, 0)
    assert h.read(2, A_HW_ERROR, 1).raw == status(2, 0, b"\x00")


def test_overload_shuts_down_until_reboot(rig: Rig) -> None:
    h = rig.host
    assert h.write(1, A_TORQUE, b"\x01").raw == status(1, 0)
    with rig.sim.control() as ctl:
        assert ctl.send({"cmd": "hardware_error", "id": 1, "kind": "overload"})["ok"]
    assert h.read(1, A_HW_ERROR, 1).raw == status(1, ALERT, b"\x20")
    assert h.read(1, A_TORQUE, 1).raw == status(1, ALERT, b"\x00")
    assert h.write(1, A_TORQUE, b"\x01").error & ALERT
    assert h.read(1, A_TORQUE, 1).params == b"\x00"  # torque stays off
    assert h.txrx(1, REBOOT).raw == status(1, ALERT)
    h.ping_until_answered(1)
    assert h.read(1, A_HW_ERROR, 1).raw == status(1, 0, b"\x00")
    assert h.write(1, A_TORQUE, b"\x01").raw == status(1, 0)


def test_secondary_id_as_in_the_e_manual_example(rig: Rig) -> None:
    h = rig.host
    for i in (1, 2, 3):
        assert h.write(i, 12, b"\x03").raw == status(i, 0)  # Secondary ID 3 on all three
    # ID 3 is also a primary ID: all three execute, only ID 3 answers
    assert h.write(3, A_LED, b"\x01").raw == status(3, 0)
    assert h.silent()
    assert [h.read(i, A_LED, 1).params for i in (1, 2, 3)] == [b"\x01"] * 3
    for i in (1, 2, 3):
        assert h.write(i, 12, b"\x64").raw == status(i, 0)  # Secondary ID 100, which nobody has as ID
    h.send(instruction(100, WRITE, le16(A_LED) + b"\x00"))
    assert h.silent()  # executed by all three, no Status Packet
    assert [h.read(i, A_LED, 1).params for i in (1, 2, 3)] == [b"\x00"] * 3
    # the EEPROM area cannot be modified through the Secondary ID
    h.send(instruction(100, WRITE, le16(A_RDT) + b"\x00"))
    assert h.silent()
    assert [h.value(i, A_RDT, 1) for i in (1, 2, 3)] == [250] * 3


def test_garbage_before_a_header_is_skipped(rig: Rig) -> None:
    h = rig.host
    noise = b"\x00\x13\xff\xff\xfd\xff\xff\xff\xfd\x00\xfd\x55\xaa"  # includes false header starts
    h.send(noise + instruction(1, PING))
    assert h.receive().raw == status(1, 0, ping_params(XL430, rig.firmware(1)))
    assert h.silent()


def test_a_torn_packet_is_dropped_after_the_byte_to_byte_time(rig: Rig) -> None:
    h = rig.host
    ping = instruction(1, PING)
    h.send(ping[:6])
    time.sleep(0.02)  # e-manual: more than 1.5 ms between bytes, the servo waits for the next header
    h.send(ping)
    assert h.receive().raw == status(1, 0, ping_params(XL430, rig.firmware(1)))
    assert h.silent()


def test_return_delay_time_with_wire_timing(start_sim: SimFactory) -> None:
    bus = Bus.create([1], "XL430-W250")
    sim = start_sim(bus, clock=clock_from_zero(), wire_timing=True)
    h = Client(str(sim.path))
    try:
        t_byte = 10 / 57600
        ping = instruction(1, PING)
        for rdt in (254, 0):
            h.send(instruction(1, WRITE, le16(A_RDT) + bytes((rdt,))))
            h.receive()
            start = time.monotonic()
            h.send(ping)
            reply = h.receive()
            elapsed = time.monotonic() - start
            # the reply cannot come before the instruction, the delay and the reply have crossed the wire
            assert elapsed >= (len(ping) + len(reply.raw)) * t_byte + rdt * 2e-6
    finally:
        h.close()


# ---------------------------------------------------------------------------------------------------
# Protocol 1.0 (e-manual protocol1.md, ax/ax-12a.md), an AX-12A next to an X-series servo


def p1_packet(packet_id: int, inst_or_err: int, params: bytes = b"") -> bytes:
    """FF FF ID LEN INST/ERR P... CHK, LEN = params + 2, CHK = ~(ID + LEN + INST + sum P) & 0xFF."""
    body = bytes((packet_id, len(params) + 2, inst_or_err)) + params
    return b"\xff\xff" + body + bytes(((~sum(body)) & 0xFF,))


def test_the_protocol_1_client_reproduces_the_e_manual_examples() -> None:
    assert p1_packet(1, PING).hex(" ") == "ff ff 01 02 01 fb"
    assert p1_packet(1, 0).hex(" ") == "ff ff 01 02 00 fc"
    assert p1_packet(1, READ, b"\x2b\x01").hex(" ") == "ff ff 01 04 02 2b 01 cc"  # read temperature
    assert p1_packet(1, 0, b"\x20").hex(" ") == "ff ff 01 03 00 20 db"


def test_an_ax_12a_speaks_protocol_1_and_ignores_protocol_2(start_sim: SimFactory) -> None:
    bus = Bus.create([1, 2], "AX-12A", models_of={2: "XL430-W250"}, baud=1_000_000)
    sim = start_sim(bus, clock=clock_from_zero())
    h = Client(str(sim.path), baud=1_000_000)
    try:
        h.send(p1_packet(1, PING))
        assert h.read_exact(6) == p1_packet(1, 0)
        assert h.silent()
        h.send(instruction(1, PING))  # Protocol 2.0 to the AX-12A: nothing
        assert h.silent()
        h.send(instruction(2, PING))  # the X-series servo on the same bus answers 2.0
        assert h.receive().raw == status(2, 0, ping_params(XL430, rig_firmware(bus, 2)))
        h.send(p1_packet(1, READ, b"\x00\x03"))  # Model Number (12), Firmware Version
        reply = h.read_exact(9)
        assert reply == p1_packet(1, 0, bytes((12, 0, reply[7])))
        h.send(p1_packet(1, READ, b"\x2b\x01"))
        temp = bus.servos[1].mem[43]
        assert h.read_exact(7) == p1_packet(1, 0, bytes((temp,)))
        # error bits: range (3), checksum (4), instruction (6), angle limit (1)
        h.send(p1_packet(1, WRITE, b"\x19\x02"))  # LED = 2, outside 0-1
        assert h.read_exact(6) == p1_packet(1, 0x08)
        bad = bytearray(p1_packet(1, READ, b"\x00\x02"))
        bad[-1] ^= 0xFF
        h.send(bytes(bad))
        assert h.read_exact(6) == p1_packet(1, 0x10)
        h.send(p1_packet(1, 0x07))
        assert h.read_exact(6) == p1_packet(1, 0x40)
        h.send(p1_packet(1, WRITE, b"\x08\x00\x02"))  # CCW Angle Limit 512
        assert h.read_exact(6) == p1_packet(1, 0)
        h.send(p1_packet(1, WRITE, b"\x1e\x00\x03"))  # Goal Position 768, beyond it
        assert h.read_exact(6) == p1_packet(1, 0x02)
        # broadcast: executed, never answered
        h.send(p1_packet(0xFE, WRITE, b"\x19\x01"))
        assert h.silent()
        h.send(p1_packet(1, READ, b"\x19\x01"))
        assert h.read_exact(7) == p1_packet(1, 0, b"\x01")
        # Status Return Level 1: Read and Ping answered, Write not
        h.send(p1_packet(1, WRITE, b"\x10\x01"))
        assert h.silent()
        h.send(p1_packet(1, WRITE, b"\x19\x00"))
        assert h.silent()
        h.send(p1_packet(1, READ, b"\x19\x01"))
        assert h.read_exact(7) == p1_packet(1, 0, b"\x00")
    finally:
        h.close()


def rig_firmware(bus: Bus, servo_id: int) -> int:
    return bus.servos[servo_id].mem[A_FIRMWARE]
