"""The VISCA over IP server on a live daemon in this process (the fake servo bus, the real clock): the
real client, the PyPI package ``visca-over-ip`` (its ``Camera``), steers it and the servos are read
back; hand-made datagrams take every error path.

``Camera(ip, port)`` binds its inquiry socket to the camera's port number on every address, so the
server listens on 127.0.0.2 and the client's replies go to 127.0.0.1. One daemon for the module; each
test starts from the rig at rest with nobody holding the lease.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from visca_over_ip import Camera
from visca_over_ip.exceptions import ViscaException

from bridge.config import Config, parse_allow
from bridge.daemon.build import tick_tolerance
from bridge.daemon.commands.service import CommandService
from bridge.frontends.visca import server as vs
from bridge.frontends.visca.framing import encode_packet
from bridge.frontends.visca.messages import encode_nibbles
from bridge.frontends.visca.server import ViscaServer
from bridge.frontends.visca.units import ViscaUnits
from tests.live_daemon import Live, live_daemon

HOST = "127.0.0.2"
CLIENT = "visca:127.0.0.1"
H = bytes.fromhex
TICK = math.radians(360.0 / 4096.0)


@dataclass
class Rig:
    live: Live
    server: ViscaServer
    fenced: ViscaServer  # allows 10.0.0.0/8 only: everything from here is refused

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
        """Put the rig at ``(pan, tilt)`` deg from a test client (then release the lease)."""
        reply = self.service.ask({"cmd": "goto", "pan_deg": pan, "tilt_deg": tilt}, "test")
        assert reply == {"ok": True}, reply
        wait_for(lambda: self.settled((pan, tilt)), f"the rig at rest at ({pan}, {tilt})")
        self.service.release("test")

    def settled(self, at: tuple[float, float]) -> bool:
        """At rest at ``at`` (deg): the command arrived, nothing moves, the servos are there (a glide may
        pass its target before it settles on it)."""
        pose = self.service.view.pose()
        return pose.goal == pose.target and not any(pose.velocity) and near(self.servos_deg(), at)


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


def _server(allow: list[str], holder: list[ViscaServer]) -> Any:
    def start(service: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        srv = ViscaServer(service, HOST, 0, allow=parse_allow(allow), units=ViscaUnits(),
                          tolerance=tick_tolerance(config), arrival_timeout=2.0)  # fmt: skip
        srv.start()
        stack.callback(srv.close)
        holder.append(srv)

    return start


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    cfg = Config()
    cfg = dataclasses.replace(
        cfg,
        policy=dataclasses.replace(cfg.policy, rate_timeout_s=0.5),  # the keeper refreshes every third
        # of it from a normal-priority thread: 0.15 s was starved out on a loaded machine
        motion=dataclasses.replace(cfg.motion, max_speed_deg_s=1000.0, max_accel_deg_s2=50000.0),
    )
    servers: list[ViscaServer] = []
    ends = [_server(["127.0.0.0/8"], servers), _server(["10.0.0.0/8"], servers)]
    with live_daemon(cfg, start=(0.0, 0.0), front_ends=ends) as live:
        yield Rig(live, servers[0], servers[1])


@pytest.fixture
def visca(rig: Rig) -> Iterator[Rig]:
    rig.goto(0.0, 0.0)
    yield rig
    rig.server.keeper.stop()
    for client in (CLIENT, "test", "socket:1000"):
        rig.service.release(client)
    assert rig.service.ask({"cmd": "stop"}, "test")["ok"]
    rig.service.release("test")
    wait_for(lambda: not any(rig.service.view.pose().velocity), "the rig at rest")


class Peer:
    """A hand-made controller: one UDP socket on 127.0.0.1."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(10.0)

    def send(self, seq: int, payload: str, payload_type: int = 0x0100) -> None:
        self.sock.sendto(encode_packet(payload_type, seq, H(payload)), (HOST, self.port))

    def raw(self, data: bytes) -> None:
        self.sock.sendto(data, (HOST, self.port))

    def recv(self, timeout: float = 10.0) -> str:
        self.sock.settimeout(timeout)
        return self.sock.recv(64).hex(" ")

    def nothing(self, timeout: float = 0.2) -> bool:
        self.sock.settimeout(timeout)
        try:
            self.sock.recv(64)
        except TimeoutError:
            return True
        return False

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def peer(visca: Rig) -> Iterator[Peer]:
    p = Peer(visca.port)
    yield p
    p.close()


@pytest.fixture
def camera(visca: Rig) -> Iterator[Camera]:
    cam = Camera(HOST, visca.port)
    yield cam
    cam.close_connection()


def position(speed: int, pan_units: int, tilt_units: int, *, relative: bool = False) -> str:
    """AbsolutePosition (RelativePosition) at ``speed`` for both axes, as hex."""
    kind = b"\x03" if relative else b"\x02"
    body = bytes((speed, speed)) + encode_nibbles(pan_units) + encode_nibbles(tilt_units)
    return (b"\x81\x01\x06" + kind + body + b"\xff").hex(" ")


def reply(seq: int, message: str) -> str:
    return (H("0111") + len(H(message)).to_bytes(2, "big") + seq.to_bytes(4, "big") + H(message)).hex(" ")


# --- the real client ---------------------------------------------------------------------------------


def test_the_client_goes_to_positions_and_reads_back_where_the_servos_are(visca: Rig, camera: Camera) -> None:
    camera.pantilt(24, 24, pan_position=-144, tilt_position=288)  # Sony's sign: pan -144 is 10 deg left
    wait_for(lambda: visca.settled((10.0, 20.0)), "the servos at pan 10, tilt 20")
    assert camera.get_pantilt_position() == (-144, 288)
    camera.pantilt(24, 24, pan_position=144, tilt_position=-144, relative=True)  # from the target: 0, 10
    wait_for(lambda: visca.settled((0.0, 10.0)), "the servos at pan 0, tilt 10")
    assert camera.get_pantilt_position() == (0, 144)
    assert visca.service.holder() == CLIENT


def test_the_client_drives_until_told_to_stop(visca: Rig, camera: Camera) -> None:
    camera.pantilt(-12, 0)  # left at 0Ch: 30 deg/s, until another command
    wait_for(lambda: visca.servos_deg()[0] > 5.0, "the drive under way")
    # the server keeps the rate alive: many times the 0.5 s deadman later it still turns, at 30 deg/s
    first = visca.service.view.pose()
    start = visca.server.keeper.refreshes
    wait_for(lambda: visca.server.keeper.refreshes >= start + 8, "eight refreshes of the drive")
    last = visca.service.view.pose()
    turned = (last.target[0] - first.target[0]) / (last.t - first.t)
    assert turned == pytest.approx(math.radians(30.0), rel=1e-9)  # no deadman stop in between
    camera.pantilt(0, 0)
    wait_for(lambda: not any(visca.service.view.pose().velocity), "the drive stopped")
    assert visca.server.keeper.client is None
    pose = wait_for(lambda: (p := visca.service.view.pose()).present == p.goal and p, "the servos there")
    assert pose.present is not None
    pan = math.degrees(pose.present[0])
    assert camera.get_pantilt_position() == (round(-pan * 14.4), 0)


def test_the_client_stores_recalls_and_goes_home(visca: Rig, camera: Camera) -> None:
    visca.goto(-30.0, 15.0)
    camera.save_preset(3)
    camera.pantilt_home()
    wait_for(lambda: visca.settled((0.0, 0.0)), "the servos at home")
    camera.recall_preset(3)
    wait_for(lambda: visca.settled((-30.0, 15.0)), "the servos at preset 3")
    camera.pantilt_reset()  # Reset: the home pose too
    wait_for(lambda: visca.settled((0.0, 0.0)), "the servos at home again")
    with pytest.raises(ViscaException) as info:
        camera.recall_preset(200)  # never stored: not executable, five times, and nothing moves
    assert info.value.status_code == 0x41
    assert near(visca.servos_deg(), (0.0, 0.0))
    assert "3" in visca.service.view.state_reply()["presets"]


def test_the_client_gets_syntax_errors_for_what_the_rig_has_not(visca: Rig, camera: Camera) -> None:
    with pytest.raises(ViscaException) as info:
        camera.zoom(3)
    assert info.value.status_code == 0x02


def test_the_client_is_refused_beyond_the_limits(visca: Rig, camera: Camera) -> None:
    with pytest.raises(ViscaException) as info:
        camera.pantilt(10, 10, pan_position=-2600, tilt_position=0)  # 180.6 deg left: beyond 170
    assert info.value.status_code == 0x41
    assert near(visca.servos_deg(), (0.0, 0.0))


# --- hand-made datagrams ---------------------------------------------------------------------------------


def test_ack_at_once_then_the_completion_on_arrival(visca: Rig, peer: Peer) -> None:
    peer.send(7, position(0x18, 72, 18))  # 72 units right: pan -5 deg; tilt 1.25 deg
    assert peer.recv() == reply(7, "90 41 FF")
    assert not near(visca.servos_deg(), (-5.0, 1.25), 0.01)  # acknowledged before the rig is there
    assert peer.recv() == reply(7, "90 51 FF")
    target = (math.radians(-5.0), math.radians(1.25))
    assert all(abs(p - t) <= TICK for p, t in zip(visca.live.bus.positions, target, strict=True))


def test_a_later_command_clears_the_pending_completion(visca: Rig, peer: Peer) -> None:
    peer.send(1, position(0x01, 288, 0))  # pan 20 deg right at 2.5 deg/s
    assert peer.recv() == reply(1, "90 41 FF")
    peer.send(2, position(0x18, 14, 0))  # 14 units right: pan -0.97 deg, fast
    assert peer.recv() == reply(2, "90 41 FF")
    assert peer.recv() == reply(2, "90 51 FF")  # the first one's completion never comes
    wait_for(lambda: visca.settled((-14.0 / 14.4, 0.0)), "pan at -0.97 deg")
    peer.send(3, position(0x01, -4, 0))  # 4 units left: pan 0.28 deg, slowly
    assert peer.recv() == reply(3, "90 41 FF")
    peer.send(4, "81 01 00 01 FF")  # IF_Clear drops it
    assert peer.recv() == reply(4, "90 50 FF")
    wait_for(lambda: visca.settled((4.0 / 14.4, 0.0)), "the slow move arrived")
    peer.send(5, "81 09 06 12 FF")
    assert peer.recv() == reply(5, "90 50 0F 0F 0F 0C 00 00 00 00 FF")  # no completion of 3 before it


def test_cancel_stops_the_move_and_answers_canceled(visca: Rig, peer: Peer) -> None:
    peer.send(1, position(0x01, 288, 0))  # pan 20 deg right at 2.5 deg/s
    assert peer.recv() == reply(1, "90 41 FF")
    peer.send(2, "81 21 FF")
    assert peer.recv() == reply(2, "90 61 04 FF")
    wait_for(lambda: not any(visca.service.view.pose().velocity), "the rig stopped")
    assert -20.0 < visca.servos_deg()[0] < 0.0
    peer.send(3, "81 21 FF")  # nothing to cancel now
    assert peer.recv() == reply(3, "90 61 05 FF")


def test_the_position_inquiry_is_where_the_servos_are_not_the_target(visca: Rig, peer: Peer) -> None:
    peer.send(1, position(0x01, 288, 0))  # pan 20 deg right at 2.5 deg/s
    assert peer.recv() == reply(1, "90 41 FF")
    wait_for(lambda: visca.servos_deg()[0] < -0.5, "the glide under way")
    peer.send(2, "81 09 06 12 FF", payload_type=0x0110)
    got = H(peer.recv().replace(" ", ""))
    pan_units = int.from_bytes(
        bytes(((got[10] << 4 | got[11]), (got[12] << 4 | got[13]))), "big", signed=True
    )
    assert 7 <= pan_units < 288  # between the start and the target (20 deg is 288 units)


def test_drive_is_refreshed_and_ends_at_the_joint_limit(visca: Rig, peer: Peer) -> None:
    visca.goto(-160.0, 0.0)
    peer.send(1, "81 01 06 01 18 01 02 03 FF")  # right at 60 deg/s
    assert peer.recv() == reply(1, "90 41 FF")
    assert peer.recv() == reply(1, "90 51 FF")
    wait_for(lambda: visca.server.keeper.client is None, "the drive over at the limit")
    assert math.degrees(visca.service.view.pose().target[0]) == pytest.approx(-170.0, abs=1e-9)
    wait_for(lambda: not any(visca.service.view.pose().velocity), "the rate ended by its deadman")
    wait_for(lambda: visca.settled((-170.0, 0.0)), "the servos at the limit")


def test_the_lease_held_elsewhere_is_not_executable_and_moves_nothing(visca: Rig, peer: Peer) -> None:
    assert visca.service.ask({"cmd": "lease", "action": "request"}, "socket:1000")["ok"]
    for seq, cmd in enumerate([position(0x18, 72, 18), "81 01 06 01 18 18 01 01 FF", "81 01 06 04 FF"], 1):
        peer.send(seq, cmd)
        assert peer.recv() == reply(seq, "90 61 41 FF")
    peer.send(9, "81 09 06 12 FF")  # an inquiry needs no lease
    assert peer.recv() == reply(9, "90 50 00 00 00 00 00 00 00 00 FF")
    assert near(visca.servos_deg(), (0.0, 0.0))
    assert visca.service.holder() == "socket:1000"


def test_limits_and_unknown_presets_are_not_executable(visca: Rig, peer: Peer) -> None:
    cases = [
        "81 01 06 02 18 18 00 0A 02 08 00 00 00 00 FF",  # pan 2600 units right: 180.6 deg
        "81 01 06 02 18 18 00 00 00 00 00 04 0E 00 FF",  # tilt 1248 units: 86.7 deg (max 85)
        "81 01 06 03 18 18 0F 0F 0F 0F 0F 0B 02 00 FF",  # relative tilt -1248 units from 0: -86.7
        "81 01 04 3F 02 63 FF",  # recall preset 99: never set
    ]
    for seq, cmd in enumerate(cases, 1):
        peer.send(seq, cmd)
        assert peer.recv() == reply(seq, "90 61 41 FF")
    peer.send(5, "81 01 04 3F 01 63 FF")  # set 99 here, reset it: recalling it is refused again
    assert [peer.recv(), peer.recv()] == [reply(5, "90 41 FF"), reply(5, "90 51 FF")]
    peer.send(6, "81 01 04 3F 00 63 FF")
    assert [peer.recv(), peer.recv()] == [reply(6, "90 41 FF"), reply(6, "90 51 FF")]
    assert "99" not in visca.service.view.state_reply()["presets"]
    peer.send(7, "81 01 04 3F 02 63 FF")
    assert peer.recv() == reply(7, "90 61 41 FF")
    assert near(visca.servos_deg(), (0.0, 0.0))


@pytest.mark.parametrize(
    ("sent", "answer"),
    [
        ("0100 0006 00000009 81010604FF", "0111 0004 00000009 906001FF"),  # length field 6, 5 follow
        ("0100 0011 00000009 " + "81" * 16 + "FF", "0111 0004 00000009 906001FF"),  # 17 bytes
        ("0100 0004 00000009 81010604", "0111 0004 00000009 906002FF"),  # no terminator
        ("0100 0005 00000009 82010604FF", "0111 0004 00000009 906002FF"),  # not from a controller
        ("0100 0007 00000009 810106010000FF", "0111 0004 00000009 906002FF"),  # a drive too short
        ("0100 0009 00000009 8101060118180403FF", "0111 0004 00000009 906002FF"),  # direction 04
        ("0100 0006 00000009 8101040723FF", "0111 0004 00000009 906002FF"),  # zoom: not this rig's
        ("0110 0005 00000009 81090447FF", "0111 0004 00000009 906002FF"),  # zoom position inquiry
        ("0120 0005 00000009 81010604FF", "0111 0004 00000009 906002FF"),  # a device setting command
        ("0111 0003 00000009 9041FF", "0200 0002 00000009 0F02"),  # a reply is not for the camera
        ("0300 0001 00000009 01", "0200 0002 00000009 0F02"),  # an unknown payload type
        ("0200 0001 00000009 01", "0201 0001 00000009 01"),  # control RESET
    ],
)
def test_malformed_and_unknown_datagrams_get_their_answers(
    visca: Rig, peer: Peer, sent: str, answer: str
) -> None:
    peer.raw(H(sent))
    assert peer.recv() == H(answer).hex(" ")
    assert near(visca.servos_deg(), (0.0, 0.0))


def test_shorter_than_a_header_is_dropped_and_a_retransmission_not_performed(visca: Rig, peer: Peer) -> None:
    peer.raw(H("01000005000000"))  # 7 bytes: no sequence number to answer with
    peer.send(2, "81 01 04 3F 01 05 FF")  # memory set 5
    assert peer.recv() == reply(2, "90 41 FF")  # the first answer is this one's
    assert peer.recv() == reply(2, "90 51 FF")
    peer.send(2, "81 01 04 3F 01 05 FF")  # the same number and bytes again: not performed again
    assert peer.recv() == H("0200 0002 00000002 0F01").hex(" ")


def test_a_peer_outside_the_allow_list_is_dropped_unread(visca: Rig, peer: Peer) -> None:
    before = visca.fenced.refused
    peer.sock.sendto(encode_packet(0x0100, 1, H("81 01 06 04 FF")), (HOST, visca.fenced.address[1]))
    peer.sock.sendto(b"garbage", (HOST, visca.fenced.address[1]))
    wait_for(lambda: visca.fenced.refused == before + 2, "two datagrams refused")
    assert visca.fenced.received == 0
    assert peer.nothing()
    assert visca.service.holder() is None


def test_a_flood_is_bounded_by_the_token_bucket(visca: Rig, peer: Peer) -> None:
    dropped = visca.server.dropped
    t0 = time.monotonic()
    count = 2000
    for seq in range(count):
        peer.send(seq, "81 09 06 12 FF")
    answers = 0
    while not peer.nothing(0.3):
        answers += 1
    elapsed = time.monotonic() - t0
    assert visca.server.dropped > dropped
    # what was answered is within the bucket: its burst plus its rate over the time it took
    assert answers <= vs.BURST + vs.PACKETS_PER_S * elapsed + 1
    assert answers >= vs.BURST, (answers, visca.server.received, visca.server.dropped - dropped)
    assert visca.service.holder() is None
