"""Real rigs over the pty (issue 16): firmware without Fast Sync Read, XL330 servos, `bridge calibrate`
against hard stops drawn at random, and teaching by hand. The simulator runs as its own process, the
bus speaks through the real dynamixel-sdk."""

from __future__ import annotations

import json
import logging
import random
import threading
from pathlib import Path

import pytest

from bridge.config import JointConfig, load_config
from bridge.servo.bus import DxlBus
from tests.cli_helpers import run_bridge as run

from .cli_helpers import sim_config
from .conftest import Probe, SimFactory, rig

DEG_PER_TICK = 360 / 4096


def test_firmware_44_starts_on_sync_read_from_the_first_reading(
    start_sim: SimFactory, caplog: pytest.LogCaptureFixture
) -> None:
    sim = start_sim(extra=["--firmware", "44"])
    bus = DxlBus.from_config(rig(sim.path))
    with caplog.at_level(logging.WARNING, logger="bridge.servo.bus"):
        first = bus.open()
        readings = [bus.read() for _ in range(5)]
    assert first.positions == (0.0, 0.0) and first.restarted
    assert all(r.positions == (0.0, 0.0) for r in readings)
    assert bus.firmware == (44, 44)
    assert not bus.fast_read_active
    assert bus.fast_read_missing == (
        "ID 1 (XL430-W250) has firmware v44; ID 2 (XL430-W250) has firmware v44, without Fast Sync Read "
        "(from v45)"
    )
    said = [r.getMessage() for r in caplog.records]
    assert said == [f"{sim.path}: {bus.fast_read_missing}; using Sync Read"]  # once
    assert bus.stats.fast_fallbacks == 0 and bus.stats.read_failures == 0
    bus.close()


def test_firmware_48_keeps_fast_sync_read(start_sim: SimFactory) -> None:
    sim = start_sim()
    bus = DxlBus.from_config(rig(sim.path))
    bus.open()
    assert bus.firmware == (48, 48) and bus.fast_read_active and bus.fast_read_missing == ""
    bus.close()


def test_bridge_run_on_firmware_44_with_no_config_change(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = start_sim(extra=["--firmware", "44"])
    config = sim_config(tmp_path, sim.path)
    summary = tmp_path / "s.json"
    code, _, err = run(
        [
            "run",
            "--config",
            str(config),
            "--no-socket",
            "--hid",
            "path:/dev/none",
            "--duration",
            "1",
            "--summary",
            str(summary),
        ],
        capsys,
    )
    assert code == 0, err
    result = json.loads(summary.read_text())
    assert result["stop"] == "duration"
    assert result["final"]["present"] == {"pan_deg": 0.0, "tilt_deg": 0.0}


def test_an_xl330_rig_sets_up_and_reads_current_based_servos(start_sim: SimFactory) -> None:
    sim = start_sim(model="XL330-M288", model_of=["2=XL330-M077"])
    joints = [
        JointConfig(name="pan", id=1, axis="pan", model="XL330-M288", min_deg=-90, max_deg=90),
        JointConfig(name="tilt", id=2, axis="tilt", model="XL330-M077", min_deg=-45, max_deg=45),
    ]
    bus = DxlBus.from_config(rig(sim.path, joints))
    first = bus.open()
    assert first.positions == (0.0, 0.0)
    assert bus.firmware == (52, 52) and bus.fast_read_active
    with Probe(sim) as p:
        assert p.get(1, "Model Number", "XL330-M288") == 1200
        assert p.get(2, "Model Number", "XL330-M077") == 1190
        assert p.get(1, "Current Limit", "XL330-M288") == 1750
        assert p.get(2, "Velocity Limit", "XL330-M077") == 1620
        assert p.get(1, "Shutdown", "XL330-M288") == 0x34  # the config's mask (the factory value is 53)
        assert p.get(1, "Torque Enable", "XL330-M288") == 1
    bus.close()


def _sim_rig(tmp_path: Path, sim_path: Path, pan_model: str = "XL430-W250") -> Path:
    """A rig config whose pan joint may go anywhere within the turn (the stops are the calibration's)."""
    text = (Path(__file__).resolve().parents[2] / "configs" / "default.toml").read_text()
    text = text.replace('port = "/tmp/dxl0"', f'port = "{sim_path}"').replace(
        "usb_latency_ms = 1.0 ", "usb_latency_ms = 10.0"
    )
    text = text.replace('model = "XL430-W250"        # XL430', f'model = "{pan_model}"        # XL430', 1)
    path = tmp_path / "rig.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("model", ["XL430-W250", "XL330-M288"])
def test_calibrate_finds_hard_stops_drawn_at_random(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str], model: str
) -> None:
    seed = random.randrange(1 << 30)
    rng = random.Random(seed)
    lo = rng.randrange(2048 - 1800, 2048 - 300)
    hi = rng.randrange(2048 + 300, 2048 + 1800)
    sim = start_sim(model=model, extra=["--hard-stop", f"1={lo}:{hi}"])
    config = _sim_rig(tmp_path, sim.path, model)
    out = tmp_path / "calibrated.toml"
    margin = rng.choice([2.0, 5.0, 7.5])
    code, stdout, err = run(
        [
            "calibrate",
            "--joint",
            "pan",
            "--config",
            str(config),
            "--output",
            str(out),
            "--margin-deg",
            str(margin),
            "--speed-deg-s",
            "360",
        ],
        capsys,
    )
    assert code == 0, f"seed {seed}: {err}"
    assert stdout == ""
    cal = load_config(out).joints[0]
    # the stops moved inward by the margin, within a tick of the stop (the motor stops at the stop)
    assert cal.min_deg == pytest.approx((lo - 2048) * DEG_PER_TICK + margin, abs=DEG_PER_TICK + 0.01), seed
    assert cal.max_deg == pytest.approx((hi - 2048) * DEG_PER_TICK - margin, abs=DEG_PER_TICK + 0.01), seed
    # only those two lines of the file changed
    before, after = config.read_text().splitlines(), out.read_text().splitlines()
    changed = [(a, b) for a, b in zip(before, after, strict=True) if a != b]
    assert [b.split("=")[0].strip() for _, b in changed] == ["min_deg", "max_deg"], changed
    assert all("#" in b for _, b in changed)  # their comments kept
    # every setting restored, the joint back where it started, no Overload
    with Probe(sim) as p:
        assert p.get(1, "Operating Mode", model) == 3
        assert p.get(1, "Goal PWM", model) == 885
        assert p.get(1, "Profile Velocity", model) == 0
        assert p.get(1, "Torque Enable", model) == 0
        assert p.get(1, "Hardware Error Status", model) == 0
        assert abs(p.get(1, "Present Position", model) - 2048) <= 3
        if model == "XL330-M288":
            assert p.get(1, "Goal Current", model) == 1750
    assert "stop at tick" in err


def test_calibrate_says_so_when_there_is_no_stop_or_the_joint_does_not_move(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    free = start_sim(name="free")
    config = _sim_rig(tmp_path, free.path)
    argv = ["calibrate", "--joint", "pan", "--config", str(config), "--speed-deg-s", "720"]
    code, out, err = run(argv, capsys)
    assert (code, out) == (1, "")
    assert err.endswith(
        "bridge: error: pan: ID 1: no stop within a turn in the positive direction (settings restored)\n"
    )
    with Probe(free) as p:
        assert (p.get(1, "Operating Mode"), p.get(1, "Goal PWM"), p.get(1, "Torque Enable")) == (3, 885, 0)
    free.stop()
    stuck = start_sim(name="stuck", extra=["--hard-stop", "1=2046:2050"])
    config = _sim_rig(tmp_path, stuck.path)
    code, out, err = run(["calibrate", "--joint", "pan", "--config", str(config)], capsys)
    assert (code, out) == (1, "")
    assert "pan: ID 1: the joint does not move" in err
    code, _, err = run(["calibrate", "--joint", "yaw", "--config", str(config)], capsys)
    assert code == 2 and "--joint: no joint named 'yaw'" in err


def test_check_direction_moves_five_degrees_and_back(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import io

    sim = start_sim()
    config = _sim_rig(tmp_path, sim.path)
    monkeypatch.setattr("sys.stdin", io.StringIO("n\n"))
    code, out, _ = run(["calibrate", "--joint", "pan", "--config", str(config), "--check-direction"], capsys)
    assert code == 0
    assert "moved ID 1 from tick 2048 to" in out and "(+5" in out
    assert out.rstrip().endswith("pan: direction does not match: set direction = -1 for this joint")
    with Probe(sim) as p:
        assert abs(p.get(1, "Present Position") - 2048) <= 3 and p.get(1, "Operating Mode") == 3


def test_teaching_by_hand_lets_go_of_the_rig_only_and_holds_where_it_was_left(start_sim: SimFactory) -> None:
    # the daemon in teach mode (what `bridge record --by-hand` runs): torque off on the rig's joints
    # only, the pose read as the hand moves it, steering refused, and torque back on where it was left
    from bridge.cli.record import Recorder
    from bridge.clock import SystemClock
    from bridge.daemon.inputs import DirectInput
    from bridge.daemon.loop import Daemon

    sim = start_sim(ids="1,2,3")
    with Probe(sim) as p:
        p.set(3, "Torque Enable", 1)  # not one of the rig's joints
    cfg = rig(sim.path, watchdog_ms=100)
    bus = DxlBus.from_config(cfg)
    clock = SystemClock()
    rec = Recorder(rate=10.0, button=None, has_roll=False)
    daemon = Daemon(cfg, bus, DirectInput(None, clock), clock, observers=[rec])
    daemon.open()
    daemon.teach()
    assert bus.limp
    with Probe(sim) as p:
        assert [p.get(i, "Torque Enable") for i in (1, 2, 3)] == [0, 0, 1]
    replies: list[dict[str, object]] = []
    asker = threading.Thread(
        target=lambda: replies.append(daemon.service.ask({"cmd": "goto", "pan_deg": 10.0}, "t", timeout=5.0))
    )
    asker.start()  # while the loop runs
    daemon.run(0.15, shutdown=False)
    asker.join(10.0)
    assert replies == [
        {
            "ok": False,
            "error": "goto: the rig is being taught by hand (bridge record --by-hand): torque is off; "
            "nothing moved",
        }
    ]
    sim.ctl(cmd="turn", id=1, ticks=341)
    sim.ctl(cmd="turn", id=2, ticks=-114)
    daemon.run(0.25, shutdown=False)
    daemon.end_teach()
    daemon.shutdown("hold")
    first, last = json.loads(rec.lines[0]), json.loads(rec.lines[-1])
    assert (first["pan_deg"], first["tilt_deg"]) == (0.0, 0.0)
    assert last["pan_deg"] == pytest.approx(341 * DEG_PER_TICK)
    assert last["tilt_deg"] == pytest.approx(-114 * DEG_PER_TICK)
    assert last["t"] > first["t"]
    with Probe(sim) as p:
        assert [p.get(i, "Torque Enable") for i in (1, 2, 3)] == [1, 1, 1]
        assert [p.get(i, "Goal Position") for i in (1, 2)] == [2048 + 341, 2048 - 114]
        assert [p.get(i, "Present Position") for i in (1, 2)] == [2048 + 341, 2048 - 114]


def test_record_by_hand_writes_the_keyframes(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = start_sim()
    config = sim_config(tmp_path, sim.path)
    out = tmp_path / "tour.jsonl"
    code, stdout, err = run(
        ["record", str(out), "--by-hand", "--config", str(config), "--rate", "20", "--duration", "0.3"],
        capsys,
    )
    assert code == 0, err
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert 5 <= len(lines) <= 7
    assert all(x["pan_deg"] == 0.0 and x["tilt_deg"] == 0.0 for x in lines)
    assert stdout.endswith(f"bridge record: {len(lines)} keyframes to {out}\n")
    with Probe(sim) as p:
        assert [p.get(i, "Torque Enable") for i in (1, 2)] == [1, 1]
