"""Read a report descriptor file: raw binary (as sysfs ``report_descriptor`` holds it) or hex text.

Hex text: bytes as ``0x05, 0x01``, ``05 01`` or ``0501``, any separators, ``#`` starts a comment
(the format of ``shared/data/hid-descriptors/``). A file that is not text (it holds control bytes other than
whitespace, or is not UTF-8) is taken as raw binary.
"""

from __future__ import annotations

import re
from pathlib import Path

from firmware_sim.errors import SimInputError

_TOKEN = re.compile(r"[^\s,;:{}\[\]()]+")
_HEX_BYTE = re.compile(r"0[xX]([0-9a-fA-F]{1,2})|((?:[0-9a-fA-F]{2})+)")


def _looks_like_text(data: bytes) -> bool:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return all(ch >= " " or ch in "\t\r\n" for ch in text)


def parse_descriptor_text(text: str, name: str) -> bytes:
    out = bytearray()
    for lineno, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0]
        for token in _TOKEN.findall(body):
            m = _HEX_BYTE.fullmatch(token)
            if m is None:
                raise SimInputError(f"{name}:{lineno}: {token!r} is not a hex byte (0x05 or 05)")
            if m.group(1) is not None:
                out.append(int(m.group(1), 16))
            else:
                out += bytes.fromhex(m.group(2))
    if not out:
        raise SimInputError(f"{name}: no descriptor bytes")
    return bytes(out)


MAX_DESCRIPTOR_FILE_BYTES = 1024 * 1024
"""Descriptor files larger than this are refused unread (a descriptor is at most 4096 bytes)."""


def load_descriptor(path: str | Path) -> bytes:
    """The descriptor bytes of ``path``; a one-line :class:`SimInputError` naming the file when bad."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_DESCRIPTOR_FILE_BYTES + 1)  # bounded: /dev/zero is refused, not read forever
    except OSError as exc:
        raise SimInputError(f"{p}: cannot read descriptor: {exc.strerror or exc}") from None
    if len(data) > MAX_DESCRIPTOR_FILE_BYTES:
        raise SimInputError(
            f"{p}: larger than {MAX_DESCRIPTOR_FILE_BYTES // 1024} KiB, not a report descriptor"
        )
    if not data:
        raise SimInputError(f"{p}: empty descriptor file")
    if _looks_like_text(data):
        return parse_descriptor_text(data.decode("utf-8"), str(p))
    return data
