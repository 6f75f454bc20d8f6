"""TLE files: 3-line and 2-line sets, names with trailing spaces, checksums, selection, reading."""

from __future__ import annotations

from pathlib import Path

import pytest

from bridge.errors import InputError
from bridge.pointing.tle import load_tle, parse_tle, read_tle_file, select_tle

ISS = (
    "1 25544U 98067A   18135.61844383  .00002728  00000-0  48567-4 0  9998",
    "2 25544  51.6402 181.0633 0004018  88.8954  22.2246 15.54059185113452",
)
FLOCK = (
    "1 41483U 98067JD  18135.38689952  .00096183  14684-4  28212-3 0  9990",
    "2 41483  51.6270 103.3896 0004826  61.7810 298.3684 15.92672255114129",
)
CELESTRAK = (
    f"ISS (ZARYA)             \n{ISS[0]}\n{ISS[1]}\nFLOCK 2E-1              \r\n{FLOCK[0]}\n{FLOCK[1]}\n"
)


def test_three_line_sets_with_trailing_spaces() -> None:
    iss, flock = parse_tle(CELESTRAK, "stations.txt")
    assert (iss.name, iss.line1, iss.line2, iss.source, iss.lineno) == (
        "ISS (ZARYA)",
        *ISS,
        "stations.txt",
        2,
    )
    assert (flock.name, flock.catalog, flock.lineno) == ("FLOCK 2E-1", "41483", 5)


def test_two_line_sets_and_space_track_names() -> None:
    two = parse_tle(f"{ISS[0]}\n{ISS[1]}\n\n{FLOCK[0]}\n{FLOCK[1]}\n")
    assert [t.name for t in two] == ["NORAD 25544", "NORAD 41483"]
    three = parse_tle(f"0 ISS (ZARYA)\n{ISS[0]}\n{ISS[1]}\n")
    assert three[0].name == "ISS (ZARYA)"


def test_selection_by_name_or_the_first() -> None:
    tles = parse_tle(CELESTRAK, "stations.txt")
    assert select_tle(tles).name == "ISS (ZARYA)"
    assert select_tle(tles, "FLOCK 2E-1   ").catalog == "41483"
    assert select_tle(tles, "0 FLOCK 2E-1").catalog == "41483"
    with pytest.raises(InputError) as err:
        select_tle(tles, "HUBBLE")
    assert str(err.value) == "stations.txt: no satellite named 'HUBBLE' (it has ISS (ZARYA), FLOCK 2E-1)"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "t.txt: no element sets (a TLE file has a name line, then lines 1 and 2)"),
        ("ISS\n", "t.txt:1: name line 'ISS' has no element set after it"),
        (f"ISS\n{ISS[0]}\n", "t.txt:2: TLE line 1 has no line 2 after it"),
        (f"ISS\n{ISS[1]}\n{ISS[0]}\n", "t.txt:2: expected TLE line 1, got '2 25544  51.6402 181.063'"),
        (
            f"ISS\n{ISS[0][:-1]}7\n{ISS[1]}\n",
            "t.txt:2: TLE line 1 checksum '7' does not match its digits (8)",
        ),
        (f"ISS\n{ISS[0][:60]}\n{ISS[1]}\n", "t.txt:2: TLE line 1 has 60 characters, not 69"),
        (f"ISS\n{ISS[0]}\n{FLOCK[1]}\n", "t.txt:3: line 2 is of catalog number 41483, line 1 of 25544"),
    ],
)
def test_bad_files_name_the_line(text: str, message: str) -> None:
    with pytest.raises(InputError) as err:
        parse_tle(text, "t.txt")
    assert str(err.value) == message


def test_reading(tmp_path: Path) -> None:
    path = tmp_path / "stations.txt"
    path.write_text(CELESTRAK)
    assert read_tle_file(path) == CELESTRAK
    assert load_tle(path, "FLOCK 2E-1").source == str(path)
    with pytest.raises(InputError, match=r"nope.txt: no such file$"):
        read_tle_file(tmp_path / "nope.txt")
    with pytest.raises(InputError, match=r": is a directory, not a TLE file$"):
        read_tle_file(tmp_path)
    (tmp_path / "bin.txt").write_bytes(b"\xff\xfe")
    with pytest.raises(InputError, match=r"bin.txt: not UTF-8 text \(byte 0\)$"):
        read_tle_file(tmp_path / "bin.txt")
