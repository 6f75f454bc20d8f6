"""What every fuzz harness here shares: the seed corpus, written at run time, and the atheris entry point.

A harness is run as ``python bench/fuzz/fuzz_X.py [libFuzzer options] [CORPUS_DIR ...]``. When the first
positional argument is a directory (or does not exist yet), the harness writes its seeds into it first
(``seed-<sha1>`` files, so a second run adds nothing), built from the project's real data: the golden
Protocol 2.0 packets, the real HID report descriptors, the example configs and tours, valid control
messages. A positional argument that is a file is left alone: libFuzzer then runs that one input (a crash
file, to reproduce it). ``bench/fuzz/run_all.py`` runs every harness in turn.

This module imports nothing of ``bridge`` or ``firmware_sim``: a harness imports the code under test
inside ``atheris.instrument_imports()``, and a module imported before that would not be instrumented.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
DESCRIPTORS = DATA / "hid-descriptors"
GOLDEN = DATA / "dxl-protocol2-golden.json"
CONFIGS = ROOT / "configs"

#: Only the project's own packages are instrumented (numpy, tomllib and json are not ours to fuzz).
INSTRUMENT = ("bridge", "firmware_sim")

_HEX_TOKEN = re.compile(r"0x([0-9a-fA-F]{2})")


def golden_packets(kind: str | None = None) -> list[bytes]:
    """The golden Protocol 2.0 packets (``kind``: ``"status"`` or ``"instruction"``; None: all)."""
    vectors = json.loads(GOLDEN.read_text())["vectors"]
    return [bytes.fromhex(v["packet"]) for v in vectors if kind is None or v["kind"] == kind]


def descriptor_files() -> list[Path]:
    return sorted(DESCRIPTORS.glob("*.txt"))


def descriptor_bytes(path: Path) -> bytes:
    """The bytes of a tests/data/hid-descriptors file (``0x05, 0x01, ...`` text, ``#`` comments)."""
    out = bytearray()
    for line in path.read_text().splitlines():
        code = line.split("#", 1)[0]
        out += bytes(int(h, 16) for h in _HEX_TOKEN.findall(code))
    return bytes(out)


def write_seeds(directory: Path, seeds: Iterable[bytes]) -> int:
    """Write ``seeds`` into ``directory`` (created); returns how many files are new."""
    directory.mkdir(parents=True, exist_ok=True)
    new = 0
    for data in seeds:
        path = directory / f"seed-{hashlib.sha1(data).hexdigest()[:16]}"
        if not path.exists():
            path.write_bytes(data)
            new += 1
    return new


def dictionary_text(tokens: Iterable[bytes]) -> str:
    """A libFuzzer dictionary (``-dict=``): one ``"token"`` per line, other bytes as ``\\xNN``."""
    lines = []
    for token in tokens:
        body = "".join(chr(b) if 0x20 <= b < 0x7F and b not in b'"\\' else f"\\x{b:02x}" for b in token)
        lines.append(f'"{body}"')
    return "\n".join(lines) + "\n"


def main(
    test_one_input: Callable[[bytes], None],
    seeds: Callable[[], Iterable[bytes]],
    dictionary: Iterable[bytes] = (),
) -> None:
    """Seed the corpus directory named first on the command line, then hand over to libFuzzer.

    ``dictionary``: tokens for libFuzzer's mutations (keys, keywords, edge-case numbers), passed as
    ``-dict=`` (an anonymous memory file) unless the command line names a dictionary of its own.
    """
    import atheris

    argv = list(sys.argv)
    positional = [a for a in argv[1:] if not a.startswith("-")]
    if positional and not Path(positional[0]).is_file():
        write_seeds(Path(positional[0]), seeds())
    tokens = list(dictionary)
    if tokens and not any(a.startswith("-dict=") for a in argv):
        fd = os.memfd_create("fuzz.dict")
        os.write(fd, dictionary_text(tokens).encode())
        argv.append(f"-dict=/proc/self/fd/{fd}")
    atheris.Setup(argv, test_one_input)
    atheris.Fuzz()


#: Tokens of JSON text (messages, JSON Lines keyframes): keywords and numbers Python cannot hold.
JSON_TOKENS = (
    b"true", b"false", b"null", b"NaN", b"Infinity", b"-Infinity", b"1e308", b"-1e308", b"1e400",
    b"5e-324", b"-0", b"1" + b"0" * 62, b"[[[[[[[[", b"{}", b"[]", b'""', b'":"', b"\\u0000",
)  # fmt: skip
