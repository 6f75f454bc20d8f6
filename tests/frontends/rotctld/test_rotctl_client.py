"""Debian's real hamlib client, ``rotctl -m 2 -r HOST:PORT`` (the NET rotctl backend, libhamlib-utils),
against a throwaway TCP server built on the pure protocol: what it sends, byte for byte, and that every
answer satisfies it.

Recorded (hamlib 4.5.4): the client opens with ``\\dump_state`` (and refuses, without sending, a ``P``
outside the ranges it reports: el beyond the tilt limits), then sends ``P %f %f``, ``p``, ``S``, ``K``,
``M %d %d``, ``_``, ``R %d``, and ``q`` as it closes.
"""

from __future__ import annotations

import math
import shutil
import socket
import subprocess
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import pytest

from bridge.frontends.rotctld.protocol import CommandReader, Quit, Request
from bridge.frontends.rotctld.rotator import RotatorRig, handle
from bridge.frontends.steering import Goto, Home, Limits, Pose, Rate, Steering, Stop

ROTCTL = shutil.which("rotctl")
pytestmark = pytest.mark.skipif(
    ROTCTL is None, reason="needs hamlib's rotctl (apt-get install libhamlib-utils)"
)

RIG = RotatorRig(Limits.from_degrees((-170.0, 170.0), (-60.0, 85.0)), north_pan=math.radians(20.0))


@dataclass
class Server:
    port: int
    sessions: list[bytes] = field(default_factory=list)
    steering: list[Steering] = field(default_factory=list)
    pose: Pose = field(default_factory=lambda: Pose(0.0, 0.0, math.radians(-10.0), math.radians(5.0)))
    closed: threading.Semaphore = field(default_factory=lambda: threading.Semaphore(0))


def _serve(sock: socket.socket, server: Server) -> None:
    while True:
        try:
            conn, _ = sock.accept()
        except OSError:
            return
        with conn:
            reader, got = CommandReader(), b""
            done = False
            while not done and (data := conn.recv(4096)):
                got += data
                for event in reader.feed(data):
                    if isinstance(event, Quit):
                        done = True
                        break
                    assert isinstance(event, Request)
                    h = handle(event, RIG, server.pose)
                    if h.steer is not None:
                        server.steering.append(h.steer)
                        if isinstance(h.steer, Goto):  # the rig "arrives" at once
                            p = h.steer
                            server.pose = replace(server.pose, target_pan=p.pan, target_tilt=p.tilt,
                                                  present_pan=p.pan, present_tilt=p.tilt)  # fmt: skip
                    conn.sendall(h.reply())
            server.sessions.append(got)
        server.closed.release()


@pytest.fixture
def server() -> Iterator[Server]:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    srv = Server(sock.getsockname()[1])
    thread = threading.Thread(target=_serve, args=(sock, srv), daemon=True)
    thread.start()
    yield srv
    sock.shutdown(socket.SHUT_RDWR)  # wakes the accept() (close alone does not)
    sock.close()
    thread.join(timeout=5)


def rotctl(server: Server, *args: str) -> subprocess.CompletedProcess[str]:
    assert ROTCTL is not None
    done = subprocess.run(
        [ROTCTL, "-m", "2", "-r", f"127.0.0.1:{server.port}", *args],
        capture_output=True, text=True, timeout=20, check=False,
    )  # fmt: skip
    assert server.closed.acquire(timeout=10), "the server did not see the session end"
    return done


def test_rotctl_sets_and_reads_the_position(server: Server) -> None:
    done = rotctl(server, "P", "110", "30")
    assert done.returncode == 0, done.stderr
    assert server.sessions[-1] == b"\\dump_state\nP 110.000000 30.000000\nq\n"
    [goto] = server.steering
    assert isinstance(goto, Goto)
    assert math.degrees(goto.pan) == pytest.approx(20.0 - 110.0)  # az = north_pan - pan
    assert math.degrees(goto.tilt) == pytest.approx(30.0)
    got = rotctl(server, "p")
    assert got.returncode == 0, got.stderr
    assert got.stdout == "110.00\n30.00\n"
    assert server.sessions[-1] == b"\\dump_state\np\nq\n"


def test_rotctl_stop_park_move_info(server: Server) -> None:
    for args in (["S"], ["K"], ["M", "8", "50"], ["M", "2", "-1"]):
        done = rotctl(server, *args)
        assert done.returncode == 0, done.stderr
    assert server.sessions == [
        b"\\dump_state\nS\nq\n",
        b"\\dump_state\nK\nq\n",
        b"\\dump_state\nM 8 50\nq\n",
        b"\\dump_state\nM 2 -1\nq\n",
    ]
    v = math.radians(15.0)  # 50 % of 30 deg/s
    assert server.steering == [Stop(), Home(), Rate(v, 0.0, deadman=False), Rate(0.0, v, deadman=False)]
    info = rotctl(server, "_")
    assert info.returncode == 0 and info.stdout.startswith("bridge pan-tilt gimbal\n")


def test_rotctl_gets_the_refusals(server: Server) -> None:
    unreachable = rotctl(server, "P", "215", "0")  # pan -195 or +165 ... +165 is reachable
    assert unreachable.returncode == 0
    beyond = rotctl(server, "P", "195", "0")  # pan -175 or +185: neither within +-170
    assert beyond.returncode != 0 and "Invalid parameter" in beyond.stdout + beyond.stderr
    assert server.sessions[-1] == b"\\dump_state\nP 195.000000 0.000000\nq\n"
    too_high = rotctl(server, "P", "10", "88")  # refused by the client: max_el=85 from \dump_state
    assert too_high.returncode != 0
    assert server.sessions[-1] == b"\\dump_state\nq\n"
    reset = rotctl(server, "R", "1")
    assert reset.returncode != 0 and "Feature not available" in reset.stdout + reset.stderr
    assert server.sessions[-1] == b"\\dump_state\nR 1\nq\n"
    assert len(server.steering) == 1  # only the reachable P moved anything
