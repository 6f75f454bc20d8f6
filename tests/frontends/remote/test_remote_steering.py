"""Remote steering on a fake clock: the daemon fed through the wire format and the tracker steers exactly as
the daemon reading the same trackball locally; a dropped, duplicated or reordered message changes
nothing; the lease decides whose input applies; silence applies the input-lost policy.

The local rig reads a fake SlimBlade; its batches (as the loop took them) are what an operator would
send. The remote rig has no trackball: its input driver delivers the tracker's ``Steer`` items at the
messages' arrival times on the fake clock, as the Zenoh subscriber hands them to the inbox.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from typing import Any

import pytest

from bridge.clock import FakeClock
from bridge.config import Config
from bridge.control.events import Event, InputDevice, Motion
from bridge.daemon.commands.service import CommandService
from bridge.daemon.inbox import Inbox
from bridge.daemon.inputs import DirectInput, HidBatch
from bridge.daemon.loop import Daemon
from bridge.frontends.remote.protocol import InputEncoder, InputMessage, parse_input
from bridge.frontends.remote.tracker import OperatorTracker, input_time
from bridge.hid.fake import FakeDeviceSpec, FakeHidBackend
from bridge.hid.select import parse_selector
from bridge.hid.source import HidrawSource
from bridge.servo.fake import FakeServoBus

SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
T0 = 1000.0


def slim(buttons: int = 0, dx: int = 0, dy: int = 0) -> bytes:
    return bytes([buttons & 3, dx & 0xFF, dy & 0xFF, 0, 0])


def motion_script() -> list[tuple[float, bytes]]:
    """(time after T0, report): a drag right and up, a pause that ends it, button 1 (fine) held over a
    drag left, released, a drag down; each drag stays inside the ball (path independent). Reports fall
    between the 5 ms ticks, so no report and tick share an instant (whose order is float rounding)."""
    out = []
    t = 0.5025
    for _ in range(40):
        out.append((t, slim(dx=40, dy=-20)))
        t += 0.01
    t += 0.6
    out.append((t, slim(buttons=1)))
    t += 0.05
    for _ in range(30):
        out.append((t, slim(buttons=1, dx=-60, dy=10)))
        t += 0.01
    t += 0.05
    out.append((t, slim(buttons=0)))
    t += 0.6
    for _ in range(25):
        out.append((t, slim(dx=10, dy=30)))
        t += 0.01
    return out


class RecordingInput(DirectInput):
    """The local rig's input: keeps each batch the loop took, with its time."""

    def __init__(self, source: HidrawSource, clock: FakeClock) -> None:
        super().__init__(source, clock)
        self.batches: list[tuple[float, HidBatch]] = []

    def take(self) -> list[object]:
        items = super().take()
        now = self.clock.monotonic()
        for it in items:
            if isinstance(it, HidBatch):
                # the local device's announcement (InputDevice: its [[input.profiles]]) is the rig's own
                # business; an operator's batches carry its input only
                events = [e for e in it.events if not isinstance(e, InputDevice)]
                if events:
                    self.batches.append((now, HidBatch(events, it.t_first)))
        return items


class ScheduledInput:
    """The remote rig's input: what the Zenoh subscriber's thread does, at given fake times (each item a
    call: streaming a tracker's events through the command service, which applies the lease)."""

    def __init__(self, clock: FakeClock, items: list[tuple[float, Callable[[], object]]]) -> None:
        self.clock = clock
        self.inbox = Inbox()
        self.items = sorted(items, key=lambda it: it[0])
        self.connected = None
        self.error = None

    def start(self) -> None:
        """Nothing to start."""

    def wait(self, timeout: float) -> None:
        if len(self.inbox):
            return
        end = self.clock.monotonic() + timeout
        if self.items and self.items[0][0] <= end:
            self.clock.advance_to(self.items[0][0])
            while self.items and self.items[0][0] <= self.clock.monotonic():
                self.items.pop(0)[1]()
        else:
            self.clock.advance_to(end)

    def take(self) -> list[object]:
        return self.inbox.drain()

    def stop(self) -> None:
        """Nothing to stop."""


def local_run(cfg: Config, duration: float) -> tuple[Daemon, list[tuple[float, HidBatch]]]:
    clock = FakeClock(T0)
    backend = FakeHidBackend(clock)
    path = backend.add_device(FakeDeviceSpec(SLIMBLADE, 0x047D, 0x2041, product="SlimBlade"))
    for t, rep in motion_script():
        backend.schedule(path, T0 + t, rep)
    source = HidrawSource(parse_selector("047d:2041"), backend, clock)
    source.open()
    driver = RecordingInput(source, clock)
    daemon = Daemon(cfg, FakeServoBus(cfg.joints, clock), driver, clock)
    daemon.open()
    daemon.run(duration, shutdown=False)
    return daemon, driver.batches


def operator_messages(
    batches: list[tuple[float, HidBatch]], end: float, hb: float = 0.1
) -> list[InputMessage]:
    """What ``bridge operate`` sends for these batches: each at once, heartbeats while idle."""
    enc = InputEncoder("alice", "sess1", boot="same-boot")
    out: list[InputMessage] = []
    t = T0
    next_hb = T0
    for tb, batch in [*batches, (end, None)]:
        while next_hb < tb:
            out.append(enc.heartbeat(next_hb))
            next_hb += hb
        if batch is not None:
            out.append(enc.batch(batch.events, batch.t_first, tb))
            next_hb = tb + hb
        t = tb
    assert t == end
    return [parse_input(json.loads(m.encode())) for m in out]  # through JSON, as on the wire


Network = Callable[[list[InputMessage]], list[tuple[float, InputMessage]]]


def perfect(msgs: list[InputMessage]) -> list[tuple[float, InputMessage]]:
    return [(m.t, m) for m in msgs]


def remote_run(
    cfg: Config,
    msgs: list[InputMessage],
    duration: float,
    network: Network = perfect,
    *,
    extra: list[tuple[float, Callable[[CommandService], object]]] | None = None,
    timeout: float = 0.5,
) -> tuple[Daemon, OperatorTracker]:
    clock = FakeClock(T0)
    tracker = OperatorTracker(timeout)
    driver = ScheduledInput(clock, [])
    daemon = Daemon(cfg, FakeServoBus(cfg.joints, clock), driver, clock)
    service = daemon.service

    def steer(events: list[Any], t_first: float | None = None) -> Callable[[], object]:
        return lambda: service.steer("remote:alice", events, t_first)

    items: list[tuple[float, Callable[[], object]]] = []
    for t, m in sorted(network(msgs), key=lambda x: x[0]):
        d = tracker.deadline()  # the watchdog's view between two arrivals
        if d is not None and d <= t:
            items.append((d, steer(tracker.check(d))))
        events = tracker.receive(m, t)
        if events is not None:
            items.append((t, steer(events, input_time(m, t, "same-boot"))))
    d = tracker.deadline()
    if d is not None:
        items.append((d, steer(tracker.check(d))))
    for t, call in extra or []:
        items.append((t, lambda call=call: call(service)))  # type: ignore[misc]
    driver.items = sorted(items, key=lambda it: it[0])
    daemon.open()
    daemon.run(duration, shutdown=False)
    return daemon, tracker


DURATION = 4.5


@pytest.fixture(scope="module")
def local() -> tuple[Daemon, list[InputMessage]]:
    daemon, batches = local_run(Config(), DURATION)
    assert len(batches) == 97  # one batch per report: the fake device delivers each on time
    return daemon, operator_messages(batches, T0 + DURATION)


def deg(j: tuple[float, ...]) -> list[float]:
    return [math.degrees(a) for a in j]


def test_remote_steering_is_the_local_steering_tick_for_tick(
    local: tuple[Daemon, list[InputMessage]],
) -> None:
    ld, msgs = local
    rd, tracker = remote_run(Config(), msgs, DURATION)
    assert rd.stats.ticks == ld.stats.ticks and rd.stats.writes == ld.stats.writes
    assert rd.state.target == ld.state.target and rd.state.command == ld.state.command
    assert rd.bus.writes == ld.bus.writes  # FakeServoBus keeps every goal
    pan, tilt = deg(ld.state.target)[:2]
    # the motion went somewhere: right, and down on balance (the level frame keeps a horizontal drag's
    # tilt, so the tilt is what the vertical parts add up to; the eye frame lowered it further)
    assert pan < -20.0 and tilt < 0.0
    assert list(rd.stats.latency) == list(ld.stats.latency)
    assert tracker.stats.gaps == 0 and tracker.stats.stale == 0


def faulty(drop: set[int], dup: set[int], swap: set[int], delay: float = 0.0005) -> Network:
    """Messages with reports numbered from 1: ``drop`` lost, ``dup`` sent twice, each of ``swap``
    overtaken by the message after it; every message ``delay`` s late."""

    def net(msgs: list[InputMessage]) -> list[tuple[float, InputMessage]]:
        out: list[tuple[float, InputMessage]] = []
        k = 0
        for i, m in enumerate(msgs):
            if m.reports:
                k += 1
            t = m.t + delay
            if m.reports and k in drop:
                continue
            if m.reports and k in swap:
                t = msgs[i + 1].t + delay + 1e-6  # arrives just after the next one
            out.append((t, m))
            if m.reports and k in dup:
                out.append((t + 0.002, m))
        return out

    return net


def test_dropped_duplicated_and_reordered_messages_change_nothing(
    local: tuple[Daemon, list[InputMessage]],
) -> None:
    ld, msgs = local
    net = faulty(drop={5, 50, 80}, dup={10, 60}, swap={20, 70})
    rd, tracker = remote_run(Config(), msgs, DURATION, net)
    assert tracker.stats.gaps == 5 and tracker.stats.missed == 5  # 3 drops, 2 overtaken
    assert tracker.stats.stale == 4  # 2 duplicates, 2 overtaken ones arriving late
    for a, b in zip(rd.state.target, ld.state.target, strict=True):
        assert a == pytest.approx(b, abs=1e-12)
    for a, b in zip(rd.state.command, ld.state.command, strict=True):
        assert a == pytest.approx(b, abs=1e-12)


def test_a_dropped_button_press_still_clicks() -> None:
    cfg = dataclasses.replace(Config(), buttons={"2": "home"})
    enc = InputEncoder("alice", "s")

    def at(t: float, events: list[Event]) -> InputMessage:
        return enc.batch(events, T0 + t, T0 + t)

    msgs = [
        at(0.1, [Motion(counts=((400, -200),))]),
        at(0.2, [Motion(counts=((400, -200),))]),
        at(1.0, [Motion(buttons=2, pressed=2)]),  # dropped: button 2 (home) down
        at(1.1, [Motion(buttons=0, released=2)]),
        enc.heartbeat(T0 + 1.2),
    ]
    away, _ = remote_run(cfg, msgs[:2], 3.0)
    assert deg(away.state.command)[0] < -5.0
    rd, tracker = remote_run(cfg, [msgs[0], msgs[1], msgs[3], msgs[4]], 3.0)
    assert tracker.stats.gaps == 1
    assert deg(rd.state.target) == [0.0, 0.0, 0.0]  # the click was replayed: home
    assert deg(rd.state.command)[:2] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_silence_applies_the_input_lost_policy_within_the_timeout(
    local: tuple[Daemon, list[InputMessage]],
) -> None:
    _, msgs = local
    cfg = dataclasses.replace(
        Config(), policy=dataclasses.replace(Config().policy, input_lost="neutral", input_lost_timeout_s=0.0)
    )
    cut = T0 + 0.8  # the operator dies in the middle of the first drag
    rd, tracker = remote_run(cfg, [m for m in msgs if m.t < cut], DURATION, timeout=0.3)
    assert tracker.stats.timeouts == 1
    assert not rd.state.input_ok
    last = max(m.t for m in msgs if m.t < cut)
    assert rd.state.lost_since == pytest.approx(last + 0.3, abs=1e-9)
    assert deg(rd.state.target) == [0.0, 0.0, 0.0]  # neutral: home


def test_input_from_a_client_without_the_lease_is_refused(local: tuple[Daemon, list[InputMessage]]) -> None:
    _, msgs = local
    replies: list[dict[str, Any]] = []

    def grab(service: CommandService) -> None:
        msg = {"cmd": "lease", "action": "request", "force": True}
        replies.append(service.ask(msg, "remote:boss"))

    rd, _ = remote_run(Config(), msgs, DURATION, extra=[(T0 + 0.7, grab)])
    assert replies and replies[0]["ok"] and replies[0]["lease"]["holder"] == "remote:boss"
    assert rd.service.counters()["refused_steering"] > 0
    # the first drag's first 20 reports (before the takeover at 0.7 s) steered, the rest did not
    half, _ = remote_run(Config(), [m for m in msgs if m.t < T0 + 0.7], DURATION, timeout=100.0)
    assert rd.state.target == half.state.target
    assert -30.0 < deg(rd.state.target)[0] < -1.0
