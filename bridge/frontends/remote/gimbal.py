"""The gimbal's side: a running daemon served on its key expression KEY (``docs/remote.md``).

- ``KEY/input`` (subscriber): operators' input messages. Each operator (client name) has an
  :class:`~bridge.frontends.remote.tracker.OperatorTracker`; its events are streamed through the command
  service under the client ``remote:NAME``, which passes them to the loop only while that client holds
  the lease (heartbeats renew it). The subscriber keeps the newest :data:`INPUT_QUEUE` samples in
  Zenoh's own ring buffer (no Python runs per sample as it arrives), and one thread takes them at most
  :data:`INPUT_PER_S` a second (per operator :data:`OPERATOR_PER_S`): a flood is dropped in the ring, and
  costs the loop nothing. An operator silent for ``remote.input_timeout_s`` gets ``InputLost``
  (``policy.input_lost`` applies) from the watchdog thread, and its lease is released.
- ``KEY/ctl`` (queryable): a control message (the control socket's, ``docs/control-socket.md``) as the
  query's payload; the reply is the command layer's reply (at most :data:`QUERIES_PER_S` a second).
  The message's ``client`` names the lease holder (``remote:NAME``; without one, ``remote:anonymous``).
  Queries are reliable (a reply or a timeout).
- ``KEY/state`` (queryable): the daemon's state (the ``state`` reply's object).
- ``KEY/telemetry`` (publisher): the telemetry records of the loop's hub, at most
  ``remote.telemetry_hz`` a second, best effort, the newest first (a slow link drops the older ones).
"""

from __future__ import annotations

import json
import logging
import queue
import threading
from typing import TYPE_CHECKING, Any

from bridge.config import RemoteConfig
from bridge.control.events import Event
from bridge.daemon.commands.limits import TokenBucket
from bridge.daemon.commands.service import CommandService
from bridge.daemon.telemetry import Subscription
from bridge.frontends.remote.protocol import (
    ProtocolError,
    ctl_key,
    decode_json,
    encode_json,
    input_key,
    parse_input,
    state_key,
    telemetry_key,
)
from bridge.frontends.remote.session import import_zenoh, zenoh_error
from bridge.frontends.remote.tracker import OperatorTracker, input_time

if TYPE_CHECKING:
    import zenoh

    from bridge.clock import Clock

log = logging.getLogger(__name__)

__all__ = ["CLIENT_PREFIX", "MAX_OPERATORS", "REPLY_TIMEOUT_S", "GimbalService", "client_of"]

#: Every remote client's lease name starts with this (a remote client cannot pose as a local one).
CLIENT_PREFIX = "remote:"
#: Operators tracked at once; the one silent longest is forgotten to make room.
MAX_OPERATORS = 64
REPLY_TIMEOUT_S = 2.0
INPUT_QUEUE = 256  # input samples Zenoh holds for the input thread (the newest: a flood drops the oldest)
INPUT_PER_S = 500.0  # input messages taken a second, over all operators (a real one sends up to 250)
OPERATOR_PER_S = 300.0  # ... and per operator; beyond that they are dropped and counted
QUERIES_PER_S = 200.0  # ctl and state queries answered a second
_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.:@")


def client_of(message: object) -> str:
    """The lease name of a control message's sender: ``remote:`` + its ``client`` field (without one,
    ``remote:anonymous``). A ``client`` that is not a name is refused: ``ValueError`` naming the field
    (taken for anonymous, every mistyped sender would share one lease)."""
    if not isinstance(message, dict) or "client" not in message:
        return CLIENT_PREFIX + "anonymous"
    name = message["client"]
    if isinstance(name, str) and 0 < len(name) <= 64 and set(name) <= _NAME_CHARS:
        return CLIENT_PREFIX + name
    cmd = message.get("cmd")
    shown = (
        json.dumps(name) if not isinstance(name, str) or len(name) <= 80 else json.dumps(name[:80]) + "..."
    )
    raise ValueError(
        f"{cmd + ': ' if isinstance(cmd, str) and len(cmd) <= 32 else ''}field 'client' must be a name of "
        f"1 to 64 letters, digits and - _ . : @, got {shown}"
    )


class GimbalService:
    """Serves a daemon's command layer and telemetry on ``key`` over ``session`` until :meth:`close`."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        service: CommandService,
        clock: Clock,
        rcfg: RemoteConfig,
        *,
        boot: str = "",
    ) -> None:
        self.session = session
        self.key = key
        self.service = service
        self.clock = clock
        self.rcfg = rcfg
        self.boot = boot
        self.trackers: dict[str, OperatorTracker] = {}
        self.bad_messages = 0
        self.dropped = 0  # input beyond the rates
        self.published = 0
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._closing = threading.Event()
        self._queries: queue.Queue[tuple[str, Any] | None] = queue.Queue(maxsize=256)
        self._threads: list[threading.Thread] = []
        self._entities: list[Any] = []
        self._publisher: Any = None
        self._warned: set[str] = set()
        self._sub: Subscription = service.subscribe(maxlen=1)  # the newest record only: latest wins
        now = clock.monotonic()
        self._input_rate = TokenBucket(INPUT_PER_S, INPUT_PER_S / 4, now)
        self._operator_rates: dict[str, TokenBucket] = {}
        self._query_rate = TokenBucket(QUERIES_PER_S, QUERIES_PER_S / 4, now)
        self._input: Any = None

    # -- lifecycle --------------------------------------------------------------------------------------
    def start(self) -> None:
        z = import_zenoh()
        s = self.session
        self._publisher = s.declare_publisher(
            telemetry_key(self.key),
            congestion_control=z.CongestionControl.DROP,
            priority=z.Priority.DATA,
            reliability=z.Reliability.BEST_EFFORT,
        )
        self._input = s.declare_subscriber(input_key(self.key), z.handlers.RingChannel(INPUT_QUEUE))
        self._entities = [
            self._publisher,
            s.declare_queryable(ctl_key(self.key), lambda q: self._enqueue("ctl", q)),
            s.declare_queryable(state_key(self.key), lambda q: self._enqueue("state", q)),
        ]
        for name, target in (
            ("remote-watchdog", self._watchdog),
            ("remote-telemetry", self._telemetry),
            ("remote-input", self._take_input),
            ("remote-queries", self._serve_queries),
        ):
            th = threading.Thread(target=target, name=name, daemon=True)
            th.start()
            self._threads.append(th)
        log.info("remote: serving %s (input, ctl, state, telemetry)", self.key)

    def close(self) -> None:
        if self._closing.is_set():
            return
        self._closing.set()
        self._wake.set()
        self._sub.close()
        z = import_zenoh()
        try:  # a sample of our own wakes the input thread, which sees the closing flag and ends
            self.session.put(input_key(self.key), b"")
        except z.ZError as exc:
            log.debug("remote: waking the input thread: %s", exc)
        for th in self._threads[:3]:  # the watchdog, the telemetry publisher and the input stop at once
            th.join(timeout=1.0)  # (before the publisher goes: undeclaring it under a put is an error)
        entities = list(self._entities)
        if self._input is not None and not self._threads[2].is_alive():
            entities.append(self._input)
        for ent in entities:
            try:
                ent.undeclare()
            except z.ZError as exc:  # the session is closed already: nothing left to undeclare
                log.debug("remote: undeclare: %s", exc)
        while True:  # queries still waiting are answered by nobody; drop them so the queriers see the end
            try:
                item = self._queries.get_nowait()
            except queue.Empty:
                break
            if item is not None:
                self._drop(item[1])
        self._queries.put(None)
        for th in self._threads[3:]:
            th.join(timeout=1.0)
        with self._lock:
            for name, tr in sorted(self.trackers.items()):
                st = tr.stats
                log.info(
                    "remote: operator %s: %d messages, %d applied, %d stale (duplicate or late), "
                    "%d gaps (%d missing), %d timeouts",
                    name, st.received, st.applied, st.stale, st.gaps, st.missed, st.timeouts,
                )  # fmt: skip
        if self.bad_messages:
            log.info("remote: %d bad input messages refused", self.bad_messages)
        if self.dropped:
            log.info("remote: %d input messages beyond the rate limits dropped", self.dropped)

    # -- input ------------------------------------------------------------------------------------------
    def _take_input(self) -> None:
        """The input thread: samples from Zenoh's ring, at most :data:`INPUT_PER_S` a second."""
        sub = self._input
        while not self._closing.is_set():
            try:
                sample = sub.recv()
            except Exception as exc:  # the subscriber went away (the session closed under it)
                log.debug("remote: input: %s", exc)
                return
            if self._closing.is_set():
                return
            wait = max(self._input_rate.take(self.clock.monotonic()), self.service.admit())
            if wait > 0:  # a flood: pause; meanwhile the ring keeps only the newest samples
                self._closing.wait(min(wait, 0.1))
            self._on_input(sample)

    def _on_input(self, sample: Any) -> None:
        try:
            msg = parse_input(decode_json(sample.payload.to_bytes()))
        except ProtocolError as exc:
            self.bad_messages += 1
            text = str(exc)
            if text not in self._warned and len(self._warned) < 100:
                self._warned.add(text)
                log.warning("remote: %s: bad input message: %s", sample.key_expr, text)
            return
        now = self.clock.monotonic()
        bucket = self._operator_rates.get(msg.client)
        if bucket is None:
            if len(self._operator_rates) >= MAX_OPERATORS:
                self._operator_rates.clear()
            bucket = self._operator_rates[msg.client] = TokenBucket(OPERATOR_PER_S, OPERATOR_PER_S / 4, now)
        if not bucket.allow(now):
            self.dropped += 1
            return
        with self._lock:
            tracker = self.trackers.get(msg.client)
            if tracker is None:
                if len(self.trackers) >= MAX_OPERATORS:
                    oldest = min(self.trackers, key=lambda c: self.trackers[c].last_rx or 0.0)
                    del self.trackers[oldest]
                tracker = self.trackers[msg.client] = OperatorTracker(self.rcfg.input_timeout_s)
                log.info("remote: operator %s", msg.client)
            events = tracker.receive(msg, now)
        if events is None:
            return
        self.service.steer(CLIENT_PREFIX + msg.client, events, input_time(msg, now, self.boot))
        self._wake.set()

    def _watchdog(self) -> None:
        while not self._closing.is_set():
            with self._lock:
                deadlines = [d for t in self.trackers.values() if (d := t.deadline()) is not None]
            wait = 1.0 if not deadlines else max(min(deadlines) - self.clock.monotonic(), 0.0)
            if self._wake.wait(wait):
                self._wake.clear()
            now = self.clock.monotonic()
            gone: list[tuple[str, list[Event], float]] = []
            with self._lock:
                for name, tracker in self.trackers.items():
                    was, last = tracker.silent, tracker.last_rx
                    events = tracker.check(now)
                    if tracker.silent and not was and last is not None:
                        gone.append((name, events, now - last))
            for name, events, silent in gone:
                client = CLIENT_PREFIX + name
                log.warning("remote: operator %s silent for %.3f s: input lost", name, silent)
                if events:
                    self.service.steer(client, events)
                # and its lease goes (as when a web page disconnects): another operator may take over now
                self.service.release(client)

    # -- telemetry --------------------------------------------------------------------------------------
    def _telemetry(self) -> None:
        period = 1.0 / self.rcfg.telemetry_hz
        next_t = 0.0
        z = import_zenoh()
        while not self._closing.is_set() and not self._sub.closed:
            rec = self._sub.get(0.5)
            if rec is None:
                continue
            now = self.clock.monotonic()
            if now < next_t - 0.25 * period:  # (a quarter period early still counts: loop jitter)
                continue
            next_t = max(next_t, now - period) + period
            try:
                self._publisher.put(encode_json(rec))
                self.published += 1
            except (z.ZError, ValueError) as exc:
                log.debug("remote: telemetry: %s", exc)

    # -- queries ----------------------------------------------------------------------------------------
    def _enqueue(self, kind: str, query: Any) -> None:
        try:
            self._queries.put_nowait((kind, query))
        except queue.Full:
            self._reply(query, kind, {"ok": False, "error": "busy: too many queries waiting"})

    def _serve_queries(self) -> None:
        while True:
            item = self._queries.get()
            if item is None:
                return
            kind, query = item
            wait = self._query_rate.take(self.clock.monotonic())
            if wait > 0:
                self._closing.wait(min(wait, 1.0))
            try:
                reply = self._answer(kind, query)
                self._reply(query, kind, reply)
            finally:
                self._drop(query)

    def _answer(self, kind: str, query: Any) -> dict[str, Any]:
        if kind == "state":
            reply = self._ask({"cmd": "state"}, CLIENT_PREFIX + "state")
            state = reply.get("state")
            return state if reply.get("ok") and isinstance(state, dict) else reply
        payload = query.payload
        try:
            msg = decode_json(payload.to_bytes() if payload is not None else b"")
        except ProtocolError as exc:
            return {"ok": False, "error": str(exc)}
        ident = msg.get("id") if isinstance(msg, dict) else None
        if isinstance(msg, dict) and msg.get("cmd") == "watch":
            reply = {"ok": False, "error": f"watch: subscribe to {telemetry_key(self.key)} instead"}
        else:
            try:
                reply = self._ask(msg, client_of(msg))
            except ValueError as exc:
                reply = {"ok": False, "error": str(exc)}
        if ident is not None:
            reply = {**reply, "id": ident}
        return reply

    def _ask(self, message: Any, client: str) -> dict[str, Any]:
        return self.service.ask(message, client)

    def _reply(self, query: Any, kind: str, reply: dict[str, Any]) -> None:
        z = import_zenoh()
        key = state_key(self.key) if kind == "state" else ctl_key(self.key)
        try:
            query.reply(key, encode_json(reply))
        except (z.ZError, ValueError) as exc:
            log.warning("remote: cannot reply on %s: %s", key, zenoh_error(exc))

    @staticmethod
    def _drop(query: Any) -> None:
        try:
            query.drop()
        except Exception as exc:  # already finalized: nothing left to release
            log.debug("remote: query drop: %s", exc)
