"""`bridge demo`, live `bridge replay` and `bridge record` end to end against the simulators."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest
from firmware_sim.trackball.scenarios import state_at

from bridge.cli import demo as demo_cli
from bridge.cli import main as bridge_main
from bridge.keyframes import load_keyframes
from tests.cli.test_daemon_e2e import BRIDGE, FSIM, TICK_DEG, build_testbed, rig_config, telemetry
from tests.servo.conftest import Sim

ROOT = Path(__file__).resolve().parents[2]


def _leftovers() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).glob("bridge-demo-*")}


@pytest.mark.parametrize("fake", [False, True], ids=["umockdev-or-fake", "fake-trackball"])
def test_demo_runs_and_cleans_up(fake: bool, tmp_path: Path) -> None:
    before = _leftovers()
    argv = [*BRIDGE, "demo", "--duration", "3", "--plot", str(tmp_path / "demo.png")]
    if fake:
        argv.append("--fake-trackball")
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=90, check=False)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "p99" in out and "ticks in" in out and "tracking error" in out and "CPU" in out
    mode = "in-process fake" if fake or not shutil.which("umockdev-run") else "umockdev"
    assert mode in proc.stderr
    assert (tmp_path / "demo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _leftovers() == before  # temporary files removed
    # the simulators are gone
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True, check=True).stdout
    assert not [ln for ln in ps.splitlines() if "firmware-sim dxl" in ln and "bridge-demo-" in ln]


def spacemouse_end() -> tuple[float, float]:
    """Where firmware-sim's SpaceMouse scenario steers a pan-tilt rig (deg): the rates of its report-2
    deflections (twist: pan' = -90 r(Rz), front: tilt' = +90 r(Rx)), each held until the next."""
    from firmware_sim.trackball.scenarios import SCENARIOS

    from bridge.control.axes import AxisShaping

    sc = SCENARIOS["spacemouse"]
    shape = AxisShaping()
    pan = tilt = 0.0
    t, step = 0.0, 0.016  # report 2 (rotations) every 16 ms, alternating with report 1
    while t < sc.duration:
        axes = {k: round(v * 350) / 350 for k, v in state_at(sc.keyframes, t).axes.items()}
        pan += -90.0 * shape(axes.get("rz", 0.0)) * step
        tilt += 90.0 * shape(axes.get("rx", 0.0)) * step
        t += step
    return pan, tilt


@pytest.mark.parametrize(("device", "fake"), [("spacemouse", False), ("gamepad", True)])
def test_demo_with_a_spacemouse_or_a_game_pad_steers_by_rate(device: str, fake: bool, tmp_path: Path) -> None:
    argv = [*BRIDGE, "demo", "--device", device, "--plot", str(tmp_path / "demo.png")]
    if fake:
        argv.append("--fake-trackball")
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert f"bridge demo: {device} via" in proc.stderr and "it steers by rate" in proc.stderr
    mode = "in-process fake" if fake or not shutil.which("umockdev-run") else "umockdev"
    assert mode in proc.stderr
    m = re.search(r"ended at pan (-?[0-9.]+) deg, tilt (-?[0-9.]+) deg", proc.stdout)
    assert m is not None, proc.stdout
    pan, tilt = float(m.group(1)), float(m.group(2))
    if device == "gamepad":
        assert (pan, tilt) == (0.0, 0.0)  # its last act: cross (button 2), home
    else:
        want = spacemouse_end()
        assert want[0] > 2.0 and want[1] < -5.0  # right then more left; down then less up
        # on the real clock: a report the loaded machine plays late holds its deflection longer (the exact
        # integral is tests/daemon/test_axis_devices.py's, on the fake clock). Here within 8 deg: a
        # loaded CI run ended at pan 7.03 against 3.04
        assert pan == pytest.approx(want[0], abs=8.0) and tilt == pytest.approx(want[1], abs=8.0)
    assert (tmp_path / "demo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_without_the_simulators_says_how_to_get_them(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(demo_cli, "firmware_sim_command", lambda: None)
    assert bridge_main(["demo"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bridge: error: bridge demo needs the simulators (the firmware-sim command)")
    assert "uv sync --extra sim" in err and err.count("\n") == 1


def test_live_replay_ends_on_the_last_keyframe(tmp_path: Path, sim: Sim) -> None:
    tour = tmp_path / "tour.csv"
    tour.write_text("t,pan_deg,tilt_deg\n0,10,0\n0.6,30,15\n1.2,-20,5\n")
    tel = tmp_path / "tel.csv"
    proc = subprocess.run(
        [
            *BRIDGE,
            "replay",
            str(tour),
            "--config",
            str(rig_config(tmp_path, sim)),
            "--telemetry",
            str(tel),
            "--approach-speed",
            "120",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    rows = telemetry(tel)
    last = rows[-1]
    assert abs(last[5] - (-20.0)) <= TICK_DEG and abs(last[6] - 5.0) <= TICK_DEG
    assert last[3] == pytest.approx(-20.0) and last[4] == pytest.approx(5.0)
    # the torque stays on: the gimbal holds the last keyframe
    import dynamixel_sdk as sdk

    port = sdk.PortHandler(str(sim.path))
    port.openPort()
    port.setBaudRate(1_000_000)
    assert sdk.PacketHandler(2.0).read1ByteTxRx(port, 1, 64)[:2] == (1, 0)
    port.closePort()


def test_live_replay_refuses_an_unreachable_keyframe_before_opening_the_port(
    tmp_path: Path, sim: Sim
) -> None:
    tour = tmp_path / "tour.csv"
    tour.write_text("t,pan_deg,tilt_deg\n0,0,0\n1,175,0\n")
    proc = subprocess.run(
        [*BRIDGE, "replay", str(tour), "--port", str(sim.path)], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith(
        f"bridge: error: {tour}:3: keyframe 2 (t=1) points outside the joint limits"
    )
    from firmware_sim.dxl.control import ControlClient

    with ControlClient(sim.control_path) as c:
        assert c.send({"cmd": "state"})["stats"]["bytes_in"] == 0


def test_record_at_a_rate_gives_a_replayable_tour(tmp_path: Path, sim: Sim, umockdev_run: str) -> None:
    script = tmp_path / "m.jsonl"
    script.write_text("".join(json.dumps({"t": 0.01 * i, "dx": 30}) + "\n" for i in range(40)))
    testbed = build_testbed(
        tmp_path,
        "--descriptor",
        str(ROOT / "tests/data/hid-descriptors/kensington_slimblade_047d_2041.txt"),
        "--script",
        str(script),
    )
    out = tmp_path / "rec.jsonl"
    proc = subprocess.run(
        [
            FSIM,
            "trackball",
            "run",
            str(testbed),
            "--",
            *BRIDGE,
            "record",
            str(out),
            "--config",
            str(rig_config(tmp_path, sim)),
            "--hid",
            "1209:0001",
            "--rate",
            "20",
            "--duration",
            "3",
            "--socket",
            str(tmp_path / "r.sock"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("bridge record: ") and "keyframes to" in proc.stdout
    keys = load_keyframes(out)
    assert len(keys) >= 50
    assert all(b > a for a, b in zip(keys.times, keys.times[1:], strict=False))
    assert keys.times[0] == 0.0
    # the camera turned right (negative pan) and the file replays as a dry run
    from bridge.rotation.gimbal import pan_tilt_from_quat

    assert math.degrees(pan_tilt_from_quat(keys.quats[-1])[0]) < -10.0
    assert bridge_main(["replay", str(out), "--dry-run", "-o", str(tmp_path / "dry.csv")]) == 0
