"""The port handler over the real pty to ``firmware-sim dxl``, driven by the real SDK's PacketHandler:
derived timeouts, pyserial URLs (spy:// hex traces, loop:// without a descriptor), any baud, and the SDK's
port state recovered after an I/O error."""

from __future__ import annotations

import re
import termios
import time
from pathlib import Path

import dynamixel_sdk as sdk
import pytest

from bridge.servo.errors import PortGoneError
from bridge.servo.interface import ServoBusError
from bridge.servo.link import DxlLink
from bridge.servo.port import BusPort
from bridge.servo.protocol2 import Instruction, encode_instruction

from .conftest import SimFactory

PING_1 = encode_instruction(1, Instruction.PING)


def trace_records(trace: Path, direction: str) -> list[bytes]:
    """Each write (``TX``) or read (``RX``) a ``spy://`` hexdump trace shows, in order."""
    out: list[bytes] = []
    for line in trace.read_text().splitlines():
        m = re.match(r"^\S+ (TX|RX)\s+([0-9A-F]{4})  ((?:[0-9A-F]{2} {1,2})+)", line)
        if m and m.group(1) == direction:
            data = bytes.fromhex(m.group(3))
            if m.group(2) == "0000":
                out.append(data)
            else:  # the same record, 16 bytes further
                out[-1] += data
    return out


def trace_bytes(trace: Path, direction: str) -> bytes:
    """The bytes a ``spy://`` hexdump trace shows going ``TX`` or ``RX``."""
    return b"".join(trace_records(trace, direction))


def test_sdk_ping_through_the_port_and_a_silent_id_times_out_by_the_formula(start_sim: SimFactory) -> None:
    sim = start_sim()
    port = BusPort(str(sim.path), 1_000_000, usb_latency_s=0.01)
    port.open()
    packet = sdk.PacketHandler(2.0)
    assert packet.ping(port, 1) == (1060, sdk.COMM_SUCCESS, 0)
    assert packet.ping(port, 9)[1] == sdk.COMM_RX_TIMEOUT
    # the timeout the SDK armed: ping out (10 bytes) + status back (11) at 1 Mbit/s, the largest Return
    # Delay Time (setup has not run), 2 x 10 ms latency, 2 ms slack; not the SDK's 34 ms
    assert port.last_timeout_s == pytest.approx(21 * 10e-6 + 508e-6 + 0.020 + 0.002)
    assert port.timeout_s(10, 11) == pytest.approx(0.022718)
    port.close()


def test_spy_url_traces_the_wire(start_sim: SimFactory, tmp_path: Path) -> None:
    sim = start_sim()
    trace = tmp_path / "trace.txt"
    port = BusPort(f"spy://{sim.path}?file={trace}", 1_000_000, usb_latency_s=0.01)
    port.open()
    assert DxlLink(port, 2).ping(1) == 1060
    port.close()
    assert trace_bytes(trace, "TX") == PING_1
    assert trace_bytes(trace, "RX") == bytes.fromhex("ff ff fd 00 01 07 00 55 00 24 04 30 ba df")


def test_url_without_a_descriptor_uses_pyserials_blocking_read() -> None:
    port = BusPort("loop://", 1_000_000)
    port.open()
    port.send(PING_1)  # loop:// hands back what was written
    assert port.receive(64, time.monotonic() + 1.0) == PING_1
    assert port.receive(64, time.monotonic() + 0.01) == b""
    port.close()


def test_any_baud_pyserial_can_set(start_sim: SimFactory) -> None:
    sim = start_sim(baud=4_500_000)
    port = BusPort(str(sim.path), 4_500_000, usb_latency_s=0.01)  # the SDK's setBaudRate refuses 4.5M
    port.open()
    assert sim.ctl(cmd="state")["host_baud"] == 4_500_000
    assert DxlLink(port, 2).ping(2) == 1060
    assert port.setBaudRate(57600) is True
    assert sim.ctl(cmd="state")["host_baud"] == 57600
    assert DxlLink(port, 2).ping(2) is None  # the servos are at 4.5 Mbit/s
    port.close()


def test_unopenable_port_is_one_line() -> None:
    port = BusPort("/nonexistent/dxl", 1_000_000)
    with pytest.raises(ServoBusError) as exc:
        port.open()
    assert str(exc.value) == "/nonexistent/dxl: cannot open: No such file or directory"


def test_a_second_program_on_the_same_bus_is_refused_until_the_first_lets_go(start_sim: SimFactory) -> None:
    sim = start_sim()
    first = BusPort(str(sim.path), 1_000_000, usb_latency_s=0.01)
    first.open()
    second = BusPort(str(sim.path), 1_000_000, usb_latency_s=0.01)
    with pytest.raises(ServoBusError) as exc:
        second.open()
    assert str(exc.value) == (
        f"{sim.path}: cannot open: in use by another program (it holds the port's lock)"
    )
    assert DxlLink(first, 2).ping(1) == 1060  # the first one's traffic untouched
    first.close()
    second.open()
    assert DxlLink(second, 2).ping(1) == 1060
    second.close()


def test_io_error_resets_the_sdks_port_state(start_sim: SimFactory) -> None:
    """The stock PortHandler stays "busy" for ever after an I/O error; ours raises and recovers."""
    sim = start_sim()
    packet = sdk.PacketHandler(2.0)
    stock = sdk.PortHandler(str(sim.path))
    assert stock.openPort() and stock.setBaudRate(1_000_000)
    ours = BusPort(str(sim.path), 1_000_000, usb_latency_s=0.01)
    ours.open()
    sim.ctl(cmd="vanish")
    with pytest.raises(termios.error):
        packet.ping(stock, 1)  # from clearPort, in the middle of txPacket
    assert stock.is_using is True
    assert packet.ping(stock, 1)[1] == sdk.COMM_PORT_BUSY  # and so on, for ever
    with pytest.raises(PortGoneError, match="Input/output error"):
        packet.ping(ours, 1)
    assert ours.is_using is False
    assert ours.recoveries == 1
    sim.ctl(cmd="appear")
    ours.open()
    assert packet.ping(ours, 1) == (1060, sdk.COMM_SUCCESS, 0)
    ours.close()


def test_hang_up_while_waiting_is_port_gone(start_sim: SimFactory) -> None:
    sim = start_sim()
    port = BusPort(str(sim.path), 1_000_000, usb_latency_s=0.01)
    port.open()
    sim.ctl(cmd="vanish")
    with pytest.raises(PortGoneError):
        port.receive(64, time.monotonic() + 1.0)  # the pty hangs up: readable, no data
    port.close()


def test_sync_read_skips_a_late_reply_to_another_read(start_sim: SimFactory) -> None:
    """A status of a listed ID with the wrong amount of data (a late reply to an earlier Sync Read; here
    ID 2's, arriving before ID 1's real reply) is not taken for this read's."""
    from bridge.servo.protocol2 import SyncRead, encode_status

    sim = start_sim(wire_timing=True)  # each servo's reply arrives on its own
    port = BusPort(str(sim.path), 1_000_000, usb_latency_s=0.01)
    port.open()
    link = DxlLink(port, 2)
    late = encode_status(2, 0, bytes(8))  # what a Sync Read of 128..135 got
    sim.ctl(cmd="garbage", bytes=late.hex(" "), when="next_reply")
    group = SyncRead(64, 35, (1, 2), "35s")
    got = link.sync_read(group, port.timeout_s(len(group.request), group.reply_length, 2))
    assert sorted(got) == [1, 2]
    assert [len(got[i].params) for i in (1, 2)] == [35, 35]
    assert got[2].params[68 - 64] == 2  # Status Return Level, from the real reply
    port.close()
