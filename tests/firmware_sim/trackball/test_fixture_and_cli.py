"""The umockdev testbed files and ``firmware-sim trackball build/run``."""

from __future__ import annotations

import json
import os
import shutil
import struct
import sys
from pathlib import Path

import pytest
from firmware_sim.cli import main
from firmware_sim.errors import SimInputError
from firmware_sim.trackball.umockdev_fixture import (
    FixtureDevice,
    TimedReport,
    escape_script_bytes,
    ioctl_text,
    script_bytes,
    script_delays_ms,
    umockdev_run_argv,
    write_fixture,
)

DATA = Path(__file__).resolve().parents[2] / "data" / "hid-descriptors"
SLIMBLADE_TXT = DATA / "kensington_slimblade_047d_2041.txt"
SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)


def test_escape_script_bytes() -> None:
    assert escape_script_bytes(bytes([0, 1, 10, 31, 32, 0x5E, 0x5F, 0x7F, 0xFF])) == (b"^@^A^J^_ ^`_\x7f\xff")


def test_script_delays_round_absolute_times_and_keep_a_minimum_gap() -> None:
    # absolute ms: 200, 200.4 -> 200 (gap 0 -> 1), 203, 210.6 -> 211
    assert script_delays_ms([0.0, 0.0004, 0.003, 0.0106], 200, 1) == [200, 1, 2, 8]
    assert script_delays_ms([0.0, 0.0, 0.0], 0, 0) == [0, 0, 0]
    # no drift: 1000 reports at 1.3 ms -> the last at 1298.7 ms -> 1299
    delays = script_delays_ms([i * 0.0013 for i in range(1000)], 0, 1)
    assert sum(delays) == 1299


def test_ioctl_and_script_text() -> None:
    dev = FixtureDevice(
        SLIMBLADE,
        0x047D,
        0x2041,
        minor=3,
        reports=[TimedReport(0.0, b"\x00\x05\xfd\x00\x00"), TimedReport(0.02, b"\x01^\n\x00\x02")],
    )
    size = struct.pack("<I", 75).hex().upper()
    lines = ioctl_text(dev).splitlines()
    assert lines[0] == "@DEV /dev/hidraw3"
    assert lines[1] == f"HIDIOCGRDESCSIZE 0 {size}"
    assert lines[2] == f"HIDIOCGRDESC 0 {size}{SLIMBLADE.hex().upper()}" + "00" * (4096 - 75)
    assert script_bytes(dev, 100, 1) == b"d 0 /dev/hidraw3\nr 100 ^@^E\xfd^@^@\nr 20 ^A^`^J^@^B\n"


def test_write_fixture(tmp_path: Path) -> None:
    devs = [
        FixtureDevice(SLIMBLADE, 0x047D, 0x2041, "SlimBlade", "Kensington", "S1", 0, minor=4),
        FixtureDevice(SLIMBLADE, 0x1209, 0x0001, minor=9, interface=2),
    ]
    manifest = write_fixture(tmp_path, devs, start_delay_ms=50)
    meta = json.loads(manifest.read_text())
    assert meta["devices"][0] == {
        "node": "/dev/hidraw4",
        "ioctl": "hidraw4.ioctl",
        "script": "hidraw4.script",
        "vendor_id": "047d",
        "product_id": "2041",
        "product": "SlimBlade",
        "reports": 0,
    }
    sysfs = (tmp_path / "trackball.umockdev").read_text()
    for line in (
        "P: /devices/pci0000:00/0000:00:14.0/usb1/1-2/1-2:1.0/0003:047D:2041.0001/hidraw/hidraw4",
        "E: DEVNAME=/dev/hidraw4",
        "E: HID_ID=0003:0000047D:00002041",
        "E: HID_NAME=Kensington SlimBlade",
        "E: HID_UNIQ=S1",
        f"H: report_descriptor={SLIMBLADE.hex().upper()}",
        "A: idVendor=047d\\n",
        "A: serial=S1\\n",
        "P: /devices/pci0000:00/0000:00:14.0/usb1/1-3/1-3:1.2/0003:1209:0001.0002/hidraw/hidraw9",
        "A: bInterfaceNumber=02\\n",
    ):
        assert line in sysfs.splitlines()
    assert umockdev_run_argv(tmp_path, ["prog", "-x"]) == [
        "umockdev-run",
        "-d",
        str(tmp_path / "trackball.umockdev"),
        "-i",
        f"/dev/hidraw4={tmp_path / 'hidraw4.ioctl'}",
        "-s",
        f"/dev/hidraw4={tmp_path / 'hidraw4.script'}",
        "-i",
        f"/dev/hidraw9={tmp_path / 'hidraw9.ioctl'}",
        "-s",
        f"/dev/hidraw9={tmp_path / 'hidraw9.script'}",
        "--",
        "prog",
        "-x",
    ]


def test_write_fixture_errors(tmp_path: Path) -> None:
    d = FixtureDevice(SLIMBLADE, 0x047D, 0x2041)
    with pytest.raises(SimInputError, match=r"^two devices share a hidraw node number: \[0, 0\]$"):
        write_fixture(tmp_path, [d, d])
    with pytest.raises(SimInputError, match=r"^/dev/hidraw0: product 'a\\nb' holds a newline or backslash$"):
        write_fixture(tmp_path, [FixtureDevice(SLIMBLADE, 1, 2, product="a\nb")])
    with pytest.raises(SimInputError, match=r"not a trackball fixture"):
        umockdev_run_argv(tmp_path / "nothing", ["x"])


def test_build_from_script(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    motion = tmp_path / "m.jsonl"
    motion.write_text(
        '{"t": 0, "dx": -3, "dy": 5, "wheel": -1, "buttons": [1, 2]}\n'
        '{"t": 0.05, "usages": {"0xff000002": 1}}\n'
    )
    out = tmp_path / "fx"
    code = main(
        [
            "trackball",
            "build",
            "--descriptor",
            str(SLIMBLADE_TXT),
            "--script",
            str(motion),
            "--out",
            str(out),
            "--vid",
            "047d",
            "--pid",
            "2041",
            "--name",
            "SlimBlade",
            "--node",
            "6",
            "--start-delay-ms",
            "10",
        ]
    )
    assert code == 0
    assert capsys.readouterr().out == f"{out}: /dev/hidraw6 047d:2041 2 reports\n"
    assert (out / "hidraw6.script").read_bytes() == (
        b"d 0 /dev/hidraw6\nr 10 ^C\xfd^E\xff^@\nr 50 ^@^@^@^@^B\n"
    )


def test_build_from_recording_uses_its_descriptor_and_ids(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = tmp_path / "r.hid"
    rd = " ".join(f"{b:02x}" for b in SLIMBLADE)
    rec.write_text(
        f"R: 75 {rd}\nN: Kensington SlimBlade\nI: 3 047d 2041\n"
        "E: 000100.000000 5 00 05 fd 00 00\nE: 000100.250000 5 01 00 00 00 02\n"
    )
    out = tmp_path / "fx"
    assert main(["trackball", "build", "--recording", str(rec), "--out", str(out)]) == 0
    meta = json.loads((out / "fixture.json").read_text())["devices"][0]
    assert (meta["vendor_id"], meta["product_id"], meta["product"], meta["reports"]) == (
        "047d",
        "2041",
        "Kensington SlimBlade",
        2,
    )
    # The N: line is the whole HID name: no manufacturer is prefixed to it a second time.
    assert "E: HID_NAME=Kensington SlimBlade\n" in (out / "trackball.umockdev").read_text()
    assert (out / "hidraw0.script").read_bytes() == (
        b"d 0 /dev/hidraw0\nr 500 ^@^E\xfd^@^@\nr 250 ^A^@^@^@^B\n"
    )
    capsys.readouterr()
    rec.write_text(f"R: 75 {rd}\nE: 000100.000000 4 00 05 fd 00\n")
    assert main(["trackball", "build", "--recording", str(rec), "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"firmware-sim: error: {rec}:2: 4 bytes, but the unnumbered input report has 5\n"
    )


def test_build_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    motion = tmp_path / "m.jsonl"
    motion.write_text('{"t": 0, "dx": 300}\n')
    args = [
        "trackball",
        "build",
        "--descriptor",
        str(SLIMBLADE_TXT),
        "--script",
        str(motion),
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(args) == 2
    assert capsys.readouterr().err == (
        f"firmware-sim: error: {motion}:1: X = 300 is outside the field's logical range -127..127\n"
    )
    assert not (tmp_path / "o").exists()
    assert main(["trackball", "build", "--script", str(motion), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err == "firmware-sim: error: --script needs --descriptor\n"


def test_run_executes_the_command_inside_the_testbed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if shutil.which("umockdev-run") is None:
        if os.environ.get("CI"):
            pytest.fail("umockdev-run is missing under CI")
        pytest.skip("umockdev-run not installed (apt-get install umockdev)")
    motion = tmp_path / "m.jsonl"
    motion.write_text('{"t": 0, "dx": 7, "dy": -7, "buttons": [2]}\n')
    out = tmp_path / "fx"
    assert (
        main(
            [
                "trackball",
                "build",
                "--descriptor",
                str(SLIMBLADE_TXT),
                "--script",
                str(motion),
                "--out",
                str(out),
                "--start-delay-ms",
                "20",
            ]
        )
        == 0
    )
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import hidraw, sys\n"
        "d = hidraw.device(); d.open_path(hidraw.enumerate()[0]['path'])\n"
        "sys.exit(0 if bytes(d.read(64, 2000)) == bytes([2, 7, 0xf9, 0, 0]) else 3)\n"
    )
    assert main(["trackball", "run", str(out), "--", sys.executable, str(probe)]) == 0
    assert main(["trackball", "run", str(out), "--", sys.executable, "-c", "raise SystemExit(5)"]) == 5
    assert main(["trackball", "run", str(out)]) == 2
    assert capsys.readouterr().err.endswith("firmware-sim: error: run: no command after --\n")
