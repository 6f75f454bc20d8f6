"""Fuzz the descriptor-file loader: what ``bridge hid describe/decode --descriptor FILE`` reads.

Target: :func:`bridge.cli.hid_offline.load_layout`, that is
:func:`bridge.hid.descriptor_file.load_descriptor_file` (raw binary, hex text with ``#``, ``//`` and
``/* */`` comments, a hid-recorder ``R:`` line, a BOM; the size bound) and then the pointer layout, its
errors placed at ``file:line`` by :meth:`DescriptorSource.where`; with the quirks of ``--quirks VID:PID``
chosen by byte 0.

Input: byte 0 selects the ``--quirks`` value; the rest is the file's contents (written to an anonymous
memory file, so the real loader opens and reads it).

Accepted: :class:`bridge.errors.InputError` (one line naming the file, and the line for text files),
as the loader documents. A finding is any other exception, or an error message of more than one line.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.cli.hid_offline import load_layout
    from bridge.errors import InputError

    # load_layout imports these when it is called: imported here, they are instrumented
    from bridge.hid import descriptor, descriptor_file, layout, quirks  # noqa: F401

_QUIRKS = (None, "056e:010c", "047d:2041", "046d:c534", "056e:0061")
# An anonymous in-memory file, opened by the loader through its /proc path: nothing is left on disk.
_FD = os.memfd_create("descriptor.txt")
_FILE = f"/proc/self/fd/{_FD}"


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    os.ftruncate(_FD, 0)
    os.pwrite(_FD, data[1:], 0)
    try:
        load_layout(_FILE, _QUIRKS[data[0] % len(_QUIRKS)])
    except InputError as exc:
        text = str(exc)
        assert "\n" not in text and text.startswith(_FILE), text


def seeds() -> list[bytes]:
    out = []
    for k, path in enumerate(_harness.descriptor_files()):
        text = path.read_bytes()
        desc = _harness.descriptor_bytes(path)
        out.append(bytes((k % len(_QUIRKS),)) + text)  # the commented 0x05, 0x01 text as it is
        out.append(b"\x00" + desc)  # raw binary, as sysfs holds it
        out.append(b"\x00" + f"R: {len(desc)} {desc.hex(' ')}\nN: test\n".encode())  # hid-recorder
        out.append(b"\x00\xef\xbb\xbf/* C array */\n{ " + desc.hex(",").encode() + b" } // end\n")
    return out


DICTIONARY = (b"0x", b"R: ", b"N: ", b"E: ", b"//", b"/*", b"*/", b"#", b", ", b"\xef\xbb\xbf", b"{", b"\r\n")


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds, DICTIONARY)
