"""The VISCA over IP server: UDP datagrams from PTZ controllers turned into the command layer's messages.

An adapter on the :class:`~bridge.daemon.commands.service.CommandService`; the protocol itself is the
pure :mod:`bridge.frontends.visca.camera` (``receive``, ``decide``). For each datagram, in order:

1. the source address is checked against the allow-list (``visca.allow``) before anything is read of
   it: any other is dropped unread and counted (``refused``);
2. it is charged to its host's token bucket (:data:`PACKETS_PER_S`, :data:`BURST`): UDP cannot push back,
   so a datagram beyond the rate is dropped and counted (``dropped``);
3. it is read with its peer's retransmission state (a :class:`~.camera.PeerSequence` per source address
   and port) and decided on at the rig's pose (``service.view.pose()``);
4. a request for the rig is submitted under the lease client ``visca:HOST`` (one host, one client) and
   answered when the command layer has: ACK (with the completion for a drive or a memory set/reset), or
   not executable ``90 61 41 FF`` when it refused (lease held elsewhere, fault hold, a preset never set);
   every reply goes to the request's source address and port with its sequence number.

A move (AbsolutePosition, RelativePosition, Home, Reset, Memory recall) gets its completion ``90 51 FF``
on arrival: when the command has settled on the target and the servos report being within a tick of
it (or ``motion.arrival_timeout_s`` after the command settled, if they never do); a later command that
moves the rig, IF_Clear or a cancel clears a pending completion, and so does a target that someone else
changed meanwhile. Pan-tiltDrive is a ``rate`` kept alive by a :class:`~bridge.frontends.rate_keeper.
RateKeeper` until the next command of that host or a limit.

Work is bounded: one datagram is handled at a time (the kernel's receive buffer holds the rest, and
drops beyond it), the retransmission state and the buckets are kept for at most :data:`MAX_PEERS` /
:data:`MAX_HOSTS` (the least recently heard are forgotten), and one completion waits at a time.
"""

from __future__ import annotations

import contextlib
import logging
import math
import socket
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from bridge.config import AllowList
from bridge.control.kinematics import Joints
from bridge.daemon.commands.limits import TokenBucket
from bridge.daemon.commands.service import CommandService
from bridge.errors import DeviceError
from bridge.frontends.rate_keeper import RateKeeper
from bridge.frontends.steering import ClearPreset, Limits, Pose, Rate, StorePreset, message
from bridge.frontends.visca import messages as m
from bridge.frontends.visca.camera import Answer, PeerSequence, decide, receive
from bridge.frontends.visca.framing import reply_packet
from bridge.frontends.visca.units import ViscaUnits

log = logging.getLogger(__name__)

__all__ = ["BURST", "MAX_HOSTS", "MAX_PEERS", "PACKETS_PER_S", "ViscaServer", "ViscaServerError", "arrived"]

#: Datagrams a second each host may send (a controller's joystick sends tens; a client resends an
#: error answer's command five times at once), and the burst it may save up.
PACKETS_PER_S = 100.0
BURST = 50.0
#: Peers (address, port) whose retransmission state is kept; hosts whose token bucket is kept.
MAX_PEERS = 256
MAX_HOSTS = 64
#: How often the dropped datagrams are reported in the log at most (s).
REPORT_EVERY_S = 10.0
#: How often a pending completion looks at the pose (s).
ARRIVAL_POLL_S = 0.01


class ViscaServerError(DeviceError):
    """The VISCA port cannot be served (in use, not an address of this machine): one line, exit 1."""


def arrived(
    target: Joints, goal: Joints, velocity: Joints, present: Joints | None, tolerance: Joints
) -> bool:
    """The rig is at ``target``: the command has settled on it and the servos are within ``tolerance``
    (rad, per joint) of it."""
    if any(abs(g - t) > 1e-9 for g, t in zip(goal, target, strict=True)) or any(velocity):
        return False
    return present is not None and all(
        abs(p - t) <= tol for p, t, tol in zip(present, target, tolerance, strict=True)
    )


@dataclass
class _Pending:
    host: str
    address: Any  # as recvfrom gave it (an IPv6 address has four fields)
    sequence: int
    target: Joints
    settled_at: float | None = None


class ViscaServer:
    """Serves VISCA over IP on ``(host, port)`` (UDP) in background threads until :meth:`close`."""

    def __init__(
        self,
        service: CommandService,
        host: str,
        port: int,
        *,
        allow: AllowList,
        units: ViscaUnits,
        tolerance: Joints,
        arrival_timeout: float,
    ) -> None:
        self.service = service
        self.host = host
        self.port = port
        self.allow = allow
        self.units = units
        self.tolerance = tolerance
        self.arrival_timeout = arrival_timeout
        self.keeper = RateKeeper(service, "visca")
        self._sock: socket.socket | None = None
        self._threads: list[threading.Thread] = []
        self._closing = threading.Event()
        self._peers: OrderedDict[tuple[str, int], PeerSequence] = OrderedDict()
        self._buckets: OrderedDict[str, TokenBucket] = OrderedDict()
        self._cond = threading.Condition()
        self._pending: _Pending | None = None
        self._reported_at = -math.inf
        self.received = 0
        self.refused = 0
        self.dropped = 0
        self.completions = 0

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
            infos = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_DGRAM)
            family, _, _, _, addr = infos[0]
            # a bind without SO_REUSEADDR first: a port another socket holds is an error here, even one
            # bound with SO_REUSEADDR (which the real bind below would share)
            with socket.socket(family, socket.SOCK_DGRAM) as probe:
                probe.bind(addr)
            sock = socket.socket(family, socket.SOCK_DGRAM)
            # a controller on this machine binds the camera's port number on every address for its
            # inquiries (visca-over-ip does): it may, beside this socket
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(addr)
        except OSError as exc:
            raise ViscaServerError(
                f"VISCA over IP: cannot listen on udp {where}: {exc.strerror or exc}"
            ) from None
        self._sock = sock
        for target, name in ((self._receive, "visca"), (self._complete, "visca-completion")):
            th = threading.Thread(target=target, name=name, daemon=True)
            th.start()
            self._threads.append(th)
        log.info("VISCA over IP on udp %s:%d", *self.address[:2])

    def close(self) -> None:
        self._closing.set()
        with self._cond:
            self._cond.notify_all()
        if self._sock is not None:
            # wakes the blocked recvfrom (Linux does so for a UDP socket, answering ENOTCONN here)
            with contextlib.suppress(OSError):
                self._sock.shutdown(socket.SHUT_RDWR)
        self.keeper.close()
        for th in self._threads:
            th.join(timeout=2.0)
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    # -- receiving ----------------------------------------------------------------------------------------
    def _receive(self) -> None:
        sock = self._sock
        assert sock is not None
        while not self._closing.is_set():
            try:
                data, source = sock.recvfrom(2048)
            except OSError:
                if self._closing.wait(0.01):
                    return
                continue  # an ICMP error of an earlier reply (the peer went away), on some systems
            if source is None or self._closing.is_set():  # woken by close()
                return
            host = str(source[0])
            now = self.service.clock.monotonic()
            if not self.allow.permits(host):
                self.refused += 1
                self._report(now, host)
                continue
            if not self._bucket(host).allow(now):
                self.dropped += 1
                self._report(now, host)
                continue
            self.received += 1
            address = (host, int(source[1]))
            try:
                self._handle(sock, data, source, address)
            except OSError as exc:  # a reply that could not be sent
                log.debug("VISCA: reply to %s:%d not sent: %s", *address, exc)
            except Exception:  # a bug must not end the server: the datagram is lost, the next one read
                log.exception("VISCA: a datagram from %s:%d could not be handled", *address)

    def _report(self, now: float, host: str) -> None:
        """Say what was dropped, at most every :data:`REPORT_EVERY_S` (a flood must not flood the log)."""
        if now - self._reported_at < REPORT_EVERY_S:
            return
        self._reported_at = now
        log.warning(
            "VISCA: %d datagrams from outside visca.allow and %d beyond %g a second dropped so far "
            "(the last from %s)",
            self.refused,
            self.dropped,
            PACKETS_PER_S,
            host,
        )

    def _bucket(self, host: str) -> TokenBucket:
        bucket = self._buckets.get(host)
        if bucket is None:
            bucket = TokenBucket(PACKETS_PER_S, BURST, self.service.clock.monotonic())
            self._buckets[host] = bucket
            if len(self._buckets) > MAX_HOSTS:
                self._buckets.popitem(last=False)
        else:
            self._buckets.move_to_end(host)
        return bucket

    def _peer(self, address: tuple[str, int]) -> PeerSequence:
        peer = self._peers.get(address)
        if peer is None:
            peer = PeerSequence()
            self._peers[address] = peer
            if len(self._peers) > MAX_PEERS:
                self._peers.popitem(last=False)
        else:
            self._peers.move_to_end(address)
        return peer

    def _handle(self, sock: socket.socket, data: bytes, source: Any, address: tuple[str, int]) -> None:
        host = address[0]
        peer = self._peer(address)
        got = receive(data, peer)
        if isinstance(got, Answer):
            for datagram in got.datagrams:
                sock.sendto(datagram, source)
            return
        seq = got.packet.sequence
        view_pose = self.service.view.pose()
        with self._cond:
            pending = self._pending is not None and self._pending.host == host
        decision = decide(
            got.request, self.units, Limits.of(view_pose.limits), Pose.of(view_pose), pending=pending
        )
        steer = decision.steer
        if steer is None:
            for datagram in decision.datagrams(seq):
                sock.sendto(datagram, source)
            if decision.clear:
                self._clear(host)
            return
        client = f"visca:{host}"
        moves = not isinstance(steer, (StorePreset, ClearPreset))
        # the next command replaces a drive: no refresh may follow it (resumed if it is refused)
        drive = self.keeper.stop(client) if moves else None
        msg = message(steer, self.service.view.params.max_speed)
        reply = self.service.ask(msg, client)
        taken = reply.get("ok") is True
        if not taken:
            self.keeper.resume(drive)
            log.debug("VISCA %s: %s refused: %s", client, msg["cmd"], reply.get("error"))
        elif moves:
            peer.performed(got.packet)
            self._clear(None)  # the rig moves elsewhere now: no earlier completion will come
            if isinstance(steer, Rate) and not steer.deadman and (steer.pan or steer.tilt):
                self.keeper.start(client, msg, (steer.pan, steer.tilt))
        else:
            peer.performed(got.packet)
        for datagram in decision.datagrams(seq, taken=taken):
            sock.sendto(datagram, source)
        if taken and decision.complete_on_arrival:
            target = self.service.view.pose().target  # the loop answered after publishing the new target
            with self._cond:
                self._pending = _Pending(host, source, seq, target)
                self._cond.notify_all()

    def _clear(self, host: str | None) -> None:
        with self._cond:
            if self._pending is not None and (host is None or self._pending.host == host):
                self._pending = None

    # -- completions on arrival -----------------------------------------------------------------------------
    def _complete(self) -> None:
        while not self._closing.is_set():
            try:
                self._complete_one()
            except Exception:  # a bug must not end the completions for the rest of the run
                log.exception("VISCA: a completion could not be sent")
                self._clear(None)
                self._closing.wait(0.1)

    def _complete_one(self) -> None:
        """Wait a little for a pending completion's arrival; send it once the rig is there."""
        with self._cond:
            if self._pending is None:
                self._cond.wait(0.5)
                return
            self._cond.wait(ARRIVAL_POLL_S)
            pending = self._pending
            if pending is None:
                return
            pose = self.service.view.pose()
            now = self.service.clock.monotonic()
            if any(abs(a - b) > 1e-9 for a, b in zip(pose.target, pending.target, strict=True)):
                self._pending = None  # someone else moved the target: this move will not arrive
                return
            done = arrived(pose.target, pose.goal, pose.velocity, pose.present, self.tolerance)
            settled = all(abs(g - t) <= 1e-9 for g, t in zip(pose.goal, pose.target, strict=True))
            if not done and settled:
                if pending.settled_at is None:
                    pending.settled_at = now
                elif now - pending.settled_at > self.arrival_timeout:
                    log.warning(
                        "VISCA: the servos did not report arrival within %g s; completion sent",
                        self.arrival_timeout,
                    )
                    done = True
            if not done:
                return
            self._pending = None
        self._send_completion(pending)

    def _send_completion(self, pending: _Pending) -> None:
        sock = self._sock
        if sock is None:
            return
        with contextlib.suppress(OSError):
            sock.sendto(reply_packet(pending.sequence, m.COMPLETION), pending.address)
            self.completions += 1
