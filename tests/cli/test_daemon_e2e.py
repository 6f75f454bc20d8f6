"""The daemon as a process against the simulators: ``firmware-sim dxl`` on a pty (the real SDK and our
bus) and a trackball under umockdev (the real hidapi ``hidraw`` backend) replaying scripted motion and a
hid-recorder recording. The final orientation equals what the rotation core computes from the same
motion (within one servo tick); limits and speed bounds hold at every tick of the telemetry; signals stop
it within 200 ms with the shutdown policy applied; bad input opens nothing."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from firmware_sim.dxl.control import ControlClient

from bridge.config import Config, dump_config
from bridge.rotation.balls import arcball, camera_delta, project_sphere
from bridge.rotation.gimbal import pan_tilt_from_quat
from bridge.rotation.quaternion import multiply
from tests.cli_helpers import run_bridge
from tests.servo.conftest import Sim

FSIM = str(Path(sys.executable).with_name("firmware-sim"))
BRIDGE = [sys.executable, "-m", "bridge"]
TICK_DEG = 360.0 / 4096.0
SLIMBLADE = (
    Path(__file__).resolve().parents[1] / "data" / "hid-descriptors" / "kensington_slimblade_047d_2041.txt"
)


def rig_config(tmp_path: Path, sim: Sim, frame: str = "auto", **policy: object) -> Path:
    cfg = Config()
    cfg = dataclasses.replace(
        cfg.with_overrides(port=str(sim.path)),
        bus=dataclasses.replace(cfg.with_overrides(port=str(sim.path)).bus, usb_latency_ms=10.0),
        policy=dataclasses.replace(cfg.policy, **policy),
        mapping=dataclasses.replace(cfg.mapping, frame=frame),
    )
    path = tmp_path / "rig.toml"
    path.write_text(dump_config(cfg))
    return path


def build_testbed(tmp_path: Path, *source: str) -> Path:
    out = tmp_path / "tb"
    subprocess.run(
        [FSIM, "trackball", "build", *source, "--start-delay-ms", "1500", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    return out


def telemetry(path: Path) -> list[list[float | None]]:
    lines = path.read_text().splitlines()
    assert (
        lines[0]
        == "t,target_pan_deg,target_tilt_deg,goal_pan_deg,goal_tilt_deg,present_pan_deg,present_tilt_deg"
    )
    return [[float(c) if c else None for c in ln.split(",")] for ln in lines[1:]]


def expected_after_one_drag(dx: int, dy: int, frame: str = "eye") -> tuple[float, float]:
    """The rotation core's answer for one drag of (dx, dy) counts from the centre, from pan = tilt = 0:
    in the eye frame (the lecture's arcball) ``q0 * d``; in the level frame the rotation vector of ``d``,
    its part about the camera's up axis as pan and its part about the camera's left axis as -tilt."""
    c = Config().mapping.counts_per_unit
    d = camera_delta(arcball(project_sphere(0.0, 0.0), project_sphere(dx / c, -dy / c)))
    if frame == "level":
        w, x, y, z = d
        k = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w) / math.sqrt(x * x + y * y + z * z)
        return math.degrees(k * z), math.degrees(-k * y)
    pan, tilt = pan_tilt_from_quat(multiply((1.0, 0.0, 0.0, 0.0), d))
    return math.degrees(pan), math.degrees(tilt)


def check_bounds(rows: list[list[float | None]]) -> None:
    cfg = Config()
    vmax = cfg.motion.max_speed_deg_s
    for row in rows:
        gp, gt = row[3], row[4]
        assert gp is not None and gt is not None
        assert -170.0 - 1e-9 <= gp <= 170.0 + 1e-9
        assert -60.0 - 1e-9 <= gt <= 85.0 + 1e-9
    for a, b in itertools.pairwise(rows):
        dt = b[0] - a[0]
        speed = math.hypot(b[3] - a[3], b[4] - a[4]) / dt
        assert speed <= vmax * 1.0001, (a, b)


def run_daemon(
    tmp_path: Path, config: Path, testbed: Path, duration: float
) -> tuple[dict[str, object], list[list[float | None]]]:
    tel, summary = tmp_path / "tel.csv", tmp_path / "summary.json"
    argv = [FSIM, "trackball", "run", str(testbed), "--", *BRIDGE, "run", "--config", str(config), "--hid",
            "1209:0001", "--duration", str(duration), "--no-socket", "--telemetry", str(tel), "--summary",
            str(summary)]  # fmt: skip
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    return json.loads(summary.read_text()), telemetry(tel)


@pytest.mark.parametrize("frame", ["eye", "auto"])
def test_scripted_motion_ends_where_the_rotation_core_says(
    tmp_path: Path, sim: Sim, umockdev_run: str, frame: str
) -> None:
    script = tmp_path / "motion.jsonl"
    script.write_text("".join(json.dumps({"t": 0.01 * i, "dx": 20, "dy": -10}) + "\n" for i in range(30)))
    testbed = build_testbed(tmp_path, "--descriptor", str(SLIMBLADE), "--script", str(script))
    summary, rows = run_daemon(tmp_path, rig_config(tmp_path, sim, frame), testbed, 3.5)
    pan, tilt = expected_after_one_drag(600, -300, "eye" if frame == "eye" else "level")  # auto: level
    last = rows[-1]
    assert last[1] == pytest.approx(pan, abs=1e-9) and last[2] == pytest.approx(tilt, abs=1e-9)  # target
    assert abs(last[5] - pan) <= TICK_DEG and abs(last[6] - tilt) <= TICK_DEG
    check_bounds(rows)
    assert summary["limit_violations"] == 0
    # the reports' input-to-wire latency is measured (30 reports 10 ms apart; a starved reader takes
    # them in fewer batches, one sample a batch: a loaded CI run saw a single one)
    assert summary["latency_count"] >= 1


def test_a_recording_replays_through_the_daemon(tmp_path: Path, sim: Sim, umockdev_run: str) -> None:
    descriptor = " ".join(f"{b:02x}" for b in bytes.fromhex(
        "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
        "060600ff1901290215002501950275018102950175068103c0c0"))  # fmt: skip
    events = []
    for i in range(25):  # 25 reports: dx = -16 (left), dy = +8 (toward you: down)
        t = 0.012 * i
        events.append(f"E: {int(t):06d}.{round((t % 1) * 1e6):06d} 5 00 f0 08 00 00")
    rec = tmp_path / "ball.hid"
    rec.write_text(f"R: 75 {descriptor}\nN: Recorded Ball\nI: 3 1209 0001\n" + "\n".join(events) + "\n")
    testbed = build_testbed(tmp_path, "--recording", str(rec))
    _, rows = run_daemon(tmp_path, rig_config(tmp_path, sim, "eye"), testbed, 3.0)
    pan, tilt = expected_after_one_drag(-400, 200)
    assert pan > 0 and tilt < 0  # left and down
    last = rows[-1]
    assert abs(last[5] - pan) <= TICK_DEG and abs(last[6] - tilt) <= TICK_DEG
    check_bounds(rows)


def _bytes_in(sim: Sim) -> int:
    with ControlClient(sim.control_path) as c:
        stats: dict[str, int] = c.send({"cmd": "state"})["stats"]
    return stats["bytes_in"]


@pytest.mark.parametrize(
    ("sig", "policy", "torque"), [(signal.SIGTERM, "hold", 1), (signal.SIGINT, "torque_off", 0)]
)
def test_signals_stop_within_200_ms_with_the_shutdown_policy(
    tmp_path: Path, sim: Sim, sig: int, policy: str, torque: int
) -> None:
    config = rig_config(tmp_path, sim, shutdown=policy)
    argv = [
        *BRIDGE,
        "run",
        "--config",
        str(config),
        "--hid",
        "path:/dev/none",
        "--socket",
        str(tmp_path / "c.sock"),
    ]
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 20
    while not (tmp_path / "c.sock").exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.02)
    time.sleep(0.3)
    t0 = time.monotonic()
    proc.send_signal(sig)
    code = proc.wait(10)
    elapsed = time.monotonic() - t0
    assert code == 0
    assert elapsed < 0.2, f"exit took {elapsed * 1000:.0f} ms"
    assert not (tmp_path / "c.sock").exists()
    import dynamixel_sdk as sdk

    port = sdk.PortHandler(str(sim.path))
    port.openPort()
    port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)
    for servo in (1, 2):
        value, comm, _ = ph.read1ByteTxRx(port, servo, 64)
        assert (comm, value) == (0, torque)
    port.closePort()


def test_a_bad_config_opens_nothing(tmp_path: Path, sim: Sim) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(f'[bus]\nport = "{sim.path}"\nbaud = 1000000\n[motion]\nmax_speed = 10\n')
    proc = subprocess.run([*BRIDGE, "run", "--config", str(bad)], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert (
        proc.stderr
        == f"bridge: error: {bad}: motion.max_speed: unknown key (did you mean 'max_speed_deg_s'?)\n"
    )
    assert _bytes_in(sim) == 0


def test_a_missing_port_is_exit_1_in_one_line(tmp_path: Path) -> None:
    proc = subprocess.run(
        [*BRIDGE, "run", "--port", str(tmp_path / "nope"), "--no-socket", "--hid", "path:/dev/none"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("bridge: error: ") and str(tmp_path / "nope") in lines[-1]
    assert not [ln for ln in lines if ln.startswith("Traceback")]


def test_print_config_is_the_merged_config_as_toml(tmp_path: Path) -> None:
    from bridge.config import parse_config

    rig = tmp_path / "rig.toml"
    rig.write_text('[mapping]\nmode = "rate"\n[motion]\nmax_speed_deg_s = 90.0\n')
    proc = subprocess.run([*BRIDGE, "run", "--config", str(rig), "--port", "/dev/ttyUSB7", "--print-config"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    cfg = parse_config(proc.stdout, "printed")
    assert (cfg.mapping.mode, cfg.motion.max_speed_deg_s, cfg.bus.port) == ("rate", 90.0, "/dev/ttyUSB7")
    assert cfg.joints == Config().joints


def test_print_config_shows_the_command_line_in_place_of_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from bridge.config import parse_config

    default = Path(__file__).resolve().parents[2] / "configs" / "default.toml"
    argv = ["run", "--config", str(default), "--hid", "046d:c52f", "--baud", "57600"]
    code, out, err = run_bridge(
        [*argv, "--socket", str(tmp_path / "s.sock"), "--web", "8099", "--print-config"], capsys
    )
    assert (code, err) == (0, "")
    cfg = parse_config(out, "printed")
    assert (cfg.input.device, cfg.bus.baud, cfg.socket.path, cfg.web.bind) == (
        "046d:c52f",
        57600,
        str(tmp_path / "s.sock"),
        "8099",
    )
    code, out, err = run_bridge([*argv, "--no-socket", "--print-config"], capsys)
    assert (code, err) == (0, "")
    assert parse_config(out, "printed").socket.enabled is False


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("service", ["web", "remote"])
def test_services_start_before_the_watchdog_is_armed(tmp_path: Path, sim: Sim, service: str) -> None:
    # the web console's import and a Zenoh session take a second or more here; started after the rig's
    # setup armed the servos' Bus Watchdog (100 ms), they made it trip before the loop's first tick
    extra = (
        ["--web", "0"]
        if service == "web"
        else ["--remote", "rigs/t", "--zenoh-listen", f"tcp/127.0.0.1:{_free_port()}"]
    )
    summary = tmp_path / "s.json"
    proc = subprocess.run(
        [*BRIDGE, "run", "--config", str(rig_config(tmp_path, sim)), "--no-socket", *extra, "--duration", "1",
         "--summary", str(summary)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Bus Watchdog tripped" not in proc.stderr
    bus = json.loads(summary.read_text())["bus"]
    assert (bus["watchdog_trips"], bus["setups"]) == (0, 1), proc.stderr


def test_sighup_takes_the_safe_parameters_without_stopping(tmp_path: Path, sim: Sim) -> None:
    from bridge.frontends.socket.client import CtlClient

    config = rig_config(tmp_path, sim)
    sock = tmp_path / "c.sock"
    proc = subprocess.Popen([*BRIDGE, "run", "--config", str(config), "--hid", "path:/dev/none", "--socket",
                             str(sock)], stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 20
        while not sock.exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        with CtlClient(sock) as c:
            assert c.request({"cmd": "state"})["state"]["mode"] == "arcball"
        text = config.read_text().replace('mode = "arcball"', 'mode = "rate"')
        config.write_text(text.replace('port = "', 'port = "/moved'))  # a bus change: needs a restart
        proc.send_signal(signal.SIGHUP)
        deadline = time.monotonic() + 5
        while True:
            with CtlClient(sock) as c:
                state = c.request({"cmd": "state"})["state"]
            if state["mode"] == "rate" or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        assert state["mode"] == "rate" and state["bus"] == "ok"
        config.write_text("[mapping\n")  # broken: logged, the running config kept
        proc.send_signal(signal.SIGHUP)
        time.sleep(0.3)
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
    err = proc.stderr.read() if proc.stderr else ""
    assert "reload: [bus] and [[joints]] changes need a restart" in err
    assert "SIGHUP: keeping the running config" in err
