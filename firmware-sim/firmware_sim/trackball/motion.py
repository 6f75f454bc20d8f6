"""Scripted motion: JSON lines, one report each.

Each non-empty line that does not start with ``#`` is an object::

    {"t": 0.010, "dx": 5, "dy": -3, "wheel": 0, "hwheel": 0, "buttons": [1]}

- ``t`` (required; ``time`` is accepted for it): seconds from the start of the script, non-decreasing;
- ``dx``, ``dy``, ``wheel``, ``hwheel`` (default 0): integers in the device's own counts and HID
  signs (+dx right, +dy toward the user, +wheel away from the user, +hwheel right);
- ``buttons`` (default none): pressed Button-page usages, a list (``[1, 3]``) or a bitmask integer
  (bit n-1 = Button n, as ``PointerEvent.buttons``);
- ``usages`` (optional): other usages to set, ``{"0xff000001": 1}`` (page << 16 | usage, hex string);
- or ``raw`` instead of all of the above: the report as hex (``"02 00 00 05 ..."``), sent unchanged.

Every error names the file and line.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from firmware_sim.errors import SimInputError
from firmware_sim.trackball.encoder import MotionStep

MAX_SCRIPT_SECONDS = 86400
"""The latest time a motion line may have (one day); larger or non-finite times are refused."""
MAX_TEXT_FILE_BYTES = 64 * 2**20
"""Motion scripts and recordings larger than this are refused unread."""

_MOTION_KEYS = ("dx", "dy", "wheel", "hwheel")
_ALLOWED = {"t", "time", *_MOTION_KEYS, "buttons", "usages", "raw"}


@dataclass(frozen=True)
class ScriptLine:
    """One scripted report: at ``t`` seconds, either a motion ``step`` or ``raw`` bytes."""

    t: float
    where: str
    step: MotionStep | None = None
    raw: bytes | None = None


def _int(value: Any, where: str, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SimInputError(f"{where}: {key} must be an integer, got {json.dumps(value)}")
    return value


def _buttons(value: Any, where: str) -> int:
    if isinstance(value, list):
        mask = 0
        for b in value:
            n = _int(b, where, "buttons[]")
            if not 1 <= n <= 64:
                raise SimInputError(f"{where}: button {n} is outside 1..64")
            mask |= 1 << (n - 1)
        return mask
    mask = _int(value, where, "buttons")
    if mask < 0:
        raise SimInputError(f"{where}: buttons bitmask {mask} is negative")
    return mask


def _usages(value: Any, where: str) -> dict[int, int]:
    if not isinstance(value, dict):
        raise SimInputError(f'{where}: usages must be an object like {{"0xff000001": 1}}')
    out: dict[int, int] = {}
    for k, v in value.items():
        try:
            usage = int(k, 0)
        except ValueError:
            raise SimInputError(f"{where}: usages key {k!r} is not a number (0xff000001)") from None
        if not 0 <= usage <= 0xFFFFFFFF:
            raise SimInputError(f"{where}: usages key {k!r} is outside 32 bits")
        out[usage] = _int(v, where, f"usages[{k}]")
    return out


def _raw(value: Any, where: str) -> bytes:
    if not isinstance(value, str):
        raise SimInputError(f"{where}: raw must be a hex string")
    try:
        data = bytes.fromhex(value.replace(",", " "))
    except ValueError:
        raise SimInputError(f"{where}: raw {value!r} is not hex bytes") from None
    if not data:
        raise SimInputError(f"{where}: raw is empty")
    return data


def parse_motion(text: str, name: str) -> list[ScriptLine]:
    lines: list[ScriptLine] = []
    last_t = 0.0
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        where = f"{name}:{lineno}"
        try:
            obj = json.loads(stripped)
        except json.JSONDecodeError as exc:
            raise SimInputError(f"{where}: not JSON: {exc.msg}") from None
        except ValueError as exc:  # json's int() of an integer longer than Python converts (4300 digits)
            raise SimInputError(f"{where}: not JSON: {str(exc).split(';')[0]}") from None
        except RecursionError:  # json recurses once per nested array or object
            raise SimInputError(f"{where}: not JSON: arrays or objects nested too deeply") from None
        if not isinstance(obj, dict):
            raise SimInputError(f"{where}: expected a JSON object")
        unknown = sorted(set(obj) - _ALLOWED)
        if unknown:
            raise SimInputError(f"{where}: unknown key {unknown[0]!r}")
        if "time" in obj:
            if "t" in obj:
                raise SimInputError(f"{where}: give t or time, not both")
            obj["t"] = obj.pop("time")
        if "t" not in obj:
            raise SimInputError(f"{where}: missing t (seconds)")
        t = obj["t"]
        if isinstance(t, bool) or not isinstance(t, int | float) or t != t or t < 0:
            raise SimInputError(f"{where}: t must be a number >= 0, got {json.dumps(t)}")
        if t > MAX_SCRIPT_SECONDS:  # also Infinity: umockdev's script needs whole milliseconds
            raise SimInputError(f"{where}: t {json.dumps(t)} is later than {MAX_SCRIPT_SECONDS} s (one day)")
        t = float(t)
        if t < last_t:
            raise SimInputError(f"{where}: t {t} goes back in time (previous line: {last_t})")
        last_t = t
        if "raw" in obj:
            extra = sorted(set(obj) - {"t", "raw"})
            if extra:
                raise SimInputError(f"{where}: raw cannot be combined with {extra[0]!r}")
            lines.append(ScriptLine(t, where, raw=_raw(obj["raw"], where)))
            continue
        motion = {k: _int(obj.get(k, 0), where, k) for k in _MOTION_KEYS}
        step = MotionStep(
            dx=motion["dx"],
            dy=motion["dy"],
            wheel=motion["wheel"],
            hwheel=motion["hwheel"],
            buttons=_buttons(obj.get("buttons", []), where),
            usages=_usages(obj.get("usages", {}), where),
        )
        lines.append(ScriptLine(t, where, step=step))
    if not lines:
        raise SimInputError(f"{name}: no motion lines")
    return lines


def load_motion(path: str | Path) -> list[ScriptLine]:
    p = Path(path)
    return parse_motion(read_text_file(p, "motion script"), str(p))


def read_text_file(p: Path, what: str) -> str:
    """The UTF-8 text of ``p`` (at most :data:`MAX_TEXT_FILE_BYTES`); one-line SimInputError otherwise."""
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_TEXT_FILE_BYTES + 1)  # bounded: /dev/zero is refused, not read forever
    except OSError as exc:
        raise SimInputError(f"{p}: cannot read {what}: {exc.strerror or exc}") from None
    if len(raw) > MAX_TEXT_FILE_BYTES:
        raise SimInputError(f"{p}: larger than {MAX_TEXT_FILE_BYTES // 2**20} MiB, not a {what}")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SimInputError(f"{p}: cannot read {what}: not UTF-8 text") from None
