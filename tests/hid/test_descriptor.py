"""The report descriptor parser: items, global/local state, collections, fields and exact errors."""

from __future__ import annotations

from pathlib import Path

import hidtools.hid
import pytest

from bridge.hid import read_descriptor_file
from bridge.hid.descriptor import (
    CollectionType,
    DescriptorError,
    ItemType,
    ReportKind,
    iter_items,
    parse_descriptor,
)


def h(text: str) -> bytes:
    return bytes.fromhex(text)


MOUSE_HEAD = "05 01 09 02 a1 01 09 01 a1 00"
MOUSE_TAIL = "c0 c0"


def test_items_short_long_and_data_sizes() -> None:
    items = list(iter_items(h("05 01 fe 02 10 aa bb 27 01 02 03 04 c0")))
    assert [(i.offset, i.type, i.tag, i.data) for i in items] == [
        (0, ItemType.GLOBAL, 0x0, b"\x01"),
        (7, ItemType.GLOBAL, 0x2, b"\x01\x02\x03\x04"),  # the long item at byte 2 is skipped
        (12, ItemType.MAIN, 0xC, b""),
    ]
    assert items[1].unsigned == 0x04030201
    assert items[0].signed == 1


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ("05", "byte 0: item 0x05 needs 1 data bytes, 0 left"),
        ("05 01 27 01 02", "byte 2: item 0x27 needs 4 data bytes, 2 left"),
        ("fe 05 00 01", "byte 0: long item needs 5 data bytes, 1 left"),
        ("05 01 fe 01", "byte 2: truncated long item header"),
    ],
)
def test_truncated_items(data: str, message: str) -> None:
    with pytest.raises(DescriptorError) as exc:
        list(iter_items(h(data)))
    assert str(exc.value) == message


def test_logical_ranges_signedness_follows_the_minimum() -> None:
    rd = parse_descriptor(
        h(
            MOUSE_HEAD + " 05 01 09 30 15 81 25 7f 75 08 95 01 81 06"  # -127..127
            " 09 31 15 00 26 ff 00 81 02"  # 0..255 (2-byte max, unsigned because min >= 0)
            " 09 38 16 01 f8 26 ff 07 75 0c 81 06"  # -2047..2047
            " 09 30 15 00 25 ff 75 08 81 02"  # 1-byte 0xff with min 0 -> 255
            " 09 31 17 00 00 00 80 27 ff ff ff 7f 75 20 81 02" + MOUSE_TAIL
        )
    )
    ranges = [(f.logical_min, f.logical_max, f.is_signed) for f in rd.fields]
    assert ranges == [
        (-127, 127, True),
        (0, 255, False),
        (-2047, 2047, True),
        (0, 255, False),
        (-(2**31), 2**31 - 1, True),
    ]
    # physical = logical when both physical items are 0
    assert (rd.fields[0].physical_min, rd.fields[0].physical_max) == (-127, 127)


def test_bit_offsets_per_report_id_continue_across_collections() -> None:
    # hid-tools' TwoWheelMouse: report 0x11's wheel is declared after a feature report in a nested collection
    rd = parse_descriptor(
        h(
            "05 01 09 02 a1 01 05 01 09 02 a1 02 85 11 09 01 a1 00 05 09 19 01 29 03 95 03 75 01 25 01 81 02"
            " 95 01 81 01 09 05 81 02 95 03 81 01 05 01 09 30 09 31 95 02 75 08 15 81 25 7f 81 06 a1 02 85 12"
            " 09 48 95 01 75 02 15 00 25 01 35 01 45 04 b1 02 35 00 45 00 75 06 b1 01 85 11 09 38 15 81 25 7f"
            " 75 08 81 06 c0 05 0c 75 08 0a 38 02 81 06 c0 c0 c0"
        )
    )
    assert rd.numbered
    assert rd.report_ids(ReportKind.INPUT) == [0x11]
    assert rd.report_ids(ReportKind.FEATURE) == [0x12]
    inputs = [(f.bit_offset, f.size, f.count, f.usages) for f in rd.fields_of(ReportKind.INPUT, 0x11)]
    assert inputs == [
        (0, 1, 3, ((0x090001, 0x090003),)),
        (3, 1, 1, ()),
        (4, 1, 1, ((0x090005, 0x090005),)),
        (5, 1, 3, ()),
        (8, 8, 2, ((0x010030, 0x010030), (0x010031, 0x010031))),
        (24, 8, 1, ((0x010038, 0x010038),)),
        (32, 8, 1, ((0x0C0238, 0x0C0238),)),  # extended usage page set by 05 0c before 0a 38 02
    ]
    assert rd.report_length(ReportKind.INPUT, 0x11) == 6
    assert rd.report_length(ReportKind.FEATURE, 0x12) == 2
    (mult, pad) = rd.fields_of(ReportKind.FEATURE, 0x12)
    assert (mult.usages, mult.logical_min, mult.logical_max, mult.physical_min, mult.physical_max) == (
        ((0x010048, 0x010048),),
        0,
        1,
        1,
        4,
    )
    assert pad.is_constant
    kinds = [(c.type, c.usage, c.parent) for c in rd.collections]
    assert kinds == [
        (CollectionType.APPLICATION, 0x010002, None),
        (CollectionType.LOGICAL, 0x010002, 0),
        (CollectionType.PHYSICAL, 0x010001, 1),
        (CollectionType.LOGICAL, 0, 2),
    ]
    assert rd.fields_of(ReportKind.FEATURE, 0x12)[0].collection == 3
    assert rd.is_inside(3, 1) and not rd.is_inside(1, 3)
    assert rd.application_of(3) == 0


def test_push_pop_restores_globals_including_report_id() -> None:
    rd = parse_descriptor(
        h(
            "05 01 09 02 a1 01 85 01 75 08 95 01 15 81 25 7f"
            " a4 85 02 75 10 09 30 81 06 b4"  # push, report 2 with 16 bits, pop
            " 09 31 81 06 c0"
        )
    )
    assert [(f.report_id, f.size, f.bit_offset) for f in rd.fields] == [(2, 16, 0), (1, 8, 0)]


def test_usage_ranges_extended_usages_and_late_usage_page() -> None:
    rd = parse_descriptor(
        h(
            "05 01 09 02 a1 01"
            " 05 09 19 01 29 05 95 05 75 01 81 02"  # Button 1..5
            " 0b 01 00 00 ff 95 01 81 02"  # extended usage 0xff000001 (page in the item)
            " 09 38 05 0c 95 01 81 02"  # short usage declared before a page change takes the last page
            " 05 01 09 30 09 31 05 0c 0a 38 02 95 03 75 08 81 06"  # 0x0C0238 AC Pan; X, Y keep page 1
            " 05 07 19 00 2a ff 00 95 01 81 00"  # array 0x070000..0x0700ff, never expanded
            " c0"
        )
    )
    usages = [f.usages for f in rd.fields]
    assert usages == [
        ((0x090001, 0x090005),),
        ((0xFF000001, 0xFF000001),),
        ((0x0C0038, 0x0C0038),),
        ((0x010030, 0x010030), (0x010031, 0x010031), (0x0C0238, 0x0C0238)),
        ((0x070000, 0x0700FF),),
    ]
    arr = rd.fields[-1]
    assert not arr.is_variable and arr.usage_count == 256 and arr.usage_at(0x41) == 0x070041
    buttons = rd.fields[0]
    assert [buttons.control_usage(i) for i in range(7)] == [0x090001 + i for i in range(5)] + [0x090005] * 2


def test_unit_exponent_nibble_is_signed() -> None:
    rd = parse_descriptor(h("05 01 09 02 a1 01 09 30 55 0e 65 11 75 08 95 01 81 02 55 02 81 02 c0"))
    assert [(f.unit_exponent, f.unit) for f in rd.fields] == [(-2, 0x11), (2, 0x11)]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ("", "empty descriptor"),
        ("05 01 09 02 a1 01 b4 c0", "byte 6: Pop without Push"),
        (
            "05 01 09 02 a1 01 09 01 a1 00 c0",
            "byte 4: Collection is never closed (descriptor ends at byte 11)",
        ),
        ("05 01 c0", "byte 2: End Collection without an open Collection"),
        ("05 01 09 02 a1 01 85 00 c0", "byte 6: Report ID 0 is invalid (must be 1..255)"),
        ("05 01 a1 01 76 01 01 95 01 81 02 c0", "byte 9: Report Size 257 exceeds 256 bits"),
        ("05 01 a1 01 a4 a4 a4 a4 a4 c0", "byte 8: Push nested deeper than 4"),
        ("05 01 a1 01 f4 c0", "byte 4: unknown global item tag 0xf"),
        ("05 01 a1 01 a8 00 c0", "byte 4: close Delimiter without an open one"),
        ("05 01 a1 01 a9 01 a9 01 c0", "byte 6: nested Delimiter"),
    ],
)
def test_bad_descriptors_name_the_byte(data: str, message: str) -> None:
    with pytest.raises(DescriptorError) as exc:
        parse_descriptor(h(data))
    assert str(exc.value) == message


def test_error_carries_offset_and_reason() -> None:
    with pytest.raises(DescriptorError) as exc:
        parse_descriptor(h("05 01 09 02 a1 01 b4 c0"))
    assert exc.value.offset == 6
    assert exc.value.reason == "Pop without Push"


def test_delimiter_keeps_only_the_first_usage_set() -> None:
    rd = parse_descriptor(h("05 01 a1 01 a9 01 09 30 a9 00 a9 01 09 31 a9 00 75 08 95 01 81 02 c0"))
    assert rd.fields[0].usages == ((0x010030, 0x010030),)


FILES = sorted((Path(__file__).resolve().parents[1] / "data" / "hid-descriptors").glob("*.txt"))


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_report_ids_and_lengths_match_hidtools(path: Path) -> None:
    data = read_descriptor_file(path)
    rd = parse_descriptor(data)
    theirs = hidtools.hid.ReportDescriptor.from_bytes(list(data))
    for kind, reports in (
        (ReportKind.INPUT, theirs.input_reports),
        (ReportKind.OUTPUT, theirs.output_reports),
        (ReportKind.FEATURE, theirs.feature_reports),
    ):
        ours = {(-1 if rid is None else rid): rd.report_length(kind, rid) for rid in rd.report_ids(kind)}
        assert ours == {rid: rep.size for rid, rep in reports.items()}


def test_unknown_main_items_and_reserved_types_are_ignored_like_linux() -> None:
    mouse = "05 01 09 02 a1 01 09 30 75 08 95 01 81 06 c0"
    # an unknown main tag 0xf, a reserved-type item 0x0d and trailing 0x00 padding (main item tag 0)
    padded = mouse.replace("81 06 c0", "81 06 f0 0d 7f c0 00 00 00")

    def shape(data: str) -> list[tuple[int, int, int, int, tuple[tuple[int, int], ...]]]:
        return [(f.bit_offset, f.size, f.count, f.flags, f.usages) for f in parse_descriptor(h(data)).fields]

    assert shape(padded) == shape(mouse) == [(0, 8, 1, 6, ((0x010030, 0x010030),))]
    # like any main item, an unknown one ends the local state: a Usage before it is dropped
    assert shape(mouse.replace("81 06", "f0 81 06")) == [(0, 8, 1, 6, ())]


def test_items_before_the_first_report_id_are_report_id_0_like_linux() -> None:
    rd = parse_descriptor(h("05 01 09 02 a1 01 75 08 95 01 09 30 81 06 85 01 09 31 81 06 c0"))
    assert rd.numbered
    assert [(f.report_id, f.usages) for f in rd.fields] == [
        (0, ((0x010030, 0x010030),)),
        (1, ((0x010031, 0x010031),)),
    ]
    assert rd.report_ids(ReportKind.INPUT) == [0, 1]
    assert rd.report_length(ReportKind.INPUT, 0) == 2


def test_usage_ranges_linux_accepts() -> None:
    # Usage Maximum without Minimum: the range starts at 0 (Linux's zeroed local state)
    rd = parse_descriptor(h("05 09 a1 01 29 03 75 01 95 04 81 02 c0"))
    assert rd.fields[0].usages == ((0x090000, 0x090003),)
    # a Maximum below the Minimum adds no usage (Linux's loop runs zero times); not an error
    rd = parse_descriptor(h("05 09 a1 01 19 05 29 01 75 01 95 01 81 02 c0"))
    assert rd.fields[0].usages == ()
