"""Motion scripts, hid-recorder recordings and descriptor files: parsing and one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from firmware_sim.errors import SimInputError
from firmware_sim.trackball.descriptor_file import load_descriptor, parse_descriptor_text
from firmware_sim.trackball.encoder import MotionStep
from firmware_sim.trackball.motion import ScriptLine, parse_motion
from firmware_sim.trackball.recording import RecordedEvent, parse_recording


def test_motion_lines() -> None:
    text = "\n".join(
        [
            "# a comment",
            '{"t": 0, "dx": 5, "dy": -3}',
            "",
            '{"t": 0.02, "wheel": -1, "hwheel": 2, "buttons": [1, 3]}',
            '{"t": 0.02, "buttons": 6, "usages": {"0xff000001": 1}}',
            '{"t": 1.5, "raw": "02 5e 20"}',
            '{"time": 2.0, "dx": 1}',
        ]
    )
    assert parse_motion(text, "m.jsonl") == [
        ScriptLine(0.0, "m.jsonl:2", step=MotionStep(dx=5, dy=-3)),
        ScriptLine(0.02, "m.jsonl:4", step=MotionStep(wheel=-1, hwheel=2, buttons=0b101)),
        ScriptLine(0.02, "m.jsonl:5", step=MotionStep(buttons=6, usages={0xFF000001: 1})),
        ScriptLine(1.5, "m.jsonl:6", raw=bytes([0x02, 0x5E, 0x20])),
        ScriptLine(2.0, "m.jsonl:7", step=MotionStep(dx=1)),  # "time" is accepted for "t"
    ]


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{", "m:2: not JSON: Expecting property name enclosed in double quotes"),
        ("[1]", "m:2: expected a JSON object"),
        ('{"dx": 1}', "m:2: missing t (seconds)"),
        ('{"t": 2, "time": 2}', "m:2: give t or time, not both"),
        ('{"t": -1}', "m:2: t must be a number >= 0, got -1"),
        ('{"t": "0"}', 'm:2: t must be a number >= 0, got "0"'),
        ('{"t": 0.5}', "m:2: t 0.5 goes back in time (previous line: 1.0)"),
        ('{"t": 2, "dx": 1.5}', "m:2: dx must be an integer, got 1.5"),
        ('{"t": 2, "dy": true}', "m:2: dy must be an integer, got true"),
        ('{"t": 2, "buttons": [0]}', "m:2: button 0 is outside 1..64"),
        ('{"t": 2, "buttons": -1}', "m:2: buttons bitmask -1 is negative"),
        ('{"t": 2, "usages": {"x": 1}}', "m:2: usages key 'x' is not a number (0xff000001)"),
        ('{"t": 2, "raw": "zz"}', "m:2: raw 'zz' is not hex bytes"),
        ('{"t": 2, "raw": "01", "dx": 1}', "m:2: raw cannot be combined with 'dx'"),
        ('{"t": 2, "speed": 1}', "m:2: unknown key 'speed'"),
    ],
)
def test_motion_errors_name_file_and_line(line: str, message: str) -> None:
    with pytest.raises(SimInputError) as exc:
        parse_motion('{"t": 1.0}\n' + line, "m")
    assert str(exc.value) == message


def test_motion_empty() -> None:
    with pytest.raises(SimInputError, match=r"^m: no motion lines$"):
        parse_motion("# nothing\n", "m")


RECORDING = """\
# Kensington SlimBlade
R: 4 05 01 09 02
N: Kensington SlimBlade
I: 3 047d 2041
P: usb-0000:00:14.0-2/input0
E: 000010.500000 5 00 05 fd 00 00
# ReportID ...
E: 000010.512345 5 01 00 00 00 02
"""


def test_recording() -> None:
    rec = parse_recording(RECORDING, "r.hid")
    assert (rec.descriptor, rec.name, rec.bus, rec.vendor_id, rec.product_id) == (
        bytes([5, 1, 9, 2]), "Kensington SlimBlade", 3, 0x047D, 0x2041,
    )  # fmt: skip
    assert rec.events == [
        RecordedEvent(10.5, bytes([0, 5, 0xFD, 0, 0]), "r.hid:6"),
        RecordedEvent(10.512345, bytes([1, 0, 0, 0, 2]), "r.hid:8"),
    ]


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("E: 11.5 2 00", "r:9: E: says 2 bytes but holds 1"),
        ("E: 000011.000000 1 zz", "r:9: 'zz' is not a hex byte"),
        ("E: 000011.000000 1 100", "r:9: '100' is not a hex byte"),
        ("E: abc 1 00", "r:9: E: timestamp 'abc' is not sec.usec"),
        ("E: 000001.000000 1 00", "r:9: E: timestamp 000001.000000 goes back in time"),
        ("E: 000011.000000 0", "r:9: E: empty report"),
        ("R: 1 05", "r:9: a second R: line (one device per recording)"),
        ("I: 3 047d", "r:9: I: needs 'bus vendor product' in hex"),
        ("D: 1", "r:9: D: 1 (only single-device recordings are supported)"),
        ("X: what", "r:9: unknown line type 'X':"),
        ("garbage", "r:9: expected a line 'X: ...' (R, N, I, P, D or E)"),
    ],
)
def test_recording_errors(line: str, message: str) -> None:
    with pytest.raises(SimInputError) as exc:
        parse_recording(RECORDING + line + "\n", "r")
    assert str(exc.value) == message


def test_descriptor_text_forms(tmp_path: Path) -> None:
    assert parse_descriptor_text("0x05, 0x01, # usage page\n09 02; a1{01}\n0xc0\n", "d") == bytes(
        [5, 1, 9, 2, 0xA1, 1, 0xC0]
    )
    assert parse_descriptor_text("05010902", "d") == bytes([5, 1, 9, 2])
    raw = tmp_path / "report_descriptor"
    raw.write_bytes(bytes([5, 1, 9, 2, 0xA1, 1, 0xC0]))
    assert load_descriptor(raw) == bytes([5, 1, 9, 2, 0xA1, 1, 0xC0])
    with pytest.raises(SimInputError, match=r"^d:2: 'xyz' is not a hex byte \(0x05 or 05\)$"):
        parse_descriptor_text("05 01\n09 xyz\n", "d")
    with pytest.raises(SimInputError, match=r"^d: no descriptor bytes$"):
        parse_descriptor_text("# only a comment\n", "d")
    with pytest.raises(SimInputError, match=r"cannot read descriptor"):
        load_descriptor(tmp_path / "missing.txt")
