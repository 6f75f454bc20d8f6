"""Generated pointer descriptors (hypothesis) decoded like hid-tools: layouts no shipped file has.

Each example writes a Mouse application from random blocks in random order: buttons (1..16, Usage
Minimum not 1 sometimes), Button-page arrays, constant padding of any width, X/Y of 2..32 bits with
signed, unsigned or asymmetric logical ranges, Wheel, AC Pan (extended 4-byte usage sometimes),
vendor data, Unit and Physical items, Push/Pop around a block that changes the globals, and an
optional Report ID; a second generator spreads up to three Report IDs over nested Logical
collections in any order. Random report bytes must decode to what hid-tools' parser reads. Logical
Maximum is written so that Linux and hid-tools read the same number (hid-tools never sign-extends a
maximum).
"""

from __future__ import annotations

import hidtools.hid
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.hid import PointerEvent, decode, parse_pointer_layout

AXES = {0x010030: "dx", 0x010031: "dy", 0x010038: "wheel", 0x0C0238: "hwheel"}


def item(prefix: int, value: int, *, signed: bool = False) -> bytes:
    """A short item with the fewest data bytes that hold ``value`` (signed or unsigned)."""
    size = 4
    for n in (1, 2):
        lo, hi = (-(1 << (8 * n - 1)), (1 << (8 * n - 1)) - 1) if signed else (0, (1 << 8 * n) - 1)
        if lo <= value <= hi:
            size = n
            break
    code = {1: 1, 2: 2, 4: 3}[size]
    return bytes([prefix | code]) + (value & ((1 << 8 * size) - 1)).to_bytes(size, "little")


def logical(lo: int, hi: int) -> bytes:
    # With a negative minimum the maximum is written with its top data bit clear: Linux then reads it
    # signed, hid-tools unsigned, and both get the same number. Otherwise both read it unsigned.
    return item(0x14, lo, signed=True) + item(0x24, hi, signed=lo < 0)


@st.composite
def block(draw: st.DrawFn, kind: str | None = None) -> tuple[bytes, int]:
    """A block of items and the report bits it adds."""
    if kind is None:
        kind = draw(st.sampled_from(["buttons", "pad", "xy", "wheel", "pan", "vendor", "button-array"]))
    if kind == "buttons":
        first = draw(st.integers(1, 4))
        n = draw(st.integers(1, 16))
        return (
            item(0x04, 0x09) + item(0x18, first) + item(0x28, first + n - 1) + logical(0, 1)
            + item(0x74, 1) + item(0x94, n) + bytes([0x81, 0x02])
        ), n  # fmt: skip
    if kind == "button-array":  # each 8-bit control names a pressed button (0 = none when it starts at 0)
        lo = draw(st.integers(0, 1))
        n = draw(st.integers(1, 24))
        k = draw(st.integers(1, 3))
        return (
            item(0x04, 0x09) + item(0x18, lo) + item(0x28, lo + n - 1) + logical(lo, lo + n - 1)
            + item(0x74, 8) + item(0x94, k) + bytes([0x81, 0x00])
        ), 8 * k  # fmt: skip
    if kind == "pad":
        width = draw(st.integers(1, 12))
        return item(0x74, width) + item(0x94, 1) + bytes([0x81, 0x03]), width
    size = draw(st.integers(2, 32) if kind == "xy" else st.integers(2, 16))
    half = 1 << (size - 1)
    lo = draw(st.sampled_from([-(half - 1), -half, 0, -(half // 2)]))
    hi = (
        draw(st.sampled_from([half - 1, (half - 1) // 2 + 1]))
        if lo < 0
        else draw(st.sampled_from([(1 << size) - 1, half - 1]))
    )
    extras = b""
    if draw(st.booleans()):  # Unit (cm, SI linear), Unit Exponent, Physical range: ignored by decoding
        extras = item(0x64, 0x11) + item(0x54, 0x0E) + item(0x34, 0) + item(0x44, 1000, signed=True)
    flags = bytes([0x81, 0x06 if draw(st.booleans()) else 0x02])
    if kind == "xy":
        usages = item(0x04, 0x01) + bytes([0x09, 0x30, 0x09, 0x31])
        count = 2
    elif kind == "wheel":
        usages = item(0x04, 0x01) + bytes([0x09, 0x38])
        count = 1
    elif kind == "pan":
        usages = (
            bytes([0x0B, 0x38, 0x02, 0x0C, 0x00])
            if draw(st.booleans())
            else bytes([0x05, 0x0C, 0x0A, 0x38, 0x02])
        )
        count = 1
    else:
        usages = bytes([0x06, 0x00, 0xFF, 0x09, 0x01])
        count = draw(st.integers(1, 3))
    body = usages + extras + logical(lo, hi) + item(0x74, size) + item(0x94, count) + flags
    if draw(st.booleans()):  # Push/Pop: the block's globals must not leak into the next block
        body = bytes([0xA4]) + body + bytes([0xB4])
    return body, size * count


@st.composite
def descriptor(draw: st.DrawFn) -> bytes:
    blocks = draw(st.lists(block(), min_size=1, max_size=7))
    blocks.append(draw(block("xy")))  # at least X/Y somewhere
    order = [b for b, _bits in draw(st.permutations(blocks))]
    bits = sum(n for _b, n in blocks)
    if bits % 8:  # real reports are whole bytes (hid-tools rounds a report's size down)
        order.append(item(0x74, 8 - bits % 8) + item(0x94, 1) + bytes([0x81, 0x03]))
    rid = draw(st.one_of(st.none(), st.integers(1, 255)))
    head = (
        bytes.fromhex("05 01 09 02 a1 01") + (item(0x84, rid) if rid else b"") + bytes.fromhex("09 01 a1 00")
    )
    return head + b"".join(order) + bytes.fromhex("c0 c0")


def oracle(rd: hidtools.hid.ReportDescriptor, report: bytes, numbered: bool) -> PointerEvent:
    rid = report[0] if numbered else -1
    values = {"dx": 0, "dy": 0, "wheel": 0, "hwheel": 0}
    seen: set[int] = set()
    buttons = 0
    for f in rd.input_reports[rid].fields:
        if f.is_const:
            continue
        if not f.type & 0x02:  # array: each value names a usage; Button-page usages are buttons
            usages = f.usages or []
            for v in f.get_values(list(report)):
                assert isinstance(v, int)
                if f.logical_min <= v <= f.logical_max and v - f.logical_min < len(usages):
                    u = usages[v - f.logical_min]
                    if u >> 16 == 0x09 and u & 0xFFFF:
                        buttons |= 1 << ((u & 0xFFFF) - 1)
            continue
        (value,) = f.get_values(list(report))
        assert isinstance(value, int)
        if f.usage in AXES and f.usage not in seen:  # the first X (etc.) of a report is the axis
            seen.add(f.usage)
            values[AXES[f.usage]] = value
        elif f.usage >> 16 == 0x09 and value:
            buttons |= 1 << ((f.usage & 0xFFFF) - 1)
    return PointerEvent(None if rid == -1 else rid, buttons=buttons, **values)


@settings(max_examples=150, deadline=None)
@given(desc=descriptor(), data=st.data())
def test_generated_descriptors_decode_like_hidtools(desc: bytes, data: st.DataObject) -> None:
    layout = parse_pointer_layout(desc)
    rd = hidtools.hid.ReportDescriptor.from_bytes(list(desc))
    (rl,) = layout.reports.values()
    (theirs,) = rd.input_reports.values()
    assert rl.length == theirs.size
    body = data.draw(st.binary(min_size=rl.length, max_size=rl.length))
    report = bytes([rl.report_id]) + body[1:] if rl.report_id is not None else body
    assert decode(layout, report) == oracle(rd, report, layout.numbered)


@st.composite
def numbered_descriptor(draw: st.DrawFn) -> bytes:
    """Several Report IDs; a report's items may be split over nested Logical collections, in any order."""
    ids = draw(st.lists(st.integers(1, 255), min_size=1, max_size=3, unique=True))
    segments = draw(st.lists(st.tuples(st.sampled_from(ids), st.lists(block(), min_size=1, max_size=3),
                                       st.booleans()), min_size=1, max_size=5))  # fmt: skip
    segments.append((ids[0], [draw(block("xy"))], False))
    out = bytearray(bytes.fromhex("05 01 09 02 a1 01"))
    bits: dict[int, int] = dict.fromkeys(ids, 0)
    for rid, blocks, nested in segments:
        out += item(0x84, rid)
        if nested:
            out += bytes.fromhex("05 01 09 02 a1 02")
        for body, n in blocks:
            out += body
            bits[rid] += n
        if nested:
            out += bytes.fromhex("c0")
    for rid, n in bits.items():
        if n and n % 8:
            out += item(0x84, rid) + item(0x74, 8 - n % 8) + item(0x94, 1) + bytes([0x81, 0x03])
    return bytes(out + bytes.fromhex("c0"))


@settings(max_examples=100, deadline=None)
@given(desc=numbered_descriptor(), data=st.data())
def test_generated_numbered_descriptors_decode_like_hidtools(desc: bytes, data: st.DataObject) -> None:
    layout = parse_pointer_layout(desc)
    rd = hidtools.hid.ReportDescriptor.from_bytes(list(desc))
    assert sorted(r for r in layout.reports if r is not None) == sorted(r for r in rd.input_reports)
    rid = data.draw(st.sampled_from(sorted(r for r in layout.reports if r is not None)))
    rl = layout.reports[rid]
    assert rl.length == rd.input_reports[rid].size
    body = data.draw(st.binary(min_size=rl.length, max_size=rl.length))
    report = bytes([rid]) + body[1:]
    assert decode(layout, report) == oracle(rd, report, True)
