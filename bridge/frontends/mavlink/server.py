"""The rig as a MAVLink Gimbal Protocol v2 gimbal: an adapter on the daemon's command layer.

One thread does the link's work (:class:`~bridge.frontends.mavlink.link.Link`: it waits in one
``select`` on the sockets and a wake-up pipe, so it never busy-waits and a close takes effect at
once). It decodes what each peer sends with pymavlink's generated dialect (robust parsing: a
malformed or wrong-checksum frame is dropped and counted, the link goes on), hands each message to the
pure gimbal manager (:class:`~bridge.frontends.mavlink.manager.GimbalManager`), turns the steering it
asks for into the command layer's messages (:mod:`~bridge.frontends.mavlink.commands`) and answers
once the command layer has: COMMAND_ACK ACCEPTED when the loop took the setpoint, DENIED when the
command layer refused it (the lease is held elsewhere, a fault hold, a limit), TEMPORARILY_REJECTED
when the loop did not answer in time (the request is then cancelled, never applied later). It
broadcasts HEARTBEAT, GIMBAL_MANAGER_STATUS and GIMBAL_DEVICE_ATTITUDE_STATUS at their rates, once the
servos were read (the attitude is their present position, never the target).

**The lease.** The whole link is ONE lease client, :attr:`MavlinkServer.client`
(``mavlink:URL``, e.g. ``mavlink:udpin:0.0.0.0:14550``): the gimbal manager arbitrates between the
MAVLink controllers on it (primary and secondary control both steer, which two lease clients could not
express), the lease between the link and the other front ends (socket, web, Zenoh, VISCA, rotctld).

- Steering while nobody holds gimbal control takes the lease like any client's (it expires
  ``policy.lease_ttl_s`` after the last command).
- MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE taking primary or secondary control requests the lease (not by
  force): refused while another front end holds it (DENIED, nothing changes). While someone holds
  control the server renews the lease every third of its TTL, so the protocol's "control until
  released" holds against the other front ends; releasing the last role releases the lease.
- **Ownership expires with the controller's heartbeats**: a role whose holder (its component, or any
  component of its system for compid 0) has not been heard from -- any message, its 1 Hz HEARTBEAT
  included -- for ``mavlink.controller_timeout_s`` (3 s) is released (GIMBAL_MANAGER_STATUS shows it at
  once), and with the last role the lease. A ground station that configured itself and then only
  watches keeps control; one that crashed or lost the link loses it.
- Another front end taking the lease over by force (``lease request force``) ends the MAVLink roles
  too: GIMBAL_MANAGER_STATUS shows 0/0 and MAVLink commands are DENIED until the lease is free.

**Rates.** The protocol's rate means "turn until told otherwise"; the command layer's ``rate`` has a
deadman (``policy.rate_timeout_s``). The server holds a rate that was taken and re-sends it every
third of the deadman until a rate of 0 (stop), an angle, home, stop or any other steering arrives, or
its sender falls silent for ``mavlink.controller_timeout_s`` (then the deadman stops the rig within
``policy.rate_timeout_s``), or the command layer refuses the refresh (the lease went elsewhere).

**Bounds.** Each peer's messages are charged to a token bucket (:data:`MESSAGES_PER_S`, burst
:data:`BURST`): a UDP peer's datagrams beyond it are dropped and counted, a stream peer is not read
for a while (the kernel's buffers push back). Replies and broadcasts to a stream peer that stalls are
dropped beyond 64 KiB. The counts are in SYS_STATUS (on MAV_CMD_REQUEST_MESSAGE 1) and in the log
when the server stops.

**Signing.** With a key, outgoing frames are signed (link id 0, timestamps from the Unix time), and
incoming ones must carry a valid signature with a fresh timestamp (checked signature first:
:func:`~bridge.frontends.mavlink.signing.check_signature`); unsigned ones are refused unless
``accept_unsigned`` (a signed one with a bad signature always is).
"""

from __future__ import annotations

import collections
import itertools
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from bridge.config import MavlinkConfig
from bridge.daemon.commands.limits import TokenBucket
from bridge.daemon.commands.service import REPLY_TIMEOUT_S, CommandService
from bridge.frontends.mavlink import messages as out
from bridge.frontends.mavlink.commands import command_message
from bridge.frontends.mavlink.link import Link, Peer
from bridge.frontends.mavlink.manager import (
    MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    GimbalManager,
    Reaction,
)
from bridge.frontends.mavlink.signing import check_signature, signing_timestamp
from bridge.frontends.mavlink.url import MavlinkUrl
from bridge.frontends.steering import Limits, Pose, Rate

if TYPE_CHECKING:
    from bridge.daemon.view import Pose as LoopPose

log = logging.getLogger(__name__)

__all__ = ["BURST", "MESSAGES_PER_S", "MavlinkServer", "client_name"]

MESSAGES_PER_S = 1000.0
BURST = 2000.0
#: How close (rad) to a joint limit the present position counts as "at the limit" (0.1 degree).
AT_LIMIT = math.radians(0.1)
#: How long the server waits before it looks again whether the rig can answer (its first reading).
_NOT_READY_POLL_S = 0.05
_MAX_WAIT_S = 0.5
_MAX_HEARD = 256
_IFLAG_SIGNED = 0x01
_LOGGED_BAD_FRAMES = 3  # per peer, at warning; then at debug
_LOGGED_ERRORS = 3  # unexpected errors with their traceback; then at debug


def client_name(url: MavlinkUrl) -> str:
    """The link's one lease client: ``mavlink:`` and the URL."""
    return f"mavlink:{url}"


@dataclass
class _Held:
    """A rate the server keeps refreshing: its message, who sent it, when to send it next."""

    seq: int
    message: dict[str, Any]
    sender: tuple[int, int]
    next_at: float


@dataclass
class _PeerState:
    bucket: TokenBucket
    bad_logged: int = 0


class MavlinkServer:
    """Serves ``url`` for ``service`` (``config`` is ``[mavlink]``; ``lease_ttl`` s the lease's TTL) in
    a thread of its own, from :meth:`start` to :meth:`close`."""

    def __init__(
        self,
        service: CommandService,
        config: MavlinkConfig,
        url: MavlinkUrl,
        *,
        lease_ttl: float,
        signing_key: bytes | None = None,
        accept_unsigned: bool = False,
        client: str | None = None,
    ) -> None:
        self.service = service
        self.config = config
        self.url = url
        self.client = client or client_name(url)
        self.lease_ttl = lease_ttl
        self.signing_key = signing_key
        self.accept_unsigned = accept_unsigned
        self._clock = service.clock.monotonic
        self._dialect = out.dialect()
        self._view = service.view
        self.manager = GimbalManager(
            config.system_id,
            config.component_id,
            self._limits(self._view.pose()),
            heartbeat_hz=config.heartbeat_hz,
            attitude_status_hz=config.attitude_status_hz,
            manager_status_hz=config.manager_status_hz,
        )
        self._mav = self._dialect.MAVLink(None, config.system_id, config.component_id)
        self._recv_signing: Any = None
        if signing_key is not None:
            self._mav.signing.secret_key = signing_key
            self._mav.signing.sign_outgoing = True
            self._mav.signing.link_id = 0
            self._mav.signing.timestamp = signing_timestamp(time.time())
            self._recv_signing = self._dialect.MAVLinkSigning()
            self._recv_signing.secret_key = signing_key
            self._recv_signing.timestamp = signing_timestamp(time.time())
            self._recv_signing.allow_unsigned_callback = lambda mav, msg_id: accept_unsigned
        self.link = Link(url, self._received, self._parser, self._clock)
        self._posted: collections.deque[Callable[[], None]] = collections.deque()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = self._clock()
        self._ready = False
        self._last_present: tuple[float, float, float] | None = None
        self._rate_sample: tuple[float, tuple[float, float, float]] | None = None
        self._present_rates: tuple[float, float, float] | None = None
        self._heard: dict[tuple[int, int], float] = {}
        self._role_since = [0.0, 0.0]
        self._lease_renew_at = math.inf
        self._seq = itertools.count(1)
        self._latest = 0
        self._held: _Held | None = None
        self._pending: dict[int, tuple[Any, float]] = {}
        self._timed_out: set[int] = set()
        # counters (read from any thread: plain ints)
        self.received = 0
        self.malformed = 0
        self.refused_signature = 0
        self.over_rate = 0
        self.refused_commands = 0
        self.sent = 0
        self.errors = 0

    # -- lifecycle --------------------------------------------------------------------------------
    @property
    def where(self) -> str:
        """The link as opened (a listening port 0 replaced by the one the system chose)."""
        return self.link.where

    def start(self) -> None:
        """Open the link (:class:`~bridge.frontends.mavlink.link.LinkError`, exit 1, when it cannot
        be) and start serving."""
        self.link.open()
        self.service.report("mavlink", self.counters)
        self._thread = threading.Thread(target=self._run, name="mavlink", daemon=True)
        self._thread.start()
        log.info(
            "MAVLink: gimbal (system %d, component %d) on %s, lease client %s%s",
            self.config.system_id,
            self.config.component_id,
            self.where,
            self.client,
            ", signed" if self.signing_key is not None else "",
        )

    def counters(self) -> dict[str, int]:
        """The link's counters, as the ``stats`` reply shows them under ``frontends.mavlink``."""
        return {
            "received": self.received,
            "sent": self.sent,
            "malformed": self.malformed,
            "refused_signature": self.refused_signature,
            "over_rate": self.over_rate,
            "refused_commands": self.refused_commands,
        }

    def close(self) -> None:
        """Stop serving (within milliseconds) and close the link; the lease is given back."""
        self._stop.set()
        self.link.wake()
        if self._thread is not None:
            self._thread.join(5.0)
        for ticket, _ in list(self._pending.values()):
            ticket.cancel("the MAVLink server is stopping; nothing was done")
        self.link.close()
        if self.manager.in_control() or self.service.holder() == self.client:
            self.service.release(self.client)
        log.info(
            "MAVLink: %d messages in, %d out; dropped: %d malformed, %d for their signature, %d over "
            "the rate; %d commands refused",
            self.received,
            self.sent,
            self.malformed,
            self.refused_signature,
            self.over_rate,
            self.refused_commands,
        )

    def counts(self) -> out.LinkCounts:
        return out.LinkCounts(self.received, self.malformed, self.refused_signature, self.over_rate)

    # -- the thread -------------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                now = self._clock()
                self.link.poll(max(0.0, self._next_due(now) - now))
                self._drain()
                self._timers(self._clock())
            except Exception:  # never let one bad message or peer end the server
                self.errors += 1
                if self.errors <= _LOGGED_ERRORS:
                    log.exception("MAVLink: unexpected error (the server goes on)")
                else:
                    log.debug("MAVLink: unexpected error", exc_info=True)
                self._stop.wait(0.05)

    def _post(self, job: Callable[[], None]) -> None:
        """Run ``job`` on the server's thread (from any thread: the loop's replies)."""
        self._posted.append(job)
        self.link.wake()

    def _drain(self) -> None:
        while self._posted:
            self._posted.popleft()()

    def _next_due(self, now: float) -> float:
        due = now + _MAX_WAIT_S
        if not self._ready:
            return min(due, now + _NOT_READY_POLL_S)
        due = min(due, self.manager.next_due(), self._lease_renew_at)
        if self._held is not None:
            due = min(due, self._held.next_at)
        for _, deadline in self._pending.values():
            due = min(due, deadline)
        if self.manager.in_control():
            due = min(due, now + 0.25)  # the controllers' liveness
        return due

    # -- receiving --------------------------------------------------------------------------------
    def _parser(self) -> Any:
        mav = self._dialect.MAVLink(None, self.config.system_id, self.config.component_id)
        mav.robust_parsing = True
        if self._recv_signing is not None:
            mav.signing = self._recv_signing  # one replay state for the whole link
            signing = self._recv_signing
            mav.check_signature = lambda buf, s, c: check_signature(signing, buf, s, c)
        return mav

    def _received(self, peer: Peer, data: bytes, now: float) -> None:
        state = peer.state
        if state is None:
            state = peer.state = _PeerState(TokenBucket(MESSAGES_PER_S, BURST, now))
        stream = self.url.kind in ("tcp", "tcpin", "serial")
        if not stream and not state.bucket.allow(now):
            self.over_rate += 1
            return
        parser = peer.parser
        msgs = parser.parse_buffer(data) or []
        if not stream and parser.buf_len() > 0:
            # a datagram holds whole frames: what is left of one is a frame cut short (counted), and
            # must not swallow the start of the next datagram
            self.malformed += 1
            _reset(parser)
        if stream and msgs:
            wait = state.bucket.take(now, len(msgs))
            if wait > 0:
                self.link.pause(peer, wait)
        for msg in msgs:
            self._message(peer, state, msg, now)

    def _message(self, peer: Peer, state: _PeerState, msg: Any, now: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            signature = "signature" in str(getattr(msg, "reason", ""))
            if signature:
                self.refused_signature += 1
            else:
                self.malformed += 1
            level = logging.WARNING if state.bad_logged < _LOGGED_BAD_FRAMES else logging.DEBUG
            state.bad_logged += 1
            log.log(
                level,
                "MAVLink: dropped a frame from %s: %s (%d malformed, %d refused for the signature so far)",
                peer.name,
                getattr(msg, "reason", "?"),
                self.malformed,
                self.refused_signature,
            )
            return
        if self._recv_signing is not None and msg._header.incompat_flags & _IFLAG_SIGNED and not msg._signed:
            self.refused_signature += 1  # signed with another key, accepted by accept_unsigned: no
            return
        self.received += 1
        src = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
        if src == (self.config.system_id, self.config.component_id):
            return  # our own frames, looped back by a router
        self._hear(src, now)
        if kind == "HEARTBEAT" or kind.startswith("UNKNOWN_"):
            return
        pose_now = self._view.pose()
        self._update_limits(pose_now)
        pose = self._pose(pose_now)
        self.manager.link_counts = self.counts()
        before = (self.manager.primary, self.manager.secondary)
        reaction = self.manager.handle(msg, pose, self._boot_ms(now))
        if reaction.ignored:
            return
        if reaction.ack is not None and reaction.ack[0] == MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
            self._configured(reaction, before, peer, now)
            return
        if reaction.steer is None:
            self._send(reaction.messages(taken=True), [peer])
            return
        self._steer(reaction, peer, src, now)

    def _hear(self, src: tuple[int, int], now: float) -> None:
        heard = self._heard
        heard.pop(src, None)
        heard[src] = now
        while len(heard) > _MAX_HEARD:
            del heard[next(iter(heard))]

    # -- control ----------------------------------------------------------------------------------
    def _configured(
        self, reaction: Reaction, before: tuple[tuple[int, int], tuple[int, int]], peer: Peer, now: float
    ) -> None:
        g = self.manager
        after = (g.primary, g.secondary)
        if reaction.result == MAV_RESULT_ACCEPTED and after != before:
            if g.in_control():
                reply = self.service.ask({"cmd": "lease", "action": "request"}, self.client)
                if not reply.get("ok"):
                    g.primary, g.secondary = before
                    self.refused_commands += 1
                    log.info("MAVLink: gimbal control refused: %s", reply.get("error", reply))
                    assert reaction.ack is not None
                    _, target_system, target_component = reaction.ack
                    ack = out.command_ack(
                        MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
                        MAV_RESULT_DENIED,
                        target_system,
                        target_component,
                    )
                    self._send([ack], [peer])
                    return
                self._lease_renew_at = now + self.lease_ttl / 3.0
            else:
                self.service.release(self.client)
                self._lease_renew_at = math.inf
            for i in (0, 1):
                if after[i] != before[i]:
                    self._role_since[i] = now
            log.info("MAVLink: gimbal control: primary %s, secondary %s", _who(g.primary), _who(g.secondary))
            self._send(reaction.messages(taken=True), [peer])
            # everyone else learns it from the next status broadcast; the sender got it already
            return
        self._send(reaction.messages(taken=True), [peer])

    def _alive(self, role: tuple[int, int], since: float, now: float) -> bool:
        timeout = self.config.controller_timeout_s
        if now - since <= timeout:
            return True
        sysid, compid = role
        return any(
            s == sysid and (compid == 0 or c == compid) and now - t <= timeout
            for (s, c), t in self._heard.items()
        )

    def _check_controllers(self, now: float) -> None:
        g = self.manager
        if not g.in_control():
            return
        dropped = []
        if g.primary[0] and not self._alive(g.primary, self._role_since[0], now):
            dropped.append(("primary", g.primary))
            g.primary = (0, 0)
        if g.secondary[0] and not self._alive(g.secondary, self._role_since[1], now):
            dropped.append(("secondary", g.secondary))
            g.secondary = (0, 0)
        if not dropped:
            return
        for role, who in dropped:
            log.info(
                "MAVLink: %s control released: %s not heard for %g s",
                role,
                _who(who),
                self.config.controller_timeout_s,
            )
        if not g.in_control():
            self.service.release(self.client)
            self._lease_renew_at = math.inf
        self._broadcast([g.status_message(self._boot_ms(now))])

    def _renew_lease(self, now: float) -> None:
        g = self.manager
        if not g.in_control():
            self._lease_renew_at = math.inf
            return
        reply = self.service.ask({"cmd": "lease", "action": "request"}, self.client)
        if reply.get("ok"):
            self._lease_renew_at = now + self.lease_ttl / 3.0
            return
        log.warning(
            "MAVLink: the lease went elsewhere (%s): gimbal control of %s / %s released",
            reply.get("error", "?"),
            _who(g.primary),
            _who(g.secondary),
        )
        g.primary = g.secondary = (0, 0)
        self._lease_renew_at = math.inf
        self._held = None
        self._broadcast([g.status_message(self._boot_ms(now))])

    # -- steering ---------------------------------------------------------------------------------
    def _steer(self, reaction: Reaction, peer: Peer, src: tuple[int, int], now: float) -> None:
        message = command_message(reaction.steer, self._view.params.max_speed)
        if message is None:
            self._send(reaction.messages(taken=True), [peer])
            return
        seq = next(self._seq)
        self._latest = seq
        self._held = None  # any steering ends a held rate at once (a refresh must not undo a stop)

        def replied(reply: dict[str, Any]) -> None:  # any thread: the loop's, or this one at once
            self._post(lambda: self._steered(seq, reaction, message, peer, src, reply))

        ticket = self.service.submit(message, self.client, on_reply=replied)
        if not ticket.answered:
            self._pending[seq] = (ticket, now + REPLY_TIMEOUT_S)

    def _steered(
        self,
        seq: int,
        reaction: Reaction,
        message: dict[str, Any],
        peer: Peer,
        src: tuple[int, int],
        reply: dict[str, Any],
    ) -> None:
        self._pending.pop(seq, None)
        timed_out = seq in self._timed_out
        self._timed_out.discard(seq)
        ok = reply.get("ok") is True
        if not ok:
            self.refused_commands += 1
            log.info("MAVLink: %s from %s refused: %s", message["cmd"], _who(src), reply.get("error", reply))
        elif isinstance(reaction.steer, Rate) and seq == self._latest:
            timeout = self._view.params.rate_timeout_s
            self._held = _Held(seq, message, src, self._clock() + timeout / 3.0)
        if reaction.ack is None:
            return
        if timed_out:
            _, ts, tc = reaction.ack
            self._send([out.command_ack(reaction.ack[0], MAV_RESULT_TEMPORARILY_REJECTED, ts, tc)], [peer])
            return
        self._send(reaction.messages(taken=ok), [peer])

    def _refresh(self, now: float) -> None:
        held = self._held
        if held is None or now < held.next_at:
            return
        last = self._heard.get(held.sender)
        if last is None or now - last > self.config.controller_timeout_s:
            log.info("MAVLink: %s fell silent: its rate is no longer held", _who(held.sender))
            self._held = None
            return
        held.next_at = now + self._view.params.rate_timeout_s / 3.0

        def replied(reply: dict[str, Any]) -> None:
            if not reply.get("ok"):
                self._post(lambda: self._refresh_refused(held, reply))

        self.service.submit(held.message, self.client, on_reply=replied)

    def _refresh_refused(self, held: _Held, reply: dict[str, Any]) -> None:
        if self._held is held:
            log.info("MAVLink: the held rate ends: %s", reply.get("error", reply))
            self._held = None

    # -- timers and broadcasts --------------------------------------------------------------------
    def _timers(self, now: float) -> None:
        for seq, (ticket, deadline) in list(self._pending.items()):
            if now >= deadline:
                del self._pending[seq]
                self._timed_out.add(seq)  # before the cancel: it posts the reply
                if not ticket.cancel("the daemon did not answer in time; nothing was done"):
                    self._timed_out.discard(seq)  # claimed just now: its answer follows
        self._refresh(now)
        self._check_controllers(now)
        if now >= self._lease_renew_at:
            self._renew_lease(now)
        self._periodic(now)

    def _periodic(self, now: float) -> None:
        lp = self._view.pose()
        if lp.present is None and not self._ready:
            return
        if not self._ready:
            self._ready = True
            log.info("MAVLink: the rig answers: heartbeats on %s", self.where)
        self._update_limits(lp)
        pose = self._pose(lp)
        if pose is None:
            return
        flags, status = self._health(lp, pose)
        msgs = self.manager.periodic(now, pose, self._boot_ms(now), flags, status)
        if msgs:
            self._broadcast(msgs)

    def _health(self, lp: LoopPose, pose: Pose) -> tuple[int, int]:
        flags = 0
        if lp.present is None or not lp.bus_ok:
            flags |= out.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR
        if lp.fault_hold:
            flags |= out.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR
        lim = self.manager.limits
        if min(abs(pose.present_pan - lim.pan_min), abs(pose.present_pan - lim.pan_max)) <= AT_LIMIT:
            flags |= out.GIMBAL_DEVICE_ERROR_FLAGS_AT_YAW_LIMIT
        if min(abs(pose.present_tilt - lim.tilt_min), abs(pose.present_tilt - lim.tilt_max)) <= AT_LIMIT:
            flags |= out.GIMBAL_DEVICE_ERROR_FLAGS_AT_PITCH_LIMIT
        bad = out.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR | out.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR
        return flags, out.MAV_STATE_CRITICAL if flags & bad else out.MAV_STATE_ACTIVE

    def _pose(self, lp: LoopPose) -> Pose | None:
        """The manager's view of the rig: the target, and the present position (the last one read
        while a read fails; ``None`` before the first), with the present rates where known (the change
        of the present position over the last 50 ms or more)."""
        if lp.present is not None:
            self._last_present = lp.present
            sample = self._rate_sample
            if sample is None or not 0.0 <= lp.t - sample[0] <= 1.0:
                self._rate_sample, self._present_rates = (lp.t, lp.present), None
            elif lp.t - sample[0] >= 0.05:
                dt = lp.t - sample[0]
                self._present_rates = (
                    (lp.present[0] - sample[1][0]) / dt,
                    (lp.present[1] - sample[1][1]) / dt,
                    (lp.present[2] - sample[1][2]) / dt,
                )
                self._rate_sample = (lp.t, lp.present)
        else:
            self._present_rates = None
        present = self._last_present
        if present is None:
            return None
        rates = self._present_rates
        return Pose(
            target_pan=lp.target[0],
            target_tilt=lp.target[1],
            present_pan=present[0],
            present_tilt=present[1],
            present_pan_rate=None if rates is None else rates[0],
            present_tilt_rate=None if rates is None else rates[1],
            present_roll=present[2] if lp.has_roll else 0.0,
            present_roll_rate=None if rates is None or not lp.has_roll else rates[2],
        )

    @staticmethod
    def _limits(lp: LoopPose) -> Limits:
        pt = lp.limits.pan_tilt
        roll = (lp.limits.roll_min, lp.limits.roll_max) if lp.has_roll else (None, None)
        return Limits(pt.pan_min, pt.pan_max, pt.tilt_min, pt.tilt_max, *roll)

    def _update_limits(self, lp: LoopPose) -> None:
        limits = self._limits(lp)
        if limits != self.manager.limits:
            self.manager.limits = limits

    def _boot_ms(self, now: float) -> int:
        return int((now - self._t0) * 1000.0)

    # -- sending ----------------------------------------------------------------------------------
    def _pack(self, msg: Any) -> bytes:
        mav = self._mav
        data: bytes = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        return data

    def _send(self, msgs: list[Any], peers: list[Peer]) -> None:
        for msg in msgs:
            data = self._pack(msg)
            for peer in peers:
                if peer.send(data):
                    self.sent += 1

    def _broadcast(self, msgs: list[Any]) -> None:
        peers = self.link.peers()
        if peers:
            self._send(msgs, peers)


def _reset(parser: Any) -> None:
    """Forget a pymavlink parser's partial frame (its buffer and the length it waits for)."""
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = type(parser)(None).expected_length  # the length a new parser waits for
    parser.have_prefix_error = False


def _who(role: tuple[int, int]) -> str:
    return "none" if role[0] == 0 else f"{role[0]}/{role[1]}"
