"""Real-time operation: the loop and the trackball reader under SCHED_FIFO, memory locked, the garbage
collector kept out of the tick.

``[daemon] realtime_priority`` (``bridge run --realtime [PRIORITY]``) asks for it; :func:`enter_loop`
is called by the thread that runs the loop, just before it runs (every other thread -- the front ends,
the preparer, Zenoh's -- was started before and keeps normal scheduling; a thread the loop's thread
starts afterwards inherits its policy, which is what the trackball reader, started by the loop, wants,
and :func:`enter_thread` makes sure of it). What it does, each part only where the process may:

- **SCHED_FIFO** at the priority for the calling thread (``sched_setscheduler``): a busy machine's other
  work no longer takes the loop's time. Needs root, ``CAP_SYS_NICE``, or ``RLIMIT_RTPRIO`` at least the
  priority (systemd: ``LimitRTPRIO=``; ``service/bridge.service``).
- **the CPU set** (``daemon.cpu``, ``sched_setaffinity``) for the loop's thread, where given.
- **memory locked** (``daemon.lock_memory``: ``mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)``):
  what the process has is never paged out, and what it maps later is locked as it is first touched (not
  filled in at once: a new thread's stack would hold the memory map's lock for milliseconds). Needs
  ``RLIMIT_MEMLOCK`` unlimited (systemd: ``LimitMEMLOCK=infinity``), root or
  ``CAP_IPC_LOCK``; with a finite limit it is not tried (a later allocation beyond it would fail).
- **the garbage collector out of the tick**: everything allocated by setup is frozen (``gc.freeze``:
  never scanned again), automatic collection is off, and the loop collects the young generation itself
  between ticks, when the next deadline leaves room (:class:`Collector`).
- **the interpreter's switch interval** down to :data:`SWITCH_INTERVAL_S`, so that the loop, waiting for
  the interpreter's lock another thread holds, gets it within that instead of 5 ms.

Where the process may not, it says so in one warning line naming the fix and runs as it would without:
``--realtime`` never makes the daemon fail to start. :class:`RealtimeStatus` is what is in effect; the
state and ``--print-config`` show it.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import gc
import os
import resource
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "SWITCH_INTERVAL_S",
    "Collector",
    "RealtimeStatus",
    "enter_loop",
    "enter_thread",
    "leave_loop",
    "probe",
]

#: The interpreter's thread switch interval under real-time (the default is 5 ms).
SWITCH_INTERVAL_S = 0.0005
MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4
CAP_IPC_LOCK, CAP_SYS_NICE = 14, 23


@dataclass
class RealtimeStatus:
    """What is in effect. ``priority`` 0: normal scheduling."""

    requested: int = 0
    priority: int = 0
    memory_locked: bool = False
    cpus: tuple[int, ...] = ()
    problems: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any] | None:
        """The state's ``realtime`` field: null when not asked for."""
        if not self.requested:
            return None
        return {
            "requested": self.requested,
            "priority": self.priority,
            "scheduler": "SCHED_FIFO" if self.priority else "SCHED_OTHER",
            "memory_locked": self.memory_locked,
            "cpu": list(self.cpus),
        }

    def warning(self) -> str | None:
        """One line naming what is not in effect and the fix, or ``None``."""
        if not self.problems:
            return None
        return "--realtime: " + "; ".join(self.problems)


def _capabilities() -> int:
    """The effective capability bits of this process (0 when unknown)."""
    try:
        for line in open("/proc/self/status", encoding="ascii"):  # noqa: SIM115 (a short read)
            if line.startswith("CapEff:"):
                return int(line.split()[1], 16)
    except (OSError, ValueError):
        pass
    return 0


def _may_fifo(priority: int) -> str | None:
    """Why SCHED_FIFO at ``priority`` would be refused (``None``: it would not)."""
    if not hasattr(os, "sched_setscheduler"):
        return "this system has no SCHED_FIFO"
    if os.geteuid() == 0 or _capabilities() >> CAP_SYS_NICE & 1:
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    if soft == resource.RLIM_INFINITY or soft >= priority:
        return None
    return (
        f"SCHED_FIFO {priority} is not permitted (no CAP_SYS_NICE, RLIMIT_RTPRIO {soft}): give the user "
        f"LimitRTPRIO={priority} (service/bridge.service) or an rtprio limit in /etc/security/limits.conf"
    )


def _may_lock() -> str | None:
    if os.geteuid() == 0 or _capabilities() >> CAP_IPC_LOCK & 1:
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if soft == resource.RLIM_INFINITY:
        return None
    return (
        f"memory not locked (RLIMIT_MEMLOCK {soft // 1024} KiB, not unlimited): set LimitMEMLOCK=infinity "
        "(service/bridge.service) or a memlock limit of unlimited"
    )


def probe(priority: int, lock_memory: bool) -> list[str]:
    """What would not be in effect here (no side effects): ``--print-config`` shows it."""
    problems = []
    if priority:
        why = _may_fifo(priority)
        if why:
            problems.append(why)
        if lock_memory:
            why = _may_lock()
            if why:
                problems.append(why)
    return problems


def enter_thread(priority: int) -> bool:
    """SCHED_FIFO at ``priority`` for the calling thread (the trackball reader); ``False`` if refused."""
    if not priority:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        return False
    return True


def enter_loop(priority: int, *, lock_memory: bool = True, cpus: Sequence[int] = ()) -> RealtimeStatus:
    """Make the calling thread the real-time loop (see the module docstring); what is in effect."""
    status = RealtimeStatus(requested=priority)
    if not priority:
        return status
    if cpus:
        usable = sorted(set(cpus) & os.sched_getaffinity(0))
        if usable:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(0, usable)
                status.cpus = tuple(usable)
        else:
            status.problems.append(f"daemon.cpu {list(cpus)}: none of them is on this machine; any CPU")
    why = _may_fifo(priority)
    if why is None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            status.priority = priority
        except OSError as exc:
            why = (
                f"SCHED_FIFO {priority} refused ({exc.strerror}): give LimitRTPRIO={priority} or run as root"
            )
    if why is not None:
        status.problems.append(why)
    if lock_memory:
        why = _may_lock()
        if why is None:
            try:
                libc = ctypes.CDLL(None, use_errno=True)
                # MCL_ONFAULT: a new mapping (a thread's stack) is locked page by page as it is touched,
                # not filled at once under the memory map's lock, which the loop may need meanwhile
                ok = libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0
                if not ok and ctypes.get_errno() == errno.EINVAL:  # a kernel before 4.4
                    ok = libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0
                if not ok:
                    why = f"mlockall failed ({os.strerror(ctypes.get_errno())}): set LimitMEMLOCK=infinity"
                else:
                    status.memory_locked = True
            except (OSError, AttributeError) as exc:
                why = f"mlockall unavailable ({exc})"
        if why is not None:
            status.problems.append(why)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    gc.collect()
    gc.freeze()  # what setup made is never scanned again
    gc.disable()  # the loop collects between ticks (Collector)
    return status


def leave_loop(status: RealtimeStatus) -> None:
    """Undo :func:`enter_loop` for the calling thread (a benchmark alternating real-time and plain
    rounds in one process): normal scheduling, memory unlocked, the collector automatic again."""
    if not status.requested:
        return
    with contextlib.suppress(OSError, AttributeError):
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    if status.memory_locked:
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).munlockall()
    if status.cpus:
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, range(os.cpu_count() or 1))
    sys.setswitchinterval(0.005)
    gc.unfreeze()
    gc.enable()


class Collector:
    """The young generation collected by the loop between ticks, where the next deadline leaves
    ``room`` s: every ``every`` ticks generation 0, every ``every_full`` ticks everything (the frozen
    setup excluded). With automatic collection off, the loop is the only thread that collects."""

    def __init__(self, *, every: int = 200, every_full: int = 12_000, room: float = 0.002) -> None:
        self.every = every
        self.every_full = every_full
        self.room = room
        self.collections = 0
        self._n = 0
        self._young_due = False
        self._full_due = False

    def after_tick(self, slack: float) -> None:
        self._n += 1
        if self._n % self.every == 0:
            self._young_due = True
        if self._n % self.every_full == 0:
            self._full_due = True
        if slack < self.room or not (self._young_due or self._full_due):
            return  # no room now: the next tick with room does it
        gc.collect(2 if self._full_due else 0)
        self._young_due = self._full_due = False
        self.collections += 1
