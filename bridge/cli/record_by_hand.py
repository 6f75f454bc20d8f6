"""``bridge record OUT --by-hand``: teach a tour by moving the rig by hand.

The bus is set up as ``bridge run`` sets it up, then put in teach mode (:meth:`DxlBus.go_limp`: torque
off on the rig's joints, and only on theirs; no goal is sent). The pose is read and recorded as a
keyframe ``--rate`` times a second (default 10) or once per press of trackball button ``--on-button``,
in the same format as ``bridge record``. At the end (``--duration``, SIGINT/SIGTERM, Ctrl-C) the bus
re-arms (:meth:`DxlBus.rearm`): every goal becomes the present position and torque goes back on, so
the rig holds where it was left, nothing drops or jumps. Nothing is steered meanwhile: the control
socket is not served.

:class:`HandRecorder` is the recording itself, on any bus with ``open``/``read``/``go_limp``/``rearm``/
``close`` and an injected clock (tests drive it step by step, without the daemon).
"""

from __future__ import annotations

import logging
import math
import signal
import threading
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from bridge.errors import DeviceError, InputError

if TYPE_CHECKING:
    from bridge.clock import Clock
    from bridge.config import Config
    from bridge.servo.interface import BusReading

log = logging.getLogger(__name__)

__all__ = ["HandRecorder", "TeachBus", "run_by_hand"]

_AXES = {"pan": 0, "tilt": 1, "roll": 2}


class TeachBus(Protocol):
    """What teaching by hand needs of the bus (:class:`~bridge.servo.bus.DxlBus` has it)."""

    def open(self) -> BusReading: ...

    def read(self) -> BusReading: ...

    def go_limp(self) -> None: ...

    def rearm(self) -> BusReading: ...

    def close(self) -> None: ...


class HandRecorder:
    """Keyframes of a rig moved by hand. ``line(t, joints)`` formats one (``Recorder.line`` of
    ``bridge record``); ``axes`` are the config's joints' axes, in bus order."""

    def __init__(
        self,
        bus: TeachBus,
        clock: Clock,
        axes: Sequence[str],
        line: Callable[[float, tuple[float, float, float]], str],
        lines: list[str] | None = None,
    ) -> None:
        self.bus = bus
        self.clock = clock
        self.axes = tuple(axes)
        self.line = line
        self.lines: list[str] = [] if lines is None else lines
        self._t0: float | None = None
        self._last_t = -math.inf
        self._armed = False

    def start(self) -> None:
        """Set the rig up and let go of it (torque off on its joints)."""
        self.bus.open()
        self._armed = True
        self.bus.go_limp()
        self._t0 = self.clock.monotonic()

    def sample(self) -> str | None:
        """Read the pose now and record it (None when this read failed: nothing recorded)."""
        reading = self.bus.read()
        if reading.positions is None or self._t0 is None:
            return None
        t = round(self.clock.monotonic() - self._t0, 6)
        if t <= self._last_t:
            return None
        joints = [0.0, 0.0, 0.0]
        for axis, angle in zip(self.axes, reading.positions, strict=True):
            joints[_AXES[axis]] = angle
        text = self.line(t, (joints[0], joints[1], joints[2]))
        self._last_t = t
        self.lines.append(text)
        return text

    def finish(self) -> None:
        """Torque back on holding where the rig was left (goal = present), then close the bus."""
        try:
            if self._armed:
                self.bus.rearm()
        finally:
            self._armed = False
            self.bus.close()

    def run(
        self,
        *,
        period: float | None,
        duration: float | None,
        stop: threading.Event,
        pressed: Callable[[float], bool] | None = None,
    ) -> None:
        """Record at ``period`` (absolute schedule) or on each ``pressed(timeout)`` that is True, until
        ``duration`` or ``stop``. :meth:`start` first, :meth:`finish` after (also on an error)."""
        assert self._t0 is not None, "start() first"
        t0 = self._t0
        end = math.inf if duration is None else t0 + duration
        next_at = t0
        while not stop.is_set():
            now = self.clock.monotonic()
            if now >= end:
                break
            if period is not None:
                if now + 1e-9 >= next_at:
                    self.sample()
                    while next_at <= now + 1e-9:
                        next_at += period
                self.clock.sleep(max(0.0, min(next_at, end) - self.clock.monotonic()))
            elif pressed is not None:
                if pressed(min(0.05, max(0.0, end - now))):
                    self.sample()
                else:
                    self.bus.read()  # keeps the bus's housekeeping (and a reconnect) going
            else:
                raise ValueError("a period or a button is needed")


def run_by_hand(
    args: Any, cfg: Config, line: Callable[[float, tuple[float, float, float]], str], lines: list[str]
) -> None:
    """``bridge record --by-hand``: the keyframes go into ``lines`` as they are recorded (the caller
    writes them, also when this ends in an error)."""
    from bridge.clock import InterruptibleClock
    from bridge.servo.bus import DxlBus
    from bridge.servo.interface import ServoBusError, SetupError

    stop = threading.Event()
    clock = InterruptibleClock(stop)
    try:
        bus = DxlBus(cfg.bus, cfg.joints, cfg.policy, clock)
    except SetupError as exc:
        raise InputError(f"{cfg.source}: {exc}") from None
    recorder = HandRecorder(bus, clock, [j.axis for j in cfg.joints], line, lines)
    pressed = None
    source = None
    if args.on_button is not None:
        from bridge.daemon.build import make_hid, open_hid

        source = make_hid(args.hid if args.hid is not None else cfg.input.device, clock)
        bit = 1 << (args.on_button - 1)

        def pressed(timeout: float) -> bool:
            assert source is not None
            source.wait(timeout)
            return bool(source.drain().pressed & bit)

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            recorder.start()
        except SetupError as exc:
            raise InputError(str(exc)) from None
        except ServoBusError as exc:
            raise DeviceError(str(exc)) from None
        try:
            if source is not None:
                open_hid(source, wait_for_it=True)
            print("bridge record: teach mode: move the rig by hand (Ctrl-C ends)", flush=True)
            period = None if args.on_button is not None else 1.0 / (args.rate or 10.0)
            recorder.run(period=period, duration=args.duration, stop=stop, pressed=pressed)
        finally:
            recorder.finish()
            if source is not None:
                source.close()
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
