"""Encode a :class:`PointerEvent` into the report bytes a device with this layout would send.

The inverse of :func:`bridge.hid.decode.decode` for values inside the logical ranges: each axis is
clamped to its field's logical range, buttons the report cannot carry are dropped, padding and unused
controls are 0. Used by tests and simulators.
"""

from __future__ import annotations

from .decode import NotPointerReportError, PointerEvent, UnknownReportError
from .layout import AxisPlan, PointerLayout, ReportLayout

__all__ = ["encode"]


def _put(plan: AxisPlan | None, value: int) -> int:
    if plan is None:
        return 0
    value = min(max(value, plan.lo), plan.hi)
    return (value & plan.mask) << plan.shift


def _report_for(layout: PointerLayout, report_id: int | None) -> ReportLayout:
    if report_id is None:
        return layout.primary
    rl = layout.reports.get(report_id)
    if rl is not None:
        return rl
    if report_id in layout.other_reports:
        raise NotPointerReportError(f"report ID 0x{report_id:02x} is not a pointer report")
    if not layout.numbered:
        raise UnknownReportError(f"the descriptor has no report IDs, got report ID 0x{report_id:02x}")
    raise UnknownReportError(f"unknown report ID 0x{report_id:02x}")


def encode(layout: PointerLayout, event: PointerEvent) -> bytes:
    """Report bytes for ``event`` (report ID first when the device has IDs).

    ``event.report_id`` None picks the report carrying X/Y on a device with report IDs.
    """
    rl = _report_for(layout, event.report_id)
    x, y, w, h = rl.axes
    v = _put(x, event.dx) | _put(y, event.dy) | _put(w, event.wheel) | _put(h, event.hwheel)
    buttons = event.buttons
    for shift, mask, out in rl.buttons.runs:
        v |= ((buttons >> out) & mask) << shift
    covered = 0
    for _shift, mask, out in rl.buttons.runs:
        covered |= mask << out
    for shift, _mask, bit in rl.buttons.any_of:
        if buttons & bit and not covered & bit:
            v |= 1 << shift  # lowest bit of a multi-bit or repeated-usage control
            covered |= bit
    if rl.buttons.arrays:
        pending = [
            n
            for n in range(1, buttons.bit_length() + 1)
            if buttons >> (n - 1) & 1 and not covered >> (n - 1) & 1
        ]
        for shift, mask, lmin, lmax, runs in rl.buttons.arrays:
            value = None
            while pending and value is None:
                number = pending.pop(0)
                index = 0
                for first, last in runs:
                    lo, hi = first & 0xFFFF, last & 0xFFFF
                    if lo <= number <= hi:
                        candidate = lmin + index + (number - lo)
                        if candidate <= lmax:
                            value = candidate
                        break
                    index += hi - lo + 1
            if value is None:
                # the "no button" value: Button usage 0 when the range starts there, else out of range
                no_button_usage = bool(runs) and runs[0][0] & 0xFFFF == 0
                value = lmin if no_button_usage else (lmin - 1 if lmin > 0 else lmax + 1)
            v |= (value & mask) << shift
    if rl.report_id is not None:
        v |= rl.report_id
    return v.to_bytes(rl.length, "little")
