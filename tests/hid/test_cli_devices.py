"""``bridge devices``: HID pointer devices (fake backend and the real hidraw path under umockdev) and
serial ports."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from firmware_sim.trackball.umockdev_fixture import FixtureDevice, umockdev_run_argv, write_fixture

from bridge.cli import devices as devices_cli
from bridge.cli import main
from bridge.hid.fake import FakeDeviceSpec, FakeHidBackend

SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)


@pytest.fixture
def fake_machine(monkeypatch: pytest.MonkeyPatch) -> FakeHidBackend:
    backend = FakeHidBackend()
    backend.add_device(FakeDeviceSpec(SLIMBLADE, 0x047D, 0x2041, "SlimBlade Trackball", "Kensington", "KS1"))
    kbd = backend.add_device(
        FakeDeviceSpec(
            SLIMBLADE, 0x046D, 0xC534, "USB Receiver", "Logitech", usages=((1, 6), (1, 2)), interface=1
        )
    )
    backend.deny_access(kbd)
    ports = [
        SimpleNamespace(device="/dev/ttyUSB0", vid=0x0403, pid=0x6014, description="USB <-> Serial Converter",
                        serial_number="FT4TFSV4"),
        SimpleNamespace(device="/dev/ttyS0", vid=None, pid=None, description="n/a", serial_number=None),
    ]  # fmt: skip
    monkeypatch.setattr(devices_cli, "_hid_enumerate", backend.enumerate)
    monkeypatch.setattr(devices_cli, "_access", backend.access)
    monkeypatch.setattr(devices_cli, "_comports", lambda: ports)
    return backend


def test_devices_text(fake_machine: FakeHidBackend, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["devices"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "HID pointing devices:",
        "  /dev/hidraw0  047d:2041  Kensington SlimBlade Trackball  serial KS1  usage 0x01:0x02 pointer  "
        "interface 0",
        "  /dev/hidraw1  046d:c534  Logitech USB Receiver  usage 0x01:0x02 pointer  interface 1",
        '    not readable by this user; udev rule: KERNEL=="hidraw*", ATTRS{idVendor}=="046d", '
        'ATTRS{idProduct}=="c534", TAG+="uaccess"',
        "Serial ports:",
        "  /dev/ttyS0  ----:----  n/a",
        "  /dev/ttyUSB0  0403:6014  USB <-> Serial Converter  <- U2D2 (Dynamixel)",
        "(put the udev rule in /etc/udev/rules.d/69-bridge-trackball.rules, then: "
        "sudo udevadm control --reload-rules && sudo udevadm trigger; replug the device)",
    ]


def test_devices_json_and_all(fake_machine: FakeHidBackend, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["devices", "--json", "--all"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert [(r["path"], r["usage_page"], r["usage"], r["readable"]) for r in got["hid"]] == [
        ("/dev/hidraw0", 1, 2, True),
        ("/dev/hidraw1", 1, 6, False),
        ("/dev/hidraw1", 1, 2, False),
    ]
    assert got["hid"][0] == {
        "path": "/dev/hidraw0", "vendor_id": "047d", "product_id": "2041", "manufacturer": "Kensington",
        "product": "SlimBlade Trackball", "serial": "KS1", "usage_page": 1, "usage": 2, "interface": 0,
        "bus": "usb", "readable": True, "kind": "pointer",
    }  # fmt: skip
    assert got["hid"][1]["hint"].startswith('udev rule: KERNEL=="hidraw*", ATTRS{idVendor}=="046d"')
    assert got["serial"] == [
        {"device": "/dev/ttyS0", "vendor_id": None, "product_id": None, "description": "n/a", "serial": None,
         "u2d2": False},
        {"device": "/dev/ttyUSB0", "vendor_id": "0403", "product_id": "6014",
         "description": "USB <-> Serial Converter", "serial": "FT4TFSV4", "u2d2": True},
    ]  # fmt: skip


def test_devices_on_a_machine_with_nothing(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(devices_cli, "_hid_enumerate", list)
    monkeypatch.setattr(devices_cli, "_comports", list)
    assert main(["devices"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "HID pointing devices:",
        "  (none)",
        "Serial ports:",
        "  (none)",
    ]


def test_devices_real_hidraw_under_umockdev(tmp_path: Path) -> None:
    if shutil.which("umockdev-run") is None:
        if os.environ.get("CI"):
            pytest.fail("umockdev-run is missing under CI")
        pytest.skip("umockdev-run not installed (apt-get install umockdev)")
    dev = FixtureDevice(SLIMBLADE, 0x047D, 0x2041, "SlimBlade Trackball", "Kensington", "KS1", minor=5)
    write_fixture(tmp_path, [dev])
    argv = umockdev_run_argv(tmp_path, [sys.executable, "-m", "bridge", "devices", "--json"])
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    got: dict[str, Any] = json.loads(proc.stdout)
    assert [(r["path"], r["vendor_id"], r["product_id"], r["product"], r["serial"]) for r in got["hid"]] == [
        ("/dev/hidraw5", "047d", "2041", "SlimBlade Trackball", "KS1")
    ]


def test_udev_rules() -> None:
    from bridge.hid.udev import hidraw_rule, ignore_cursor_rule

    assert hidraw_rule(0x046D, 0xC52B) == (
        'KERNEL=="hidraw*", ATTRS{idVendor}=="046d", ATTRS{idProduct}=="c52b", TAG+="uaccess"'
    )
    assert hidraw_rule(0x046D, 0xC52B, group="bridge") == (
        'KERNEL=="hidraw*", ATTRS{idVendor}=="046d", ATTRS{idProduct}=="c52b", GROUP="bridge", MODE="0660"'
    )
    assert hidraw_rule(0x046D, 0xB010, bluetooth=True) == (
        'KERNEL=="hidraw*", KERNELS=="0005:046D:B010.*", TAG+="uaccess"'
    )
    assert ignore_cursor_rule(0x047D, 0x2041) == (
        'ACTION=="add|change", SUBSYSTEM=="input", KERNEL=="event*", ATTRS{idVendor}=="047d", '
        'ATTRS{idProduct}=="2041", ENV{LIBINPUT_IGNORE_DEVICE}="1"'
    )
    with pytest.raises(ValueError, match=r"^vendor ID 65536 is outside 0..0xffff$"):
        hidraw_rule(0x10000, 1)


def test_bluetooth_device_gets_the_uhid_rule(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    backend = FakeHidBackend()
    p = backend.add_device(
        FakeDeviceSpec(SLIMBLADE, 0x046D, 0xB010, "Bluetooth Mouse M557", "Logitech", bus_type=2)
    )
    backend.deny_access(p)
    monkeypatch.setattr(devices_cli, "_hid_enumerate", backend.enumerate)
    monkeypatch.setattr(devices_cli, "_access", backend.access)
    monkeypatch.setattr(devices_cli, "_comports", list)
    assert main(["devices", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)["hid"]
    assert (row["bus"], row["readable"]) == ("bluetooth", False)
    assert row["hint"] == 'udev rule: KERNEL=="hidraw*", KERNELS=="0005:046D:B010.*", TAG+="uaccess"'
