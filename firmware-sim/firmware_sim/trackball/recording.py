"""Read hid-recorder's text format (what ``hid-recorder`` and ``bridge hid record`` write)::

    # comments
    R: 75 05 01 09 02 ...        descriptor: length, then the bytes in hex
    N: Kensington SlimBlade      device name
    I: 3 047d 2041               bus, vendor, product (hex)
    P: usb-0000:00:14.0-2/input0 physical path (ignored)
    E: 000000.012000 5 00 05 fd 00 00   timestamp sec.usec, length, report bytes (hex)

Only single-device recordings are read (a ``D: 1`` line is an error naming it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from firmware_sim.errors import SimInputError
from firmware_sim.trackball.motion import MAX_SCRIPT_SECONDS, read_text_file


@dataclass(frozen=True)
class RecordedEvent:
    t: float
    data: bytes
    where: str


@dataclass
class Recording:
    descriptor: bytes | None = None
    name: str | None = None
    bus: int | None = None
    vendor_id: int | None = None
    product_id: int | None = None
    events: list[RecordedEvent] = field(default_factory=list)


def _hex_bytes(tokens: list[str], where: str) -> bytes:
    try:
        return bytes(int(tok, 16) for tok in tokens)
    except ValueError:
        bad = next(tok for tok in tokens if not _is_hex_byte(tok))
        raise SimInputError(f"{where}: {bad!r} is not a hex byte") from None


def _is_hex_byte(tok: str) -> bool:
    try:
        return 0 <= int(tok, 16) <= 0xFF
    except ValueError:
        return False


def _length_and_bytes(body: str, where: str, what: str) -> bytes:
    tokens = body.split()
    if not tokens:
        raise SimInputError(f"{where}: {what} has no length")
    try:
        length = int(tokens[0])
    except ValueError:
        raise SimInputError(f"{where}: {what} length {tokens[0]!r} is not a number") from None
    data = _hex_bytes(tokens[1:], where)
    if len(data) != length:
        raise SimInputError(f"{where}: {what} says {length} bytes but holds {len(data)}")
    return data


def parse_recording(text: str, name: str) -> Recording:
    rec = Recording()
    for lineno, line in enumerate(text.splitlines(), start=1):
        where = f"{name}:{lineno}"
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        tag, sep, body = stripped.partition(":")
        body = body.strip()
        if not sep or len(tag) != 1:
            raise SimInputError(f"{where}: expected a line 'X: ...' (R, N, I, P, D or E)")
        if tag == "R":
            if rec.descriptor is not None:
                raise SimInputError(f"{where}: a second R: line (one device per recording)")
            rec.descriptor = _length_and_bytes(body, where, "R:")
        elif tag == "N":
            rec.name = body
        elif tag == "I":
            parts = body.split()
            if len(parts) != 3:
                raise SimInputError(f"{where}: I: needs 'bus vendor product' in hex")
            try:
                rec.bus, rec.vendor_id, rec.product_id = (int(p, 16) for p in parts)
            except ValueError:
                raise SimInputError(f"{where}: I: {body!r} is not three hex numbers") from None
        elif tag == "P":
            continue
        elif tag == "D":
            if body.strip() != "0":
                raise SimInputError(f"{where}: D: {body} (only single-device recordings are supported)")
        elif tag == "E":
            stamp, _, rest = body.partition(" ")
            sec, dot, usec = stamp.partition(".")
            if not (dot and sec.isascii() and sec.isdigit() and usec.isascii() and usec.isdigit()):
                raise SimInputError(f"{where}: E: timestamp {stamp!r} is not sec.usec")
            try:
                t = int(sec) + int(usec) / 1_000_000
            except (ValueError, OverflowError):  # thousands of digits: int() or the float refuses them
                t = math.inf
            if t > MAX_SCRIPT_SECONDS:
                raise SimInputError(
                    f"{where}: E: timestamp {stamp} is later than {MAX_SCRIPT_SECONDS} s (one day)"
                )
            if rec.events and t < rec.events[-1].t:
                raise SimInputError(f"{where}: E: timestamp {stamp} goes back in time")
            data = _length_and_bytes(rest, where, "E:")
            if not data:
                raise SimInputError(f"{where}: E: empty report")
            rec.events.append(RecordedEvent(t, data, where))
        else:
            raise SimInputError(f"{where}: unknown line type {tag!r}:")
    if not rec.events:
        raise SimInputError(f"{name}: no E: events")
    return rec


def load_recording(path: str | Path) -> Recording:
    p = Path(path)
    return parse_recording(read_text_file(p, "recording"), str(p))
