"""The axis layout of a multi-axis controller, joystick or game pad: where each absolute axis, the hat
switch and the buttons sit in each input report, from the report descriptor alone.

:func:`parse_axis_layout` parses a descriptor, picks the top-level application collection of the kind
(Generic Desktop 0x08 Multi-axis Controller, 0x04 Joystick, 0x05 Game Pad; the first with input
controls, or the one named by ``usage``) and builds, per input report of that collection, an
:class:`AxisReportLayout`:

- **axes** (:class:`AxisField`): the HID Usage Tables' axes, named ``x`` ``y`` ``z`` ``rx`` ``ry``
  ``rz`` ``slider`` ``dial`` ``wheel`` (Generic Desktop 0x30..0x38) and ``rudder`` ``throttle``
  ``accelerator`` ``brake`` ``steering`` (Simulation Controls 0xBA, 0xBB, 0xC4, 0xC5, 0xC8), each with
  its logical range, report ID and bit offset. A usage declared twice in one report names its second
  control ``x2`` (and so on); the same usage in another report is the same axis (each report updates
  it). A multi-axis controller's axes are deflections even when flagged Relative (the SpaceNavigator's
  are); a joystick's or game pad's Relative axes are not deflections and are listed as ignored.
- **hat** (:class:`HatField`): the first Hat Switch (0x39).
- **buttons**: Button-page usages as in the pointer layout (bit n-1 = Button n), including repeated
  usages and Button-page arrays; ``button_mask`` says which buttons the report carries.

Bit offsets count from bit 0 of the report as read from hidraw, report ID byte included (as in
:mod:`bridge.hid.layout`). Pure code, no I/O.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from .descriptor import (
    BUTTON_PAGE,
    GENERIC_DESKTOP_PAGE,
    CollectionType,
    DescriptorError,
    MainField,
    ReportDescriptor,
    ReportKind,
    parse_descriptor,
)
from .kind import COLLECTION_NAMES, KIND_OF_USAGE, DeviceKind
from .layout import ButtonPlan, LayoutField, _button_plan, usage_name

__all__ = [
    "AXIS_NAMES",
    "HAT_SWITCH",
    "AxisField",
    "AxisLayout",
    "AxisReportLayout",
    "HatField",
    "NoAxisCollectionError",
    "axis_usage_name",
    "build_axis_layout",
    "parse_axis_layout",
]

SIMULATION_PAGE = 0x02

#: Absolute-axis usages (32-bit, page << 16 | id) and the names the bridge gives them.
AXIS_NAMES: dict[int, str] = {
    (GENERIC_DESKTOP_PAGE << 16) | 0x30: "x",
    (GENERIC_DESKTOP_PAGE << 16) | 0x31: "y",
    (GENERIC_DESKTOP_PAGE << 16) | 0x32: "z",
    (GENERIC_DESKTOP_PAGE << 16) | 0x33: "rx",
    (GENERIC_DESKTOP_PAGE << 16) | 0x34: "ry",
    (GENERIC_DESKTOP_PAGE << 16) | 0x35: "rz",
    (GENERIC_DESKTOP_PAGE << 16) | 0x36: "slider",
    (GENERIC_DESKTOP_PAGE << 16) | 0x37: "dial",
    (GENERIC_DESKTOP_PAGE << 16) | 0x38: "wheel",
    (SIMULATION_PAGE << 16) | 0xBA: "rudder",
    (SIMULATION_PAGE << 16) | 0xBB: "throttle",
    (SIMULATION_PAGE << 16) | 0xC4: "accelerator",
    (SIMULATION_PAGE << 16) | 0xC5: "brake",
    (SIMULATION_PAGE << 16) | 0xC8: "steering",
}
HAT_SWITCH = (GENERIC_DESKTOP_PAGE << 16) | 0x39

_USAGE_TABLE_NAMES = {
    "x": "X", "y": "Y", "z": "Z", "rx": "Rx", "ry": "Ry", "rz": "Rz", "slider": "Slider", "dial": "Dial",
    "wheel": "Wheel", "rudder": "Rudder", "throttle": "Throttle", "accelerator": "Accelerator",
    "brake": "Brake", "steering": "Steering",
}  # fmt: skip


def axis_usage_name(usage: int) -> str:
    """The HID Usage Tables name of an axis usage (``Rz``, ``Throttle``, ``Hat Switch``), else as
    :func:`bridge.hid.layout.usage_name` (``Button 3``, ``0xff000021``)."""
    if usage in AXIS_NAMES:
        return _USAGE_TABLE_NAMES[AXIS_NAMES[usage]]
    if usage == HAT_SWITCH:
        return "Hat Switch"
    return usage_name(usage)


_NULL_STATE = 0x40  # Input item flag bit 6: values outside the logical range mean "no data"


class NoAxisCollectionError(DescriptorError):
    """The descriptor has no multi-axis, joystick or game pad collection with input controls."""


@dataclass(frozen=True, slots=True)
class AxisField:
    """One absolute axis control in one report.

    ``bit_offset`` counts from bit 0 of the report as read (report ID byte included). ``relative`` is
    what the descriptor declares (a SpaceNavigator says Relative; its values are deflections all the
    same). ``null_state``: the item has the Null State flag, so a value outside the logical range
    carries no data (the axis keeps its value).
    """

    name: str
    usage: int
    report_id: int | None
    bit_offset: int
    size: int
    signed: bool
    logical_min: int
    logical_max: int
    physical_min: int
    physical_max: int
    unit: int
    unit_exponent: int
    relative: bool
    null_state: bool

    @property
    def centre(self) -> float:
        """``(lmin + lmax) / 2``: the value of zero deflection."""
        return (self.logical_min + self.logical_max) / 2.0

    @property
    def half_range(self) -> float:
        """``(lmax - lmin) / 2``: the distance from centre to full deflection."""
        return (self.logical_max - self.logical_min) / 2.0


@dataclass(frozen=True, slots=True)
class HatField:
    """A Hat Switch control: ``positions`` values from ``logical_min`` clockwise from up (north).

    A value outside the logical range (the Null State) is "centred" (no direction), as Linux hid-input
    reads it.
    """

    usage: int
    report_id: int | None
    bit_offset: int
    size: int
    logical_min: int
    logical_max: int
    physical_min: int
    physical_max: int
    unit: int
    null_state: bool

    @property
    def positions(self) -> int:
        return self.logical_max - self.logical_min + 1


# (name, shift, mask, sign, logical_min, logical_max, null_state, centre, half_range)
AxisPlan = tuple[str, int, int, int, int, int, bool, float, float]
# (shift, mask, sign, logical_min, positions)
HatPlan = tuple[int, int, int, int, int]


@dataclass(frozen=True)
class AxisReportLayout:
    """The axes, hat and buttons of one input report of the collection."""

    report_id: int | None
    length: int  # bytes as read from the device, report ID included
    axes: tuple[AxisField, ...]
    hat: HatField | None
    button_fields: tuple[LayoutField, ...]  # role "button", as in the pointer layout
    buttons: ButtonPlan
    button_mask: int  # bit n-1 set for every button n this report carries
    padding: tuple[tuple[int, int], ...]  # (bit_offset, size) of constant bits
    ignored: tuple[tuple[int, int, int], ...]  # (usage, bit_offset, size) of data controls not used
    axis_plan: tuple[AxisPlan, ...]
    hat_plan: HatPlan | None

    @property
    def button_numbers(self) -> tuple[int, ...]:
        """Sorted button numbers this report can carry."""
        m = self.button_mask
        return tuple(n for n in range(1, m.bit_length() + 1) if m >> (n - 1) & 1)

    def axis(self, name: str) -> AxisField | None:
        for a in self.axes:
            if a.name == name:
                return a
        return None


@dataclass(frozen=True)
class AxisLayout:
    """Everything needed to decode a multi-axis controller's, joystick's or game pad's input reports."""

    kind: DeviceKind
    numbered: bool  # reports start with a report ID byte
    application_usage: int  # e.g. 0x00010008 (Multi-axis Controller)
    reports: Mapping[int | None, AxisReportLayout]  # by report ID (None: unnumbered)
    other_reports: Mapping[int, int]  # input reports outside the collection: report ID -> length
    axis_names: tuple[str, ...]  # every axis, in order of first appearance
    descriptor_size: int
    quirks: tuple[str, ...] = ()

    @property
    def has_hat(self) -> bool:
        return any(r.hat is not None for r in self.reports.values())

    @property
    def button_numbers(self) -> tuple[int, ...]:
        mask = 0
        for r in self.reports.values():
            mask |= r.button_mask
        return tuple(n for n in range(1, mask.bit_length() + 1) if mask >> (n - 1) & 1)

    @property
    def max_input_length(self) -> int:
        return max([r.length for r in self.reports.values()] + list(self.other_reports.values()))

    def axis_field(self, name: str) -> AxisField:
        """The first field of axis ``name`` (its range and place, for describing the device)."""
        for r in self.reports.values():
            a = r.axis(name)
            if a is not None:
                return a
        raise KeyError(name)

    @property
    def hat(self) -> HatField | None:
        for r in self.reports.values():
            if r.hat is not None:
                return r.hat
        return None

    def is_axis_report(self, report: bytes) -> bool:
        """True when ``report`` (bytes as read) has the report ID (if any) of a report of the collection."""
        if not self.numbered:
            return True
        return bool(report) and report[0] in self.reports


def axis_applications(rd: ReportDescriptor) -> list[int]:
    """Indices of the top-level multi-axis, joystick and game pad applications that have input controls."""
    inputs = {f.application for f in rd.fields if f.kind is ReportKind.INPUT and not f.is_constant}
    return [
        c.index
        for c in rd.collections
        if c.parent is None
        and c.type == CollectionType.APPLICATION
        and KIND_OF_USAGE.get(c.usage, DeviceKind.POINTER) is not DeviceKind.POINTER
        and c.index in inputs
    ]


def _applications_text(rd: ReportDescriptor) -> str:
    tops = (c for c in rd.collections if c.parent is None and c.type == CollectionType.APPLICATION)
    apps = ", ".join(f"0x{c.usage:08x}" for c in tops)
    return f"; application collections: {apps}" if apps else "; it has no application collection"


def _choose(rd: ReportDescriptor, usage: int | None) -> int:
    found = axis_applications(rd)
    if usage is not None:
        found = [i for i in found if rd.collections[i].usage == usage]
    if found:
        return found[0]
    wanted = (
        f"{COLLECTION_NAMES.get(usage, 'application')} collection (0x{usage:08x})"
        if usage is not None
        else "multi-axis controller (usage page 0x01, usage 0x08), joystick (0x04) or game pad (0x05) "
        "collection"
    )
    raise NoAxisCollectionError(f"no {wanted} with input controls in the descriptor{_applications_text(rd)}")


def _hat(f: MainField, base: int, i: int) -> HatField:
    return HatField(
        usage=HAT_SWITCH,
        report_id=f.report_id,
        bit_offset=base + i * f.size,
        size=f.size,
        logical_min=f.logical_min,
        logical_max=f.logical_max,
        physical_min=f.physical_min,
        physical_max=f.physical_max,
        unit=f.unit,
        null_state=bool(f.flags & _NULL_STATE),
    )


def _report(
    rd: ReportDescriptor, kind: DeviceKind, rid: int | None, fields: list[MainField], id_byte: int
) -> AxisReportLayout:
    axes: list[AxisField] = []
    hat: HatField | None = None
    buttons: list[LayoutField] = []
    arrays: list[tuple[int, int, int, int, tuple[tuple[int, int], ...]]] = []
    padding: list[tuple[int, int]] = []
    ignored: list[tuple[int, int, int]] = []
    occurrences: dict[int, int] = {}  # axis usage -> controls of it declared so far in this report
    seen_buttons: set[int] = set()
    for f in fields:
        base = f.bit_offset + id_byte
        if f.is_constant:
            padding.append((base, f.bit_size))
            continue
        if not f.is_variable:
            if f.usages and all(first >> 16 == BUTTON_PAGE for first, _last in f.usages):
                for i in range(f.count):
                    off = base + i * f.size
                    arrays.append((off, (1 << f.size) - 1, f.logical_min, f.logical_max, f.usages))
                    buttons.append(
                        LayoutField("button", f.usages[0][0], off, f.size, False, f.logical_min,
                                    f.logical_max, f.is_relative, array=True)
                    )  # fmt: skip
            else:
                ignored.append((f.usage_at(0), base, f.bit_size))
            continue
        declared = f.usage_count
        for i in range(f.count):
            u = f.control_usage(i)
            off = base + i * f.size
            name = AXIS_NAMES.get(u)
            if name is not None:
                repeat = bool(declared) and i >= declared  # a control beyond the usages repeats the last one
                deflects = kind is DeviceKind.MULTI_AXIS or not f.is_relative
                usable = f.logical_max > f.logical_min and deflects
                if repeat or not usable:
                    ignored.append((u, off, f.size))
                    continue
                n = occurrences.get(u, 0) + 1
                occurrences[u] = n
                axes.append(
                    AxisField(
                        name=name if n == 1 else f"{name}{n}",
                        usage=u,
                        report_id=f.report_id,
                        bit_offset=off,
                        size=f.size,
                        signed=f.is_signed and f.size > 1,
                        logical_min=f.logical_min,
                        logical_max=f.logical_max,
                        physical_min=f.physical_min,
                        physical_max=f.physical_max,
                        unit=f.unit,
                        unit_exponent=f.unit_exponent,
                        relative=f.is_relative,
                        null_state=bool(f.flags & _NULL_STATE),
                    )
                )
                continue
            first_hat = u == HAT_SWITCH and hat is None and not (declared and i >= declared)
            if first_hat and f.logical_max > f.logical_min:
                hat = _hat(f, base, i)
                continue
            if u >> 16 == BUTTON_PAGE and u & 0xFFFF:
                number = u & 0xFFFF
                alias = number in seen_buttons
                seen_buttons.add(number)
                buttons.append(
                    LayoutField("button", u, off, f.size, False, f.logical_min, f.logical_max, f.is_relative,
                                button=number, alias=alias)
                )  # fmt: skip
                continue
            ignored.append((u, off, f.size))
    ignored = _merge_runs(ignored)
    mask = 0
    for b in buttons:
        if b.button:
            mask |= 1 << (b.button - 1)
    for _shift, _mask, _lmin, _lmax, runs in arrays:
        for first, last in runs:
            for number in range(max(first & 0xFFFF, 1), (last & 0xFFFF) + 1):
                mask |= 1 << (number - 1)
    axis_plan = tuple(
        (a.name, a.bit_offset, (1 << a.size) - 1, (1 << (a.size - 1)) if a.signed else 0, a.logical_min,
         a.logical_max, a.null_state, a.centre, a.half_range)
        for a in axes
    )  # fmt: skip
    hat_plan = (
        None
        if hat is None
        else (
            hat.bit_offset,
            (1 << hat.size) - 1,
            (1 << (hat.size - 1)) if hat.logical_min < 0 and hat.size > 1 else 0,
            hat.logical_min,
            hat.positions,
        )
    )
    buttons.sort(key=lambda b: b.bit_offset)
    return AxisReportLayout(
        report_id=rid,
        length=rd.report_length(ReportKind.INPUT, rid),
        axes=tuple(axes),
        hat=hat,
        button_fields=tuple(buttons),
        buttons=_button_plan(buttons, arrays),
        button_mask=mask,
        padding=tuple(padding),
        ignored=tuple(ignored),
        axis_plan=axis_plan,
        hat_plan=hat_plan,
    )


def _merge_runs(ignored: list[tuple[int, int, int]]) -> list[tuple[int, int, int]]:
    """Adjacent ignored controls of one usage as one entry (the DS4's 54 vendor bytes are one)."""
    out: list[tuple[int, int, int]] = []
    for u, off, size in ignored:
        if out and out[-1][0] == u and out[-1][1] + out[-1][2] == off:
            out[-1] = (u, out[-1][1], out[-1][2] + size)
        else:
            out.append((u, off, size))
    return out


def build_axis_layout(rd: ReportDescriptor, *, usage: int | None = None) -> AxisLayout:
    """The axis layout of a parsed descriptor's first multi-axis/joystick/game pad application (or the
    first one whose usage is ``usage``, 32-bit); :class:`NoAxisCollectionError` when there is none."""
    app = _choose(rd, usage)
    app_usage = rd.collections[app].usage
    kind = KIND_OF_USAGE[app_usage]
    id_byte = 8 if rd.numbered else 0
    fields = [f for f in rd.fields if f.kind is ReportKind.INPUT and f.application == app]
    report_ids: list[int | None] = []
    for f in fields:
        if f.report_id not in report_ids:
            report_ids.append(f.report_id)
    reports = {
        rid: _report(rd, kind, rid, [f for f in fields if f.report_id == rid], id_byte) for rid in report_ids
    }
    names: list[str] = []
    for r in reports.values():
        for a in r.axes:
            if a.name not in names:
                names.append(a.name)
    other = {
        rid: rd.report_length(ReportKind.INPUT, rid)
        for rid in rd.report_ids(ReportKind.INPUT)
        if rid is not None and rid not in reports
    }
    return AxisLayout(
        kind=kind,
        numbered=rd.numbered,
        application_usage=app_usage,
        reports=reports,
        other_reports=other,
        axis_names=tuple(names),
        descriptor_size=rd.size,
    )


def parse_axis_layout(descriptor: bytes, *, usage: int | None = None) -> AxisLayout:
    """Parse ``descriptor`` and build its axis layout (see :func:`build_axis_layout`).

    Raises :class:`~bridge.hid.descriptor.DescriptorError` (or :class:`NoAxisCollectionError`) with a
    one-line message on a bad descriptor or one without such a collection.
    """
    return build_axis_layout(parse_descriptor(descriptor), usage=usage)
