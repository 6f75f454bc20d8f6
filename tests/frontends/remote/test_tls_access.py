"""The shipped Zenoh configs (configs/zenoh/): mutual TLS and access control by certificate name. With
certificates of a throwaway CA (openssl) and the files' paths and endpoints pointed at them: the named
operator steers, queries and watches the rig; another certificate of the same CA gets no answer and no
telemetry; a plain TCP client does not get in at all."""

from __future__ import annotations

import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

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

CONFIGS = Path(__file__).resolve().parents[3] / "configs" / "zenoh"
KEY = "site/mast1"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def certificates(d: Path) -> None:
    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=d)

    run("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes", "-keyout", "ca.key",
        "-out", "ca.pem", "-days", "2", "-subj", "/CN=test rig CA")  # fmt: skip
    (d / "ext.cnf").write_text(
        "subjectAltName=DNS:mast1.example.net,IP:127.0.0.1\nextendedKeyUsage=serverAuth,clientAuth\n"
    )
    for name in ("mast1", "operator1", "intruder"):
        run("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes", "-keyout", f"{name}.key",
            "-out", f"{name}.csr", "-subj", f"/CN={name}")  # fmt: skip
        run("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
            "-out", f"{name}.pem", "-days", "2", "-extfile", "ext.cnf")  # fmt: skip


def adapted(src: str, dst: Path, d: Path, port: int, *, who: str = "operator1") -> Path:
    text = (CONFIGS / src).read_text()
    text = text.replace("/etc/bridge/tls/", f"{d}/").replace("operator1.", f"{who}.")
    text = text.replace("tls/0.0.0.0:7447", f"tls/127.0.0.1:{port}")
    text = text.replace("tls/mast1.example.net:7447", f"tls/127.0.0.1:{port}")
    dst.write_text(text)
    return dst


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[tuple[Path, int]]:
    certificates(tmp_path)
    port = free_port()
    zc = adapted("gimbal-tls.json5", tmp_path / "gimbal.json5", tmp_path, port)
    gimbal = open_session(session_config(RemoteConfig(zenoh_config=str(zc))))
    clock = SystemClock()
    cfg = Config()
    daemon = Daemon(cfg, FakeServoBus(cfg.joints, clock), ThreadedInput(None), clock, telemetry_hz=100.0)
    daemon.open()
    service = GimbalService(gimbal, KEY, daemon.service, clock, RemoteConfig(telemetry_hz=100.0))
    service.start()
    th = threading.Thread(target=daemon.run, kwargs={"duration": 30.0}, daemon=True)
    th.start()
    try:
        yield tmp_path, port
    finally:
        daemon.request_stop("test over")
        th.join(5.0)
        service.close()
        close_session(gimbal)


def test_only_the_named_operator_gets_in(rig: tuple[Path, int]) -> None:
    d, port = rig
    op_cfg = adapted("operator-tls.json5", d / "op.json5", d, port)
    bad_cfg = adapted("operator-tls.json5", d / "bad.json5", d, port, who="intruder")
    op = open_session(session_config(RemoteConfig(zenoh_config=str(op_cfg))))
    bad = open_session(session_config(RemoteConfig(zenoh_config=str(bad_cfg))))
    plain = open_session(session_config(RemoteConfig(connect=[f"tcp/127.0.0.1:{port}"])))
    try:
        [(rig_key, reply)] = request(op, KEY, {"cmd": "goto", "pan_deg": 12.0, "client": "op1"}, timeout=3.0)
        assert rig_key == KEY and reply == {"ok": True}
        pub = op.declare_publisher(input_key(KEY))
        enc = InputEncoder("op1", "s")
        now = time.monotonic()
        pub.put(enc.batch([Motion(counts=((400, 0),))], now, now).encode())
        seen = [rec for _, rec in zip(range(5), (r for _, r in watch(op, KEY, timeout=3.0)), strict=False)]
        assert len(seen) == 5 and all(rec["controller"] == "remote:op1" for rec in seen)
        [(_, state)] = request(op, KEY, {"cmd": "state", "client": "op1"}, timeout=3.0)
        assert state["state"]["target"]["pan_deg"] < 12.0  # the ball's motion applied (right: pan down)
        pub.undeclare()  # zenoh's stub leaves undeclare() unannotated
        # another certificate of the same CA: its queries and subscriptions are denied
        assert request(bad, KEY, {"cmd": "home", "client": "x"}, timeout=1.0) == []
        assert list(watch(bad, KEY, timeout=0.5)) == []
        # no TLS at all: no link
        assert request(plain, KEY, {"cmd": "state"}, timeout=1.0) == []
        assert plain.info.peers_zid() == []
    finally:
        for s in (op, bad, plain):
            close_session(s)
