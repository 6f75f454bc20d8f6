"""What ``bridge demo`` plays: a simulated trackball's motion, its report descriptor, the rig config.

The motion (times in s from the first report, counts in raw HID signs: ``dy < 0`` is the ball rolled
away from you, i.e. cursor up): a sweep right and up; a pause that ends the drag; a long roll right that
runs the pan into its -170 deg limit; a short roll back (the camera reverses at once); then button 2,
whose default action is ``home``: the camera glides home under the speed and acceleration limits.
Pure data; the command that runs it is :mod:`bridge.cli.demo`.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from bridge.config import Config, PresetConfig, SocketConfig

__all__ = [
    "DEMO_PRESETS",
    "DEMO_PRODUCT",
    "DEMO_VID_PID",
    "SLIMBLADE_DESCRIPTOR",
    "MotionRecord",
    "demo_config",
    "demo_motion",
    "device_demo_config",
    "motion_jsonl",
]

#: The Kensington SlimBlade's report descriptor (no report ID: buttons 1-2, int8 X, Y, wheel, vendor buttons).
SLIMBLADE_DESCRIPTOR = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
DEMO_VID_PID = "1209:0001"  # pid.codes' test ID: never a real device's
DEMO_PRODUCT = "bridge demo trackball"


@dataclass(frozen=True)
class MotionRecord:
    t: float
    dx: int = 0
    dy: int = 0
    buttons: int = 0  # bitmask after this report (bit 1 = button 2)


def demo_motion() -> list[MotionRecord]:
    """The built-in motion, about 3.4 s of reports (then the home glide takes about 1.3 s)."""
    out: list[MotionRecord] = []
    t = 0.0
    for _ in range(60):  # 0.6 s: 2400 counts right, 1200 up (an inch at 1200 CPI is 1200 counts)
        out.append(MotionRecord(round(t, 4), 40, -20))
        t += 0.01
    t += 0.6  # idle: the drag ends after mapping.idle_end_s
    for _ in range(120):  # 1.2 s: 12000 counts right: the pan runs into its limit
        out.append(MotionRecord(round(t, 4), 100, 0))
        t += 0.01
    for _ in range(20):  # 0.2 s back: off the limit at once
        out.append(MotionRecord(round(t, 4), -50, 0))
        t += 0.01
    t += 0.6
    out.append(MotionRecord(round(t, 4), buttons=0b10))  # button 2 down: home
    out.append(MotionRecord(round(t + 0.08, 4), buttons=0))
    return out


def motion_jsonl(records: list[MotionRecord]) -> str:
    """The motion as a ``firmware-sim trackball build --script`` file."""
    lines = ["# bridge demo: sweep right and up, a pan limit hit, back, button 2 (home)"]
    for r in records:
        obj: dict[str, object] = {"t": r.t}
        if r.dx:
            obj["dx"] = r.dx
        if r.dy:
            obj["dy"] = r.dy
        obj["buttons"] = r.buttons
        lines.append(json.dumps(obj))
    return "\n".join(lines) + "\n"


def demo_config(base: Config, port: Path, socket_path: Path) -> Config:
    """``base`` on the demo's simulated bus, with its own control socket; the demo's input device."""
    return dataclasses.replace(
        base.with_overrides(port=str(port)),
        socket=SocketConfig(enabled=True, path=str(socket_path), mode=base.socket.mode),
        input=dataclasses.replace(base.input, device=DEMO_VID_PID),
        source="bridge demo",
    )


#: The presets a device demo's hat recalls (the game pad's scenario presses the hat up, then right).
DEMO_PRESETS = {
    "a": PresetConfig(pan_deg=30.0, tilt_deg=10.0),
    "b": PresetConfig(pan_deg=-30.0, tilt_deg=20.0),
}


def device_demo_config(base: Config, port: Path, socket_path: Path, device: str, vid_pid: str) -> Config:
    """The demo's config for a simulated SpaceMouse, game pad or joystick (``device``, firmware-sim's
    scenario of it, ``vid_pid`` its IDs): its presets a and b, recalled from the hat (up, right); down is
    home; the device steers by rate whatever ``mapping.mode`` says."""
    cfg = demo_config(base, port, socket_path)
    return dataclasses.replace(
        cfg,
        input=dataclasses.replace(cfg.input, device=vid_pid),
        presets={**cfg.presets, **DEMO_PRESETS},
        hat={**cfg.hat, "up": "recall:a", "right": "recall:b", "down": "home"},
        source=f"bridge demo --device {device}",
    )
