"""The operator's side: the local trackball published to one or more gimbals, their telemetry watched.

:class:`Operator` publishes each input message on ``KEY/input`` of every steered key (express, best
effort: a newer message carries everything an older one had) and subscribes to ``KEY/telemetry`` of
every key, steered or watched (a key with a wildcard watches a fleet: each rig that publishes shows up
under its own key). :func:`run_operator` is the loop: it blocks in the trackball's wait (hidapi's poll),
drains each batch, turns it into the events the local daemon would see
(:func:`bridge.daemon.inputs.events_of`), and sends them at once; when the ball is still it sends a
heartbeat every ``heartbeat_s``.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from bridge.daemon.inputs import events_of
from bridge.frontends.remote.protocol import (
    InputEncoder,
    InputMessage,
    ProtocolError,
    decode_json,
    input_key,
    rig_of,
    telemetry_key,
)
from bridge.frontends.remote.session import import_zenoh, zenoh_error
from bridge.hid.source import InputSource

if TYPE_CHECKING:
    import zenoh

    from bridge.clock import Clock

log = logging.getLogger(__name__)

__all__ = ["Operator", "OperatorStats", "RigView", "run_operator"]


@dataclass
class RigView:
    """The newest telemetry record of one rig, and when it arrived (operator's clock)."""

    key: str
    record: dict[str, Any]
    received: float
    records: int = 1


@dataclass
class OperatorStats:
    batches: int = 0
    heartbeats: int = 0
    reports: int = 0
    send_errors: int = 0
    started: float = 0.0
    t_first_report: float | None = None
    connected: dict[str, float] = field(default_factory=dict)  # steered key -> when its gimbal matched


class Operator:
    """Publishes input to ``steer`` keys and watches the telemetry of ``steer`` and ``watch`` keys."""

    def __init__(self, session: zenoh.Session, steer: list[str], watch: list[str], clock: Clock) -> None:
        self.session = session
        self.steer = list(steer)
        self.watch = list(watch)
        self.clock = clock
        self.stats = OperatorStats(started=clock.monotonic())
        self._lock = threading.Lock()
        self._rigs: dict[str, RigView] = {}
        self._publishers: list[Any] = []
        self._entities: list[Any] = []
        self._matched: dict[str, bool] = {k: False for k in self.steer}
        self._match_changed = threading.Condition()

    def start(self) -> None:
        z = import_zenoh()
        for key in self.steer:
            pub = self.session.declare_publisher(
                input_key(key),
                congestion_control=z.CongestionControl.DROP,
                priority=z.Priority.INTERACTIVE_HIGH,
                express=True,
                reliability=z.Reliability.BEST_EFFORT,
            )
            self._publishers.append(pub)
            self._entities.append(pub)
            self._entities.append(pub.declare_matching_listener(self._matching(key)))
        for key in [*self.steer, *self.watch]:
            self._entities.append(self.session.declare_subscriber(telemetry_key(key), self._on_telemetry))

    def close(self) -> None:
        z = import_zenoh()
        for ent in reversed(self._entities):
            try:
                ent.undeclare()
            except z.ZError as exc:  # the session is closed already: nothing left to undeclare
                log.debug("remote: undeclare: %s", exc)
        self._entities.clear()
        self._publishers.clear()

    # -- gimbals present --------------------------------------------------------------------------------
    def _matching(self, key: str) -> Callable[[Any], None]:
        def changed(status: Any) -> None:
            matching = bool(status.matching)
            with self._match_changed:
                was = self._matched.get(key, False)
                self._matched[key] = matching
                self._match_changed.notify_all()
            if matching and not was:
                self.stats.connected.setdefault(key, self.clock.monotonic())
                log.info("remote: %s: a gimbal listens", key)
            elif was and not matching:
                log.warning("remote: %s: no gimbal listens any more", key)

        return changed

    def matched(self) -> dict[str, bool]:
        with self._match_changed:
            return dict(self._matched)

    def wait_matched(self, timeout: float) -> bool:
        """Wait (real time) until every steered key has a gimbal listening; False after ``timeout``."""
        with self._match_changed:
            return self._match_changed.wait_for(lambda: all(self._matched.values()), timeout)

    # -- sending ----------------------------------------------------------------------------------------
    def send(self, msg: InputMessage) -> None:
        payload = msg.encode()
        z = import_zenoh()
        for pub in self._publishers:
            try:
                pub.put(payload)
            except z.ZError as exc:
                self.stats.send_errors += 1
                log.debug("remote: %s: %s", pub.key_expr, zenoh_error(exc))

    # -- telemetry --------------------------------------------------------------------------------------
    def _on_telemetry(self, sample: Any) -> None:
        try:
            rec = decode_json(sample.payload.to_bytes())
        except ProtocolError:
            return
        if not isinstance(rec, dict):
            return
        rig = rig_of(str(sample.key_expr), "telemetry")
        now = self.clock.monotonic()
        with self._lock:
            old = self._rigs.get(rig)
            self._rigs[rig] = RigView(rig, rec, now, (old.records + 1) if old else 1)

    def rigs(self) -> dict[str, RigView]:
        with self._lock:
            return dict(sorted(self._rigs.items()))


def run_operator(
    op: Operator,
    source: InputSource | None,
    encoder: InputEncoder,
    clock: Clock,
    *,
    heartbeat_s: float,
    duration: float | None,
    stop: threading.Event,
    on_status: Callable[[], None] | None = None,
    status_every_s: float = 0.1,
) -> None:
    """Read ``source`` (``None``: watch only) and publish until ``stop`` or ``duration`` s."""
    start = clock.monotonic()
    end = float("inf") if duration is None else start + duration
    next_hb = start  # the first heartbeat at once: it announces the session and the input state
    next_status = start
    stats = op.stats
    while not stop.is_set():
        now = clock.monotonic()
        if now >= end:
            break
        if now >= next_hb:
            op.send(encoder.heartbeat(now))
            stats.heartbeats += 1
            next_hb = now + heartbeat_s
        if on_status is not None and now >= next_status:
            on_status()
            next_status = now + status_every_s
        wait = min(next_hb, next_status if on_status is not None else end, end) - clock.monotonic()
        if source is None:
            # sleep, not stop.wait(): a signal handler sets stop, and Event.set takes the lock that this
            # thread would hold inside wait (a deadlock); the flag is seen within 50 ms
            clock.sleep(min(max(wait, 0.0), 0.05))
            continue
        got = source.wait(max(wait, 0.0))
        if not got and source.connected:
            continue
        batch = source.drain()
        events = events_of(batch)
        if not events:
            continue
        t = clock.monotonic()
        op.send(encoder.batch(events, batch.t_first, t))
        stats.batches += 1
        stats.reports += batch.reports
        if stats.t_first_report is None and batch.t_first is not None:
            stats.t_first_report = batch.t_first
        next_hb = t + heartbeat_s
