"""The hidraw source against the fake backend: the paths umockdev cannot script.

Unplug, replug under a new node, read errors, timeouts, permission errors, drain summing, button
edges and the rescan backoff, all on a fake clock (no sleeps).
"""

from __future__ import annotations

import logging

import pytest

from bridge.hid.fake import HIDRAW_BUFFER_SIZE, FakeClock, FakeDeviceSpec, FakeHidBackend
from bridge.hid.select import parse_selector
from bridge.hid.source import Backoff, DeviceNotFoundError, DeviceOpenError, HidPermissionError, HidrawSource

# Kensington SlimBlade 047d:2041: no report ID, 5 bytes: buttons 1-2, X, Y, Wheel (int8), vendor buttons.
SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
# Logitech nano receiver 046d:c534 mouse collection: report ID 2, 16 buttons, 12-bit X/Y, wheel, AC Pan.
NANO = bytes.fromhex(
    "05010902a10185020901a1000509190129101500250195107501810205011601f826ff07750c95020930093181061581"
    "257f7508950109388106050c0a380295018106c0c0"
)


def slim(buttons: int = 0, dx: int = 0, dy: int = 0, wheel: int = 0, vendor: int = 0) -> bytes:
    return bytes([buttons & 3, dx & 0xFF, dy & 0xFF, wheel & 0xFF, vendor & 3])


def nano(buttons: int = 0, dx: int = 0, dy: int = 0, wheel: int = 0, pan: int = 0) -> bytes:
    xy = (dx & 0xFFF) | ((dy & 0xFFF) << 12)
    return bytes(
        [2, buttons & 0xFF, buttons >> 8, xy & 0xFF, (xy >> 8) & 0xFF, xy >> 16, wheel & 0xFF, pan & 0xFF]
    )


SLIM_SPEC = FakeDeviceSpec(
    SLIMBLADE, 0x047D, 0x2041, product="SlimBlade Trackball", manufacturer="Kensington"
)


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock(100.0)


@pytest.fixture
def backend(clock: FakeClock) -> FakeHidBackend:
    return FakeHidBackend(clock)


def make_source(backend: FakeHidBackend, clock: FakeClock, selector: str = "047d:2041") -> HidrawSource:
    return HidrawSource(
        parse_selector(selector),
        backend,
        clock,
        backoff=Backoff(initial=0.1, factor=2.0, maximum=0.8),
        access=backend.access,
        exists=backend.exists,
    )


# -- the fake itself behaves like hidraw ------------------------------------------------------------------


def test_fake_read_semantics(backend: FakeHidBackend, clock: FakeClock) -> None:
    path = backend.add_device(SLIM_SPEC)
    dev = backend.device()
    dev.open_path(path)
    assert dev.get_report_descriptor() == list(SLIMBLADE)
    dev.set_nonblocking(1)
    assert dev.read(64) == []  # non-blocking, nothing queued
    assert clock.monotonic() == 100.0
    assert dev.read(64, timeout_ms=50) == []  # timeout: the clock advances, no sleep
    assert clock.monotonic() == pytest.approx(100.05)
    backend.schedule(path, 100.07, slim(dx=1))
    assert dev.read(64, timeout_ms=100) == list(slim(dx=1))  # returns at the arrival, not the timeout
    assert clock.monotonic() == pytest.approx(100.07)
    backend.push(path, slim(dx=2))
    assert dev.read(3) == list(slim(dx=2))[:3]  # truncated to max_length, as hidraw does
    backend.unplug(path)
    with pytest.raises(OSError, match="read error"):
        dev.read(64)
    assert backend.enumerate() == []
    dev.close()
    assert backend.open_handles(path) == 0


def test_fake_queue_drops_newest_when_full(backend: FakeHidBackend) -> None:
    path = backend.add_device(SLIM_SPEC)
    dev = backend.device()
    dev.open_path(path)
    dev.set_nonblocking(1)
    for i in range(HIDRAW_BUFFER_SIZE + 5):
        backend.push(path, slim(dx=i % 100))
    got = []
    while r := dev.read(64):
        got.append(r[1])
    assert got == [i % 100 for i in range(HIDRAW_BUFFER_SIZE)]
    assert dev.dropped == 5


def test_fake_open_failures(backend: FakeHidBackend) -> None:
    path = backend.add_device(SLIM_SPEC)
    backend.deny_access(path)
    assert backend.exists(path) and not backend.access(path)
    with pytest.raises(OSError, match="open failed"):
        backend.device().open_path(path)
    backend.deny_access(path, False)
    backend.fail_opens(path, 1)
    with pytest.raises(OSError, match="open failed"):
        backend.device().open_path(path)
    backend.device().open_path(path)


def test_replug_gets_a_new_node(backend: FakeHidBackend) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    backend.unplug(p0)
    p1 = backend.replug(p0)
    assert (p0, p1) == (b"/dev/hidraw0", b"/dev/hidraw1")
    assert [e["path"] for e in backend.enumerate()] == [b"/dev/hidraw1"]


# -- the source on the fake ----------------------------------------------------------------------------------


def test_drain_sums_every_queued_report_and_keeps_the_last_buttons(
    backend: FakeHidBackend, clock: FakeClock
) -> None:
    path = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    for i in range(50):
        backend.push(path, slim(buttons=1 if i >= 10 else 0, dx=3, dy=-2, wheel=1 if i % 10 == 0 else 0))
    batch = src.drain()
    assert (batch.dx, batch.dy, batch.wheel, batch.hwheel) == (150, -100, 5, 0)
    assert (batch.reports, batch.buttons, batch.pressed, batch.released) == (50, 1, 1, 0)
    assert batch.connected and not batch.lost and not batch.resumed
    empty = src.drain()
    assert (empty.reports, empty.dx, empty.buttons, empty.pressed) == (0, 0, 1, 0)


def test_click_inside_one_batch_is_not_lost(backend: FakeHidBackend, clock: FakeClock) -> None:
    path = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    backend.push(path, slim(buttons=0b01))  # press 1
    backend.push(path, slim(buttons=0b11))  # press 2
    backend.push(path, slim(buttons=0b10))  # release 1
    backend.push(path, slim(buttons=0b00))  # release 2
    batch = src.drain()
    assert (batch.buttons, batch.pressed, batch.released) == (0, 0b11, 0b11)
    # the SlimBlade's vendor-page top buttons are buttons 3 and 4 (quirk, H1's layout)
    backend.push(path, slim(vendor=0b01))
    batch = src.drain()
    assert (batch.buttons, batch.pressed, batch.released) == (0b0100, 0b0100, 0)


def test_wait_returns_at_the_arrival_and_the_report_is_drained(
    backend: FakeHidBackend, clock: FakeClock
) -> None:
    path = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    assert src.wait(0.05) is False  # timeout: nothing arrived
    assert clock.monotonic() == pytest.approx(100.05)
    backend.schedule(path, 100.06, slim(dx=7))
    backend.schedule(path, 100.5, slim(dx=1))
    assert src.wait(1.0) is True
    assert clock.monotonic() == pytest.approx(100.06)
    batch = src.drain()
    assert (batch.dx, batch.reports) == (7, 1)
    assert batch.t_first == pytest.approx(100.06)


def test_unplug_reports_lost_releases_buttons_and_replug_resumes_on_the_new_node(
    backend: FakeHidBackend, clock: FakeClock, caplog: pytest.LogCaptureFixture
) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    backend.push(p0, slim(buttons=1, dx=4))
    assert src.drain().buttons == 1
    backend.push(p0, slim(buttons=1, dx=5))
    backend.unplug(p0)  # the queued report dies with the device, as on hidraw
    with caplog.at_level(logging.WARNING, logger="bridge.hid.source"):
        lost = src.drain()
    assert (lost.lost, lost.connected, lost.buttons, lost.released, lost.dx) == (True, False, 0, 1, 0)
    assert backend.open_handles(p0) == 0
    assert "input lost: /dev/hidraw0 047d:2041 Kensington SlimBlade Trackball (read error)" in caplog.text
    assert src.device is None

    p1 = backend.replug(p0)
    assert p1 == b"/dev/hidraw1"
    assert not src.drain().resumed  # rescan not yet due (backoff 0.1 s)
    clock.advance(0.1)
    with caplog.at_level(logging.WARNING, logger="bridge.hid.source"):
        back = src.drain()
    assert (back.resumed, back.connected, back.lost) == (True, True, False)
    assert src.device is not None and src.device.path == p1
    assert "input resumed: /dev/hidraw1 047d:2041" in caplog.text
    backend.push(p1, slim(dx=9))
    assert src.drain().dx == 9
    assert src.reconnects == 1


def test_rescan_backoff_doubles_up_to_the_cap_and_resets_after_reconnect(
    backend: FakeHidBackend, clock: FakeClock
) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    backend.unplug(p0)
    assert src.drain().lost
    scans: list[float] = []
    start = backend.enumerate_calls
    for _ in range(400):  # 4 s in 10 ms ticks
        clock.advance(0.01)
        before = backend.enumerate_calls
        src.drain()
        if backend.enumerate_calls > before:
            scans.append(round(clock.monotonic() - 100.0, 2))
    assert backend.enumerate_calls - start == len(scans)
    # lost at t=0: rescans at 0.1, then +0.2, +0.4, +0.8, +0.8 ...
    assert scans[:6] == [0.1, 0.3, 0.7, 1.5, 2.3, 3.1]
    backend.replug(p0)
    while not src.drain().resumed:
        clock.advance(0.01)
    assert round(clock.monotonic() - 100.0, 2) == 4.7  # 3.1 + 0.8 + 0.8
    backend.unplug(b"/dev/hidraw1")
    assert src.drain().lost
    calls = backend.enumerate_calls
    clock.advance(0.09)
    src.drain()
    assert backend.enumerate_calls == calls  # not yet
    clock.advance(0.01)
    src.drain()
    assert backend.enumerate_calls == calls + 1  # the backoff started again at 0.1 s


def test_wait_while_disconnected_sleeps_on_the_clock_until_the_rescan(
    backend: FakeHidBackend, clock: FakeClock
) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    backend.unplug(p0)
    assert src.wait(1.0) is True  # the read error is news for the loop
    assert src.drain().lost
    assert src.wait(0.03) is False  # rescan due at +0.1
    assert clock.sleeps == [pytest.approx(0.03)]
    assert src.wait(1.0) is True
    assert clock.sleeps[-1] == pytest.approx(0.07)


def test_read_error_without_unplug_reopens_the_same_node(backend: FakeHidBackend, clock: FakeClock) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    backend.fail_reads(p0)
    assert src.drain().lost
    clock.advance(0.1)
    assert src.drain().resumed
    assert src.device is not None and src.device.path == p0


def test_timeouts_are_not_errors(backend: FakeHidBackend, clock: FakeClock) -> None:
    backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    for _ in range(20):
        assert src.wait(0.25) is False
    batch = src.drain()
    assert (batch.connected, batch.lost, batch.reports) == (True, False, 0)
    assert clock.monotonic() == pytest.approx(105.0)


def test_permission_error_names_the_node_and_prints_the_udev_rule(
    backend: FakeHidBackend, clock: FakeClock
) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    backend.deny_access(p0)
    src = make_source(backend, clock)
    with pytest.raises(HidPermissionError) as exc:
        src.open()
    assert str(exc.value) == (
        "/dev/hidraw0 exists but cannot be opened for reading and writing (permission denied).\n"
        "Add this line to /etc/udev/rules.d/69-bridge-trackball.rules:\n"
        '  KERNEL=="hidraw*", ATTRS{idVendor}=="047d", ATTRS{idProduct}=="2041", TAG+="uaccess"\n'
        '(for a daemon running as a service user, use GROUP="<its group>", MODE="0660" instead of '
        'TAG+="uaccess")\n'
        "then run: sudo udevadm control --reload-rules && sudo udevadm trigger, "
        "and unplug and replug the device."
    )


def test_permission_denied_after_replug_is_logged_once_and_retried(
    backend: FakeHidBackend, clock: FakeClock, caplog: pytest.LogCaptureFixture
) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    backend.unplug(p0)
    src.drain()
    p1 = backend.replug(p0)
    backend.deny_access(p1)
    with caplog.at_level(logging.ERROR, logger="bridge.hid.source"):
        for _ in range(100):
            clock.advance(0.01)
            assert not src.drain().resumed
    assert caplog.text.count("/dev/hidraw1 exists but cannot be opened") == 1
    backend.deny_access(p1, False)
    clock.advance(1.0)
    assert src.drain().resumed


def test_open_errors(backend: FakeHidBackend, clock: FakeClock) -> None:
    with pytest.raises(
        DeviceNotFoundError,
        match=r"^no HID device matches 047d:2041 \('bridge devices' lists the connected ones\)$",
    ):
        make_source(backend, clock).open()
    p0 = backend.add_device(SLIM_SPEC)
    backend.fail_opens(p0)
    with pytest.raises(
        DeviceOpenError, match=r"^/dev/hidraw0 047d:2041 Kensington SlimBlade Trackball: open failed$"
    ):
        make_source(backend, clock).open()
    bad = FakeDeviceSpec(bytes.fromhex("05010906a101c0"), 0x1234, 0x0001, product="Keyboardish")
    backend.add_device(bad)
    with pytest.raises(
        DeviceOpenError, match=r"^/dev/hidraw1 1234:0001 Fake Keyboardish: no mouse collection"
    ):
        make_source(backend, clock, "1234:0001").open()
    assert backend.open_handles(b"/dev/hidraw1") == 0  # closed again after the failure


def test_numbered_reports_and_other_reports_on_the_node(backend: FakeHidBackend, clock: FakeClock) -> None:
    spec = FakeDeviceSpec(NANO, 0x046D, 0xC534, product="USB Receiver", manufacturer="Logitech")
    path = backend.add_device(spec)
    src = make_source(backend, clock, "mouse")
    src.open()
    backend.push(path, nano(dx=-2047, dy=2047, wheel=-1, pan=3, buttons=0x8001))
    backend.push(path, nano(dx=-1, dy=-1))
    backend.push(path, bytes([0x07, 1, 2]))  # a report the descriptor does not describe
    batch = src.drain()
    assert (batch.dx, batch.dy, batch.wheel, batch.hwheel) == (-2048, 2046, -1, 3)
    assert (batch.buttons, batch.pressed, batch.released) == (0, 0x8001, 0x8001)
    assert (batch.reports, batch.ignored) == (2, 1)
    assert [e.report_id for e in batch.events] == [2, 2]


def test_reports_read_by_wait_before_an_unplug_count_then_buttons_release(
    backend: FakeHidBackend, clock: FakeClock
) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    backend.push(p0, slim(buttons=1, dx=2))
    assert src.wait(0.1)  # this read holds the report until drain()
    backend.unplug(p0)
    assert src.wait(0.1)  # the read error
    batch = src.drain()
    assert (batch.dx, batch.reports, batch.lost) == (2, 1, True)
    assert (batch.buttons, batch.pressed, batch.released) == (0, 1, 1)


def test_close_forgets_held_buttons(backend: FakeHidBackend, clock: FakeClock) -> None:
    p0 = backend.add_device(SLIM_SPEC)
    src = make_source(backend, clock)
    src.open()
    backend.push(p0, slim(buttons=2))
    assert src.drain().buttons == 2
    src.close()
    src.open()
    backend.push(p0, slim(dx=1))
    assert (src.drain().released, src.drain().buttons) == (0, 0)
