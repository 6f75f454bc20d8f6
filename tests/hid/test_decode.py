"""Decoding every shared descriptor's reports, checked against hid-tools' parser as an independent oracle."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hidtools.hid
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.hid import (
    NotPointerReportError,
    PointerEvent,
    PointerLayout,
    ReportLayout,
    ReportLengthError,
    UnknownReportError,
    button_numbers,
    decode,
    encode,
    parse_pointer_layout,
    read_descriptor_file,
)

DATA = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors"
FILES = sorted(DATA.glob("*.txt"))
NAMES = [p.stem for p in FILES]

# What Linux does with the SlimBlade's vendor buttons (hid-kensington.c): 0xff000001 -> BTN_MIDDLE (3),
# 0xff000002 -> BTN_SIDE (4). Written here independently of bridge.hid.quirks; applied only to that file
# (any other vendor-page control is not a button, as in Linux hid-input).
ORACLE_VENDOR_BUTTONS = {"kensington_slimblade_047d_2041": {0xFF000001: 3, 0xFF000002: 4}}
AXIS_USAGES = {0x010030: "dx", 0x010031: "dy", 0x010038: "wheel", 0x0C0238: "hwheel"}


def test_the_data_folder_holds_at_least_the_known_descriptors() -> None:
    # Any further descriptor dropped into the folder is tested too (every test below loops over it).
    assert set(NAMES) >= {
        "elecom_huge_kernel_fixed_056e_010c",
        "elecom_huge_m_ht1urbk_056e_010c",
        "hidtools_test_twowheelmouse_resmult",
        "kensington_expert_mouse_pro_047d_1002",
        "kensington_slimblade_047d_2041",
        "logitech_c077_m105_bootlike",
        "logitech_dj_mse_bluetooth_4bit_hwheel",
        "logitech_dj_mse_high_res_ls_1_3_vendor_data",
        "logitech_dj_paired_mouse_mse_plus_hidpp",
        "logitech_nano_receiver_c534_mouse",
        "microsoft_2_4ghz_transceiver_v9_045e_07a5",
        "qmk_extended_hires_16bit",
        "qmk_ploopy_default_8bit",
        "xiaomi_mi_dongle_wireless_mouse_2717_003b",
    }


def _kernel_elecom_fixup(data: bytes) -> bytes:
    """Linux hid-elecom.c mouse_button_fixup(rdesc, 12, 30, 14, 20, 8), re-implemented for the oracle."""
    rdesc = bytearray(data)
    if (
        rdesc[12] == 0x95
        and rdesc[14] == 0x75
        and rdesc[15] == 0x01
        and rdesc[20] == 0x29
        and rdesc[30] == 0x75
    ):
        rdesc[13] = rdesc[21] = 8
        rdesc[31] = 0
    return bytes(rdesc)


# Descriptor files our quirks recognise by their bytes, and how the oracle sees those devices.
ORACLE_FIXUPS = {"elecom_huge_m_ht1urbk_056e_010c": _kernel_elecom_fixup}


@dataclass(frozen=True)
class Oracle:
    """hid-tools' parse of a descriptor, and the vendor usages a quirk of ours maps to buttons."""

    rd: hidtools.hid.ReportDescriptor
    vendor_buttons: dict[int, int]

    @property
    def input_reports(self) -> Any:
        return self.rd.input_reports


def _load(path: Path) -> tuple[PointerLayout, Oracle]:
    data = read_descriptor_file(path)
    theirs = ORACLE_FIXUPS.get(path.stem, lambda d: d)(data)
    rd = hidtools.hid.ReportDescriptor.from_bytes(list(theirs))
    return parse_pointer_layout(data), Oracle(rd, ORACLE_VENDOR_BUTTONS.get(path.stem, {}))


def oracle(rd: Oracle, report: bytes, numbered: bool) -> PointerEvent:
    """What hid-tools reads from ``report``: axes by usage, buttons by Button-page usage (OR-ed)."""
    rid = report[0] if numbered else -1
    rep = rd.input_reports[rid]
    vendor_buttons = rd.vendor_buttons
    values = {"dx": 0, "dy": 0, "wheel": 0, "hwheel": 0}
    buttons = 0
    for f in rep.fields:
        if f.is_const or f.size == 0:
            continue
        if not f.type & 0x02:  # array: each value names a usage; only Button-page usages are buttons
            usages = f.usages or []
            for v in f.get_values(list(report)):
                assert isinstance(v, int)
                if f.logical_min <= v <= f.logical_max and v - f.logical_min < len(usages):
                    u = usages[v - f.logical_min]
                    if u >> 16 == 0x09 and u & 0xFFFF:
                        buttons |= 1 << ((u & 0xFFFF) - 1)
            continue
        assert f.count == 1  # hid-tools splits variable items into one field per usage
        (value,) = f.get_values(list(report))
        assert isinstance(value, int)
        if f.usage in AXIS_USAGES:
            values[AXIS_USAGES[f.usage]] = value
        elif f.usage >> 16 == 0x09 and value:
            buttons |= 1 << ((f.usage & 0xFFFF) - 1)
        elif f.usage in vendor_buttons and value:
            buttons |= 1 << (vendor_buttons[f.usage] - 1)
    return PointerEvent(None if rid == -1 else rid, buttons=buttons, **values)


@pytest.mark.parametrize("path", FILES, ids=NAMES)
def test_layout_offsets_match_hidtools_fields(path: Path) -> None:
    layout, rd = _load(path)
    for rid, rl in layout.reports.items():
        rep = rd.input_reports[-1 if rid is None else rid]
        assert rl.length == rep.size
        vendor = rd.vendor_buttons
        theirs = sorted(
            (f.start, f.size, f.usage, f.logical_min < 0 and f.size > 1)
            for f in rep.fields
            if not f.is_const
            and f.type & 0x02
            and (f.usage in AXIS_USAGES or f.usage >> 16 == 0x09 or f.usage in vendor)
        )
        ours = sorted((f.bit_offset, f.size, f.usage, f.signed) for f in rl.fields if not f.array)
        assert ours == theirs
        assert sorted(rl.padding) == sorted((f.start, f.size) for f in rep.fields if f.is_const and f.size)


@pytest.mark.parametrize("path", FILES, ids=NAMES)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_random_reports_decode_like_hidtools(path: Path, data: st.DataObject) -> None:
    layout, rd = _load(path)
    rl = data.draw(st.sampled_from(list(layout.reports.values())))
    body = data.draw(st.binary(min_size=rl.length, max_size=rl.length))
    report = bytes([rl.report_id]) + body[1:] if rl.report_id is not None else body
    assert decode(layout, report) == oracle(rd, report, layout.numbered)


@pytest.mark.parametrize("path", FILES, ids=NAMES)
@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_encoded_events_read_back_by_hidtools_and_decode(path: Path, data: st.DataObject) -> None:
    layout, rd = _load(path)
    rl = data.draw(st.sampled_from(list(layout.reports.values())))
    values = {}
    for role, name in (("x", "dx"), ("y", "dy"), ("wheel", "wheel"), ("hwheel", "hwheel")):
        f = rl.axis(role)
        values[name] = data.draw(st.integers(f.logical_min, f.logical_max)) if f else 0
    numbers = data.draw(st.sets(st.sampled_from(rl.button_numbers))) if rl.button_numbers else set()
    buttons = sum(1 << (n - 1) for n in numbers)
    event = PointerEvent(rl.report_id, buttons=buttons, **values)
    report = encode(layout, event)
    assert len(report) == rl.length
    assert oracle(rd, report, layout.numbered) == event
    assert decode(layout, report) == event


def test_negative_12_bit_values_c534() -> None:
    layout, rd = _load(DATA / "logitech_nano_receiver_c534_mouse.txt")
    # [id, btn lo, btn hi, X[7:0], X[11:8] | Y[3:0] << 4, Y[11:4], wheel, pan]; X = -3, Y = +5
    report = bytes.fromhex("02 05 00 fd 5f 00 ff 01")
    assert decode(layout, report) == PointerEvent(2, -3, 5, -1, 1, 0b101)
    assert oracle(rd, report, True) == PointerEvent(2, -3, 5, -1, 1, 0b101)
    # X = -2047 (0x801), Y = -1 (0xfff), buttons 16
    report = bytes.fromhex("02 00 80 01 f8 ff 00 00")
    assert decode(layout, report) == PointerEvent(2, -2047, -1, 0, 0, 1 << 15)
    assert oracle(rd, report, True) == decode(layout, report)
    # -2048 is outside the logical range but is what the bits say: decoded raw, like hid-tools
    report = bytes.fromhex("02 00 00 00 08 80 00 00")
    assert decode(layout, report) == PointerEvent(2, -2048, -2048, 0, 0, 0)
    assert oracle(rd, report, True) == decode(layout, report)


def test_16_bit_values_qmk_extended() -> None:
    layout, rd = _load(DATA / "qmk_extended_hires_16bit.txt")
    report = bytes.fromhex("81 0000 0180 ff7f 88ff 7800")
    assert decode(layout, report) == PointerEvent(None, -32767, 32767, -120, 120, 0b1000_0001)
    assert oracle(rd, report, False) == decode(layout, report)


def test_boot_like_report_and_repeated_last_usage_c077() -> None:
    layout, rd = _load(DATA / "logitech_c077_m105_bootlike.txt")
    assert decode(layout, bytes.fromhex("01 ff 01 00")) == PointerEvent(None, -1, 1, 0, 0, 0b001)
    # bits 3..7 repeat Button 3 (HID 1.11 6.2.2.8): they press button 3, as hid-tools and Linux read them
    assert decode(layout, bytes.fromhex("40 00 00 00")) == PointerEvent(None, 0, 0, 0, 0, 0b100)
    assert oracle(rd, bytes.fromhex("40 00 00 00"), False).buttons == 0b100
    assert encode(layout, PointerEvent(None, 0, 0, 0, 0, 0b100)) == bytes.fromhex("04 00 00 00")


def test_vendor_page_buttons_slimblade() -> None:
    layout, _rd = _load(DATA / "kensington_slimblade_047d_2041.txt")
    assert decode(layout, bytes.fromhex("00 00 00 00 01")) == PointerEvent(None, 0, 0, 0, 0, 0b0100)
    assert decode(layout, bytes.fromhex("00 00 00 00 02")) == PointerEvent(None, 0, 0, 0, 0, 0b1000)
    assert decode(layout, bytes.fromhex("03 02 fe 01 00")) == PointerEvent(None, 2, -2, 1, 0, 0b0011)
    # padding bits the descriptor calls constant are ignored
    assert decode(layout, bytes.fromhex("fc 00 00 00 fc")) == PointerEvent(None, 0, 0, 0, 0, 0)


def test_report_id_device_with_vendor_reports() -> None:
    layout, _rd = _load(DATA / "logitech_dj_paired_mouse_mse_plus_hidpp.txt")
    assert decode(layout, bytes.fromhex("02 01 00 0a 00 00 00 00")) == PointerEvent(2, 10, 0, 0, 0, 1)
    with pytest.raises(NotPointerReportError) as exc:
        decode(layout, bytes.fromhex("10 ff 00 00 00 00 00"))
    assert str(exc.value) == "report ID 0x10 is not a pointer report (pointer report IDs: 0x02)"
    with pytest.raises(UnknownReportError) as exc2:
        decode(layout, bytes.fromhex("05 00"))
    assert str(exc2.value) == (
        "unknown report ID 0x05 (the descriptor describes input report IDs 0x02, 0x10, 0x11, 0x20, 0x21)"
    )
    assert layout.is_pointer_report(bytes.fromhex("02 00"))
    assert not layout.is_pointer_report(bytes.fromhex("11 00"))
    assert not layout.is_pointer_report(b"")


def test_short_reports_are_errors_and_longer_ones_decode_their_described_bytes() -> None:
    c534, _ = _load(DATA / "logitech_nano_receiver_c534_mouse.txt")
    with pytest.raises(ReportLengthError) as exc:
        decode(c534, bytes.fromhex("02 00 00 00 00 00 00"))
    assert str(exc.value) == "report ID 0x02 is 8 bytes, got only 7"
    with pytest.raises(UnknownReportError) as exc2:
        decode(c534, b"")
    assert str(exc2.value) == "empty report (expected a report ID byte first)"
    # Linux hid-core zero-fills a short report before decoding; the live source does the same
    assert decode(c534, bytes.fromhex("02 01 00 fd 0f"), pad_short=True) == PointerEvent(2, -3, 0, 0, 0, 1)
    # hidraw passes on a longer report as the device sent it; the bytes beyond the layout are ignored
    assert decode(c534, bytes.fromhex("02 01 00 fd 0f 00 00 00 ff ff")) == PointerEvent(2, -3, 0, 0, 0, 1)
    ploopy, _ = _load(DATA / "qmk_ploopy_default_8bit.txt")
    assert decode(ploopy, bytes.fromhex("01 02 03 04 05 ff")) == PointerEvent(None, 2, 3, 4, 5, 1)
    with pytest.raises(ReportLengthError) as exc3:
        decode(ploopy, bytes(4))
    assert str(exc3.value) == "report is 5 bytes, got only 4"
    with pytest.raises(ReportLengthError) as exc4:
        decode(ploopy, b"")
    assert str(exc4.value) == "empty report (the report is 5 bytes)"
    with pytest.raises(ReportLengthError):
        decode(ploopy, b"", pad_short=True)


def test_encode_clamps_to_the_logical_range_and_drops_missing_buttons() -> None:
    layout, _ = _load(DATA / "logitech_nano_receiver_c534_mouse.txt")
    report = encode(layout, PointerEvent(None, 5000, -5000, 300, -300, (1 << 20) | 1))
    assert report == bytes.fromhex("02 01 00 ff 17 80 7f 81")
    assert decode(layout, report) == PointerEvent(2, 2047, -2047, 127, -127, 1)
    ploopy, _ = _load(DATA / "qmk_ploopy_default_8bit.txt")
    assert encode(ploopy, PointerEvent(None, -128, 127, 0, 0, 0b11111)) == bytes.fromhex("1f 81 7f 00 00")
    with pytest.raises(UnknownReportError) as exc:
        encode(ploopy, PointerEvent(2, 0, 0, 0, 0, 0))
    assert str(exc.value) == "the descriptor has no report IDs, got report ID 0x02"


def test_button_numbers() -> None:
    assert button_numbers(0) == []
    assert button_numbers(0b1) == [1]
    assert button_numbers(0b1010_0101) == [1, 3, 6, 8]
    assert button_numbers(1 << 15) == [16]


@pytest.mark.parametrize("path", FILES, ids=NAMES)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_decode_encode_decode_is_stable_up_to_clamping(path: Path, data: st.DataObject) -> None:
    layout, _ = _load(path)
    rl = data.draw(st.sampled_from(list(layout.reports.values())))
    body = bytearray(data.draw(st.binary(min_size=rl.length, max_size=rl.length)))
    if rl.report_id is not None:
        body[0] = rl.report_id
    event = decode(layout, bytes(body))
    again = decode(layout, encode(layout, event))
    assert again == PointerEvent(
        event.report_id,
        _clamp(rl, "x", event.dx),
        _clamp(rl, "y", event.dy),
        _clamp(rl, "wheel", event.wheel),
        _clamp(rl, "hwheel", event.hwheel),
        event.buttons,
    )


def _clamp(rl: ReportLayout, role: str, value: int) -> int:
    f = rl.axis(role)
    return 0 if f is None else min(max(value, f.logical_min), f.logical_max)
