"""The gimbal service and the remote ctl over real Zenoh sessions (in this process, explicit TCP endpoints on
localhost, no multicast scouting): a daemon on the fake servo bus and the real clock, served on its key."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
import zenoh

from bridge.clock import SystemClock
from bridge.config import Config, RemoteConfig
from bridge.control.events import Motion
from bridge.daemon.inputs import ThreadedInput
from bridge.daemon.loop import Daemon
from bridge.frontends.remote.ctl import request, watch
from bridge.frontends.remote.gimbal import GimbalService
from bridge.frontends.remote.protocol import InputEncoder, input_key
from bridge.frontends.remote.session import close_session, open_session, session_config
from bridge.servo.fake import FakeServoBus


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass
class Served:
    daemon: Daemon
    services: list[GimbalService]
    gimbal: zenoh.Session
    client: zenoh.Session
    thread: threading.Thread


@pytest.fixture
def served() -> Iterator[Served]:
    port = free_port()
    rcfg = RemoteConfig(listen=[f"tcp/127.0.0.1:{port}"], input_timeout_s=0.3, telemetry_hz=100.0)
    gimbal = open_session(session_config(rcfg))
    client = open_session(session_config(RemoteConfig(connect=[f"tcp/127.0.0.1:{port}"])))
    clock = SystemClock()
    cfg = Config()
    daemon = Daemon(cfg, FakeServoBus(cfg.joints, clock), ThreadedInput(None), clock, telemetry_hz=100.0)
    daemon.open()
    services = [
        GimbalService(gimbal, key, daemon.service, clock, rcfg, boot="b") for key in ("site/a", "site/b")
    ]
    for s in services:
        s.start()
    th = threading.Thread(target=daemon.run, kwargs={"duration": 30.0}, daemon=True)
    th.start()
    try:
        yield Served(daemon, services, gimbal, client, th)
    finally:
        daemon.request_stop("test over")
        th.join(5.0)
        for s in services:
            s.close()
        close_session(client)
        close_session(gimbal)


def ask(s: Served, key: str, msg: dict[str, object]) -> list[tuple[str, dict[str, object]]]:
    return request(s.client, key, msg, timeout=3.0)


def test_control_messages_are_answered_by_the_loop(served: Served) -> None:
    [(rig, reply)] = ask(served, "site/a", {"cmd": "goto", "pan_deg": 10.0, "client": "bob", "id": 7})
    assert rig == "site/a" and reply == {"ok": True, "id": 7}
    [(_, lease)] = ask(served, "site/a", {"cmd": "lease", "action": "status", "client": "bob"})
    assert lease["ok"] and lease["you"] == "remote:bob"
    assert lease["lease"]["holder"] == "remote:bob"
    [(_, refused)] = ask(served, "site/a", {"cmd": "home", "client": "eve"})
    assert refused == {"ok": False, "error": "home: control is held by remote:bob; request the lease"}
    [(_, bad)] = ask(served, "site/a", {"cmd": "goto", "pan_deg": "x", "client": "bob"})
    assert bad == {"ok": False, "error": "goto: field 'pan_deg' must be a number, got \"x\""}
    [(_, misnamed)] = ask(served, "site/a", {"cmd": "home", "client": "bad name!", "id": 8})
    assert misnamed == {
        "ok": False,
        "error": "home: field 'client' must be a name of 1 to 64 letters, digits and - _ . : @, "
        'got "bad name!"',
        "id": 8,
    }
    [(_, w)] = ask(served, "site/a", {"cmd": "watch"})
    assert w == {"ok": False, "error": "watch: subscribe to site/a/telemetry instead"}
    reply = served.client.get("site/a/ctl", payload=b"{nope", timeout=3.0)
    [r] = list(reply)
    assert r.ok is not None and json.loads(r.ok.payload.to_bytes())["error"].startswith("not JSON")


def test_a_wildcard_reaches_every_rig_and_state_answers(served: Served) -> None:
    replies = ask(served, "site/*", {"cmd": "stats"})
    assert [rig for rig, _ in replies] == ["site/a", "site/b"]
    assert all(r["ok"] for _, r in replies)
    [state] = list(served.client.get("site/b/state", timeout=3.0))
    assert state.ok is not None and str(state.ok.key_expr) == "site/b/state"
    snap = json.loads(state.ok.payload.to_bytes())
    assert snap["v"] == 1 and snap["limits"]["pan_deg"] == [-170.0, 170.0] and snap["controller"] is None
    assert ask(served, "nobody/here", {"cmd": "state"}) == []


def test_telemetry_is_published(served: Served) -> None:
    got = []
    for rig, rec in watch(served.client, "site/*", timeout=3.0):
        got.append((rig, rec))
        if {r for r, _ in got} == {"site/a", "site/b"} and len(got) >= 6:
            break
    assert {r for r, _ in got} == {"site/a", "site/b"}
    assert all(rec["v"] == 1 and "present" in rec for _, rec in got)


def test_input_steers_under_the_lease_and_silence_loses_it_within_the_timeout(served: Served) -> None:
    pub = served.client.declare_publisher(input_key("site/a"))
    enc = InputEncoder("alice", "s1", boot="b")
    records = watch(served.client, "site/a", timeout=3.0)
    for _ in range(20):
        pub.put(enc.batch([Motion(counts=((40, -20),))], time.monotonic(), time.monotonic()).encode())
    pub.put(b'{"v": 1, "seq": "nope"}')  # refused, counted, nothing moves
    last_sent = time.monotonic()
    lost_at = None
    holder = None
    for _, rec in records:
        if holder is None and rec["target"]["pan_deg"] < -5.0:
            holder = rec["controller"]
        if rec["input"] == "lost":
            lost_at = rec["t"]
            break
    assert holder == "remote:alice"
    assert lost_at is not None
    # the watchdog fires at the timeout after the last message; telemetry shows it within one record
    assert 0.3 - 0.01 <= lost_at - last_sent <= 0.3 + 0.1
    service = served.services[0]
    [(_, st)] = ask(served, "site/a", {"cmd": "state"})
    assert st["state"]["controller"] is None  # the silent operator's lease was released
    assert service.bad_messages == 1
    tracker = service.trackers["alice"]
    assert tracker.stats.applied == 20 and tracker.stats.timeouts == 1
    pub.undeclare()  # zenoh's stub leaves undeclare() unannotated
