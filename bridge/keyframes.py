"""Orientation keyframes (camera tours): parsing CSV and JSON Lines files.

Formats (one keyframe per line, times in seconds, strictly increasing):

- CSV with a header naming the columns, either ``t,qw,qx,qy,qz`` (a scalar-first quaternion, camera ->
  world), ``t,pan_deg,tilt_deg`` or ``t,az_deg,el_deg`` (a direction: azimuth clockwise from true north,
  elevation up from the horizon). Columns may come in any order; other columns are ignored. Blank lines
  and lines starting with ``#`` are skipped.
- JSON Lines, one object per line: ``{"t": 0.0, "q": [w, x, y, z]}``,
  ``{"t": 0.0, "pan_deg": 10, "tilt_deg": 5}`` or ``{"t": 0.0, "az_deg": 120, "el_deg": 30}``. Blank lines
  are skipped; one file keeps to one form.

Quaternions are normalized on load. Azimuth/elevation keyframes are kept as directions (``azel``, rad):
which pose reaches them (the flip over the top, the pan equivalent on a multi-turn pan) is the look
planner's to decide for the rig (:func:`bridge.tour.plan_azel_tour`). Every problem (a zero quaternion, a
value that is not a finite number, an elevation outside [-90, 90], a missing column or key, a time that
does not increase, an empty file) raises :class:`InputError` whose message starts with ``FILE:LINE:``.

Parsing is pure (text in, keyframes out); :func:`load_keyframes` is the only function here that reads a file.
"""

from __future__ import annotations

import collections
import csv
import json
import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path

from bridge.errors import InputError
from bridge.rotation.gimbal import quat_from_pan_tilt
from bridge.rotation.quaternion import Quat

QUAT_COLUMNS = ("t", "qw", "qx", "qy", "qz")
PAN_TILT_COLUMNS = ("t", "pan_deg", "tilt_deg")
AZEL_COLUMNS = ("t", "az_deg", "el_deg")
FORMS = "t,qw,qx,qy,qz, t,pan_deg,tilt_deg or t,az_deg,el_deg"


@dataclass(frozen=True)
class Keyframes:
    """A tour: strictly increasing times (s) and unit quaternions (camera -> world), as given; or, for
    azimuth/elevation keyframes, ``azel`` directions (rad) and no quaternions."""

    times: tuple[float, ...]
    quats: tuple[Quat, ...]
    source: str
    #: each keyframe's line in the file (for errors that name it); empty for keyframes not from a file
    lines: tuple[int, ...] = ()
    #: ``(az, el)`` (rad) of each keyframe of an az/el file (then ``quats`` is empty)
    azel: tuple[tuple[float, float], ...] = ()

    @property
    def is_azel(self) -> bool:
        return bool(self.azel)

    def where(self, i: int) -> str:
        """``FILE:LINE`` of keyframe ``i`` (``FILE`` alone when the line is not known)."""
        return f"{self.source}:{self.lines[i]}" if i < len(self.lines) else self.source

    def __len__(self) -> int:
        return len(self.times)


def _json_number(value: object, where: str, field: str) -> float:
    # JSON numbers only: a string such as "0.5", a bool or null is not a number in JSON.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: {field} is not a number: {json.dumps(value)}")
    return _number(value, where, field)


def _number(text: object, where: str, field: str) -> float:
    if isinstance(text, bool) or not isinstance(text, (int, float, str)):
        raise InputError(f"{where}: {field} is not a number: {text!r}")
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: {field} is not a number: {text!r}") from None
    except OverflowError:  # a JSON integer beyond the float range
        raise InputError(
            f"{where}: {field} is not a finite number: an integer of {len(str(text))} digits"
        ) from None
    if not math.isfinite(value):
        raise InputError(f"{where}: {field} is not a finite number: {text!r}")
    return value


def _unit(q: tuple[float, float, float, float], where: str) -> Quat:
    n = math.hypot(*q)
    if not n > 0.0 or not math.isfinite(n):
        raise InputError(f"{where}: the quaternion {list(q)} is zero and is no orientation")
    w, x, y, z = q
    return (w / n, x / n, y / n, z / n)


def _short(x: float) -> str:
    """Shortest round-trip text of ``x``, without a trailing ``.0`` (``1.0000001``, ``0.5``, ``3``)."""
    text = repr(x)
    return text[:-2] if text.endswith(".0") else text


class _Builder:
    def __init__(self, source: str) -> None:
        self.source = source
        self.times: list[float] = []
        self.quats: list[Quat] = []
        self.azel: list[tuple[float, float]] = []
        self.lines: list[int] = []

    def add(self, lineno: int, t: float, q: Quat | tuple[float, float]) -> None:
        where = f"{self.source}:{lineno}"
        if self.times and not t > self.times[-1]:
            raise InputError(
                f"{where}: time {_short(t)} does not increase (previous keyframe at {_short(self.times[-1])})"
            )
        if len(q) == 2:
            if self.quats:
                raise InputError(
                    f"{where}: az_deg/el_deg after quaternion or pan/tilt keyframes; keep one form"
                )
            self.azel.append((q[0], q[1]))
        else:
            if self.azel:
                raise InputError(f"{where}: a quaternion or pan/tilt after az/el keyframes; keep one form")
            self.quats.append((q[0], q[1], q[2], q[3]))
        self.times.append(t)
        self.lines.append(lineno)

    def build(self) -> Keyframes:
        if not self.times:
            raise InputError(f"{self.source}: no keyframes")
        if not math.isfinite(self.times[-1] - self.times[0]):  # a tour's duration is a float too
            raise InputError(f"{self.source}: the keyframe times span more seconds than a float holds")
        return Keyframes(
            tuple(self.times), tuple(self.quats), self.source, tuple(self.lines), azel=tuple(self.azel)
        )


def _pan_tilt(pan_deg: float, tilt_deg: float, where: str) -> Quat:
    if not -90.0 <= tilt_deg <= 90.0:
        # tilt is elevation (the design's convention): a camera looking over the top is pan + 180
        raise InputError(
            f"{where}: tilt_deg {_short(tilt_deg)} is outside [-90, 90] (tilt is elevation; "
            "looking back over the top is pan + 180)"
        )
    return quat_from_pan_tilt(math.radians(pan_deg), math.radians(tilt_deg))


def _az_el(az_deg: float, el_deg: float, where: str) -> tuple[float, float]:
    """A direction in degrees -> ``(az, el)`` rad (azimuth taken mod 360; +-90 exact)."""
    if not -90.0 <= el_deg <= 90.0:
        raise InputError(
            f"{where}: el_deg {_short(el_deg)} is outside [-90, 90] (elevation above the horizon)"
        )
    el = math.copysign(math.pi / 2, el_deg) if abs(el_deg) == 90.0 else math.radians(el_deg)
    return (math.radians(az_deg % 360.0), el)


def parse_csv(text: str, source: str) -> Keyframes:
    """Parse CSV keyframes (see the module docstring). ``source`` names the file in errors."""
    lines = text.splitlines()
    builder = _Builder(source)
    header: list[str] | None = None
    columns: dict[str, int] = {}
    form = "pan_tilt"
    wanted: tuple[str, ...]
    for lineno, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        where = f"{source}:{lineno}"
        try:
            cells = [c.strip() for c in next(csv.reader([line]))]
        except csv.Error as exc:
            raise InputError(f"{where}: {exc}") from None
        if header is None:
            header = [c.lower() for c in cells]
            columns = {name: i for i, name in enumerate(header)}
            counts = collections.Counter(header)  # linear: a header may have 100k columns
            twice = sorted({c for c in (*QUAT_COLUMNS, *PAN_TILT_COLUMNS, *AZEL_COLUMNS) if counts[c] > 1})
            if twice:
                raise InputError(f"{where}: column {twice[0]!r} appears twice in the header")
            forms = [
                (name, cols)
                for name, cols in (
                    ("quaternion", QUAT_COLUMNS),
                    ("pan/tilt", PAN_TILT_COLUMNS),
                    ("az/el", AZEL_COLUMNS),
                )
                if any(c in columns for c in cols[1:])
            ]
            if len(forms) > 1:
                raise InputError(
                    f"{where}: the header has both {forms[0][0]} and {forms[1][0]} columns; keep one form "
                    f"({FORMS})"
                )
            if "t" not in columns:
                raise InputError(f"{where}: missing column 't' (header must be {FORMS})")
            if not forms:
                raise InputError(f"{where}: header must be {FORMS}, got {','.join(cells)}")
            form = {"quaternion": "quat", "pan/tilt": "pan_tilt", "az/el": "azel"}[forms[0][0]]
            wanted = forms[0][1]
            for name in wanted:
                if name not in columns:
                    raise InputError(f"{where}: missing column {name!r}")
            continue
        if len(cells) < len(header):
            missing = header[len(cells)]
            raise InputError(f"{where}: missing column {missing!r} ({len(cells)} of {len(header)} values)")
        if len(cells) > len(header):
            raise InputError(f"{where}: {len(cells)} values for {len(header)} columns")
        t = _number(cells[columns["t"]], where, "t")
        q: Quat | tuple[float, float]
        if form == "quat":
            w, x, y, z = (_number(cells[columns[c]], where, c) for c in QUAT_COLUMNS[1:])
            q = _unit((w, x, y, z), where)
        elif form == "azel":
            az = _number(cells[columns["az_deg"]], where, "az_deg")
            q = _az_el(az, _number(cells[columns["el_deg"]], where, "el_deg"), where)
        else:
            pan = _number(cells[columns["pan_deg"]], where, "pan_deg")
            tilt = _number(cells[columns["tilt_deg"]], where, "tilt_deg")
            q = _pan_tilt(pan, tilt, where)
        builder.add(lineno, t, q)
    if header is None:
        raise InputError(f"{source}: empty file (expected a header {FORMS})")
    return builder.build()


_JSON_FORMS = (
    ("q", ("q",)),
    ("pan_deg and tilt_deg", ("pan_deg", "tilt_deg")),
    ("az_deg and el_deg", ("az_deg", "el_deg")),
)


def parse_jsonl(text: str, source: str) -> Keyframes:
    """Parse JSON Lines keyframes (see the module docstring). ``source`` names the file in errors."""
    builder = _Builder(source)
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{source}:{lineno}"
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}: not valid JSON: {exc.msg}") from None
        except ValueError as exc:  # json's int() of an integer longer than Python converts (4300 digits)
            raise InputError(f"{where}: not valid JSON: {str(exc).split(';')[0]}") from None
        except RecursionError:  # json recurses once per nested array or object
            raise InputError(f"{where}: not valid JSON: arrays or objects nested too deeply") from None
        if not isinstance(obj, dict):
            raise InputError(f"{where}: expected a JSON object, got {type(obj).__name__}")
        if "t" not in obj:
            raise InputError(f"{where}: missing key 't'")
        t = _json_number(obj["t"], where, "t")
        given = [name for name, keys in _JSON_FORMS if any(k in obj for k in keys)]
        if len(given) > 1:
            raise InputError(f"{where}: give {' or '.join(given)}, not both")
        q: Quat | tuple[float, float]
        if "az_deg" in obj or "el_deg" in obj:
            for key in ("az_deg", "el_deg"):
                if key not in obj:
                    raise InputError(f"{where}: missing key {key!r}")
            q = _az_el(
                _json_number(obj["az_deg"], where, "az_deg"),
                _json_number(obj["el_deg"], where, "el_deg"),
                where,
            )
        elif "q" in obj:
            raw = obj["q"]
            if not isinstance(raw, list) or len(raw) != 4:
                raise InputError(f"{where}: q must be a list of 4 numbers [w, x, y, z], got {raw!r}")
            w, x, y, z = (_json_number(v, where, f"q[{i}]") for i, v in enumerate(raw))
            q = _unit((w, x, y, z), where)
        elif "pan_deg" in obj or "tilt_deg" in obj:
            for key in ("pan_deg", "tilt_deg"):
                if key not in obj:
                    raise InputError(f"{where}: missing key {key!r}")
            q = _pan_tilt(
                _json_number(obj["pan_deg"], where, "pan_deg"),
                _json_number(obj["tilt_deg"], where, "tilt_deg"),
                where,
            )
        else:
            raise InputError(
                f"{where}: missing key 'q' (or 'pan_deg' and 'tilt_deg', or 'az_deg' and 'el_deg')"
            )
        builder.add(lineno, t, q)
    return builder.build()


def parse_keyframes(text: str, source: str) -> Keyframes:
    """Parse keyframes, choosing the format by the file name (``.csv``, ``.jsonl``/``.ndjson``/``.json``)
    or, for other names, by the first non-blank character (``{`` means JSON Lines)."""
    suffix = Path(source).suffix.lower()
    if suffix == ".csv":
        return parse_csv(text, source)
    if suffix in (".jsonl", ".ndjson", ".json"):
        return parse_jsonl(text, source)
    first = next((line.lstrip()[:1] for line in text.splitlines() if line.strip()), "")
    return parse_jsonl(text, source) if first == "{" else parse_csv(text, source)


MAX_KEYFRAME_FILE_BYTES = 64 * 2**20
"""Keyframe files larger than this are refused before parsing (a tour is kilobytes, not gigabytes)."""


def read_text_file(path: str | Path, limit: int, what: str, *, regular_only: bool = False) -> str:
    """A UTF-8 text file of at most ``limit`` bytes, read without ever blocking on it: ``regular_only``
    refuses anything but a regular file (a FIFO without a writer, a device) before reading it, as the
    daemon does for the files its clients name. Every problem is an :class:`InputError` naming the file."""
    source = str(path)
    try:
        flags = os.O_RDONLY | os.O_CLOEXEC | (os.O_NONBLOCK if regular_only else 0)
        fd = os.open(path, flags)
        try:
            st = os.fstat(fd)
            if stat.S_ISDIR(st.st_mode):
                raise InputError(f"{source}: is a directory, not {what}")
            if regular_only and not stat.S_ISREG(st.st_mode):
                raise InputError(f"{source}: not a regular file (a FIFO, a socket or a device), not {what}")
            if stat.S_ISREG(st.st_mode) and st.st_size > limit:
                raise InputError(f"{source}: larger than {limit // 2**20} MiB, not {what}")
            with os.fdopen(fd, "rb", closefd=False) as fh:
                raw = fh.read(limit + 1)  # bounded: /dev/zero or a huge file is refused
        finally:
            os.close(fd)
        if len(raw) > limit:
            raise InputError(f"{source}: larger than {limit // 2**20} MiB, not {what}")
        return raw.decode("utf-8-sig")  # a BOM (Excel) is not data
    except FileNotFoundError:
        raise InputError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{source}: is a directory, not {what}") from None
    except UnicodeDecodeError:
        raise InputError(f"{source}: not a UTF-8 text file") from None
    except OSError as exc:
        raise InputError(f"{source}: cannot read: {exc.strerror}") from None


def load_keyframes(path: str | Path, *, regular_only: bool = False) -> Keyframes:
    """Read and parse a keyframe file; unreadable files raise :class:`InputError` naming them.
    ``regular_only``: refuse anything but a regular file (the daemon's ``replay``)."""
    text = read_text_file(path, MAX_KEYFRAME_FILE_BYTES, "a keyframe file", regular_only=regular_only)
    return parse_keyframes(text, str(path))
