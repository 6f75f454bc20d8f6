"""The hidraw source with axis devices, on the fake backend and a fake clock: the state each batch carries,
split reports, change-only reports, the hat, unplug and replug, and pointer devices unchanged."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from bridge.hid.descriptor_file import read_descriptor_file
from bridge.hid.fake import FakeClock, FakeDeviceSpec, FakeHidBackend
from bridge.hid.kind import DeviceKind
from bridge.hid.select import parse_selector
from bridge.hid.source import Backoff, HidrawSource

AXES = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors" / "axes"
SPACENAV = read_descriptor_file(AXES / "3dconnexion_spacenavigator_046d_c626.txt")
DS4 = read_descriptor_file(AXES / "sony_dualshock4_usb_054c_05c4.txt")
WINGMAN = read_descriptor_file(AXES / "logitech_wingman_force_3d_046d_c283.txt")
SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
ZERO6 = dict.fromkeys(("x", "y", "z", "rx", "ry", "rz"), 0.0)


def sn(report_id: int, a: int = 0, b: int = 0, c: int = 0) -> bytes:
    """A SpaceNavigator report: 1 = X, Y, Z; 2 = Rx, Ry, Rz (int16 -350..350)."""
    return struct.pack("<Bhhh", report_id, a, b, c)


def sn_buttons(mask: int) -> bytes:
    return bytes([3, mask & 3, 0])


def ds4(x: int = 128, y: int = 128, z: int = 128, rz: int = 128, hat: int = 8, buttons: int = 0) -> bytes:
    r = bytearray(64)
    r[0:5] = bytes([1, x, y, z, rz])
    word = (hat & 0xF) | ((buttons & 0x3FFF) << 4)
    r[5], r[6], r[7] = word & 0xFF, (word >> 8) & 0xFF, (word >> 16) & 0xFF
    return bytes(r)


def wingman(
    x: int = 128, y: int = 128, rz: int = 128, hat: int = 15, buttons: int = 0, slider: int = 0
) -> bytes:
    return bytes([x, y, (hat & 0xF) << 4, rz, buttons & 0x7F, slider, 0])


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock(50.0)


@pytest.fixture
def backend(clock: FakeClock) -> FakeHidBackend:
    return FakeHidBackend(clock)


def source(backend: FakeHidBackend, clock: FakeClock, selector: str) -> HidrawSource:
    src = HidrawSource(
        parse_selector(selector), backend, clock, backoff=Backoff(0.1, 2.0, 0.8), access=backend.access,
        exists=backend.exists,
    )  # fmt: skip
    src.open()
    return src


def add_spacenav(backend: FakeHidBackend) -> bytes:
    return backend.add_device(
        FakeDeviceSpec(SPACENAV, 0x046D, 0xC626, "SpaceNavigator", "3Dconnexion", usages=((1, 8),))
    )


def test_spacenavigator_halves_update_only_their_axes(backend: FakeHidBackend, clock: FakeClock) -> None:
    path = add_spacenav(backend)
    src = source(backend, clock, "usage:multi-axis")
    assert src.kind is DeviceKind.MULTI_AXIS and src.layout is None and src.axis_layout is not None
    assert src.axes == ZERO6
    first = src.drain()  # before any report: centred
    assert (first.kind, first.axes, first.hat, first.reports) == (DeviceKind.MULTI_AXIS, ZERO6, None, 0)

    backend.push(path, sn(2, 0, 0, 175))  # twist clockwise: Rz +0.5
    b = src.drain()
    assert b.axes == {**ZERO6, "rz": 0.5}
    assert (b.dx, b.dy, b.events, b.reports) == (0, 0, (), 1)
    assert [e.deflections for e in b.axis_events] == [{"rx": 0.0, "ry": 0.0, "rz": 0.5}]

    backend.push(path, sn(1, 350, -175, 0))  # translation: report 1 leaves Rz as it was
    b = src.drain()
    assert b.axes == {"x": 1.0, "y": -0.5, "z": 0.0, "rx": 0.0, "ry": 0.0, "rz": 0.5}
    assert src.drain().axes == b.axes  # no report: every axis keeps its last value

    backend.push(path, sn(2, -350, 30, 0))
    backend.push(path, sn(1, 0, 0, 0))
    b = src.drain()
    assert b.axes == {**ZERO6, "rx": -1.0, "ry": 30 / 350}
    assert b.reports == 2 and len(b.axis_event_times) == 2

    backend.push(path, sn_buttons(0b01))
    backend.push(path, sn_buttons(0b00))
    b = src.drain()
    assert (b.buttons, b.pressed, b.released) == (0, 0b01, 0b01)  # a click inside one batch is seen
    assert b.axes == {**ZERO6, "rx": -1.0, "ry": 30 / 350}  # a button report moves no axis
    src.close()
    assert src.axes == ZERO6 and backend.open_handles(path) == 0


def test_unplug_centres_every_axis_and_replug_resumes(backend: FakeHidBackend, clock: FakeClock) -> None:
    p0 = add_spacenav(backend)
    src = source(backend, clock, "046d:c626")
    backend.push(p0, sn(2, 0, -100, 200))
    backend.push(p0, sn_buttons(0b10))
    held = src.drain()
    assert held.axes == {**ZERO6, "ry": -100 / 350, "rz": 200 / 350} and held.buttons == 0b10
    backend.unplug(p0)
    lost = src.drain()
    assert (lost.lost, lost.connected, lost.axes, lost.buttons, lost.released) == (
        True,
        False,
        ZERO6,
        0,
        0b10,
    )
    assert src.axes == ZERO6
    assert src.drain().axes == ZERO6 and not src.drain().lost  # still centred while it is away
    p1 = backend.replug(p0)
    clock.advance(0.1)
    back = src.drain()
    assert back.resumed and back.connected and back.axes == ZERO6
    backend.push(p1, sn(2, 0, 0, -350))
    assert src.drain().axes == {**ZERO6, "rz": -1.0}


def test_dualshock4_sticks_hat_and_buttons(backend: FakeHidBackend, clock: FakeClock) -> None:
    path = backend.add_device(FakeDeviceSpec(DS4, 0x054C, 0x05C4, "Wireless Controller", "Sony",
                                             usages=((1, 5),)))  # fmt: skip
    src = source(backend, clock, "gamepad")
    b = src.drain()
    assert b.kind is DeviceKind.GAMEPAD and b.hat == 0
    assert b.axes == dict.fromkeys(("x", "y", "z", "rz", "rx", "ry"), 0.0)
    backend.push(path, ds4(x=255, y=0))  # left stick right and up
    b = src.drain()
    assert b.axes is not None and (b.axes["x"], b.axes["y"]) == (1.0, -1.0)
    assert b.axes["z"] == 0.5 / 127.5 and b.hat == 0 and b.hat_changes == ()
    # a hat tap up and back inside one batch; a button held
    backend.push(path, ds4(hat=0, buttons=0b10))
    backend.push(path, ds4(hat=8, buttons=0b10))
    b = src.drain()
    assert (b.hat, b.hat_changes) == (0, (1, 0))
    assert (b.buttons, b.pressed) == (0b10, 0b10)
    backend.push(path, ds4(hat=2, buttons=0b10))  # right, held
    b = src.drain()
    assert (b.hat, b.hat_changes) == (3, (3,))
    assert src.drain().hat_changes == ()  # no report: no change
    backend.unplug(path)
    lost = src.drain()
    assert (lost.lost, lost.hat, lost.hat_changes, lost.released) == (True, 0, (0,), 0b10)


def test_change_only_joystick_holds_its_deflection_between_reports(
    backend: FakeHidBackend, clock: FakeClock
) -> None:
    """A joystick reports only when something changes: held at full right, it sends one report and then
    nothing; the axis stays deflected until the next report (release) arrives."""
    path = backend.add_device(FakeDeviceSpec(WINGMAN, 0x046D, 0xC283, "WingMan Force 3D", "Logitech",
                                             usages=((1, 4),)))  # fmt: skip
    src = source(backend, clock, "joystick")
    backend.schedule(path, 50.10, wingman(x=255, hat=15))
    backend.schedule(path, 52.10, wingman(x=128))
    seen = []
    while clock.monotonic() < 53.0:
        src.wait(0.05)
        b = src.drain()
        assert b.axes is not None
        seen.append((round(clock.monotonic(), 2), b.reports, b.axes["x"]))
    held = [x for t, _n, x in seen if 50.11 <= t < 52.10]
    assert len(held) > 30 and set(held) == {1.0}  # 2 s of silence, still deflected
    assert sum(n for _t, n, _x in seen) == 2
    assert seen[-1][2] == 0.5 / 127.5  # released: 128 on 0..255
    assert src.hat == 0


def test_pointer_devices_deliver_what_they_did(backend: FakeHidBackend, clock: FakeClock) -> None:
    path = backend.add_device(FakeDeviceSpec(SLIMBLADE, 0x047D, 0x2041, "SlimBlade Trackball", "Kensington"))
    src = source(backend, clock, "047d:2041")
    backend.push(path, bytes([1, 5, 0xFD, 0, 0]))
    b = src.drain()
    assert (b.dx, b.dy, b.buttons, b.kind, b.axes, b.hat, b.axis_events) == (
        5, -3, 1, DeviceKind.POINTER, None, None, ()
    )  # fmt: skip
    assert src.kind is DeviceKind.POINTER and src.axes is None and src.axis_layout is None


def test_a_node_with_a_mouse_and_a_multi_axis_collection(backend: FakeHidBackend, clock: FakeClock) -> None:
    """One hidraw node lists both collections (a receiver): VID:PID opens the mouse as before, the
    multi-axis selector opens the same node's multi-axis collection."""
    both = SLIMBLADE + SPACENAV
    path = backend.add_device(FakeDeviceSpec(both, 0x256F, 0xC652, "Universal Receiver", "3Dconnexion",
                                             usages=((1, 8), (1, 2))))  # fmt: skip
    mouse = source(backend, clock, "256f:c652")
    assert mouse.kind is DeviceKind.POINTER
    mouse.close()
    axes = source(backend, clock, "usage:multi-axis")
    assert axes.kind is DeviceKind.MULTI_AXIS and axes.device is not None and axes.device.usage == 8
    backend.push(path, sn(2, 0, 0, 70))
    assert axes.drain().axes == {**ZERO6, "rz": 0.2}


def test_reports_outside_the_collection_and_bad_reports_are_ignored(
    backend: FakeHidBackend, clock: FakeClock
) -> None:
    path = add_spacenav(backend)
    src = source(backend, clock, "046d:c626")
    backend.push(path, bytes([9, 0, 0]))  # no such report
    backend.push(path, bytes([2, 0x5E, 0x01]))  # short: zero-filled, as Linux does
    b = src.drain()
    assert (b.ignored, b.reports) == (1, 1)
    assert b.axes == {**ZERO6, "rx": 1.0}
