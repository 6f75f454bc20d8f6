"""Axis devices STEERING the daemon through the REAL hidraw path: cython-hidapi's ``hidraw`` module under
umockdev-run reads a SpaceNavigator (046d:c626, its two report halves), a DualShock 4 (054c:05c4) and a
change-only joystick (WingMan Force 3D, 046d:c283) with their real descriptors; three daemons (the real
builder, the reader thread, the loop on the real clock, the fake servo bus) steer from them at once.

Reports are laid out by firmware-sim's hid-tools encoder with each device's own timing (the scenarios'
styles: alternate halves every 8 ms while deflected, every 4 ms, only on change). The rates are exact
numbers (they come from the deflections), so signs, dead zone and expo are asserted exactly; times on the
real clock only within generous bounds (the exact integral is tests/daemon/test_axis_devices.py's).
Checked: twist clockwise pans right, front down tilts down, the slide in the other half changes nothing,
stick right pans right and up tilts up, dead zone, expo, no drift after release, the deadman of a
SpaceNavigator that stops reporting while deflected, a change-only joystick held still that keeps
turning, and unplug (rates zero, the input lost, the target held).
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
import textwrap
from typing import Any

import pytest
from firmware_sim.trackball.axis_encoder import AxisReportEncoder, AxisStep
from firmware_sim.trackball.scenarios import SCENARIOS, Keyframe
from firmware_sim.trackball.umockdev_fixture import (
    FixtureDevice,
    TimedReport,
    umockdev_run_argv,
    write_fixture,
)

SN, DS4, JOY = SCENARIOS["spacemouse"], SCENARIOS["gamepad"], SCENARIOS["joystick"]
MAX = math.radians(90.0)
KF = Keyframe
START_DELAY_MS = 2500  # the daemons are up before the first report (the script clock starts with the program)
# Every motion's first deflected report is due 0.01 s into it (the body finds the script's clock from it).


def shaped(d: float, zone: float = 0.1, e: float = 0.3) -> float:
    """The issue's shaping, written out: dead zone, rescaled to reach 1, then (1 - e) u + e u^3."""
    if abs(d) <= zone:
        return 0.0
    u = math.copysign((abs(d) - zone) / (1.0 - zone), d)
    return (1.0 - e) * u + e * u**3


def sn_reports() -> list[TimedReport]:
    """Twist clockwise half way (+Rz 0.5) with a slide right in the other half; release; the front
    pushed down (-Rx, full); release; then the cap twisted and the device falls SILENT while deflected."""
    motion = SN.with_keyframes([
        KF(0.0), KF(0.01, {"rz": 0.5}), KF(0.2, {"rz": 0.5}), KF(0.21, {"rz": 0.5, "x": 0.8}),
        KF(0.6, {"rz": 0.5, "x": 0.8}), KF(0.61), KF(1.2), KF(1.21, {"rx": -1.0}), KF(1.6, {"rx": -1.0}),
        KF(1.61), KF(2.2),
    ]).reports()  # fmt: skip
    enc = AxisReportEncoder(SN.descriptor)
    stall = [  # (the real one would send these every 8 ms while the cap is off centre; a fault: it stops)
        TimedReport(2.5, enc.encode(AxisStep(raw={"rz": 350}), 2)),
        TimedReport(2.508, enc.encode(AxisStep(), 1)),
    ]
    return [*motion, *stall]


def ds4_reports() -> list[TimedReport]:
    """Every 4 ms: stick right (full), rest, up (full), in the dead zone, expo; then right again (the
    test unplugs it at 3.9 s, while deflected)."""
    return DS4.with_keyframes([
        KF(0.0), KF(0.01, {"x": 1.0}), KF(0.5, {"x": 1.0}), KF(0.51), KF(1.0), KF(1.01, {"y": -1.0}),
        KF(1.5, {"y": -1.0}), KF(1.51), KF(1.8), KF(1.81, {"x": -0.09}), KF(2.3, {"x": -0.09}),
        KF(2.31, {"x": 0.6}), KF(2.8, {"x": 0.6}), KF(2.81), KF(3.1), KF(3.11, {"x": 1.0}),
        KF(4.5, {"x": 1.0}),
    ]).reports()  # fmt: skip


def joy_reports() -> list[TimedReport]:
    """Only on change: full right, HELD STILL 1.2 s (no report), released; forward (up) held; the test
    unplugs it at 3.0 s, while deflected."""
    return JOY.with_keyframes([
        KF(0.0), KF(0.01, {"x": 1.0}), KF(1.2, {"x": 1.0}), KF(1.21), KF(1.8), KF(1.81, {"y": -1.0}),
        KF(3.5, {"y": -1.0}),
    ]).reports()  # fmt: skip


BODY = """
import contextlib, json, math, sys, threading, time
from bridge.clock import SystemClock
from bridge.config import Config
from bridge.control.events import Deflection
from bridge.daemon.build import build_daemon
from bridge.daemon.prepare import InlinePreparer
from bridge.servo.fake import FakeServoBus
from firmware_sim.trackball.unplug import unplug_in_testbed

# The testbed's script clock starts with this program, before Python is up: its zero is found from the
# first report, due at FIRST s on every device (each device's script is timed from the same start).
FIRST = %(first)r
zero = []
started = threading.Event()
devices = {"sn": "usage:multi-axis", "ds4": "054c:05c4", "joy": "046d:c283"}
unplug_at = {"ds4": 3.9, "joy": 3.0}
raw = {name: [] for name in devices}
stack = contextlib.ExitStack()
runs = []
for name, sel in devices.items():
    cfg = Config()
    clock = SystemClock()
    def observe(info, rows=raw[name]):
        d = [e for e in info.events if isinstance(e, Deflection)]
        if d and not started.is_set() and any(d[-1].stick):
            zero.append(d[-1].t_report - FIRST)
            started.set()
        rows.append([info.t, list(info.state.target), list(info.state.rate), info.state.input_ok,
                     d[-1].t_report if d else None, list(d[-1].stick) if d else None])
    bus = FakeServoBus(cfg.joints, clock, start=(0.0, 0.0))
    parts = build_daemon(stack, cfg, hid=sel, clock=clock, bus=bus, preparer=InlinePreparer(),
                         observers=[observe])
    parts.start()
    th = threading.Thread(target=parts.daemon.run, kwargs={"duration": 60.0}, daemon=True)
    th.start()
    runs.append((name, parts, th))
nodes = {name: parts.source.device.path_str for name, parts, _ in runs}
assert started.wait(30.0), "no report came"
t0 = zero[0]
done = set()
while time.monotonic() - t0 < 4.8:
    now = time.monotonic() - t0
    for name, at in unplug_at.items():
        if name not in done and now >= at:
            done.add(name)
            unplug_in_testbed(nodes[name])
    time.sleep(0.002)
for name, parts, th in runs:
    parts.daemon.request_stop("test")
    th.join(10.0)
stack.close()
out = {name: [[r[0] - t0, r[1], r[2], r[3], None if r[4] is None else r[4] - t0, r[5]] for r in rows]
       for name, rows in raw.items()}
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, umockdev_run: str) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("axis-steering")
    devices = [
        FixtureDevice(SN.descriptor, 0x046D, 0xC626, "SpaceNavigator", "3Dconnexion", minor=1,
                      reports=sn_reports()),
        FixtureDevice(DS4.descriptor, 0x054C, 0x05C4, "Wireless Controller", "Sony", minor=2,
                      reports=ds4_reports()),
        FixtureDevice(JOY.descriptor, 0x046D, 0xC283, "WingMan Force 3D", "Logitech", minor=3,
                      reports=joy_reports()),
    ]  # fmt: skip
    write_fixture(tmp / "fx", devices, start_delay_ms=START_DELAY_MS, min_gap_ms=1)
    script = tmp / "body.py"
    script.write_text(textwrap.dedent(BODY % {"first": 0.01}))
    proc = subprocess.run(
        umockdev_run_argv(tmp / "fx", [sys.executable, str(script)]),
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


Row = list[Any]  # [t, target, rate, input_ok, t_report of the last Deflection, its stick]
ZERO = (0.0, 0.0, 0.0)


def plateaus(rows: list[Row], min_s: float = 0.15) -> list[tuple[tuple[float, ...], list[Row]]]:
    """The runs of ticks with one rate lasting at least ``min_s`` (the ramps between are left out), in
    order: what the device commanded, phase by phase, whatever the playback's timing on a loaded machine."""
    out: list[tuple[tuple[float, ...], list[Row]]] = []
    run: list[Row] = []
    for r in rows:
        if run and (tuple(r[2]), r[3]) != (tuple(run[0][2]), run[0][3]):
            if run[-1][0] - run[0][0] >= min_s:
                out.append((tuple(run[0][2]), run))
            run = []
        run.append(r)
    if run and run[-1][0] - run[0][0] >= min_s:
        out.append((tuple(run[0][2]), run))
    return out


def still(rows: list[Row]) -> bool:
    """The target did not move over these ticks (no drift)."""
    return len({tuple(r[1]) for r in rows}) == 1


def sticks(rows: list[Row]) -> set[tuple[float, ...]]:
    return {tuple(r[5]) for r in rows if r[5] is not None}


def test_spacenavigator_signs_both_halves_no_drift_and_the_deadman(run: dict[str, Any]) -> None:
    rows = [r for r in run["sn"] if r[0] > -0.05]
    phases = plateaus(rows)
    assert [p[0] for p in phases] == [
        (-MAX * shaped(0.5), 0.0, 0.0),  # twisted clockwise seen from above (+Rz): pans RIGHT
        ZERO,
        (0.0, -MAX, 0.0),  # the front pushed down (-Rx): tilts DOWN
        ZERO,
        (-MAX, 0.0, 0.0),  # twisted, then silent while deflected
        ZERO,  # the deadman
    ]
    twist = phases[0][1]
    assert {s for s in sticks(twist)} == {(-0.5, 0.0, 0.0)}  # report 1's slide (X 0.8) changed nothing
    pans = [r[1][0] for r in twist]
    assert all(b < a for a, b in itertools.pairwise(pans)) and all(r[1][1] == 0.0 for r in twist)
    for rate, ph in phases:
        if rate == ZERO:
            assert still(ph)  # released (three zero pairs, then nothing): no drift
    assert phases[3][1][-1][1][1] < -math.radians(15.0)
    stall = phases[4][1]
    t_report = max(r[4] for r in stall if r[4] is not None)  # the last report (then silence)
    stopped_at = phases[5][1][0][0]
    assert 0.15 <= stopped_at - t_report <= 0.4  # mapping.axis_timeout_s (0.2 s) after its last report


def test_dualshock4_signs_dead_zone_expo_no_drift_and_unplug(run: dict[str, Any]) -> None:
    rows = [r for r in run["ds4"] if r[0] > -0.05]
    phases = plateaus(rows)
    d = (round(127.5 + 0.6 * 127.5) - 127.5) / 127.5  # the encoder rounds 0.6 of full to a raw value
    assert [(p[0], p[1][0][3]) for p in phases] == [
        ((-MAX, 0.0, 0.0), True),  # stick right: pans RIGHT
        (ZERO, True),  # at rest (128 is not exactly centred): no drift
        ((0.0, MAX, 0.0), True),  # pushed up (HID Y 0): tilts UP
        (ZERO, True),  # at rest, then 0.09 of full: inside the dead zone
        ((-MAX * shaped(d), 0.0, 0.0), True),  # expo
        (ZERO, True),
        ((-MAX, 0.0, 0.0), True),
        (ZERO, False),  # unplugged while deflected: stopped, the input lost, held there
    ]
    for rate, ph in phases:
        if rate == ZERO:
            assert still(ph)
    dead = phases[3][1]
    assert any(abs(s[0] - 0.09) < 0.005 for s in sticks(dead))  # deflected 0.09 left of centre there


def test_a_change_only_joystick_held_still_keeps_turning_and_unplug(run: dict[str, Any]) -> None:
    rows = [r for r in run["joy"] if r[0] > -0.05]
    phases = plateaus(rows)
    assert [(p[0], p[1][0][3]) for p in phases] == [
        ((-MAX, 0.0, 0.0), True),  # one report, then held still 1.2 s without a report: still turning
        (ZERO, True),
        ((0.0, MAX, 0.0), True),  # forward, held still: tilts up all along
        (ZERO, False),  # unplugged while deflected
    ]
    held = phases[0][1]
    assert held[-1][0] - held[0][0] > 1.0
    assert len({r[4] for r in held if r[4] is not None}) == 1  # one report: the rest were re-assertions
    pans = [r[1][0] for r in held]
    assert pans[-1] - pans[0] == pytest.approx(-MAX * (held[-1][0] - held[0][0]), abs=math.radians(2.0))
    assert still(phases[1][1]) and still(phases[3][1])
