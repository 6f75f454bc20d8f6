"""The summary's reliability figures on a fake clock: the longest gap between servo readings that
brought positions (``read_gap_max_ms``) and the bus's counters (``bus``), in the summary and in the
control socket's ``stats`` reply."""

from __future__ import annotations

import json
from typing import Any

import pytest

from tests.daemon.conftest import Rig

PERIOD = 1.0 / 200.0


def test_no_fault_the_gap_is_one_period(rig: Rig) -> None:
    summary = rig.run(0.5)
    assert summary["read_gap_max_ms"] == pytest.approx(PERIOD * 1e3, abs=1e-6)
    bus = summary["bus"]
    assert isinstance(bus, dict)
    assert (bus["reads"], bus["read_failures"], bus["reconnects"], bus["setups"]) == (
        100,
        0,
        0,
        1,
    )  # a read per tick (the fake bus counts none at open)


def test_failed_reads_widen_the_gap_and_are_counted(rig: Rig) -> None:
    rig.run(0.1)
    rig.bus.fail_reads(7)  # seven ticks without positions: eight periods between two good readings
    summary = rig.run(0.2)
    assert summary["read_gap_max_ms"] == pytest.approx(8 * PERIOD * 1e3, abs=1e-6)
    bus = summary["bus"]
    assert isinstance(bus, dict)
    assert bus["read_failures"] == 7


def test_a_disconnect_is_a_gap_until_the_reconnect(rig: Rig) -> None:
    rig.run(0.1)
    rig.bus.disconnect()
    rig.run(0.25)
    rig.bus.reconnect()
    summary = rig.run(0.1)
    assert summary["read_gap_max_ms"] == pytest.approx(0.25e3 + PERIOD * 1e3, abs=1e-6)
    bus = summary["bus"]
    assert isinstance(bus, dict)
    assert (bus["reconnects"], bus["setups"], bus["read_failures"]) == (1, 2, 50)


def stats_reply(rig: Rig) -> dict[str, Any]:
    """The control socket's ``stats`` reply after 0.1 s of running (answered by the command service at
    once, from the loop's bounded figures: the loop is not asked)."""
    rig.run(0.1)
    ticket = rig.daemon.service.submit({"cmd": "stats"}, "test")
    reply = ticket.wait(0.0)
    assert reply is not None and reply["ok"] is True
    return reply


def test_the_stats_reply_has_the_same_figures(rig: Rig) -> None:
    reply = stats_reply(rig)
    assert reply["stats"]["bus"]["reads"] == 20  # the 20 ticks of the first 0.1 s, before the reply
    assert reply["stats"]["read_gap_max_ms"] == pytest.approx(PERIOD * 1e3, abs=1e-6)


def test_telemetry_present_is_null_while_a_read_fails(rig: Rig) -> None:
    """docs/control-socket.md: ``present`` is null while a read fails (the CSV's present cells empty);
    the loop's state keeps the last reading, which telemetry must not pass off as the servos' position."""
    rig.run(0.05)
    rig.bus.fail_reads(2)
    rig.run(0.02)
    shown = [(round(info.t - 1000.0, 6), info.present is None) for info in rig.ticks]
    assert shown[-4:] == [(0.055, True), (0.06, True), (0.065, False), (0.07, False)]
    rig.bus.fail_reads(1)
    rig.run(0.005)
    assert rig.ticks[-1].present is None and rig.ticks[-1].state.present is not None
    record = rig.daemon.record(rig.clock.monotonic())
    assert record["present"] is None and record["target"] is not None
    rig.run(0.005)
    assert rig.daemon.record(rig.clock.monotonic())["present"] == {"pan_deg": 0.0, "tilt_deg": 0.0}


def test_samples_keep_the_newest_in_a_buffer_allocated_once() -> None:
    import tracemalloc

    from bridge.daemon.loop import Samples

    s = Samples(4)
    assert len(s) == 0 and s.values() == []
    for x in (1.0, 2.0, 3.0):
        s.append(x)
    assert (len(s), s.values(), s[0], s[-1]) == (3, [1.0, 2.0, 3.0], 1.0, 3.0)
    for x in (4.0, 5.0, 6.0):
        s.append(x)
    assert (len(s), s.values(), list(s), s[0], s[3], s[-1]) == (4, [3.0, 4.0, 5.0, 6.0], [3.0, 4.0, 5.0, 6.0],
                                                                3.0, 6.0, 6.0)  # fmt: skip
    with pytest.raises(IndexError):
        s[4]
    big = Samples(1000)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for i in range(50_000):
        big.append(i * 0.5)
    grown = sum(d.size_diff for d in tracemalloc.take_snapshot().compare_to(before, "filename"))
    tracemalloc.stop()
    assert grown < 4096  # a deque of floats: 32 bytes a sample
    assert big.values() == [i * 0.5 for i in range(49_000, 50_000)]


def test_without_input_the_latency_figures_are_null_and_the_reply_is_strict_json(rig: Rig) -> None:
    reply = stats_reply(rig)
    stats = reply["stats"]
    assert stats["latency_count"] == 0
    assert (stats["latency_p50_ms"], stats["latency_p99_ms"], stats["latency_max_ms"]) == (None, None, None)
    assert isinstance(stats["jitter_p99_ms"], float)
    json.dumps(reply, allow_nan=False)  # no NaN anywhere: JSON.parse and strict parsers read it
