"""Input reports for a motion step, laid out by hid-tools' descriptor parser.

The encoder uses ``hidtools.hid.ReportDescriptor`` (hid-tools' parser and its ``HidField`` bit
writer), not the bridge's own parser: what the simulated trackball sends is therefore an independent
check of the bridge's decoder.

Which report: the first input report with both X (0x01:0x30) and Y (0x01:0x31), or the one named by
``report_id``. Each usage is written at its first field only; fields that repeat a usage (a Report
Count beyond the Usage Maximum, as on the Logitech c077) and constant (padding) fields stay 0.

Devices that spread one motion over several reports (the Xiaomi MI dongle sends buttons and wheels in
report 1, X/Y in report 2): without ``report_id``, the other input reports holding Button-page usages,
Wheel or AC Pan that the X/Y report lacks are companions, and :meth:`ReportEncoder.encode_all` sends
the X/Y report and every companion for each step, as such a device does (so a release is sent too).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hidtools.hid import ReportDescriptor

from firmware_sim.errors import SimInputError

USAGE_X = 0x010030
USAGE_Y = 0x010031
USAGE_WHEEL = 0x010038
USAGE_AC_PAN = 0x0C0238
BUTTON_PAGE = 0x0009


@dataclass(frozen=True)
class MotionStep:
    """One report's worth of motion, in the device's own units (HID: +dx right, +dy down).

    ``buttons``: pressed Button-page usages as a bitmask, bit n-1 = Button n. ``usages``: other usages
    to set, by full 32-bit usage (page << 16 | id), e.g. ``{0xFF000001: 1}`` for a SlimBlade top button.
    """

    dx: int = 0
    dy: int = 0
    wheel: int = 0
    hwheel: int = 0
    buttons: int = 0
    usages: Mapping[int, int] = field(default_factory=dict)


@dataclass(frozen=True)
class _Slot:
    usage: int
    name: str
    logical_min: int
    logical_max: int
    hid_field: Any


class ReportEncoder:
    """Builds the bytes of one input report from a :class:`MotionStep`."""

    def __init__(self, descriptor: bytes, report_id: int | None = None, name: str = "descriptor") -> None:
        try:
            rd = ReportDescriptor.from_bytes(list(descriptor))
        except Exception as exc:  # hid-tools raises bare Exceptions on malformed items
            raise SimInputError(f"{name}: hid-tools cannot parse the descriptor: {exc}") from None
        self.descriptor = bytes(descriptor)
        reports = rd.input_reports
        if report_id is not None:
            key = report_id if report_id in reports else None
            if key is None:
                have = ", ".join(str(k) for k in reports if k >= 0) or "none (unnumbered)"
                raise SimInputError(f"{name}: no input report with ID {report_id} (IDs: {have})")
            found = reports[key]
        else:
            found = None
            for rep in reports.values():
                usages = {f.usage for f in rep.fields}
                if USAGE_X in usages and USAGE_Y in usages:
                    found = rep
                    break
        if found is None:
            raise SimInputError(f"{name}: no input report holds both X and Y (not a pointer)")
        report = found
        self._report = report
        self.report_id: int | None = report.report_ID if report.numbered else None
        self.size: int = int(report.size)
        self._slots = _slots_of(report)
        self.companions: tuple[ReportEncoder, ...] = ()
        if report_id is None:
            companions: list[ReportEncoder] = []
            for rid, rep in reports.items():
                if rep is report or rid < 0:
                    continue
                extra = {u for u in _slots_of(rep) if _is_pointer_usage(u)} - set(self._slots)
                if extra:
                    companions.append(ReportEncoder(descriptor, rid, name))
            self.companions = tuple(companions)

    @property
    def usages(self) -> frozenset[int]:
        """The usages this report can carry."""
        return frozenset(self._slots)

    def logical_range(self, usage: int) -> tuple[int, int] | None:
        """(logical min, logical max) of the usage's field, ``None`` when the report has none."""
        slot = self._slots.get(usage)
        return None if slot is None else (slot.logical_min, slot.logical_max)

    @property
    def button_mask(self) -> int:
        """Bitmask (bit n-1 = Button n) of the Button-page usages this report carries."""
        mask = 0
        for u in self._slots:
            if u >> 16 == BUTTON_PAGE and 1 <= (u & 0xFFFF) <= 64:
                mask |= 1 << ((u & 0xFFFF) - 1)
        return mask

    def values_for(self, step: MotionStep) -> dict[int, int]:
        values: dict[int, int] = {USAGE_X: step.dx, USAGE_Y: step.dy}
        if step.wheel:
            values[USAGE_WHEEL] = step.wheel
        if step.hwheel:
            values[USAGE_AC_PAN] = step.hwheel
        b = step.buttons
        n = 1
        while b:
            if b & 1:
                values[(BUTTON_PAGE << 16) | n] = 1
            b >>= 1
            n += 1
        for usage, v in step.usages.items():
            values[usage] = v
        return values

    def encode_all(self, step: MotionStep, where: str = "step") -> list[bytes]:
        """The reports the device sends for ``step``: the X/Y report, then each companion report."""
        if not self.companions:
            return [self.encode(step, where)]
        values = self.values_for(step)
        reports: list[bytes] = []
        for enc in (self, *self.companions):
            mine = {u: v for u, v in values.items() if u in enc._slots}
            reports.append(enc._encode_values(mine, where))
        for usage, v in values.items():
            if v and not any(usage in enc._slots for enc in (self, *self.companions)):
                raise SimInputError(f"{where}: no input report has a field for usage {_usage_label(usage)}")
        return reports

    def encode(self, step: MotionStep, where: str = "step") -> bytes:
        """The report bytes (report ID first when the device numbers its reports)."""
        return self._encode_values(self.values_for(step), where)

    def _encode_values(self, values: Mapping[int, int], where: str) -> bytes:
        r = [0] * self.size
        if self.report_id is not None:
            r[0] = self.report_id
        for usage, v in values.items():
            slot = self._slots.get(usage)
            if slot is None:
                if v == 0:
                    continue
                raise SimInputError(f"{where}: the report has no field for usage {_usage_label(usage)}")
            if not slot.logical_min <= v <= slot.logical_max:
                raise SimInputError(
                    f"{where}: {slot.name} = {v} is outside the field's logical range "
                    f"{slot.logical_min}..{slot.logical_max}"
                )
            slot.hid_field.fill_values(r, [v] + [0] * (int(slot.hid_field.count) - 1))
        return bytes(r)


def _slots_of(report: Any) -> dict[int, _Slot]:
    slots: dict[int, _Slot] = {}
    for f in report.fields:
        if f.is_const or f.usage in slots:
            continue
        slots[int(f.usage)] = _Slot(
            int(f.usage), str(f.usage_name), int(f.logical_min), int(f.logical_max), f
        )
    return slots


def _is_pointer_usage(usage: int) -> bool:
    return usage in (USAGE_WHEEL, USAGE_AC_PAN) or (usage >> 16 == BUTTON_PAGE and usage & 0xFFFF != 0)


def _usage_label(usage: int) -> str:
    page, uid = usage >> 16, usage & 0xFFFF
    names = {USAGE_X: "X", USAGE_Y: "Y", USAGE_WHEEL: "Wheel", USAGE_AC_PAN: "AC Pan"}
    if usage in names:
        return names[usage]
    if page == BUTTON_PAGE:
        return f"Button {uid}"
    return f"0x{page:04x}:0x{uid:04x}"
