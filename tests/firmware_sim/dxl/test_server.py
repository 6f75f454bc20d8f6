"""BusServer against a scripted test double of the Bus: bytes in, replies out, timing, vanish, idle CPU."""

from __future__ import annotations

import itertools
import os
import random
import time
from pathlib import Path

import pytest
import serial
from firmware_sim.dxl.server import corrupt_reply
from hypothesis import given, settings
from hypothesis import strategies as st

from .conftest import FakeReply, ScriptedBus, SimFactory

REQUEST = b"\xff\xff\xfd\x00\x01\x03\x00\x01\x19\x4e"  # e-manual ping of ID 1
STATUS_1 = bytes.fromhex("ff ff fd 00 01 07 00 55 00 06 04 26 65 5d")
STATUS_2 = b"\xff\xff\xfd\x00\x02\x07\x00\x55\x00\x06\x04\x26\x6f\x6d"  # the double checks no CRC


def open_host(path: Path, baud: int = 57600, timeout: float = 2.0) -> serial.Serial:
    return serial.Serial(str(path), baud, timeout=timeout)


def test_host_bytes_reach_the_bus_with_the_host_baud_and_replies_come_back_in_order(
    start_sim: SimFactory,
) -> None:
    bus = ScriptedBus({REQUEST: [FakeReply(1, STATUS_1), FakeReply(2, STATUS_2)]})
    sim = start_sim(bus)
    with open_host(sim.path, 1_000_000) as host:
        before = time.monotonic()
        host.write(REQUEST)
        assert host.read(len(STATUS_1) + len(STATUS_2)) == STATUS_1 + STATUS_2
        after = time.monotonic()
    data = b"".join(d for d, _, _ in bus.feeds)
    assert data == REQUEST
    assert all(baud == 1_000_000 for _, _, baud in bus.feeds)
    assert all(before <= now <= after for _, now, _ in bus.feeds)


def test_the_host_can_close_and_reopen_the_port_between_transactions(start_sim: SimFactory) -> None:
    bus = ScriptedBus({REQUEST: [FakeReply(1, STATUS_1)]})
    sim = start_sim(bus)
    for baud in (57600, 1_000_000, 57600):  # what PortHandler.setBaudRate does: close, reopen
        with open_host(sim.path, baud) as host:
            host.write(REQUEST)
            assert host.read(len(STATUS_1)) == STATUS_1
    assert [baud for _, _, baud in bus.feeds][-1] == 57600


def test_advance_is_called_while_idle_at_the_configured_period(start_sim: SimFactory) -> None:
    bus = ScriptedBus()
    start_sim(bus, advance_period_s=0.005)
    for _ in range(5):
        assert bus.advanced.wait(2.0)
        bus.advanced.clear()
    times = list(bus.advances)
    assert all(b - a >= 0.005 for a, b in itertools.pairwise(times))


def test_the_idle_loop_does_not_busy_wait(start_sim: SimFactory) -> None:
    bus = ScriptedBus()
    sim = start_sim(bus, advance_period_s=0.01)
    ident = sim.thread.ident
    assert ident is not None
    clock = time.pthread_getcpuclockid(ident)
    cpu0, wall0 = time.clock_gettime(clock), time.monotonic()
    for _ in range(20):  # ~0.2 s of idling, measured by the loop's own wake-ups
        assert bus.advanced.wait(2.0)
        bus.advanced.clear()
    cpu, wall = time.clock_gettime(clock) - cpu0, time.monotonic() - wall0
    assert cpu < 0.25 * wall, f"idle loop used {cpu * 1e3:.1f} ms CPU in {wall * 1e3:.1f} ms"


def test_a_reply_larger_than_the_pty_buffer_is_delivered_whole(start_sim: SimFactory) -> None:
    big = bytes(random.Random(7).randrange(256) for _ in range(200_000))
    bus = ScriptedBus({REQUEST: [FakeReply(1, big)]})
    sim = start_sim(bus)
    with open_host(sim.path, timeout=5.0) as host:
        host.write(REQUEST)
        assert host.read(len(big)) == big


def test_wire_timing_delivers_each_reply_after_its_wire_budget(start_sim: SimFactory) -> None:
    rdt1, rdt2 = 0.0005, 0.002
    bus = ScriptedBus({REQUEST: [FakeReply(1, STATUS_1, rdt1), FakeReply(2, STATUS_2, rdt2)]})
    sim = start_sim(bus, wire_timing=True)
    baud = 57600
    t_byte = 10.0 / baud
    with open_host(sim.path, baud) as host:
        host.write(REQUEST)
        assert host.read(len(STATUS_1)) == STATUS_1
        t1 = time.monotonic()
        assert host.read(len(STATUS_2)) == STATUS_2
        t2 = time.monotonic()
    (_, fed_at, _), *_ = bus.feeds
    end_instruction = fed_at + len(REQUEST) * t_byte
    end_1 = end_instruction + rdt1 + len(STATUS_1) * t_byte
    end_2 = end_1 + rdt2 + len(STATUS_2) * t_byte
    assert t1 >= end_1
    assert t2 >= end_2
    assert len(sim.server.lateness) == 2
    assert all(late >= 0 for late in sim.server.lateness)


def test_wire_timing_uses_the_baud_the_host_set(start_sim: SimFactory) -> None:
    bus = ScriptedBus({REQUEST: [FakeReply(1, STATUS_1, 0.0)]})
    sim = start_sim(bus, wire_timing=True, default_baud=57600)
    with open_host(sim.path, 9600) as host:
        host.write(REQUEST)
        assert host.read(len(STATUS_1)) == STATUS_1
        received = time.monotonic()
    (_, fed_at, baud), *_ = bus.feeds
    assert baud == 9600
    assert received >= fed_at + (len(REQUEST) + len(STATUS_1)) * 10.0 / 9600  # 25 ms, not 4.2 ms


def test_stop_removes_the_path(start_sim: SimFactory) -> None:
    sim = start_sim(ScriptedBus())
    assert sim.path.is_symlink()
    sim.server.stop()
    sim.thread.join(5.0)
    assert not os.path.lexists(sim.path)
    assert not os.path.exists(sim.control_path)


def test_vanish_closes_the_device_and_appear_brings_a_new_one(start_sim: SimFactory) -> None:
    bus = ScriptedBus({REQUEST: [FakeReply(1, STATUS_1)]})
    sim = start_sim(bus)
    first_device = os.readlink(sim.path)
    with open_host(sim.path) as host, sim.control() as ctl:
        assert ctl.send({"cmd": "vanish"}) == {"ok": True, "up": False, "seconds": None}
        assert not os.path.lexists(sim.path)
        with pytest.raises(serial.SerialException):
            host.write(REQUEST)
            host.read(1)
        reply = ctl.send({"cmd": "appear"})
        assert reply["ok"] is True and reply["generation"] == 2
    assert os.readlink(sim.path) == reply["device"]
    with open_host(sim.path) as host:
        host.write(REQUEST)
        assert host.read(len(STATUS_1)) == STATUS_1
    assert first_device.startswith("/dev/pts/")


def test_vanish_for_some_seconds_comes_back_by_itself(start_sim: SimFactory) -> None:
    sim = start_sim(ScriptedBus())
    with sim.control() as ctl:
        assert ctl.send({"cmd": "vanish", "seconds": 0.05})["ok"] is True
    assert sim.server.wait_link(up=True, generation=2, timeout=5.0)
    assert sim.path.is_symlink()


@settings(max_examples=100, deadline=None)
@given(data=st.binary(min_size=9, max_size=64), seed=st.integers(0, 2**32 - 1))
def test_corrupt_reply_changes_exactly_one_byte_after_the_length(data: bytes, seed: int) -> None:
    out = corrupt_reply(data, random.Random(seed))
    diffs = [i for i, (a, b) in enumerate(zip(data, out, strict=True)) if a != b]
    assert len(diffs) == 1
    assert diffs[0] >= 8


def test_a_host_that_never_reads_loses_bytes_past_the_limit(
    start_sim: SimFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    from firmware_sim.dxl import server as server_module

    monkeypatch.setattr(server_module, "OUTBUF_LIMIT", 10_000)
    reply = bytes(range(256)) * 80  # 20480 bytes
    bus = ScriptedBus({REQUEST: [FakeReply(1, reply)]})
    sim = start_sim(bus)
    total = 10 * len(reply)  # far more than the pty (tens of kB) and the server (10 kB) hold
    with open_host(sim.path) as host, sim.control() as ctl:
        for _ in range(10):
            bus.fed.clear()
            host.write(REQUEST)
            assert bus.fed.wait(2.0)
        stats = ctl.send({"cmd": "state"})["stats"]
        assert stats["bytes_out"] == total
        assert stats["overrun_bytes"] > 0
        got = host.read(total - stats["overrun_bytes"])  # everything not lost still arrives
        assert len(got) == total - stats["overrun_bytes"]
        assert got[: len(reply)] == reply
        host.timeout = 0
        assert host.read(1) == b""
