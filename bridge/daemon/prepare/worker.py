"""The preparer's child process: ``python -m bridge.daemon.prepare.worker``.

It reads job frames ``(job_id, kind, payload)`` on stdin and writes ``(job_id, ok, result)`` on stdout
(:mod:`bridge.daemon.prepare.frames`), one job at a time (:func:`bridge.daemon.prepare.jobs.run_job`).
A job that must stop (cancelled, too slow) is ended by killing the process; the daemon starts another.
It ignores SIGINT (a Ctrl-C at the terminal is the daemon's to handle) and dies with its parent.
"""

from __future__ import annotations

import contextlib
import ctypes
import signal
import sys

from bridge.daemon.prepare.frames import FrameError, read_frame, write_frame
from bridge.daemon.prepare.jobs import run_job

PR_SET_PDEATHSIG = 1


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(OSError, AttributeError):  # die with the daemon, even when it is killed
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    fin, fout = sys.stdin.fileno(), sys.stdout.fileno()
    sys.stdout = sys.stderr  # nothing else may write to the frame pipe
    while True:
        try:
            job_id, kind, payload = read_frame(fin)
        except FrameError:
            return 0
        ok, result = run_job(kind, payload)
        write_frame(fout, (job_id, ok, result))


if __name__ == "__main__":
    raise SystemExit(main())
