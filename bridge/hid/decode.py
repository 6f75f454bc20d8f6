"""Decode raw HID input reports into :class:`PointerEvent` with a layout's precomputed integer plan.

Signs are the raw HID ones, as the device sends them: ``dx > 0`` moves the cursor right, ``dy > 0``
moves it DOWN (the ball rolled toward the user), ``wheel > 0`` is a scroll away from the user (up),
``hwheel > 0`` (AC Pan) is a scroll to the right. Wheel values are raw counts: once Linux has set a
Resolution Multiplier, one detent is :attr:`PointerLayout.wheel_multiplier` counts.

``decode`` reads the report as one little-endian integer and extracts every field with a shift, a mask
and a branch-free sign extension ``(x ^ s) - s`` (``s`` = the field's sign bit, 0 for unsigned fields).
"""

from __future__ import annotations

from dataclasses import dataclass

from bridge.errors import InputError

from .layout import ButtonPlan, PointerLayout, ReportLayout

__all__ = [
    "NotPointerReportError",
    "PointerEvent",
    "ReportError",
    "ReportLengthError",
    "UnknownReportError",
    "button_numbers",
    "decode",
    "find_report",
]


@dataclass(frozen=True, slots=True)
class PointerEvent:
    """One decoded pointer report.

    ``report_id`` is None for devices without report IDs. ``buttons`` has bit ``n - 1`` set when
    Button-page usage ``n`` is pressed (bit 0 = button 1 = primary). Signs are raw HID: ``dy > 0`` is
    the cursor moving down (ball rolled toward the user); ``wheel > 0`` scrolls up; ``hwheel > 0`` right.
    """

    report_id: int | None
    dx: int
    dy: int
    wheel: int
    hwheel: int
    buttons: int


class ReportError(InputError, ValueError):
    """A report the layout does not describe; the message says exactly why."""


class UnknownReportError(ReportError):
    """The report ID is not in the descriptor (or the report is empty)."""


class ReportLengthError(ReportError):
    """The report is shorter than the descriptor says for its report ID."""


class NotPointerReportError(ReportError):
    """The descriptor describes this report, but outside the pointer collection (e.g. HID++)."""


def button_numbers(buttons: int) -> list[int]:
    """Sorted pressed button numbers of a :attr:`PointerEvent.buttons` mask (``0b101`` -> ``[1, 3]``)."""
    out: list[int] = []
    n = 1
    while buttons:
        if buttons & 1:
            out.append(n)
        buttons >>= 1
        n += 1
    return out


def _ids(layout: PointerLayout) -> str:
    return ", ".join(f"0x{rid:02x}" for rid in layout.reports if rid is not None)


def _all_ids(layout: PointerLayout) -> list[int]:
    return [r for r in (*layout.reports, *layout.other_reports) if r is not None]


def find_report(layout: PointerLayout, report: bytes) -> ReportLayout:
    """The :class:`ReportLayout` of ``report``, or the precise :class:`ReportError`."""
    n = len(report)
    if layout.numbered:
        if n == 0:
            raise UnknownReportError("empty report (expected a report ID byte first)")
        rid = report[0]
        rl = layout.reports.get(rid)
        if rl is None:
            if rid in layout.other_reports:
                raise NotPointerReportError(
                    f"report ID 0x{rid:02x} is not a pointer report (pointer report IDs: {_ids(layout)})"
                )
            raise UnknownReportError(
                f"unknown report ID 0x{rid:02x} (the descriptor describes input report IDs "
                f"{', '.join(f'0x{r:02x}' for r in sorted(_all_ids(layout)))})"
            )
        if n < rl.length:
            raise ReportLengthError(f"report ID 0x{rid:02x} is {rl.length} bytes, got only {n}")
        return rl
    rl = layout.reports[None]
    if n < rl.length:
        raise ReportLengthError(
            f"report is {rl.length} bytes, got only {n}"
            if n
            else f"empty report (the report is {rl.length} bytes)"
        )
    return rl


def _extra_buttons(v: int, bp: ButtonPlan) -> int:
    """Buttons beyond the first run: further runs, repeated-usage bits, Button-page arrays."""
    buttons = 0
    for shift, mask, out in bp.runs:
        buttons |= ((v >> shift) & mask) << out
    for shift, mask, bit in bp.any_of:
        if (v >> shift) & mask:
            buttons |= bit
    for shift, mask, lmin, lmax, runs in bp.arrays:
        value = (v >> shift) & mask
        if lmin < 0 and value >> (mask.bit_length() - 1):
            value -= mask + 1
        if lmin <= value <= lmax:
            index = value - lmin
            for first, last in runs:
                span = last - first + 1
                if index < span:
                    number = (first + index) & 0xFFFF
                    if number:
                        buttons |= 1 << (number - 1)
                    break
                index -= span
    return buttons


def decode(layout: PointerLayout, report: bytes, *, pad_short: bool = False) -> PointerEvent:
    """Decode one input report (bytes as read from hidraw, report ID first when the device has IDs).

    Lengths follow the Linux HID core (``hid_report_raw_event``): bytes beyond the length the
    descriptor gives the report are ignored (hidraw passes on whatever the device sent, and some
    devices pad their reports); a SHORTER report is a :class:`ReportLengthError`, unless ``pad_short``,
    which zero-fills the missing bytes as the kernel does before decoding (the live source uses it).

    Raises :class:`UnknownReportError`, :class:`ReportLengthError` or :class:`NotPointerReportError`.
    """
    plan = layout.plans.get(report[0] if layout.numbered and report else None)
    if plan is None:
        find_report(layout, report)  # raises the precise error
        raise AssertionError("unreachable")  # pragma: no cover
    n = len(report)
    if n != plan[1]:
        if n > plan[1]:
            report = report[: plan[1]]
        elif pad_short and n:
            report = bytes(report) + bytes(plan[1] - n)
        else:
            find_report(layout, report)  # raises the precise error
            raise AssertionError("unreachable")  # pragma: no cover
    v = int.from_bytes(report, "little")
    xs, xm, xg, ys, ym, yg, ws, wm, wg, hs, hm, hg = plan[2]
    bs, bm, bo = plan[3]
    buttons = ((v >> bs) & bm) << bo
    if plan[4] is not None:
        buttons |= _extra_buttons(v, plan[4])
    return PointerEvent(
        plan[0],
        (((v >> xs) & xm) ^ xg) - xg,
        (((v >> ys) & ym) ^ yg) - yg,
        (((v >> ws) & wm) ^ wg) - wg,
        (((v >> hs) & hm) ^ hg) - hg,
        buttons,
    )
