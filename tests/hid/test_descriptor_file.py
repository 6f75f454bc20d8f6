"""Reading descriptor files: raw binary, hex text in its spellings, hid-recorder files, exact errors."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from bridge.errors import InputError
from bridge.hid import parse_descriptor, read_descriptor_file
from bridge.hid.descriptor_file import load_descriptor_file, parse_descriptor_text

DATA = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors"
FILES = sorted(DATA.glob("*.txt"))

C077 = bytes.fromhex(
    "05 01 09 02 a1 01 09 01 a1 00 05 09 19 01 29 03 15 00 25 01 95 08 75 01 81 02 05 01 09 30 09 31"
    " 09 38 15 81 25 7f 75 08 95 03 81 06 c0 c0"
)


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_every_shared_file_reads_to_its_declared_length(path: Path) -> None:
    declared = re.search(r"^# length: (\d+) bytes", path.read_text(), re.MULTILINE)
    assert declared is not None
    data = read_descriptor_file(path)
    assert len(data) == int(declared.group(1))
    parse_descriptor(data)


def test_the_c077_file_holds_the_known_bytes() -> None:
    assert read_descriptor_file(DATA / "logitech_c077_m105_bootlike.txt") == C077


def test_raw_binary_file(tmp_path: Path) -> None:
    p = tmp_path / "report_descriptor"
    p.write_bytes(C077)
    src = load_descriptor_file(p)
    assert src.data == C077 and src.lines is None
    assert src.where(7) == str(p)


@pytest.mark.parametrize(
    "text",
    [
        "0x05, 0x01, 0x09, 0x02\n0xa1, 0x01",
        "05 01 09 02 a1 01",
        "05010902a101",
        "05:01:09:02:A1:01",
        "# comment 0x99\n05 01 # trailing comment ff\n\n  09 02\ta1 01\r\n",
        "{ 0x5, 0x1, 0X09, 0x02, 0xA1, 0x01 };",
        "\ufeff05 01 09 02 a1 01\n",  # UTF-8 byte-order mark
        "0x05, 0x01,  // Usage Page (Generic Desktop)\n0x09, 0x02,  /* Usage (Mouse) */ 0xa1, 0x01,\n",
        "/* a C array\n   0xff, 0xff */\n0x05, 0x01, 0x09, 0x02, 0xa1, 0x01 /* end */",
    ],
)
def test_text_spellings(text: str) -> None:
    assert parse_descriptor_text(text, "d.txt").data == bytes.fromhex("05 01 09 02 a1 01")


def test_text_lines_are_tracked(tmp_path: Path) -> None:
    p = tmp_path / "d.txt"
    p.write_text("# header\n05 01\n09 02 a1 01\n")
    src = load_descriptor_file(p)
    assert src.lines == (2, 2, 3, 3, 3, 3)
    assert src.where(4) == f"{p}:3"


def test_non_ascii_comments_are_still_text(tmp_path: Path) -> None:
    p = tmp_path / "d.txt"
    p.write_text("# Pettenò's ELECOM fix\n05 01\n", encoding="utf-8")
    assert read_descriptor_file(p) == b"\x05\x01"


def test_hid_recorder_file(tmp_path: Path) -> None:
    p = tmp_path / "rec.hid"
    p.write_text("# recorded\nR: 6 05 01 09 02 a1 01\nN: Some Mouse\nI: 3 046d c534\nE: 0.000000 2 01 02\n")
    assert read_descriptor_file(p) == bytes.fromhex("05 01 09 02 a1 01")
    # hid-decode / hid-recorder output: the commented byte listing is ignored, the R: line is the descriptor
    p.write_text("# Mouse\n# 0x05, 0x01,  // Usage Page (Generic Desktop)  0\n#\nR: 6 05 01 09 02 a1 01\n")
    assert read_descriptor_file(p) == bytes.fromhex("05 01 09 02 a1 01")
    p.write_text("R: 7 05 01 09 02 a1 01\n")
    with pytest.raises(InputError) as exc:
        read_descriptor_file(p)
    assert str(exc.value) == f"{p}:1: R: line declares 7 bytes but holds 6"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("05 01\n09 zz\n", "d.txt:2: 'zz' is not a hex byte (write 0x05 or 05)"),
        ("05 1\n", "d.txt:1: '1' is not a hex byte (write 0x05 or 05)"),
        ("0x0501\n", "d.txt:1: '0x0501' is not a hex byte (write 0x05 or 05)"),
        ("# only a comment\n\n", "d.txt: no descriptor bytes in the file"),
    ],
)
def test_text_errors_name_file_and_line(text: str, message: str) -> None:
    with pytest.raises(InputError) as exc:
        parse_descriptor_text(text, "d.txt")
    assert str(exc.value) == message


def test_missing_and_empty_files(tmp_path: Path) -> None:
    missing = tmp_path / "nope.txt"
    with pytest.raises(InputError) as exc:
        read_descriptor_file(missing)
    assert str(exc.value) == f"{missing}: cannot read descriptor file: No such file or directory"
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    with pytest.raises(InputError) as exc2:
        read_descriptor_file(empty)
    assert str(exc2.value) == f"{empty}: the file is empty"
