"""Keyframe files: both CSV forms, both JSON Lines forms, and every error naming file and line."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from bridge.errors import InputError
from bridge.keyframes import load_keyframes, parse_csv, parse_jsonl, parse_keyframes
from bridge.rotation.gimbal import quat_from_pan_tilt


def test_csv_quaternions_are_normalized() -> None:
    k = parse_csv("t,qw,qx,qy,qz\n0,2,0,0,0\n1.5,1,0,0,1\n", "tour.csv")
    assert k.times == (0.0, 1.5)
    assert k.quats[0] == (1.0, 0.0, 0.0, 0.0)
    s = 1.0 / math.sqrt(2.0)
    assert k.quats[1] == pytest.approx((s, 0.0, 0.0, s), abs=1e-16)
    assert math.hypot(*k.quats[1]) == pytest.approx(1.0, abs=2.3e-16)


def test_csv_pan_tilt_any_column_order_comments_and_extra_columns() -> None:
    text = "# a tour\ntilt_deg,t,label,pan_deg\n\n5,0,start,10\n-20,2,end,-90\n"
    k = parse_csv(text, "t.csv")
    assert k.times == (0.0, 2.0)
    assert k.quats[0] == quat_from_pan_tilt(math.radians(10), math.radians(5))
    assert k.quats[1] == quat_from_pan_tilt(math.radians(-90), math.radians(-20))


def test_jsonl_both_forms_mixed() -> None:
    text = '{"t": 0.0, "q": [0, 0, 0, 3]}\n\n{"t": 1, "pan_deg": 10, "tilt_deg": 5}\n'
    k = parse_jsonl(text, "t.jsonl")
    assert k.times == (0.0, 1.0)
    assert k.quats[0] == (0.0, 0.0, 0.0, 1.0)
    assert k.quats[1] == quat_from_pan_tilt(math.radians(10), math.radians(5))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "t,qw,qx,qy,qz\n0,1,0,0,0\n1,0,0,0,0\n",
            "tour.csv:3: the quaternion [0.0, 0.0, 0.0, 0.0] is zero and is no orientation",
        ),
        ("t,qw,qx,qy,qz\n0,1,0,0,0\n1,1,abc,0,0\n", "tour.csv:3: qx is not a number: 'abc'"),
        ("t,qw,qx,qy,qz\n0,1,0,0,nan\n", "tour.csv:2: qz is not a finite number: 'nan'"),
        ("t,qw,qx,qy\n0,1,0,0\n", "tour.csv:1: missing column 'qz'"),
        ("t,pan_deg\n0,1\n", "tour.csv:1: missing column 'tilt_deg'"),
        (
            "pan_deg,tilt_deg\n0,1\n",
            "tour.csv:1: missing column 't' (header must be t,qw,qx,qy,qz, t,pan_deg,tilt_deg or "
            "t,az_deg,el_deg)",
        ),
        ("t,pan_deg,tilt_deg\n0,1,2\n1,3\n", "tour.csv:3: missing column 'tilt_deg' (2 of 3 values)"),
        (
            "t,pan_deg,tilt_deg\n0,1,2\n# c\n0,3,4\n",
            "tour.csv:4: time 0 does not increase (previous keyframe at 0)",
        ),
        (
            "t,pan_deg,tilt_deg\n1,1,2\n0.5,3,4\n",
            "tour.csv:3: time 0.5 does not increase (previous keyframe at 1)",
        ),
        (
            "t,pan_deg,tilt_deg\n1.0000001,1,2\n1.00000010,3,4\n",
            "tour.csv:3: time 1.0000001 does not increase (previous keyframe at 1.0000001)",
        ),
        ("t,pan_deg,tilt_deg\n", "tour.csv: no keyframes"),
        ("", "tour.csv: empty file (expected a header t,qw,qx,qy,qz, t,pan_deg,tilt_deg or t,az_deg,el_deg)"),
        (
            "t,a,b\n0,1,2\n",
            "tour.csv:1: header must be t,qw,qx,qy,qz, t,pan_deg,tilt_deg or t,az_deg,el_deg, got t,a,b",
        ),
        (
            "t,pan_deg,tilt_deg\n0,0,90\n1,30,100\n",
            "tour.csv:3: tilt_deg 100 is outside [-90, 90] (tilt is elevation; looking back over the top is "
            "pan + 180)",
        ),
    ],
)
def test_csv_errors_name_file_and_line(text: str, message: str) -> None:
    with pytest.raises(InputError) as exc:
        parse_csv(text, "tour.csv")
    assert str(exc.value) == message


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '{"t": 0, "q": [1, 0, 0, 0]}\n{"t": 1, "q": [0, 0, 0, 0]}\n',
            "t.jsonl:2: the quaternion [0.0, 0.0, 0.0, 0.0] is zero and is no orientation",
        ),
        ('{"t": 0, "q": [1, 0, "x", 0]}\n', 't.jsonl:1: q[2] is not a number: "x"'),
        (
            '{"t": 0, "q": [1, 0, 0]}\n',
            "t.jsonl:1: q must be a list of 4 numbers [w, x, y, z], got [1, 0, 0]",
        ),
        ('{"q": [1, 0, 0, 0]}\n', "t.jsonl:1: missing key 't'"),
        ('{"t": 0, "pan_deg": 1}\n', "t.jsonl:1: missing key 'tilt_deg'"),
        ('{"t": 0}\n', "t.jsonl:1: missing key 'q' (or 'pan_deg' and 'tilt_deg', or 'az_deg' and 'el_deg')"),
        (
            '{"t": 0, "q": [1, 0, 0, 0]}\n{"t": 0, "q": [1, 0, 0, 0]}\n',
            "t.jsonl:2: time 0 does not increase (previous keyframe at 0)",
        ),
        ('{"t": true, "q": [1, 0, 0, 0]}\n', "t.jsonl:1: t is not a number: true"),
        ('{"t": "0.5", "q": [1, 0, 0, 0]}\n', 't.jsonl:1: t is not a number: "0.5"'),
        ('{"t": 0, "q": [1, null, 0, 0]}\n', "t.jsonl:1: q[1] is not a number: null"),
        ('{"t": 0, "pan_deg": 1e999, "tilt_deg": 0}\n', "t.jsonl:1: pan_deg is not a finite number: inf"),
        ('{"t": 0, "q": [1, 0, 0, 0]\n', "t.jsonl:1: not valid JSON: Expecting ',' delimiter"),
        ("[1, 2]\n", "t.jsonl:1: expected a JSON object, got list"),
        ("\n\n", "t.jsonl: no keyframes"),
        (
            '{"t": 0, "pan_deg": 10, "tilt_deg": -90.5}\n',
            "t.jsonl:1: tilt_deg -90.5 is outside [-90, 90] (tilt is elevation; looking back over the top is "
            "pan + 180)",
        ),
    ],
)
def test_jsonl_errors_name_file_and_line(text: str, message: str) -> None:
    with pytest.raises(InputError) as exc:
        parse_jsonl(text, "t.jsonl")
    assert str(exc.value) == message


def test_format_chosen_by_suffix_then_content() -> None:
    assert parse_keyframes('{"t": 0, "q": [1, 0, 0, 0]}\n', "tour.txt").times == (0.0,)
    assert parse_keyframes("t,pan_deg,tilt_deg\n0,0,0\n", "tour.txt").times == (0.0,)


def test_bom_and_crlf(tmp_path: Path) -> None:
    f = tmp_path / "excel.csv"
    f.write_bytes(b"\xef\xbb\xbft,pan_deg,tilt_deg\r\n0,1,2\r\n1,3,4\r\n")
    assert load_keyframes(f).times == (0.0, 1.0)


def test_load_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope\.csv: no such file$"):
        load_keyframes(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="is a directory"):
        load_keyframes(tmp_path)
    bad = tmp_path / "bin.csv"
    bad.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputError, match=r"bin\.csv: not a UTF-8 text file"):
        load_keyframes(bad)


def test_each_keyframe_knows_its_line() -> None:
    kf = parse_csv("# a tour\nt,pan_deg,tilt_deg\n0,0,0\n\n1,10,-90\n2,370,90\n", "tour.csv")
    assert kf.lines == (3, 5, 6)
    assert [kf.where(i) for i in range(3)] == ["tour.csv:3", "tour.csv:5", "tour.csv:6"]
    assert parse_jsonl('\n{"t": 0, "q": [1, 0, 0, 0]}\n', "t.jsonl").lines == (2,)
