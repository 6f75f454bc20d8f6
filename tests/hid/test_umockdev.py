"""The REAL hidraw path: cython-hidapi's ``hidraw`` module under umockdev-run, reading simulated trackballs.

The testbed is written by firmware-sim (reports laid out by hid-tools, independent of bridge's parser);
the test body runs as a subprocess under ``umockdev-run`` so its LD_PRELOAD applies, and prints JSON.
Skipped only when umockdev is missing outside CI; under CI (``CI`` set) a missing umockdev fails.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
from firmware_sim.trackball.encoder import MotionStep, ReportEncoder
from firmware_sim.trackball.umockdev_fixture import (
    FixtureDevice,
    TimedReport,
    umockdev_run_argv,
    write_fixture,
)

SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
NANO = bytes.fromhex(
    "05010902a10185020901a1000509190129101500250195107501810205011601f826ff07750c95020930093181061581"
    "257f7508950109388106050c0a380295018106c0c0"
)


def run_under_umockdev(fixture_dir: Path, body: str, tmp_path: Path) -> Any:
    script = tmp_path / "body.py"
    script.write_text(textwrap.dedent(body))
    argv = umockdev_run_argv(fixture_dir, [sys.executable, str(script)])
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def steps_to_reports(encoder: ReportEncoder, steps: list[MotionStep], gap: float) -> list[TimedReport]:
    return [TimedReport(i * gap, encoder.encode(s)) for i, s in enumerate(steps)]


SLIM_STEPS = [
    MotionStep(dx=5, dy=-3),
    MotionStep(dx=-127, dy=127, wheel=-1, buttons=0b01),
    MotionStep(dx=32, dy=94, buttons=0b11),  # 0x20 (space) and 0x5e ('^') bytes: umockdev escaping
    MotionStep(dx=10, dy=0, usages={0xFF000001: 1}),  # SlimBlade top-left: vendor page, button 3 by quirk
    MotionStep(),
]
NANO_STEPS = [
    MotionStep(dx=-2047, dy=2047, wheel=1, hwheel=-2, buttons=1 << 15),
    MotionStep(dx=-1, dy=-300),
    MotionStep(dx=1000, dy=0, buttons=0b100),
]


@pytest.fixture
def testbed(tmp_path: Path, umockdev_run: str) -> Path:
    slim = ReportEncoder(SLIMBLADE)
    nano = ReportEncoder(NANO)
    devices = [
        FixtureDevice(SLIMBLADE, 0x047D, 0x2041, "SlimBlade Trackball", "Kensington", "KS-1", 0, minor=4,
                      reports=steps_to_reports(slim, SLIM_STEPS, 0.02)),
        FixtureDevice(NANO, 0x046D, 0xC534, "USB Receiver", "Logitech", "", 1, minor=7,
                      reports=steps_to_reports(nano, NANO_STEPS, 0.02)),
    ]  # fmt: skip
    out = tmp_path / "fixture"
    write_fixture(out, devices, start_delay_ms=300)
    return out


def test_enumerate_and_select(testbed: Path, tmp_path: Path) -> None:
    got = run_under_umockdev(
        testbed,
        """
        import json, hidraw
        from bridge.hid.select import devices_from_enumerate, parse_selector, select_devices
        from bridge.hid.source import HidrawSource
        devs = devices_from_enumerate(hidraw.enumerate())
        out = {"enumerate": sorted([d.path_str, d.vid_pid, d.manufacturer, d.product, d.serial, d.usage_page,
                                    d.usage, d.interface] for d in devs)}
        sels = ("047d:2041", "serial:KS-1", "name:receiver", "mouse", "path:/dev/hidraw7", "046d:c534:nope")
        for sel in sels:
            out[sel] = [d.path_str for d in select_devices(devs, parse_selector(sel))]
        src = HidrawSource(parse_selector("name:slimblade"))
        src.open()
        out["opened"] = src.device.path_str
        out["descriptor"] = src.descriptor.hex()
        out["quirks"] = list(src.layout.quirks)
        src.close()
        print(json.dumps(out))
        """,
        tmp_path,
    )
    assert got["enumerate"] == [
        ["/dev/hidraw4", "047d:2041", "Kensington", "SlimBlade Trackball", "KS-1", 1, 2, 0],
        ["/dev/hidraw7", "046d:c534", "Logitech", "USB Receiver", "", 1, 2, 1],
    ]
    assert got["047d:2041"] == ["/dev/hidraw4"]
    assert got["serial:KS-1"] == ["/dev/hidraw4"]
    assert got["name:receiver"] == ["/dev/hidraw7"]
    assert got["mouse"] == ["/dev/hidraw4", "/dev/hidraw7"]
    assert got["path:/dev/hidraw7"] == ["/dev/hidraw7"]
    assert got["046d:c534:nope"] == []
    assert got["opened"] == "/dev/hidraw4"
    assert got["descriptor"] == SLIMBLADE.hex()
    assert got["quirks"] == ["kensington-slimblade-vendor-buttons"]


READ_BODY = """
import json, sys, time
from bridge.hid.select import parse_selector
from bridge.hid.source import HidrawSource
src = HidrawSource(parse_selector(sys.argv[1] if len(sys.argv) > 1 else "{selector}"))
src.open()
events, reads = [], 0
deadline = time.monotonic() + 5.0
while len(events) < {count} and time.monotonic() < deadline:
    if src.wait(0.5):
        batch = src.drain()
        reads += 1
        events += [[e.report_id, e.dx, e.dy, e.wheel, e.hwheel, e.buttons] for e in batch.events]
src.close()
print(json.dumps({{"events": events, "batches": reads}}))
"""


def test_read_and_decode_every_report(testbed: Path, tmp_path: Path) -> None:
    got = run_under_umockdev(testbed, READ_BODY.format(selector="047d:2041", count=len(SLIM_STEPS)), tmp_path)
    assert got["events"] == [
        [None, 5, -3, 0, 0, 0],
        [None, -127, 127, -1, 0, 1],
        [None, 32, 94, 0, 0, 3],
        [None, 10, 0, 0, 0, 0b100],  # the vendor-page button decodes as button 3
        [None, 0, 0, 0, 0, 0],
    ]
    got = run_under_umockdev(testbed, READ_BODY.format(selector="046d:c534", count=len(NANO_STEPS)), tmp_path)
    assert got["events"] == [
        [2, -2047, 2047, 1, -2, 1 << 15],
        [2, -1, -300, 0, 0, 0],
        [2, 1000, 0, 0, 0, 0b100],
    ]


def test_drain_sums_reports_that_queued_up(tmp_path: Path, umockdev_run: str) -> None:
    """40 reports 2 ms apart arrive while the reader sleeps; one drain returns all of them, summed."""
    enc = ReportEncoder(NANO)
    steps = [MotionStep(dx=3, dy=-1, buttons=1 if 10 <= i < 20 else 0) for i in range(40)]
    dev = FixtureDevice(NANO, 0x046D, 0xC534, "USB Receiver", "Logitech", minor=0,
                        reports=steps_to_reports(enc, steps, 0.002))  # fmt: skip
    write_fixture(tmp_path / "fx", [dev], start_delay_ms=50)
    got = run_under_umockdev(
        tmp_path / "fx",
        """
        import json, time
        from bridge.hid.select import parse_selector
        from bridge.hid.source import HidrawSource
        src = HidrawSource(parse_selector("046d:c534"))
        src.open()
        time.sleep(0.6)  # the script ends at 50 + 39 * 2 ms: everything is queued
        b = src.drain()
        rest = src.drain()
        print(json.dumps([b.reports, b.dx, b.dy, b.buttons, b.pressed, b.released, rest.reports]))
        """,
        tmp_path,
    )
    assert got == [40, 120, -40, 0, 1, 1, 0]


def test_buttons_and_motion_in_separate_reports_through_real_hidraw(
    tmp_path: Path, umockdev_run: str
) -> None:
    """Xiaomi MI dongle: buttons in report 1, X/Y in report 2; motion reports do not release a button."""
    mi = (Path(__file__).resolve().parents[1] / "data" / "hid-descriptors").joinpath(
        "xiaomi_mi_dongle_wireless_mouse_2717_003b.txt"
    )
    from bridge.hid.descriptor_file import read_descriptor_file

    desc = read_descriptor_file(mi)
    reports = [
        TimedReport(0.000, bytes.fromhex("01 01 00 00")),  # button 1 down
        TimedReport(0.004, bytes.fromhex("02 05 e0 ff")),  # X +5, Y -2 (12-bit): nothing about buttons
        TimedReport(0.008, bytes.fromhex("02 03 00 00")),  # X +3
    ]
    dev = FixtureDevice(desc, 0x2717, 0x003B, "MI Wireless Mouse", "MI", minor=2, reports=reports)
    write_fixture(tmp_path / "fx", [dev], start_delay_ms=50)
    got = run_under_umockdev(
        tmp_path / "fx",
        """
        import json, time
        from bridge.hid.select import parse_selector
        from bridge.hid.source import HidrawSource
        src = HidrawSource(parse_selector("2717:003b"))
        src.open()
        time.sleep(0.4)
        b = src.drain()
        print(json.dumps([b.reports, b.dx, b.dy, b.buttons, b.pressed, b.released]))
        """,
        tmp_path,
    )
    assert got == [3, 8, -2, 1, 1, 0]  # button 1 still held after two motion-only reports
