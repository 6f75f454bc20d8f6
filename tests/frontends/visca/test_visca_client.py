"""The real client: the PyPI package ``visca-over-ip`` (its ``Camera`` class) against a throwaway UDP
server built on the pure protocol, recording what it sends byte for byte.

Recorded (visca-over-ip 0.5.2): ``Camera(ip, port)`` binds its inquiry socket to the camera's own port
number (so the server here listens on 127.0.0.2 and the client's replies go to 127.0.0.1), sends the
control RESET ``02 00 00 01 00 00 00 01 01`` from its command socket, then IF_Clear with sequence 2;
every later message counts on by one. It sends inquiries with payload type 01 00 (command), not 01 10,
from the inquiry socket (source port = the camera's port). ``pantilt(s, t)`` sends Pan-tiltDrive with
direction 01 (left / up) for a negative speed and 02 for a positive one; with positions it sends
AbsolutePosition (or RelativePosition) with the speeds' magnitudes. It waits for the first answer only
(ACK, or ``90 50`` for IF_Clear and inquiries); an error answer makes it send the same message again
with the next sequence number, five times in all, then raise ``ViscaException``.
"""

from __future__ import annotations

import math
import socket
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import pytest
from visca_over_ip import Camera
from visca_over_ip.exceptions import ViscaException

from bridge.frontends.steering import (
    Goto,
    Home,
    Limits,
    Pose,
    Rate,
    RecallPreset,
    Steering,
    Stop,
    StorePreset,
)
from bridge.frontends.visca import messages as m
from bridge.frontends.visca.camera import Answer, PeerSequence, decide, receive
from bridge.frontends.visca.units import ViscaUnits

UNITS = ViscaUnits()
LIMITS = Limits.from_degrees((-170.0, 170.0), (-60.0, 85.0))
HOST = "127.0.0.2"  # not 127.0.0.1: the client binds 0.0.0.0:PORT itself


@dataclass
class Server:
    port: int
    received: list[tuple[int, bytes]] = field(default_factory=list)  # (source port, datagram)
    steering: list[Steering] = field(default_factory=list)
    presets: set[str] = field(default_factory=set)
    pose: Pose = field(default_factory=lambda: Pose(0.0, 0.0, math.radians(-10.0), math.radians(5.0)))


def _serve(sock: socket.socket, srv: Server, stop: threading.Event) -> None:
    peers: dict[tuple[str, int], PeerSequence] = {}
    while not stop.is_set():
        try:
            data, addr = sock.recvfrom(2048)
        except TimeoutError:
            continue
        srv.received.append((addr[1], data))
        got = receive(data, peers.setdefault(addr, PeerSequence()))
        if isinstance(got, Answer):
            for d in got.datagrams:
                sock.sendto(d, addr)
            continue
        decision = decide(got.request, UNITS, LIMITS, srv.pose)
        taken = True
        steer = decision.steer
        if isinstance(steer, RecallPreset) and steer.name not in srv.presets:
            taken = False  # the command layer refuses a preset never stored
        if steer is not None and taken:
            srv.steering.append(steer)
            peers[addr].performed(got.packet)
            if isinstance(steer, StorePreset):
                srv.presets.add(steer.name)
            if isinstance(steer, Goto):
                srv.pose = replace(srv.pose, target_pan=steer.pan, target_tilt=steer.tilt,
                                   present_pan=steer.pan, present_tilt=steer.tilt)  # fmt: skip
        for d in decision.datagrams(got.packet.sequence, taken=taken):
            sock.sendto(d, addr)
        if taken and decision.complete_on_arrival:  # the rig arrives at once here
            sock.sendto(decision.datagrams(got.packet.sequence)[0][:8] + m.COMPLETION, addr)


@pytest.fixture
def server() -> Iterator[Server]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((HOST, 0))
    sock.settimeout(0.02)
    srv, stop = Server(sock.getsockname()[1]), threading.Event()
    thread = threading.Thread(target=_serve, args=(sock, srv, stop), daemon=True)
    thread.start()
    yield srv
    stop.set()
    thread.join(timeout=5)
    sock.close()


@pytest.fixture
def camera(server: Server) -> Iterator[Camera]:
    cam = Camera(HOST, server.port)
    yield cam
    cam.close_connection()


def _payloads(srv: Server) -> list[str]:
    return [d.hex(" ") for _, d in srv.received]


def test_the_client_resets_and_clears_on_start(server: Server, camera: Camera) -> None:
    assert _payloads(server)[:2] == [
        "02 00 00 01 00 00 00 01 01",  # control RESET, sequence 1
        "01 00 00 05 00 00 00 02 81 01 00 01 ff",  # IF_Clear, sequence 2
    ]
    assert server.steering == []


def test_drive_moves_and_stops(server: Server, camera: Camera) -> None:
    camera.pantilt(-12, 0)
    camera.pantilt(24, -6)
    camera.pantilt(0, 0)
    assert _payloads(server)[2:] == [
        "01 00 00 09 00 00 00 03 81 01 06 01 0c 00 01 03 ff",  # left at 0Ch, tilt stopped
        "01 00 00 09 00 00 00 04 81 01 06 01 18 06 02 01 ff",  # right at 18h, up at 06h
        "01 00 00 09 00 00 00 05 81 01 06 01 00 00 03 03 ff",  # stop
    ]
    v = math.radians(60.0)
    assert server.steering == [
        Rate(v / 2, 0.0, deadman=False),
        Rate(-v, v / 4, deadman=False),
        Stop(),
    ]


def test_absolute_and_relative_positions(server: Server, camera: Camera) -> None:
    camera.pantilt(24, 12, pan_position=-144, tilt_position=288)  # right positive: pan -144 is left 10
    assert _payloads(server)[2] == ("01 00 00 0f 00 00 00 03 81 01 06 02 18 0c 0f 0f 07 00 00 01 02 00 ff")
    goto = server.steering[-1]
    assert isinstance(goto, Goto)
    assert (math.degrees(goto.pan), math.degrees(goto.tilt)) == pytest.approx((10.0, 20.0))
    assert goto.speed == pytest.approx(math.radians(60.0))
    camera.pantilt(6, 6, pan_position=144, tilt_position=-144, relative=True)
    rel = server.steering[-1]
    assert isinstance(rel, Goto)
    assert (math.degrees(rel.pan), math.degrees(rel.tilt)) == pytest.approx((0.0, 10.0))
    assert rel.speed == pytest.approx(math.radians(15.0))
    assert camera.get_pantilt_position() == (0, 144)  # where the servos are


def test_the_position_inquiry_comes_from_the_camera_port(server: Server, camera: Camera) -> None:
    assert camera.get_pantilt_position() == (144, 72)  # present pan -10 deg (right), tilt 5 deg
    port, data = server.received[-1]
    assert port == server.port  # the client's inquiry socket is bound to the camera's port number
    assert data.hex(" ") == "01 00 00 05 00 00 00 03 81 09 06 12 ff"  # payload type 01 00, not 01 10


def test_out_of_limits_is_not_executable_and_moves_nothing(server: Server, camera: Camera) -> None:
    with pytest.raises(ViscaException) as info:
        camera.pantilt(10, 10, pan_position=-2600, tilt_position=0)  # 180.6 deg left: beyond 170
    assert info.value.status_code == 0x41
    assert len(server.received) == 2 + 5  # sent five times, refused five times
    assert server.steering == []


def test_home_reset_and_presets(server: Server, camera: Camera) -> None:
    camera.pantilt_home()
    camera.pantilt_reset()
    with pytest.raises(ViscaException) as info:
        camera.recall_preset(3)  # never stored: not executable
    assert info.value.status_code == 0x41
    camera.save_preset(3)
    camera.recall_preset(3)
    # an error answer makes the client send the command again, five times in all, then raise
    assert _payloads(server)[2:] == [
        "01 00 00 05 00 00 00 03 81 01 06 04 ff",
        "01 00 00 05 00 00 00 04 81 01 06 05 ff",
        *[f"01 00 00 07 00 00 00 {seq:02x} 81 01 04 3f 02 03 ff" for seq in range(5, 10)],
        "01 00 00 07 00 00 00 0a 81 01 04 3f 01 03 ff",
        "01 00 00 07 00 00 00 0b 81 01 04 3f 02 03 ff",
    ]
    assert server.steering == [Home(), Home(), StorePreset("3"), RecallPreset("3")]


def test_unsupported_commands_are_syntax_errors(server: Server, camera: Camera) -> None:
    with pytest.raises(ViscaException) as info:
        camera.zoom(3)
    assert info.value.status_code == 0x02
    zoom = "81 01 04 07 23 ff"
    assert _payloads(server)[2:] == [f"01 00 00 06 00 00 00 {seq:02x} {zoom}" for seq in range(3, 8)]
    assert server.steering == []
