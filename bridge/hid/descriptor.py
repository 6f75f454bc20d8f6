"""HID report descriptor parser (HID 1.11 section 6.2.2): items, global state, collections, fields.

Pure code, no I/O. :func:`parse_descriptor` turns descriptor bytes into a :class:`ReportDescriptor`: the
collection tree and every Input/Output/Feature main item as a :class:`MainField` with its report ID, bit
offset, size, count, flags, usages and logical/physical ranges.

Semantics follow the Linux HID core (``drivers/hid/hid-core.c``), which is what real devices are tested
against:

- Short items (1, 2 or 4 data bytes) and long items (prefix ``0xFE``, skipped: no long item is defined).
  Unknown main item tags (such as trailing ``0x00`` padding) and reserved item types are ignored, as
  Linux does; an unknown global item tag is an error, as in Linux.
- Global items with Push/Pop; the Report ID is a global item and is pushed too.
- Logical/Physical Minimum are signed; the Maximum is signed only when its Minimum is negative
  (``15 00 26 ff 00`` is 0..255, ``15 81 25 7f`` is -127..127).
- A Usage of 1 or 2 data bytes takes the current Usage Page; 4 data bytes carry an extended usage
  (page in the high 16 bits). At the main item, trailing short usages declared before the last Usage Page
  change take that last page (the kernel's ``hid_concatenate_last_usage_page``).
- Usage Minimum/Maximum ranges are kept as runs, never expanded, so a 0..0xFFFF keyboard array costs
  nothing.
- In a descriptor that uses Report IDs, main items declared before the first one belong to report
  ID 0 (their reports start with 0x00), as in Linux; an explicit Report ID 0 is an error.
- Bit offsets are counted per (report type, report ID) over the whole descriptor, so a report whose items
  are spread over several collections gets consecutive offsets. :attr:`MainField.bit_offset` does NOT
  include the report ID byte; :mod:`bridge.hid.layout` adds it.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Iterator
from dataclasses import dataclass, field

from bridge.errors import InputError

__all__ = [
    "BUTTON_PAGE",
    "CONSUMER_PAGE",
    "GENERIC_DESKTOP_PAGE",
    "Collection",
    "CollectionType",
    "DescriptorError",
    "Item",
    "ItemType",
    "MainField",
    "ReportDescriptor",
    "ReportKind",
    "iter_items",
    "parse_descriptor",
]

GENERIC_DESKTOP_PAGE = 0x01
BUTTON_PAGE = 0x09
CONSUMER_PAGE = 0x0C

# Limits from the Linux HID core: it refuses descriptors beyond them, so no real device exceeds them.
MAX_REPORT_SIZE = 256  # bits per control
MAX_REPORT_COUNT = 12288  # HID_MAX_USAGES
MAX_PUSH_DEPTH = 4  # HID_GLOBAL_STACK_SIZE
MAX_COLLECTION_DEPTH = 256


class DescriptorError(InputError, ValueError):
    """The descriptor bytes are malformed; the message names the byte offset of the bad item.

    ``offset`` is that byte offset (None when the problem is not one item); ``reason`` the message
    without the ``byte N:`` prefix.
    """

    def __init__(self, reason: str, offset: int | None = None) -> None:
        super().__init__(f"byte {offset}: {reason}" if offset is not None else reason)
        self.reason = reason
        self.offset = offset


class ItemType(enum.IntEnum):
    MAIN = 0
    GLOBAL = 1
    LOCAL = 2
    RESERVED = 3


class ReportKind(enum.Enum):
    INPUT = "input"
    OUTPUT = "output"
    FEATURE = "feature"


class CollectionType(enum.IntEnum):
    PHYSICAL = 0
    APPLICATION = 1
    LOGICAL = 2
    REPORT = 3
    NAMED_ARRAY = 4
    USAGE_SWITCH = 5
    USAGE_MODIFIER = 6


_MAIN_KIND = {0x8: ReportKind.INPUT, 0x9: ReportKind.OUTPUT, 0xB: ReportKind.FEATURE}


@dataclass(frozen=True, slots=True)
class Item:
    """One descriptor item: ``offset`` of its prefix byte, type, tag and raw data bytes."""

    offset: int
    type: ItemType
    tag: int
    data: bytes

    @property
    def unsigned(self) -> int:
        return int.from_bytes(self.data, "little", signed=False)

    @property
    def signed(self) -> int:
        return int.from_bytes(self.data, "little", signed=True) if self.data else 0


def iter_items(data: bytes) -> Iterator[Item]:
    """Yield the short items of ``data`` in order; long items are skipped; truncation is an error."""
    pos = 0
    n = len(data)
    while pos < n:
        prefix = data[pos]
        if prefix == 0xFE:  # long item: bDataSize, bLongItemTag, data
            if pos + 3 > n:
                raise DescriptorError("truncated long item header", pos)
            size = data[pos + 1]
            if pos + 3 + size > n:
                raise DescriptorError(f"long item needs {size} data bytes, {n - pos - 3} left", pos)
            pos += 3 + size
            continue
        size = (0, 1, 2, 4)[prefix & 0x3]
        if pos + 1 + size > n:
            raise DescriptorError(f"item 0x{prefix:02x} needs {size} data bytes, {n - pos - 1} left", pos)
        yield Item(pos, ItemType((prefix >> 2) & 0x3), prefix >> 4, bytes(data[pos + 1 : pos + 1 + size]))
        pos += 1 + size


@dataclass(frozen=True, slots=True)
class Collection:
    """A Collection item: its index in :attr:`ReportDescriptor.collections`, type, usage and parent."""

    index: int
    type: int
    usage: int  # 32-bit: page << 16 | id (0 when the collection has no usage)
    parent: int | None
    offset: int  # byte offset of the Collection item


@dataclass(frozen=True, slots=True)
class MainField:
    """One Input/Output/Feature main item: ``count`` controls of ``size`` bits each.

    ``usages`` are runs ``(first, last)`` of 32-bit usages in declaration order (a single Usage is a run
    of one). Control ``i`` of a variable item has usage number ``i`` of the concatenated runs, or the
    last one when there are fewer usages than controls (HID 1.11 section 6.2.2.8, as Linux does). For an
    array item, a control holding value ``v`` means usage number ``v - logical_min``.
    """

    kind: ReportKind
    report_id: int | None
    bit_offset: int  # within the report data, excluding the report ID byte
    size: int
    count: int
    flags: int
    usages: tuple[tuple[int, int], ...]
    logical_min: int
    logical_max: int
    physical_min: int
    physical_max: int
    unit: int
    unit_exponent: int
    collection: int | None  # innermost open collection
    application: int | None  # enclosing top-level collection
    offset: int  # byte offset of the main item in the descriptor

    @property
    def is_constant(self) -> bool:
        return bool(self.flags & 0x01)

    @property
    def is_variable(self) -> bool:
        return bool(self.flags & 0x02)

    @property
    def is_relative(self) -> bool:
        return bool(self.flags & 0x04)

    @property
    def is_signed(self) -> bool:
        return self.logical_min < 0

    @property
    def bit_size(self) -> int:
        return self.size * self.count

    @property
    def usage_count(self) -> int:
        return sum(last - first + 1 for first, last in self.usages)

    def usage_at(self, index: int) -> int:
        """The usage number ``index`` of the concatenated runs (the last one past the end; 0 if none)."""
        if not self.usages:
            return 0
        for first, last in self.usages:
            span = last - first + 1
            if index < span:
                return first + index
            index -= span
        return self.usages[-1][1]

    def control_usage(self, i: int) -> int:
        """Usage of control ``i`` of a variable item."""
        return self.usage_at(i)


@dataclass(frozen=True)
class ReportDescriptor:
    """A parsed descriptor: collections and main fields in declaration order."""

    collections: tuple[Collection, ...]
    fields: tuple[MainField, ...]
    numbered: bool  # True when the descriptor declares Report IDs (every report then starts with one)
    size: int  # descriptor length in bytes
    report_bits: dict[tuple[ReportKind, int | None], int] = field(default_factory=dict)

    def report_ids(self, kind: ReportKind) -> list[int | None]:
        """Report IDs of ``kind`` in order of first appearance (``[None]`` when unnumbered)."""
        return [rid for (k, rid) in self.report_bits if k is kind]

    def report_length(self, kind: ReportKind, report_id: int | None) -> int:
        """Bytes of the report as read from the device, including the report ID byte when numbered."""
        bits = self.report_bits[(kind, report_id)]
        return (bits + 7) // 8 + (1 if self.numbered else 0)

    def fields_of(self, kind: ReportKind, report_id: int | None) -> list[MainField]:
        return [f for f in self.fields if f.kind is kind and f.report_id == report_id]

    def application_of(self, collection: int | None) -> int | None:
        """Index of the top-level collection enclosing ``collection``."""
        if collection is None:
            return None
        c = self.collections[collection]
        while c.parent is not None:
            c = self.collections[c.parent]
        return c.index

    def is_inside(self, collection: int | None, ancestor: int) -> bool:
        """True when ``collection`` is ``ancestor`` or nested in it."""
        idx = collection
        while idx is not None:
            if idx == ancestor:
                return True
            idx = self.collections[idx].parent
        return False


@dataclass
class _Globals:
    usage_page: int = 0
    logical_min: int = 0
    logical_max: int = 0
    physical_min: int = 0
    physical_max: int = 0
    unit_exponent: int = 0
    unit: int = 0
    report_size: int = 0
    report_id: int | None = None
    report_count: int = 0

    def copy(self) -> _Globals:
        return _Globals(**{k: getattr(self, k) for k in self.__dataclass_fields__})


@dataclass
class _Usage:
    first: int
    last: int
    extended: bool  # declared with 4 bytes: the page is part of the value


@dataclass
class _Locals:
    usages: list[_Usage] = field(default_factory=list)
    usage_min: int | None = None
    usage_min_extended: bool = False
    delimiter_depth: int = 0
    delimiter_sets: int = 0


def _signed_max(item: Item, minimum: int) -> int:
    return item.signed if minimum < 0 else item.unsigned


def parse_descriptor(data: bytes) -> ReportDescriptor:
    """Parse a report descriptor; raise :class:`DescriptorError` naming the byte offset on bad input."""
    if not data:
        raise DescriptorError("empty descriptor")
    glob = _Globals()
    stack: list[_Globals] = []
    loc = _Locals()
    collections: list[Collection] = []
    open_stack: list[int] = []
    fields: list[MainField] = []
    report_bits: dict[tuple[ReportKind, int | None], int] = {}
    numbered = False
    first_unnumbered_main: int | None = None

    def complete(value: int, item: Item) -> _Usage:
        if len(item.data) == 4:
            return _Usage(value, value, True)
        full = (glob.usage_page << 16) | (value & 0xFFFF)
        return _Usage(full, full, False)

    for item in iter_items(data):
        if item.type is ItemType.MAIN:
            if item.tag in _MAIN_KIND or item.tag == 0xA:
                # Trailing short usages declared before the last Usage Page change take that page.
                page = glob.usage_page
                for u in reversed(loc.usages):
                    if u.extended:
                        continue
                    if (u.first >> 16) == page:
                        break
                    u.first = (page << 16) | (u.first & 0xFFFF)
                    u.last = (page << 16) | (u.last & 0xFFFF)
            if item.tag in _MAIN_KIND:
                kind = _MAIN_KIND[item.tag]
                if glob.report_size > MAX_REPORT_SIZE:
                    raise DescriptorError(
                        f"Report Size {glob.report_size} exceeds {MAX_REPORT_SIZE} bits", item.offset
                    )
                if glob.report_count > MAX_REPORT_COUNT:
                    raise DescriptorError(
                        f"Report Count {glob.report_count} exceeds {MAX_REPORT_COUNT}", item.offset
                    )
                if glob.report_id is None and first_unnumbered_main is None:
                    first_unnumbered_main = item.offset
                key = (kind, glob.report_id)
                start = report_bits.get(key, 0)
                report_bits[key] = start + glob.report_size * glob.report_count
                pmin, pmax = glob.physical_min, glob.physical_max
                if pmin == 0 and pmax == 0:  # HID 1.11 6.2.2.7: physical = logical when both are 0
                    pmin, pmax = glob.logical_min, glob.logical_max
                if glob.report_size and glob.report_count:
                    fields.append(
                        MainField(
                            kind=kind,
                            report_id=glob.report_id,
                            bit_offset=start,
                            size=glob.report_size,
                            count=glob.report_count,
                            flags=item.unsigned,
                            usages=tuple((u.first, u.last) for u in loc.usages),
                            logical_min=glob.logical_min,
                            logical_max=glob.logical_max,
                            physical_min=pmin,
                            physical_max=pmax,
                            unit=glob.unit,
                            unit_exponent=glob.unit_exponent,
                            collection=open_stack[-1] if open_stack else None,
                            application=open_stack[0] if open_stack else None,
                            offset=item.offset,
                        )
                    )
            elif item.tag == 0xA:  # Collection
                if len(open_stack) >= MAX_COLLECTION_DEPTH:
                    raise DescriptorError("collections nested too deep", item.offset)
                usage = loc.usages[0].first if loc.usages else 0
                idx = len(collections)
                collections.append(
                    Collection(idx, item.unsigned, usage, open_stack[-1] if open_stack else None, item.offset)
                )
                open_stack.append(idx)
            elif item.tag == 0xC:  # End Collection
                if not open_stack:
                    raise DescriptorError("End Collection without an open Collection", item.offset)
                open_stack.pop()
            else:
                pass  # unknown main item (e.g. trailing 0x00 padding): ignored, as Linux does
            loc = _Locals()
        elif item.type is ItemType.GLOBAL:
            tag = item.tag
            if tag == 0x0:
                glob.usage_page = item.unsigned & 0xFFFF
            elif tag == 0x1:
                glob.logical_min = item.signed
            elif tag == 0x2:
                glob.logical_max = _signed_max(item, glob.logical_min)
            elif tag == 0x3:
                glob.physical_min = item.signed
            elif tag == 0x4:
                glob.physical_max = _signed_max(item, glob.physical_min)
            elif tag == 0x5:
                raw = item.unsigned
                glob.unit_exponent = raw - 16 if 8 <= raw < 16 else (raw if raw < 16 else item.signed)
            elif tag == 0x6:
                glob.unit = item.unsigned
            elif tag == 0x7:
                glob.report_size = item.unsigned
            elif tag == 0x8:
                rid = item.unsigned
                if rid == 0 or rid > 0xFF:
                    raise DescriptorError(f"Report ID {rid} is invalid (must be 1..255)", item.offset)
                glob.report_id = rid
                numbered = True
            elif tag == 0x9:
                glob.report_count = item.unsigned
            elif tag == 0xA:
                if len(stack) >= MAX_PUSH_DEPTH:
                    raise DescriptorError(f"Push nested deeper than {MAX_PUSH_DEPTH}", item.offset)
                stack.append(glob.copy())
            elif tag == 0xB:
                if not stack:
                    raise DescriptorError("Pop without Push", item.offset)
                glob = stack.pop()
            else:
                raise DescriptorError(f"unknown global item tag 0x{item.tag:x}", item.offset)
        elif item.type is ItemType.LOCAL:
            tag = item.tag
            if tag == 0xA:  # Delimiter: keep only the first usage set of each delimited group
                if item.unsigned == 1:
                    if loc.delimiter_depth:
                        raise DescriptorError("nested Delimiter", item.offset)  # as Linux refuses it
                    loc.delimiter_depth += 1
                    loc.delimiter_sets += 1
                elif item.unsigned == 0:
                    if loc.delimiter_depth == 0:
                        raise DescriptorError("close Delimiter without an open one", item.offset)
                    loc.delimiter_depth -= 1
                continue
            if loc.delimiter_depth and loc.delimiter_sets > 1 and tag in (0x0, 0x1, 0x2):
                continue
            if tag == 0x0:
                loc.usages.append(complete(item.unsigned, item))
            elif tag == 0x1:
                u = complete(item.unsigned, item)
                loc.usage_min, loc.usage_min_extended = u.first, u.extended
            elif tag == 0x2:
                if loc.usage_min is None:  # Linux starts the range at 0 (its local state is zeroed)
                    loc.usage_min, loc.usage_min_extended = glob.usage_page << 16, False
                hi = item.unsigned
                if len(item.data) < 4:
                    hi = (loc.usage_min & 0xFFFF0000) | (hi & 0xFFFF)
                if hi >= loc.usage_min:  # a Maximum below the Minimum adds no usage, as in Linux
                    loc.usages.append(_Usage(loc.usage_min, hi, loc.usage_min_extended))
                loc.usage_min = None
            # designator/string items carry nothing a pointer needs
        else:
            pass  # reserved item type: ignored, as Linux does (hid_parser_reserved)

    if open_stack:
        c = collections[open_stack[-1]]
        raise DescriptorError(f"Collection is never closed (descriptor ends at byte {len(data)})", c.offset)
    if numbered and first_unnumbered_main is not None:
        # Items before the first Report ID of a descriptor that uses them belong to report ID 0, whose
        # reports then start with a 0x00 byte: what Linux does (hid_register_report with id 0), so a
        # device that declares, e.g., a feature before its first Report ID still works.
        fields = [dataclasses.replace(f, report_id=0) if f.report_id is None else f for f in fields]
        report_bits = {(k, 0 if rid is None else rid): bits for (k, rid), bits in report_bits.items()}
    return ReportDescriptor(tuple(collections), tuple(fields), numbered, len(data), report_bits)
