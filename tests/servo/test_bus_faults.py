"""Every fault path, injected through the simulator's control socket: corrupt and dropped replies (the
fallback to Sync Read and back), replies past the timeout, garbage, the port vanishing (reconnect with
backoff, setup again, ``restarted``), hardware errors under both policies, a tripped Bus Watchdog, and a
servo that lost its torque. The bus's schedule (polls, backoff, reboot rate limit) runs on a FakeClock."""

from __future__ import annotations

import dataclasses
import math
import time

import pytest

from bridge.clock import Clock, FakeClock, SystemClock
from bridge.servo.bus import DxlBus
from bridge.servo.interface import HardwareFault

from .conftest import Probe, Sim, SimFactory, ax_joints, rig

POLL = 0.2  # 1 / error_poll_hz (5 Hz)


def open_bus(sim: Sim, clock: Clock | None = None, policy: str = "hold", **bus: object) -> DxlBus:
    cfg = rig(sim.path, **bus)
    cfg = dataclasses.replace(cfg, policy=dataclasses.replace(cfg.policy, hardware_error=policy))
    b = DxlBus.from_config(cfg, clock or FakeClock())
    b.open()
    return b


def test_corrupt_replies_fall_back_to_sync_read_and_back(start_sim: SimFactory) -> None:
    sim = start_sim()
    clock = FakeClock()
    bus = open_bus(sim, clock)
    sim.ctl(cmd="corrupt_rate", value=1.0)
    failed = [bus.read() for _ in range(3)]
    assert [(r.positions, r.connected) for r in failed] == [(None, True)] * 3
    assert bus.stats.extra["corrupt"] == 3
    assert (bus.stats.fast_fallbacks, bus.fast_read_active) == (1, False)
    assert bus.read().positions is None  # plain Sync Read: corrupt too
    sim.ctl(cmd="corrupt_rate", value=0.0)
    assert bus.read().positions == (0.0, 0.0)  # plain Sync Read
    assert not bus.fast_read_active
    clock.advance(10.0)  # bus.retry_fast_after_s
    assert bus.read().positions == (0.0, 0.0)
    assert bus.fast_read_active
    assert bus.stats.read_failures == 4
    bus.close()


def test_dropped_replies_are_timeouts(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = open_bus(sim)
    sim.ctl(cmd="drop_rate", value=1.0)
    r = bus.read()
    assert (r.positions, r.connected, r.restarted) == (None, True, False)
    assert bus.stats.extra["timeouts"] == 1
    assert bus.stats.last_error == "no reply to Fast Sync Read"
    sim.ctl(cmd="drop_rate", value=0.0)
    assert bus.read().positions == (0.0, 0.0)
    bus.close()


def test_replies_later_than_the_timeout(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = open_bus(sim)
    sim.ctl(cmd="delay", seconds=0.5)  # the timeout is 22 ms here
    assert [bus.read().positions for _ in range(2)] == [None, None]
    sim.ctl(cmd="delay", seconds=0.0)
    assert bus.read().positions == (0.0, 0.0)  # the late replies do not get in the way
    assert bus.stats.extra["timeouts"] == 2
    bus.close()


def test_garbage_before_a_reply_and_between_replies(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = open_bus(sim)
    sim.ctl(cmd="garbage", bytes="ff ff fd 00 fe 11 00 55 00 01", when="next_reply")
    assert bus.read().positions == (0.0, 0.0)
    sim.ctl(cmd="garbage", bytes="00 ff 13 37")
    assert bus.read().positions == (0.0, 0.0)
    assert bus.stats.read_failures == 0
    bus.close()


def test_vanish_reconnects_with_backoff_and_restarts_from_the_present_position(start_sim: SimFactory) -> None:
    sim = start_sim()
    clock = FakeClock(100.0)
    bus = open_bus(sim, clock)
    bus.write_goals([math.radians(10.0), 0.0])
    sim.ctl(cmd="vanish")
    lost = bus.read()
    assert (lost.positions, lost.connected) == (None, False)
    assert bus.stats.port_recoveries == 1
    attempts: list[float] = []
    for _ in range(9):  # each attempt fails (no port); the next one is due after the backoff
        due = bus.next_reconnect_at
        assert due is not None
        clock.advance_to(due)
        assert bus.read().connected is False
        attempts.append(round(due - 100.0, 6))
        assert bus.read().connected is False  # not due yet: no attempt, no waiting
    assert attempts == [0.0, 0.05, 0.15, 0.35, 0.75, 1.55, 3.15, 5.15, 7.15]  # doubling up to 2 s
    assert bus.stats.extra["reconnect_attempts"] == 9
    sim.ctl(cmd="appear")
    due = bus.next_reconnect_at
    assert due is not None
    clock.advance_to(due)
    back = bus.read()
    assert (back.connected, back.restarted) == (True, True)
    assert back.positions is not None and back.positions[0] > 0.0  # where the servo got to
    assert (bus.stats.reconnects, bus.stats.setups) == (1, 2)
    assert bus.read().restarted is False
    bus.close()


def test_vanish_for_two_seconds_on_the_real_clock(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = open_bus(sim, SystemClock())
    sim.ctl(cmd="vanish", seconds=2.0)
    end = time.monotonic() + 15.0
    readings = []
    while True:
        r = bus.read()
        readings.append(r)
        if r.restarted:
            break
        assert time.monotonic() < end, "no reconnect"
        time.sleep(0.01)  # the loop's tick
    assert readings[0].connected is False
    assert r.positions == (0.0, 0.0) and bus.stats.reconnects == 1
    bus.close()


def test_hardware_error_with_policy_hold(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = open_bus(sim, policy="hold")
    sim.ctl(cmd="hardware_error", id=1, kind="overload")
    r = bus.read()  # the Alert bit in the fast read's error byte: Hardware Error Status read at once
    assert r.faults == (HardwareFault(0, 1, 0x20, ("overload",), True),)
    assert (r.faulted, r.restarted) == (frozenset({0}), False)
    r = bus.read()
    assert (r.faults, r.faulted) == ((), frozenset({0}))  # reported once, faulted until it is back
    assert bus.stats.hardware_errors == 1 and bus.stats.reboots == 0
    with Probe(sim) as p:
        assert (p.get(1, "Torque Enable"), p.get(1, "Hardware Error Status")) == (0, 0x20)
    bus.close()


def test_hardware_error_with_policy_reboot_is_rate_limited(start_sim: SimFactory) -> None:
    sim = start_sim()
    clock = FakeClock()
    bus = open_bus(sim, clock, policy="reboot")
    bus.write_goals([0.0, 0.0])
    sim.ctl(cmd="hardware_error", id=2, kind="overheating")
    r = bus.read()
    assert r.faults == (HardwareFault(1, 2, 0x04, ("overheating",), True),)
    assert (r.restarted, r.faulted, r.positions) == (True, frozenset(), (0.0, 0.0))
    assert bus.stats.reboots == 1
    with Probe(sim) as p:
        assert (
            p.get(2, "Torque Enable"),
            p.get(2, "Hardware Error Status"),
            p.get(2, "Return Delay Time"),
        ) == (
            1,
            0,
            0,
        )
    clock.advance(1.0)
    sim.ctl(cmd="hardware_error", id=2, kind="overload")
    r = bus.read()
    assert r.faults == (HardwareFault(1, 2, 0x20, ("overload",), True),)
    assert (r.restarted, r.faulted) == (False, frozenset({1}))  # not again within 30 s: held
    clock.advance(29.0)
    r = bus.read()
    assert (r.restarted, r.faulted, bus.stats.reboots) == (True, frozenset(), 2)
    bus.close()


def test_tripped_bus_watchdog_is_cleared_and_goals_restart(start_sim: SimFactory) -> None:
    sim = start_sim()
    clock = FakeClock()
    cfg = rig(sim.path, watchdog_ms=100)
    pan = dataclasses.replace(cfg.joints[0], profile_velocity_deg_s=137.4)  # 100 units of 0.229 rpm
    bus = DxlBus.from_config(dataclasses.replace(cfg, joints=[pan, cfg.joints[1]]), clock)
    bus.open()
    time.sleep(0.3)  # the host falls silent for longer than the 100 ms watchdog (real time passes)
    with Probe(sim) as p:
        assert (p.get(1, "Bus Watchdog"), p.get(1, "Profile Velocity")) == (-1, 0)  # tripped: profile zeroed
    clock.advance(POLL)
    r = bus.read()
    assert (r.restarted, bus.stats.watchdog_trips) == (True, 1)
    assert r.positions == (0.0, 0.0)
    with Probe(sim) as p:
        assert [p.get(i, "Bus Watchdog") for i in (1, 2)] == [5, 5]
        assert (p.get(1, "Profile Velocity"), p.get(1, "Torque Enable")) == (100, 1)
    bus.close()


def test_a_servo_that_lost_its_torque_is_set_up_again(start_sim: SimFactory) -> None:
    sim = start_sim()
    clock = FakeClock()
    bus = open_bus(sim, clock)
    with Probe(sim) as p:
        p.link.reboot(1)  # someone else rebooted it: RAM back to defaults, torque off
    time.sleep(0.15)  # the simulated firmware's 0.1 s boot
    clock.advance(POLL)
    r = bus.read()
    assert (r.restarted, r.faulted) == (True, frozenset())
    with Probe(sim) as p:
        assert p.get(1, "Torque Enable") == 1
    bus.close()


def test_torque_off_is_not_mistaken_for_a_lost_servo(start_sim: SimFactory) -> None:
    sim = start_sim()
    clock = FakeClock()
    bus = open_bus(sim, clock)
    bus.torque_off()
    clock.advance(POLL)
    assert bus.read().restarted is False
    with Probe(sim) as p:
        assert p.get(1, "Torque Enable") == 0
    bus.close()


@pytest.mark.parametrize("fast_read", [True, False])
def test_poll_works_with_either_read(start_sim: SimFactory, fast_read: bool) -> None:
    sim = start_sim()
    clock = FakeClock()
    bus = open_bus(sim, clock, fast_read=fast_read)
    sim.ctl(cmd="hardware_error", id=1, kind="input_voltage")  # not in the Shutdown mask: torque stays on
    clock.advance(POLL)
    r = bus.read()
    assert r.faults == (HardwareFault(0, 1, 0x01, ("input_voltage",), False),)
    assert r.faulted == frozenset()
    assert bus.stats.extra["error_polls"] >= 1
    bus.close()


def test_protocol_1_hardware_error_from_the_status_bits(start_sim: SimFactory) -> None:
    sim = start_sim(model="AX-12A")
    joints = ax_joints()
    bus = DxlBus.from_config(rig(sim.path, joints=joints, protocol=1), FakeClock())
    bus.open()
    sim.ctl(cmd="hardware_error", id=2, kind="overload")
    r = bus.read()
    assert r.faults == (HardwareFault(1, 2, 0x20, ("overload",), True),)
    assert r.faulted == frozenset({1})
    assert bus.read().faults == ()
    bus.close()
