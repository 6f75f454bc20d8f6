"""The rotctld server: hamlib's NET rotator protocol over TCP, turned into the command layer's messages.

An adapter on the :class:`~bridge.daemon.commands.service.CommandService`; the protocol itself is the
pure :mod:`bridge.frontends.rotctld.protocol` (the reader, the answers) and
:mod:`bridge.frontends.rotctld.rotator` (``handle``). For each connection:

1. the peer's address is checked against the allow-list (``rotator.allow``) before a byte is read: any
   other is closed unread and counted (``refused``); beyond :data:`MAX_CONNECTIONS` open at once, a new
   one is closed at once too;
2. the bytes are read as rotctld reads them (a stream, not lines) and every command is charged to the
   connection's token bucket (:data:`COMMANDS_PER_S`, :data:`BURST`); a client beyond it is not read
   from for a while, so the kernel's buffers push back on it;
3. each command is answered as the pure module says, at the rig's pose (``service.view.pose()``); one
   that steers (``P``, ``S``, ``K``, ``M``) is submitted under the lease client ``rotctld:HOST`` first and
   answered ``RPRT -9`` when the command layer refused it (the lease held elsewhere, a fault hold).

``M`` is a ``rate`` kept alive by the server's :class:`~bridge.frontends.rate_keeper.RateKeeper`, not
the connection's: it runs until that host's next ``S``, ``P``, ``K`` or ``M``, or a limit, also after the
client has disconnected (a rotator keeps turning when its controller goes).
"""

from __future__ import annotations

import contextlib
import logging
import math
import socket
import threading
from dataclasses import dataclass

from bridge.config import AllowList
from bridge.daemon.commands.limits import TokenBucket
from bridge.daemon.commands.service import CommandService
from bridge.errors import DeviceError
from bridge.frontends.rate_keeper import RateKeeper
from bridge.frontends.rotctld.protocol import CommandReader, Overlong, Quit, Request
from bridge.frontends.rotctld.rotator import RotatorRig, handle
from bridge.frontends.steering import Limits, Pose, Rate, message

log = logging.getLogger(__name__)

__all__ = [
    "BURST",
    "COMMANDS_PER_S",
    "MAX_CONNECTIONS",
    "RotatorSettings",
    "RotctldServer",
    "RotctldServerError",
]

#: Connections open at once (gpredict keeps one; rotctl opens one per invocation).
MAX_CONNECTIONS = 16
#: How often refused connections are reported in the log at most (s).
REPORT_EVERY_S = 10.0
#: Commands a second each connection may send (gpredict polls ``p`` a few times a second), and the burst.
COMMANDS_PER_S = 100.0
BURST = 200.0


class RotctldServerError(DeviceError):
    """The rotctld port cannot be served (in use, not an address of this machine): one line, exit 1."""


@dataclass(frozen=True)
class RotatorSettings:
    """What the rotator adds to the rig's joint limits: the pan facing north (rad), the speed of ``M``
    at 100 % (rad/s) and the ``_`` info line."""

    north_pan: float = 0.0
    move_speed: float = math.radians(30.0)
    info: str = "bridge pan-tilt gimbal"

    def rig(self, limits: Limits) -> RotatorRig:
        return RotatorRig(limits, self.north_pan, self.move_speed, self.info)


class RotctldServer:
    """Serves rotctld on ``(host, port)`` (TCP) in background threads until :meth:`close`."""

    def __init__(
        self,
        service: CommandService,
        host: str,
        port: int,
        *,
        allow: AllowList,
        settings: RotatorSettings,
        max_connections: int = MAX_CONNECTIONS,
    ) -> None:
        self.service = service
        self.host = host
        self.port = port
        self.allow = allow
        self.settings = settings
        self.max_connections = max_connections
        self.keeper = RateKeeper(service, "rotctld")
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()
        self._lock = threading.Lock()
        self._conns: set[socket.socket] = set()
        self._reported_at = -math.inf
        self.refused = 0
        self.commands = 0

    @property
    def address(self) -> tuple[str, int]:
        """Where it listens (the port picked when 0 was asked for)."""
        if self._sock is None:
            return self.host, self.port
        name = self._sock.getsockname()
        return str(name[0]), int(name[1])

    # -- lifecycle --------------------------------------------------------------------------------------
    def start(self) -> None:
        where = f"{self.host}:{self.port}" if ":" not in self.host else f"[{self.host}]:{self.port}"
        try:
            infos = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_STREAM)
            family, _, _, _, addr = infos[0]
            sock = socket.socket(family, socket.SOCK_STREAM)
            try:
                # TCP: SO_REUSEADDR only lets a restart bind past connections in TIME_WAIT; a port a
                # listening socket holds stays an error
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                sock.bind(addr)
                sock.listen(16)
            except OSError:
                sock.close()
                raise
        except OSError as exc:
            raise RotctldServerError(
                f"rotctld: cannot listen on tcp {where}: {exc.strerror or exc}"
            ) from None
        self._sock = sock
        self._thread = threading.Thread(target=self._accept, name="rotctld", daemon=True)
        self._thread.start()
        log.info("rotctld on tcp %s:%d", *self.address)

    def close(self) -> None:
        self._closing.set()
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            sock.close()
        with self._lock:
            conns = list(self._conns)
        for c in conns:
            with contextlib.suppress(OSError):
                c.shutdown(socket.SHUT_RDWR)
        self.keeper.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    # -- serving ----------------------------------------------------------------------------------------
    def _accept(self) -> None:
        while not self._closing.is_set():
            sock = self._sock
            if sock is None:
                return
            try:
                conn, peer = sock.accept()
            except OSError:
                if self._closing.wait(0.05):  # out of file descriptors, say: not a busy loop
                    return
                continue
            host = str(peer[0])
            if not self.allow.permits(host):
                self.refused += 1
                self._report(f"{host} is not in rotator.allow: closed unread")
                conn.close()
                continue
            with self._lock:
                full = len(self._conns) >= self.max_connections
                if not full:
                    self._conns.add(conn)
            if full:
                self.refused += 1
                self._report(f"{self.max_connections} connections are open: {host} closed")
                conn.close()
                continue
            threading.Thread(
                target=self._serve, args=(conn, host), name="rotctld-client", daemon=True
            ).start()

    def _report(self, what: str) -> None:
        """Log a refused connection, at most every :data:`REPORT_EVERY_S` (a flood must not flood the log)."""
        now = self.service.clock.monotonic()
        if now - self._reported_at >= REPORT_EVERY_S:
            self._reported_at = now
            log.warning("rotctld: %s (%d refused so far)", what, self.refused)

    def _serve(self, conn: socket.socket, host: str) -> None:
        client = f"rotctld:{host}"
        clock = self.service.clock
        bucket = TokenBucket(COMMANDS_PER_S, BURST, clock.monotonic())
        reader = CommandReader()
        try:
            while not self._closing.is_set():
                data = conn.recv(4096)
                if not data:
                    return
                events = reader.feed(data)
                if not events:  # a read that finished no command is charged too (whitespace, a comment)
                    wait = bucket.take(clock.monotonic())
                    if wait > 0 and self._closing.wait(wait):
                        return
                for event in events:
                    if isinstance(event, (Quit, Overlong)):
                        return
                    # each command is charged; beyond the rate nothing more is read for a while (the
                    # kernel's buffers then push back on the sender)
                    wait = bucket.take(clock.monotonic())
                    if wait > 0 and self._closing.wait(wait):
                        return
                    self.commands += 1
                    if not self._answer(conn, event, client):
                        return
        except OSError:
            return
        except Exception:  # a bug must not go unseen: this connection ends, the server goes on
            log.exception("rotctld: the connection of %s failed", host)
        finally:
            with self._lock:
                self._conns.discard(conn)
            conn.close()

    def _answer(self, conn: socket.socket, request: Request, client: str) -> bool:
        """One command; ``False`` ends the connection."""
        view_pose = self.service.view.pose()
        rig = self.settings.rig(Limits.of(view_pose.limits))
        handling = handle(request, rig, Pose.of(view_pose))
        steer = handling.steer
        if steer is None:
            conn.sendall(handling.answer)
            return not handling.close
        # S, P, K and M replace this host's M: no refresh may follow them (resumed if refused)
        move = self.keeper.stop(client)
        msg = message(steer, self.service.view.params.max_speed)
        reply = self.service.ask(msg, client)
        accepted = reply.get("ok") is True
        if not accepted:
            self.keeper.resume(move)
            log.debug("rotctld %s: %s refused: %s", client, msg["cmd"], reply.get("error"))
        elif isinstance(steer, Rate) and not steer.deadman and (steer.pan or steer.tilt):
            self.keeper.start(client, msg, (steer.pan, steer.tilt))
        conn.sendall(handling.reply(accepted))
        return not handling.close
