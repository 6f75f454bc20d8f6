"""Remote operation as processes on localhost, explicit TCP endpoints (no multicast scouting): the operator
(``bridge operate``) under umockdev reading a scripted trackball through the real hidapi ``hidraw``
backend, gimbals (``bridge run --remote``) driving ``firmware-sim dxl`` servos.

- Two gimbals steered together, one of them through a relay that drops, duplicates and reorders
  messages, both end where the same motion steered locally (``bridge run --hid``) ends, within one tick.
- The operator killed mid-drag: the gimbal's input-lost policy applies within its timeout.
- The lease: the operator holds control; another client's ``bridge ctl --remote`` is refused until it
  takes the lease over, and then the operator's input is refused.

Skipped only when umockdev is missing outside CI (under CI a missing umockdev fails).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from bridge.config import Config, RemoteConfig, dump_config
from bridge.control.events import Motion
from bridge.frontends.remote.ctl import request, watch
from bridge.frontends.remote.protocol import InputEncoder, input_key
from bridge.frontends.remote.session import close_session, open_session, session_config
from tests.cli.test_daemon_e2e import expected_after_one_drag
from tests.servo.conftest import Sim, launch

FSIM = str(Path(sys.executable).with_name("firmware-sim"))
BRIDGE = [sys.executable, "-m", "bridge"]
TICK_DEG = 360.0 / 4096.0
SLIMBLADE = (
    Path(__file__).resolve().parents[2] / "data" / "hid-descriptors" / "kensington_slimblade_047d_2041.txt"
)
RELAY = Path(__file__).resolve().with_name("relay.py")
START_DELAY_MS = 2000  # the trackball's first report after the program under umockdev starts


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


class Proc:
    """A process whose stderr (or stdout) lines are collected as they come."""

    def __init__(self, argv: list[str], *, stream: str = "stderr", **kw: Any) -> None:
        self.argv = argv
        self.p = subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw
        )
        self.lines: list[str] = []
        self.other: list[str] = []
        self._cond = threading.Condition()
        main, other = (self.p.stderr, self.p.stdout) if stream == "stderr" else (self.p.stdout, self.p.stderr)
        for s, into in ((main, self.lines), (other, self.other)):
            threading.Thread(target=self._read, args=(s, into), daemon=True).start()

    def _read(self, s: Any, into: list[str]) -> None:
        for line in s:
            with self._cond:
                into.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def wait_line(self, pattern: str, timeout: float = 20.0) -> str:
        rx = re.compile(pattern)
        with self._cond:
            ok = self._cond.wait_for(
                lambda: any(rx.search(ln) for ln in self.lines) or self.p.poll() is not None, timeout
            )
            found = [ln for ln in self.lines if rx.search(ln)]
        assert ok and found, f"{self.argv[:6]}: no line {pattern!r}: {self.lines[-10:]} {self.other[-5:]}"
        return found[0]

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 10.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
        code = self.p.wait(timeout)
        time.sleep(0)  # let the reader threads take the last lines
        return code

    def join_output(self, timeout: float = 5.0) -> None:
        with self._cond:
            self._cond.wait_for(lambda: self.p.poll() is not None, timeout)


@pytest.fixture
def procs() -> Iterator[list[Proc]]:
    started: list[Proc] = []
    yield started
    for pr in started:
        if pr.p.poll() is None:
            pr.p.kill()
            pr.p.wait(10)


@pytest.fixture
def sims(tmp_path: Path) -> Iterator[list[Sim]]:
    started: list[Sim] = []
    yield started
    for s in started:
        s.stop()


def motion_script(path: Path, *, drags: str = "three") -> Path:
    """Motion in the device's counts and HID signs (``dy < 0`` is up). ``three``: a drag right and up,
    a pause that ends it, button 1 (fine) held over a drag left and down, a pause, a drag down; each drag
    stays inside the ball, so its end does not depend on how reports were batched. ``long``: 1.5 s right."""
    lines = []
    t = 0.0
    if drags == "three":
        for _ in range(40):
            lines.append({"t": round(t, 4), "dx": 40, "dy": -20})
            t += 0.01
        t += 0.6
        lines.append({"t": round(t, 4), "buttons": [1]})
        t += 0.15  # (an edge read in one batch with motion gives that motion the state after the edge)
        for _ in range(30):
            lines.append({"t": round(t, 4), "dx": -60, "dy": 10, "buttons": [1]})
            t += 0.01
        t += 0.15
        lines.append({"t": round(t, 4), "buttons": []})
        t += 0.6
        for _ in range(25):
            lines.append({"t": round(t, 4), "dx": 10, "dy": 30})
            t += 0.01
    else:
        for _ in range(150):
            lines.append({"t": round(t, 4), "dx": 20, "dy": 0})
            t += 0.01
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))
    return path


def build_testbed(tmp_path: Path, name: str, script: Path) -> Path:
    out = tmp_path / name
    subprocess.run(
        [FSIM, "trackball", "build", "--descriptor", str(SLIMBLADE), "--script", str(script),
         "--start-delay-ms", str(START_DELAY_MS), "--out", str(out)],
        check=True, capture_output=True,
    )  # fmt: skip
    return out


def rig_config(
    tmp_path: Path, name: str, sim: Sim, *, remote: RemoteConfig | None = None, **policy: Any
) -> Path:
    cfg = Config().with_overrides(port=str(sim.path))
    cfg = dataclasses.replace(
        cfg,
        # a lenient reply timeout (2 x 50 ms): these machines are shared, and a simulator process that
        # misses a 24 ms reply under load makes the bus reconnect, which is not what these tests are about
        bus=dataclasses.replace(cfg.bus, usb_latency_ms=50.0),
        policy=dataclasses.replace(cfg.policy, **policy),
        remote=remote if remote is not None else cfg.remote,
    )
    path = tmp_path / f"{name}.toml"
    path.write_text(dump_config(cfg))
    return path


def gimbal(tmp_path: Path, name: str, sim: Sim, port: int, procs: list[Proc], **kw: Any) -> tuple[Proc, Path]:
    summary = tmp_path / f"{name}-summary.json"
    argv = [*BRIDGE, "-v", "run", "--config", str(rig_config(tmp_path, name, sim, **kw)), "--remote", name,
            "--zenoh-listen", f"tcp/127.0.0.1:{port}", "--no-socket", "--duration", "60",
            "--summary", str(summary)]  # fmt: skip
    pr = Proc(argv)
    procs.append(pr)
    pr.wait_line(rf"remote: rig {name} on Zenoh")
    return pr, summary


def settle(session: Any, key: str, timeout: float = 15.0) -> dict[str, Any]:
    """Poll ``KEY/state`` until the command has arrived at the target and the servos are within a tick."""
    deadline = time.monotonic() + timeout
    while True:
        [(_, state)] = request(session, key, {"cmd": "state"}, timeout=2.0)
        st = state["state"]
        g, tg, pr = st["goal"], st["target"], st["present"]
        if pr is not None and g == tg and all(abs(pr[k] - g[k]) <= TICK_DEG for k in ("pan_deg", "tilt_deg")):
            return dict(st)
        assert time.monotonic() < deadline, f"{key} did not settle: {st}"
        time.sleep(0.05)


def stopped(pr: Proc, summary: Path) -> dict[str, Any]:
    assert pr.stop() == 0, pr.lines[-5:]
    pr.join_output()
    result: dict[str, Any] = json.loads(summary.read_text())
    return result


def close_enough(a: dict[str, float], b: dict[str, float], tol: float) -> bool:
    return all(abs(a[k] - b[k]) <= tol for k in ("pan_deg", "tilt_deg"))


@pytest.fixture(scope="module")
def steered(tmp_path_factory: pytest.TempPathFactory, umockdev_run: str) -> Iterator[dict[str, Any]]:
    """One run of the motion: locally, and remotely to gimbals A (direct) and B (through the faulty relay)."""
    tmp = tmp_path_factory.mktemp("steered")
    script = motion_script(tmp / "motion.jsonl")
    tb = build_testbed(tmp, "tb", script)
    plist: list[Proc] = []
    slist: list[Sim] = []
    try:
        # the same motion steered locally
        local_sim = launch(tmp, name="dxl-local")
        slist.append(local_sim)
        local_summary = tmp / "local-summary.json"
        local = subprocess.run(
            [FSIM, "trackball", "run", str(tb), "--", *BRIDGE, "-v", "run", "--config",
             str(rig_config(tmp, "local", local_sim)), "--hid", "1209:0001", "--no-socket",
             "--duration", "6.5", "--summary", str(local_summary)],
            capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
        assert local.returncode == 0, local.stderr
        # remotely
        pa, pb, pr = free_port(), free_port(), free_port()
        sim_a, sim_b = launch(tmp, name="dxl-a"), launch(tmp, name="dxl-b")
        slist += [sim_a, sim_b]
        ga, sum_a = gimbal(tmp, "rigA", sim_a, pa, plist)
        gb, sum_b = gimbal(tmp, "rigB", sim_b, pb, plist)
        relay = Proc([sys.executable, str(RELAY), "--listen", f"tcp/127.0.0.1:{pr}", "--connect",
                      f"tcp/127.0.0.1:{pb}", "--src", "faulty", "--dst", "rigB", "--drop", "5", "--dup", "15",
                      "--swap", "25"], stream="stdout")  # fmt: skip
        plist.append(relay)
        relay.wait_line("^ready$")
        op_summary = tmp / "op-summary.json"
        op = Proc(
            [FSIM, "trackball", "run", str(tb), "--", *BRIDGE, "-v", "operate", "--hid", "1209:0001",
             "--remote", "rigA", "--remote", "faulty", "--client", "alice", "--zenoh-connect",
             f"tcp/127.0.0.1:{pa}", "--zenoh-connect", f"tcp/127.0.0.1:{pr}", "--duration", "6.0",
             "--summary", str(op_summary)]
        )  # fmt: skip
        plist.append(op)
        assert op.p.wait(60) == 0, op.lines[-10:]
        session = open_session(
            session_config(RemoteConfig(connect=[f"tcp/127.0.0.1:{pa}", f"tcp/127.0.0.1:{pb}"]))
        )
        try:
            state_a, state_b = settle(session, "rigA"), settle(session, "rigB")
        finally:
            close_session(session)
        relay.stop()
        yield {
            "local": json.loads(local_summary.read_text()),
            "local_log": local.stderr.splitlines(),
            "a": stopped(ga, sum_a),
            "b": stopped(gb, sum_b),
            "state_a": state_a,
            "state_b": state_b,
            "gimbal_a_log": ga.lines,
            "gimbal_b_log": gb.lines,
            "relay": relay.lines,
            "operator": json.loads(op_summary.read_text()),
            "operator_log": op.lines,
        }
    finally:
        for p in plist:
            if p.p.poll() is None:
                p.p.kill()
                p.p.wait(10)
        for s in slist:
            s.stop()


def why(steered: dict[str, Any]) -> str:
    """What to look at when the ends differ: the finals, overruns, and every warning of every process."""
    out = [f"{k}: {steered[k]['final']} overruns {steered[k]['overruns']}" for k in ("local", "a", "b")]
    for log in ("local_log", "gimbal_a_log", "gimbal_b_log", "operator_log"):
        out += [f"{log}: {ln}" for ln in steered[log] if "WARNING" in ln or "ERROR" in ln]
    return "\n".join(out)


def test_the_remote_gimbal_ends_where_the_local_steering_ends(steered: dict[str, Any]) -> None:
    local, a = steered["local"]["final"], steered["a"]["final"]
    # it went somewhere: right, and down on balance (level frame: the vertical parts add up to it)
    assert local["target"]["pan_deg"] < -20.0 and local["target"]["tilt_deg"] < 0.0
    assert close_enough(a["target"], local["target"], 1e-6), why(steered)
    assert close_enough(a["present"], local["present"], TICK_DEG)
    op = steered["operator"]
    assert op["reports"] == 97 and op["total"] == [50, 250, 0, 0] and op["presses"] == [1]
    assert op["rigs"]["rigA"]["records"] > 10  # the status line had the gimbal's telemetry
    assert steered["a"]["latency_count"] > 0


def test_dropped_duplicated_and_reordered_messages_change_nothing(steered: dict[str, Any]) -> None:
    relay = steered["relay"]
    assert [ln.split()[0] for ln in relay] == ["ready", "drop", "dup", "swap"], relay
    log = [ln for ln in steered["gimbal_b_log"] if "remote: operator alice:" in ln]
    # the gaps: the dropped message, and the one overtaken (seen missing, then late); stale: that late one
    # and the duplicate. A timeout comes only from the operator's end (its last message), if seen yet.
    assert len(log) == 1 and re.search(
        r" 2 stale \(duplicate or late\), 2 gaps \(2 missing\), [01] timeouts$", log[0]
    )
    local, b = steered["local"]["final"], steered["b"]["final"]
    assert close_enough(b["target"], local["target"], 1e-6), why(steered)
    assert close_enough(b["present"], local["present"], TICK_DEG)


def test_two_gimbals_steered_together_end_at_the_same_orientation(steered: dict[str, Any]) -> None:
    a, b = steered["a"]["final"], steered["b"]["final"]
    assert close_enough(a["target"], b["target"], 1e-6)
    assert close_enough(a["present"], b["present"], TICK_DEG)
    assert close_enough(steered["state_a"]["present"], steered["state_b"]["present"], TICK_DEG)


def test_the_operator_killed_mid_drag_loses_the_input_within_the_timeout(
    tmp_path: Path, umockdev_run: str, procs: list[Proc], sims: list[Sim]
) -> None:
    tb = build_testbed(tmp_path, "tb", motion_script(tmp_path / "long.jsonl", drags="long"))
    sim = launch(tmp_path, name="dxl")
    sims.append(sim)
    port = free_port()
    remote = RemoteConfig(input_timeout_s=0.3)
    g, summary = gimbal(tmp_path, "mast", sim, port, procs, remote=remote, input_lost="neutral",
                        input_lost_timeout_s=0.0)  # fmt: skip
    session = open_session(session_config(RemoteConfig(connect=[f"tcp/127.0.0.1:{port}"])))
    try:
        records = watch(session, "mast", timeout=10.0)
        op = Proc(
            [FSIM, "trackball", "run", str(tb), "--", *BRIDGE, "operate", "--hid", "1209:0001",
             "--remote", "mast", "--zenoh-connect", f"tcp/127.0.0.1:{port}"],
            start_new_session=True,
        )  # fmt: skip
        procs.append(op)
        killed_at = None
        lost: dict[str, Any] | None = None
        for _, rec in records:
            if killed_at is None and rec["target"]["pan_deg"] < -5.0:
                assert rec["controller"] is not None and rec["controller"].startswith("remote:operate:")
                os.killpg(op.p.pid, signal.SIGKILL)  # the operator and umockdev-run, mid-drag
                killed_at = time.monotonic()
            elif killed_at is not None and rec["input"] == "lost":
                lost = rec
                break
        assert killed_at is not None and lost is not None
        assert op.p.wait(10) == -signal.SIGKILL
        # reports came every 10 ms: the last message left at most a few ms before the kill
        assert 0.3 - 0.1 <= lost["t"] - killed_at <= 0.3 + 0.15
        assert lost["target"] == {"pan_deg": 0.0, "tilt_deg": 0.0}  # neutral, no delay: home
        freed = next(rec for _, rec in records if rec["controller"] is None)  # its lease goes too
        assert freed["t"] - lost["t"] < 0.1
        final = settle(session, "mast")
        assert close_enough(final["present"], {"pan_deg": 0.0, "tilt_deg": 0.0}, TICK_DEG)
    finally:
        close_session(session)
    stopped(g, summary)
    log = [ln for ln in g.lines if "silent for" in ln]
    assert len(log) == 1 and re.search(
        r"remote: operator operate:\S+ silent for 0\.3\d\d s: input lost", log[0]
    )


def until(get: Any, ok: Any, timeout: float = 5.0) -> dict[str, Any]:
    """``get()`` until ``ok`` of it (each ``get`` is a query the gimbal answers)."""
    deadline = time.monotonic() + timeout
    while True:
        got: dict[str, Any] = get()
        if ok(got):
            return got
        assert time.monotonic() < deadline, got
        time.sleep(0.02)


def ctl(port: int, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*BRIDGE, "ctl", "--remote", "mast", "--zenoh-connect", f"tcp/127.0.0.1:{port}", *args],
        capture_output=True, text=True, timeout=30, check=False,
    )  # fmt: skip


def test_the_lease_one_controller_at_a_time(tmp_path: Path, procs: list[Proc], sims: list[Sim]) -> None:
    sim = launch(tmp_path, name="dxl")
    sims.append(sim)
    port = free_port()
    g, summary = gimbal(tmp_path, "mast", sim, port, procs)
    session = open_session(session_config(RemoteConfig(connect=[f"tcp/127.0.0.1:{port}"])))
    pub = session.declare_publisher(input_key("mast"))
    enc = InputEncoder("alice", "s1")
    lock = threading.Lock()
    stop = threading.Event()

    def send(events: list[Any] | None) -> None:
        with lock:
            now = time.monotonic()
            pub.put((enc.heartbeat(now) if events is None else enc.batch(events, now, now)).encode())

    def heartbeats() -> None:  # alice's operator is alive (and keeps its lease) throughout
        while not stop.wait(0.1):
            send(None)

    def state() -> dict[str, Any]:
        [(_, reply)] = request(session, "mast", {"cmd": "state"}, timeout=2.0)
        return dict(reply["state"])

    hb = threading.Thread(target=heartbeats, daemon=True)
    hb.start()
    try:
        for _ in range(10):
            send([Motion(counts=((40, -20),))])
        pan, tilt = expected_after_one_drag(400, -200, "level")  # all 10 applied (the default frame)
        want = {"pan_deg": pan, "tilt_deg": tilt}
        moved = until(state, lambda st: close_enough(st["target"], want, 1e-9))
        assert moved["controller"] == "remote:alice"
        status = ctl(port, "lease")
        assert status.returncode == 0 and json.loads(status.stdout)["lease"]["holder"] == "remote:alice"
        refused = ctl(port, "--client", "bob", "goto", "--pan", "20", "--tilt", "0")
        assert refused.returncode == 2
        assert (
            refused.stderr.strip()
            == "bridge: error: goto: control is held by remote:alice; request the lease"
        )
        took = ctl(port, "--client", "bob", "lease", "request", "--force")
        assert took.returncode == 0 and json.loads(took.stdout)["lease"]["holder"] == "remote:bob"
        for _ in range(10):
            send([Motion(counts=((40, -20),))])  # refused now
        for _ in range(6):  # (a refusal has nothing to wait for: watch the target stay for 0.3 s)
            assert state()["target"] == moved["target"]
            time.sleep(0.05)
        went = ctl(port, "--client", "bob", "goto", "--pan", "20", "--tilt", "0")
        assert went.returncode == 0, went.stderr
        assert state()["target"] == {"pan_deg": 20.0, "tilt_deg": 0.0}
        [(_, stats)] = request(session, "mast", {"cmd": "stats"}, timeout=2.0)
        assert stats["ok"] and stats["stats"]["writes"] > 0
        released = ctl(port, "--client", "bob", "lease", "release")
        assert released.returncode == 0 and json.loads(released.stdout)["lease"]["holder"] is None
        send([Motion(counts=((40, -20),))])  # alice takes it back with her next message
        back = until(state, lambda st: st["target"]["pan_deg"] < 20.0)
        assert back["controller"] == "remote:alice"
    finally:
        stop.set()
        hb.join(2.0)
        pub.undeclare()
        close_session(session)
    result = stopped(g, summary)
    assert result["stop"] == "SIGTERM"
    assert math.isfinite(result["rate_hz"])
