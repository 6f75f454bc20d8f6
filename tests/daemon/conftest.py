"""A rig on a fake clock: the fake hidraw backend (a SlimBlade), the hidraw source, the fake servo bus
and the daemon loop driving them single-threaded, so every time and angle is exact."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest

from bridge.clock import FakeClock
from bridge.config import Config, parse_config
from bridge.daemon.inputs import DirectInput
from bridge.daemon.loop import Daemon, TickInfo
from bridge.hid.fake import FakeDeviceSpec, FakeHidBackend
from bridge.hid.select import parse_selector
from bridge.hid.source import Backoff, HidrawSource
from bridge.servo.fake import FakeServoBus

SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
SLIM_SPEC = FakeDeviceSpec(
    SLIMBLADE, 0x047D, 0x2041, product="SlimBlade Trackball", manufacturer="Kensington"
)


def slim(buttons: int = 0, dx: int = 0, dy: int = 0, wheel: int = 0) -> bytes:
    """A SlimBlade report: buttons 1-2, X, Y, wheel (int8), vendor buttons."""
    return bytes([buttons & 3, dx & 0xFF, dy & 0xFF, wheel & 0xFF, 0])


@dataclass
class Rig:
    clock: FakeClock
    backend: FakeHidBackend
    path: bytes
    source: HidrawSource
    bus: FakeServoBus
    daemon: Daemon
    ticks: list[TickInfo] = field(default_factory=list)

    def at(self, t: float, report: bytes) -> None:
        """A report arriving at absolute fake time ``t``."""
        self.backend.schedule(self.path, t, report)

    def call_at(self, t: float, action: Callable[[], object]) -> None:
        self.backend.call_at(t, action)

    def run(self, duration: float) -> dict[str, object]:
        """Run the loop for ``duration`` s of fake time (the devices stay open)."""
        return self.daemon.run(duration, shutdown=False)

    def deg(self, j: tuple[float, ...]) -> tuple[float, ...]:
        return tuple(round(math.degrees(a), 9) + 0.0 for a in j)


def make_rig(
    config: Config | None = None,
    *,
    start: tuple[float, ...] = (0.0, 0.0),
    t0: float = 1000.0,
    servo_speed: float = math.inf,
    plugged: bool = True,
) -> Rig:
    """``plugged=False``: the trackball is not there at start (the source waits for it)."""
    cfg = config if config is not None else Config()
    clock = FakeClock(t0)
    backend = FakeHidBackend(clock)
    path = backend.add_device(SLIM_SPEC)
    if not plugged:
        backend.unplug(path)
    source = HidrawSource(
        parse_selector("047d:2041"),
        backend,
        clock,
        backoff=Backoff(initial=0.1, factor=2.0, maximum=0.8),
        access=backend.access,
        exists=backend.exists,
    )
    if plugged:
        source.open()
    else:
        source.open_later()
    bus = FakeServoBus(cfg.joints, clock, start=start, speed=servo_speed)
    ticks: list[TickInfo] = []
    daemon = Daemon(cfg, bus, DirectInput(source, clock), clock, observers=[ticks.append])
    rig = Rig(clock, backend, path, source, bus, daemon, ticks)
    daemon.open()
    return rig


def config(text: str = "") -> Config:
    """The default config with ``text`` (TOML tables) replacing some tables."""
    return parse_config(text, "test.toml") if text else Config()


def with_policy(cfg: Config, **kw: object) -> Config:
    return dataclasses.replace(cfg, policy=dataclasses.replace(cfg.policy, **kw))


@pytest.fixture
def rig() -> Rig:
    return make_rig()
