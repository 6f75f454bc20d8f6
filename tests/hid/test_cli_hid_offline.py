"""``bridge hid describe`` and ``bridge hid decode``: exact output, exact errors, exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bridge.cli import main

DATA = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors"
C534 = str(DATA / "logitech_nano_receiver_c534_mouse.txt")
DJ = str(DATA / "logitech_dj_paired_mouse_mse_plus_hidpp.txt")
PLOOPY = str(DATA / "qmk_ploopy_default_8bit.txt")
TWO = str(DATA / "hidtools_test_twowheelmouse_resmult.txt")
SLIM = str(DATA / "kensington_slimblade_047d_2041.txt")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["hid", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_decode_prints_one_json_object_per_report(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(
        capsys,
        "decode",
        "--descriptor",
        C534,
        "02 05 00 fd 5f 00 ff 01",
        "020080 01f8ff 0000",
        "02:01:00:00:00:00:00:00",
    )
    assert (code, err) == (0, "")
    assert out.splitlines() == [
        '{"report_id": 2, "dx": -3, "dy": 5, "wheel": -1, "hwheel": 1, "buttons": [1, 3]}',
        '{"report_id": 2, "dx": -2047, "dy": -1, "wheel": 0, "hwheel": 0, "buttons": [16]}',
        '{"report_id": 2, "dx": 0, "dy": 0, "wheel": 0, "hwheel": 0, "buttons": [1]}',
    ]


def test_decode_without_report_ids_prints_null(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "decode", "--descriptor", PLOOPY, "1f 81 7f ff 01")
    assert code == 0
    assert json.loads(out) == {
        "report_id": None,
        "dx": -127,
        "dy": 127,
        "wheel": -1,
        "hwheel": 1,
        "buttons": [1, 2, 3, 4, 5],
    }
    expected = (
        '{"report_id": null, "dx": -127, "dy": 127, "wheel": -1, "hwheel": 1, "buttons": [1, 2, 3, 4, 5]}'
    )
    assert out == expected + "\n"


def test_decode_with_quirks(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "decode", "--descriptor", SLIM, "--quirks", "047d:2041", "01 00 00 00 03")
    assert code == 0
    assert out == '{"report_id": null, "dx": 0, "dy": 0, "wheel": 0, "hwheel": 0, "buttons": [1, 3, 4]}\n'


@pytest.mark.parametrize(
    ("descriptor", "reports", "message"),
    [
        (
            C534,
            ["02 00 00 00 00 00 00 00", "03 00"],
            "report 2 (03 00): unknown report ID 0x03 (the descriptor describes input report IDs 0x02)",
        ),
        (C534, ["02 00 00"], "report 1 (02 00 00): report ID 0x02 is 8 bytes, got only 3"),
        (PLOOPY, ["00 00 00 00"], "report 1 (00 00 00 00): report is 5 bytes, got only 4"),
        (
            DJ,
            ["10 00 00 00 00 00 00"],
            "report 1 (10 00 00 00 00 00 00): "
            "report ID 0x10 is not a pointer report (pointer report IDs: 0x02)",
        ),
        (PLOOPY, ["00 0g"], "report 1 ('00 0g'): not hex bytes: '0g' is not hex"),
        (PLOOPY, ["000"], "report 1 ('000'): not hex bytes: '000' has an odd number of hex digits"),
        (PLOOPY, [" "], "report 1 (' '): not hex bytes: no bytes"),
    ],
)  # fmt: skip
def test_decode_errors_name_the_report_and_exit_2(
    capsys: pytest.CaptureFixture[str], descriptor: str, reports: list[str], message: str
) -> None:
    code, out, err = run(capsys, "decode", "--descriptor", descriptor, *reports)
    assert code == 2
    assert out == ""  # nothing is printed when any report is bad
    assert err == f"bridge: error: {message}\n"


def test_bad_descriptor_file_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("# a mouse\n05 01 09 02 a1 01\nb4 c0\n")
    code, _, err = run(capsys, "describe", "--descriptor", str(bad))
    assert (code, err) == (2, f"bridge: error: {bad}:3: byte 6: Pop without Push\n")

    binary = tmp_path / "report_descriptor"
    binary.write_bytes(bytes.fromhex("05 01 09 02 a1 01 b4 c0"))
    code, _, err = run(capsys, "decode", "--descriptor", str(binary), "00")
    assert (code, err) == (2, f"bridge: error: {binary}: byte 6: Pop without Push\n")

    keyboard = tmp_path / "kbd.txt"
    keyboard.write_text("05 01 09 06 a1 01 05 07 19 e0 29 e7 15 00 25 01 75 01 95 08 81 02 c0")
    code, _, err = run(capsys, "describe", "--descriptor", str(keyboard))
    assert (code, err) == (
        2,
        f"bridge: error: {keyboard}: no mouse collection (usage page 0x01, usage 0x02) with input controls "
        "in the descriptor, nor a multi-axis controller (0x08), joystick (0x04) or game pad (0x05) one; "
        "application collections: 0x00010006\n",
    )

    code, _, err = run(capsys, "describe", "--descriptor", str(tmp_path / "missing.txt"))
    missing = tmp_path / "missing.txt"
    assert (code, err) == (
        2,
        f"bridge: error: {missing}: cannot read descriptor file: No such file or directory\n",
    )

    code, _, err = run(capsys, "describe", "--descriptor", C534, "--quirks", "046d-c534")
    assert (code, err) == (2, "bridge: error: --quirks: '046d-c534' is not VID:PID in hex (e.g. 047d:2041)\n")


def test_describe_text(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "describe", "--descriptor", TWO)
    assert code == 0
    assert out == (
        f"{TWO}: 113 bytes, application Mouse (0x00010002), report IDs: yes\n"
        "input report 0x11: 6 bytes, buttons 1-3, 5\n"
        "  button 1   Button 1     bit   8 size  1 unsigned absolute logical 0..1\n"
        "  button 2   Button 2     bit   9 size  1 unsigned absolute logical 0..1\n"
        "  button 3   Button 3     bit  10 size  1 unsigned absolute logical 0..1\n"
        "  padding    constant     bit  11 size  1\n"
        "  button 5   Button 5     bit  12 size  1 unsigned absolute logical 0..1\n"
        "  padding    constant     bit  13 size  3\n"
        "  x          X            bit  16 size  8 signed relative   logical -127..127\n"
        "  y          Y            bit  24 size  8 signed relative   logical -127..127\n"
        "  wheel      Wheel        bit  32 size  8 signed relative   logical -127..127\n"
        "  hwheel     AC Pan       bit  40 size  8 signed relative   logical -127..127\n"
        "resolution multiplier: feature report 0x12 bit 8 size 2, logical 0..1 -> physical 1..4, max 4, "
        "applies to wheel\n"
        "wheel counts per detent at maximum resolution: wheel 4, hwheel 1\n"
        "quirks: none\n"
    )


def test_describe_text_lists_vendor_reports_and_quirks(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "describe", "--descriptor", DJ)
    assert code == 0
    lines = out.splitlines()
    assert lines[1] == "input report 0x02: 8 bytes, buttons 1-16"
    assert "  x          X            bit  24 size 12 signed relative   logical -2047..2047" in lines
    assert lines[-7:-3] == [
        "input report 0x10: 7 bytes, not a pointer report (ignored)",
        "input report 0x11: 20 bytes, not a pointer report (ignored)",
        "input report 0x20: 15 bytes, not a pointer report (ignored)",
        "input report 0x21: 32 bytes, not a pointer report (ignored)",
    ]
    code, out, _ = run(capsys, "describe", "--descriptor", SLIM, "--quirks", "047D:2041")
    assert out.splitlines()[-1] == "quirks: kensington-slimblade-vendor-buttons"
    assert "  button 3   0xff000001   bit  32 size  1 unsigned absolute logical 0..1" in out.splitlines()


def test_describe_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "describe", "--descriptor", TWO, "--json")
    assert code == 0
    d = json.loads(out)
    fields = d["reports"][0].pop("fields")
    assert d == {
        "descriptor": TWO,
        "descriptor_size": 113,
        "report_ids": True,
        "application": "0x00010002",
        "kind": "pointer",
        "reports": [
            {
                "report_id": 17,
                "length": 6,
                "buttons": [1, 2, 3, 5],
                "padding": [{"bit_offset": 11, "size": 1}, {"bit_offset": 13, "size": 3}],
                "ignored": [],
            }
        ],
        "other_input_reports": [],
        "resolution_multipliers": [
            {
                "report_id": 18,
                "bit_offset": 8,
                "size": 2,
                "logical_min": 0,
                "logical_max": 1,
                "physical_min": 1,
                "physical_max": 4,
                "max_multiplier": 4,
                "applies_to": ["wheel"],
            }
        ],
        "wheel_multiplier": 4,
        "hwheel_multiplier": 1,
        "quirks": [],
    }
    assert fields[0] == {
        "role": "button",
        "usage": "0x00090001",
        "name": "Button 1",
        "bit_offset": 8,
        "size": 1,
        "signed": False,
        "logical_min": 0,
        "logical_max": 1,
        "relative": False,
        "button": 1,
        "repeated_usage": False,
        "array": False,
    }
    assert [(f["role"], f["bit_offset"], f["size"]) for f in fields[4:]] == [
        ("x", 16, 8),
        ("y", 24, 8),
        ("wheel", 32, 8),
        ("hwheel", 40, 8),
    ]
    assert fields[4] == {
        "role": "x",
        "usage": "0x00010030",
        "name": "X",
        "bit_offset": 16,
        "size": 8,
        "signed": True,
        "logical_min": -127,
        "logical_max": 127,
        "relative": True,
    }


def test_console_command_end_to_end(tmp_path: Path) -> None:
    """The installed ``bridge`` entry point: exit code 2 and the message on stderr."""
    proc = subprocess.run(
        [sys.executable, "-m", "bridge", "hid", "decode", "--descriptor", C534, "02 00"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr == "bridge: error: report 1 (02 00): report ID 0x02 is 8 bytes, got only 2\n"


def _lines(out: str) -> list[dict[str, object]]:
    return [json.loads(line) for line in out.splitlines()]


def test_decode_contract_edges(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    mi = str(DATA / "xiaomi_mi_dongle_wireless_mouse_2717_003b.txt")
    code, out, _ = run(capsys, "decode", "--descriptor", mi, "01 05 ff 02", "02 fd 5f 00")
    assert code == 0
    assert _lines(out) == [
        {"report_id": 1, "dx": 0, "dy": 0, "wheel": -1, "hwheel": 2, "buttons": [1, 3]},
        {"report_id": 2, "dx": -3, "dy": 5, "wheel": 0, "hwheel": 0, "buttons": []},
    ]
    # a report longer than described (hidraw passes on what the device sent): the extra bytes are ignored
    code, out, _ = run(capsys, "decode", "--descriptor", PLOOPY, "01 02 03 04 05 00 00 00")
    assert _lines(out) == [{"report_id": None, "dx": 2, "dy": 3, "wheel": 4, "hwheel": 5, "buttons": [1]}]
    # report ID 0 is never a report ID
    code, out, err = run(capsys, "decode", "--descriptor", C534, "00 01 00 00 00 00 00 00")
    assert (code, out) == (2, "")
    assert err == (
        "bridge: error: report 1 (00 01 00 00 00 00 00 00): unknown report ID 0x00 "
        "(the descriptor describes input report IDs 0x02)\n"
    )
    # vendor-page bits of a descriptor no quirk knows are not buttons; the SlimBlade's own bytes are known
    slim = Path(SLIM).read_text()
    unknown = tmp_path / "slimblade_like.txt"
    unknown.write_text(slim + "0x00,\n")
    code, out, _ = run(capsys, "decode", "--descriptor", str(unknown), "01 00 00 00 03")
    assert _lines(out) == [{"report_id": None, "dx": 0, "dy": 0, "wheel": 0, "hwheel": 0, "buttons": [1]}]
    code, out, _ = run(capsys, "decode", "--descriptor", SLIM, "01 00 00 00 03")
    assert _lines(out) == [
        {"report_id": None, "dx": 0, "dy": 0, "wheel": 0, "hwheel": 0, "buttons": [1, 3, 4]}
    ]


def test_descriptor_as_hid_recorder_file_and_as_binary(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    ms = DATA / "microsoft_2_4ghz_transceiver_v9_045e_07a5.txt"
    from bridge.hid.descriptor_file import read_descriptor_file

    data = read_descriptor_file(ms)
    rec = tmp_path / "ms.hid"
    rec.write_text(
        "# Microsoft Microsoft® 2.4GHz Transceiver v9.0\n# 0x05, 0x01, // Usage Page (Generic Desktop) 0\n"
        f"R: {len(data)} {data.hex(' ')}\nN: Microsoft Microsoft® 2.4GHz Transceiver v9.0\nI: 3 045e 07a5\n"
        "E: 000000.000000 10 1a 01 fd ff 05 00 ff ff 00 00\n"
    )
    binary = tmp_path / "report_descriptor"
    binary.write_bytes(data)
    for path in (rec, binary):
        code, out, _ = run(
            capsys, "decode", "--descriptor", str(path), "1a 01 fd ff 05 00 ff ff 00 00", "1f 02 00"
        )
        assert code == 0
        assert _lines(out) == [
            {"report_id": 26, "dx": -3, "dy": 5, "wheel": -1, "hwheel": 0, "buttons": [1]},
            {"report_id": 31, "dx": 0, "dy": 0, "wheel": 0, "hwheel": 2, "buttons": []},
        ]
