"""The pointer layout of a HID device: where X, Y, Wheel, AC Pan and the buttons sit in each input report.

:func:`parse_pointer_layout` parses a report descriptor, picks the mouse collections (Generic Desktop
page 0x01, usage 0x02; Pointer 0x01/0x01 applications as fallback) and builds, per input report of those
collections, a :class:`ReportLayout`: one :class:`LayoutField` per control that matters, with its bit
offset in the report as read from hidraw (INCLUDING the report ID byte when the device has report IDs),
size, signedness and logical range. It also finds the Resolution Multiplier feature (Generic Desktop
0x48) and the wheels it applies to, and applies the quirks for the device's VID:PID.

Pointer reports: every input report with controls in the chosen application collections, plus any
report whose controls sit in a Mouse collection nested in another application (Microsoft receivers put
the tilt wheel's AC Pan in a Consumer Control application's Mouse logical collection; Linux feeds it to
the same mouse).

Buttons: Button-page usage ``n`` is button ``n`` (bit ``n - 1`` of :attr:`PointerEvent.buttons`). Only
Button-page usages are buttons. Controls on a vendor page (0xFF00..0xFFFF) are NOT buttons (Linux
hid-input ignores them too) unless a quirk maps them to Button-page numbers, as Linux hid-kensington
does for the SlimBlade's top buttons; they are listed as ignored controls. When a variable item has
more controls than usages, the extra controls repeat the last usage (HID 1.11 6.2.2.8, what Linux and
hid-tools do): they decode into that button, OR-ed. A report only says something about the buttons it
carries: :attr:`ReportLayout.button_mask` (a device may send buttons and motion in different reports).

Each report is also compiled into a small integer plan used by :mod:`bridge.hid.decode` and
:mod:`bridge.hid.encode`: the report is read as one little-endian integer, each axis is
``((v >> shift) & mask ^ sign) - sign`` and buttons are shifted masks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from .descriptor import (
    BUTTON_PAGE,
    CONSUMER_PAGE,
    GENERIC_DESKTOP_PAGE,
    CollectionType,
    DescriptorError,
    ReportDescriptor,
    ReportKind,
    parse_descriptor,
)

__all__ = [
    "AC_PAN",
    "MOUSE_USAGE",
    "POINTER_USAGE",
    "RESOLUTION_MULTIPLIER",
    "USAGE_X",
    "USAGE_Y",
    "WHEEL",
    "AxisPlan",
    "ButtonPlan",
    "DecodePlan",
    "LayoutField",
    "NoPointerCollectionError",
    "PointerLayout",
    "ReportLayout",
    "ResolutionMultiplier",
    "build_pointer_layout",
    "parse_pointer_layout",
    "usage_name",
]

MOUSE_USAGE = (GENERIC_DESKTOP_PAGE << 16) | 0x02
POINTER_USAGE = (GENERIC_DESKTOP_PAGE << 16) | 0x01
USAGE_X = (GENERIC_DESKTOP_PAGE << 16) | 0x30
USAGE_Y = (GENERIC_DESKTOP_PAGE << 16) | 0x31
WHEEL = (GENERIC_DESKTOP_PAGE << 16) | 0x38
RESOLUTION_MULTIPLIER = (GENERIC_DESKTOP_PAGE << 16) | 0x48
AC_PAN = (CONSUMER_PAGE << 16) | 0x238

AXES = ("x", "y", "wheel", "hwheel")
_AXIS_OF_USAGE = {USAGE_X: "x", USAGE_Y: "y", WHEEL: "wheel", AC_PAN: "hwheel"}

_USAGE_NAMES = {
    POINTER_USAGE: "Pointer",
    MOUSE_USAGE: "Mouse",
    USAGE_X: "X",
    USAGE_Y: "Y",
    WHEEL: "Wheel",
    RESOLUTION_MULTIPLIER: "Resolution Multiplier",
    AC_PAN: "AC Pan",
}


def usage_name(usage: int) -> str:
    """Short human name of a 32-bit usage: ``X``, ``AC Pan``, ``Button 3``, ``0xff000001``."""
    if usage in _USAGE_NAMES:
        return _USAGE_NAMES[usage]
    if usage >> 16 == BUTTON_PAGE:
        return f"Button {usage & 0xFFFF}"
    return f"0x{usage:08x}"


class NoPointerCollectionError(DescriptorError):
    """The descriptor has no mouse (or pointer) application collection with input controls."""


@dataclass(frozen=True, slots=True)
class LayoutField:
    """One control of a pointer report.

    ``role`` is ``x``, ``y``, ``wheel``, ``hwheel`` or ``button``. ``usage`` is the 32-bit usage the
    descriptor gives it (for vendor buttons the vendor usage). ``bit_offset`` counts from bit 0 of the
    report as read, report ID byte included. ``button`` is the button number for role ``button``;
    ``alias`` marks a repeated-usage control that only ORs into an earlier button.
    """

    role: str
    usage: int
    bit_offset: int
    size: int
    signed: bool
    logical_min: int
    logical_max: int
    relative: bool
    button: int | None = None
    alias: bool = False
    array: bool = False  # a Button-page array control: its value names a pressed button


@dataclass(frozen=True, slots=True)
class AxisPlan:
    shift: int
    mask: int
    sign: int  # 1 << (size - 1) for signed fields, 0 otherwise
    lo: int
    hi: int


@dataclass(frozen=True, slots=True)
class ButtonPlan:
    """Precomputed button extraction for one report.

    ``runs``: ``(shift, mask, out_shift)``: ``buttons |= ((v >> shift) & mask) << out_shift``.
    ``any_of``: ``(shift, mask, bit)``: ``if (v >> shift) & mask: buttons |= bit`` (repeated usages,
    multi-bit button controls). ``arrays``: ``(shift, mask, logical_min, usage_runs)`` for Button-page
    array controls (value ``v`` in range => button ``usage_at(v - logical_min)``).
    """

    runs: tuple[tuple[int, int, int], ...]
    any_of: tuple[tuple[int, int, int], ...]
    arrays: tuple[tuple[int, int, int, int, tuple[tuple[int, int], ...]], ...]


# (report_id, length, (x_shift, x_mask, x_sign, y_..., wheel_..., hwheel_...), (shift, mask, out) of the
# first button run, the ButtonPlan when there is more than that one run (else None)).
DecodePlan = tuple[
    int | None,
    int,
    tuple[int, int, int, int, int, int, int, int, int, int, int, int],
    tuple[int, int, int],
    ButtonPlan | None,
]


def _decode_plan(
    report_id: int | None, length: int, axes: tuple[AxisPlan | None, ...], buttons: ButtonPlan
) -> DecodePlan:
    flat: list[int] = []
    for a in axes:
        flat.extend((a.shift, a.mask, a.sign) if a is not None else (0, 0, 0))  # mask 0 decodes to 0
    first = buttons.runs[0] if buttons.runs else (0, 0, 0)
    rest = buttons.runs[1:] if buttons.runs else ()
    extra = (
        ButtonPlan(rest, buttons.any_of, buttons.arrays) if rest or buttons.any_of or buttons.arrays else None
    )
    x0, x1, x2, y0, y1, y2, w0, w1, w2, h0, h1, h2 = flat
    return (report_id, length, (x0, x1, x2, y0, y1, y2, w0, w1, w2, h0, h1, h2), first, extra)


@dataclass(frozen=True)
class ReportLayout:
    """Pointer controls of one input report."""

    report_id: int | None
    length: int  # bytes as read from the device, report ID included
    fields: tuple[LayoutField, ...]
    padding: tuple[tuple[int, int], ...]  # (bit_offset, size) of constant bits
    ignored: tuple[tuple[int, int, int], ...]  # (usage, bit_offset, size) of data controls not used
    axes: tuple[AxisPlan | None, AxisPlan | None, AxisPlan | None, AxisPlan | None]  # x, y, wheel, hwheel
    buttons: ButtonPlan
    plan: DecodePlan  # the same, flattened for decode()
    button_mask: int = 0  # bit n-1 set for every button n this report carries
    absolute_axes: tuple[str, ...] = ()  # roles of axes the descriptor declares absolute (not relative)

    def axis(self, role: str) -> LayoutField | None:
        for f in self.fields:
            if f.role == role:
                return f
        return None

    @property
    def button_numbers(self) -> tuple[int, ...]:
        """Sorted button numbers this report can carry (array controls: every usage in their range)."""
        nums: set[int] = set()
        for f in self.fields:
            if f.role == "button" and f.button is not None:
                nums.add(f.button)
        for _shift, _mask, _lmin, _lmax, runs in self.buttons.arrays:
            for first, last in runs:
                nums.update(range(first & 0xFFFF, (last & 0xFFFF) + 1))
        nums.discard(0)
        return tuple(sorted(nums))


@dataclass(frozen=True)
class ResolutionMultiplier:
    """A Resolution Multiplier control (Generic Desktop 0x48) in a feature report.

    ``applies_to`` names the wheels (``wheel``/``hwheel``) in its logical collection. Linux sets it to
    ``logical_max`` when the device connects, so hidraw wheel counts are then multiplied by
    :attr:`max_multiplier` per detent.
    """

    report_id: int | None
    bit_offset: int  # in the feature report as read, report ID byte included
    size: int
    logical_min: int
    logical_max: int
    physical_min: int
    physical_max: int
    report_length: int
    applies_to: tuple[str, ...]

    def multiplier(self, value: int) -> int:
        """The effective multiplier for a raw control value (at least 1, as the Linux HID core does)."""
        span = self.logical_max - self.logical_min
        if span == 0:
            return 1
        m = self.physical_min + (value - self.logical_min) * (self.physical_max - self.physical_min) // span
        return m if 1 <= m <= 255 else 1

    @property
    def max_multiplier(self) -> int:
        return self.multiplier(self.logical_max)

    def value_in(self, feature_report: bytes) -> int:
        """The raw control value in a feature report read with ``get_feature_report``."""
        if len(feature_report) < self.report_length:
            raise ValueError(
                f"feature report is {len(feature_report)} bytes, the multiplier's is {self.report_length}"
            )
        v = int.from_bytes(feature_report, "little")
        raw = (v >> self.bit_offset) & ((1 << self.size) - 1)
        if self.logical_min < 0 and raw >> (self.size - 1):
            raw -= 1 << self.size
        return raw


@dataclass(frozen=True)
class PointerLayout:
    """Everything needed to decode a pointer device's input reports."""

    numbered: bool  # reports start with a report ID byte
    application_usage: int  # usage of the chosen application collection (0x00010002 = Mouse)
    reports: Mapping[int | None, ReportLayout]  # pointer input reports, by report ID (None: unnumbered)
    other_reports: Mapping[int, int]  # input reports outside the pointer collection: report ID -> length
    resolution_multipliers: tuple[ResolutionMultiplier, ...]
    wheel_multiplier: int  # counts per detent once Linux has set every multiplier to its maximum
    hwheel_multiplier: int
    quirks: tuple[str, ...]  # names of the quirks applied
    descriptor_size: int
    plans: Mapping[int | None, DecodePlan]  # ReportLayout.plan by report ID, for decode()

    @property
    def primary(self) -> ReportLayout:
        """The pointer report carrying X/Y (the first such report)."""
        for r in self.reports.values():
            if r.axes[0] is not None or r.axes[1] is not None:
                return r
        return next(iter(self.reports.values()))

    @property
    def max_input_length(self) -> int:
        lengths = [r.length for r in self.reports.values()] + list(self.other_reports.values())
        return max(lengths)

    def is_pointer_report(self, report: bytes) -> bool:
        """True when ``report`` (bytes as read) has the report ID (if any) of a pointer report."""
        if not self.numbered:
            return True
        return bool(report) and report[0] in self.reports


def _axis_plan(f: LayoutField) -> AxisPlan:
    return AxisPlan(
        shift=f.bit_offset,
        mask=(1 << f.size) - 1,
        sign=(1 << (f.size - 1)) if f.signed else 0,
        lo=f.logical_min,
        hi=f.logical_max,
    )


def _button_plan(
    fields: list[LayoutField], arrays: list[tuple[int, int, int, int, tuple[tuple[int, int], ...]]]
) -> ButtonPlan:
    """Group 1-bit buttons into runs of consecutive bits with consecutive numbers."""
    runs: list[tuple[int, int, int]] = []
    any_of: list[tuple[int, int, int]] = []
    singles = sorted(
        (f for f in fields if f.role == "button" and not f.alias and f.size == 1 and f.button),
        key=lambda f: f.bit_offset,
    )
    start: LayoutField | None = None
    length = 0
    for f in singles:
        assert f.button is not None
        if (
            start is not None
            and start.button is not None
            and f.bit_offset == start.bit_offset + length
            and f.button == start.button + length
        ):
            length += 1
            continue
        if start is not None and start.button is not None:
            runs.append((start.bit_offset, (1 << length) - 1, start.button - 1))
        start, length = f, 1
    if start is not None and start.button is not None:
        runs.append((start.bit_offset, (1 << length) - 1, start.button - 1))
    for f in fields:
        if f.role == "button" and f.button and (f.alias or f.size != 1):
            any_of.append((f.bit_offset, (1 << f.size) - 1, 1 << (f.button - 1)))
    return ButtonPlan(tuple(runs), tuple(any_of), tuple(arrays))


def _multiplier_collection(rd: ReportDescriptor, collection: int | None) -> int | None:
    """The nearest enclosing Logical collection, or the top-level one (Linux ``hid_apply_multiplier``)."""
    idx = collection
    while idx is not None:
        c = rd.collections[idx]
        if c.type == CollectionType.LOGICAL or c.parent is None:
            return idx
        idx = c.parent
    return None


def _nested_mouse_collections(rd: ReportDescriptor, apps: tuple[int, ...]) -> frozenset[int]:
    """Collections inside a Mouse collection that is nested in an application not in ``apps``."""
    out: set[int] = set()
    for c in rd.collections:
        app = rd.application_of(c.index)
        if app in apps:
            continue
        idx: int | None = c.index
        while idx is not None:
            if rd.collections[idx].usage == MOUSE_USAGE and rd.collections[idx].parent is not None:
                out.add(c.index)
                break
            idx = rd.collections[idx].parent
    return frozenset(out)


def _choose_applications(rd: ReportDescriptor) -> tuple[int, ...]:
    """Every Mouse application collection with input controls (else every such Pointer application)."""
    candidates: dict[int, list[int]] = {MOUSE_USAGE: [], POINTER_USAGE: []}
    inputs = {f.application for f in rd.fields if f.kind is ReportKind.INPUT and not f.is_constant}
    for c in rd.collections:
        if c.parent is None and c.type == CollectionType.APPLICATION and c.usage in candidates:
            candidates[c.usage].append(c.index)
    for usage in (MOUSE_USAGE, POINTER_USAGE):
        found = tuple(idx for idx in candidates[usage] if idx in inputs)
        if found:
            return found
    apps = ", ".join(
        f"0x{c.usage:08x}"
        for c in rd.collections
        if c.parent is None and c.type == CollectionType.APPLICATION
    )
    raise NoPointerCollectionError(
        "no mouse collection (usage page 0x01, usage 0x02) with input controls in the descriptor"
        + (f"; application collections: {apps}" if apps else "; it has no application collection")
    )


def build_pointer_layout(
    rd: ReportDescriptor,
    *,
    vendor_buttons: Mapping[int, int] | None = None,
    padding_buttons: int = 0,
    drop_axes: tuple[str, ...] = (),
    quirk_names: tuple[str, ...] = (),
) -> PointerLayout:
    """Build the pointer layout of a parsed descriptor.

    ``vendor_buttons`` maps vendor usages to button numbers (a quirk). ``padding_buttons``: the device
    sends buttons up to this number in the constant bits right after its last Button-page button (ELECOM).
    ``drop_axes`` removes axes the descriptor declares but the device does not have.
    """
    apps = _choose_applications(rd)
    id_byte = 8 if rd.numbered else 0
    mouse_collections = _nested_mouse_collections(rd, apps)
    pointer_fields = [
        f
        for f in rd.fields
        if f.kind is ReportKind.INPUT and (f.application in apps or f.collection in mouse_collections)
    ]
    report_ids: list[int | None] = []
    for f in pointer_fields:
        if f.report_id not in report_ids:
            report_ids.append(f.report_id)

    # Vendor-page controls are buttons only when a quirk maps them (Linux hid-input ignores them).
    vendor_map: dict[int, int] = dict(vendor_buttons or {})

    reports: dict[int | None, ReportLayout] = {}
    for rid in report_ids:
        fields: list[LayoutField] = []
        padding: list[tuple[int, int]] = []
        ignored: list[tuple[int, int, int]] = []
        arrays: list[tuple[int, int, int, int, tuple[tuple[int, int], ...]]] = []
        seen_axes: set[str] = set()
        seen_buttons: set[int] = set()
        for f in (f for f in pointer_fields if f.report_id == rid):
            base = f.bit_offset + id_byte
            if f.is_constant:
                padding.append((base, f.bit_size))
                continue
            if not f.is_variable:
                button_runs = tuple(r for r in f.usages if r[0] >> 16 == BUTTON_PAGE)
                if button_runs and len(button_runs) == len(f.usages):
                    for i in range(f.count):
                        arrays.append(
                            (base + i * f.size, (1 << f.size) - 1, f.logical_min, f.logical_max, f.usages)
                        )
                        fields.append(
                            LayoutField(
                                role="button",
                                usage=f.usages[0][0],
                                bit_offset=base + i * f.size,
                                size=f.size,
                                signed=False,
                                logical_min=f.logical_min,
                                logical_max=f.logical_max,
                                relative=f.is_relative,
                                array=True,
                            )
                        )
                else:
                    ignored.append((f.usage_at(0), base, f.bit_size))
                continue
            for i in range(f.count):
                u = f.control_usage(i)
                off = base + i * f.size
                axis = _AXIS_OF_USAGE.get(u)
                signed = f.is_signed and f.size > 1
                if axis is not None and axis not in drop_axes:
                    if axis in seen_axes:
                        ignored.append((u, off, f.size))
                        continue
                    seen_axes.add(axis)
                    fields.append(
                        LayoutField(axis, u, off, f.size, signed, f.logical_min, f.logical_max, f.is_relative)
                    )
                    continue
                button: int | None = None
                if u >> 16 == BUTTON_PAGE and u & 0xFFFF:
                    button = u & 0xFFFF
                elif u in vendor_map and f.size == 1:
                    button = vendor_map[u]
                if button is None:
                    ignored.append((u, off, f.size))
                    continue
                alias = button in seen_buttons
                seen_buttons.add(button)
                fields.append(
                    LayoutField(
                        role="button",
                        usage=u,
                        bit_offset=off,
                        size=f.size,
                        signed=False,
                        logical_min=f.logical_min,
                        logical_max=f.logical_max,
                        relative=f.is_relative,
                        button=button,
                        alias=alias,
                    )
                )
        if padding_buttons:
            fields, padding = _buttons_from_padding(fields, padding, padding_buttons)
        fields.sort(key=lambda lf: lf.bit_offset)
        by_role = {lf.role: lf for lf in fields if lf.role != "button"}
        axes = tuple(_axis_plan(by_role[a]) if a in by_role else None for a in AXES)
        length = rd.report_length(ReportKind.INPUT, rid)
        button_plan = _button_plan(fields, arrays)
        mask = 0
        for lf in fields:
            if lf.role == "button" and lf.button:
                mask |= 1 << (lf.button - 1)
        for _shift, _mask, _lmin, _lmax, runs in arrays:
            for first, last in runs:
                for number in range(max(first & 0xFFFF, 1), (last & 0xFFFF) + 1):
                    mask |= 1 << (number - 1)
        reports[rid] = ReportLayout(
            report_id=rid,
            length=length,
            fields=tuple(fields),
            padding=tuple(padding),
            ignored=tuple(ignored),
            axes=(axes[0], axes[1], axes[2], axes[3]),
            buttons=button_plan,
            plan=_decode_plan(rid, length, axes, button_plan),
            button_mask=mask,
            absolute_axes=tuple(lf.role for lf in fields if lf.role != "button" and not lf.relative),
        )

    other = {
        rid: rd.report_length(ReportKind.INPUT, rid)
        for rid in rd.report_ids(ReportKind.INPUT)
        if rid is not None and rid not in reports
    }

    multipliers: list[ResolutionMultiplier] = []
    wheel_mult = {"wheel": 1, "hwheel": 1}
    for f in rd.fields:
        if f.kind is not ReportKind.FEATURE or not f.is_variable:
            continue
        if f.application not in apps and f.collection not in mouse_collections:
            continue
        for i in range(f.count):
            if f.control_usage(i) != RESOLUTION_MULTIPLIER:
                continue
            scope = _multiplier_collection(rd, f.collection)
            applies: list[str] = []
            for pf in pointer_fields:
                if scope is None or not rd.is_inside(pf.collection, scope) or not pf.is_variable:
                    continue
                for j in range(pf.count):
                    axis = _AXIS_OF_USAGE.get(pf.control_usage(j))
                    if axis in ("wheel", "hwheel") and axis not in applies and axis not in drop_axes:
                        applies.append(axis)
            rm = ResolutionMultiplier(
                report_id=f.report_id,
                bit_offset=f.bit_offset + id_byte + i * f.size,
                size=f.size,
                logical_min=f.logical_min,
                logical_max=f.logical_max,
                physical_min=f.physical_min,
                physical_max=f.physical_max,
                report_length=rd.report_length(ReportKind.FEATURE, f.report_id),
                applies_to=tuple(applies),
            )
            multipliers.append(rm)
            for axis in applies:
                wheel_mult[axis] = rm.max_multiplier

    return PointerLayout(
        numbered=rd.numbered,
        application_usage=rd.collections[apps[0]].usage,
        reports=reports,
        other_reports=other,
        resolution_multipliers=tuple(multipliers),
        wheel_multiplier=wheel_mult["wheel"],
        hwheel_multiplier=wheel_mult["hwheel"],
        quirks=quirk_names,
        descriptor_size=rd.size,
        plans={rid: r.plan for rid, r in reports.items()},
    )


def _buttons_from_padding(
    fields: list[LayoutField], padding: list[tuple[int, int]], up_to: int
) -> tuple[list[LayoutField], list[tuple[int, int]]]:
    """Turn the constant bits right after the last Button-page button into buttons ``last+1..up_to``."""
    buttons = [
        f
        for f in fields
        if f.role == "button" and f.button is not None and f.usage >> 16 == BUTTON_PAGE and f.size == 1
    ]  # variable buttons only: a 1-bit Button-page array control names no button of its own
    if not buttons:
        return fields, padding
    last = max(buttons, key=lambda f: f.bit_offset)
    end = last.bit_offset + 1
    number = max(f.button or 0 for f in buttons) + 1
    new_padding: list[tuple[int, int]] = []
    out = list(fields)
    for off, size in padding:
        if off != end or number > up_to:
            new_padding.append((off, size))
            continue
        taken = min(size, up_to - number + 1)
        for k in range(taken):
            out.append(
                LayoutField("button", (BUTTON_PAGE << 16) | number, off + k, 1, False, 0, 1, False, number)
            )
            number += 1
        if size > taken:
            new_padding.append((off + taken, size - taken))
    return out, new_padding


def parse_pointer_layout(
    descriptor: bytes, *, vid: int | None = None, pid: int | None = None
) -> PointerLayout:
    """Parse ``descriptor`` and build its pointer layout, applying the quirks known for ``vid:pid``.

    Without ``vid``/``pid`` (a descriptor file), the quirks whose device descriptor is byte-for-byte
    ``descriptor`` apply (see :func:`bridge.hid.quirks.quirks_for`).

    Raises :class:`bridge.hid.descriptor.DescriptorError` (or its subclass
    :class:`NoPointerCollectionError`) with a one-line message on a bad or non-pointer descriptor.
    """
    from .quirks import quirks_for

    rd = parse_descriptor(descriptor)
    vendor: dict[int, int] = {}
    padding_buttons = 0
    drop: tuple[str, ...] = ()
    names: list[str] = []
    for q in quirks_for(vid, pid, descriptor):
        names.append(q.name)
        vendor.update(q.vendor_buttons)
        padding_buttons = max(padding_buttons, q.padding_buttons)
        drop += q.drop_axes
    return build_pointer_layout(
        rd, vendor_buttons=vendor, padding_buttons=padding_buttons, drop_axes=drop, quirk_names=tuple(names)
    )
