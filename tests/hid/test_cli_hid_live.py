"""``bridge hid monitor`` and ``bridge hid record``: on the fake backend (fake clock: unplug/replug) and
on the real hidraw path under umockdev (record -> fixture -> replay round trip)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from firmware_sim.trackball.recording import load_recording
from firmware_sim.trackball.scenario import reports_from_recording
from firmware_sim.trackball.umockdev_fixture import FixtureDevice, umockdev_run_argv, write_fixture

from bridge.cli import hid_live, main
from bridge.hid.fake import FakeClock, FakeDeviceSpec, FakeHidBackend

NANO = bytes.fromhex(
    "05010902a10185020901a1000509190129101500250195107501810205011601f826ff07750c95020930093181061581"
    "257f7508950109388106050c0a380295018106c0c0"
)
HIDPP_SHORT = bytes.fromhex("0600ff0901a1018510750895060901810009019100c0")
DESC = NANO + HIDPP_SHORT


def nano(buttons: int = 0, dx: int = 0, dy: int = 0, wheel: int = 0, pan: int = 0) -> bytes:
    xy = (dx & 0xFFF) | ((dy & 0xFFF) << 12)
    return bytes(
        [2, buttons & 0xFF, buttons >> 8, xy & 0xFF, (xy >> 8) & 0xFF, xy >> 16, wheel & 0xFF, pan & 0xFF]
    )


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock(50.0)


@pytest.fixture
def backend(monkeypatch: pytest.MonkeyPatch, clock: FakeClock) -> FakeHidBackend:
    b = FakeHidBackend(clock)
    monkeypatch.setattr(hid_live, "_backend", lambda: b)
    monkeypatch.setattr(hid_live, "_clock", lambda: clock)
    return b


def spec() -> FakeDeviceSpec:
    return FakeDeviceSpec(DESC, 0x046D, 0xC534, "USB Receiver", "Logitech", "R1", interface=1)


def test_monitor_json_lines(backend: FakeHidBackend, capsys: pytest.CaptureFixture[str]) -> None:
    path = backend.add_device(spec())
    backend.schedule(path, 50.010, nano(dx=-2047, dy=5, buttons=0b101))
    backend.schedule(path, 50.020, bytes([0x10, 1, 2, 3, 4, 5, 6]))  # HID++: not a pointer report
    backend.schedule(path, 50.125, nano(wheel=-1, pan=2))
    assert main(["hid", "monitor", "--device", "046d:c534", "--json", "--count", "2"]) == 0
    out, err = capsys.readouterr()
    assert [json.loads(line) for line in out.splitlines()] == [
        {"t": 0.01, "report_id": 2, "dx": -2047, "dy": 5, "wheel": 0, "hwheel": 0, "buttons": [1, 3]},
        {"t": 0.125, "report_id": 2, "dx": 0, "dy": 0, "wheel": -1, "hwheel": 2, "buttons": []},
    ]
    assert err == "reading /dev/hidraw0 046d:c534 Logitech USB Receiver (Ctrl-C to stop)\n"
    assert backend.open_handles(path) == 0  # closed on exit


def test_monitor_text_with_unplug_and_replug(
    backend: FakeHidBackend, capsys: pytest.CaptureFixture[str]
) -> None:
    p0 = backend.add_device(spec())
    backend.schedule(p0, 50.1, nano(dx=3, dy=-4))
    backend.call_at(50.2, lambda: backend.unplug(p0))
    backend.call_at(50.5, lambda: backend.replug(p0))
    backend.call_at(50.9, lambda: backend.push(b"/dev/hidraw1", nano(dx=1, buttons=1)))
    assert main(["hid", "monitor", "--duration", "1.0"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "  0.100000  id=0x02  dx=     3 dy=    -4 wheel=   0 hwheel=   0  buttons=[]",
        "# input lost",
        "# input resumed: /dev/hidraw1",
        "  0.900000  id=0x02  dx=     1 dy=     0 wheel=   0 hwheel=   0  buttons=[1]",
    ]


def test_monitor_errors(backend: FakeHidBackend, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hid", "monitor", "--device", "047d:2041"]) == 1
    assert capsys.readouterr().err == (
        "bridge: error: no HID device matches 047d:2041 ('bridge devices' lists the connected ones)\n"
    )
    p0 = backend.add_device(spec())
    backend.deny_access(p0)
    monkey_exists = pytest.MonkeyPatch()
    monkey_exists.setattr("bridge.hid.source._default_exists", backend.exists)
    monkey_exists.setattr("bridge.hid.source._default_access", backend.access)
    try:
        assert main(["hid", "monitor"]) == 1
    finally:
        monkey_exists.undo()
    err = capsys.readouterr().err
    assert err.startswith("bridge: error: /dev/hidraw0 exists but cannot be opened for reading and writing")
    assert 'KERNEL=="hidraw*", ATTRS{idVendor}=="046d", ATTRS{idProduct}=="c534", TAG+="uaccess"' in err
    assert main(["hid", "monitor", "--device", "046d:zz"]) == 2
    assert capsys.readouterr().err == (
        "bridge: error: device selector '046d:zz': product ID 'zz' is not 1-4 hex digits\n"
    )
    assert main(["hid", "record", "x.hid", "--duration", "0"]) == 2
    assert capsys.readouterr().err == "bridge: error: --duration 0.0: must be > 0 seconds\n"


def test_record_writes_hid_recorder_format(
    backend: FakeHidBackend, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = backend.add_device(spec())
    reports = [(50.2, nano(dx=5, dy=-3)), (50.2125, bytes([0x10, 0xFF, 0, 0, 0, 0, 0x5E])),
               (51.5, nano(buttons=1, dx=-2047, dy=2047, wheel=1, pan=-1))]  # fmt: skip
    for t, r in reports:
        backend.schedule(path, t, r)
    out = tmp_path / "session.hid"
    assert main(["hid", "record", str(out), "--count", "3"]) == 0
    assert capsys.readouterr().err.endswith(f"recorded 3 reports to {out}\n")
    lines = out.read_text().splitlines()
    assert lines[:5] == [
        "# Logitech USB Receiver",
        "# recorded by bridge hid record from /dev/hidraw0",
        f"R: {len(DESC)} " + " ".join(f"{b:02x}" for b in DESC),
        "N: Logitech USB Receiver",
        "I: 3 046d c534",
    ]
    assert lines[5:] == [
        "E: 000000.000000 8 02 00 00 05 d0 ff 00 00",
        "E: 000000.012500 7 10 ff 00 00 00 00 5e",
        "E: 000001.300000 8 02 01 00 01 f8 7f 01 ff",
    ]
    # firmware-sim reads it back byte for byte
    rec = load_recording(out)
    assert (rec.descriptor, rec.name, rec.bus, rec.vendor_id, rec.product_id) == (
        DESC, "Logitech USB Receiver", 3, 0x046D, 0xC534,
    )  # fmt: skip
    assert [(r.t, r.data) for r in reports_from_recording(rec, DESC)] == [
        (0.0, reports[0][1]), (0.0125, reports[1][1]), (1.3, reports[2][1]),
    ]  # fmt: skip


def test_recorder_event_format() -> None:
    assert hid_live.recorder_event(0.0, b"\x01") == "E: 000000.000000 1 01\n"
    assert hid_live.recorder_event(12.3456789, b"\x00\xff") == "E: 000012.345679 2 00 ff\n"


def _need_umockdev() -> None:
    if shutil.which("umockdev-run") is None:
        if os.environ.get("CI"):
            pytest.fail("umockdev-run is missing under CI")
        pytest.skip("umockdev-run not installed (apt-get install umockdev)")


def test_record_then_replay_under_umockdev_then_monitor(
    backend: FakeHidBackend, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A recorded session becomes a fixture: monitor on the real hidraw path sees the same events."""
    _need_umockdev()
    path = backend.add_device(spec())
    for i in range(6):
        backend.schedule(path, 50.0 + 0.02 * i, nano(dx=100 * i - 250, dy=-i, buttons=i % 2))
    rec_file = tmp_path / "s.hid"
    assert main(["hid", "record", str(rec_file), "--count", "6"]) == 0
    capsys.readouterr()
    rec = load_recording(rec_file)
    assert rec.descriptor is not None
    fixture = FixtureDevice(rec.descriptor, 0x046D, 0xC534, "USB Receiver", "Logitech", minor=2,
                            reports=reports_from_recording(rec, rec.descriptor))  # fmt: skip
    write_fixture(tmp_path / "fx", [fixture])
    argv = umockdev_run_argv(
        tmp_path / "fx",
        [sys.executable, "-m", "bridge", "hid", "monitor", "--json", "--count", "6", "--duration", "10"],
    )
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    got = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [(e["dx"], e["dy"], e["buttons"]) for e in got] == [
        (100 * i - 250, -i, [1] if i % 2 else []) for i in range(6)
    ]
    assert (
        proc.stderr.splitlines()[0] == "reading /dev/hidraw2 046d:c534 Logitech USB Receiver (Ctrl-C to stop)"
    )
