"""``bridge hid describe/decode/monitor`` and ``bridge devices`` with multi-axis controllers, joysticks and
game pads: exact output, exact errors (fake backend; the umockdev runs are in test_umockdev_axes.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bridge.cli import devices as devices_cli
from bridge.cli import hid_live, main
from bridge.hid.descriptor_file import read_descriptor_file
from bridge.hid.fake import FakeClock, FakeDeviceSpec, FakeHidBackend

AXES = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors" / "axes"
SPACENAV = str(AXES / "3dconnexion_spacenavigator_046d_c626.txt")
DS4 = str(AXES / "sony_dualshock4_usb_054c_05c4.txt")
WINGMAN = str(AXES / "logitech_wingman_force_3d_046d_c283.txt")
SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_describe_spacenavigator_text(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "hid", "describe", "--descriptor", SPACENAV)
    assert (code, err) == (0, "")
    head = f"{SPACENAV}: 217 bytes, application Multi-axis Controller (0x00010008), kind multi-axis, "

    def axis(name: str, usage: str, bit: int) -> str:
        tail = "signed relative   logical -350..350 (read as a deflection)"
        return f"  {'axis ' + name:<12} {usage:<12} bit {bit:>3} size 16 {tail}"

    assert out.splitlines() == [
        head + "report IDs: yes",
        "input report 0x01: 7 bytes, buttons none",
        axis("x", "X", 8),
        axis("y", "Y", 24),
        axis("z", "Z", 40),
        "input report 0x02: 7 bytes, buttons none",
        axis("rx", "Rx", 8),
        axis("ry", "Ry", 24),
        axis("rz", "Rz", 40),
        "input report 0x03: 3 bytes, buttons 1-2",
        "  button 1     Button 1     bit   8 size  1",
        "  button 2     Button 2     bit   9 size  1",
        "  padding      constant     bit  10 size 14",
        "axes: x y z rx ry rz",
        "quirks: none",
    ]


def test_describe_dualshock4_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "hid", "describe", "--descriptor", DS4, "--json")
    assert code == 0
    d = json.loads(out)
    (report,) = d.pop("reports")
    assert d == {
        "descriptor": DS4, "descriptor_size": 507, "report_ids": True, "application": "0x00010005",
        "kind": "gamepad", "axes": ["x", "y", "z", "rz", "rx", "ry"], "other_input_reports": [], "quirks": [],
    }  # fmt: skip
    assert (report["report_id"], report["length"], report["buttons"]) == (1, 64, list(range(1, 15)))
    assert report["axes"][0] == {
        "name": "x", "usage": "0x00010030", "usage_name": "X", "bit_offset": 8, "size": 8, "signed": False,
        "logical_min": 0, "logical_max": 255, "physical_min": 0, "physical_max": 255, "relative": False,
        "null_state": False,
    }  # fmt: skip
    assert report["hat"] == {
        "bit_offset": 40, "size": 4, "logical_min": 0, "logical_max": 7, "physical_min": 0,
        "physical_max": 315, "positions": 8, "null_state": True,
    }  # fmt: skip
    assert [f["button"] for f in report["fields"]] == list(range(1, 15))
    assert report["ignored"] == [
        {"usage": "0xff000020", "bit_offset": 58, "size": 6},
        {"usage": "0xff000021", "bit_offset": 80, "size": 432},
    ]


def test_decode_both_halves_of_the_spacenavigator(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(
        capsys,
        "hid",
        "decode",
        "--descriptor",
        SPACENAV,
        "01 5e 01 a2 fe af 00",
        "02 00 00 e2 ff 00 00",
        "03 01 00",
    )
    assert (code, err) == (0, "")
    assert [json.loads(line) for line in out.splitlines()] == [
        {"report_id": 1, "axes": {"x": 1.0, "y": -1.0, "z": 0.5}, "raw": {"x": 350, "y": -350, "z": 175},
         "hat": None, "buttons": None},
        {"report_id": 2, "axes": {"rx": 0.0, "ry": -30 / 350, "rz": 0.0},
         "raw": {"rx": 0, "ry": -30, "rz": 0}, "hat": None, "buttons": None},
        {"report_id": 3, "axes": {}, "raw": {}, "hat": None, "buttons": [1]},
    ]  # fmt: skip


def test_decode_joystick_hat_and_errors(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        capsys, "hid", "decode", "--descriptor", WINGMAN, "ff 00 f0 80 05 00 00", "00 ff 40 00 00 ff 00"
    )
    assert code == 0
    first, second = (json.loads(line) for line in out.splitlines())
    assert first == {
        "report_id": None, "axes": {"x": 1.0, "y": -1.0, "rz": 0.5 / 127.5, "slider": -1.0},
        "raw": {"x": 255, "y": 0, "rz": 128, "slider": 0}, "hat": "centred", "buttons": [1, 3],
    }  # fmt: skip
    assert (second["hat"], second["axes"]["slider"]) == ("down", 1.0)
    code, out, err = run(capsys, "hid", "decode", "--descriptor", SPACENAV, "01 00 00 00 00 00 00", "09 00")
    assert (code, out) == (2, "")
    assert err == (
        "bridge: error: report 2 (09 00): unknown report ID 0x09 (the descriptor describes input report IDs "
        "0x01, 0x02, 0x03)\n"
    )


def test_collection_option(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    both = tmp_path / "both.txt"
    both.write_text((SLIMBLADE + read_descriptor_file(WINGMAN)).hex(" "))
    code, out, _ = run(capsys, "hid", "describe", "--descriptor", str(both))
    assert code == 0 and "application Mouse (0x00010002)" in out.splitlines()[0]  # the mouse, as before
    for collection in ("joystick", "0x01:0x04", "usage:joystick"):
        code, out, _ = run(capsys, "hid", "describe", "--descriptor", str(both), "--collection", collection)
        assert code == 0 and "kind joystick" in out.splitlines()[0], collection
    code, out, err = run(capsys, "hid", "describe", "--descriptor", str(both), "--collection", "gamepad")
    assert (code, out) == (2, "")
    assert err == (
        f"bridge: error: {both}: no Game Pad collection (0x00010005) with input controls in the descriptor; "
        "application collections: 0x00010002, 0x00010004\n"
    )
    code, out, err = run(capsys, "hid", "decode", "--descriptor", str(both), "--collection", "zz", "00")
    assert (code, out) == (2, "")
    assert err.startswith("bridge: error: --collection 'zz': usage must be mouse, pointer, multi-axis,")


# -- bridge hid monitor ------------------------------------------------------------------------------------


@pytest.fixture
def backend(monkeypatch: pytest.MonkeyPatch) -> FakeHidBackend:
    clock = FakeClock(10.0)
    b = FakeHidBackend(clock)
    monkeypatch.setattr(hid_live, "_backend", lambda: b)
    monkeypatch.setattr(hid_live, "_clock", lambda: clock)
    return b


def test_monitor_a_spacenavigator(backend: FakeHidBackend, capsys: pytest.CaptureFixture[str]) -> None:
    spec = FakeDeviceSpec(read_descriptor_file(SPACENAV), 0x046D, 0xC626, "SpaceNavigator", "3Dconnexion",
                          usages=((1, 8),))  # fmt: skip
    path = backend.add_device(spec)
    backend.schedule(path, 10.010, bytes.fromhex("01 af 00 00 00 00 00"))
    backend.schedule(path, 10.018, bytes.fromhex("02 00 00 00 00 a2 fe"))
    backend.schedule(path, 10.030, bytes.fromhex("03 02 00"))
    code, out, err = run(capsys, "hid", "monitor", "--device", "usage:multi-axis", "--count", "3")
    assert code == 0
    assert out.splitlines() == [
        "  0.010000  id=0x01  x=+0.500 y=+0.000 z=+0.000",
        "  0.018000  id=0x02  rx=+0.000 ry=+0.000 rz=-1.000",
        "  0.030000  id=0x03  buttons=[2]",
    ]
    assert err == (
        "reading /dev/hidraw0 046d:c626 3Dconnexion SpaceNavigator (multi-axis: x y z rx ry rz) "
        "(Ctrl-C to stop)\n"
    )
    backend.schedule(path, 10.5, bytes.fromhex("02 00 00 00 00 5e 01"))
    code, out, _ = run(capsys, "hid", "monitor", "--device", "046d:c626", "--json", "--count", "1")
    assert code == 0
    got = json.loads(out)
    assert got.pop("t") >= 0.0
    assert got == {"report_id": 2, "axes": {"rx": 0.0, "ry": 0.0, "rz": 1.0},
                   "raw": {"rx": 0, "ry": 0, "rz": 350}, "hat": None, "buttons": None}  # fmt: skip


# -- bridge devices ----------------------------------------------------------------------------------------


def test_devices_lists_kinds_axes_and_ranges(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    backend = FakeHidBackend()
    descriptors = {}
    for desc, vid, pid, product, usage in (
        (SLIMBLADE, 0x047D, 0x2041, "SlimBlade Trackball", (1, 2)),
        (read_descriptor_file(SPACENAV), 0x046D, 0xC626, "SpaceNavigator", (1, 8)),
        (read_descriptor_file(DS4), 0x054C, 0x05C4, "Wireless Controller", (1, 5)),
        (read_descriptor_file(WINGMAN), 0x046D, 0xC283, "WingMan Force 3D", (1, 4)),
        (b"\x05\x01\x09\x04", 0x1234, 0x0001, "Broken Stick", (1, 4)),
        (SLIMBLADE, 0x1234, 0x0002, "Keyboardish", (1, 6)),
    ):
        path = backend.add_device(FakeDeviceSpec(desc, vid, pid, product, "", usages=(usage,)))
        descriptors[path] = desc
    monkeypatch.setattr(devices_cli, "_hid_enumerate", backend.enumerate)
    monkeypatch.setattr(devices_cli, "_access", backend.access)
    monkeypatch.setattr(devices_cli, "_comports", list)
    monkeypatch.setattr(devices_cli, "_read_descriptor", descriptors.__getitem__)
    code, out, _ = run(capsys, "devices")
    assert code == 0
    assert out.splitlines() == [
        "HID pointing devices:",
        "  /dev/hidraw0  047d:2041  SlimBlade Trackball  usage 0x01:0x02 pointer  interface 0",
        "  /dev/hidraw1  046d:c626  SpaceNavigator  usage 0x01:0x08 multi-axis  interface 0",
        "    axes x y z -350..350 (report 1), rx ry rz -350..350 (report 2); buttons 1-2",
        "  /dev/hidraw2  054c:05c4  Wireless Controller  usage 0x01:0x05 gamepad  interface 0",
        "    axes x y z rz rx ry 0..255 (report 1); hat 0..7; buttons 1-14",
        "  /dev/hidraw3  046d:c283  WingMan Force 3D  usage 0x01:0x04 joystick  interface 0",
        "    axes x y rz slider 0..255; hat 0..7; buttons 1-7",
        "  /dev/hidraw4  1234:0001  Broken Stick  usage 0x01:0x04 joystick  interface 0",
        "    axes unknown: cannot read its report descriptor (no Joystick collection (0x00010004) with input "
        "controls in the descriptor; it has no application collection)",
        "Serial ports:",
        "  (none)",
    ]
    code, out, _ = run(capsys, "devices", "--json")
    rows = {r["product"]: r for r in json.loads(out)["hid"]}
    assert rows["SlimBlade Trackball"]["kind"] == "pointer" and "axes" not in rows["SlimBlade Trackball"]
    sn = rows["SpaceNavigator"]
    assert sn["kind"] == "multi-axis" and sn["buttons"] == [1, 2] and sn["hat"] is None
    assert sn["axes"][5] == {
        "name": "rz",
        "report_id": 2,
        "logical_min": -350,
        "logical_max": 350,
        "relative": True,
    }
    assert rows["Wireless Controller"]["hat"] == {"report_id": 1, "logical_min": 0, "logical_max": 7}
    assert rows["Broken Stick"]["axes"] is None and "descriptor_error" in rows["Broken Stick"]
    assert "Keyboardish" not in rows
