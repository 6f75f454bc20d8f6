"""Axis devices through the whole daemon on a fake clock: the fake hidraw backend with the real
descriptors of a DualShock 4, a SpaceNavigator and a change-only joystick (WingMan Force 3D), the hidraw
source, the reader's events, the step and the fake servo bus, single-threaded, so every time and angle is
exact: rate steering whatever the mapping mode, the exact integral, the limits without wind-up, the dead
zone, no drift, the deadman of a device that falls silent while deflected (and none for a change-only
joystick held still), unplug and replug, the hat and buttons as actions, and the per-device profiles."""

from __future__ import annotations

import itertools
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from bridge.clock import FakeClock
from bridge.config import Config, parse_config
from bridge.control.events import Deflection, InputDevice
from bridge.daemon.inputs import DirectInput, HidBatch
from bridge.daemon.loop import Daemon, TickInfo
from bridge.hid.descriptor_file import read_descriptor_file
from bridge.hid.fake import FakeDeviceSpec, FakeHidBackend
from bridge.hid.select import parse_selector
from bridge.hid.source import Backoff, HidrawSource
from bridge.servo.fake import FakeServoBus

AXES = Path(__file__).resolve().parents[1] / "data" / "hid-descriptors" / "axes"
DS4 = FakeDeviceSpec(read_descriptor_file(AXES / "sony_dualshock4_usb_054c_05c4.txt"), 0x054C, 0x05C4,
                     "Wireless Controller", "Sony", usages=((1, 5),))  # fmt: skip
SPACENAV = FakeDeviceSpec(read_descriptor_file(AXES / "3dconnexion_spacenavigator_046d_c626.txt"), 0x046D,
                          0xC626, "SpaceNavigator", "3Dconnexion", usages=((1, 8),))  # fmt: skip
WINGMAN = FakeDeviceSpec(read_descriptor_file(AXES / "logitech_wingman_force_3d_046d_c283.txt"), 0x046D,
                         0xC283, "WingMan Force 3D", "Logitech", usages=((1, 4),))  # fmt: skip
T0 = 1000.0
MAX = math.radians(90.0)
DEG = math.pi / 180.0
THREE_AXIS = """
[[joints]]
name = "pan"
id = 1
axis = "pan"
[[joints]]
name = "tilt"
id = 2
axis = "tilt"
min_deg = -60.0
max_deg = 85.0
[[joints]]
name = "roll"
id = 3
axis = "roll"
min_deg = -30.0
max_deg = 30.0
"""


def ds4(x: int = 128, y: int = 128, z: int = 128, rz: int = 128, hat: int = 8, buttons: int = 0) -> bytes:
    """A DualShock 4 USB report 1: sticks 0..255 (128 at rest), hat 0..7 (8 = centred), buttons 1-14."""
    r = bytearray(64)
    r[0:5] = bytes([1, x, y, z, rz])
    word = (hat & 0xF) | ((buttons & 0x3FFF) << 4)
    r[5], r[6], r[7] = word & 0xFF, (word >> 8) & 0xFF, (word >> 16) & 0xFF
    return bytes(r)


def sn(report_id: int, a: int = 0, b: int = 0, c: int = 0) -> bytes:
    """A SpaceNavigator report: 1 = X, Y, Z; 2 = Rx, Ry, Rz (int16, -350..350); 3 = buttons."""
    if report_id == 3:
        return bytes([3, a & 3, 0])
    return struct.pack("<Bhhh", report_id, a, b, c)


def wingman(x: int = 128, y: int = 128, rz: int = 128, hat: int = 15, buttons: int = 0) -> bytes:
    return bytes([x, y, (hat & 0xF) << 4, rz, buttons & 0x7F, 0, 0])


def shaped(d: float, zone: float = 0.1, e: float = 0.3) -> float:
    if abs(d) <= zone:
        return 0.0
    u = math.copysign((abs(d) - zone) / (1.0 - zone), d)
    return (1.0 - e) * u + e * u**3


@dataclass
class Rig:
    clock: FakeClock
    backend: FakeHidBackend
    path: bytes
    source: HidrawSource
    bus: FakeServoBus
    daemon: Daemon
    ticks: list[TickInfo] = field(default_factory=list)

    def at(self, t: float, report: bytes) -> None:
        self.backend.schedule(self.path, T0 + t, report)

    def every(self, start: float, end: float, period: float, report: bytes) -> list[float]:
        """``report`` every ``period`` s from ``start`` up to ``end`` (times after T0); their times."""
        n = round((end - start) / period)
        times = [start + i * period for i in range(n + 1)]
        for t in times:
            self.at(t, report)
        return times

    def run_to(self, t: float) -> None:
        self.daemon.run(T0 + t - self.clock.monotonic(), shutdown=False)

    def target_at(self, t: float) -> tuple[float, float, float]:
        """The target after the tick at ``T0 + t`` (the last tick at or before it)."""
        return [k for k in self.ticks if k.t <= T0 + t + 1e-9][-1].state.target


def make_rig(
    spec: FakeDeviceSpec, config: Config | None = None, start: tuple[float, ...] = (0.0, 0.0)
) -> Rig:
    cfg = config if config is not None else Config()
    clock = FakeClock(T0)
    backend = FakeHidBackend(clock)
    path = backend.add_device(spec)
    source = HidrawSource(
        parse_selector(f"{spec.vendor_id:04x}:{spec.product_id:04x}"), backend, clock,
        backoff=Backoff(initial=0.1, factor=2.0, maximum=0.8), access=backend.access, exists=backend.exists,
    )  # fmt: skip
    source.open()
    bus = FakeServoBus(cfg.joints, clock, start=start)
    ticks: list[TickInfo] = []
    daemon = Daemon(cfg, bus, DirectInput(source, clock), clock, observers=[ticks.append])
    daemon.open()
    return Rig(clock, backend, path, source, bus, daemon, ticks)


def config(text: str) -> Config:
    return parse_config(text, "axes.toml")


@pytest.mark.parametrize("mode", ["arcball", "trackball", "rate", "euler"])
def test_a_game_pad_pans_right_and_tilts_up_at_rate_max_exactly(mode: str) -> None:
    rig = make_rig(DS4, config(f'[mapping]\nmode = "{mode}"\n'))
    times = rig.every(0.1023, 0.6023, 0.004, ds4(x=255, y=0))  # full right and up: (255 - 127.5) / 127.5 = 1
    rig.at(0.6063, ds4())
    rig.run_to(1.5)
    start = T0 + times[0]
    moving = [k for k in rig.ticks if start < k.t <= T0 + 0.6063]
    assert len(moving) == 101  # the ticks at 0.105 ... 0.605
    for k in moving:  # pans right (negative pan), tilts up, at 90 deg/s from the first report on
        assert k.state.target[0] == pytest.approx(-MAX * (k.t - start), abs=1e-12)
        assert k.state.target[1] == pytest.approx(MAX * (k.t - start), abs=1e-12)
    assert rig.daemon.state.mode == mode  # the mapping mode is left as it is: it does not matter


def test_released_it_brakes_to_rest_and_never_drifts() -> None:
    rig = make_rig(DS4)
    rig.every(0.1023, 0.4023, 0.004, ds4(x=230, y=40))
    rig.every(0.4063, 2.0, 0.004, ds4(x=131, y=126))  # at rest a DS4 is not exactly centred (+-0.02)
    rig.run_to(2.0)
    after = [k for k in rig.ticks if k.t > T0 + 0.41]
    target = after[0].state.target
    assert all(k.state.target == target for k in after)  # the target stays: no drift
    done = [k for k in after if k.t > T0 + 1.0]
    assert all(k.state.command == target and k.state.velocity == (0.0, 0.0, 0.0) for k in done)
    assert rig.bus.positions == list(target[:2])
    # it braked onto the target instead of coming back: at most 2e-3 rad (the follower's own overshoot
    # with steps of uneven length, reports between ticks: a goto overshoots by 1.5e-3 rad so); a stop
    # at the command instead would have swung back the braking distance, about 2 deg here
    pan = [k.state.command[0] for k in after]
    assert pan[-1] - min(pan) <= 2e-3


def test_the_dead_zone_and_expo() -> None:
    rig = make_rig(DS4, start=(0.2, 0.1))
    rig.every(0.1, 0.5, 0.004, ds4(x=140, y=116))  # 12.5 / 127.5 = 0.098: inside the dead zone
    rig.every(0.504, 0.904, 0.004, ds4(x=200))  # 72.5 / 127.5 = 0.569
    rig.run_to(0.9)
    assert rig.target_at(0.5) == (0.2, 0.1, 0.0)
    d = (200 - 127.5) / 127.5
    t0 = T0 + 0.504
    k = [k for k in rig.ticks if k.t > t0][10]
    assert k.state.target[0] == pytest.approx(0.2 - MAX * shaped(d) * (k.t - t0), abs=1e-12)


def test_held_at_the_limit_without_wind_up() -> None:
    rig = make_rig(DS4, start=(-165 * DEG, 0.0))
    rig.every(0.1, 0.5, 0.004, ds4(x=255))
    rig.every(0.504, 0.6, 0.004, ds4(x=0))  # back the other way at once
    rig.run_to(0.6)
    assert rig.target_at(0.5)[0] == pytest.approx(-170 * DEG, abs=1e-15)
    k = next(k for k in rig.ticks if k.t > T0 + 0.504)
    assert k.state.target[0] == pytest.approx(-170 * DEG + MAX * (k.t - T0 - 0.504), abs=1e-12)


def test_a_game_pad_that_falls_silent_while_deflected_stops_at_the_deadman() -> None:
    # it streams (identical reports every 4 ms), then stops reporting, still connected (a radio stall)
    rig = make_rig(DS4)
    times = rig.every(0.1, 0.5, 0.004, ds4(x=255))
    rig.run_to(1.5)
    last = T0 + times[-1]
    timeout = rig.daemon.params.mapping.axis_timeout_s
    before = [k for k in rig.ticks if last < k.t < last + timeout]
    assert before and all(k.state.rate == (-MAX, 0.0, 0.0) for k in before)
    after = [k for k in rig.ticks if k.t >= last + timeout]
    assert all(k.state.rate == (0.0, 0.0, 0.0) for k in after)
    assert len({k.state.target for k in after}) == 1  # stopped: the target stays
    assert after[-1].state.command == after[-1].state.target


def test_a_spacemouse_that_falls_silent_while_deflected_stops_at_the_deadman() -> None:
    # a multi-axis controller streams while deflected: known without a repeat having been seen
    rig = make_rig(SPACENAV)
    rig.at(0.1, sn(2, 0, 0, 175))  # one report: twisted clockwise, half way; then silence
    rig.run_to(1.0)
    t = T0 + 0.1
    assert rig.target_at(0.25)[0] == pytest.approx(-MAX * shaped(0.5) * 0.15, abs=1e-9)
    assert rig.ticks[-1].state.rate == (0.0, 0.0, 0.0)
    stopped = [k.state.target for k in rig.ticks if k.t >= t + 0.2]
    assert len(set(stopped)) == 1


def test_a_change_only_joystick_held_still_keeps_turning_and_stops_on_release() -> None:
    rig = make_rig(WINGMAN)
    rig.at(0.1, wingman(x=255))  # the only report for 1.5 s: held still, full right
    rig.at(1.6, wingman())
    rig.run_to(2.5)
    t = T0 + 0.1
    for k in rig.ticks:
        if t < k.t <= T0 + 1.6:
            assert k.state.target[0] == pytest.approx(-MAX * (k.t - t), abs=1e-9)
    assert rig.ticks[-1].state.rate == (0.0, 0.0, 0.0)
    assert len({k.state.target for k in rig.ticks if k.t > T0 + 1.61}) == 1


def deflections_put(rig: Rig) -> list[Deflection]:
    """Every ``Deflection`` the reader hands the loop from now on."""
    seen: list[Deflection] = []
    inbox = rig.daemon.inbox
    put = inbox.put

    def record(item: object) -> None:
        if isinstance(item, HidBatch):
            seen.extend(e for e in item.events if isinstance(e, Deflection))
        put(item)

    inbox.put = record  # type: ignore[method-assign]
    return seen


def test_the_reader_reasserts_a_silent_deflected_device_and_says_whether_it_streams() -> None:
    rig = make_rig(WINGMAN)
    rig.at(0.1, wingman(x=255))
    defl = deflections_put(rig)
    rig.run_to(0.5)
    assert defl[0].stick[0] == -1.0 and abs(defl[0].stick[1]) < 0.01 and defl[0].stick[2] == 0.0
    assert defl[0].t_report == T0 + 0.1 and not defl[0].streams
    again = defl[1:]
    assert len(again) >= 15 and all(e.t_report == T0 + 0.1 and not e.streams for e in again)
    gaps = [b.t - a.t for a, b in itertools.pairwise(defl)]
    assert max(gaps) <= 0.025  # every 20 ms (and the step's 5 ms wait)
    # a game pad is seen to stream at its second report that reads the same, though its bytes differ
    # (a DS4's byte 7 carries a frame counter above its buttons, and gyro/accel data follow)
    pad = make_rig(DS4)
    for i in range(26):
        r = bytearray(ds4(x=255))
        r[7] |= (i % 64) << 2
        r[13] = i  # motion sensor bytes
        pad.at(0.1 + 0.004 * i, bytes(r))
    seen = deflections_put(pad)
    pad.run_to(0.3)
    assert not seen[0].streams and all(e.streams for e in seen[1:])


def test_unplug_zeroes_the_rates_and_the_input_lost_policy_applies() -> None:
    cfg = config('[policy]\ninput_lost = "neutral"\ninput_lost_timeout_s = 0.5\n')
    rig = make_rig(DS4, cfg, start=(0.3, 0.2))
    rig.every(0.1, 0.3, 0.004, ds4(x=255))
    rig.backend.call_at(T0 + 0.302, lambda: rig.backend.unplug(rig.path))
    rig.run_to(0.7)
    k = next(k for k in rig.ticks if k.t > T0 + 0.302)
    assert k.state.rate == (0.0, 0.0, 0.0) and not k.state.input_ok
    assert rig.target_at(0.79 - 0.1) == k.state.target  # held until the timeout
    rig.run_to(1.0)
    assert rig.daemon.state.target == (0.0, 0.0, 0.0)  # neutral: home 0.5 s after the unplug
    p1 = rig.backend.replug(rig.path)
    rig.path = p1
    rig.every(1.5, 1.7, 0.004, ds4(y=0))  # back: steering again (tilt up)
    rig.run_to(2.0)
    assert rig.daemon.state.input_ok and rig.daemon.state.device == InputDevice(0x054C, 0x05C4, 1, 5)
    assert rig.daemon.state.target[1] > 0.1


def test_the_hat_and_buttons_trigger_actions() -> None:
    cfg = config(
        '[presets.a]\npan_deg = 30.0\ntilt_deg = 10.0\n[hat]\nup = "recall:a"\ndown = "home"\nleft = "fine"\n'
    )
    rig = make_rig(DS4, cfg, start=(0.5, 0.3))
    rig.every(0.1, 0.2, 0.004, ds4(hat=0))  # hat up: recall:a (the default)
    rig.every(0.204, 0.3, 0.004, ds4())
    rig.run_to(0.3)
    assert rig.daemon.state.target == pytest.approx((30 * DEG, 10 * DEG, 0.0), abs=1e-12)
    rig.at(0.4, ds4(hat=4))  # down: home (the default); one report, so a tap between two ticks
    rig.at(0.401, ds4())
    rig.run_to(0.5)
    assert rig.daemon.state.target == (0.0, 0.0, 0.0)
    rig.every(0.6, 0.7, 0.004, ds4(hat=6, x=255))  # hat left held: fine (0.25) while it points there
    rig.run_to(0.65)
    assert rig.daemon.state.rate == pytest.approx((-0.25 * MAX, 0.0, 0.0), abs=1e-15)
    rig.every(0.704, 0.8, 0.004, ds4(x=255))
    rig.run_to(0.75)
    assert rig.daemon.state.rate == (-MAX, 0.0, 0.0)
    rig.every(0.804, 0.9, 0.004, ds4(buttons=0b10))  # button 2 (cross): home
    rig.run_to(0.9)
    assert rig.daemon.state.target == (0.0, 0.0, 0.0) and rig.daemon.state.rate == (0.0, 0.0, 0.0)


def test_the_spacemouse_signs_on_a_three_axis_rig_and_its_buttons() -> None:
    rig = make_rig(SPACENAV, config(THREE_AXIS), start=(0.0, 0.0, 0.0))
    # one report each (then silence, held: 0.1 s, within the deadman); reports fall between ticks
    rig.at(0.1003, sn(2, 0, 0, 350))  # twisted clockwise seen from above (+Rz): pans RIGHT
    rig.at(0.2003, sn(2, -350, 0, 0))  # the front pushed down (-Rx): tilts DOWN
    rig.at(0.3003, sn(2, 0, -350, 0))  # the right edge pushed down (-Ry): rolls right
    rig.at(0.3103, sn(1, 350, 350, 350))  # translation: steers nothing (report 1 leaves Rx/Ry/Rz alone)
    rig.at(0.4003, sn(2, 0, 0, 0))
    rig.run_to(0.6)
    pan, tilt, roll = rig.target_at(0.2)
    assert pan == pytest.approx(-MAX * 0.0997, abs=1e-12) and tilt == 0.0 and roll == 0.0
    pan2, tilt2, roll2 = rig.target_at(0.3)
    assert pan2 == pytest.approx(-MAX * 0.1, abs=1e-12) and roll2 == 0.0
    assert tilt2 == pytest.approx(-MAX * 0.0997, abs=1e-12)
    pan3, tilt3, roll3 = rig.target_at(0.4)
    assert roll3 == pytest.approx(MAX * 0.0997, abs=1e-12)  # the right side down: + roll (rolls right)
    assert (pan3, tilt3) == (pan2, pytest.approx(-MAX * 0.1, abs=1e-12))
    rig.at(0.7, sn(3, 0b10))  # button 2 (right): home
    rig.run_to(0.8)
    assert rig.daemon.state.target == (0.0, 0.0, 0.0)


PROFILES = """
[[input.profiles]]
match = "usage:gamepad"
mapping = { rate_max_deg_s = 45.0 }
hat = { up = "home" }
[[input.profiles]]
match = "046d:c283"
mapping = { invert_x = true, axis_reports = "stream" }
"""


def test_profiles_match_the_device_opened() -> None:
    pad = make_rig(DS4, config(PROFILES), start=(0.3, 0.0))
    pad.every(0.1, 0.2, 0.004, ds4(x=255))
    pad.run_to(0.15)
    assert pad.daemon.state.rate == (-45.0 * DEG, 0.0, 0.0)
    pad.every(0.3, 0.32, 0.004, ds4(hat=0))  # its hat up: home (the profile's), not recall:a
    pad.run_to(0.4)
    assert pad.daemon.state.target == (0.0, 0.0, 0.0)
    joy = make_rig(WINGMAN, config(PROFILES))
    joy.at(0.1, wingman(x=255))
    joy.run_to(0.15)
    assert joy.daemon.state.rate == (MAX, 0.0, 0.0)  # inverted: right pans left
    joy.run_to(0.5)  # axis_reports = "stream": its silence is a fault for it, re-asserted or not
    assert joy.daemon.state.rate == (0.0, 0.0, 0.0)
    sm = make_rig(SPACENAV, config(PROFILES))
    sm.at(0.1, sn(2, 0, 0, 350))
    sm.run_to(0.15)
    assert sm.daemon.state.rate == (-MAX, 0.0, 0.0)  # no profile: [mapping]
