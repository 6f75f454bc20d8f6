"""Status lines and log lines share stderr; the log is written by a thread of its own."""

from __future__ import annotations

import subprocess
import sys

import pytest

from bridge.cli._say import say


class Recorder:
    def __init__(self) -> None:
        self.writes: list[str] = []
        self.flushes = 0

    def write(self, text: str) -> int:
        self.writes.append(text)
        return len(text)

    def flush(self) -> None:
        self.flushes += 1


def test_a_status_line_is_one_write_with_its_newline(monkeypatch: pytest.MonkeyPatch) -> None:
    err = Recorder()
    monkeypatch.setattr(sys, "stderr", err)
    say("bridge run: rotctld on tcp 127.0.0.1:4533")
    assert err.writes == ["bridge run: rotctld on tcp 127.0.0.1:4533\n"]
    assert err.flushes == 1


_PROGRAM = """
import logging, sys, threading
from bridge.cli import _configure_logging, _flush_log
from bridge.cli._say import say
listener = _configure_logging(1)
log = logging.getLogger("bridge.test")
stop = threading.Event()
def chatter():
    while not stop.is_set():
        log.info("a log line from another thread")
t = threading.Thread(target=chatter)
t.start()
for i in range(2000):
    say(f"status {i} on udpin:127.0.0.1:{40000 + i}")
stop.set()
t.join()
_flush_log(listener)
"""


def test_status_lines_and_log_lines_never_share_a_line() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _PROGRAM], capture_output=True, text=True, timeout=120, check=True
    )
    lines = proc.stderr.splitlines()
    status = [ln for ln in lines if "status" in ln]
    assert status == [f"status {i} on udpin:127.0.0.1:{40000 + i}" for i in range(2000)]
    logged = [ln for ln in lines if "status" not in ln]
    assert logged and set(logged) == {"INFO bridge.test: a log line from another thread"}
