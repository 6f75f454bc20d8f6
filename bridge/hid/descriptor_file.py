"""Read a report descriptor FILE: raw binary or text of hex bytes.

- Raw binary, as ``/sys/class/hidraw/hidrawN/device/report_descriptor`` holds it.
- Text: hex bytes written ``0x05, 0x01`` or ``05 01`` (or run together, ``0501``), any separators
  (spaces, commas, colons, semicolons, braces), ``#`` starts a comment to the end of the line; C
  comments (``// ...`` and ``/* ... */``) are comments too, so a C array pasted from kernel or firmware
  source reads as it is. A UTF-8 byte-order mark is skipped.
- A hid-recorder file (``R: <length> 05 01 ...`` line): the ``R:`` line is the descriptor.

A file is binary when it holds a control byte other than tab, newline and carriage return, or is not
UTF-8; every real descriptor does: it starts with an item prefix like 0x05 or 0x06.
Errors are :class:`bridge.errors.InputError` naming the file and line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from bridge.errors import InputError

__all__ = ["DescriptorSource", "load_descriptor_file", "parse_descriptor_text", "read_descriptor_file"]

_CONTROL_BYTES = frozenset(set(range(0x20)) - set(b"\t\n\r")) | {0x7F}
_SEPARATORS = re.compile(r"[\s,;:{}()\[\]]+")
_HEX = re.compile(r"(?:0[xX])?([0-9a-fA-F]+)")
_RECORDER = re.compile(r"^R:\s*(\d+)\s+(.*)$")


@dataclass(frozen=True)
class DescriptorSource:
    """Descriptor bytes and, for text files, the line each byte came from (for error messages)."""

    name: str
    data: bytes
    lines: tuple[int, ...] | None  # lines[i] = 1-based line of byte i; None for binary files

    def where(self, byte_offset: int) -> str:
        """``file:line`` of a descriptor byte offset for text files; just ``file`` for binary ones."""
        if self.lines:
            line = self.lines[min(max(byte_offset, 0), len(self.lines) - 1)]
            return f"{self.name}:{line}"
        return self.name


def _as_text(raw: bytes) -> str | None:
    if any(b in _CONTROL_BYTES for b in raw):
        return None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _tokens_to_bytes(name: str, lineno: int, text: str, out: bytearray, lines: list[int]) -> None:
    for token in _SEPARATORS.split(text):
        if not token:
            continue
        m = _HEX.fullmatch(token)
        digits = m.group(1) if m else ""
        prefixed = token[:2].lower() == "0x"
        if not m or (prefixed and len(digits) > 2) or (not prefixed and len(digits) % 2):
            raise InputError(f"{name}:{lineno}: {token!r} is not a hex byte (write 0x05 or 05)")
        if prefixed:
            out.append(int(digits, 16))
            lines.append(lineno)
        else:
            for i in range(0, len(digits), 2):
                out.append(int(digits[i : i + 2], 16))
                lines.append(lineno)


def _strip_comments(line: str, in_block: bool) -> tuple[str, bool]:
    """``line`` without ``#``, ``//`` and ``/* */`` comments; ``in_block``: inside a ``/*`` comment."""
    code: list[str] = []
    i = 0
    while i < len(line):
        if in_block:
            end = line.find("*/", i)
            if end < 0:
                return " ".join(code), True
            i, in_block = end + 2, False
            code.append(" ")
            continue
        if line.startswith("/*", i):
            in_block = True
            i += 2
            continue
        if line[i] == "#" or line.startswith("//", i):
            break
        code.append(line[i])
        i += 1
    return "".join(code), in_block


def parse_descriptor_text(text: str, name: str = "<text>") -> DescriptorSource:
    """Hex-byte text (or a hid-recorder file) to descriptor bytes; errors name ``name:line``."""
    text = text.removeprefix("\ufeff")
    out = bytearray()
    lines: list[int] = []
    text_lines = text.splitlines()
    recorder = [i for i, line in enumerate(text_lines) if _RECORDER.match(line)]
    if recorder:
        lineno = recorder[0] + 1
        m = _RECORDER.match(text_lines[recorder[0]])
        assert m is not None
        declared = int(m.group(1))
        _tokens_to_bytes(name, lineno, m.group(2), out, lines)
        if len(out) != declared:
            raise InputError(f"{name}:{lineno}: R: line declares {declared} bytes but holds {len(out)}")
    else:
        in_block = False
        for lineno, line in enumerate(text_lines, start=1):
            code, in_block = _strip_comments(line, in_block)
            _tokens_to_bytes(name, lineno, code, out, lines)
    if not out:
        raise InputError(f"{name}: no descriptor bytes in the file")
    return DescriptorSource(name, bytes(out), tuple(lines))


MAX_DESCRIPTOR_FILE_BYTES = 1024 * 1024
"""Descriptor files larger than this are refused unread (a descriptor is at most 4096 bytes; its hex
text with comments a few times that)."""


def load_descriptor_file(path: str | Path) -> DescriptorSource:
    """Read a descriptor file (binary or text); :class:`InputError` names the file (and line)."""
    name = str(path)
    try:
        with Path(path).open("rb") as fh:
            raw = fh.read(MAX_DESCRIPTOR_FILE_BYTES + 1)  # bounded: /dev/zero is refused, not read forever
    except OSError as exc:
        raise InputError(f"{name}: cannot read descriptor file: {exc.strerror or exc}") from exc
    if len(raw) > MAX_DESCRIPTOR_FILE_BYTES:
        raise InputError(
            f"{name}: larger than {MAX_DESCRIPTOR_FILE_BYTES // 1024} KiB, not a report descriptor "
            "(the kernel's limit is 4096 bytes)"
        )
    if not raw:
        raise InputError(f"{name}: the file is empty")
    text = _as_text(raw)
    if text is None:
        return DescriptorSource(name, raw, None)
    return parse_descriptor_text(text, name)


def read_descriptor_file(path: str | Path) -> bytes:
    """The descriptor bytes of a file (binary or text); :class:`InputError` names the file and line."""
    return load_descriptor_file(path).data
