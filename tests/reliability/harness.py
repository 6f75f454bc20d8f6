"""The reliability tests' rig: ``bridge run`` as a process against ``firmware-sim dxl``, watched through
its own outputs (the control socket's telemetry stream, its log on stderr, the telemetry CSV and the
summary JSON) and the simulator's control socket (faults, counters, ``peek`` at registers).

Waiting is on what the processes say: a log line, a telemetry record, a counter of the simulator. Times
are ``time.monotonic()``, which is the daemon's clock too (its records' ``t``), so a fault injected here
and its effect seen there are on one time line.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bridge.config import Config, dump_config
from bridge.frontends.socket.client import CtlClient, CtlConnectionError
from tests.servo.conftest import Sim

FSIM = str(Path(sys.executable).with_name("firmware-sim"))
BRIDGE = [sys.executable, "-m", "bridge"]
TICK_DEG = 360.0 / 4096.0
DATA = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors"
LIMITS = {"pan": (-170.0, 170.0), "tilt": (-60.0, 85.0)}  # the default rig's joint limits (deg)


def write_config(
    tmp_path: Path,
    sim: Sim,
    *,
    name: str = "rig.toml",
    bus: dict[str, Any] | None = None,
    motion: dict[str, Any] | None = None,
    policy: dict[str, Any] | None = None,
    joints: dict[str, Any] | None = None,
) -> Path:
    """The default rig on ``sim``'s path: 10 ms USB latency (the simulator is a Python process on a busy
    2-core machine), telemetry at every tick; ``bus``/``motion``/``policy`` override keys of those
    tables, ``joints`` keys of every joint."""
    cfg = Config()
    cfg = dataclasses.replace(
        cfg,
        bus=dataclasses.replace(cfg.bus, port=str(sim.path), usb_latency_ms=10.0, **(bus or {})),
        motion=dataclasses.replace(cfg.motion, **(motion or {})),
        policy=dataclasses.replace(cfg.policy, **(policy or {})),
        socket=dataclasses.replace(cfg.socket, telemetry_hz=cfg.motion.rate_hz),
        joints=[dataclasses.replace(j, **(joints or {})) for j in cfg.joints],
    )
    path = tmp_path / name
    path.write_text(dump_config(cfg))
    return path


@dataclass
class Record:
    """A telemetry record as the watch stream brought it (angles in degrees)."""

    raw: dict[str, Any]

    @property
    def t(self) -> float:
        return float(self.raw["t"])

    def j(self, which: str) -> tuple[float, float] | None:
        v = self.raw[which]
        return None if v is None else (float(v["pan_deg"]), float(v["tilt_deg"]))

    @property
    def target(self) -> tuple[float, float]:
        got = self.j("target")
        assert got is not None
        return got

    @property
    def goal(self) -> tuple[float, float]:
        got = self.j("goal")
        assert got is not None
        return got

    @property
    def present(self) -> tuple[float, float] | None:
        return self.j("present")


def near(a: Sequence[float] | None, b: Sequence[float], tol: float = TICK_DEG) -> bool:
    return a is not None and all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


@dataclass
class Bridge:
    """A running ``bridge run`` (``-v``: its info log on stderr) with its outputs."""

    proc: subprocess.Popen[str]
    socket: Path
    telemetry: Path
    summary_path: Path
    started: float
    pid: int = 0  # the daemon's own process (under umockdev, a child of ``proc``)
    log: list[tuple[float, str]] = field(default_factory=list)
    records: list[Record] = field(default_factory=list)
    _cond: threading.Condition = field(default_factory=threading.Condition)
    _threads: list[threading.Thread] = field(default_factory=list)
    _log_thread: threading.Thread | None = None

    def _log_reading(self) -> bool:
        """The log's reader has not reached its end yet (after the exit it still may be: a loaded
        machine runs it late)."""
        return self._log_thread is not None and self._log_thread.is_alive()

    # -- waiting ------------------------------------------------------------------------------------
    def _wait(self, what: str, found: Callable[[], Any], timeout: float) -> Any:
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                got = found()
                if got is not None and got is not False:
                    return got
                left = deadline - time.monotonic()
                exited = self.proc.poll() is not None and what != "exit"
                if left <= 0 or (exited and not self._log_reading()):
                    tail = "\n".join(line for _, line in self.log[-15:])
                    raise AssertionError(
                        f"timed out waiting for {what} (exit code {self.proc.poll()}); log tail:\n{tail}"
                    )
                self._cond.wait(min(left, 0.5))

    def wait_log(self, text: str, timeout: float = 20.0, after: float = 0.0) -> float:
        """The receive time of the first log line after ``after`` containing ``text``."""

        def found() -> float | None:
            return next((t for t, line in self.log if t >= after and text in line), None)

        t: float = self._wait(f"log line {text!r}", found, timeout)
        return t

    def wait_record(
        self, pred: Callable[[Record], bool], what: str, timeout: float = 10.0, after: float = -math.inf
    ) -> Record:
        """The first telemetry record with ``t > after`` for which ``pred`` holds."""

        def found() -> Record | None:
            return next((r for r in self.records if r.t > after and pred(r)), None)

        rec: Record = self._wait(what, found, timeout)
        return rec

    def latest(self) -> Record:
        with self._cond:
            return self.records[-1]

    def has_log(self, text: str) -> bool:
        """Whether a line so far has ``text``; after the exit, the whole log (read to its end)."""
        if self.proc.poll() is not None and self._log_thread is not None:
            self._log_thread.join(10.0)
        with self._cond:
            return any(text in line for _, line in self.log)

    # -- requests -----------------------------------------------------------------------------------
    def ctl(self, **message: Any) -> dict[str, Any]:
        with CtlClient(self.socket) as c:
            return c.request(message)

    def goto(self, pan: float, tilt: float) -> float:
        """A goto; the time it was answered (the target is set by then)."""
        reply = self.ctl(cmd="goto", pan_deg=pan, tilt_deg=tilt)
        assert reply == {"ok": True}, reply
        return time.monotonic()

    def arrive(self, pan: float, tilt: float, timeout: float = 10.0) -> Record:
        """A goto, then the first record whose command has settled on it and whose present position is
        within a tick of it."""
        t = self.goto(pan, tilt)
        return self.wait_record(
            lambda r: (
                near(r.present, (pan, tilt))
                and near(r.target, (pan, tilt), 1e-6)
                and near(r.goal, (pan, tilt), 1e-6)
            ),
            f"arrival at ({pan}, {tilt})",
            timeout,
            after=t,
        )

    # -- stopping -----------------------------------------------------------------------------------
    def finish(self, sig: int | None = signal.SIGTERM, timeout: float = 20.0) -> Finished:
        """Stop it (``sig`` to the daemon itself, not to a umockdev wrapper; None: wait for
        ``--duration``), then read its outputs."""
        if sig is not None and self.proc.poll() is None:
            os.kill(self.pid, sig)
        code = self.proc.wait(timeout)
        for th in self._threads:
            th.join(5.0)
        summary = json.loads(self.summary_path.read_text()) if self.summary_path.exists() else None
        rows = telemetry_rows(self.telemetry) if self.telemetry.exists() else []
        return Finished(code, [line for _, line in self.log], summary, rows)

    def kill(self) -> None:
        """Kill the whole process group (a umockdev wrapper's children too: nothing is left behind)."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)


@dataclass
class Finished:
    code: int
    log: list[str]
    summary: dict[str, Any] | None
    rows: list[list[float]]

    def tracebacks(self) -> list[str]:
        return [line for line in self.log if "Traceback" in line]

    def check_limits(self) -> None:
        """Every goal in the telemetry CSV is inside the joint limits; the summary counted none outside."""
        assert self.rows, "no telemetry"
        (plo, phi), (tlo, thi) = LIMITS["pan"], LIMITS["tilt"]
        for row in self.rows:
            assert plo - 1e-9 <= row[3] <= phi + 1e-9 and tlo - 1e-9 <= row[4] <= thi + 1e-9, row
        assert self.summary is not None
        assert self.summary["limit_violations"] == 0
        assert self.summary["bus"]["clamped"] == 0  # the bus never had to clamp a goal either


def telemetry_rows(path: Path) -> list[list[float]]:
    lines = path.read_text().splitlines()
    assert lines[0] == (
        "t,target_pan_deg,target_tilt_deg,goal_pan_deg,goal_tilt_deg,present_pan_deg,present_tilt_deg"
    )
    return [[float(c) if c else math.nan for c in ln.split(",")] for ln in lines[1:]]


def start_bridge(
    tmp_path: Path,
    config: Path,
    *,
    hid: str = "path:/dev/none",
    testbed: Path | None = None,
    duration: float | None = None,
    watch: bool = True,
    wait: bool = True,
    extra: Sequence[str] = (),
) -> Bridge:
    """``bridge -v run`` with a socket, telemetry and summary in ``tmp_path``; under ``firmware-sim
    trackball run TESTBED`` when given. ``wait``: return once it steers (its "steering" log line), with
    the telemetry stream being collected (``watch``)."""
    sock, tel, summ = tmp_path / "ctl.sock", tmp_path / "tel.csv", tmp_path / "summary.json"
    argv = [*BRIDGE, "-v", "run", "--config", str(config), "--hid", hid, "--socket", str(sock),
            "--telemetry", str(tel), "--summary", str(summ), *extra]  # fmt: skip
    if duration is not None:
        argv += ["--duration", str(duration)]
    if testbed is not None:
        argv = [FSIM, "trackball", "run", str(testbed), "--", *argv]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        argv, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env, start_new_session=True
    )
    b = Bridge(proc, sock, tel, summ, time.monotonic())

    def read_log() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            with b._cond:
                b.log.append((time.monotonic(), line.rstrip("\n")))
                b._cond.notify_all()
        with b._cond:
            b._cond.notify_all()

    th = threading.Thread(target=read_log, daemon=True)
    th.start()
    b._threads.append(th)
    b._log_thread = th
    if wait:
        try:
            b.wait_log("steering (")
            b.pid = int(b.ctl(cmd="state")["state"]["pid"])
            if watch:
                _watch(b)
        except BaseException:
            b.kill()  # a start that failed leaves no daemon (or umockdev wrapper) behind
            raise
    else:
        b.pid = proc.pid
    return b


def _watch(b: Bridge) -> None:
    ready = threading.Event()

    def run() -> None:
        try:
            client = CtlClient(b.socket)
        except CtlConnectionError:
            ready.set()
            return
        with client:
            head = client.request({"cmd": "watch"})
            assert head.get("ok"), head
            client._sock.settimeout(None)
            ready.set()
            while True:
                try:
                    rec = client._line()
                except (CtlConnectionError, OSError, ValueError):
                    break
                with b._cond:
                    b.records.append(Record(rec))
                    b._cond.notify_all()

    th = threading.Thread(target=run, daemon=True)
    th.start()
    b._threads.append(th)
    assert ready.wait(10.0)
    b.wait_record(lambda r: True, "the first telemetry record")


def sim_stats(sim: Sim) -> dict[str, int]:
    stats: dict[str, int] = sim.ctl(cmd="state")["stats"]
    return stats


def peek(sim: Sim, servo_id: int, address: int, length: int = 1) -> int:
    value: int = sim.ctl(cmd="peek", id=servo_id, address=address, length=length)["value"]
    return value


TORQUE_ENABLE, HARDWARE_ERROR, BUS_WATCHDOG, GOAL_POSITION, PRESENT_POSITION = 64, 70, 98, 116, 132
RETURN_DELAY_TIME = 9


def wait_sim(sim: Sim, pred: Callable[[dict[str, Any]], bool], what: str, timeout: float = 10.0) -> float:
    """Poll the simulator's ``state`` until ``pred`` holds; the time it first did."""
    deadline = time.monotonic() + timeout
    while True:
        state = sim.ctl(cmd="state")
        now = time.monotonic()
        if pred(state):
            return now
        assert now < deadline, f"timed out waiting for the simulator: {what}: {state}"
        time.sleep(0.005)  # a control round trip is ~0.1 ms: do not flood the simulator's loop


def build_testbed(tmp_path: Path, descriptor: Path, script: list[dict[str, Any]], **opts: str) -> Path:
    """A umockdev testbed of ``descriptor`` playing ``script`` (motion-script lines)."""
    motion = tmp_path / "motion.jsonl"
    motion.write_text("".join(json.dumps(line) + "\n" for line in script))
    out = tmp_path / "tb"
    args = [FSIM, "trackball", "build", "--descriptor", str(descriptor), "--script", str(motion),
            "--out", str(out)]  # fmt: skip
    for k, v in opts.items():
        args += [f"--{k.replace('_', '-')}", v]
    subprocess.run(args, check=True, capture_output=True)
    return out
