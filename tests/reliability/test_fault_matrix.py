"""The fault matrix, end to end: ``bridge run`` as a process against ``firmware-sim dxl`` (faults from
its control socket) and a trackball (umockdev for malformed reports; the in-process fake hidraw
backend for the unplug, which umockdev cannot script). One test per row of docs/RELIABILITY.md.

Each asserts that the daemon keeps running (or exits with its one-line reason where it must), that no
goal leaves the joint limits (every row of the telemetry CSV, and the summary's ``limit_violations``
and the bus's ``clamped``), that it never acts on stale input (the target only ever takes values the
test asked for or the present position after a restart; after a restart or a lost input nothing moves
until new input), and measures the time to recover. The figures are printed as ``RECOVERY row: ...``
lines (``pytest -s``), which docs/RELIABILITY.md quotes.

Input is the control socket's ``goto`` (exact, and timed by the test) except in the trackball rows.
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from bridge.config import Config, load_config
from bridge.rotation.balls import arcball, camera_delta, project_sphere
from bridge.rotation.gimbal import pan_tilt_from_quat
from bridge.rotation.quaternion import multiply
from tests.reliability.harness import (
    BRIDGE,
    BUS_WATCHDOG,
    DATA,
    HARDWARE_ERROR,
    RETURN_DELAY_TIME,
    TICK_DEG,
    TORQUE_ENABLE,
    Bridge,
    Finished,
    Record,
    build_testbed,
    near,
    peek,
    sim_stats,
    start_bridge,
    telemetry_rows,
    wait_sim,
    write_config,
)
from tests.servo.conftest import Sim, launch

FACTORY_RDT = 250  # Return Delay Time of a factory-fresh servo: setup writes 0


def report(row: str, text: str) -> None:
    print(f"\nRECOVERY {row}: {text}")


def ms(seconds: float) -> str:
    return f"{seconds * 1e3:.0f} ms"


def check_ran(done: Finished) -> dict[str, Any]:
    """Exit 0 after SIGTERM, no traceback, every goal inside the limits; the summary's bus counters."""
    assert done.code == 0, done.log[-5:]
    assert not done.tracebacks(), done.log
    done.check_limits()
    assert done.summary is not None
    bus: dict[str, Any] = done.summary["bus"]
    return bus


def targets_only(rows: list[list[float]], allowed: list[tuple[float, float]]) -> None:
    """Every target in the telemetry is one of ``allowed``: nothing the test did not ask for moved it."""
    for row in rows:
        assert any(near((row[1], row[2]), a, 1e-6) for a in allowed), (row, allowed)


def held_after(b: Bridge, t: float, rec: Record, what: str) -> None:
    """Every record after ``t`` has the target of ``rec`` and its goal (nothing moves)."""
    for r in [r for r in b.records if r.t > t]:
        assert near(r.target, rec.target, 1e-6) and near(r.goal, rec.goal, 1e-6), (what, r.raw, rec.raw)


def restarted_after(b: Bridge, t: float, what: str, timeout: float = 10.0) -> Record:
    """The first record after ``t`` whose bus is up and whose target and goal are its present position
    (target and command restarted there)."""
    return b.wait_record(
        lambda r: (
            r.raw["bus"] == "ok"
            and r.present is not None
            and near(r.target, r.present, 1e-6)
            and near(r.goal, r.present, 1e-6)
        ),
        what,
        timeout,
        after=t,
    )


def moving(b: Bridge, pan: float, past: float) -> float:
    """A goto to (pan, 0), then the time the present pan has passed ``past`` on the way."""
    t = b.goto(pan, 0.0)
    rec = b.wait_record(lambda r: r.present is not None and r.present[0] > past, f"pan past {past}", after=t)
    return rec.t


# -- the wire: corrupt, dropped, late replies, garbage -------------------------------------------------


@pytest.mark.parametrize("rate", [0.01, 0.10], ids=["1pct", "10pct"])
def test_status_crc_corruption(tmp_path: Path, sim: Sim, rate: float) -> None:
    b = start_bridge(tmp_path, write_config(tmp_path, sim))
    try:
        b.arrive(20.0, 10.0)
        sim.ctl(cmd="reset_stats")
        sim.ctl(cmd="corrupt_rate", value=rate)
        t_on = time.monotonic()
        for pan, tilt in ((-30.0, -10.0), (40.0, 25.0), (0.0, 0.0)):  # steering through it
            b.arrive(pan, tilt)
        want = 4 if rate < 0.05 else 30
        wait_sim(sim, lambda s: s["stats"]["corrupted"] >= want, f"{want} corrupted replies", 30.0)
        corrupted = sim_stats(sim)["corrupted"]
        window = time.monotonic() - t_on
        sim.ctl(cmd="corrupt_rate", value=0.0)
        b.arrive(10.0, 5.0)
    finally:
        done = b.finish()
    bus = check_ran(done)
    assert 0 < bus["read_failures"] <= corrupted  # a corrupt reply fails one read at most
    assert bus["reconnects"] == 0 and bus["setups"] == 1
    targets_only(done.rows, [(0.0, 0.0), (20.0, 10.0), (-30.0, -10.0), (40.0, 25.0), (10.0, 5.0)])
    gap = done.summary["read_gap_max_ms"]
    report(
        f"crc {rate:.0%}",
        f"{corrupted} corrupted replies in {window:.1f} s, {bus['read_failures']} failed reads, "
        f"{bus['fast_fallbacks']} fallbacks to Sync Read; longest gap between good readings {gap:.0f} ms",
    )
    assert gap < 500.0


def test_dropped_replies(tmp_path: Path, sim: Sim) -> None:
    b = start_bridge(tmp_path, write_config(tmp_path, sim))
    try:
        sim.ctl(cmd="reset_stats")
        sim.ctl(cmd="drop_rate", value=0.05)
        t_on = time.monotonic()
        for pan, tilt in ((-30.0, -10.0), (40.0, 25.0)):
            b.arrive(pan, tilt)
        wait_sim(sim, lambda s: s["stats"]["dropped"] >= 10, "10 dropped replies", 30.0)
        dropped = sim_stats(sim)["dropped"]
        window = time.monotonic() - t_on
        sim.ctl(cmd="drop_rate", value=0.0)
        b.arrive(0.0, 0.0)
    finally:
        done = b.finish()
    bus = check_ran(done)
    assert 0 < bus["read_failures"] <= dropped and bus["timeouts"] >= bus["read_failures"] - bus.get(
        "corrupt", 0
    )
    assert bus["reconnects"] == 0 and bus["setups"] == 1
    targets_only(done.rows, [(0.0, 0.0), (-30.0, -10.0), (40.0, 25.0)])
    gap = done.summary["read_gap_max_ms"]
    report(
        "dropped 5%",
        f"{dropped} dropped replies in {window:.1f} s, {bus['read_failures']} failed reads "
        f"({bus['timeouts']} timeouts), {bus['fast_fallbacks']} fallbacks; longest gap {gap:.0f} ms",
    )
    assert gap < 500.0


def test_replies_later_than_the_timeout(tmp_path: Path, sim: Sim) -> None:
    # a slow move (60 deg/s), so the servo is still on its way when the delay is cleared
    b = start_bridge(tmp_path, write_config(tmp_path, sim, motion={"max_speed_deg_s": 60.0}))
    try:
        moving(b, 120.0, 10.0)
        sim.ctl(cmd="delay", seconds=0.1)  # four times the Fast Sync Read's 23 ms timeout
        t_on = time.monotonic()
        wait_sim(sim, lambda s: s["stats"]["delayed"] >= 20, "20 late replies")
        sim.ctl(cmd="delay", seconds=0.0)
        t_off = time.monotonic()
        # a late reply is taken for the next read's (Protocol 2.0 has no sequence number): readings 0.1 s
        # old lag 6 deg behind the goal; once the replies in flight are through they are fresh again
        fresh = b.wait_record(
            lambda r: r.present is not None and abs(r.goal[0] - r.present[0]) < 2.0 and r.goal[0] < 119.0,
            "fresh readings while still moving",
            after=t_off,
        )
        b.wait_record(lambda r: near(r.present, (120.0, 0.0)), "arrival", after=t_off)
        b.arrive(-10.0, 5.0)
    finally:
        done = b.finish()
    bus = check_ran(done)
    assert bus["timeouts"] > 0 and bus["reconnects"] == 0
    targets_only(done.rows, [(0.0, 0.0), (120.0, 0.0), (-10.0, 5.0)])
    lagging = [r for r in b.records if t_on + 0.15 < r.t < t_off and r.present is not None]
    worst = max((abs(r.goal[0] - r.present[0]) for r in lagging), default=math.nan)
    report(
        "late 100 ms",
        f"delay on for {ms(t_off - t_on)}: {bus['timeouts']} reads timed out, {bus['fast_fallbacks']} "
        f"fallbacks, longest gap {done.summary['read_gap_max_ms']:.0f} ms, readings up to {worst:.1f} deg "
        f"behind (late replies taken for the next read's); fresh again {ms(fresh.t - t_off)} after",
    )


def test_garbage_bytes_on_the_bus(tmp_path: Path, sim: Sim) -> None:
    b = start_bridge(tmp_path, write_config(tmp_path, sim))
    bursts = ["00", "ff ff fd 00", "ff ff fd 00 01 07 00 55", "55 aa 55 aa ff ff", "ff ff fd 00 fe 08 00"]
    try:
        sim.ctl(cmd="reset_stats")
        t = b.goto(-60.0, 30.0)
        last = t
        for k in range(40):  # one burst a tick, now or in front of a reply, while the gimbal moves
            sim.ctl(cmd="garbage", bytes=bursts[k % len(bursts)], when="now" if k % 2 else "next_reply")
            last = b.wait_record(lambda r: True, "the next tick", after=last).t
        b.wait_record(lambda r: near(r.present, (-60.0, 30.0)), "arrival through the garbage", after=t)
        garbage = sim_stats(sim)["garbage_bytes"]
        b.arrive(0.0, 0.0)
    finally:
        done = b.finish()
    bus = check_ran(done)
    assert garbage > 100 and bus["reconnects"] == 0
    targets_only(done.rows, [(0.0, 0.0), (-60.0, 30.0)])
    report(
        "garbage",
        f"{garbage} garbage bytes in 40 bursts: {bus['read_failures']} failed reads, longest gap "
        f"{done.summary['read_gap_max_ms']:.0f} ms",
    )


# -- hardware errors ---------------------------------------------------------------------------------


def test_overload_on_one_servo_policy_hold(tmp_path: Path, sim: Sim) -> None:
    b = start_bridge(tmp_path, write_config(tmp_path, sim))
    try:
        here = b.arrive(20.0, 10.0)
        sim.ctl(cmd="hardware_error", id=1, kind="overload")
        t_inj = time.monotonic()
        held = b.wait_record(
            lambda r: r.raw["fault_hold"] and r.raw["faulted"] == ["pan"], "fault hold", after=t_inj
        )
        assert near(held.target, here.target, 1e-6)
        assert peek(sim, 1, TORQUE_ENABLE) == 0 and peek(sim, 2, TORQUE_ENABLE) == 1  # tilt keeps torque
        refused = b.ctl(cmd="goto", pan_deg=50.0, tilt_deg=30.0)  # refused while a servo is down
        t_goto = time.monotonic()
        assert refused == {
            "ok": False,
            "error": "goto: the gimbal holds after a servo fault (pan (ID 1) shut down); "
            "send clear_faults once the servo is back",
        }
        b.wait_record(lambda r: True, "records after the goto", after=t_goto + 0.3)
        held_after(b, t_goto, held, "holding while pan is down")
        assert b.ctl(cmd="clear_faults") == {
            "ok": False,
            "error": "clear_faults: still shut down: pan (ID 1); power-cycle or reboot the servo first "
            "(policy.hardware_error = 'reboot' does it itself)",
        }
        assert b.ctl(cmd="state")["state"]["fault_hold"] is True  # pan is still off: still held
        assert peek(sim, 2, TORQUE_ENABLE) == 1 and peek(sim, 2, HARDWARE_ERROR) == 0
    finally:
        done = b.finish()
    check_ran(done)
    assert any("ID 1 hardware error 0x20: overload; torque is off" in line for line in done.log)
    assert done.summary is not None and done.summary["bus"]["hardware_errors"] == 1
    assert done.summary["bus"]["reboots"] == 0
    targets_only(done.rows, [(0.0, 0.0), (20.0, 10.0)])
    report(
        "overload, hold",
        f"detected {ms(held.t - t_inj)} after the injection; pan off, tilt holds with torque on; "
        "no automatic recovery (policy hold: reboot the servo, then bridge ctl clear-faults)",
    )


def test_overheating_on_one_servo_policy_reboot(tmp_path: Path, sim: Sim) -> None:
    config = write_config(tmp_path, sim, policy={"hardware_error": "reboot"})
    b = start_bridge(tmp_path, config)
    try:
        here = b.arrive(20.0, 10.0)
        sim.ctl(cmd="hardware_error", id=2, kind="overheating")
        t_inj = time.monotonic()
        t_reboot = b.wait_log("rebooting ID 2", after=t_inj - 1.0)
        back = b.wait_record(
            lambda r: (
                not r.raw["fault_hold"] and not r.raw["faulted"] and near(r.target, r.present or (0, 0))
            ),
            "steering again after the reboot",
            after=t_reboot,
        )
        # pan held its goal through it (the bus fed its watchdog during the reboot); the restart puts
        # every joint's goal on its present position, which for pan is the same tick
        for r in [r for r in b.records if t_inj <= r.t <= back.t]:
            assert near(r.goal[:1], here.goal[:1], TICK_DEG / 2), r.raw
        t_goto = b.goto(-20.0, -5.0)
        steer = b.wait_record(
            lambda r: near(r.present, (-20.0, -5.0)), "arrival after the reboot", after=t_goto
        )
        assert peek(sim, 1, TORQUE_ENABLE) == 1 and peek(sim, 2, TORQUE_ENABLE) == 1
        assert peek(sim, 2, HARDWARE_ERROR) == 0
    finally:
        done = b.finish()
    bus = check_ran(done)
    assert (bus["hardware_errors"], bus["reboots"], bus["watchdog_trips"]) == (1, 1, 0)
    targets_only(done.rows, [(0.0, 0.0), (20.0, 10.0), back.target, (-20.0, -5.0)])
    report(
        "overheating, reboot",
        f"injection -> reboot logged {ms(t_reboot - t_inj)}, -> steering again (fault cleared, target = "
        f"present) {ms(back.t - t_inj)}; a goto then arrived in {ms(steer.t - t_goto)}; pan kept its goal",
    )


def test_input_voltage_out_of_range(tmp_path: Path, sim: Sim) -> None:
    b = start_bridge(tmp_path, write_config(tmp_path, sim))
    try:
        b.arrive(20.0, 10.0)
        sim.ctl(cmd="voltage", id=1, raw=50)  # 5.0 V, under the Min Voltage Limit (6.0 V)
        t_low = time.monotonic()
        t_seen = b.wait_log("ID 1 hardware error 0x01: input_voltage", after=t_low - 1.0)
        b.arrive(-20.0, -5.0)  # not in the Shutdown mask: torque stays on, steering goes on
        assert peek(sim, 1, TORQUE_ENABLE) == 1 and peek(sim, 1, HARDWARE_ERROR) == 1
        sim.ctl(cmd="voltage", id=1, raw=120)
        t_ok = time.monotonic()
        t_cleared = b.wait_log("ID 1 hardware error cleared", after=t_ok - 1.0)
        b.arrive(0.0, 0.0)
    finally:
        done = b.finish()
    check_ran(done)
    assert not any("input_voltage; torque is off" in line for line in done.log)
    assert done.summary is not None and done.summary["bus"]["hardware_errors"] == 1
    targets_only(done.rows, [(0.0, 0.0), (20.0, 10.0), (-20.0, -5.0)])
    report(
        "input voltage",
        f"logged {ms(t_seen - t_low)} after the drop, cleared {ms(t_cleared - t_ok)} after the voltage "
        "came back; steering never stopped (input_voltage is not in the Shutdown mask)",
    )


# -- the host stalls; the bus goes away ----------------------------------------------------------------


def test_bus_watchdog_trips_when_the_host_stalls(tmp_path: Path, sim: Sim) -> None:
    b = start_bridge(tmp_path, write_config(tmp_path, sim))
    try:
        moving(b, 150.0, 20.0)
        b.proc.send_signal(signal.SIGSTOP)
        t_stop = time.monotonic()
        try:
            wait_sim(sim, lambda s: peek(sim, 1, BUS_WATCHDOG) == 255, "the watchdog trip", 5.0)
            assert peek(sim, 2, BUS_WATCHDOG) == 255
            time.sleep(max(0.0, t_stop + 0.3 - time.monotonic()))  # the stall: 300 ms, watchdog 100 ms
        finally:
            b.proc.send_signal(signal.SIGCONT)
        t_cont = time.monotonic()
        back = restarted_after(b, t_cont, "the restart from the present position")
        assert back.target[0] < 149.0  # the goto toward 150 was not resumed
        t_seen = b.wait_log("Bus Watchdog tripped", after=t_stop)
        b.wait_record(lambda r: True, "records after the restart", after=back.t + 0.3)
        held_after(b, back.t, back, "nothing moves after the restart until new input")
        assert peek(sim, 1, BUS_WATCHDOG) == 5 and peek(sim, 2, BUS_WATCHDOG) == 5  # 100 ms, on again
        b.arrive(-10.0, 0.0)
    finally:
        done = b.finish()
    bus = check_ran(done)
    assert (bus["watchdog_trips"], bus["reconnects"]) == (1, 0)
    targets_only(done.rows, [(0.0, 0.0), (150.0, 0.0), back.target, (-10.0, 0.0)])
    report(
        "watchdog",
        f"stopped {ms(t_cont - t_stop)} (watchdog 100 ms); SIGCONT -> restarted at the present position "
        f"{ms(back.t - t_cont)} (log {ms(t_seen - t_cont)})",
    )


def test_the_bus_vanishes_for_two_seconds(tmp_path: Path, sim: Sim) -> None:
    b = start_bridge(tmp_path, write_config(tmp_path, sim))
    try:
        moving(b, 120.0, 20.0)
        sim.ctl(cmd="vanish", seconds=2.0)
        t_gone = time.monotonic()
        down = b.wait_record(lambda r: r.raw["bus"] == "down", "bus down", after=t_gone)
        t_up = wait_sim(sim, lambda s: s["up"] and s["generation"] == 2, "the bus back")
        back = restarted_after(b, t_up, "the restart after the reconnect")
        assert back.target[0] < 119.0  # the goto toward 120 was not resumed
        b.wait_record(lambda r: True, "records after the reconnect", after=back.t + 0.3)
        held_after(b, back.t, back, "nothing moves after the reconnect until new input")
        b.arrive(0.0, 0.0)
    finally:
        done = b.finish()
    bus = check_ran(done)
    assert bus["reconnects"] == 1 and bus["setups"] == 2
    targets_only(done.rows, [(0.0, 0.0), (120.0, 0.0), back.target])
    report(
        "vanish 2 s",
        f"down seen {ms(down.t - t_gone)} after; the bus back after {ms(t_up - t_gone)} -> reconnected and "
        f"restarted {ms(back.t - t_up)} later ({bus['reconnect_attempts']} attempts, backoff 0.05 s doubling "
        "to 2 s)",
    )


def test_the_simulator_killed_and_restarted_on_the_same_path(tmp_path: Path) -> None:
    first = launch(tmp_path)
    second: Sim | None = None
    b = start_bridge(tmp_path, write_config(tmp_path, first))
    try:
        moving(b, 120.0, 20.0)
        first.kill()  # SIGKILL: the pty hangs up, a stale link stays at the path
        t_gone = time.monotonic()
        b.wait_record(lambda r: r.raw["bus"] == "down", "bus down", after=t_gone)
        time.sleep(max(0.0, t_gone + 2.0 - time.monotonic()))  # the outage: 2 s
        second = launch(tmp_path)  # factory-fresh servos, at tick 2048 (0 deg)
        t_up = time.monotonic()
        back = restarted_after(b, t_up, "the restart after the reconnect")
        assert near(back.target, (0.0, 0.0))  # where the new servos are, not where the old ones were
        b.wait_record(lambda r: True, "records after the reconnect", after=back.t + 0.3)
        held_after(b, back.t, back, "nothing moves after the reconnect until new input")
        assert peek(second, 1, RETURN_DELAY_TIME) == 0  # setup ran again on the new servos
        b.arrive(-15.0, 5.0)
    finally:
        done = b.finish()
        first.stop()
        if second is not None:
            second.stop()
    check_ran(done)
    assert done.summary is not None and done.summary["bus"]["reconnects"] == 1
    targets_only(done.rows, [(0.0, 0.0), (120.0, 0.0), (-15.0, 5.0)])
    report(
        "sim killed",
        f"restarted after {ms(t_up - t_gone)} (ready line) -> daemon reconnected, setup rerun, restarted "
        f"from the new present position {ms(back.t - t_up)} later",
    )


# -- the rig does not match, or is not all there ------------------------------------------------------


def run_once(tmp_path: Path, config: Path) -> tuple[subprocess.CompletedProcess[str], float]:
    t = time.monotonic()
    argv = [*BRIDGE, "run", "--config", str(config), "--hid", "path:/dev/none", "--no-socket"]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    return proc, time.monotonic() - t


def nothing_moved(sim: Sim, ids: tuple[int, ...] = (1, 2)) -> None:
    for i in ids:
        assert peek(sim, i, TORQUE_ENABLE) == 0
        assert peek(sim, i, RETURN_DELAY_TIME) == FACTORY_RDT  # nothing written


def test_baud_mismatch(tmp_path: Path) -> None:
    sim = launch(tmp_path, baud=57600)
    try:
        proc, took = run_once(tmp_path, write_config(tmp_path, sim))
        assert proc.returncode == 1
        assert proc.stderr.splitlines() == [
            f"bridge: error: joints[0] (pan): no reply from ID 1 at 1000000 bit/s on {sim.path} "
            "(`bridge scan --all-bauds` finds servos at another baud or ID)"
        ]
        assert sim_stats(sim)["replies"] == 0
        nothing_moved(sim)
    finally:
        sim.stop()
    report("baud mismatch", f"exit 1 with the one line after {took:.2f} s (Python start included)")


def test_a_configured_servo_missing_at_start(tmp_path: Path) -> None:
    sim = launch(tmp_path, ids="1")
    try:
        proc, took = run_once(tmp_path, write_config(tmp_path, sim))
        assert proc.returncode == 1
        assert proc.stderr.splitlines() == [
            f"bridge: error: joints[1] (tilt): no reply from ID 2 at 1000000 bit/s on {sim.path} "
            "(`bridge scan --all-bauds` finds servos at another baud or ID)"
        ]
        nothing_moved(sim, (1,))
    finally:
        sim.stop()
    report("servo missing", f"exit 1 with the one line after {took:.2f} s")


def test_the_wrong_model_at_an_id(tmp_path: Path) -> None:
    sim = launch(tmp_path, model_of=["2=XM430-W350"])
    try:
        proc, took = run_once(tmp_path, write_config(tmp_path, sim))
        assert proc.returncode == 2
        assert proc.stderr.splitlines() == [
            "bridge: error: joints[1].model (tilt): ID 2 is an XM430-W350 (model number 1020); the config "
            "says XL430-W250"
        ]
        nothing_moved(sim)
    finally:
        sim.stop()
    report("wrong model", f"exit 2 with the one line after {took:.2f} s; nothing written")


# -- the trackball -------------------------------------------------------------------------------------


def one_drag(dx: int, dy: int, start: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float]:
    """The rotation core's target (deg) after one arcball drag of (dx, dy) counts from the centre."""
    from bridge.control.kinematics import quat_from_joints

    c = Config().mapping.counts_per_unit
    q0 = quat_from_joints((math.radians(start[0]), math.radians(start[1]), 0.0))
    q = multiply(q0, camera_delta(arcball(project_sphere(0.0, 0.0), project_sphere(dx / c, -dy / c))))
    pan, tilt = pan_tilt_from_quat(q)
    return math.degrees(pan), math.degrees(tilt)


def test_malformed_and_short_hid_reports(tmp_path: Path, sim: Sim, umockdev_run: str) -> None:
    # a Logitech receiver (report ID 2, 8 bytes): good reports, a short one (zero-filled: dx 40), a report
    # ID the descriptor lacks (ignored), a long one (decoded from its 8 described bytes: dx 40), a 1-byte
    # one (zero-filled: no motion), and a good one; 100 ms apart, one drag
    script: list[dict[str, Any]] = [
        {"t": 0.0, "dx": 40},
        {"t": 0.1, "raw": "02 00 00 28"},
        {"t": 0.2, "raw": "07 01 02 03 04 05 06 07"},
        {"t": 0.3, "raw": "02 00 00 28 00 00 00 00 aa bb"},
        {"t": 0.4, "raw": "02"},
        {"t": 0.5, "dx": 40},
    ]
    testbed = build_testbed(
        tmp_path, DATA / "logitech_nano_receiver_c534_mouse.txt", script, start_delay_ms="2500"
    )
    want = one_drag(160, 0)
    b = start_bridge(tmp_path, write_config(tmp_path, sim), hid="1209:0001", testbed=testbed)
    try:
        t0 = time.monotonic()
        end = b.wait_record(lambda r: near(r.target, want, 1e-9), "the drag's end", timeout=20.0)
        b.wait_record(lambda r: near(r.present, want), "arrival", after=end.t)
    finally:
        done = b.finish()
    check_ran(done)
    assert any("sends 4-byte reports where its descriptor says 8" in line for line in done.log)
    last = done.rows[-1]
    assert near((last[1], last[2]), want, 1e-9)
    report(
        "malformed HID",
        f"each bad report ignored or zero-filled at once; the drag ended at the rotation core's answer "
        f"({end.t - t0:.2f} s after steering began, script included)",
    )


def test_trackball_unplugged_and_replugged(tmp_path: Path, sim: Sim) -> None:
    """In process (the fake hidraw backend can unplug and replug under a new node; umockdev cannot),
    on the real bus against the simulator: the drag stops when the ball goes, nothing moves while it is
    gone or after it is back until it moves again, and a new drag starts from where the gimbal is."""
    from bridge.cli.demo_scenario import SLIMBLADE_DESCRIPTOR
    from bridge.cli.run import run_daemon
    from bridge.daemon.build import DaemonParts
    from bridge.daemon.loop import Daemon, TickInfo
    from bridge.hid import fake

    # the Bus Watchdog at 500 ms: a loaded machine's stall must not restart the servos from where they
    # are (that moves the target, which this case asserts still); the watchdog's own cases are above
    cfg = load_config(write_config(tmp_path, sim, bus={"watchdog_ms": 500}))
    cfg = dataclasses.replace(cfg, socket=dataclasses.replace(cfg.socket, enabled=False))
    backend = fake.FakeHidBackend()
    spec = fake.FakeDeviceSpec(SLIMBLADE_DESCRIPTOR, 0x047D, 0x2041, product="SlimBlade Trackball")
    path = backend.add_device(spec)
    cond = threading.Condition()
    ticks: list[tuple[float, tuple[float, float], tuple[float, float], bool]] = []
    daemons: list[Daemon] = []
    out: dict[str, Any] = {}

    def observe(info: TickInfo) -> None:
        s = info.state
        deg = (math.degrees(s.target[0]), math.degrees(s.target[1]))
        cmd = (math.degrees(s.command[0]), math.degrees(s.command[1]))
        with cond:
            ticks.append((info.t, deg, cmd, s.input_ok))
            cond.notify_all()

    def wait_tick(pred: Callable[[tuple[float, tuple[float, float], tuple[float, float], bool]], bool],
                  what: str, after: float = -math.inf, timeout: float = 10.0) -> Any:  # fmt: skip
        deadline = time.monotonic() + timeout
        with cond:
            while True:
                got = next((tk for tk in ticks if tk[0] > after and pred(tk)), None)
                if got is not None:
                    return got
                assert time.monotonic() < deadline, f"timed out waiting for {what}"
                cond.wait(0.5)

    def drag(node: bytes, dx: int, n: int) -> None:
        for _ in range(n):
            backend.push(node, bytes([0, dx & 0xFF, 0, 0, 0]))
            time.sleep(0.01)  # a report every 10 ms, as a ball rolled steadily

    def script() -> None:
        try:
            wait_tick(lambda tk: True, "the first tick")
            drag(path, 20, 15)  # rolling right, and unplugged mid-roll (no release, no idle end)
            moving = wait_tick(lambda tk: tk[1][0] < -1.0, "the drag")
            backend.unplug(path)
            t_unplug = time.monotonic()
            lost = wait_tick(lambda tk: not tk[3], "input lost", after=t_unplug - 0.05)
            gone = wait_tick(lambda tk: True, "ticks while it is gone", after=lost[0] + 0.3)
            new = backend.replug(path)
            t_replug = time.monotonic()
            resumed = wait_tick(lambda tk: tk[3], "input resumed", after=t_replug)
            quiet = wait_tick(lambda tk: True, "ticks after the replug", after=resumed[0] + 0.3)
            with cond:
                since = [tk for tk in ticks if tk[0] >= lost[0]]
            t_drag = time.monotonic()
            drag(new, -20, 10)
            steer = wait_tick(lambda tk: tk[1] != lost[1], "steering on the new node", after=t_drag)
            out.update(moving=moving, lost=lost, gone=gone, resumed=resumed, quiet=quiet, since=since,
                       steer=steer, t_unplug=t_unplug, t_replug=t_replug, t_drag=t_drag, new=new)  # fmt: skip
        finally:
            with cond:
                while not daemons:
                    cond.wait(0.1)
            daemons[0].request_stop("test")

    def capture(parts: DaemonParts) -> None:
        with cond:
            daemons.append(parts.daemon)
            cond.notify_all()

    th = threading.Thread(target=script, daemon=True)
    th.start()
    code = run_daemon(
        cfg, hid="047d:2041", duration=30.0,
        telemetry=tmp_path / "tel.csv", summary=tmp_path / "summary.json", hid_backend=backend,
        on_built=capture, tick_observers=[observe],
    )  # fmt: skip
    th.join(10.0)
    assert code == 0 and "steer" in out, out
    lost, since = out["lost"], out["since"]
    # from the loss to the new drag, the target never moved: no drag continued, nothing stale replayed
    assert all(tk[1] == lost[1] for tk in since), [tk for tk in since if tk[1] != lost[1]][:3]
    # and the command came to rest on it (braking within the acceleration bound)
    assert near(out["quiet"][2], lost[1], 1e-6)
    assert out["new"] != path
    assert out["steer"][1][0] > lost[1][0]  # the new drag (left) starts from where the gimbal is
    summary = json.loads((tmp_path / "summary.json").read_text())
    Finished(0, [], summary, telemetry_rows(tmp_path / "tel.csv")).check_limits()
    report(
        "trackball unplug",
        f"unplug -> input lost {ms(lost[0] - out['t_unplug'])}; replug (new node {out['new'].decode()}) -> "
        f"resumed {ms(out['resumed'][0] - out['t_replug'])} (rescan backoff 0.1 s doubling); first new "
        f"report -> target moving {ms(out['steer'][0] - out['t_drag'])}",
    )
