"""Pointer layout: collection choice, fields, buttons on other pages, resolution multiplier, quirks."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bridge.hid import (
    DescriptorError,
    NoPointerCollectionError,
    PointerEvent,
    decode,
    encode,
    parse_pointer_layout,
    quirks_for,
    read_descriptor_file,
)
from bridge.hid.layout import LayoutField, usage_name
from bridge.hid.quirks import QUIRKS, is_vendor_interface

DATA = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors"


def h(text: str) -> bytes:
    return bytes.fromhex(text)


KEYBOARD = (
    "05 01 09 06 a1 01 85 01 05 07 19 e0 29 e7 15 00 25 01 75 01 95 08 81 02 95 01 75 08 81 01"
    " 95 06 75 08 15 00 25 65 19 00 29 65 81 00 c0"
)
MOUSE_ID2 = (
    "05 01 09 02 a1 01 85 02 09 01 a1 00 05 09 19 01 29 03 15 00 25 01 95 03 75 01 81 02 95 01 75 05 81 01"
    " 05 01 09 30 09 31 15 81 25 7f 75 08 95 02 81 06 c0 c0"
)
CONSUMER = "05 0c 09 01 a1 01 85 03 15 00 26 ff 03 19 00 2a ff 03 75 10 95 01 81 00 c0"

# ELECOM HUGE-like (hid-elecom's byte positions): 5 buttons declared, 3 "padding" bits, 16-bit X/Y.
ELECOM = (
    "05 01 09 02 a1 01 85 01 09 01 a1 00 95 05 75 01 05 09 19 01 29 05 15 00 25 01 81 02 95 01 75 03 81 01"
    " 05 01 09 30 09 31 16 01 80 26 ff 7f 75 10 95 02 81 06 09 38 15 81 25 7f 75 08 95 01 81 06"
    " 05 0c 0a 38 02 95 01 81 06 c0 c0"
)


def _fields(layout_fields: tuple[LayoutField, ...]) -> list[tuple[str, int, int, int | None]]:
    return [(f.role, f.bit_offset, f.size, f.button) for f in layout_fields]


def test_composite_device_uses_the_mouse_collection() -> None:
    layout = parse_pointer_layout(h(KEYBOARD + MOUSE_ID2 + CONSUMER))
    assert layout.numbered
    assert layout.application_usage == 0x00010002
    assert list(layout.reports) == [2]
    assert dict(layout.other_reports) == {1: 9, 3: 3}
    rl = layout.reports[2]
    assert rl.length == 4
    assert _fields(rl.fields) == [
        ("button", 8, 1, 1),
        ("button", 9, 1, 2),
        ("button", 10, 1, 3),
        ("x", 16, 8, None),
        ("y", 24, 8, None),
    ]
    assert rl.padding == ((11, 5),)
    assert layout.max_input_length == 9
    assert decode(layout, h("02 02 fb 07")) == PointerEvent(2, -5, 7, 0, 0, 0b010)


def test_every_mouse_collection_is_used() -> None:
    second_mouse = MOUSE_ID2.replace("85 02", "85 04").replace("75 08 95 02 81 06", "75 10 95 02 81 06")
    second_mouse = second_mouse.replace("15 81 25 7f", "16 01 80 26 ff 7f")
    layout = parse_pointer_layout(h(MOUSE_ID2 + CONSUMER + second_mouse))
    assert list(layout.reports) == [2, 4]
    assert dict(layout.other_reports) == {3: 3}
    assert layout.reports[4].length == 6
    assert decode(layout, h("04 01 00 80 ff 7f")) == PointerEvent(4, -32768, 32767, 0, 0, 1)
    assert layout.primary.report_id == 2


def test_no_mouse_collection_is_a_clear_error() -> None:
    with pytest.raises(NoPointerCollectionError) as exc:
        parse_pointer_layout(h(KEYBOARD + CONSUMER))
    assert str(exc.value) == (
        "no mouse collection (usage page 0x01, usage 0x02) with input controls in the descriptor; "
        "application collections: 0x00010006, 0x000c0001"
    )


def test_pointer_application_is_the_fallback() -> None:
    layout = parse_pointer_layout(h("05 01 09 01 a1 01 09 30 09 31 15 81 25 7f 75 08 95 02 81 06 c0"))
    assert layout.application_usage == 0x00010001
    assert decode(layout, h("01 ff")) == PointerEvent(None, 1, -1, 0, 0, 0)


def test_vendor_page_controls_are_not_buttons_without_a_quirk() -> None:
    # Only Button-page usages are buttons (the decode contract; Linux hid-input ignores 0xff00 too).
    desc = h(
        "05 01 09 02 a1 01 05 09 19 01 29 05 15 00 25 01 95 05 75 01 81 02"
        " 06 00 ff 09 07 09 05 95 02 81 02 95 01 81 03"  # vendor usages 7 then 5, then 1 padding bit
        " 05 01 09 30 09 31 15 81 25 7f 75 08 95 02 81 06 c0"
    )
    layout = parse_pointer_layout(desc)
    rl = layout.reports[None]
    assert rl.button_numbers == (1, 2, 3, 4, 5)
    assert rl.button_mask == 0b11111
    assert rl.ignored == ((0xFF000007, 5, 1), (0xFF000005, 6, 1))
    assert decode(layout, h("60 00 00")) == PointerEvent(None, 0, 0, 0, 0, 0)
    assert decode(layout, h("01 00 00")) == PointerEvent(None, 0, 0, 0, 0, 1)
    assert encode(layout, PointerEvent(None, 0, 0, 0, 0, 1 << 5)) == h("00 00 00")


def test_slimblade_quirk_maps_vendor_buttons_like_linux() -> None:
    desc = read_descriptor_file(DATA / "kensington_slimblade_047d_2041.txt")
    layout = parse_pointer_layout(desc, vid=0x047D, pid=0x2041)
    assert layout.quirks == ("kensington-slimblade-vendor-buttons",)
    vendor = [
        (f.usage, f.bit_offset, f.button) for f in layout.reports[None].fields if f.usage >> 16 == 0xFF00
    ]
    assert vendor == [(0xFF000001, 32, 3), (0xFF000002, 33, 4)]
    # a descriptor file without VID:PID: recognised by its exact bytes, as hid-remapper's quirks do
    assert parse_pointer_layout(desc).quirks == ("kensington-slimblade-vendor-buttons",)
    assert decode(parse_pointer_layout(desc), h("00 00 00 00 03")).buttons == 0b1100
    unknown = parse_pointer_layout(desc + h("00"))  # same layout, other bytes (a trailing 0x00 item)
    assert unknown.quirks == ()
    assert decode(unknown, h("00 00 00 00 03")).buttons == 0
    assert parse_pointer_layout(desc, vid=0x046D, pid=0xC077).quirks == ()


def test_elecom_quirk_turns_padding_into_buttons() -> None:
    plain = parse_pointer_layout(h(ELECOM))
    assert plain.reports[1].padding == ((13, 3),)
    assert plain.reports[1].button_numbers == (1, 2, 3, 4, 5)
    assert decode(plain, h("01 e0 00 00 00 00 00 00")).buttons == 0

    huge = parse_pointer_layout(h(ELECOM), vid=0x056E, pid=0x010C)
    assert huge.quirks == ("elecom-padding-buttons",)
    assert huge.reports[1].padding == ()
    assert huge.reports[1].button_numbers == (1, 2, 3, 4, 5, 6, 7, 8)
    assert decode(huge, h("01 e0 00 00 00 00 00 00")).buttons == 0b1110_0000
    assert encode(huge, PointerEvent(1, -2, 300, 1, 0, 0b1000_0001)) == h("01 81 fe ff 2c 01 01 00")

    exg = parse_pointer_layout(h(ELECOM), vid=0x056E, pid=0x00FB)
    assert exg.reports[1].button_numbers == (1, 2, 3, 4, 5, 6)
    assert exg.reports[1].padding == ((14, 2),)
    assert decode(exg, h("01 e0 00 00 00 00 00 00")).buttons == 0b0010_0000


def test_elecom_quirk_is_harmless_on_the_kernel_fixed_descriptor() -> None:
    fixed = bytearray(h(ELECOM))
    # the byte pattern hid-elecom checks before it patches positions 13, 21 and 31
    assert (fixed[12], fixed[14], fixed[15], fixed[20], fixed[30]) == (0x95, 0x75, 0x01, 0x29, 0x75)
    fixed[13] = 8  # what hid-elecom's mouse_button_fixup writes: 8 buttons, 0 padding bits
    fixed[21] = 8
    fixed[31] = 0
    a = parse_pointer_layout(bytes(fixed), vid=0x056E, pid=0x010C)
    b = parse_pointer_layout(h(ELECOM), vid=0x056E, pid=0x010C)
    assert _fields(a.reports[1].fields) == _fields(b.reports[1].fields)


def test_bm084_quirk_drops_the_missing_horizontal_wheel() -> None:
    layout = parse_pointer_layout(h(ELECOM), vid=0x056E, pid=0x0061)
    assert layout.reports[1].axis("hwheel") is None
    assert [u for u, _o, _s in layout.reports[1].ignored] == [0x0C0238]
    assert decode(layout, h("01 00 00 00 00 00 00 05")).hwheel == 0


def test_quirk_table() -> None:
    assert quirks_for(0x1234, 0x5678) == ()
    assert [q.name for q in quirks_for(0x046D, 0xC52B)] == ["logitech-hidpp"]
    assert quirks_for(0x046D, 0xC52B)[0].skip_report_ids == (0x10, 0x11, 0x20, 0x21)
    assert len({(q.vid, q.pid) for q in QUIRKS}) == len(QUIRKS)
    assert is_vendor_interface(0xFF00) and is_vendor_interface(0xFFBC) and not is_vendor_interface(0x0001)


def test_resolution_multiplier_applies_to_the_wheels_of_its_logical_collection() -> None:
    two = parse_pointer_layout(read_descriptor_file(DATA / "hidtools_test_twowheelmouse_resmult.txt"))
    (rm,) = two.resolution_multipliers
    assert (rm.report_id, rm.bit_offset, rm.size, rm.report_length) == (0x12, 8, 2, 2)
    assert (rm.logical_min, rm.logical_max, rm.physical_min, rm.physical_max) == (0, 1, 1, 4)
    assert rm.applies_to == ("wheel",)  # AC Pan sits outside the multiplier's logical collection
    assert (two.wheel_multiplier, two.hwheel_multiplier) == (4, 1)
    assert rm.multiplier(0) == 1 and rm.multiplier(1) == 4 and rm.max_multiplier == 4
    assert rm.value_in(h("12 01")) == 1 and rm.value_in(h("12 fc")) == 0
    with pytest.raises(ValueError, match=r"^feature report is 1 bytes, the multiplier's is 2$"):
        rm.value_in(h("12"))

    qmk = parse_pointer_layout(read_descriptor_file(DATA / "qmk_extended_hires_16bit.txt"))
    (rm2,) = qmk.resolution_multipliers
    assert (rm2.report_id, rm2.bit_offset, rm2.applies_to, rm2.max_multiplier) == (
        None,
        0,
        ("wheel", "hwheel"),
        120,
    )
    assert (qmk.wheel_multiplier, qmk.hwheel_multiplier) == (120, 120)

    plain = parse_pointer_layout(read_descriptor_file(DATA / "qmk_ploopy_default_8bit.txt"))
    assert plain.resolution_multipliers == () and (plain.wheel_multiplier, plain.hwheel_multiplier) == (1, 1)


def test_button_arrays() -> None:
    desc = h(
        "05 01 09 02 a1 01 05 09 19 01 29 08 15 01 25 08 75 04 95 02 81 00"
        " 05 01 09 30 09 31 15 81 25 7f 75 08 95 02 81 06 c0"
    )
    layout = parse_pointer_layout(desc)
    rl = layout.reports[None]
    assert rl.button_numbers == (1, 2, 3, 4, 5, 6, 7, 8)
    assert [f.array for f in rl.fields if f.role == "button"] == [True, True]
    assert decode(layout, h("31 00 00")).buttons == 0b101
    assert decode(layout, h("00 00 00")).buttons == 0
    assert decode(layout, h("9f 00 00")).buttons == 0  # 15 and 9 are out of range: no button
    assert encode(layout, PointerEvent(None, 0, 0, 0, 0, 0b1_0010)) == h("52 00 00")
    assert encode(layout, PointerEvent(None, 0, 0, 0, 0, 0)) == h("00 00 00")


def test_primary_report_and_encode_without_report_id() -> None:
    layout = parse_pointer_layout(read_descriptor_file(DATA / "logitech_nano_receiver_c534_mouse.txt"))
    assert layout.primary.report_id == 2
    assert encode(layout, PointerEvent(None, 1, 0, 0, 0, 0))[0] == 2


def test_usage_names() -> None:
    assert [usage_name(u) for u in (0x010030, 0x010031, 0x010038, 0x0C0238, 0x090003, 0xFF000001)] == [
        "X",
        "Y",
        "Wheel",
        "AC Pan",
        "Button 3",
        "0xff000001",
    ]


SEEDS = [read_descriptor_file(p) for p in sorted(DATA.glob("*.txt"))]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.sampled_from(SEEDS),
    edits=st.lists(st.tuples(st.integers(0, 170), st.integers(0, 255)), max_size=4),
    tail=st.binary(max_size=12),
)
def test_corrupted_descriptors_fail_only_with_descriptor_error(
    seed: bytes, edits: list[tuple[int, int]], tail: bytes
) -> None:
    data = bytearray(seed)
    for i, v in edits:
        if i < len(data):
            data[i] = v
    data += tail
    try:
        layout = parse_pointer_layout(bytes(data))
    except DescriptorError:
        return
    for rl in layout.reports.values():
        report = encode(layout, PointerEvent(rl.report_id, 1, -1, 1, -1, 0b11))
        assert len(report) == rl.length
        decode(layout, report)
