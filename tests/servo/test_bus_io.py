"""The per-tick path over the pty: goals out (clamped into the limits), present state back in exact
angles; hold, torque off, the one-write cycle, Sync Read without the fast form, Protocol 1.0, spy://."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from bridge.servo.bus import DxlBus
from bridge.servo.interface import BusReading
from bridge.servo.protocol2 import FastSyncRead, SyncWrite

from .conftest import Probe, SimFactory, ax_joints, rig
from .test_port import trace_records

TICK = 2 * math.pi / 4096


def read_until(bus: DxlBus, done: Callable[[BusReading], bool], timeout: float = 10.0) -> BusReading:
    """Read until ``done`` holds (the servos take time to move); fails after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while True:
        r = bus.read()
        if r.positions is not None and done(r):
            return r
        assert time.monotonic() < end, f"not reached: {r}"


def test_goals_move_the_servos_and_present_comes_back_in_exact_angles(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = DxlBus.from_config(rig(sim.path))
    bus.open()
    assert bus.write_goals([math.radians(30.0), math.radians(-20.0)])
    want = ((round(30 * 4096 / 360)) * TICK, (-round(20 * 4096 / 360)) * TICK)
    moving = read_until(bus, lambda r: r.velocities is not None and r.velocities[0] > 0)
    assert moving.velocities is not None and moving.velocities[1] < 0
    still = read_until(bus, lambda r: r.positions == want and r.velocities == (0.0, 0.0))
    assert still.connected and not still.restarted and still.faults == ()
    assert bus.stats.writes == 1 and bus.stats.read_failures == 0
    bus.close()


def test_goals_outside_the_limits_are_clamped_and_counted(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = DxlBus.from_config(rig(sim.path))
    bus.open()
    assert bus.write_goals([math.radians(200.0), math.radians(-90.0)])
    assert bus.stats.clamped == 2
    with Probe(sim) as p:
        assert (p.get(1, "Goal Position"), p.get(2, "Goal Position")) == (3982, 1366)
    with pytest.raises(ValueError, match="goal of joint pan is not finite: inf"):
        bus.write_goals([math.inf, 0.0])
    with pytest.raises(ValueError, match="expected 2 goals, got 3"):
        bus.write_goals([0.0, 0.0, 0.0])
    bus.close()


def test_hold_and_torque_off(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = DxlBus.from_config(rig(sim.path))
    bus.open()
    bus.write_goals([math.radians(90.0), 0.0])
    read_until(bus, lambda r: r.positions is not None and r.positions[0] > math.radians(10.0))
    bus.hold()
    with Probe(sim) as p:
        goal = p.get(1, "Goal Position")
        assert 2048 + 113 < goal < 3072
    still = read_until(bus, lambda r: r.velocities == (0.0, 0.0))
    assert still.positions is not None and still.positions[0] == (goal - 2048) * TICK
    bus.torque_off()
    with Probe(sim) as p:
        assert (p.get(1, "Torque Enable"), p.get(2, "Torque Enable")) == (0, 0)
    bus.close()


def test_cycle_sends_goals_and_reads_in_one_write(start_sim: SimFactory, tmp_path: Path) -> None:
    sim = start_sim()
    trace = tmp_path / "trace.txt"
    cfg = rig(f"spy://{sim.path}?file={trace}")
    bus = DxlBus.from_config(cfg, read_velocity=False)
    bus.open()
    r = bus.cycle([math.radians(10.0), math.radians(5.0)])
    assert r.positions == (0.0, 0.0) and r.velocities is None  # the goals just arrived
    bus.close()
    goals = SyncWrite(116, 4, (1, 2)).encode([2048 + 114, 2048 + 57])
    fast = FastSyncRead(132, 4, (1, 2), "i").request
    assert goals + fast in trace_records(trace, "TX")  # one write
    assert bus.stats.writes == 1 and bus.stats.reads == 2


def test_plain_sync_read_when_fast_read_is_off(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = DxlBus.from_config(rig(sim.path, fast_read=False))
    bus.open()
    assert not bus.fast_read_active
    bus.write_goals([math.radians(-45.0), math.radians(45.0)])
    read_until(bus, lambda r: r.positions == (-512 * TICK, 512 * TICK))
    bus.close()


def test_protocol_1_ax12a(start_sim: SimFactory) -> None:
    sim = start_sim(model="AX-12A")
    joints = ax_joints()
    bus = DxlBus.from_config(rig(sim.path, joints=joints, protocol=1))
    first = bus.open()
    assert first.positions == (0.0, 0.0)
    assert [r.written for r in bus.setup_reports] == [
        ("Return Delay Time", "CCW Angle Limit"),
        ("Return Delay Time", "CW Angle Limit", "CCW Angle Limit"),
    ]
    bus.write_goals([math.radians(30.0), math.radians(-30.0)])
    per_tick = math.radians(300.0 / 1024)
    t30 = round(30 * 1024 / 300)
    read_until(bus, lambda r: r.positions == (t30 * per_tick, -t30 * per_tick))
    with Probe(sim, protocol=1) as p:
        assert p.get(1, "Goal Position", "AX-12A") == 512 + t30
        assert p.get(2, "CW Angle Limit", "AX-12A") == math.ceil(512 - 60 * 1024 / 300)
    bus.close()


def test_from_config_and_reports(start_sim: SimFactory) -> None:
    sim = start_sim()
    cfg = rig(sim.path)
    bus = DxlBus(cfg.bus, cfg.joints, cfg.policy)
    r = bus.open()
    assert r.restarted and bus.stats.setups == 1 and bus.link is not None
    bus.close()
    bus.close()  # twice is fine
    assert not bus.connected and bus.write_goals([0.0, 0.0]) is False
    assert dataclasses.asdict(bus.stats)["writes"] == 0
