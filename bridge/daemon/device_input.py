"""The local input device's control events: who it is, an axis device's deflections, its hat as buttons,
and the re-assertion that keeps a joystick held still turning (the deadman's other half).

:class:`DeviceEvents` turns each drained batch into the events the step consumes (the reader thread of
:mod:`bridge.daemon.inputs` calls it, so the loop never does this work):

- ``InputDevice`` when a device was opened (at start and on each resume): the ``[[input.profiles]]``
  that match it apply (``Params.for_device``).
- A pointer device (trackball, mouse): :func:`bridge.daemon.inputs.events_of`, as before.
- A multi-axis controller, joystick or game pad: a ``Motion`` with its buttons and its hat, whose
  direction n (1 up ... 8 up-left) is button ``HAT_BUTTON_BASE + n`` (33-40, ``[hat]`` in the config),
  held while the hat points there; then a ``Deflection``: its axes as one signed deflection per joint
  (:func:`bridge.hid.axes.stick_of`), which the step turns into rates, whatever ``mapping.mode`` says.

The deadman. A rate must stop when its sender dies, but a joystick that reports only on change (the USB
default, HID 1.11 7.2.4: idle rate infinite) is silent while held still, so "no report for T" cannot be
the rule for every device. What this module reports is facts, the step's rule (``mapping.axis_reports``,
``axis_timeout_s``) decides:

- ``t_report``: the read time of the last report; ``t``: when the event was made;
- ``streams``: the device keeps reporting while held still. A multi-axis controller does (3Dconnexion's
  send their axis reports every 8 ms while the cap is off centre), and so does any device once it has
  sent a report identical to its previous one of the same ID in every axis, the hat and the buttons (a
  device that reports only on change never does; the bytes are not compared: a DualShock 4's carry a
  frame counter and motion sensors): from then on, for that VID:PID, its silence while deflected is a
  fault, caught ``axis_timeout_s`` after its last report.
- While a device is connected and deflected, and no report came for :data:`REASSERT_S`, the reader
  re-asserts the state (:meth:`DeviceEvents.reassert`: the same deflections, a new ``t``). That holds a
  change-only device's rates while it is held still, and stops them within ``axis_timeout_s`` should the
  reader itself stall; a streaming device's deadman counts from ``t_report`` and is not extended by it.
- Unplugged, the batch that says ``lost`` carries centred axes (zero rates), then ``InputLost``
  (``policy.input_lost`` applies); nothing is re-asserted while the device is away.

Pure: times come from the caller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

from bridge.config import HAT_BUTTON_BASE
from bridge.control.events import Deflection, Event, InputDevice, InputLost, InputResumed, Motion
from bridge.hid.axes import HAT_CENTRED, stick_of
from bridge.hid.kind import DeviceKind

if TYPE_CHECKING:
    from bridge.hid.select import DeviceInfo
    from bridge.hid.source import InputBatch

__all__ = ["REASSERT_S", "DeviceEvents", "hat_button"]

#: How often the reader re-asserts a silent, connected, deflected device's state (s); well under the
#: smallest ``mapping.axis_timeout_s`` (0.05 s).
REASSERT_S = 0.02

_ZERO = (0.0, 0.0, 0.0)


def hat_button(direction: int | None) -> int:
    """The button mask of a hat direction: direction n (1 up ... 8 up-left) is button 32 + n."""
    if direction is None or direction == HAT_CENTRED:
        return 0
    return 1 << (HAT_BUTTON_BASE + direction - 1)


class DeviceEvents:
    """One input source's batches -> control events (see the module docstring). Not thread-safe: one
    reader calls it."""

    def __init__(self) -> None:
        self._announced = False
        self._kind: DeviceKind | None = None
        self._vid_pid: tuple[int, int] | None = None
        self._streaming: set[tuple[int, int]] = set()  # VID:PIDs seen repeating a report
        self._last: dict[int | None, tuple[object, ...]] = {}  # the last report of each ID, decoded
        self._hat = HAT_CENTRED
        self._stick = _ZERO
        self._t_report = -math.inf
        self._due = math.inf

    # -- what the reader asks -------------------------------------------------------------------------
    def due(self) -> float:
        """When the next re-assertion is due (``inf``: none: at rest, a pointer, or disconnected)."""
        return self._due

    @property
    def streams(self) -> bool:
        """The device keeps reporting while held still (see the module docstring)."""
        if self._kind is DeviceKind.MULTI_AXIS:
            return True
        return self._vid_pid is not None and self._vid_pid in self._streaming

    def opened(self, device: DeviceInfo | None) -> list[Event]:
        """The device the source opened before the reader started (``None``: none yet)."""
        if device is None or self._announced:
            return []
        return [self._announce(device)]

    def batch(self, batch: InputBatch, device: DeviceInfo | None, now: float) -> list[Event]:
        """The events of one drained batch: resumed, the device, its motion/buttons/deflections, lost."""
        from bridge.daemon.inputs import events_of

        if batch.resumed:
            self._last.clear()
        kind = batch.kind
        if kind is None or kind is DeviceKind.POINTER:
            out = events_of(batch)
            if device is not None and (batch.resumed or not self._announced):
                out.insert(1 if batch.resumed else 0, self._announce(device))
            self._due = math.inf
            return out
        out = []
        if batch.resumed:
            out.append(InputResumed())
        if device is not None and (batch.resumed or not self._announced):
            out.append(self._announce(device))
        self._kind = kind
        pressed, released, hat = self._hat_edges(batch.hat_changes, batch.hat, batch.lost)
        if batch.reports or batch.pressed or batch.released or batch.lost or pressed or released:
            out.append(
                Motion(
                    buttons=batch.buttons | hat_button(hat),
                    pressed=batch.pressed | pressed,
                    released=batch.released | released,
                )
            )
        self._watch_repeats(batch)
        if batch.reports or batch.lost:
            axes: Mapping[str, float] = batch.axes or {}
            self._stick = _ZERO if batch.lost else stick_of(kind, axes)
            if batch.t_last is not None:
                self._t_report = batch.t_last
            out.append(Deflection(self._stick, self._t_report, now, self.streams))
        if batch.lost:
            self._stick = _ZERO
            self._last.clear()
            out.append(InputLost())
        deflected = self._stick != _ZERO and batch.connected
        self._due = now + REASSERT_S if deflected else math.inf
        return out

    def reassert(self, now: float) -> list[Event]:
        """The state of a connected, deflected device again, as of ``now`` (no report came since)."""
        if self._stick == _ZERO or self._due == math.inf:
            self._due = math.inf
            return []
        self._due = now + REASSERT_S
        return [Deflection(self._stick, self._t_report, now, self.streams)]

    # -- inside ---------------------------------------------------------------------------------------
    def _announce(self, device: DeviceInfo) -> InputDevice:
        self._announced = True
        self._vid_pid = (device.vendor_id, device.product_id)
        return InputDevice(device.vendor_id, device.product_id, device.usage_page, device.usage)

    def _hat_edges(self, changes: tuple[int, ...], hat: int | None, lost: bool) -> tuple[int, int, int]:
        """The hat's directions entered and left in this batch (as button masks) and where it ends."""
        pressed = released = 0
        prev = self._hat
        for h in changes:
            if h == prev:
                continue
            released |= hat_button(prev)
            pressed |= hat_button(h)
            prev = h
        end = HAT_CENTRED if lost or hat is None else hat
        if end != prev:
            released |= hat_button(prev)
            pressed |= hat_button(end)
        self._hat = end
        return pressed, released, end

    def _watch_repeats(self, batch: InputBatch) -> None:
        """A report identical to the previous one of its ID (axes, hat, buttons) means the device streams."""
        if self._vid_pid is None or self._vid_pid in self._streaming:
            return
        for ev in batch.axis_events:
            content = (tuple(sorted(ev.raw.items())), ev.hat, ev.buttons & ev.button_mask)
            if self._last.get(ev.report_id) == content:
                self._streaming.add(self._vid_pid)
                return
            self._last[ev.report_id] = content
