"""The simulated trackball's reports (hid-tools layout) against the bridge's own decoder: an
independent cross-check over every descriptor in the shared data, plus exact bytes."""

from __future__ import annotations

from pathlib import Path

import pytest
from firmware_sim.errors import SimInputError
from firmware_sim.trackball.descriptor_file import load_descriptor
from firmware_sim.trackball.encoder import (
    USAGE_AC_PAN,
    USAGE_WHEEL,
    USAGE_X,
    USAGE_Y,
    MotionStep,
    ReportEncoder,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.hid.decode import decode
from bridge.hid.layout import parse_pointer_layout

DATA = Path(__file__).resolve().parents[2] / "data" / "hid-descriptors"
DESCRIPTORS = sorted(DATA.glob("*.txt"))


def test_the_shared_descriptors_are_there() -> None:
    assert len(DESCRIPTORS) >= 8  # further descriptors dropped into the folder are tested too


@pytest.mark.parametrize("path", DESCRIPTORS, ids=lambda p: p.stem)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_hidtools_reports_decode_to_the_same_motion_in_bridge(path: Path, data: st.DataObject) -> None:
    desc = load_descriptor(path)
    enc = ReportEncoder(desc, name=path.name)

    def draw(usage: int) -> int:
        span = enc.logical_range(usage)
        return 0 if span is None else data.draw(st.integers(*span))

    mask = enc.button_mask
    step = MotionStep(
        dx=draw(USAGE_X),
        dy=draw(USAGE_Y),
        wheel=draw(USAGE_WHEEL),
        hwheel=draw(USAGE_AC_PAN),
        buttons=data.draw(st.integers(0, mask)) & mask,
    )
    report = enc.encode(step)
    assert len(report) == enc.size
    ev = decode(parse_pointer_layout(desc), report)
    assert ev.report_id == enc.report_id
    assert (ev.dx, ev.dy, ev.wheel, ev.hwheel, ev.buttons) == (
        step.dx,
        step.dy,
        step.wheel,
        step.hwheel,
        step.buttons,
    )


def test_exact_bytes_12_bit_negative_with_report_id() -> None:
    enc = ReportEncoder(load_descriptor(DATA / "logitech_nano_receiver_c534_mouse.txt"))
    assert (enc.report_id, enc.size) == (2, 8)
    step = MotionStep(dx=-3, dy=-2047, wheel=-1, hwheel=2, buttons=0b101)
    assert enc.encode(step).hex() == "020500fd1f80ff02"


def test_exact_bytes_vendor_page_buttons_without_report_id() -> None:
    enc = ReportEncoder(load_descriptor(DATA / "kensington_slimblade_047d_2041.txt"))
    assert (enc.report_id, enc.size, enc.button_mask) == (None, 5, 0b11)
    step = MotionStep(dx=-3, dy=5, wheel=-1, buttons=0b11, usages={0xFF000002: 1})
    assert enc.encode(step) == bytes([0x03, 0xFD, 0x05, 0xFF, 0x02])


def test_repeated_usage_is_written_once() -> None:
    # c077: Usage Maximum 3 but Report Count 8: bits 3..7 repeat Button 3; only the first is set
    enc = ReportEncoder(load_descriptor(DATA / "logitech_c077_m105_bootlike.txt"))
    assert enc.encode(MotionStep(buttons=0b100, dx=1)) == bytes([0x04, 0x01, 0x00, 0x00])


def test_dj_descriptor_picks_the_mouse_report_not_hidpp() -> None:
    enc = ReportEncoder(load_descriptor(DATA / "logitech_dj_paired_mouse_mse_plus_hidpp.txt"))
    assert (enc.report_id, enc.size) == (2, 8)
    with pytest.raises(SimInputError, match=r"^d: no input report with ID 9 \(IDs: 2, 16, 17, 32, 33\)$"):
        ReportEncoder(load_descriptor(DATA / "logitech_dj_paired_mouse_mse_plus_hidpp.txt"), 9, "d")


@pytest.mark.parametrize(
    ("step", "message"),
    [
        (MotionStep(dx=128), "m.jsonl:3: X = 128 is outside the field's logical range -127..127"),
        (MotionStep(dy=-128), "m.jsonl:3: Y = -128 is outside the field's logical range -127..127"),
        (MotionStep(hwheel=1), "m.jsonl:3: the report has no field for usage AC Pan"),
        (MotionStep(buttons=0b100), "m.jsonl:3: the report has no field for usage Button 3"),
        (MotionStep(usages={0xFF000009: 1}), "m.jsonl:3: the report has no field for usage 0xff00:0x0009"),
    ],
)
def test_encode_errors_name_the_line_and_field(step: MotionStep, message: str) -> None:
    enc = ReportEncoder(load_descriptor(DATA / "kensington_slimblade_047d_2041.txt"))
    with pytest.raises(SimInputError) as exc:
        enc.encode(step, "m.jsonl:3")
    assert str(exc.value) == message


def test_not_a_pointer_descriptor() -> None:
    keyboardish = bytes.fromhex("05010906a101050719e029e715002501750195088102950175088101c0")
    with pytest.raises(SimInputError, match=r"^kbd: no input report holds both X and Y \(not a pointer\)$"):
        ReportEncoder(keyboardish, name="kbd")
    with pytest.raises(SimInputError, match=r"^bad: hid-tools cannot parse the descriptor: "):
        ReportEncoder(bytes.fromhex("05010906a101810103c0"), name="bad")


def test_a_motion_spread_over_two_reports_is_sent_as_both() -> None:
    # Xiaomi MI dongle: buttons and wheels in report 1, 12-bit X/Y in report 2 (kernel selftest device).
    enc = ReportEncoder(load_descriptor(DATA / "xiaomi_mi_dongle_wireless_mouse_2717_003b.txt"))
    assert enc.report_id == 2 and [c.report_id for c in enc.companions] == [1]
    step = MotionStep(dx=-3, dy=5, wheel=-1, hwheel=2, buttons=0b101)
    assert enc.encode_all(step) == [bytes.fromhex("02 fd 5f 00"), bytes.fromhex("01 05 ff 02")]
    # a release is a report too: the button report goes out with every step
    assert enc.encode_all(MotionStep(dx=1)) == [bytes.fromhex("02 01 00 00"), bytes.fromhex("01 00 00 00")]
    single = ReportEncoder(load_descriptor(DATA / "logitech_nano_receiver_c534_mouse.txt"))
    assert single.companions == ()
    assert single.encode_all(MotionStep(dx=1)) == [single.encode(MotionStep(dx=1))]
