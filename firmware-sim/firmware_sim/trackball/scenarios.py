"""Scripted motion of simulated axis devices: a SpaceMouse, a game pad and a joystick, with their real
report descriptors and the report timing each real device has.

=============  =========================================  ==========================================
scenario       device (descriptor)                        reports
=============  =========================================  ==========================================
``spacemouse`` 3Dconnexion SpaceNavigator 046d:c626        report 1 (X/Y/Z) and report 2 (Rx/Ry/Rz)
               (217-byte descriptor, axes -350..350        alternately every 8 ms while the cap is
               flagged Relative)                          deflected, then three zero pairs, then
                                                          silence; report 3 (buttons) when they change
``gamepad``    Sony DualShock 4 054c:05c4 (USB)           report 1 (sticks, hat, buttons, triggers)
                                                          every 4 ms whatever happens
``joystick``   Logitech WingMan Force 3D 046d:c283         its only report, and only when something
                                                          changed (sampled every 10 ms)
=============  =========================================  ==========================================

(sources of the descriptors: ``tests/data/hid-descriptors/axes/``; the SpaceNavigator's timing:
AndunHH/spacemouse ``SpaceNavigator.md``, from a usbmon capture.)

A motion is a list of :class:`Keyframe` s: deflections by axis name (HID signs: +X right, +Y toward the
user, +Z down, +Rz twist clockwise seen from above, +Rx the cap's front up... see docs/hid-input.md),
the hat direction and the buttons at a time; axes move linearly between keyframes, buttons and the hat
change at a keyframe. :meth:`Scenario.reports` samples it into timed reports, encoded by hid-tools
(:class:`~firmware_sim.trackball.axis_encoder.AxisReportEncoder`), and :meth:`Scenario.fixture_device`
makes the umockdev device of ``firmware-sim trackball build --scenario NAME``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from firmware_sim.errors import SimInputError
from firmware_sim.trackball.axis_encoder import AxisReportEncoder, AxisStep
from firmware_sim.trackball.umockdev_fixture import FixtureDevice, TimedReport

__all__ = ["SCENARIOS", "Keyframe", "Scenario", "state_at"]

# tests/data/hid-descriptors/axes/3dconnexion_spacenavigator_046d_c626.txt (the test suite checks the bytes)
SPACENAVIGATOR_DESCRIPTOR = bytes.fromhex(
    "05010908a101a100850116a2fe265e013688fa467805550c6511093009310932751095038106c0a10085020933093409"
    "35751095038106c0a102850305010509190129021500250135004501750195028102950e8103c0a10285040508094b15"
    "002501950175019102950175079103c00600ff0901a1021580257f7508093aa102850509209501b102c0a10285060921"
    "9501b102c0a102850709229501b102c0a102850809239507b102c0a102850909249507b102c0a102850a09259507b102"
    "c0a102850b09269501b102c0a1028513092e9501b102c0c0c0"
)
# tests/data/hid-descriptors/axes/sony_dualshock4_usb_054c_05c4.txt
DUALSHOCK4_DESCRIPTOR = bytes.fromhex(
    "05010905a10185010930093109320935150026ff007508950481020939150025073500463b0165147504950181426500"
    "05091901290e150025017501950e81020600ff0920750695011500257f8102050109330934150026ff00750895028102"
    "0600ff09219536810285050922951f9102850409239524b102850209249524b102850809259503b102851009269504b1"
    "02851109279502b10285120602ff0921950fb102851309229516b10285140605ff09209510b10285150921952cb10206"
    "80ff858009209506b102858109219506b102858209229505b102858309239501b102858409249504b102858509259506"
    "b102858609269506b102858709279523b10285880928953fb102858909299502b102859009309505b102859109319503"
    "b102859209329503b10285930933950cb10285940934953fb10285a009409506b10285a109419501b10285a209429501"
    "b10285a309439530b10285a40944950db10285f00947953fb10285f10948953fb10285f20949950fb10285a7094a9501"
    "b10285a8094b9501b10285a9094c9508b10285aa094e9501b10285ab094f9539b10285ac09509539b10285ad0951950b"
    "b10285ae09529501b10285af09539502b10285b00954953fb10285e009579502b10285b30955953fb10285b40955953f"
    "b10285b50956953fb10285d00958953fb10285d40959953fb102c0"
)
# tests/data/hid-descriptors/axes/logitech_wingman_force_3d_046d_c283.txt
WINGMAN_DESCRIPTOR = bytes.fromhex(
    "05010904a1010900a1020901a10009300931150026ff00350046ff007508950281020600ff09011500250f7504950181"
    "0205010939150025073500463b0165147504950181420935150026ff00350046ff00750895018102c005091901290715"
    "0025017501950745006500810275019501810305010936150026ff00350046ff007508950181020600ff0901150026ff"
    "00750895018102c00900a1020902150026ff00750895089102c0c0"
)

ALTERNATE = "alternate"  # the SpaceNavigator: its axis reports in turn while deflected, then silence
PERIODIC = "periodic"  # a game pad: every report every period
ON_CHANGE = "on-change"  # a joystick: a report only when it differs from the last one sent
ZERO_ROUNDS_AFTER_RELEASE = 3  # the SpaceNavigator sends three zero pairs after the last deflection


@dataclass(frozen=True)
class Keyframe:
    """The device's state at ``t`` seconds: deflections by axis name, the hat direction, the buttons."""

    t: float
    axes: Mapping[str, float] = field(default_factory=dict)
    hat: int = 0
    buttons: int = 0


def state_at(keyframes: Sequence[Keyframe], t: float) -> AxisStep:
    """The state at ``t``: axes interpolated linearly between keyframes, hat and buttons of the last one."""
    if not keyframes or t < keyframes[0].t:
        return AxisStep()
    prev = keyframes[0]
    for k in keyframes[1:]:
        if k.t > t:
            span = k.t - prev.t
            w = (t - prev.t) / span if span > 0 else 1.0
            names = set(prev.axes) | set(k.axes)
            a, b = prev.axes, k.axes
            axes = {n: a.get(n, 0.0) + w * (b.get(n, 0.0) - a.get(n, 0.0)) for n in names}
            return AxisStep(axes=axes, hat=prev.hat, buttons=prev.buttons)
        prev = k
    return AxisStep(axes=dict(prev.axes), hat=prev.hat, buttons=prev.buttons)


@dataclass(frozen=True)
class Scenario:
    """A simulated axis device and its scripted motion."""

    name: str
    description: str
    descriptor: bytes
    vendor_id: int
    product_id: int
    product: str
    manufacturer: str
    style: str
    period: float
    keyframes: tuple[Keyframe, ...]

    @property
    def duration(self) -> float:
        return self.keyframes[-1].t if self.keyframes else 0.0

    @property
    def collection_usage(self) -> tuple[int, int]:
        """(usage page, usage) of the descriptor's top-level collection: its first Usage Page and Usage
        items (one-byte data on these descriptors, as on most)."""
        d, i = self.descriptor, 0
        page = usage = None
        while i < len(d) and (page is None or usage is None):
            prefix = d[i]
            size = (0, 1, 2, 4)[prefix & 3]
            value = int.from_bytes(d[i + 1 : i + 1 + size], "little")
            if prefix & 0xFC == 0x04 and page is None:
                page = value
            elif prefix & 0xFC == 0x08 and usage is None:
                usage = value
            i += 1 + size
        if page is None or usage is None:
            raise SimInputError(f"scenario {self.name}: no Usage Page and Usage in the descriptor")
        return page, usage

    def with_keyframes(self, keyframes: Sequence[Keyframe]) -> Scenario:
        """The same device with another motion."""
        return dataclasses.replace(self, keyframes=tuple(keyframes))

    def reports(self) -> list[TimedReport]:
        """The reports the device sends for the motion, times in seconds from its start."""
        enc = AxisReportEncoder(self.descriptor, self.name)
        times = [i * self.period for i in range(round(self.duration / self.period) + 1)]
        if self.style == PERIODIC:
            ids = enc.axis_reports()
            return [
                TimedReport(t, enc.encode(state_at(self.keyframes, t), rid)) for t in times for rid in ids
            ]
        if self.style == ON_CHANGE:
            out: list[TimedReport] = []
            last: dict[int | None, bytes] = {}
            for t in times:
                step = state_at(self.keyframes, t)
                for rid in enc.report_ids:
                    data = enc.encode(step, rid)
                    if last.get(rid) != data:
                        out.append(TimedReport(t, data))
                        last[rid] = data
            return out
        if self.style == ALTERNATE:
            return self._alternate(enc, times)
        raise SimInputError(f"scenario {self.name}: unknown report style {self.style!r}")

    def _alternate(self, enc: AxisReportEncoder, times: list[float]) -> list[TimedReport]:
        out: list[TimedReport] = []
        axis_ids = enc.axis_reports()
        button_ids = enc.button_reports()
        turn = 0  # which axis report is next
        zero_left = 0  # axis reports still to send after the cap came to rest
        buttons = 0
        pending_buttons = False
        for t in times:
            step = state_at(self.keyframes, t)
            if step.buttons != buttons:
                buttons, pending_buttons = step.buttons, True
            if pending_buttons and button_ids:  # a button change takes the next slot
                out.append(TimedReport(t, enc.encode(step, button_ids[0])))
                pending_buttons = False
                continue
            rest = AxisStep(hat=step.hat, buttons=step.buttons)
            deflected = any(enc.encode(step, rid) != enc.encode(rest, rid) for rid in axis_ids)
            if deflected:
                zero_left = ZERO_ROUNDS_AFTER_RELEASE * len(axis_ids)
            elif zero_left == 0:
                turn = 0
                continue
            else:
                zero_left -= 1
            out.append(TimedReport(t, enc.encode(step, axis_ids[turn % len(axis_ids)])))
            turn += 1
        return out

    def fixture_device(self, minor: int = 0, serial: str = "", interface: int = 0) -> FixtureDevice:
        """The umockdev device that plays this scenario (``firmware-sim trackball build --scenario``)."""
        return FixtureDevice(
            descriptor=self.descriptor,
            vendor_id=self.vendor_id,
            product_id=self.product_id,
            product=self.product,
            manufacturer=self.manufacturer,
            serial=serial,
            interface=interface,
            minor=minor,
            reports=self.reports(),
        )


_KF = Keyframe

# fmt: off
SPACEMOUSE = Scenario(
    name="spacemouse",
    description="SpaceNavigator: twist right (pans right), front down (tilts down), front up, twist left, "
    "a slide (steers nothing), button 1, right edge down (rolls right on a three-axis rig)",
    descriptor=SPACENAVIGATOR_DESCRIPTOR,
    vendor_id=0x046D,
    product_id=0xC626,
    product="SpaceNavigator",
    manufacturer="3Dconnexion",
    style=ALTERNATE,
    period=0.008,
    keyframes=(
        _KF(0.0), _KF(0.3),
        _KF(0.6, {"rz": 0.6}), _KF(1.1, {"rz": 0.6}), _KF(1.3),  # twist clockwise seen from above: +Rz
        _KF(1.6), _KF(1.9, {"rx": -0.6}), _KF(2.4, {"rx": -0.6}), _KF(2.6),  # push the front down: -Rx
        _KF(2.9), _KF(3.2, {"rx": 0.5}), _KF(3.7, {"rx": 0.5}), _KF(3.9),  # lift the front: +Rx
        _KF(4.2), _KF(4.5, {"rz": -0.8}), _KF(4.8, {"rz": -0.8}), _KF(5.0),  # twist counter-clockwise
        _KF(5.3), _KF(5.5, {"x": 0.8, "z": 0.3}), _KF(5.8),  # slide right and press down: no rotation
        _KF(6.1, buttons=0b01), _KF(6.2),  # button 1 (left)
        _KF(6.5), _KF(6.8, {"ry": -0.5}), _KF(7.1, {"ry": -0.5}), _KF(7.3),  # push the right edge down
        _KF(7.6),
    ),
)

GAMEPAD = Scenario(
    name="gamepad",
    description="DualShock 4: left stick right (pans right), up (tilts up), left, down; the hat up and "
    "right (presets), cross (button 2); the right stick and triggers, which steer nothing by default",
    descriptor=DUALSHOCK4_DESCRIPTOR,
    vendor_id=0x054C,
    product_id=0x05C4,
    product="Wireless Controller",
    manufacturer="Sony Computer Entertainment",
    style=PERIODIC,
    period=0.004,
    keyframes=(
        _KF(0.0), _KF(0.3),
        _KF(0.6, {"x": 1.0}), _KF(1.2, {"x": 1.0}), _KF(1.4),  # left stick right
        _KF(1.7), _KF(2.0, {"y": -0.8}), _KF(2.6, {"y": -0.8}), _KF(2.8),  # pushed up (forward): -Y
        _KF(3.1), _KF(3.4, {"x": -0.6, "y": 0.4}), _KF(3.9, {"x": -0.6, "y": 0.4}), _KF(4.1),  # left, down
        _KF(4.4, hat=1), _KF(4.5), _KF(4.8, hat=3), _KF(4.9),  # hat up, hat right
        _KF(5.2, buttons=0b10), _KF(5.3),  # cross
        _KF(5.6), _KF(5.9, {"z": 1.0, "rz": -1.0, "rx": 1.0}), _KF(6.2),  # right stick, L2: nothing
        _KF(6.5),
    ),
)

JOYSTICK = Scenario(
    name="joystick",
    description="WingMan Force 3D, reporting only on change: right (pans right), held still (no reports, "
    "still deflected), forward (tilts up), the hat down, the trigger (button 1)",
    descriptor=WINGMAN_DESCRIPTOR,
    vendor_id=0x046D,
    product_id=0xC283,
    product="WingMan Force 3D",
    manufacturer="Logitech",
    style=ON_CHANGE,
    period=0.010,
    keyframes=(
        _KF(0.0), _KF(0.3),
        _KF(0.5, {"x": 0.8}), _KF(2.0, {"x": 0.8}), _KF(2.2),  # right, held 1.5 s
        _KF(2.5), _KF(2.7, {"y": -1.0}), _KF(3.5, {"y": -1.0}), _KF(3.7),  # forward
        _KF(4.0, hat=5), _KF(4.2), _KF(4.5, buttons=0b1), _KF(4.6),  # hat down, trigger
        _KF(4.9),
    ),
)

# fmt: on

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (SPACEMOUSE, GAMEPAD, JOYSTICK)}
