"""Two-line element sets: parsing a TLE file (pure, text in) and reading one (a small separate function).

A file holds element sets of three lines (a name line, then lines 1 and 2, as CelesTrak serves them; a
Space-Track name line ``0 NAME`` loses its ``0 ``) or of two (no name: the set is called ``NORAD
<catalog number>``). Trailing spaces and blank lines are ignored. Each line 1 and 2 is checked: its number,
its modulo-10 checksum, the same catalog number on both. A problem is an :class:`InputError` naming
``FILE:LINE``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from bridge.errors import InputError

__all__ = ["MAX_TLE_BYTES", "Tle", "load_tle", "parse_tle", "read_tle_file", "select_tle"]

MAX_TLE_BYTES = 16 << 20
"""The largest TLE file read (CelesTrak's whole active catalogue is about 2 MB)."""


@dataclass(frozen=True)
class Tle:
    """One element set: its ``name``, lines 1 and 2 as given, and where it came from (``source``, the line
    number of its line 1)."""

    name: str
    line1: str
    line2: str
    source: str = "<tle>"
    lineno: int = 0

    @property
    def catalog(self) -> str:
        """The catalog number as written (five characters, Alpha-5 letters included)."""
        return self.line1[2:7].strip()


def _checksum(line: str) -> int:
    return sum(int(c) if c.isdigit() else 1 if c == "-" else 0 for c in line[:68]) % 10


def _check_line(line: str, number: str, where: str) -> None:
    if not line.startswith(number + " "):
        raise InputError(f"{where}: expected TLE line {number}, got {line[:24]!r}")
    if len(line) != 69:
        raise InputError(f"{where}: TLE line {number} has {len(line)} characters, not 69")
    if not line[68].isdigit() or int(line[68]) != _checksum(line):
        raise InputError(
            f"{where}: TLE line {number} checksum {line[68]!r} does not match its digits ({_checksum(line)})"
        )


def parse_tle(text: str, source: str = "<tle>") -> tuple[Tle, ...]:
    """Every element set of a TLE file's ``text``; ``source`` names the file in errors."""
    lines = [(i, line.rstrip()) for i, line in enumerate(text.splitlines(), start=1)]
    lines = [(i, line) for i, line in lines if line]
    out: list[Tle] = []
    k = 0
    while k < len(lines):
        i, line = lines[k]
        name: str | None = None
        follows_2 = k + 1 < len(lines) and lines[k + 1][1].startswith("2 ")
        if not (line.startswith("1 ") and (len(line) == 69 or follows_2)):
            name = line[2:].strip() if line.startswith("0 ") else line.strip()
            k += 1
            if k >= len(lines):
                raise InputError(f"{source}:{i}: name line {line!r} has no element set after it")
        i1, l1 = lines[k]
        _check_line(l1, "1", f"{source}:{i1}")
        if k + 1 >= len(lines):
            raise InputError(f"{source}:{i1}: TLE line 1 has no line 2 after it")
        i2, l2 = lines[k + 1]
        _check_line(l2, "2", f"{source}:{i2}")
        if l1[2:7] != l2[2:7]:
            raise InputError(
                f"{source}:{i2}: line 2 is of catalog number {l2[2:7].strip()}, line 1 of {l1[2:7].strip()}"
            )
        out.append(Tle(name or f"NORAD {l1[2:7].strip()}", l1, l2, source, i1))
        k += 2
    if not out:
        raise InputError(f"{source}: no element sets (a TLE file has a name line, then lines 1 and 2)")
    return tuple(out)


def select_tle(tles: Sequence[Tle], name: str | None = None) -> Tle:
    """The element set called ``name`` (trailing spaces ignored), or the first one without a name."""
    if not tles:
        raise InputError("no element sets")
    if name is None:
        return tles[0]
    wanted = name.rstrip()
    for tle in tles:
        if wanted in (tle.name, f"0 {tle.name}"):
            return tle
    names = [t.name for t in tles[:5]]
    more = f" and {len(tles) - 5} more" if len(tles) > 5 else ""
    raise InputError(f"{tles[0].source}: no satellite named {wanted!r} (it has {', '.join(names)}{more})")


def read_tle_file(path: str | os.PathLike[str]) -> str:
    """The text of the TLE file at ``path`` (UTF-8, at most :data:`MAX_TLE_BYTES`); errors name it."""
    name = os.fspath(path)
    p = Path(path)
    try:
        if p.is_dir():
            raise InputError(f"{name}: is a directory, not a TLE file")
        with p.open("rb") as fh:
            data = fh.read(MAX_TLE_BYTES + 1)
    except FileNotFoundError:
        raise InputError(f"{name}: no such file") from None
    except OSError as exc:
        raise InputError(f"{name}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_TLE_BYTES:
        raise InputError(f"{name}: larger than {MAX_TLE_BYTES} bytes; not a TLE file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{name}: not UTF-8 text (byte {exc.start})") from None


def load_tle(path: str | os.PathLike[str], name: str | None = None) -> Tle:
    """Read, parse and select: the element set ``name`` of the file at ``path`` (the first without a
    name). The daemon calls this off its loop."""
    return select_tle(parse_tle(read_tle_file(path), os.fspath(path)), name)
