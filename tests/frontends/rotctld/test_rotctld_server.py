"""The rotctld server on a live daemon in this process (the fake servo bus, the real clock): Debian's
real hamlib client, ``rotctl -m 2 -r HOST:PORT`` (libhamlib-utils), steers it and the servos are read
back; hamlib's recorded rotctld sessions are answered byte for byte over TCP; hand-made connections
take every error path.

The rig: pan -170..170, tilt 0..90 (the golden data's dummy rotator has el 0..90), the pan facing north
20 deg (az = 20 - pan), the ``_`` line of the dummy. One daemon for the module; each test starts with the
rig at az 0 (pan 20), el 0, nothing moving and nobody holding the lease.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from bridge.config import Config, parse_allow, parse_config
from bridge.daemon.commands.service import CommandService
from bridge.frontends.rotctld import server as rs
from bridge.frontends.rotctld.server import RotatorSettings, RotctldServer
from tests.live_daemon import Live, live_daemon

CLIENT = "rotctld:127.0.0.1"
GOLDEN = json.loads((Path(__file__).resolve().parents[2] / "data" / "rotctld-golden.json").read_text())
NORTH = 20.0
MOVE_SPEED = 300.0  # deg/s at M's speed 100 (a fast rig: the tests' moves take a fraction of a second)


@dataclass
class Rig:
    live: Live
    server: RotctldServer
    fenced: RotctldServer  # allows 10.0.0.0/8 only
    capped: RotctldServer  # two connections at most

    @property
    def service(self) -> CommandService:
        return self.live.service

    @property
    def port(self) -> int:
        return self.server.address[1]

    def servos_deg(self) -> tuple[float, float]:
        pan, tilt = self.live.bus.positions
        return math.degrees(pan), math.degrees(tilt)

    def goto(self, pan: float, tilt: float) -> None:
        reply = self.service.ask({"cmd": "goto", "pan_deg": pan, "tilt_deg": tilt}, "test")
        assert reply == {"ok": True}, reply
        wait_for(lambda: self.settled((pan, tilt)), f"the rig at rest at ({pan}, {tilt})")
        self.service.release("test")

    def settled(self, at: tuple[float, float]) -> bool:
        """At rest at ``at`` (deg): the command arrived, nothing moves, the servos are there (a glide may
        pass its target before it settles on it)."""
        pose = self.service.view.pose()
        return pose.goal == pose.target and not any(pose.velocity) and near(self.servos_deg(), at)

    def reset(self) -> None:
        self.server.keeper.stop()
        for client in (CLIENT, "test", "socket:1000"):
            self.service.release(client)
        self.goto(NORTH, 0.0)
        wait_for(lambda: not any(self.service.view.pose().velocity), "the rig at rest")


def near(a: tuple[float, ...], b: tuple[float, ...], tol_deg: float = 1e-6) -> bool:
    return all(abs(x - y) <= tol_deg for x, y in zip(a, b, strict=True))


def wait_for(pred: Callable[[], Any], what: str, timeout: float = 20.0) -> Any:
    deadline = time.monotonic() + timeout
    while True:
        got = pred()
        if got:
            return got
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.002)


def _server(allow: list[str], holder: list[RotctldServer], **kw: Any) -> Any:
    def start(service: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        settings = RotatorSettings(math.radians(NORTH), math.radians(MOVE_SPEED), "Dummy rotator")
        srv = RotctldServer(service, "127.0.0.1", 0, allow=parse_allow(allow), settings=settings, **kw)
        srv.start()
        stack.callback(srv.close)
        holder.append(srv)

    return start


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    cfg = Config()
    cfg = dataclasses.replace(
        cfg,
        joints=[
            dataclasses.replace(cfg.joints[0]),
            dataclasses.replace(cfg.joints[1], min_deg=0.0, max_deg=90.0),
        ],
        policy=dataclasses.replace(cfg.policy, rate_timeout_s=0.5),  # the keeper refreshes every third
        # of it from a normal-priority thread: 0.15 s was starved out on a loaded machine
        motion=dataclasses.replace(cfg.motion, max_speed_deg_s=1000.0, max_accel_deg_s2=50000.0),
    )
    servers: list[RotctldServer] = []
    ends = [
        _server(["127.0.0.0/8"], servers),
        _server(["10.0.0.0/8"], servers),
        _server(["127.0.0.0/8"], servers, max_connections=2),
    ]
    with live_daemon(cfg, start=(math.radians(NORTH), 0.0), front_ends=ends) as live:
        yield Rig(live, *servers)


@pytest.fixture
def rot(rig: Rig) -> Iterator[Rig]:
    rig.reset()
    yield rig
    rig.reset()


def connect(port: int) -> socket.socket:
    conn = socket.create_connection(("127.0.0.1", port), timeout=10.0)
    return conn


def session(port: int, sent: bytes) -> bytes:
    """Send ``sent``, close the sending side, read everything until the server closes."""
    with connect(port) as conn:
        conn.sendall(sent)
        conn.shutdown(socket.SHUT_WR)
        out = b""
        while chunk := conn.recv(4096):
            out += chunk
        return out


def ask(conn: socket.socket, line: bytes, answer_lines: int) -> bytes:
    conn.sendall(line)
    out = b""
    while out.count(b"\n") < answer_lines:
        chunk = conn.recv(4096)
        assert chunk, f"closed after {out!r}"
        out += chunk
    return out


@pytest.fixture
def rotctl(rig: Rig, rotctl_exe: str) -> Callable[..., subprocess.CompletedProcess[str]]:
    """``rotctl -m 2 -r 127.0.0.1:PORT ARGS`` against the server."""

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([rotctl_exe, "-m", "2", "-r", f"127.0.0.1:{rig.port}", *args],
                              capture_output=True, text=True, timeout=30, check=False)  # fmt: skip

    return run


Rotctl = Callable[..., subprocess.CompletedProcess[str]]


# --- the real client ---------------------------------------------------------------------------------


def test_rotctl_sets_and_reads_the_position(rot: Rig, rotctl: Rotctl) -> None:
    done = rotctl("P", "110", "30")
    assert done.returncode == 0, done.stderr
    wait_for(lambda: rot.settled((NORTH - 110.0, 30.0)), "the servos at pan -90, tilt 30")
    got = rotctl("p")
    assert (got.returncode, got.stdout) == (0, "110.00\n30.00\n"), got.stderr
    assert rot.service.holder() == CLIENT
    done = rotctl("P", "-90", "0")  # az 270: pan -250 or 110; 110 is within the limits
    assert done.returncode == 0, done.stderr
    wait_for(lambda: rot.settled((110.0, 0.0)), "the servos at pan 110")
    assert rotctl("p").stdout == "270.00\n0.00\n"


def test_rotctl_moves_on_after_it_disconnects_until_stopped(rot: Rig, rotctl: Rotctl) -> None:
    done = rotctl("M", "8", "10")  # left (CCW) at 10 % of 300 deg/s; rotctl then quits
    assert done.returncode == 0, done.stderr
    start = rot.server.keeper.refreshes
    wait_for(lambda: rot.server.keeper.refreshes >= start + 6, "six refreshes after the client left")
    pose = rot.service.view.pose()
    assert pose.velocity[0] > 0.0 and rot.servos_deg()[0] > NORTH  # still turning, counter-clockwise
    assert rotctl("S").returncode == 0
    wait_for(lambda: not any(rot.service.view.pose().velocity), "stopped")
    assert rot.server.keeper.client is None
    assert rotctl("K").returncode == 0  # park: the home pose
    wait_for(lambda: rot.settled((0.0, 0.0)), "parked at home")


def test_rotctl_move_ends_at_a_limit(rot: Rig, rotctl: Rotctl) -> None:
    assert rotctl("M", "2", "100").returncode == 0  # up at 300 deg/s to the tilt limit, 90
    wait_for(lambda: rot.server.keeper.client is None, "the move over at the limit")
    wait_for(lambda: rot.settled((NORTH, 90.0)), "the servos at el 90")
    assert rotctl("p").stdout == "0.00\n90.00\n"


def test_rotctl_gets_the_refusals(rot: Rig, rotctl: Rotctl) -> None:
    beyond = rotctl("P", "195", "10")  # pan -175 or 185: neither within +-170
    assert beyond.returncode != 0 and "Invalid parameter" in beyond.stdout + beyond.stderr
    too_high = rotctl("P", "10", "95")  # refused by the client itself: max_el=90 from \dump_state
    assert too_high.returncode != 0
    reset = rotctl("R", "1")
    assert reset.returncode != 0 and "Feature not available" in reset.stdout + reset.stderr
    assert rot.service.ask({"cmd": "lease", "action": "request"}, "socket:1000")["ok"]
    held = rotctl("P", "10", "10")
    assert held.returncode != 0 and "rejected" in (held.stdout + held.stderr).lower()
    assert near(rot.servos_deg(), (NORTH, 0.0))  # nothing moved
    # a command that does not steer needs no lease (rotctl prints an empty line after the info)
    assert rotctl("_").stdout.startswith("Dummy rotator\n")


# --- hamlib's own sessions, over TCP -----------------------------------------------------------------------


def test_hamlibs_recorded_sessions_are_answered_byte_for_byte(rot: Rig) -> None:
    replayed = 0
    for vector in GOLDEN["vectors"]:
        if "dump_state" in vector["sent"]:
            continue  # the recording's dummy reports its own ranges and model (the pure tests have them)
        rot.reset()
        got = session(rot.port, vector["sent"].encode("latin-1"))
        assert got == vector["answer"].encode("latin-1"), vector
        replayed += 1
    assert replayed == 43


def test_dump_state_is_a_net_rotators(rot: Rig) -> None:
    assert session(rot.port, b"\\dump_state\n") == (
        b"1\n2\nmin_az=-180.000000\nmax_az=360.000000\nmin_el=0.000000\nmax_el=90.000000\n"
        b"south_zero=0\nrot_type=AzEl\ndone\n"
    )


# --- hand-made connections -----------------------------------------------------------------------------


def test_the_lease_held_elsewhere_is_refused_and_moves_nothing(rot: Rig) -> None:
    assert rot.service.ask({"cmd": "lease", "action": "request"}, "socket:1000")["ok"]
    assert session(rot.port, b"P 10 20\nM 8 50\nK\n+S\np\n") == (
        b"RPRT -9\nRPRT -9\nRPRT -9\nstop:\nRPRT -9\n0.00\n0.00\n"
    )
    assert near(rot.servos_deg(), (NORTH, 0.0))
    assert rot.server.keeper.client is None


def test_errors_unknown_unavailable_and_unreachable(rot: Rig) -> None:
    assert session(rot.port, b"Z\n\\foo\nR 1\nP 200 0\nP 10 -1\nM 3 50\nM 8 0\n;P x 1\n") == (
        b"RPRT -4\nRPRT -4\nRPRT -11\nRPRT -1\nRPRT -1\nRPRT -1\nRPRT -1\nset_pos: x 1;RPRT -1\n"
    )
    assert near(rot.servos_deg(), (NORTH, 0.0))


def test_a_move_is_replaced_by_the_hosts_next_command(rot: Rig) -> None:
    with connect(rot.port) as conn:
        assert ask(conn, b"M 16 100\n", 1) == b"RPRT 0\n"
        assert rot.server.keeper.client == CLIENT
        assert ask(conn, b"P 0 45\n", 1) == b"RPRT 0\n"  # ends the move: no refresh after it
        assert rot.server.keeper.client is None
    wait_for(lambda: rot.settled((NORTH, 45.0)), "the servos at az 0, el 45")


def test_a_peer_outside_the_allow_list_is_closed_unread(rot: Rig) -> None:
    before = rot.fenced.refused
    with connect(rot.fenced.address[1]) as conn:
        with contextlib.suppress(OSError):
            conn.sendall(b"P 10 20\n")
        with contextlib.suppress(ConnectionResetError):
            assert conn.recv(100) == b""
    wait_for(lambda: rot.fenced.refused == before + 1, "the connection refused")
    assert rot.fenced.commands == 0
    assert near(rot.servos_deg(), (NORTH, 0.0))


def test_connections_beyond_the_cap_are_closed(rot: Rig) -> None:
    port = rot.capped.address[1]
    with connect(port) as a, connect(port) as b:
        assert ask(a, b"_\n", 1) == b"Dummy rotator\n"
        assert ask(b, b"_\n", 1) == b"Dummy rotator\n"
        before = rot.capped.refused
        with connect(port) as c, contextlib.suppress(ConnectionResetError):
            assert c.recv(100) == b""
        assert rot.capped.refused == before + 1
        assert ask(a, b"p\n", 2) == b"0.00\n0.00\n"  # the two open ones go on


def test_a_command_unfinished_after_4096_bytes_closes_the_connection(rot: Rig) -> None:
    assert session(rot.port, b"p\nP" + b" " * 5000) == b"0.00\n0.00\n"


def test_a_flood_is_slowed_down_by_the_token_bucket(rot: Rig) -> None:
    count = 2000
    with connect(rot.port) as flood:
        t0 = time.monotonic()
        flood.sendall(b"_\n" * count)
        flood.settimeout(0.3)
        got = b""
        with contextlib.suppress(TimeoutError):
            while len(got) < 14 * count and time.monotonic() - t0 < 0.5:
                got += flood.recv(65536)
        elapsed = time.monotonic() - t0
        answered = got.count(b"\n")
        assert rs.BURST <= answered <= rs.BURST + rs.COMMANDS_PER_S * elapsed + 1
        # meanwhile another connection is answered at once
        with connect(rot.port) as other:
            assert ask(other, b"p\n", 2) == b"0.00\n0.00\n"


def test_north_pan_defaults_to_the_sites() -> None:
    rotator = parse_config("[rotator]\nnorth_pan_deg = -30.0\n", "a.toml").rotator
    assert rotator.north_pan_rad(None) == pytest.approx(math.radians(-30.0))
    site = parse_config("[site]\nlat_deg = 1.0\nlon_deg = 2.0\nnorth_pan_deg = 12.5\n", "b.toml")
    assert site.rotator.north_pan_deg is None
    assert site.rotator.north_pan_rad(site.site) == pytest.approx(math.radians(12.5))
    assert Config().rotator.north_pan_rad(None) == 0.0
