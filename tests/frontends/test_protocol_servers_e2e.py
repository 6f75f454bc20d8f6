"""Both protocol servers in ``bridge run`` as a process against ``firmware-sim dxl``: the real clients
(visca-over-ip's ``Camera``; Debian's ``rotctl -m 2``) steer the rig and the servos are read back from
the simulator's control table (``peek`` at Present Position). One daemon and one simulator for the
module. Then ``bridge run``'s options: bad values exit 2 before anything opens, a port in use exits 1,
``--print-config`` shows them."""

from __future__ import annotations

import re
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from visca_over_ip import Camera

from bridge.config import parse_config
from bridge.frontends.visca.framing import encode_packet
from bridge.frontends.visca.messages import encode_nibbles
from tests.cli_helpers import run_bridge
from tests.reliability.harness import PRESENT_POSITION, Bridge, peek, start_bridge, write_config
from tests.servo.conftest import Sim, launch

TICK_DEG = 360.0 / 4096.0
VISCA_HOST = "127.0.0.2"  # the client binds the camera's port number on every address itself


@dataclass
class Rig:
    sim: Sim
    bridge: Bridge
    visca_port: int
    rotctld_port: int

    def servos_deg(self) -> tuple[float, float]:
        """Where the simulated servos are (their Present Position registers; zero tick 2048)."""
        return tuple(  # type: ignore[return-value]
            (peek(self.sim, i, PRESENT_POSITION, 4) - 2048) * TICK_DEG for i in (1, 2)
        )

    def wait_servos(self, pan: float, tilt: float, tol: float = 1.5 * TICK_DEG) -> tuple[float, float]:
        """The servos at rest within ``tol`` of ``(pan, tilt)``: the same reading twice, 50 ms apart (a
        simulated servo may pass its goal by a tick or two before it settles)."""
        last: list[tuple[float, float]] = []

        def there() -> tuple[float, float] | None:
            got = self.servos_deg()
            still = bool(last) and last[-1] == got
            last.append(got)
            time.sleep(0.05)
            return got if still and abs(got[0] - pan) <= tol and abs(got[1] - tilt) <= tol else None

        try:
            return wait_for(there, f"the servos at rest at ({pan}, {tilt})")
        except AssertionError as exc:
            tail = "\n".join(line for _, line in self.bridge.log[-15:])
            raise AssertionError(
                f"{exc}; read {last[-3:]}; the daemon's newest record {self.bridge.latest().raw}; "
                f"log tail:\n{tail}"
            ) from None


def wait_for(pred: Callable[[], Any], what: str, timeout: float = 30.0) -> Any:
    deadline = time.monotonic() + timeout
    while True:
        got = pred()
        if got:
            return got
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    tmp = tmp_path_factory.mktemp("protocols")
    sim = launch(tmp)
    # the Bus Watchdog at 500 ms: a loaded machine's stall must not restart the servos from where they
    # are, dropping the command under test (the watchdog's own tests are in tests/reliability)
    # the rate's deadman at 0.5 s: the rate keeper refreshes every third of it from a normal-priority
    # thread, which a loaded machine starved past 0.2 s
    config = write_config(tmp, sim, bus={"watchdog_ms": 500}, policy={"rate_timeout_s": 0.5})
    bridge = start_bridge(tmp, config, extra=["--visca", f"{VISCA_HOST}:0", "--rotctld", "0"])
    try:
        log = "\n".join(line for _, line in bridge.log)
        visca = re.search(r"VISCA over IP on udp \S+:(\d+)", log)
        rot = re.search(r"rotctld on tcp 127\.0\.0\.1:(\d+)", log)
        assert visca is not None and rot is not None, log
        yield Rig(sim, bridge, int(visca.group(1)), int(rot.group(1)))
    finally:
        done = bridge.finish()
        sim.stop()
    assert done.code == 0, done.log[-20:]
    assert not done.tracebacks()
    done.check_limits()


Rotctl = Callable[..., subprocess.CompletedProcess[str]]


@pytest.fixture
def rotctl(rig: Rig, rotctl_exe: str) -> Rotctl:
    """``rotctl -m 2 -r 127.0.0.1:PORT ARGS`` against the daemon's rotctld."""

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([rotctl_exe, "-m", "2", "-r", f"127.0.0.1:{rig.rotctld_port}", *args],
                              capture_output=True, text=True, timeout=30, check=False)  # fmt: skip

    return run


def test_the_visca_client_steers_the_servos(rig: Rig) -> None:
    cam = Camera(VISCA_HOST, rig.visca_port)
    try:
        cam.pantilt(24, 24, pan_position=-360, tilt_position=144)  # 25 deg left, 10 deg up
        pan, tilt = rig.wait_servos(25.0, 10.0)
        got = cam.get_pantilt_position()  # from the servos: within the tick (1.3 units) they may move
        assert abs(got[0] - (-pan * 14.4)) <= 2.0 and abs(got[1] - tilt * 14.4) <= 2.0, (got, pan, tilt)
        cam.pantilt(-24, 0)  # drive left at 60 deg/s until stopped
        wait_for(lambda: rig.servos_deg()[0] > 40.0, "the drive under way")
        cam.pantilt(0, 0)
        wait_for(lambda: rig.bridge.latest().goal == rig.bridge.latest().target, "the drive stopped")
        cam.save_preset(4)
        cam.pantilt_home()
        rig.wait_servos(0.0, 0.0)
        sent = time.monotonic()
        cam.recall_preset(4)  # where the servos were when it was stored
        rec = rig.bridge.wait_record(lambda r: r.target[0] > 40.0, "the recall's target", after=sent)
        rig.wait_servos(*rec.target)
    finally:
        cam.close_connection()
    rig.bridge.ctl(cmd="lease", action="request", force=True)  # the next test's client may steer at once
    rig.bridge.ctl(cmd="lease", action="release")


def test_the_visca_completion_comes_when_the_servos_arrive(rig: Rig) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(20.0)
        body = b"\x81\x01\x06\x02\x18\x18" + encode_nibbles(288) + encode_nibbles(-144) + b"\xff"
        peer.sendto(encode_packet(0x0100, 41, body), (VISCA_HOST, rig.visca_port))  # pan -20, tilt -10
        assert peer.recv(64).hex() == "0111000300000029" + "9041ff"
        assert peer.recv(64).hex() == "0111000300000029" + "9051ff"
        pan, tilt = rig.servos_deg()  # within a tick when the completion came
        assert abs(pan + 20.0) <= TICK_DEG + 1e-9 and abs(tilt + 10.0) <= TICK_DEG + 1e-9
    rig.bridge.ctl(cmd="lease", action="request", force=True)
    rig.bridge.ctl(cmd="lease", action="release")


def test_rotctl_steers_the_servos_and_its_move_outlives_the_connection(rig: Rig, rotctl: Rotctl) -> None:
    done = rotctl("P", "300", "45")  # az 300: pan 60 (az = 0 - pan, modulo 360)
    assert done.returncode == 0, done.stderr
    pan, tilt = rig.wait_servos(60.0, 45.0)
    got = rotctl("p")
    assert got.returncode == 0, got.stderr
    az, el = (float(x) for x in got.stdout.split())
    # where the servos are (they may have moved a tick between the two reads)
    assert abs(az - (-pan) % 360.0) <= 1.5 * TICK_DEG and abs(el - tilt) <= 1.5 * TICK_DEG, (
        az,
        el,
        pan,
        tilt,
    )
    assert rotctl("M", "16", "50").returncode == 0  # right (CW) at 15 deg/s; rotctl quits
    left = time.monotonic()
    # four times the 0.5 s deadman after the client went, the target still turns (15 deg/s)
    rec = rig.bridge.wait_record(lambda r: r.t > left + 2.0, "a record 2 s later")
    assert rec.target[0] < pan - 25.0 and rec.goal != rec.target
    assert rotctl("S").returncode == 0
    stopped = rig.bridge.wait_record(lambda r: r.goal == r.target, "the move stopped", after=time.monotonic())
    rig.wait_servos(*stopped.target)
    assert rotctl("K").returncode == 0
    rig.wait_servos(0.0, 0.0)
    rig.bridge.ctl(cmd="lease", action="request", force=True)
    rig.bridge.ctl(cmd="lease", action="release")


# --- bridge run's options ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["--visca", "nonsense"],
            "--visca: 'nonsense': the port must be a number from 0 to 65535, got 'nonsense'",
        ),
        (["--visca", "::1:52381"], "--visca: '::1:52381': an IPv6 address goes in brackets, e.g. [::1]:8080"),
        (
            ["--rotctld", "70000"],
            "--rotctld: '70000': the port must be a number from 0 to 65535, got '70000'",
        ),
        (["--rotctld", ":4533"], "--rotctld: ':4533': give HOST:PORT, or only the port for 127.0.0.1"),
    ],
)
def test_bad_values_exit_2_before_anything_opens(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run_bridge(["run", "--port", "/dev/nonexistent-bus", "--no-socket", *argv], capsys)
    assert code == 2
    assert err == f"bridge: error: {message}\n"
    assert "nonexistent-bus" not in err  # nothing was opened


def test_a_bad_allow_list_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "rig.toml"
    cfg.write_text('[rotator]\nallow = ["192.168.1.5/24"]\n')
    code, _, err = run_bridge(["run", "--config", str(cfg), "--rotctld", "4533", "--print-config"], capsys)
    assert code == 2
    assert "rotator.allow[0]: '192.168.1.5/24' has host bits set (did you mean '192.168.1.0/24'?)" in err


@pytest.mark.parametrize("which", ["visca", "rotctld"])
def test_a_port_in_use_exits_1_before_the_rig_is_set_up(
    which: str, capsys: pytest.CaptureFixture[str]
) -> None:
    kind = socket.SOCK_DGRAM if which == "visca" else socket.SOCK_STREAM
    with socket.socket(socket.AF_INET, kind) as holder:
        holder.bind(("127.0.0.1", 0))
        if kind == socket.SOCK_STREAM:
            holder.listen()
        port = holder.getsockname()[1]
        code, _, err = run_bridge(
            ["run", "--port", "/dev/nonexistent-bus", "--no-socket", f"--{which}", str(port)], capsys
        )
    proto, name = ("udp", "VISCA over IP") if which == "visca" else ("tcp", "rotctld")
    # the front ends start before the rig is opened: the bus that is not there is never reached
    assert (code, err) == (1, f"bridge: error: {name}: cannot listen on {proto} 127.0.0.1:{port}: "
                              "Address already in use\n")  # fmt: skip


def test_print_config_shows_the_servers(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_bridge(
        ["run", "--no-socket", "--visca", "0.0.0.0:52381", "--rotctld", "4533", "--print-config"], capsys
    )
    assert (code, err) == (0, "")
    cfg = parse_config(out, "printed")
    assert (cfg.visca.bind, cfg.rotator.bind) == ("0.0.0.0:52381", "4533")
    assert "# north_pan_deg: unset" in out
    code, out, _ = run_bridge(["run", "--no-socket", "--print-config"], capsys)
    assert (parse_config(out, "printed").visca.bind, parse_config(out, "printed").rotator.bind) == ("", "")
