"""The command service: the one way in to the daemon for every front end.

A front end turns its protocol into messages (``{"cmd": ...}``, ``docs/control-socket.md``) and hands
them here, under its client's name; it reads telemetry from one subscription (:meth:`subscribe`). The
service, in the caller's thread:

1. checks the message against the registry's schema (a bad one is answered at once, naming the field);
2. checks the lease for a steering command (one controller at a time; the lease lives here, under a
   lock, for every front end alike);
3. answers the read-only commands itself (``state``, ``stats``, ``lease``) from what the loop publishes:
   bounded, cheap structures, so no request ever costs the loop time;
4. hands a command that needs a file read first (``replay``) to the preparer, which reads, parses and
   checks it OFF the loop; the loop is given the ready result;
5. puts the ticket in the loop's inbox; the loop applies it at its next iteration (a constant, small
   amount of work) and answers. A ticket that times out is cancelled and never applied later.

Thread-safe: any number of front-end threads call it at once. Work a client can cause is bounded here
too: at most :data:`MAX_OUTSTANDING` tickets wait for the loop or the preparer at once (more get
``busy``); the front ends add their per-connection limits
(:class:`~bridge.daemon.commands.limits.TokenBucket`).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from bridge.clock import Clock
from bridge.control.events import Event
from bridge.control.params import Params
from bridge.daemon.commands.lease import Lease
from bridge.daemon.commands.registry import REGISTRY, CommandSpec, Registry
from bridge.daemon.commands.schema import Command, MessageError
from bridge.daemon.commands.ticket import Ticket
from bridge.daemon.inbox import Inbox
from bridge.daemon.telemetry import Subscription, TelemetryHub

if TYPE_CHECKING:
    from bridge.daemon.view import Pose

log = logging.getLogger(__name__)

__all__ = [
    "MAX_OUTSTANDING",
    "PREPARE_TIMEOUT_S",
    "REPLY_TIMEOUT_S",
    "CommandService",
    "DaemonView",
    "Preparer",
    "SteerItem",
]

#: How long a front end waits for the loop's answer to an ordinary command (the loop answers within a
#: control period; this is for a loop that is not running yet or has stopped).
REPLY_TIMEOUT_S = 2.0
#: How long a prepared command (a replay of a one-hour tour: a few seconds of parsing) may take.
PREPARE_TIMEOUT_S = 120.0
#: Tickets waiting for the loop or the preparer at once, over all clients.
MAX_OUTSTANDING = 256
#: Preparations waiting or running at once.
MAX_PREPARING = 4


class SteerItem:
    """Control events streamed by a client (a remote operator's input, a web page's input lost), checked
    against the lease already; ``t_first`` is when the client's input was read (latency figures)."""

    __slots__ = ("client", "events", "t_first")

    def __init__(self, client: str, events: Sequence[Event], t_first: float | None = None) -> None:
        self.client = client
        self.events = list(events)
        self.t_first = t_first


class DaemonView(Protocol):
    """What the service reads of the daemon (from any thread): published, never computed on demand by
    the loop."""

    @property
    def params(self) -> Params: ...

    def state_reply(self) -> dict[str, Any]:
        """The ``state`` reply's object."""

    def stats_reply(self) -> dict[str, Any]:
        """The ``stats`` reply's object."""

    def record(self) -> dict[str, Any]:
        """The newest telemetry record."""

    def pose(self) -> Pose:
        """Where the gimbal is and is going (what protocol servers answer position inquiries with)."""


class Job(Protocol):
    def cancel(self) -> None: ...


class Preparer(Protocol):
    """Runs the work a command needs before the loop may see it (reading and checking a file), off the
    loop; ``done(ok, value)`` is called once, from any thread, with the result or a one-line error."""

    def submit(self, kind: str, payload: object, done: Callable[[bool, object], None]) -> Job: ...

    def discard(self, obj: object) -> None:
        """Drop a (big) object away from the loop's thread."""

    def close(self) -> None: ...


class CommandService:
    def __init__(
        self,
        inbox: Inbox,
        clock: Clock,
        *,
        lease_ttl: float,
        preparer: Preparer,
        registry: Registry = REGISTRY,
        hub: TelemetryHub | None = None,
    ) -> None:
        self.inbox = inbox
        self.clock = clock
        self.registry = registry
        self.preparer = preparer
        self.hub = hub if hub is not None else TelemetryHub()
        self.lease = Lease(ttl=lease_ttl)
        self._lock = threading.Lock()  # the lease and the counters
        self._view: DaemonView | None = None
        self._outstanding = 0
        self._preparing: dict[Ticket, Job] = {}
        self.messages = 0
        self.bad_messages = 0
        self.refused_steering = 0
        self.busy = 0

    def attach(self, view: DaemonView) -> None:
        """The daemon whose state and figures this service reads (given once, when it is built)."""
        self._view = view
        self.hub.latest_fn = view.record

    @property
    def view(self) -> DaemonView:
        if self._view is None:
            raise RuntimeError("the command service has no daemon attached")
        return self._view

    # -- the way in -----------------------------------------------------------------------------------
    def submit(
        self, message: Any, client: str, *, on_reply: Callable[[dict[str, Any]], None] | None = None
    ) -> Ticket:
        """Take one message from ``client``: the ticket is answered (``ticket.wait``, or ``on_reply``
        from whichever thread answers) once; see the module docstring for the order of the checks."""
        ticket = Ticket(message, client, on_reply=on_reply, t_submit=self.clock.monotonic())
        with self._lock:
            self.messages += 1
        try:
            spec, command = self.registry.parse(message, self.view.params)
        except MessageError as exc:
            with self._lock:
                self.bad_messages += 1
            ticket.answer({"ok": False, "error": str(exc)})
            return ticket
        ticket.spec, ticket.command = spec, command
        if spec.steers and not self._steer(client, command.name):
            ticket.answer(
                {
                    "ok": False,
                    "error": f"{command.name}: control is held by {self.lease.holder}; request the lease",
                }
            )
            return ticket
        if spec.where == "service":
            ticket.answer(self._answer_here(command, client))
            return ticket
        if spec.supersedes:
            self._cancel_superseded(command)
        if spec.prepare is not None:
            self._prepare(ticket, spec, command)
            return ticket
        self._enqueue(ticket)
        return ticket

    def ask(self, message: Any, client: str, timeout: float | None = None) -> dict[str, Any]:
        """:meth:`submit` and wait for the answer (a front end's own thread). On timeout the request is
        cancelled, never applied later: ``the daemon did not answer in time``."""
        ticket = self.submit(message, client)
        spec = ticket.spec
        if timeout is None:
            timeout = PREPARE_TIMEOUT_S if spec is not None and spec.prepare else REPLY_TIMEOUT_S
        reply = ticket.wait(timeout)
        if reply is not None:
            return reply
        if ticket.cancel("the daemon did not answer in time; nothing was done"):
            assert ticket.reply is not None
            return ticket.reply
        # claimed by the loop just now: its answer follows within microseconds
        reply = ticket.wait(REPLY_TIMEOUT_S)
        return reply if reply is not None else {"ok": False, "error": "the daemon did not answer in time"}

    def steer(self, client: str, events: Sequence[Event], t_first: float | None = None) -> bool:
        """Stream ``events`` from ``client`` to the loop if it may steer (the lease): ``False`` when it
        may not (counted: ``refused_steering``)."""
        if not self._steer(client, "steer"):
            with self._lock:
                self.refused_steering += 1
            return False
        self.inbox.put(SteerItem(client, events, t_first))
        return True

    def release(self, client: str) -> None:
        """``client`` went away (a web page closed, a remote operator fell silent): its lease is freed."""
        with self._lock:
            self.lease.release(client)

    def subscribe(self, maxlen: int = 256) -> Subscription:
        """Telemetry records as the loop publishes them (the newest wins when a reader falls behind)."""
        return self.hub.subscribe(maxlen)

    def holder(self) -> str | None:
        return self.lease.holder_at(self.clock.monotonic())

    def counters(self) -> dict[str, int]:
        with self._lock:
            return {
                "messages": self.messages,
                "bad_messages": self.bad_messages,
                "refused_steering": self.refused_steering,
                "busy": self.busy,
            }

    def close(self) -> None:
        """Cancel what is still being prepared (the daemon stops)."""
        with self._lock:
            preparing = list(self._preparing)
        for ticket in preparing:
            ticket.cancel(f"{ticket.command.name if ticket.command else 'request'}: the daemon is stopping")

    # -- inside -----------------------------------------------------------------------------------------
    def _steer(self, client: str, cmd: str) -> bool:
        with self._lock:
            return self.lease.steer(client, self.clock.monotonic())

    def _answer_here(self, command: Command, client: str) -> dict[str, Any]:
        name = command.name
        if name == "state":
            return {"ok": True, "state": self.view.state_reply()}
        if name == "stats":
            return {"ok": True, "stats": self.view.stats_reply()}
        if name == "lease":
            action, force = command.args["action"], bool(command.args["force"])
            now = self.clock.monotonic()
            with self._lock:
                if action == "request":
                    ok = self.lease.request(client, now, force=force)
                    reply: dict[str, Any] = {"ok": ok, "lease": self.lease.status(now)}
                    if not ok:
                        reply["error"] = f"lease: held by {self.lease.holder} (force to take it over)"
                    return reply
                if action == "release":
                    self.lease.release(client)
                    return {"ok": True, "lease": self.lease.status(now)}
                return {"ok": True, "lease": self.lease.status(now), "you": client}
        if name == "watch":
            return {"ok": False, "error": "watch: this front end has no telemetry stream"}
        return {"ok": False, "error": f"{name}: not available in this daemon"}

    def _enqueue(self, ticket: Ticket) -> None:
        with self._lock:
            if self._outstanding >= MAX_OUTSTANDING:
                self.busy += 1
                full = True
            else:
                self._outstanding += 1
                full = False
        if full:
            name = ticket.command.name if ticket.command is not None else "request"
            ticket.answer({"ok": False, "error": f"{name}: busy: {MAX_OUTSTANDING} requests are waiting"})
            return
        answer = ticket.on_reply

        def answered(reply: dict[str, Any]) -> None:
            with self._lock:
                self._outstanding -= 1
            if answer is not None:
                answer(reply)

        ticket.on_reply = answered
        self.inbox.put(ticket)

    def _prepare(self, ticket: Ticket, spec: CommandSpec, command: Command) -> None:
        with self._lock:
            full = len(self._preparing) >= MAX_PREPARING
            if full:
                self.busy += 1
        if full:
            ticket.answer(
                {"ok": False, "error": f"{command.name}: busy: {MAX_PREPARING} files are being read"}
            )
            return
        payload = {"args": dict(command.args), "params": self.view.params}

        def done(ok: bool, value: object) -> None:
            with self._lock:
                self._preparing.pop(ticket, None)
            if not ticket.pending:
                return  # cancelled meanwhile
            if not ok:
                ticket.answer({"ok": False, "error": f"{command.name}: {value}"})
                return
            if not self._steer(ticket.client, command.name):
                ticket.answer(
                    {
                        "ok": False,
                        "error": f"{command.name}: control is held by {self.lease.holder}; nothing was done",
                    }
                )
                return
            ticket.prepared = value
            self._enqueue(ticket)

        assert spec.prepare is not None
        job = self.preparer.submit(spec.prepare, payload, done)
        with self._lock:
            if ticket.pending and not ticket.answered:
                self._preparing[ticket] = job
        ticket.on_cancel = job.cancel

    def _cancel_superseded(self, command: Command) -> None:
        """A steering command from the lease holder supersedes files still being read for it: a later
        goto, stop or replay_stop means the replay asked for before must not start."""
        with self._lock:
            waiting = list(self._preparing)
        for ticket in waiting:
            name = ticket.command.name if ticket.command is not None else "request"
            ticket.cancel(f"{name}: cancelled by a later {command.name}; nothing was done")
