"""Fixtures for the transport, control and SDK tests of the simulated Dynamixel bus."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import dynamixel_sdk
import pytest
from firmware_sim.dxl.control import ControlChannel, ControlClient, ControlCommands
from firmware_sim.dxl.pty_link import PtyLink
from firmware_sim.dxl.server import BusLike, BusServer, WireFaults


@dataclass(frozen=True)
class FakeReply:
    servo_id: int
    data: bytes
    return_delay_s: float = 0.0


@dataclass
class FakeServo:
    hardware_errors: list[int] = field(default_factory=list)
    voltage: list[int] = field(default_factory=list)
    temperature: list[int] = field(default_factory=list)

    def inject_hardware_error(self, bit: int, now: float | None = None) -> None:
        self.hardware_errors.append(bit)

    def set_input_voltage(self, raw: int, now: float | None = None) -> None:
        self.voltage.append(raw)

    def set_temperature(self, celsius: int, now: float | None = None) -> None:
        self.temperature.append(celsius)


class ScriptedBus:
    """A test double of ``Bus``: when the bytes fed so far end with a scripted request, its replies come
    back (and the buffer is cleared). Every call is recorded, and ``fed`` is set after each feed."""

    def __init__(self, script: Mapping[bytes, Sequence[FakeReply]] | None = None) -> None:
        self.script = dict(script or {})
        self.buffer = b""
        self.feeds: list[tuple[bytes, float, int | None]] = []
        self.advances: list[float] = []
        self.servos: dict[int, FakeServo] = {1: FakeServo(), 2: FakeServo()}
        self.fed = threading.Event()
        self.advanced = threading.Event()

    def feed(self, data: bytes, now: float, host_baud: int | None = None) -> list[FakeReply]:
        self.feeds.append((data, now, host_baud))
        self.buffer += data
        out: list[FakeReply] = []
        for request, replies in self.script.items():
            if self.buffer.endswith(request):
                out = list(replies)
                self.buffer = b""
                break
        self.fed.set()
        return out

    def advance(self, now: float) -> None:
        self.advances.append(now)
        self.advanced.set()


@dataclass
class RunningSim:
    server: BusServer
    path: Path
    control_path: Path
    thread: threading.Thread

    def control(self) -> ControlClient:
        return ControlClient(self.control_path)


SimFactory = Callable[..., RunningSim]


@pytest.fixture
def start_sim(tmp_path: Path) -> Iterator[SimFactory]:
    """Start a ``BusServer`` (with its control channel) in a thread; stopped and joined at teardown."""
    running: list[RunningSim] = []

    def start(bus: BusLike, name: str = "dxl", **kw: Any) -> RunningSim:
        path = tmp_path / name
        kw.setdefault("faults", WireFaults())
        server = BusServer(bus, PtyLink(path), **kw)
        control_path = tmp_path / f"{name}.ctl"
        channel = ControlChannel(
            control_path,
            server,
            ControlCommands(server, lambda: bus.servos),
        )
        channel.open()

        def target() -> None:
            try:
                server.run()
            finally:
                channel.close()

        thread = threading.Thread(target=target, name=f"sim-{name}", daemon=True)
        thread.start()
        assert server.ready.wait(5.0), "simulator did not become ready"
        sim = RunningSim(server, path, control_path, thread)
        running.append(sim)
        return sim

    yield start
    for sim in running:
        sim.server.stop()
        sim.thread.join(5.0)
        assert not sim.thread.is_alive(), "simulator thread did not stop"


class PatientPort(dynamixel_sdk.PortHandler):
    """The SDK's PortHandler, unchanged but for its reply timeout: a loaded test machine can stall the
    simulator past the stock ~34 ms, so transactions that must succeed get one more second. Tests that
    expect a timeout use ``with port.impatient():`` for the stock budget."""

    extra_ms = 1000.0

    def setPacketTimeout(self, packet_length: int) -> None:
        super().setPacketTimeout(packet_length)
        self.packet_timeout += self.extra_ms

    def setPacketTimeoutMillis(self, msec: float) -> None:
        super().setPacketTimeoutMillis(msec + self.extra_ms)

    @contextlib.contextmanager
    def impatient(self) -> Iterator[None]:
        self.extra_ms = 0.0
        try:
            yield
        finally:
            self.extra_ms = PatientPort.extra_ms


@dataclass
class SdkRig:
    """A real Bus served in a thread, and the real dynamixel-sdk on the pty's PATH."""

    sim: RunningSim
    bus: Any  # firmware_sim.dxl.bus.Bus
    port: PatientPort
    packet: Any  # dynamixel_sdk.Protocol2PacketHandler


@pytest.fixture
def make_rig(start_sim: SimFactory) -> Iterator[Callable[..., SdkRig]]:
    """``make_rig(ids=(1, 2), models_of={2: "XM430-W350"}, baud=57600, **server_options)``."""
    import dynamixel_sdk
    from firmware_sim.dxl.bus import Bus
    from firmware_sim.dxl.server import clock_from_zero

    ports: list[Any] = []

    def make(
        ids: Sequence[int] = (1, 2),
        models_of: Mapping[int, str] | None = None,
        baud: int = 57600,
        name: str = "dxl",
        **kw: Any,
    ) -> SdkRig:
        clock = clock_from_zero()
        models = {2: "XM430-W350"} if models_of is None else models_of
        bus = Bus.create(
            list(ids), "XL430-W250", models_of={i: m for i, m in models.items() if i in ids}, baud=baud
        )
        sim = start_sim(bus, name=name, clock=clock, **kw)
        port = PatientPort(str(sim.path))
        assert port.openPort()
        assert port.setBaudRate(baud)
        ports.append(port)
        return SdkRig(sim, bus, port, dynamixel_sdk.PacketHandler(2.0))

    yield make
    for port in ports:
        if port.is_open:
            port.closePort()
