"""The REAL hidraw path with axis devices: cython-hidapi's ``hidraw`` module under umockdev-run reading a
SpaceNavigator (046d:c626, split reports), a DualShock 4 (054c:05c4) and a joystick that reports only on
change (Logitech WingMan Force 3D, 046d:c283), with their real report descriptors.

Reports are laid out by firmware-sim's hid-tools encoder (independent of the bridge's parser); the test
body runs under ``umockdev-run`` and prints JSON. It checks the deflections, the rates' signs, the dead
zone and expo, no drift after release, both halves of the split-report device, and the unplug (done
inside the testbed: the open node hangs up and leaves sysfs, as on a real unplug).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
from firmware_sim.trackball.axis_encoder import AxisReportEncoder, AxisStep
from firmware_sim.trackball.scenarios import SCENARIOS
from firmware_sim.trackball.umockdev_fixture import (
    FixtureDevice,
    TimedReport,
    umockdev_run_argv,
    write_fixture,
)

SN = SCENARIOS["spacemouse"]
DS4 = SCENARIOS["gamepad"]
JOY = SCENARIOS["joystick"]
MAX = math.radians(90.0)
DEADZONE, EXPO = 0.1, 0.3


def shaped(d: float) -> float:
    """The issue's shaping, written out here: dead zone, rescale, then (1 - e) u + e u^3."""
    if abs(d) <= DEADZONE:
        return 0.0
    u = math.copysign((abs(d) - DEADZONE) / (1 - DEADZONE), d)
    return (1 - EXPO) * u + EXPO * u**3


def sn_reports() -> list[TimedReport]:
    enc = AxisReportEncoder(SN.descriptor)
    steps = [  # (t, report ID, state): the cap twisted, then tilted, as the real one sends it
        (0.000, 1, AxisStep()),
        (0.008, 2, AxisStep(raw={"rz": 175})),  # twist clockwise, half way
        (0.016, 1, AxisStep(raw={"x": 350, "rz": 175})),  # slid right: report 1 leaves Rz alone
        (0.024, 2, AxisStep(raw={"rx": -350, "rz": 0})),  # front pushed down, twist released
        (0.032, 3, AxisStep(buttons=0b01)),
        (0.040, 1, AxisStep()),
        (0.048, 2, AxisStep(raw={"rx": -20, "ry": 30})),  # nearly at rest: inside the dead zone
        (0.056, 3, AxisStep()),
        (0.064, 1, AxisStep()),
        (0.072, 2, AxisStep()),
    ]
    return [TimedReport(t, enc.encode(s, rid)) for t, rid, s in steps]


def ds4_reports() -> list[TimedReport]:
    enc = AxisReportEncoder(DS4.descriptor)
    rest = {"x": 128, "y": 128, "z": 128, "rz": 128}
    steps = [
        AxisStep(raw=rest),
        AxisStep(raw={**rest, "x": 255, "y": 0}),  # right and up
        AxisStep(raw={**rest, "x": 140}),  # 12.5 / 127.5 = 0.098: inside the dead zone
        AxisStep(raw={**rest, "x": 200, "y": 64}),  # expo
        AxisStep(raw=rest, hat=1, buttons=0b10),  # hat up, cross
        AxisStep(raw=rest, hat=0, buttons=0),
        AxisStep(raw={**rest, "z": 255, "rz": 0}),  # the right stick: steers nothing
        AxisStep(raw=rest),
    ]
    return [TimedReport(0.004 * i, enc.encode(s, 1)) for i, s in enumerate(steps)]


def joy_reports() -> list[TimedReport]:
    enc = AxisReportEncoder(JOY.descriptor)
    return [
        # full right with the trigger (button 1) held; 1 s later the stick released, the trigger still held
        TimedReport(0.0, enc.encode(AxisStep(raw={"x": 255, "y": 128, "rz": 128}, buttons=1), None)),
        TimedReport(1.0, enc.encode(AxisStep(raw={"x": 128, "y": 128, "rz": 128}, buttons=1), None)),
    ]


BODY = """
import json, math, sys, time
from bridge.hid.axes import AxisShaping, axis_rates
from bridge.hid.axis_decode import AxisState
from bridge.hid.select import parse_selector
from bridge.hid.source import HidrawSource
from firmware_sim.trackball.unplug import unplug_in_testbed

expect = {"usage:multi-axis": %(sn)d, "054c:05c4": %(ds4)d, "joystick": %(joy)d}
sources = {sel: HidrawSource(parse_selector(sel)) for sel in expect}
out = {}
for sel, src in sources.items():
    src.open()
    out[sel] = {"node": src.device.path_str, "kind": src.kind.value, "batches": [], "events": []}
replay = {sel: AxisState(src.axis_layout) for sel, src in sources.items()}
shaping, top = AxisShaping(%(dz)r, %(expo)r), math.radians(90.0)
t0 = time.monotonic()
seen = dict.fromkeys(expect, 0)

def take(sel, b):
    rec = out[sel]
    state = replay[sel]
    for ev in b.axis_events:
        state.apply(ev)
        r = axis_rates(sources[sel].kind, state.axes, top, shaping)
        rec["events"].append({"rid": ev.report_id, "d": dict(ev.deflections), "axes": dict(state.axes),
                              "hat": state.hat, "buttons": state.buttons, "rates": [r.pan, r.tilt, r.roll]})
    seen[sel] += b.reports
    if b.reports or b.lost or b.pressed or b.released:
        rec["batches"].append({"t": time.monotonic() - t0, "n": b.reports, "axes": b.axes, "hat": b.hat,
                               "hat_changes": list(b.hat_changes), "buttons": b.buttons, "pressed": b.pressed,
                               "released": b.released, "lost": b.lost, "connected": b.connected})
    assert b.axes == state.axes or b.lost, (b.axes, state.axes)  # the batch carries the replayed state

idle = []  # the joystick held still: batches with no report
while time.monotonic() - t0 < 8.0 and any(seen[s] < n for s, n in expect.items()):
    for sel, src in sources.items():
        src.wait(0.01)
        b = src.drain()
        take(sel, b)
        if sel == "joystick" and seen[sel] == 1 and b.reports == 0:
            idle.append([time.monotonic() - t0, b.axes["x"], axis_rates(src.kind, b.axes, top, shaping).pan])
out["joystick"]["idle"] = idle
for sel, src in sources.items():
    out[sel]["hung_up"] = unplug_in_testbed(src.device.path_str)
    lost = src.drain()
    out[sel]["lost"] = [lost.lost, lost.connected, lost.axes, lost.hat, lost.released, lost.buttons]
    later = src.drain()
    out[sel]["after"] = [later.lost, later.connected, later.axes, src.candidates() == []]
    src.close()
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def testbed(tmp_path_factory: pytest.TempPathFactory, umockdev_run: str) -> Path:
    tmp = tmp_path_factory.mktemp("axes")
    devices = [
        FixtureDevice(SN.descriptor, 0x046D, 0xC626, "SpaceNavigator", "3Dconnexion", minor=1,
                      reports=sn_reports()),
        FixtureDevice(DS4.descriptor, 0x054C, 0x05C4, "Wireless Controller", "Sony", minor=2,
                      reports=ds4_reports()),
        FixtureDevice(JOY.descriptor, 0x046D, 0xC283, "WingMan Force 3D", "Logitech", minor=3,
                      reports=joy_reports()),
    ]  # fmt: skip
    write_fixture(tmp / "fx", devices, start_delay_ms=400, min_gap_ms=1)
    return tmp / "fx"


@pytest.fixture(scope="module")
def run(testbed: Path) -> dict[str, Any]:
    counts = {"sn": len(sn_reports()), "ds4": len(ds4_reports()), "joy": len(joy_reports())}
    body = BODY % {**counts, "dz": DEADZONE, "expo": EXPO}
    script = testbed.parent / "body.py"
    script.write_text(textwrap.dedent(body))
    proc = subprocess.run(
        umockdev_run_argv(testbed, [sys.executable, str(script)]),
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def test_each_device_is_found_by_its_selector_with_its_kind(run: dict[str, Any]) -> None:
    assert (run["usage:multi-axis"]["node"], run["usage:multi-axis"]["kind"]) == (
        "/dev/hidraw1",
        "multi-axis",
    )
    assert (run["054c:05c4"]["node"], run["054c:05c4"]["kind"]) == ("/dev/hidraw2", "gamepad")
    assert (run["joystick"]["node"], run["joystick"]["kind"]) == ("/dev/hidraw3", "joystick")


def test_spacenavigator_both_halves_and_signs(run: dict[str, Any]) -> None:
    ev = run["usage:multi-axis"]["events"]
    assert [e["rid"] for e in ev] == [1, 2, 1, 2, 3, 1, 2, 3, 1, 2]
    assert ev[1]["d"] == {"rx": 0.0, "ry": 0.0, "rz": 0.5}
    assert ev[1]["rates"] == [-MAX * shaped(0.5), 0.0, 0.0]  # twisted clockwise: pans right (pan + is left)
    assert ev[2]["d"] == {"x": 1.0, "y": 0.0, "z": 0.0}
    assert ev[2]["axes"] == {"x": 1.0, "y": 0.0, "z": 0.0, "rx": 0.0, "ry": 0.0, "rz": 0.5}  # Rz kept
    assert ev[2]["rates"] == ev[1]["rates"]  # the slide steers nothing
    assert ev[3]["rates"] == [0.0, -MAX, 0.0]  # the front pushed down: tilts down, full rate
    assert ev[4]["buttons"] == 1 and ev[4]["axes"]["rx"] == -1.0  # the button report moves no axis
    assert ev[6]["axes"]["ry"] == 30 / 350 and ev[6]["rates"] == [0.0, 0.0, 0.0]  # dead zone: no roll
    assert ev[-1]["axes"] == dict.fromkeys(("x", "y", "z", "rx", "ry", "rz"), 0.0)
    assert ev[-1]["rates"] == [0.0, 0.0, 0.0] and ev[-1]["buttons"] == 0  # released: no drift


def test_dualshock4_deflections_dead_zone_expo_hat_buttons(run: dict[str, Any]) -> None:
    ev = run["054c:05c4"]["events"]
    assert len(ev) == 8 and all(e["rid"] == 1 for e in ev)
    assert ev[0]["axes"]["x"] == 0.5 / 127.5 and ev[0]["rates"] == [0.0, 0.0, 0.0]  # 128: at rest, no drift
    assert ev[1]["rates"] == [-MAX, MAX, 0.0]  # right: pans right; up (Y 0): tilts up
    assert ev[2]["axes"]["x"] == 12.5 / 127.5 and ev[2]["rates"][0] == 0.0  # inside the dead zone
    d = 72.5 / 127.5
    assert ev[3]["axes"]["x"] == d
    assert ev[3]["rates"][0] == pytest.approx(-MAX * shaped(d), rel=1e-12)
    assert ev[3]["rates"][1] == pytest.approx(-MAX * shaped(-63.5 / 127.5), rel=1e-12)
    assert (ev[4]["hat"], ev[4]["buttons"], ev[5]["hat"], ev[5]["buttons"]) == (1, 0b10, 0, 0)
    assert ev[6]["axes"]["z"] == 1.0 and ev[6]["axes"]["rz"] == -1.0 and ev[6]["rates"] == [0.0, 0.0, 0.0]
    assert ev[7]["rates"] == [0.0, 0.0, 0.0]
    hats = [h for b in run["054c:05c4"]["batches"] for h in b["hat_changes"]]
    assert hats == [1, 0]  # the hat's tap is seen, whatever the batching


def test_change_only_joystick_holds_its_deflection(run: dict[str, Any]) -> None:
    ev = run["joystick"]["events"]
    assert [e["axes"]["x"] for e in ev] == [1.0, 0.5 / 127.5]
    assert ev[0]["rates"] == [-MAX, 0.0, 0.0] and ev[1]["rates"] == [0.0, 0.0, 0.0]
    idle = run["joystick"]["idle"]
    assert len(idle) >= 10  # about a second of polls with no report
    assert {(x, pan) for _t, x, pan in idle} == {(1.0, -MAX)}  # still full right, still panning right
    # the recording holds it still for about a second; a loaded machine reads its first report late,
    # which shortens the silence seen (a loaded CI run saw 0.48 s)
    assert idle[-1][0] - idle[0][0] > 0.2


@pytest.mark.parametrize("sel", ["usage:multi-axis", "054c:05c4", "joystick"])
def test_unplug_is_lost_with_every_axis_centred(run: dict[str, Any], sel: str) -> None:
    rec = run[sel]
    assert rec["hung_up"] == 1
    lost, connected, axes, hat, _released, buttons = rec["lost"]
    assert (lost, connected, buttons) == (True, False, 0)
    assert set(axes.values()) == {0.0}
    assert hat in (None, 0)
    later_lost, later_connected, later_axes, gone = rec["after"]
    assert (later_lost, later_connected, gone) == (False, False, True)
    assert set(later_axes.values()) == {0.0}


def test_a_button_held_at_the_unplug_is_released(run: dict[str, Any]) -> None:
    assert run["joystick"]["events"][-1]["buttons"] == 1  # the trigger held until the end
    assert (run["joystick"]["lost"][4], run["joystick"]["lost"][5]) == (1, 0)  # released, none held
    assert run["usage:multi-axis"]["lost"][4] == 0  # its button was released before: nothing to release


def test_bridge_devices_lists_kinds_axes_and_ranges_from_sysfs(testbed: Path) -> None:
    argv = umockdev_run_argv(testbed, [sys.executable, "-m", "bridge", "devices"])
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[:7] == [
        "HID pointing devices:",
        "  /dev/hidraw1  046d:c626  3Dconnexion SpaceNavigator  usage 0x01:0x08 multi-axis  interface 0",
        "    axes x y z -350..350 (report 1), rx ry rz -350..350 (report 2); buttons 1-2",
        "  /dev/hidraw2  054c:05c4  Sony Wireless Controller  usage 0x01:0x05 gamepad  interface 0",
        "    axes x y z rz rx ry 0..255 (report 1); hat 0..7; buttons 1-14",
        "  /dev/hidraw3  046d:c283  Logitech WingMan Force 3D  usage 0x01:0x04 joystick  interface 0",
        "    axes x y rz slider 0..255; hat 0..7; buttons 1-7",
    ]
