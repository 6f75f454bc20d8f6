"""The axis layout of multi-axis controllers, joysticks and game pads, from real descriptors, with hid-tools'
parser as the independent oracle (every file in tests/data/hid-descriptors/axes/ is checked)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import hidtools.hid
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.hid.axes import deflection, hat_direction
from bridge.hid.axis_decode import AxisState, OutsideCollectionError, decode_axes
from bridge.hid.axis_layout import (
    AXIS_NAMES,
    HAT_SWITCH,
    AxisLayout,
    NoAxisCollectionError,
    parse_axis_layout,
)
from bridge.hid.decode import ReportLengthError, UnknownReportError
from bridge.hid.descriptor_file import read_descriptor_file
from bridge.hid.input_layout import NoInputCollectionError, layout_kind, parse_input_layout
from bridge.hid.kind import DeviceKind
from bridge.hid.layout import NoPointerCollectionError, PointerLayout

AXES_DATA = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors" / "axes"
FILES = sorted(AXES_DATA.glob("*.txt"))
NAMES = [p.stem for p in FILES]

SPACENAV = "3dconnexion_spacenavigator_046d_c626"
SPACENAV_228 = "3dconnexion_spacenavigator_228_046d_c626"
SPACEMOUSE_WIRELESS = "3dconnexion_spacemouse_wireless_256f_c62e"
DS4 = "sony_dualshock4_usb_054c_05c4"
WINGMAN = "logitech_wingman_force_3d_046d_c283"
RAPTOR = "frtec_raptor_mach2_11c0_5606"
ASUS = "asus_gamepad_18d1_2c40"


def desc(name: str) -> bytes:
    return read_descriptor_file(AXES_DATA / f"{name}.txt")


def layout_of(name: str) -> AxisLayout:
    lay = parse_input_layout(desc(name))
    assert isinstance(lay, AxisLayout)
    return lay


def test_the_folder_holds_the_known_descriptors() -> None:
    assert set(NAMES) >= {SPACENAV, SPACENAV_228, SPACEMOUSE_WIRELESS, DS4, WINGMAN, RAPTOR, ASUS}


def test_every_file_names_its_source() -> None:
    for p in FILES:
        head = [ln for ln in p.read_text().splitlines() if ln.startswith("#")]
        assert any("Source:" in ln for ln in head), p.name
        assert any(ln.startswith("# length:") for ln in head), p.name


def test_kinds_from_the_top_level_collection() -> None:
    kinds = {name: layout_of(name).kind for name in NAMES}
    assert kinds[SPACENAV] is kinds[SPACENAV_228] is kinds[SPACEMOUSE_WIRELESS] is DeviceKind.MULTI_AXIS
    assert kinds[DS4] is kinds[ASUS] is DeviceKind.GAMEPAD
    assert kinds[WINGMAN] is kinds[RAPTOR] is DeviceKind.JOYSTICK
    assert layout_of(SPACENAV).application_usage == 0x00010008


def test_spacenavigator_split_reports_relative_flag_and_ranges() -> None:
    lay = layout_of(SPACENAV)
    assert lay.numbered and lay.axis_names == ("x", "y", "z", "rx", "ry", "rz")
    r1, r2, r3 = lay.reports[1], lay.reports[2], lay.reports[3]
    assert [
        (a.name, a.bit_offset, a.size, a.signed, a.logical_min, a.logical_max, a.relative) for a in r1.axes
    ] == [
        ("x", 8, 16, True, -350, 350, True),
        ("y", 24, 16, True, -350, 350, True),
        ("z", 40, 16, True, -350, 350, True),
    ]
    assert [a.name for a in r2.axes] == ["rx", "ry", "rz"] and r2.length == 7
    assert r3.axes == () and r3.button_numbers == (1, 2) and r3.length == 3
    assert r1.button_mask == 0 and r1.hat is None
    assert lay.axis_field("rz").physical_min == -1400 and lay.axis_field("x").unit_exponent == -4
    assert dict(lay.other_reports) == {}


def test_spacemouse_wireless_all_six_absolute_in_report_1() -> None:
    lay = layout_of(SPACEMOUSE_WIRELESS)
    assert [(a.name, a.bit_offset, a.relative) for a in lay.reports[1].axes] == [
        ("x", 8, False), ("y", 24, False), ("z", 40, False), ("rx", 56, False), ("ry", 72, False),
        ("rz", 88, False),
    ]  # fmt: skip
    assert lay.reports[0x17].axes == () and lay.reports[0x17].button_mask == 0  # battery report


def test_dualshock4_sticks_hat_triggers_buttons() -> None:
    lay = layout_of(DS4)
    r = lay.reports[1]
    assert r.length == 64
    assert [(a.name, a.bit_offset, a.logical_min, a.logical_max) for a in r.axes] == [
        ("x", 8, 0, 255), ("y", 16, 0, 255), ("z", 24, 0, 255), ("rz", 32, 0, 255),
        ("rx", 64, 0, 255), ("ry", 72, 0, 255),
    ]  # fmt: skip
    assert r.hat is not None
    assert (r.hat.bit_offset, r.hat.size, r.hat.logical_min, r.hat.logical_max, r.hat.null_state) == (
        40,
        4,
        0,
        7,
        True,
    )
    assert r.button_numbers == tuple(range(1, 15))
    assert r.ignored == ((0xFF000020, 58, 6), (0xFF000021, 80, 54 * 8))  # 54 vendor bytes, one entry
    assert 5 not in lay.reports and lay.other_reports == {}


def test_wingman_unnumbered_joystick_with_vendor_nibble_and_slider() -> None:
    lay = layout_of(WINGMAN)
    assert not lay.numbered
    r = lay.reports[None]
    assert r.length == 7
    assert [(a.name, a.bit_offset, a.size) for a in r.axes] == [
        ("x", 0, 8), ("y", 8, 8), ("rz", 24, 8), ("slider", 40, 8)
    ]  # fmt: skip
    assert r.hat is not None and (r.hat.bit_offset, r.hat.positions) == (20, 8)
    assert r.button_numbers == (1, 2, 3, 4, 5, 6, 7)
    assert r.ignored == ((0xFF000001, 16, 4), (0xFF000001, 48, 8))
    assert r.padding == ((39, 1),)


def test_raptor_repeated_button_usage_and_16_bit_hat() -> None:
    lay = layout_of(RAPTOR)
    r = lay.reports[1]
    assert lay.axis_names == ("x", "y", "rx", "z", "rz", "ry", "slider")
    assert r.axis("x") is not None and (r.axis("x").logical_max, r.axis("rx").logical_max) == (2047, 1023)  # type: ignore[union-attr]
    assert r.button_numbers == tuple(range(1, 30))  # controls 30..128 repeat Button 29
    assert r.hat is not None and (r.hat.size, r.hat.positions, r.hat.physical_max) == (16, 240, 360)
    # bit 28 of the button field (Button 29) and bit 100 (a repeat of it) both press button 29
    for bit in (28, 100):
        report = bytearray(64)
        report[0] = 1
        report[17 + bit // 8] |= 1 << (bit % 8)
        assert decode_axes(lay, bytes(report)).buttons == 1 << 28


def test_asus_brake_accelerator_and_consumer_controls_not_buttons() -> None:
    lay = layout_of(ASUS)
    r = lay.reports[1]
    assert [a.name for a in r.axes] == ["x", "y", "z", "rz", "brake", "accelerator"]
    assert r.button_numbers == (1, 2, 4, 5, 7, 8, 13, 14, 15)
    assert [u for u, _o, _s in r.ignored] == [0x000C0224, 0x000C0223]  # AC Back, AC Home
    assert lay.other_reports == {3: 8}  # the Consumer Control application's battery report


def test_a_descriptor_with_a_mouse_keeps_the_pointer_layout() -> None:
    mouse = bytes.fromhex(
        "05010902a1010901a100050919012903150025019503750181029501750581030501093009311581257f750895028106c0c0"
    )
    joystick = bytes.fromhex(
        "05010904a10109300931150026ff00750895028102093915002507750495018142750495018103c0"
    )
    assert isinstance(parse_input_layout(mouse + joystick), PointerLayout)
    both = parse_input_layout(mouse + joystick, collection=(1, 4))
    assert isinstance(both, AxisLayout) and both.kind is DeviceKind.JOYSTICK
    assert isinstance(parse_input_layout(mouse + joystick, collection=(1, 2)), PointerLayout)
    assert layout_kind(parse_input_layout(joystick)) is DeviceKind.JOYSTICK
    assert layout_kind(parse_input_layout(mouse)) is DeviceKind.POINTER


def test_no_collection_errors_say_what_is_there() -> None:
    keyboard = bytes.fromhex(
        "05010906a101050719e029e71500250175019508810295017508810395067508150025650507190029658100c0"
    )
    with pytest.raises(NoInputCollectionError) as exc:
        parse_input_layout(keyboard)
    assert str(exc.value) == (
        "no mouse collection (usage page 0x01, usage 0x02) with input controls in the descriptor, nor a "
        "multi-axis controller (0x08), joystick (0x04) or game pad (0x05) one; application collections: "
        "0x00010006"
    )
    assert isinstance(exc.value, NoPointerCollectionError) and isinstance(exc.value, NoAxisCollectionError)
    with pytest.raises(NoAxisCollectionError) as exc2:
        parse_axis_layout(desc(DS4), usage=0x00010008)
    assert str(exc2.value) == (
        "no Multi-axis Controller collection (0x00010008) with input controls in the descriptor; "
        "application collections: 0x00010005"
    )


def test_a_joysticks_relative_axis_is_not_a_deflection_but_a_multi_axis_one_is() -> None:
    body = "a101 09300931 1581257f 7508 9502 8106 c0"
    joystick = parse_axis_layout(bytes.fromhex("05010904" + body.replace(" ", "")))
    spacemouse = parse_axis_layout(bytes.fromhex("05010908" + body.replace(" ", "")))
    assert joystick.axis_names == () and [u for u, _o, _s in joystick.reports[None].ignored] == [
        0x10030,
        0x10031,
    ]
    assert spacemouse.axis_names == ("x", "y")


def test_repeated_and_twice_declared_usages() -> None:
    # X, Y declared, 4 controls: the last two repeat Y (ignored); then Slider declared twice: slider, slider2
    d = bytes.fromhex(
        "05010904a101 09300931 150026ff00 7508 9504 8102 09360936 9502 8102 c0".replace(" ", "")
    )
    lay = parse_axis_layout(d)
    r = lay.reports[None]
    assert [(a.name, a.bit_offset) for a in r.axes] == [("x", 0), ("y", 8), ("slider", 32), ("slider2", 40)]
    assert r.ignored == ((0x10031, 16, 16),)  # the two repeats, merged


# -- hid-tools as the oracle -----------------------------------------------------------------------------


def _oracle_fields(data: bytes) -> dict[tuple[int | None, int], list[Any]]:
    """hid-tools' non-constant input fields by (report ID, usage), in order."""
    rd = hidtools.hid.ReportDescriptor.from_bytes(list(data))
    out: dict[tuple[int | None, int], list[Any]] = {}
    for rid, rep in rd.input_reports.items():
        for f in rep.fields:
            if not f.is_const:
                out.setdefault((None if rid < 0 else rid, int(f.usage)), []).append(f)
    return out


@pytest.mark.parametrize("name", NAMES)
def test_axes_and_hat_sit_where_hid_tools_puts_them(name: str) -> None:
    data = desc(name)
    lay = layout_of(name)
    oracle = _oracle_fields(data)
    for rid, r in lay.reports.items():
        for a in r.axes:
            fields = oracle[(rid, a.usage)]
            assert any(
                (f.start, f.size, f.logical_min, f.logical_max)
                == (a.bit_offset, a.size, a.logical_min, a.logical_max)
                for f in fields
            ), (name, a)
        if r.hat is not None:
            f = oracle[(rid, HAT_SWITCH)][0]
            assert (f.start, f.size, f.logical_min, f.logical_max) == (
                r.hat.bit_offset, r.hat.size, r.hat.logical_min, r.hat.logical_max
            )  # fmt: skip
        # every absolute axis hid-tools sees in the report is one of ours (relative ones only on multi-axis)
        for (orid, usage), fields in oracle.items():
            if (
                orid == rid
                and usage in AXIS_NAMES
                and not (fields[0].type & 0x04 and lay.kind is not DeviceKind.MULTI_AXIS)
            ):
                assert any(a.usage == usage for a in r.axes), (name, hex(usage))


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_random_reports_decode_as_hid_tools_reads_them(name: str, data: st.DataObject) -> None:
    lay = layout_of(name)
    oracle = _oracle_fields(desc(name))
    rid = data.draw(st.sampled_from(sorted(lay.reports, key=lambda r: -1 if r is None else r)))
    r = lay.reports[rid]
    body = data.draw(
        st.binary(
            min_size=r.length - (1 if lay.numbered else 0), max_size=r.length - (1 if lay.numbered else 0)
        )
    )
    report = (bytes([rid]) if rid is not None else b"") + body
    ev = decode_axes(lay, report)
    for a in r.axes:
        f = next(f for f in oracle[(rid, a.usage)] if f.start == a.bit_offset)
        value = int(f.get_values(list(report))[0])
        if a.null_state and not a.logical_min <= value <= a.logical_max:
            assert a.name not in ev.raw
            continue
        assert ev.raw[a.name] == value
        assert ev.deflections[a.name] == deflection(value, a.logical_min, a.logical_max)
    if r.hat is not None:
        f = oracle[(rid, HAT_SWITCH)][0]
        assert ev.hat == hat_direction(int(f.get_values(list(report))[0]), r.hat.logical_min, r.hat.positions)
    else:
        assert ev.hat is None
    expected = 0  # every Button-page control hid-tools reads as non-zero presses its button
    for (orid, usage), fields in oracle.items():
        is_button = orid == rid and usage >> 16 == 0x09 and usage & 0xFFFF
        if is_button and any(int(v) for f in fields for v in f.get_values(list(report))):
            expected |= 1 << ((usage & 0xFFFF) - 1)
    assert ev.buttons == expected


# -- decoding: exact values and errors --------------------------------------------------------------------


def test_spacenavigator_report_halves_and_the_state_they_leave() -> None:
    lay = layout_of(SPACENAV)
    state = AxisState(lay)
    assert state.axes == dict.fromkeys(("x", "y", "z", "rx", "ry", "rz"), 0.0) and state.hat is None
    ev1 = decode_axes(lay, bytes.fromhex("01 5e 01 a2 fe af 00"))  # X +350, Y -350, Z +175
    assert ev1.raw == {"x": 350, "y": -350, "z": 175} and ev1.deflections == {"x": 1.0, "y": -1.0, "z": 0.5}
    state.apply(ev1)
    ev2 = decode_axes(lay, bytes.fromhex("02 00 00 e2 ff 00 00"))  # the capture's Ry -30
    assert ev2.raw == {"rx": 0, "ry": -30, "rz": 0}
    state.apply(ev2)
    assert state.axes == {"x": 1.0, "y": -1.0, "z": 0.5, "rx": 0.0, "ry": -30 / 350, "rz": 0.0}
    ev3 = decode_axes(lay, bytes.fromhex("03 02 00"))
    assert (ev3.raw, ev3.buttons, ev3.button_mask) == ({}, 0b10, 0b11)
    state.apply(ev3)
    assert state.buttons == 0b10 and state.axes["x"] == 1.0  # a button report moves no axis
    state.apply(decode_axes(lay, bytes.fromhex("01 00 00 00 00 00 00")))
    assert state.axes == {"x": 0.0, "y": 0.0, "z": 0.0, "rx": 0.0, "ry": -30 / 350, "rz": 0.0}
    state.reset()
    assert set(state.axes.values()) == {0.0} and state.buttons == 0


def test_values_beyond_the_logical_range_clamp_or_are_null() -> None:
    lay = layout_of(SPACENAV)
    ev = decode_axes(lay, bytes.fromhex("01 ff 7f 00 80 00 00"))  # +32767, -32768: outside -350..350
    assert ev.deflections == {"x": 1.0, "y": -1.0, "z": 0.0}
    ds4 = layout_of(DS4)
    base = bytearray(64)
    base[0] = 1
    base[5] = 0x08  # hat 8: the Null State
    assert decode_axes(ds4, bytes(base)).hat == 0
    base[5] = 0x06  # hat 6: left
    assert decode_axes(ds4, bytes(base)).hat == 7
    nulled = parse_axis_layout(
        bytes.fromhex("05010904a101093015002564750895018142c0")
    )  # X 0..100, Null State
    assert decode_axes(nulled, bytes([101])).raw == {}
    assert decode_axes(nulled, bytes([75])).deflections == {"x": 0.5}


def test_decode_errors_are_precise() -> None:
    lay = layout_of(ASUS)
    outside = r"^report ID 0x03 is not a report of the gamepad collection \(its report IDs: 0x01\)$"
    with pytest.raises(OutsideCollectionError, match=outside):
        decode_axes(lay, bytes(8).replace(b"\x00", b"\x03", 1))
    unknown = r"^unknown report ID 0x07 \(the descriptor describes input report IDs 0x01, 0x03\)$"
    with pytest.raises(UnknownReportError, match=unknown):
        decode_axes(lay, b"\x07\x00")
    with pytest.raises(ReportLengthError, match=r"^report ID 0x01 is 9 bytes, got only 4$"):
        decode_axes(lay, b"\x01\x00\x00\x00")
    assert decode_axes(lay, b"\x01\x00\x00\x00", pad_short=True).raw["x"] == 0
    wingman = layout_of(WINGMAN)
    with pytest.raises(ReportLengthError, match=r"^report is 7 bytes, got only 3$"):
        decode_axes(wingman, b"\x00\x00\x00")
    with pytest.raises(ReportLengthError, match=r"^empty report \(the report is 7 bytes\)$"):
        decode_axes(wingman, b"")
    assert decode_axes(wingman, bytes(9)).raw["x"] == 0  # longer than described: the described bytes
