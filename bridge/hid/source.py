"""The HID input source: a pointing device read through hidapi's Linux ``hidraw`` backend.

The daemon loop talks to an :class:`InputSource`:

- ``open()`` finds the device the selector names, opens it and parses its report descriptor;
- ``wait(timeout)`` returns as soon as a report is queued (or after ``timeout`` s): the read blocks in
  the kernel (``poll`` inside hidapi), no fixed sleep, so a report is available to the loop within
  microseconds of its arrival;
- ``drain()`` reads every queued report without blocking and returns one :class:`InputBatch`: the
  summed motion (a reader that takes only one report per tick lags by seconds: hidraw queues 64), the
  button state after the last report, and the button edges within the batch, so a click (press and
  release between two ticks) is not lost;
- ``close()``.

Kinds: a mouse or pointer collection delivers summed relative motion (``dx``, ``dy``, ``wheel``,
``hwheel``) and decoded :class:`PointerEvent` s; a multi-axis controller (SpaceMouse), joystick or game
pad (:class:`~bridge.hid.kind.DeviceKind`) delivers its absolute-axis state instead: ``axes``, the
deflection of every axis after the batch (a report changes only the axes it carries; an axis keeps its
last value until a report carries it again), the ``hat`` direction, and the buttons as for a pointer.

Unplug: a read error closes the device and the batch says ``lost``; ``drain()`` then rescans (by the
selector, never the old path: the hidraw node number changes on replug) with exponential backoff on
the injected clock, reopens, and the batch that brings it back says ``resumed``. Buttons held when the
device went away are reported released, and an axis device's axes are centred (``axes`` all 0.0, the
hat centred) in the batch that says ``lost``.

Permissions: a node that exists but cannot be opened raises :class:`HidPermissionError`, whose
message names the node and gives the udev rule that fixes it.

hidapi: use ``import hidraw`` on Linux. The wheel's ``import hid`` is the libusb backend: it detaches
the kernel driver (the desktop loses the mouse) and cannot reach Bluetooth devices.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from bridge.clock import Clock, SystemClock
from bridge.errors import DeviceError
from bridge.hid.axes import HAT_CENTRED
from bridge.hid.axis_decode import AxisEvent, AxisState, OutsideCollectionError, decode_axes
from bridge.hid.axis_layout import AxisLayout
from bridge.hid.decode import NotPointerReportError, PointerEvent, ReportError, decode
from bridge.hid.descriptor import DescriptorError
from bridge.hid.input_layout import InputLayout, parse_input_layout
from bridge.hid.kind import DeviceKind
from bridge.hid.layout import PointerLayout
from bridge.hid.select import DEFAULT_SELECTOR, DeviceInfo, Selector, devices_from_enumerate, select_devices
from bridge.hid.udev import permission_hint

log = logging.getLogger(__name__)

#: Bytes asked for per read; hidraw returns one report per read, truncated to this.
READ_SIZE = 4096
#: Upper bound on reports read by one drain (a device can fill its queue faster than we empty it).
MAX_REPORTS_PER_DRAIN = 4096


class HidDevice(Protocol):
    """The methods of ``hidraw.device()`` the source uses."""

    def open_path(self, path: bytes) -> None: ...

    def set_nonblocking(self, v: int) -> Any: ...

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]: ...

    def get_report_descriptor(self) -> list[int]: ...

    def close(self) -> None: ...


class HidBackend(Protocol):
    """The functions of the ``hidraw`` module the source uses (the module itself, or a fake)."""

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, Any]]: ...

    def device(self) -> HidDevice: ...


def default_backend() -> HidBackend:
    """cython-hidapi's hidraw backend (Linux)."""
    import hidraw

    backend: HidBackend = hidraw
    return backend


class HidSourceError(DeviceError):
    """The device cannot be used; the message says which device and why."""


class DeviceNotFoundError(HidSourceError):
    """No HID device matches the selector."""


class HidPermissionError(HidSourceError):
    """The node exists but cannot be opened; the message includes the udev rule."""

    def __init__(self, device: DeviceInfo) -> None:
        self.device = device
        super().__init__(
            permission_hint(device.path_str, device.vendor_id, device.product_id, device.is_bluetooth)
        )


class DeviceOpenError(HidSourceError):
    """A matching device exists but could not be opened (for a reason other than permissions)."""


@dataclass(frozen=True, slots=True)
class TimedReport:
    """One report as read (report ID first when the device numbers its reports), with its read time."""

    t: float
    data: bytes


@dataclass(frozen=True, slots=True)
class InputBatch:
    """What one ``drain()`` collected.

    ``buttons`` is the state after the last report (bit n-1 = Button n); ``pressed``/``released``
    have a bit for every button that went down/up at least once during the batch (a click inside one
    batch sets both). ``lost``: the device went away during this batch; ``resumed``: it came back.
    ``connected`` is the state at the end of the batch. ``t_first``/``t_last``: read times of the first
    and last decoded report (``None`` when there was none). ``events``: each decoded pointer report,
    ``event_times`` its read time. ``raw``: every report read (pointer or not), when the source
    keeps them (``keep_raw=True``), for recording.

    Axis devices (``kind`` multi-axis, joystick or gamepad; ``dx``/``dy``/``wheel``/``hwheel`` stay 0
    and ``events`` empty): ``axes`` is the deflection, in [-1, 1] with raw HID signs, of every axis of
    the device after the batch, by name (``x`` ``y`` ``z`` ``rx`` ``ry`` ``rz`` ``slider`` ...; see
    :mod:`bridge.hid.axis_layout`), a new dict each batch; all 0.0 in the batch that says ``lost`` and
    while disconnected. ``None`` for a pointer device, and before any device was opened. ``hat``: the
    hat direction after the batch (0 centred, 1 up, 2 up-right, ... 8 up-left; ``None`` without a
    hat); ``hat_changes``: every direction
    the hat took during the batch, in order (a tap inside one batch is seen). ``axis_events``: each
    decoded report with the axes it carried, ``axis_event_times`` their read times.
    """

    dx: int = 0
    dy: int = 0
    wheel: int = 0
    hwheel: int = 0
    buttons: int = 0
    pressed: int = 0
    released: int = 0
    reports: int = 0
    ignored: int = 0
    connected: bool = True
    lost: bool = False
    resumed: bool = False
    t_first: float | None = None
    t_last: float | None = None
    events: tuple[PointerEvent, ...] = ()
    event_times: tuple[float, ...] = ()
    raw: tuple[TimedReport, ...] = ()
    kind: DeviceKind | None = None
    axes: dict[str, float] | None = None
    hat: int | None = None
    hat_changes: tuple[int, ...] = ()
    axis_events: tuple[AxisEvent, ...] = ()
    axis_event_times: tuple[float, ...] = ()

    @property
    def moved(self) -> bool:
        return bool(self.dx or self.dy or self.wheel or self.hwheel)


class InputSource(Protocol):
    """What the daemon loop needs from an input device (the hidraw source or a simulated twin)."""

    @property
    def connected(self) -> bool: ...

    @property
    def device(self) -> DeviceInfo | None:
        """The device open now (``None`` while disconnected)."""
        ...

    @property
    def kind(self) -> DeviceKind | None: ...

    @property
    def clock(self) -> Clock:
        """The clock the read times are on."""
        ...

    def open(self) -> None: ...

    def wait(self, timeout: float) -> bool: ...

    def drain(self) -> InputBatch: ...

    def close(self) -> None: ...


@dataclass
class Backoff:
    """Rescan delays: ``initial``, then times ``factor`` each failure, capped at ``maximum`` (seconds)."""

    initial: float = 0.1
    factor: float = 2.0
    maximum: float = 2.0
    _next: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        if not (self.initial > 0 and self.factor >= 1 and self.maximum >= self.initial):
            raise ValueError("backoff needs initial > 0, factor >= 1, maximum >= initial")
        self._next = self.initial

    def next_delay(self) -> float:
        delay = self._next
        self._next = min(self._next * self.factor, self.maximum)
        return delay

    def reset(self) -> None:
        self._next = self.initial


def _default_access(path: bytes) -> bool:
    return os.access(path, os.R_OK | os.W_OK)


def _default_exists(path: bytes) -> bool:
    return os.path.exists(path)


class _Accumulator:
    """Sums one batch."""

    __slots__ = ("axis_event_times", "axis_events", "buttons", "dx", "dy", "event_times", "events",
                 "hat_changes", "hwheel", "ignored", "pressed", "released", "reports", "t_first", "t_last",
                 "wheel")  # fmt: skip

    def __init__(self, buttons: int) -> None:
        self.dx = self.dy = self.wheel = self.hwheel = 0
        self.buttons = buttons
        self.pressed = self.released = 0
        self.reports = self.ignored = 0
        self.t_first: float | None = None
        self.t_last: float | None = None
        self.events: list[PointerEvent] = []
        self.event_times: list[float] = []
        self.axis_events: list[AxisEvent] = []
        self.axis_event_times: list[float] = []
        self.hat_changes: list[int] = []

    def add(self, ev: PointerEvent, t: float, button_mask: int = -1) -> None:
        """Add one event; only the buttons in ``button_mask`` (those its report carries) change."""
        self.dx += ev.dx
        self.dy += ev.dy
        self.wheel += ev.wheel
        self.hwheel += ev.hwheel
        self._buttons(ev.buttons, button_mask)
        self._count(t)
        self.events.append(ev)
        self.event_times.append(t)

    def add_axes(self, ev: AxisEvent, t: float) -> None:
        """Add one axis-device event (its buttons, count and time; the axis state is the source's)."""
        self._buttons(ev.buttons, ev.button_mask)
        self._count(t)
        self.axis_events.append(ev)
        self.axis_event_times.append(t)

    def _buttons(self, buttons: int, button_mask: int) -> None:
        new = (self.buttons & ~button_mask) | (buttons & button_mask)
        changed = new ^ self.buttons
        if changed:
            self.pressed |= changed & new
            self.released |= changed & self.buttons
            self.buttons = new

    def _count(self, t: float) -> None:
        self.reports += 1
        if self.t_first is None:
            self.t_first = t
        self.t_last = t

    def release_all(self) -> None:
        self.released |= self.buttons
        self.buttons = 0


class HidrawSource:
    """An :class:`InputSource` on hidapi's ``hidraw`` backend (or anything with its interface)."""

    def __init__(
        self,
        selector: Selector = DEFAULT_SELECTOR,
        backend: HidBackend | None = None,
        clock: Clock | None = None,
        *,
        backoff: Backoff | None = None,
        access: Callable[[bytes], bool] | None = None,
        exists: Callable[[bytes], bool] | None = None,
        layout_for: Callable[[bytes, DeviceInfo], InputLayout] | None = None,
        keep_raw: bool = False,
        stream_reads: bool | None = None,
    ) -> None:
        self.selector = selector
        self._backend = backend if backend is not None else default_backend()
        self._clock: Clock = clock if clock is not None else SystemClock()
        self._backoff = backoff if backoff is not None else Backoff()
        self._access = access if access is not None else _default_access
        self._exists = exists if exists is not None else _default_exists
        self._layout_for = layout_for if layout_for is not None else _parse_layout
        self._keep_raw = keep_raw
        # Real hidraw returns one report per read. umockdev's scripted node is a byte stream (reports
        # queued before a read come back concatenated): split reads only there, never on a real device,
        # whose longer-than-described reports must not be mistaken for two.
        self._stream_reads = stream_reads if stream_reads is not None else "UMOCKDEV_DIR" in os.environ
        self._warned_length: set[int | None] = set()  # report IDs whose length was logged
        self._absolute_last: dict[str, int] = {}
        self._dev: HidDevice | None = None
        self._info: DeviceInfo | None = None
        self._layout: PointerLayout | None = None
        self._axis_layout: AxisLayout | None = None
        self._axis_state: AxisState | None = None
        self._descriptor: bytes = b""
        self._buttons = 0
        self._pending: list[TimedReport] = []
        self._lost_pending = False
        self._opened = False
        self._next_scan = 0.0
        self._warned_permission: set[bytes] = set()
        self.reconnects = 0

    # -- state ----------------------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._dev is not None

    @property
    def clock(self) -> Clock:
        return self._clock

    @property
    def device(self) -> DeviceInfo | None:
        """The device currently open (``None`` while disconnected)."""
        return self._info

    @property
    def layout(self) -> PointerLayout | None:
        """The pointer layout of the device last opened (``None`` for an axis device)."""
        return self._layout

    @property
    def axis_layout(self) -> AxisLayout | None:
        """The axis layout of the device last opened (``None`` for a pointer device)."""
        return self._axis_layout

    @property
    def kind(self) -> DeviceKind | None:
        """The kind of the device last opened (``None`` before one was)."""
        if self._axis_layout is not None:
            return self._axis_layout.kind
        return DeviceKind.POINTER if self._layout is not None else None

    @property
    def axes(self) -> dict[str, float] | None:
        """The axis state now (deflections by axis name), as the last batch left it; ``None`` for a pointer
        device. A device that reports only on change (a joystick held still) keeps its last values."""
        return None if self._axis_state is None else dict(self._axis_state.axes)

    @property
    def hat(self) -> int | None:
        """The hat direction now (0 centred ... 8 up-left), ``None`` without a hat or a pointer device."""
        return None if self._axis_state is None else self._axis_state.hat

    @property
    def descriptor(self) -> bytes:
        """The report descriptor of the device last opened."""
        return self._descriptor

    # -- finding and opening ------------------------------------------------------------------------------
    def candidates(self) -> list[DeviceInfo]:
        """Devices matching the selector now, pointer collections first."""
        found = select_devices(devices_from_enumerate(self._backend.enumerate()), self.selector)
        return sorted(found, key=lambda d: d.preference)

    def _open_device(self, info: DeviceInfo) -> None:
        dev = self._backend.device()
        try:
            dev.open_path(info.path)
        except OSError:
            if self._exists(info.path) and not self._access(info.path):
                raise HidPermissionError(info) from None
            raise DeviceOpenError(f"{info.describe()}: open failed") from None
        try:
            descriptor = bytes(dev.get_report_descriptor())
            layout = self._layout_for(descriptor, info)
            dev.set_nonblocking(1)
        except OSError as exc:
            dev.close()
            raise DeviceOpenError(f"{info.describe()}: cannot read the report descriptor ({exc})") from None
        except (DescriptorError, ValueError) as exc:
            dev.close()
            raise DeviceOpenError(f"{info.describe()}: {exc}") from None
        self._dev, self._info, self._descriptor = dev, info, descriptor
        if isinstance(layout, AxisLayout):
            self._layout, self._axis_layout, self._axis_state = None, layout, AxisState(layout)
        else:
            self._layout, self._axis_layout, self._axis_state = layout, None, None
        self._absolute_last.clear()
        self._backoff.reset()
        log.info("reading %s", info.describe())

    def open(self) -> None:
        """Open the first device the selector matches; raises :class:`HidSourceError` subclasses."""
        if self._dev is not None:
            return
        found = self.candidates()
        if not found:
            raise DeviceNotFoundError(
                f"no HID device matches {self.selector} ('bridge devices' lists the connected ones)"
            )
        if len(found) > 1:
            log.info("%d devices match %s; using %s", len(found), self.selector, found[0].describe())
        self._open_device(found[0])
        self._opened = True

    def open_later(self) -> None:
        """Like :meth:`open`, but a device that is not there yet is waited for: ``wait``/``drain``
        scan for it with the backoff, and the batch that finds it says ``resumed``."""
        try:
            self.open()
        except DeviceNotFoundError:
            self._opened = True
            self._next_scan = self._clock.monotonic() + self._backoff.next_delay()
            log.warning("no HID device matches %s yet; waiting for it", self.selector)

    def close(self) -> None:
        if self._dev is not None:
            self._dev.close()
        self._dev = None
        self._info = None
        self._pending.clear()
        self._lost_pending = False
        self._buttons = 0
        if self._axis_state is not None:
            self._axis_state.reset()
        self._opened = False

    def _drop_device(self, now: float, why: str) -> None:
        info = self._info
        if self._dev is not None:
            with contextlib.suppress(OSError):
                self._dev.close()
        self._dev = None
        self._info = None
        self._lost_pending = True
        self._next_scan = now + self._backoff.next_delay()
        log.warning(
            "input lost: %s (%s); rescanning for %s", info.describe() if info else "?", why, self.selector
        )

    def _rescan(self, now: float) -> bool:
        for info in self.candidates():
            try:
                self._open_device(info)
            except HidPermissionError as exc:
                if info.path not in self._warned_permission:
                    self._warned_permission.add(info.path)
                    log.error("%s", exc)
                continue
            except DeviceOpenError as exc:
                log.debug("rescan: %s", exc)
                continue
            self.reconnects += 1
            log.warning("input resumed: %s", info.describe())
            return True
        self._next_scan = now + self._backoff.next_delay()
        return False

    # -- reading --------------------------------------------------------------------------------------
    def wait(self, timeout: float) -> bool:
        """Block until a report is queued (True) or ``timeout`` seconds pass (False).

        While disconnected, sleeps on the clock until the next rescan is due (at most ``timeout``) and
        returns True when it is, so the caller's ``drain()`` rescans.
        """
        if self._pending or self._lost_pending:
            return True
        dev = self._dev
        if dev is None:
            if not self._opened:
                return False
            now = self._clock.monotonic()
            delay = min(timeout, self._next_scan - now)
            if delay > 0:
                self._clock.sleep(delay)
            return self._clock.monotonic() >= self._next_scan
        timeout_ms = math.ceil(timeout * 1000.0) if timeout > 0 else 0
        try:
            data = dev.read(READ_SIZE, timeout_ms) if timeout_ms > 0 else dev.read(READ_SIZE)
        except OSError as exc:
            self._drop_device(self._clock.monotonic(), str(exc))
            return True
        if not data:
            return False
        self._pending.append(TimedReport(self._clock.monotonic(), bytes(data)))
        return True

    def drain(self) -> InputBatch:
        """Every queued report, summed; rescans when the device is gone and a rescan is due."""
        acc = _Accumulator(self._buttons)
        raw: list[TimedReport] = []
        lost = self._lost_pending
        resumed = False
        self._lost_pending = False
        for rep in self._pending:  # read by wait() before anything below
            self._take(rep, acc, raw)
        self._pending.clear()
        if lost:
            self._release_all(acc)
        if self._dev is None and self._opened and not lost:
            now = self._clock.monotonic()
            if now >= self._next_scan:
                resumed = self._rescan(now)
        dev = self._dev
        clock = self._clock
        n = 0
        while dev is not None and n < MAX_REPORTS_PER_DRAIN:
            try:
                data = dev.read(READ_SIZE)
            except OSError as exc:
                self._drop_device(clock.monotonic(), str(exc))
                self._lost_pending = False
                lost = True
                self._release_all(acc)
                break
            if not data:
                break
            n += 1
            self._take(TimedReport(clock.monotonic(), bytes(data)), acc, raw)
        self._buttons = acc.buttons
        state = self._axis_state
        return InputBatch(
            dx=acc.dx,
            dy=acc.dy,
            wheel=acc.wheel,
            hwheel=acc.hwheel,
            buttons=acc.buttons,
            pressed=acc.pressed,
            released=acc.released,
            reports=acc.reports,
            ignored=acc.ignored,
            connected=self._dev is not None,
            lost=lost,
            resumed=resumed,
            t_first=acc.t_first,
            t_last=acc.t_last,
            events=tuple(acc.events),
            event_times=tuple(acc.event_times),
            raw=tuple(raw),
            kind=self.kind,
            axes=None if state is None else dict(state.axes),
            hat=None if state is None else state.hat,
            hat_changes=tuple(acc.hat_changes),
            axis_events=tuple(acc.axis_events),
            axis_event_times=tuple(acc.axis_event_times),
        )

    def _release_all(self, acc: _Accumulator) -> None:
        """The device went away: every button released; an axis device's axes and hat centred."""
        acc.release_all()
        state = self._axis_state
        if state is not None:
            if state.hat not in (None, HAT_CENTRED):
                acc.hat_changes.append(HAT_CENTRED)
            state.reset()

    def _take(self, rep: TimedReport, acc: _Accumulator, raw: list[TimedReport]) -> None:
        if self._axis_layout is not None:
            self._take_axes(rep, acc, raw, self._axis_layout)
            return
        layout = self._layout
        if layout is None:
            return
        chunks = split_reports(layout, rep.data) if self._stream_reads else [rep.data]
        for chunk in chunks:
            if self._keep_raw:
                raw.append(TimedReport(rep.t, chunk))
            try:
                ev = decode(layout, chunk, pad_short=True)
            except NotPointerReportError:
                acc.ignored += 1
                continue
            except ReportError as exc:
                acc.ignored += 1
                log.debug("undecodable report %s: %s", chunk.hex(), exc)
                continue
            rl = layout.reports[ev.report_id]
            if len(chunk) != rl.length and ev.report_id not in self._warned_length:
                self._warned_length.add(ev.report_id)
                log.warning(
                    "%s sends %d-byte reports where its descriptor says %d; decoding the described bytes "
                    "(short reports zero-filled, as Linux does)",
                    self._info.describe() if self._info else "device",
                    len(chunk),
                    rl.length,
                )
            if rl.absolute_axes:
                ev = self._relative(ev, rl.absolute_axes)
            acc.add(ev, rep.t, rl.button_mask)

    def _take_axes(
        self, rep: TimedReport, acc: _Accumulator, raw: list[TimedReport], layout: AxisLayout
    ) -> None:
        state = self._axis_state
        assert state is not None
        chunks = split_reports(layout, rep.data) if self._stream_reads else [rep.data]
        for chunk in chunks:
            if self._keep_raw:
                raw.append(TimedReport(rep.t, chunk))
            try:
                ev = decode_axes(layout, chunk, pad_short=True)
            except OutsideCollectionError:
                acc.ignored += 1
                continue
            except ReportError as exc:
                acc.ignored += 1
                log.debug("undecodable report %s: %s", chunk.hex(), exc)
                continue
            rl = layout.reports[ev.report_id]
            if len(chunk) != rl.length and ev.report_id not in self._warned_length:
                self._warned_length.add(ev.report_id)
                log.warning(
                    "%s sends %d-byte reports where its descriptor says %d; decoding the described bytes "
                    "(short reports zero-filled, as Linux does)",
                    self._info.describe() if self._info else "device",
                    len(chunk),
                    rl.length,
                )
            hat_before = state.hat
            state.apply(ev)
            if state.hat != hat_before and state.hat is not None:
                acc.hat_changes.append(state.hat)
            acc.add_axes(ev, rep.t)

    def _relative(self, ev: PointerEvent, absolute: tuple[str, ...]) -> PointerEvent:
        """Absolute axes (a tablet-like "mouse") as the change since the previous report: the loop sums
        motion, and summing positions would run away. The first report after an open moves nothing."""
        values = {"x": ev.dx, "y": ev.dy, "wheel": ev.wheel, "hwheel": ev.hwheel}
        for role in absolute:
            last = self._absolute_last.get(role)
            self._absolute_last[role] = values[role]
            values[role] = 0 if last is None else values[role] - last
        return PointerEvent(
            ev.report_id, values["x"], values["y"], values["wheel"], values["hwheel"], ev.buttons
        )


def split_reports(layout: InputLayout, data: bytes) -> list[bytes]:
    """Split one read into reports by the descriptor's report lengths (umockdev only).

    Real hidraw returns exactly one report per read. umockdev's scripted device is a byte stream:
    reports that arrive before the reader reads come back concatenated. A read whose length is that
    of its report (the normal case) is returned as is; so is anything that does not split cleanly.
    """
    if layout.numbered:
        out: list[bytes] = []
        i = 0
        while i < len(data):
            rid = data[i]
            rl = layout.reports.get(rid)
            length = rl.length if rl is not None else layout.other_reports.get(rid)
            if not length or i + length > len(data):
                return [data] if not out else [*out, data[i:]]
            if i == 0 and length == len(data):
                return [data]
            out.append(data[i : i + length])
            i += length
        return out
    length = layout.reports[None].length if None in layout.reports else 0
    if length and len(data) > length and len(data) % length == 0:
        return [data[i : i + length] for i in range(0, len(data), length)]
    return [data]


def _parse_layout(descriptor: bytes, info: DeviceInfo) -> InputLayout:
    """The device's layout by the collection it was selected by: a mouse's pointer layout, or the axis
    layout of a multi-axis controller, joystick or game pad."""
    return parse_input_layout(
        descriptor, vid=info.vendor_id, pid=info.product_id, collection=(info.usage_page, info.usage)
    )
