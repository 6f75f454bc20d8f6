"""Decode a multi-axis controller's, joystick's or game pad's input reports, and keep its axis state.

:func:`decode_axes` reads one report (bytes as read from hidraw, report ID first when the device has
IDs) with an :class:`~bridge.hid.axis_layout.AxisLayout` into an :class:`AxisEvent`: the raw value and
the deflection of every axis the report CARRIES, its hat direction and buttons. :class:`AxisState`
applies events in order: a report changes only the axes it carries (a SpaceNavigator sends X/Y/Z in
report 1 and Rx/Ry/Rz in report 2), and an axis keeps its last value until a report carries it again.

Signs are the raw HID ones (Usage Tables frames): +X right, +Y toward the user (a stick pushed up or
forward is -Y), +Z down, right-handed rotations. An axis with the Null State flag whose value is outside
its logical range carries no data (it is left out of the event); any other value outside the range is
clamped by the deflection.

Pure code, no I/O.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from .axes import HAT_CENTRED, hat_direction
from .axis_layout import AxisLayout, AxisReportLayout
from .decode import ReportError, ReportLengthError, UnknownReportError, _extra_buttons

__all__ = ["AxisEvent", "AxisState", "OutsideCollectionError", "decode_axes", "find_axis_report"]


class OutsideCollectionError(ReportError):
    """A report the descriptor describes outside the device's multi-axis/joystick/game pad collection."""


@dataclass(frozen=True, slots=True)
class AxisEvent:
    """One decoded report of an axis device.

    ``raw``/``deflections``: by axis name, only the axes this report carries (values as sent, and
    ``(v - c) / h`` clamped to [-1, 1]). ``hat``: the hat direction (0 centred, 1 up ... 8 up-left,
    clockwise) or ``None`` when the report carries no hat. ``buttons``: bit n-1 = Button n pressed,
    among ``button_mask``, the buttons this report carries (0 when it carries none).
    """

    report_id: int | None
    raw: Mapping[str, int]
    deflections: Mapping[str, float]
    hat: int | None
    buttons: int
    button_mask: int


def _ids(ids: Iterable[int | None]) -> str:
    return ", ".join(f"0x{r:02x}" for r in sorted(r for r in ids if r is not None))


def find_axis_report(layout: AxisLayout, report: bytes) -> AxisReportLayout:
    """The :class:`AxisReportLayout` of ``report``, or the precise :class:`ReportError`."""
    n = len(report)
    if layout.numbered:
        if n == 0:
            raise UnknownReportError("empty report (expected a report ID byte first)")
        rid = report[0]
        rl = layout.reports.get(rid)
        if rl is None:
            if rid in layout.other_reports:
                raise OutsideCollectionError(
                    f"report ID 0x{rid:02x} is not a report of the {layout.kind.value} collection "
                    f"(its report IDs: {_ids(layout.reports)})"
                )
            raise UnknownReportError(
                f"unknown report ID 0x{rid:02x} (the descriptor describes input report IDs "
                f"{_ids([*layout.reports, *layout.other_reports])})"
            )
        if n < rl.length:
            raise ReportLengthError(f"report ID 0x{rid:02x} is {rl.length} bytes, got only {n}")
        return rl
    rl = layout.reports[None]
    if n < rl.length:
        why = f"got only {n}" if n else "empty report"
        why = f"report is {rl.length} bytes, {why}" if n else f"{why} (the report is {rl.length} bytes)"
        raise ReportLengthError(why)
    return rl


def decode_axes(layout: AxisLayout, report: bytes, *, pad_short: bool = False) -> AxisEvent:
    """Decode one input report; lengths as :func:`bridge.hid.decode.decode` (longer: the described bytes
    are used; shorter: :class:`ReportLengthError` unless ``pad_short``, which zero-fills as Linux does).

    Raises :class:`UnknownReportError`, :class:`ReportLengthError` or :class:`OutsideCollectionError`.
    """
    rl = layout.reports.get(report[0] if layout.numbered and report else None)
    if rl is None or (len(report) < rl.length and not (pad_short and report)):
        find_axis_report(layout, report)  # raises the precise error
        raise AssertionError("unreachable")  # pragma: no cover
    n = len(report)
    if n > rl.length:
        report = report[: rl.length]
    elif n < rl.length:
        report = bytes(report) + bytes(rl.length - n)
    v = int.from_bytes(report, "little")
    raw: dict[str, int] = {}
    deflections: dict[str, float] = {}
    for name, shift, mask, sign, lmin, lmax, null, c, h in rl.axis_plan:
        value = (((v >> shift) & mask) ^ sign) - sign
        if null and not lmin <= value <= lmax:
            continue  # the Null State: no data for this axis in this report
        raw[name] = value
        d = (value - c) / h
        deflections[name] = 1.0 if d > 1.0 else -1.0 if d < -1.0 else d
    hat: int | None = None
    if rl.hat_plan is not None:
        shift, mask, sign, lmin, positions = rl.hat_plan
        hat = hat_direction((((v >> shift) & mask) ^ sign) - sign, lmin, positions)
    buttons = _extra_buttons(v, rl.buttons) if rl.button_mask else 0
    return AxisEvent(rl.report_id, raw, deflections, hat, buttons, rl.button_mask)


class AxisState:
    """The state of an axis device after the events applied so far.

    ``axes``: deflection by axis name (every axis of the layout; 0.0 until a report carries it);
    ``hat``: the direction (``None`` when the device has no hat); ``buttons``: bit n-1 = Button n.
    """

    __slots__ = ("axes", "buttons", "hat", "layout")

    def __init__(self, layout: AxisLayout) -> None:
        self.layout = layout
        self.axes: dict[str, float] = {}
        self.hat: int | None = None
        self.buttons = 0
        self.reset()

    def reset(self) -> None:
        """Every axis centred, the hat centred, no button pressed (the state after an unplug)."""
        self.axes = dict.fromkeys(self.layout.axis_names, 0.0)
        self.hat = HAT_CENTRED if self.layout.has_hat else None
        self.buttons = 0

    def apply(self, event: AxisEvent) -> None:
        """Take one event: only the axes, hat and buttons it carries change."""
        self.axes.update(event.deflections)
        if event.hat is not None:
            self.hat = event.hat
        m = event.button_mask
        if m:
            self.buttons = (self.buttons & ~m) | (event.buttons & m)
