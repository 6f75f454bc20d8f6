"""A daemon on the real clock in this process: the fake servo bus (or any other), no trackball, the
daemon's own builder, and the front ends a test asks for, with the loop in a thread of its own."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bridge.clock import SystemClock
from bridge.config import Config
from bridge.daemon.build import DaemonParts, FrontEnd, build_daemon
from bridge.daemon.commands.service import CommandService, Preparer
from bridge.daemon.loop import Daemon
from bridge.servo.fake import FakeServoBus
from bridge.servo.interface import ServoBus


@dataclass
class Live:
    parts: DaemonParts
    bus: Any
    path: Path | None

    @property
    def daemon(self) -> Daemon:
        return self.parts.daemon

    @property
    def service(self) -> CommandService:
        return self.parts.service


def socket_front_end(path: Path) -> FrontEnd:
    def start(service: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        from bridge.frontends.socket.server import ControlSocketServer

        server = ControlSocketServer(path, service, mode=0o660)
        server.start()
        stack.callback(server.close)

    return start


@contextlib.contextmanager
def live_daemon(
    cfg: Config | None = None,
    *,
    start: tuple[float, ...] = (0.1, 0.05),
    socket: Path | None = None,
    bus: ServoBus | None = None,
    preparer: Preparer | None = None,
    front_ends: Sequence[FrontEnd] = (),
    duration: float | None = None,
) -> Iterator[Live]:
    """The daemon running; stopped (holding) at the end. ``socket``: also serve the control socket."""
    cfg = cfg if cfg is not None else Config()
    clock = SystemClock()
    the_bus = bus if bus is not None else FakeServoBus(cfg.joints, clock, start=start)
    ends = [*([socket_front_end(socket)] if socket is not None else []), *front_ends]
    with contextlib.ExitStack() as stack:
        parts = build_daemon(stack, cfg, clock=clock, bus=the_bus, preparer=preparer, front_ends=ends)
        parts.start()
        th = threading.Thread(target=parts.daemon.run, kwargs={"duration": duration}, daemon=True)
        th.start()
        try:
            yield Live(parts, the_bus, socket)
        finally:
            parts.daemon.request_stop("test")
            th.join(10.0)
