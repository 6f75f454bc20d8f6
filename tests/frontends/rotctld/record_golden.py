"""Record what hamlib's real rotctld answers, as golden data for the rotctld tests (not a test).

    uv run python tests/frontends/rotctld/record_golden.py > tests/data/rotctld-golden.json

Runs ``rotctld -m 1`` (hamlib's dummy rotator: az -180..450, el 0..90, info "Dummy rotator", model 1)
on 127.0.0.1, a fresh daemon for every session (the dummy moves after a P, so each session starts at
az 0, el 0), sends each session's bytes on one connection and keeps everything the daemon answers
until it is silent for 0.3 s (or closes).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

SESSIONS: list[bytes] = [
    b"\\dump_state\n", b"+\\dump_state\n", b";\\dump_state\n", b"|\\dump_state\n",
    b"_\n", b"+_\n", b",_\n", b"\\get_info\n",
    b"p\n", b"+p\n", b";p\n", b"\\get_pos\n", b"+\\get_pos\n", b"p p\n", b"pp\n", b"\n\np\n",
    b"S\n", b"+S\n", b";S\n", b"\\stop\n", b"K\n", b"+K\n", b"\\park\n",
    b"P 10 20\n", b"+P 10 20\n", b";P 10 20\n", b"P abc 20\n", b"+P abc 20\n", b";P abc 20\n",
    b"P 10,5 20,5\n", b"\\set_pos 1 2\n", b"+\\set_pos 1 2\n", b"P 10 95\n", b"P 10\n20\n",
    b"P 10abc 20\n", b"P -90 0\n",
    b"M 2 50\n", b"+M 8 -1\n", b"M 3 50\n", b"M x 50\n", b"M UP 50\n", b"\\move 16 100\n",
    b"q\n", b"Q\n", b"#comment\n_\n", b"_\r\n_\r\n", b"S\nq\n_\n",
]  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def record(data: bytes) -> bytes:
    port = _free_port()
    proc = subprocess.Popen(
        ["rotctld", "-m", "1", "-T", "127.0.0.1", "-t", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        for _ in range(100):
            try:
                conn = socket.create_connection(("127.0.0.1", port), timeout=1)
                break
            except OSError:
                time.sleep(0.05)
        else:
            raise RuntimeError("rotctld did not listen")
        with conn:
            conn.sendall(data)
            conn.settimeout(0.3)
            out = b""
            try:
                while chunk := conn.recv(4096):
                    out += chunk
            except TimeoutError:
                pass
        return out
    finally:
        proc.terminate()
        proc.wait()


def main() -> None:
    version = subprocess.run(["rotctld", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    vectors = [{"sent": s.decode("latin-1"), "answer": record(s).decode("latin-1")} for s in SESSIONS]
    source = f"{version}, rotctld -m 1 (dummy rotator)"
    json.dump({"source": source, "vectors": vectors}, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
