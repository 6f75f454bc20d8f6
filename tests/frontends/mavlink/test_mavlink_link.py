"""The MAVLink server's links in process (the real builder and loop on the fake servo bus, the real
clock): ``tcp:`` connecting and re-connecting, a serial link over a pseudo-terminal, ``udpin`` with two
ground stations, links that cannot be opened, signing with ``accept_unsigned``, a loop that does not
answer, and a close that ends the thread. Ground stations are sockets with pymavlink's codec."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import select
import socket
import time
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as c

from bridge.config import Config
from bridge.daemon.commands.service import CommandService
from bridge.daemon.prepare import InlinePreparer
from bridge.errors import DeviceError
from bridge.frontends.mavlink.link import LinkError
from bridge.frontends.mavlink.server import MavlinkServer
from bridge.frontends.mavlink.signing import signing_key
from bridge.frontends.mavlink.url import parse_mavlink_url
from tests.live_daemon import Live, live_daemon

NAN = math.nan
WAIT = 20.0


def config(**mavlink: Any) -> Config:
    cfg = Config()
    return dataclasses.replace(
        cfg,
        policy=dataclasses.replace(cfg.policy, lease_ttl_s=1.0, rate_timeout_s=0.3),
        mavlink=dataclasses.replace(cfg.mavlink, controller_timeout_s=1.0, **mavlink),
    )


@contextlib.contextmanager
def served(url: str, cfg: Config | None = None, **kw: Any) -> Iterator[tuple[Live, MavlinkServer]]:
    servers: list[MavlinkServer] = []
    cfg = cfg or config()

    def start(service: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        server = MavlinkServer(
            service, config.mavlink, parse_mavlink_url(url), lease_ttl=config.policy.lease_ttl_s, **kw
        )
        server.start()
        stack.callback(server.close)
        servers.append(server)

    with live_daemon(cfg, front_ends=[start], preparer=InlinePreparer()) as live:
        yield live, servers[0]


class Station:
    """A ground station on a file descriptor or socket, with pymavlink's codec (system 255/190)."""

    def __init__(self, fd: Any, sysid: int = 255, key: bytes | None = None, send_to: Any = None) -> None:
        self.fd = fd
        self.send_to = send_to
        self.mav = c.MAVLink(None, sysid, 190)
        self.rx = c.MAVLink(None)
        self.rx.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.rx.signing.secret_key = key
        self.got: list[Any] = []

    def _fileno(self) -> int:
        return self.fd if isinstance(self.fd, int) else int(self.fd.fileno())

    def write(self, data: bytes) -> None:
        if isinstance(self.fd, int):
            os.write(self.fd, data)
        elif self.send_to is not None:
            self.fd.sendto(data, self.send_to)
        else:
            self.fd.sendall(data)

    def send(self, msg: Any) -> bytes:
        data: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.write(data)
        return data

    def command(self, cmd: int, *p: float, target: tuple[int, int] = (1, 154)) -> None:
        params = [*p, *([0.0] * (7 - len(p)))]
        self.send(c.MAVLink_command_long_message(target[0], target[1], cmd, 0, *params))

    def recv(self, kind: str, pred: Any = lambda m: True, timeout: float = WAIT) -> Any:
        end = time.monotonic() + timeout
        while True:
            for i, m in enumerate(self.got):
                if m.get_type() == kind and pred(m):
                    del self.got[: i + 1]
                    return m
            self.got.clear()
            left = end - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {kind} came")
            ready, _, _ = select.select([self._fileno()], [], [], min(left, 0.5))
            if not ready:
                continue
            try:
                data = os.read(self.fd, 4096) if isinstance(self.fd, int) else self.fd.recv(65536)
            except OSError:
                data = b""
            if not data:
                raise AssertionError(f"closed while waiting for {kind}")
            self.got.extend(m for m in self.rx.parse_buffer(data) or [] if m.get_type() != "BAD_DATA")

    def none(self, kind: str, span: float) -> None:
        with contextlib.suppress(AssertionError):
            m = self.recv(kind, timeout=span)
            raise RuntimeError(f"unexpected {m}")

    def ack(self, cmd: int) -> int:
        return int(self.recv("COMMAND_ACK", lambda m: m.command == cmd).result)


def test_tcp_connects_at_start_and_again_when_the_connection_drops() -> None:
    with socket.socket() as lsn:
        lsn.bind(("127.0.0.1", 0))
        lsn.listen(2)
        port = lsn.getsockname()[1]
        with served(f"tcp:127.0.0.1:{port}") as (_live, server):
            lsn.settimeout(WAIT)
            conn, _ = lsn.accept()
            with conn:
                gcs = Station(conn)
                gcs.recv("HEARTBEAT")
                gcs.command(512, 281)
                assert gcs.ack(512) == 0
                assert gcs.recv("GIMBAL_MANAGER_STATUS").gimbal_device_id == 1
            # the ground station went away: the rig connects again
            conn2, _ = lsn.accept()
            with conn2:
                gcs = Station(conn2)
                gcs.recv("HEARTBEAT")
                gcs.command(1000, 10.0, -20.0, NAN, NAN, 0, 0, 1)
                assert gcs.ack(1000) == 0
            assert server.link.reconnects == 1


def test_a_serial_link_over_a_pseudo_terminal() -> None:
    master, slave = os.openpty()
    try:
        path = os.ttyname(slave)
        with served(f"{path},57600") as (live, _server):
            gcs = Station(master)
            gcs.command(512, 280)
            assert gcs.ack(512) == 0
            info = gcs.recv("GIMBAL_MANAGER_INFORMATION")
            assert (info.yaw_min, info.yaw_max) == pytest.approx((math.radians(-170.0), math.radians(170.0)))
            gcs.command(1000, 5.0, 30.0, NAN, NAN, 0, 0, 1)
            assert gcs.ack(1000) == 0
            assert live.service.view.state_reply()["target"] == pytest.approx(
                {"pan_deg": -30.0, "tilt_deg": 5.0}
            )
    finally:
        os.close(master)
        os.close(slave)


def test_udpin_answers_the_asker_and_broadcasts_to_every_peer() -> None:
    with served("udpin:127.0.0.1:0") as (_live, server):
        port = int(server.where.rsplit(":", 1)[1])
        socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
        try:
            a, b = (
                Station(s, sysid, send_to=("127.0.0.1", port))
                for s, sysid in zip(socks, (255, 254), strict=True)
            )
            for g in (a, b):
                g.send(c.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
            for g in (a, b):
                g.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 154)
            a.command(512, 283)
            assert a.ack(512) == 0
            a.recv("GIMBAL_DEVICE_INFORMATION")
            b.none("GIMBAL_DEVICE_INFORMATION", span=0.5)  # the answer went to the asker only
            b.recv("GIMBAL_MANAGER_STATUS")  # while broadcasts reach both
        finally:
            for s in socks:
                s.close()


def test_links_that_cannot_be_opened_are_device_errors() -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        closed = probe.getsockname()[1]  # bound, never listening: connections are refused
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
            busy.bind(("127.0.0.1", 0))
            taken = busy.getsockname()[1]
            for url, why in [
                (f"tcp:127.0.0.1:{closed}", "cannot connect"),
                (f"udpin:127.0.0.1:{taken}", "cannot open it"),
                ("/dev/no-such-port,57600", "cannot open the serial port"),
                ("udpout:no-such-host.invalid:14550", "cannot resolve"),
            ]:
                with pytest.raises(LinkError) as info, served(url):
                    pass
                assert isinstance(info.value, DeviceError)
                assert str(info.value).startswith(f"--mavlink {parse_mavlink_url(url)}: {why}"), str(
                    info.value
                )


def test_signing_with_accept_unsigned() -> None:
    key = signing_key("bench")
    with served("udpin:127.0.0.1:0", signing_key=key, accept_unsigned=True) as (_live, server):
        port = int(server.where.rsplit(":", 1)[1])
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            unsigned = Station(s, send_to=("127.0.0.1", port))
            unsigned.rx.signing.secret_key = key  # it reads the rig's signed frames
            unsigned.rx.signing.allow_unsigned_callback = lambda mav, msg_id: False
            unsigned.command(512, 281)
            assert unsigned.ack(512) == 0  # unsigned, but accepted: the migration aid
            stranger = c.MAVLink(None, 255, 190)
            stranger.signing.secret_key = signing_key("not the key")
            stranger.signing.sign_outgoing = True
            unsigned.write(
                c.MAVLink_command_long_message(1, 154, 512, 0, 280, 0, 0, 0, 0, 0, 0).pack(stranger)
            )
            unsigned.none("GIMBAL_MANAGER_INFORMATION", span=0.5)  # a bad signature never is
            assert server.refused_signature == 1


def test_a_loop_that_does_not_answer_gets_temporarily_rejected_and_applies_nothing() -> None:
    with served("udpin:127.0.0.1:0") as (live, server):
        port = int(server.where.rsplit(":", 1)[1])
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            gcs = Station(s, send_to=("127.0.0.1", port))
            gcs.command(1000, 0.0, -10.0, NAN, NAN, 0, 0, 1)
            assert gcs.ack(1000) == 0
            live.daemon.request_stop("the test stops the loop")
            end = time.monotonic() + WAIT
            while not live.daemon.shutdown_part.done:  # the loop has returned and shut down
                assert time.monotonic() < end, "the loop did not stop"
                time.sleep(0.01)
            gcs.command(1000, 0.0, -40.0, NAN, NAN, 0, 0, 1)
            assert gcs.ack(1000) == 1  # TEMPORARILY_REJECTED after the command layer's reply timeout
            assert live.service.view.state_reply()["target"]["pan_deg"] == pytest.approx(10.0)


def test_close_ends_the_thread_and_frees_the_port() -> None:
    with served("tcpin:127.0.0.1:0") as (_live, server):
        port = int(server.where.rsplit(":", 1)[1])
        thread = server._thread
        assert thread is not None and thread.is_alive()
        with socket.create_connection(("127.0.0.1", port), timeout=WAIT) as conn:
            Station(conn).recv("HEARTBEAT")
    assert not thread.is_alive()
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=WAIT).close()


class _View:
    """What the server reads of a daemon whose servos were not read yet (``present`` None)."""

    def __init__(self) -> None:
        from bridge.control.params import Params

        self.params = Params()
        self.present: tuple[float, float, float] | None = None

    def pose(self) -> Any:
        from bridge.daemon.view import Pose

        lim = self.params.limits
        return Pose(
            0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), self.present, (0.0, 0.0, 0.0), lim, False, True, False
        )


class _Service:
    def __init__(self) -> None:
        from bridge.clock import SystemClock

        self.clock = SystemClock()
        self.view = _View()

    def holder(self) -> None:
        return None

    def report(self, name: str, counters: object) -> None:
        """The stats reply's front-end counters: not asked for here."""


def test_no_heartbeat_before_the_rig_can_answer() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs_sock:
        gcs_sock.bind(("127.0.0.1", 0))
        port = gcs_sock.getsockname()[1]
        service = _Service()
        server = MavlinkServer(
            service,  # type: ignore[arg-type]
            Config().mavlink,
            parse_mavlink_url(f"udpout:127.0.0.1:{port}"),
            lease_ttl=5.0,
        )
        server.start()
        try:
            gcs = Station(gcs_sock, send_to=("127.0.0.1", port))
            gcs.none("HEARTBEAT", span=0.5)  # udpout sends from the start, but not before a reading
            service.view.present = (0.1, 0.0, 0.0)
            hb = gcs.recv("HEARTBEAT")
            assert (hb.type, hb.get_srcSystem(), hb.get_srcComponent()) == (26, 1, 154)
        finally:
            server.close()
