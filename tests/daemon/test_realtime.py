"""Real-time operation (``bridge.daemon.realtime``): SCHED_FIFO for the loop and the trackball reader
only, memory locked, the collector between ticks; one warning line and normal scheduling where the
process may not; the state says what is in effect."""

from __future__ import annotations

import gc
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bridge.daemon import realtime
from bridge.daemon.realtime import Collector, RealtimeStatus, enter_loop, leave_loop, probe
from tests.servo.conftest import Sim


def unprivileged(monkeypatch: pytest.MonkeyPatch, rtprio: int = 0, memlock: int = 64 * 1024) -> None:
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    monkeypatch.setattr(realtime, "_capabilities", lambda: 0)
    limits = {resource.RLIMIT_RTPRIO: (rtprio, rtprio), resource.RLIMIT_MEMLOCK: (memlock, memlock)}
    monkeypatch.setattr(resource, "getrlimit", lambda which: limits[which])


def test_where_it_may_not_it_says_why_and_names_the_fix(monkeypatch: pytest.MonkeyPatch) -> None:
    unprivileged(monkeypatch)
    problems = probe(50, lock_memory=True)
    assert problems == [
        "SCHED_FIFO 50 is not permitted (no CAP_SYS_NICE, RLIMIT_RTPRIO 0): give the user LimitRTPRIO=50 "
        "(service/bridge.service) or an rtprio limit in /etc/security/limits.conf",
        "memory not locked (RLIMIT_MEMLOCK 64 KiB, not unlimited): set LimitMEMLOCK=infinity "
        "(service/bridge.service) or a memlock limit of unlimited",
    ]
    assert probe(0, lock_memory=True) == []  # not asked for: nothing to say
    unprivileged(monkeypatch, rtprio=60, memlock=resource.RLIM_INFINITY)
    assert probe(50, lock_memory=True) == []  # the service's limits are enough


def test_refused_it_runs_normally_and_warns_in_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    unprivileged(monkeypatch)
    calls: list[object] = []
    monkeypatch.setattr(os, "sched_setscheduler", lambda *a: calls.append(a))
    before = (gc.isenabled(), sys.getswitchinterval())
    status = enter_loop(50, lock_memory=True)
    try:
        assert calls == []  # not even tried: the limits say it would fail
        assert (status.priority, status.memory_locked) == (0, False)
        warning = status.warning()
        assert warning is not None and "\n" not in warning and warning.startswith("--realtime: SCHED_FIFO 50")
        assert status.as_dict() == {
            "requested": 50, "priority": 0, "scheduler": "SCHED_OTHER", "memory_locked": False, "cpu": [],
        }  # fmt: skip
    finally:
        leave_loop(status)
    assert (gc.isenabled(), sys.getswitchinterval()) == before


def test_a_refusal_the_limits_did_not_foresee_is_a_warning_too(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*a: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(realtime, "_may_fifo", lambda priority: None)
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    status = enter_loop(20, lock_memory=False)
    leave_loop(status)
    assert status.priority == 0
    assert status.warning() == (
        "--realtime: SCHED_FIFO 20 refused (Operation not permitted): give LimitRTPRIO=20 or run as root"
    )


def test_not_asked_for_it_changes_nothing() -> None:
    before = (gc.isenabled(), sys.getswitchinterval(), os.sched_getscheduler(0))
    status = enter_loop(0)
    assert status == RealtimeStatus() and status.as_dict() is None and status.warning() is None
    assert (gc.isenabled(), sys.getswitchinterval(), os.sched_getscheduler(0)) == before


def test_the_collector_runs_between_ticks_only_with_room(monkeypatch: pytest.MonkeyPatch) -> None:
    runs: list[int] = []
    monkeypatch.setattr(gc, "collect", lambda generation=2: runs.append(generation) or 0)
    c = Collector(every=3, every_full=6, room=0.002)
    for slack in (0.004, 0.004, 0.001, 0.001, 0.004, 0.001, 0.004):
        c.after_tick(slack)
    # tick 3 is due but has no room: tick 5 collects; tick 6 (full) has none: tick 7 does everything
    assert runs == [0, 2] and c.collections == 2


def need_fifo() -> None:
    """SCHED_FIFO needs root (or CAP_SYS_NICE) here: skipped without, a failure under CI (``CI`` set),
    which runs as root."""
    if probe(30, lock_memory=True):
        if os.environ.get("CI"):
            pytest.fail("CI must run as root (or with CAP_SYS_NICE and unlimited memlock) for real-time")
        pytest.skip("SCHED_FIFO and mlockall are not permitted for this user")


def test_bridge_run_realtime_puts_only_the_loop_and_the_reader_under_fifo(tmp_path: Path, sim: Sim) -> None:
    need_fifo()
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f'[bus]\nport = "{sim.path}"\nusb_latency_ms = 10.0\n')
    sock = tmp_path / "ctl.sock"
    argv = [sys.executable, "-m", "bridge", "run", "--config", str(cfg), "--socket", str(sock),
            "--hid", "path:/dev/none", "--realtime", "30"]  # fmt: skip
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30.0
        state: dict[str, object] = {}
        while time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            if sock.exists():
                out = subprocess.run(
                    [sys.executable, "-m", "bridge", "ctl", "--socket", str(sock), "state"],
                    capture_output=True, text=True, check=False, timeout=30,
                )  # fmt: skip
                if out.returncode == 0 and json.loads(out.stdout)["state"]["realtime"]:
                    state = json.loads(out.stdout)["state"]
                    break
            time.sleep(0.1)
        assert state["realtime"] == {
            "requested": 30, "priority": 30, "scheduler": "SCHED_FIFO", "memory_locked": True, "cpu": [],
        }  # fmt: skip
        policies = {}
        for task in Path(f"/proc/{proc.pid}/task").iterdir():
            policies[int(task.name)] = os.sched_getscheduler(int(task.name))
        assert policies[proc.pid] == os.SCHED_FIFO  # the loop (the main thread)
        fifo = [t for t, p in policies.items() if p == os.SCHED_FIFO]
        assert len(fifo) == 2  # the loop and the trackball reader, which the loop started
        assert len(policies) - len(fifo) >= 2  # the control socket and the preparer keep SCHED_OTHER
        status = Path(f"/proc/{proc.pid}/status").read_text()
        locked_kb = int(status.split("VmLck:")[1].split()[0])
        assert locked_kb > 0
    finally:
        proc.terminate()
        assert proc.wait(10) == 0
