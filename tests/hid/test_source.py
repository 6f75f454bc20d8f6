"""Unit tests of the input source's pieces: framing of concatenated reads, backoff, raw keeping."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.hid.descriptor_file import read_descriptor_file
from bridge.hid.fake import FakeClock, FakeDeviceSpec, FakeHidBackend
from bridge.hid.layout import parse_pointer_layout
from bridge.hid.select import parse_selector
from bridge.hid.source import Backoff, HidrawSource, TimedReport, split_reports

SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
NANO = bytes.fromhex(
    "05010902a10185020901a1000509190129101500250195107501810205011601f826ff07750c95020930093181061581"
    "257f7508950109388106050c0a380295018106c0c0"
)
# A nano-receiver mouse collection plus a HID++ short report (ID 0x10, 7 bytes) on the same node.
HIDPP_SHORT = bytes.fromhex("0600ff0901a1018510750895060901810009019100c0")


def test_split_reports_unnumbered() -> None:
    layout = parse_pointer_layout(SLIMBLADE)
    one = bytes([1, 2, 3, 4, 0])
    assert split_reports(layout, one) == [one]
    assert split_reports(layout, one + bytes(5) + one) == [one, bytes(5), one]
    odd = one + b"\x01"
    assert split_reports(layout, odd) == [odd]  # does not split cleanly: left for the decoder to reject


def test_split_reports_numbered_with_other_report_ids() -> None:
    layout = parse_pointer_layout(NANO + HIDPP_SHORT)
    mouse = bytes([2, 1, 0, 5, 0, 0, 0, 0])
    hidpp = bytes([0x10, 1, 2, 3, 4, 5, 6])
    assert split_reports(layout, mouse) == [mouse]
    assert split_reports(layout, mouse + hidpp + mouse) == [mouse, hidpp, mouse]
    assert split_reports(layout, mouse + b"\x09\x01") == [mouse, b"\x09\x01"]  # unknown ID: rest as one
    assert split_reports(layout, mouse[:5]) == [mouse[:5]]


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(-127, 127), st.integers(-127, 127), st.integers(0, 3)), min_size=1, max_size=20
    )
)
def test_split_then_sum_equals_one_report_per_read(moves: list[tuple[int, int, int]]) -> None:
    """umockdev may hand several reports to one read; the batch must not depend on how they were framed."""
    reports = [bytes([b, dx & 0xFF, dy & 0xFF, 0, 0]) for dx, dy, b in moves]
    layout = parse_pointer_layout(SLIMBLADE)
    assert split_reports(layout, b"".join(reports)) == reports


def test_backoff_sequence_and_reset() -> None:
    b = Backoff(initial=0.05, factor=3.0, maximum=1.0)
    assert [b.next_delay() for _ in range(5)] == [0.05, pytest.approx(0.15), pytest.approx(0.45), 1.0, 1.0]
    b.reset()
    assert b.next_delay() == 0.05
    with pytest.raises(ValueError, match="backoff needs"):
        Backoff(initial=0.0)


def test_keep_raw_keeps_every_report_with_its_read_time() -> None:
    clock = FakeClock(5.0)
    backend = FakeHidBackend(clock)
    path = backend.add_device(FakeDeviceSpec(NANO + HIDPP_SHORT, 0x046D, 0xC534))
    src = HidrawSource(parse_selector("mouse"), backend, clock, keep_raw=True, access=backend.access)
    src.open()
    assert src.descriptor == NANO + HIDPP_SHORT
    backend.schedule(path, 5.25, bytes([2, 0, 0, 3, 0, 0, 0, 0]))
    backend.schedule(path, 5.5, bytes([0x10, 1, 2, 3, 4, 5, 6]))
    assert src.wait(1.0)
    clock.advance(0.5)
    batch = src.drain()
    assert batch.raw == (
        TimedReport(5.25, bytes([2, 0, 0, 3, 0, 0, 0, 0])),
        TimedReport(5.75, bytes([0x10, 1, 2, 3, 4, 5, 6])),
    )
    assert (batch.dx, batch.reports, batch.ignored, batch.t_first, batch.t_last) == (3, 1, 1, 5.25, 5.25)


def test_close_then_drain_is_empty_and_does_not_rescan() -> None:
    clock = FakeClock()
    backend = FakeHidBackend(clock)
    path = backend.add_device(FakeDeviceSpec(SLIMBLADE, 0x047D, 0x2041))
    src = HidrawSource(parse_selector("047d:2041"), backend, clock)
    src.open()
    assert src.connected and backend.open_handles(path) == 1
    src.close()
    assert not src.connected and backend.open_handles(path) == 0
    calls = backend.enumerate_calls
    clock.advance(10.0)
    batch = src.drain()
    assert (batch.connected, batch.lost, batch.resumed, batch.reports) == (False, False, False, 0)
    assert backend.enumerate_calls == calls
    assert src.wait(1.0) is False


def test_several_matches_open_the_first_pointer() -> None:
    clock = FakeClock()
    backend = FakeHidBackend(clock)
    backend.add_device(FakeDeviceSpec(HIDPP_SHORT + b"", 0x046D, 0xC534, usages=((0xFF00, 1),), interface=2))
    backend.add_device(FakeDeviceSpec(NANO, 0x046D, 0xC534, usages=((1, 2),), interface=1))
    src = HidrawSource(parse_selector("046d:c534"), backend, clock)
    assert [c.path for c in src.candidates()] == [b"/dev/hidraw1", b"/dev/hidraw0"]
    src.open()
    assert src.device is not None and src.device.path == b"/dev/hidraw1"


@pytest.mark.hw
def test_real_trackball_opens_and_drains(hw_hid: str) -> None:
    """Opt-in (``--hw-hid VID:PID``): the real device opens, its descriptor parses, a drain works."""
    src = HidrawSource(parse_selector(hw_hid))
    src.open()
    try:
        assert src.layout is not None and src.device is not None
        src.wait(0.2)
        batch = src.drain()
        assert batch.connected and not batch.lost
    finally:
        src.close()


DATA = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors"
MI_DONGLE = read_descriptor_file(DATA / "xiaomi_mi_dongle_wireless_mouse_2717_003b.txt")


def test_buttons_held_in_one_report_survive_motion_in_another() -> None:
    # The MI dongle sends buttons+wheel in report 1 and X/Y in report 2: report 2 says nothing about buttons.
    clock = FakeClock()
    backend = FakeHidBackend(clock)
    path = backend.add_device(FakeDeviceSpec(MI_DONGLE, 0x2717, 0x003B))
    src = HidrawSource(parse_selector("2717:003b"), backend, clock, stream_reads=False)
    src.open()
    backend.schedule(path, 0.001, bytes.fromhex("01 01 00 00"))  # button 1 down
    backend.schedule(path, 0.002, bytes.fromhex("02 fd ff ff"))  # X -3, Y -1
    backend.schedule(path, 0.003, bytes.fromhex("02 05 00 00"))  # X +5
    clock.advance(0.01)
    batch = src.drain()
    assert (batch.dx, batch.dy, batch.buttons, batch.pressed, batch.released) == (2, -1, 1, 1, 0)
    backend.schedule(path, 0.011, bytes.fromhex("02 01 00 00"))
    backend.schedule(path, 0.012, bytes.fromhex("01 00 ff 00"))  # button 1 up, wheel -1
    clock.advance(0.01)
    batch = src.drain()
    assert (batch.dx, batch.wheel, batch.buttons, batch.pressed, batch.released) == (1, -1, 0, 0, 1)


def test_a_longer_report_is_one_report_and_a_short_one_is_zero_filled(
    caplog: pytest.LogCaptureFixture,
) -> None:
    clock = FakeClock()
    backend = FakeHidBackend(clock)
    path = backend.add_device(FakeDeviceSpec(NANO, 0x046D, 0xC534))
    src = HidrawSource(parse_selector("046d:c534"), backend, clock, stream_reads=False)
    src.open()
    report = bytes([2, 0, 0, 3, 0, 0, 0, 0])
    backend.schedule(path, 0.001, report + report)  # 16 bytes in one read: one (padded) report, not two
    backend.schedule(path, 0.002, bytes([2, 1, 0, 4]))  # short: zero-filled like Linux hid-core
    clock.advance(0.01)
    with caplog.at_level("WARNING", logger="bridge.hid.source"):
        batch = src.drain()
    assert (batch.dx, batch.reports, batch.ignored, batch.buttons) == (7, 2, 0, 1)
    warnings = [r.getMessage() for r in caplog.records if "descriptor says" in r.getMessage()]
    assert len(warnings) == 1  # once per report ID
    assert "sends 16-byte reports where its descriptor says 8" in warnings[0]


def test_umockdev_stream_reads_are_split() -> None:
    clock = FakeClock()
    backend = FakeHidBackend(clock)
    path = backend.add_device(FakeDeviceSpec(NANO, 0x046D, 0xC534))
    src = HidrawSource(parse_selector("046d:c534"), backend, clock, stream_reads=True)
    src.open()
    report = bytes([2, 0, 0, 3, 0, 0, 0, 0])
    backend.schedule(path, 0.001, report + report)
    clock.advance(0.01)
    assert (src.drain().dx, src.drain().reports) == (6, 0)


def test_absolute_axes_become_changes_since_the_previous_report() -> None:
    # A tablet-like Mouse collection: absolute 16-bit X/Y 0..32767 (as QEMU's USB tablet declares them).
    tablet = bytes.fromhex(
        "05010902a1010901a100050919012903150025019503750181029501750581030501093009311500"
        "26ff7f350046ff7f7510950281020938158125 7f750895018106c0c0".replace(" ", "")
    )
    clock = FakeClock()
    backend = FakeHidBackend(clock)
    path = backend.add_device(FakeDeviceSpec(tablet, 0x0627, 0x0001))
    src = HidrawSource(parse_selector("0627:0001"), backend, clock, stream_reads=False)
    src.open()
    assert src.layout is not None and src.layout.reports[None].absolute_axes == ("x", "y")
    backend.schedule(path, 0.001, bytes.fromhex("00 00 10 00 20 00"))  # at (4096, 8192): no motion yet
    backend.schedule(path, 0.002, bytes.fromhex("00 10 10 f0 1f 01"))  # (4112, 8176), wheel +1
    clock.advance(0.01)
    batch = src.drain()
    assert (batch.dx, batch.dy, batch.wheel, batch.reports) == (16, -16, 1, 2)
