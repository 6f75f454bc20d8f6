"""Generated multi-axis, joystick and game pad descriptors (hypothesis), decoded like hid-tools reads them:
layouts no shipped file has, so the axis layout is built to the descriptor rules, not to known devices.

Each example writes an application collection (Multi-axis Controller, Joystick or Game Pad) from random
blocks in random order: any subset of the Usage Tables' axes (Generic Desktop X..Wheel, Simulation
Rudder/Throttle/Accelerator/Brake/Steering) in one item or several, 2..32 bits, signed, unsigned or
asymmetric logical ranges, Absolute or Relative, the Null State flag sometimes; a hat of 4 or 8 positions
(from 0 or 1, with its Null State); buttons; padding; vendor data; Push/Pop; nested Physical collections;
an optional Report ID. The oracle reads each field with hid-tools and applies the issue's rules written
out here: the deflection from the logical range, Relative axes kept only on a multi-axis controller,
Null-State values dropped, the hat as Linux reads it.
"""

from __future__ import annotations

import hidtools.hid
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.hid.axis_decode import decode_axes
from bridge.hid.axis_layout import parse_axis_layout
from bridge.hid.kind import DeviceKind

AXIS_USAGES = {
    0x010030: "x", 0x010031: "y", 0x010032: "z", 0x010033: "rx", 0x010034: "ry", 0x010035: "rz",
    0x010036: "slider", 0x010037: "dial", 0x010038: "wheel", 0x0200BA: "rudder", 0x0200BB: "throttle",
    0x0200C4: "accelerator", 0x0200C5: "brake", 0x0200C8: "steering",
}  # fmt: skip
KINDS = {0x08: DeviceKind.MULTI_AXIS, 0x04: DeviceKind.JOYSTICK, 0x05: DeviceKind.GAMEPAD}


def item(prefix: int, value: int, *, signed: bool = False) -> bytes:
    size = 4
    for n in (1, 2):
        lo, hi = (-(1 << (8 * n - 1)), (1 << (8 * n - 1)) - 1) if signed else (0, (1 << 8 * n) - 1)
        if lo <= value <= hi:
            size = n
            break
    return bytes([prefix | {1: 1, 2: 2, 4: 3}[size]]) + (value & ((1 << 8 * size) - 1)).to_bytes(
        size, "little"
    )


def logical(lo: int, hi: int) -> bytes:
    return item(0x14, lo, signed=True) + item(0x24, hi, signed=lo < 0)  # read alike by Linux and hid-tools


@st.composite
def axes_block(draw: st.DrawFn, usages: list[int]) -> tuple[bytes, int]:
    size = draw(st.integers(2, 32))
    half = 1 << (size - 1)
    lo = draw(st.sampled_from([-(half - 1), -half, 0, -(half // 2), 1]))
    hi = (
        draw(st.sampled_from([half - 1, (half - 1) // 2 + 1]))
        if lo < 0
        else draw(st.sampled_from([(1 << size) - 1, half - 1, lo + 1]))
    )
    flags = 0x02 | (0x04 if draw(st.booleans()) else 0) | (0x40 if draw(st.booleans()) else 0)
    body = b""
    page = None
    for u in usages:
        if u >> 16 != page:
            page = u >> 16
            body += item(0x04, page)
        body += bytes([0x09, u & 0xFF])
    body += logical(lo, hi) + item(0x74, size) + item(0x94, len(usages)) + bytes([0x81, flags])
    if draw(st.booleans()):
        body = bytes([0xA4]) + body + bytes([0xB4])
    if draw(st.booleans()):
        body = (
            bytes.fromhex("05 01 09 01 a1 00") + body + bytes([0xC0])
        )  # inside a Pointer physical collection
    return body, size * len(usages)


@st.composite
def other_block(draw: st.DrawFn) -> tuple[bytes, int]:
    kind = draw(st.sampled_from(["hat", "buttons", "pad", "vendor"]))
    if kind == "hat":
        positions = draw(st.sampled_from([4, 8]))
        lo = draw(st.integers(0, 1))
        size = draw(st.sampled_from([4, 8]))
        return (
            item(0x04, 0x01) + bytes([0x09, 0x39]) + logical(lo, lo + positions - 1) + item(0x34, 0)
            + item(0x44, 315 if positions == 8 else 270) + item(0x64, 0x14) + item(0x74, size) + item(0x94, 1)
            + bytes([0x81, 0x42]) + item(0x64, 0)
        ), size  # fmt: skip
    if kind == "buttons":
        n = draw(st.integers(1, 16))
        return (
            item(0x04, 0x09) + item(0x18, 1) + item(0x28, n) + logical(0, 1) + item(0x74, 1) + item(0x94, n)
            + bytes([0x81, 0x02])
        ), n  # fmt: skip
    if kind == "pad":
        width = draw(st.integers(1, 12))
        return item(0x74, width) + item(0x94, 1) + bytes([0x81, 0x03]), width
    count = draw(st.integers(1, 3))
    return bytes([0x06, 0x00, 0xFF, 0x09, 0x21]) + logical(0, 255) + item(0x74, 8) + item(
        0x94, count
    ) + bytes([0x81, 0x02]), 8 * count


@st.composite
def descriptor(draw: st.DrawFn) -> tuple[bytes, int]:
    usages = draw(st.lists(st.sampled_from(sorted(AXIS_USAGES)), min_size=1, max_size=8, unique=True))
    groups: list[list[int]] = []
    for u in usages:  # one item per axis or several axes per item
        if groups and draw(st.booleans()):
            groups[-1].append(u)
        else:
            groups.append([u])
    blocks = [draw(axes_block(g)) for g in groups] + draw(st.lists(other_block(), max_size=5))
    order = draw(st.permutations(blocks))
    bits = sum(n for _b, n in blocks)
    tail = item(0x74, 8 - bits % 8) + item(0x94, 1) + bytes([0x81, 0x03]) if bits % 8 else b""
    app = draw(st.sampled_from(sorted(KINDS)))
    rid = draw(st.one_of(st.none(), st.integers(1, 255)))
    head = bytes([0x05, 0x01, 0x09, app, 0xA1, 0x01]) + (item(0x84, rid) if rid else b"")
    return head + b"".join(b for b, _n in order) + tail + bytes([0xC0]), app


def expected(
    rd: hidtools.hid.ReportDescriptor, report: bytes, numbered: bool, kind: DeviceKind
) -> tuple[dict[str, float], int | None, int]:
    rid = report[0] if numbered else -1
    deflections: dict[str, float] = {}
    hat: int | None = None
    buttons = 0
    for f in rd.input_reports[rid].fields:
        if f.is_const:
            continue
        (v,) = f.get_values(list(report))
        assert isinstance(v, int)
        lo, hi = f.logical_min, f.logical_max
        if f.usage in AXIS_USAGES:
            if hi <= lo or (f.type & 0x04 and kind is not DeviceKind.MULTI_AXIS):
                continue  # no range, or a joystick's relative axis: not a deflection
            if f.type & 0x40 and not lo <= v <= hi:
                continue  # the Null State: no data
            c, h = (lo + hi) / 2, (hi - lo) / 2
            deflections[AXIS_USAGES[f.usage]] = max(-1.0, min(1.0, (v - c) / h))
        elif f.usage == 0x010039 and hat is None:
            n = hi - lo + 1
            hat = (v - lo) * 8 // n + 1 if lo <= v <= hi else 0
        elif f.usage >> 16 == 0x09 and v:
            buttons |= 1 << ((f.usage & 0xFFFF) - 1)
    return deflections, hat, buttons


@settings(max_examples=200, deadline=None)
@given(case=descriptor(), data=st.data())
def test_generated_axis_descriptors_decode_like_hidtools(
    case: tuple[bytes, int], data: st.DataObject
) -> None:
    desc, app = case
    lay = parse_axis_layout(desc)
    assert lay.kind is KINDS[app]
    rd = hidtools.hid.ReportDescriptor.from_bytes(list(desc))
    (rl,) = lay.reports.values()
    (theirs,) = rd.input_reports.values()
    assert rl.length == theirs.size
    body = data.draw(st.binary(min_size=rl.length, max_size=rl.length))
    report = bytes([rl.report_id]) + body[1:] if rl.report_id is not None else body
    ev = decode_axes(lay, report)
    deflections, hat, buttons = expected(rd, report, lay.numbered, lay.kind)
    assert ev.deflections == deflections
    assert ev.hat == hat
    assert ev.buttons == buttons
