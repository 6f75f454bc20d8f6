"""The daemon loop on a fake clock: start, ticks, immediate writes, limits, input loss, shutdown."""

from __future__ import annotations

import dataclasses
import math

import pytest

from bridge.clock import FakeClock
from bridge.config import Config
from bridge.control.events import Goto, Present
from bridge.daemon.loop import Daemon
from bridge.servo.fake import FakeServoBus
from tests.daemon.conftest import SLIM_SPEC, Rig, config, make_rig, slim, with_policy

PERIOD = 1.0 / 200.0


def test_start_holds_where_the_servos_are() -> None:
    rig = make_rig(start=(math.radians(12.5), math.radians(-7.0)))
    rig.run(0.1)
    # no jump: every goal written equals the present position the bus reported at open()
    assert {w for _, w in rig.bus.writes} == {(math.radians(12.5), math.radians(-7.0))}
    assert rig.daemon.state.target == (math.radians(12.5), math.radians(-7.0), 0.0)


def test_ticks_are_absolute_deadlines(rig: Rig) -> None:
    rig.run(0.5)
    times = [t.t for t in rig.ticks]
    assert len(times) == 100  # t0 + k/200 for k = 1..100 (the tick at t0 + 0.5 ends the run)
    for k, t in enumerate(times, start=1):
        assert t == pytest.approx(1000.0 + k * PERIOD, abs=1e-9)
    assert rig.daemon.stats.overruns == 0


def test_a_report_is_on_the_wire_at_once(rig: Rig) -> None:
    rig.at(1000.0123, slim(dx=100))
    rig.run(0.05)
    # the write right after the report, before the next tick at 1000.015
    first_move = next((t, w) for t, w in rig.bus.writes if w != (0.0, 0.0))
    assert first_move[0] == pytest.approx(1000.0123, abs=1e-12)
    assert rig.daemon.stats.latency[0] == pytest.approx(0.0, abs=1e-12)


def test_an_inch_right_pans_right_and_up_tilts_up(rig: Rig) -> None:
    for i in range(10):  # 1200 counts right (an inch at 1200 CPI), one report every 10 ms
        rig.at(1000.01 + i * 0.01, slim(dx=120))
    for i in range(10):  # then 1200 counts away from you (HID dy < 0): up
        rig.at(1001.01 + i * 0.01, slim(dy=-120))
    rig.run(2.5)
    pan, tilt, _ = rig.deg(rig.daemon.state.target)
    assert -60.0 <= pan <= -10.0  # right is negative pan
    assert 10.0 <= tilt <= 60.0
    # the command arrived exactly and the servos are there
    assert rig.daemon.state.command == rig.daemon.state.target
    assert rig.bus.positions == list(rig.daemon.state.command[:2])


def test_speed_and_acceleration_bounds_hold_every_tick() -> None:
    cfg = config()
    rig = make_rig(cfg)
    rig.at(1000.01, slim(dx=127))
    rig.run(0.02)
    assert rig.daemon.state.cursor.dragging
    rig.daemon.inbox.put(Goto(pan=math.radians(150.0), tilt=math.radians(80.0)))
    rig.run(3.0)
    vmax = math.radians(cfg.motion.max_speed_deg_s)
    amax = math.radians(cfg.motion.max_accel_deg_s2)
    prev = None
    for tick in rig.ticks:
        v = tick.command.velocity
        assert math.hypot(*v) <= vmax * (1 + 1e-12)
        if prev is not None:
            dt = tick.t - prev[0]
            dv = math.hypot(*(a - b for a, b in zip(v, prev[1], strict=True)))
            assert dv <= amax * dt * (1 + 1e-9) + 1e-12
        prev = (tick.t, v)
    assert rig.daemon.state.command == (math.radians(150.0), math.radians(80.0), 0.0)


def test_limit_hit_then_reverses_at_once(rig: Rig) -> None:
    # roll right far past the pan limit (-170 deg), in small reports
    for i in range(400):
        rig.at(1000.01 + i * 0.005, slim(dx=120))
    rig.run(2.1)
    pan_at_limit = rig.daemon.state.target[0]
    assert math.degrees(pan_at_limit) == pytest.approx(-170.0, abs=1e-9)
    # one report back to the left moves the target off the limit at once
    rig.at(rig.clock.monotonic() + 0.001, slim(dx=-60))
    rig.run(0.01)
    assert rig.daemon.state.target[0] > pan_at_limit + math.radians(0.5)


def test_goals_never_leave_the_limits(rig: Rig) -> None:
    for i in range(300):
        rig.at(1000.01 + i * 0.005, slim(dx=127, dy=-127))
    rig.run(2.0)
    lo = [j.min_rad for j in Config().joints]
    hi = [j.max_rad for j in Config().joints]
    for _, w in rig.bus.writes:
        assert all(a - 1e-12 <= g <= b + 1e-12 for g, a, b in zip(w, lo, hi, strict=True))
    assert rig.bus.stats.clamped == 0
    assert rig.daemon.stats.limit_violations == 0


def test_input_lost_hold_then_resumed() -> None:
    rig = make_rig()
    for i in range(5):
        rig.at(1000.01 + i * 0.01, slim(dx=120))
    rig.call_at(1000.045, lambda: rig.backend.unplug(rig.path))
    rig.run(1.0)
    s = rig.daemon.state
    assert not s.input_ok
    assert s.command == s.target  # held where the command was when the ball went away
    assert not s.cursor.dragging


def test_the_state_says_whether_the_trackball_is_there() -> None:
    rig = make_rig(plugged=False)
    rig.run(0.5)
    assert rig.daemon.record()["trackball"] == "waiting"  # not found since the start
    rig.call_at(1000.6, lambda: rig.backend.add_device(SLIM_SPEC))
    rig.run(2.0)  # found at the next rescan of the backoff (0.1, 0.2, 0.4, 0.8 s)
    assert rig.daemon.record()["trackball"] == "connected"
    assert rig.daemon.state.target == (0.0, 0.0, 0.0)  # nothing moved meanwhile
    assert make_rig().daemon.record()["trackball"] == "connected"  # plugged in from the start


def test_a_daemon_without_a_trackball_says_none() -> None:
    from bridge.daemon.inputs import ThreadedInput

    cfg = Config()
    clock = FakeClock(0.0)
    d = Daemon(cfg, FakeServoBus(cfg.joints, clock), ThreadedInput(None), clock)
    d.open()
    assert (d.record()["trackball"], d.record()["input"]) == ("none", "ok")


def test_input_lost_neutral_glides_home_after_the_timeout() -> None:
    cfg = with_policy(Config(), input_lost="neutral", input_lost_timeout_s=0.5)
    rig = make_rig(cfg, start=(math.radians(40.0), math.radians(20.0)))
    rig.call_at(1000.1, lambda: rig.backend.unplug(rig.path))
    rig.run(0.55)
    assert rig.daemon.state.target == (math.radians(40.0), math.radians(20.0), 0.0)
    rig.run(2.0)
    assert rig.daemon.state.command == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("policy", ["hold", "torque_off"])
def test_shutdown_policy(policy: str) -> None:
    rig = make_rig(with_policy(Config(), shutdown=policy), start=(0.3, 0.2))
    rig.daemon.request_stop("test")
    rig.daemon.run(1.0)
    assert rig.bus.torque == ([True, True] if policy == "hold" else [False, False])
    assert rig.bus.closed


def test_reconnect_restarts_from_where_the_servos_are(rig: Rig) -> None:
    rig.at(1000.01, slim(dx=120))
    rig.run(0.5)
    rig.bus.disconnect()
    rig.run(0.3)
    rig.bus.reconnect(positions=(math.radians(30.0), math.radians(5.0)))  # moved by hand meanwhile
    n = len(rig.bus.writes)
    rig.run(0.3)
    after = rig.bus.writes[n:]
    assert after and all(w == (math.radians(30.0), math.radians(5.0)) for _, w in after)


def test_fault_holds_until_cleared(rig: Rig) -> None:
    rig.run(0.05)
    rig.bus.fault(1)
    rig.run(0.05)
    assert rig.daemon.state.fault_hold
    target = rig.daemon.state.target
    rig.at(rig.clock.monotonic() + 0.001, slim(dx=120))
    rig.run(0.1)
    assert rig.daemon.state.target == target  # the ball does nothing while a servo is down
    rig.bus.clear_fault(1)
    rig.run(0.05)
    assert not rig.daemon.state.fault_hold


def test_a_restarted_reading_moves_target_and_command_there() -> None:
    rig = make_rig()
    rig.daemon.inbox.put(Present((0.5, 0.1), restarted=True))
    rig.run(0.001)
    assert rig.daemon.state.target == (0.5, 0.1, 0.0)
    assert rig.daemon.state.command == (0.5, 0.1, 0.0)


def test_the_signal_handlers_take_no_lock_and_the_loop_acts_on_them(monkeypatch: pytest.MonkeyPatch) -> None:
    # A handler runs in the main thread between two bytecodes, possibly inside Event.wait holding the
    # lock that a wake-up (Event.set) or an inbox put takes: it must only raise flags. (A SIGTERM that
    # came there once left `bridge run` deadlocked.)
    import os
    import signal

    from bridge.cli._rig import handle_signals

    rig = make_rig()
    woke: list[int] = []
    put: list[object] = []
    monkeypatch.setattr(rig.daemon.inbox, "wake", lambda: woke.append(1))
    monkeypatch.setattr(rig.daemon.inbox, "put", put.append)
    reloads: list[float] = []
    rig.daemon.reloader.source = ("rig.toml", {})
    preparer = rig.daemon.service.preparer
    monkeypatch.setattr(preparer, "submit", lambda kind, payload, done: reloads.append(rig.clock.monotonic()))
    with handle_signals(rig.daemon):
        os.kill(os.getpid(), signal.SIGHUP)
        os.kill(os.getpid(), signal.SIGTERM)
        assert (rig.daemon.stop_reason, woke, put, reloads) == ("SIGTERM", [], [], [])
        rig.daemon.stop_reason = None
        rig.run(0.02)  # the loop, not the handler, has the preparer re-read the config
    assert len(reloads) == 1 and reloads[0] <= 1000.0 + 0.0051


def test_a_stop_request_without_a_wake_up_is_seen_within_max_wait_at_any_rate() -> None:
    from bridge.daemon.loop import MAX_WAIT_S

    cfg = dataclasses.replace(Config(), motion=dataclasses.replace(Config().motion, rate_hz=1.0))
    rig = make_rig(cfg)
    rig.call_at(1000.3, lambda: rig.daemon.request_stop("test", wake=False))
    rig.daemon.run(10.0, shutdown=False)
    assert rig.clock.monotonic() <= 1000.3 + MAX_WAIT_S + 1e-9
