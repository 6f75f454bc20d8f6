"""The preparer: the work a command needs before the loop may see it, done away from the loop.

Reading, parsing and checking a file (a one-hour tour: 360 000 keyframes, seconds of work) must not
take the loop's time, and in one process it would: a Python thread doing it holds the interpreter's lock
most of the time, and freeing or collecting its millions of objects stalls every other thread. So
:class:`ProcessPreparer` runs each job (:mod:`bridge.daemon.prepare.jobs`) in a child process of its
own, one at a time, and hands the loop the result (for a tour: three numpy buffers, received in chunks).
A cancelled job, or one that runs past :data:`JOB_TIMEOUT_S`, is ended by killing the child; the next
job starts a new one. :class:`InlinePreparer` runs the same jobs in the caller's thread, for the fake
clock's single-threaded tests.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import queue
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from bridge.daemon.prepare.frames import FrameError, read_frame, write_frame
from bridge.daemon.prepare.jobs import run_job

log = logging.getLogger(__name__)

__all__ = ["JOB_TIMEOUT_S", "InlinePreparer", "ProcessPreparer"]

#: The longest a job may run (a tour at the 64 MiB size limit takes well under a minute).
JOB_TIMEOUT_S = 120.0
#: How often a running job is checked for a cancel or a timeout.
POLL_S = 0.05

Done = Callable[[bool, object], None]


class _Job:
    __slots__ = ("cancelled", "done", "id", "kind", "payload", "submitted")

    def __init__(self, job_id: int, kind: str, payload: object, done: Done) -> None:
        self.id = job_id
        self.kind = kind
        self.payload = payload
        self.done = done
        self.cancelled = False
        self.submitted = time.monotonic()

    def cancel(self) -> None:
        self.cancelled = True


class InlinePreparer:
    """Runs each job at once in the caller's thread (single-threaded tests on the fake clock)."""

    def __init__(self) -> None:
        self.jobs: list[str] = []
        self.discarded = 0

    def submit(self, kind: str, payload: object, done: Done) -> _Job:
        job = _Job(len(self.jobs), kind, payload, done)
        self.jobs.append(kind)
        ok, result = run_job(kind, payload)  # type: ignore[arg-type]
        done(ok, result)
        return job

    def discard(self, obj: object) -> None:
        self.discarded += 1

    def close(self) -> None:
        """Nothing runs in the background."""


class ProcessPreparer:
    """Jobs in a child process, managed by one thread (``preparer``); see the module docstring."""

    def __init__(self, *, job_timeout: float = JOB_TIMEOUT_S, warm: bool = False) -> None:
        self.job_timeout = job_timeout
        self._queue: queue.Queue[_Job | object | None] = queue.Queue()
        self._ids = itertools.count(1)
        self._child: subprocess.Popen[bytes] | None = None
        self._closed = threading.Event()
        self.spawned = 0
        self.killed = 0
        self._thread = threading.Thread(target=self._run, name="preparer", daemon=True)
        self._thread.start()
        if warm:
            self._queue.put(_WARM)

    # -- any thread -----------------------------------------------------------------------------------
    def submit(self, kind: str, payload: object, done: Done) -> _Job:
        job = _Job(next(self._ids), kind, payload, done)
        if self._closed.is_set():
            done(False, "the daemon is stopping")
            return job
        self._queue.put(job)
        return job

    def discard(self, obj: object) -> None:
        """Hand ``obj`` to the preparer's thread, which drops it there (a big tour's memory is freed
        away from the loop)."""
        self._queue.put(_Discard(obj))

    def close(self) -> None:
        """Stop: a running job is killed, queued ones are answered "stopping"."""
        self._closed.set()
        self._queue.put(None)
        self._thread.join(timeout=2.0)
        self._kill()

    # -- the preparer's thread --------------------------------------------------------------------------
    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None or self._closed.is_set():
                self._drain()
                return
            if item is _WARM:
                with contextlib.suppress(OSError):
                    self._ensure_child()
                continue
            if isinstance(item, _Discard):
                del item
                continue
            assert isinstance(item, _Job)
            self._one(item)

    def _drain(self) -> None:
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            if isinstance(item, _Job):
                item.done(False, "the daemon is stopping")

    def _one(self, job: _Job) -> None:
        if job.cancelled:
            return
        try:
            child = self._ensure_child()
            assert child.stdin is not None and child.stdout is not None
            write_frame(child.stdin.fileno(), (job.id, job.kind, job.payload))
        except (OSError, FrameError) as exc:
            self._kill()
            job.done(False, f"cannot start reading it: {exc}")
            return
        fd = child.stdout.fileno()
        deadline = job.submitted + self.job_timeout
        while True:
            if job.cancelled or self._closed.is_set():
                self._kill()  # the only way to stop a job that is blocked or busy
                return
            if time.monotonic() > deadline:
                self._kill()
                job.done(False, f"took longer than {self.job_timeout:g} s to read; given up")
                return
            ready, _, _ = select.select([fd], [], [], POLL_S)
            if ready:
                break
        try:
            job_id, ok, result = read_frame(fd)
        except (OSError, FrameError, EOFError) as exc:
            code = self._kill()
            job.done(False, f"the file reader stopped ({exc}; exit code {code})")
            return
        if job_id != job.id:  # cannot happen: one job at a time
            self._kill()
            job.done(False, "the file reader answered another job")
            return
        if not job.cancelled:
            job.done(bool(ok), result)

    def _ensure_child(self) -> subprocess.Popen[bytes]:
        child = self._child
        if child is not None and child.poll() is None:
            return child
        root = str(Path(__file__).resolve().parents[3])  # the checkout or site-packages holding bridge/
        env = dict(os.environ)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        child = subprocess.Popen(
            [sys.executable, "-m", "bridge.daemon.prepare.worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            close_fds=True,
        )
        self._child = child
        self.spawned += 1
        log.debug("preparer: child process %d", child.pid)
        return child

    def _kill(self) -> int | None:
        child, self._child = self._child, None
        if child is None:
            return None
        if child.poll() is None:
            self.killed += 1
            with contextlib.suppress(OSError):
                child.send_signal(signal.SIGKILL)
        for stream in (child.stdin, child.stdout):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()
        try:
            return child.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            return None


class _Discard:
    __slots__ = ("obj",)

    def __init__(self, obj: object) -> None:
        self.obj = obj


_WARM = object()
