"""A ground station played by pymavlink's ``mavutil`` (system 255, MAVLink 2) over real UDP against a
throwaway server built on the pure gimbal manager: the requests it sends decode, the answers it reads
are the ones the manager built, and a wrong-checksum frame is dropped and counted."""

from __future__ import annotations

import math
import os
import socket
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as c

from bridge.frontends.mavlink.manager import GimbalManager
from bridge.frontends.steering import Goto, Limits, Pose, Steering

LIMITS = Limits.from_degrees((-170.0, 120.0), (-60.0, 85.0))
POSE = Pose(0.0, 0.0, math.radians(-30.0), math.radians(10.0))


@dataclass
class Server:
    port: int
    steering: list[Steering] = field(default_factory=list)
    received: list[str] = field(default_factory=list)
    bad_frames: int = 0


def _serve(sock: socket.socket, srv: Server, stop: threading.Event) -> None:
    mav = c.MAVLink(None, srcSystem=1, srcComponent=154)
    mav.robust_parsing = True
    manager = GimbalManager(1, 154, LIMITS)
    while not stop.is_set():
        try:
            data, addr = sock.recvfrom(4096)
        except TimeoutError:
            continue
        for msg in mav.parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                srv.bad_frames += 1
                continue
            srv.received.append(msg.get_type())
            reaction = manager.handle(msg, POSE, 1000)
            if reaction.steer is not None:
                srv.steering.append(reaction.steer)
            for out in reaction.messages(taken=True):
                sock.sendto(out.pack(mav), addr)


@pytest.fixture
def server() -> Iterator[Server]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.02)
    srv, stop = Server(sock.getsockname()[1]), threading.Event()
    thread = threading.Thread(target=_serve, args=(sock, srv, stop), daemon=True)
    thread.start()
    yield srv
    stop.set()
    thread.join(timeout=5)
    sock.close()


@pytest.fixture
def gcs(server: Server) -> Iterator[Any]:
    link = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{server.port}", source_system=255, source_component=190
    )
    yield link
    link.close()


def test_a_ground_station_requests_information_and_steers(server: Server, gcs: Any) -> None:
    gcs.mav.command_long_send(1, 154, 512, 0, 280, 0, 0, 0, 0, 0, 0)
    ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
    info = gcs.recv_match(type="GIMBAL_MANAGER_INFORMATION", blocking=True, timeout=5)
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (512, 0, 255, 190)
    assert (info.get_srcSystem(), info.get_srcComponent(), info.gimbal_device_id) == (1, 154, 1)
    assert (info.yaw_min, info.yaw_max) == pytest.approx((math.radians(-120.0), math.radians(170.0)))
    gcs.mav.command_long_send(1, 154, 1000, 0, 20.0, -45.0, math.nan, math.nan, 0, 0, 1)
    ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
    assert (ack.command, ack.result) == (1000, 0)
    [goto] = server.steering
    assert isinstance(goto, Goto)
    assert (math.degrees(goto.pan), math.degrees(goto.tilt)) == pytest.approx((45.0, 20.0))
    assert server.received == ["COMMAND_LONG", "COMMAND_LONG"]


def test_a_wrong_checksum_frame_is_dropped_and_counted(server: Server, gcs: Any) -> None:
    good = c.MAVLink_command_long_message(1, 154, 512, 0, 281, 0, 0, 0, 0, 0, 0).pack(gcs.mav)
    bad = bytearray(good)
    bad[-3] ^= 0xFF  # the checksum's first byte
    gcs.write(bytes(bad))
    gcs.write(good)
    status = gcs.recv_match(type="GIMBAL_MANAGER_STATUS", blocking=True, timeout=5)
    assert status is not None and status.primary_control_sysid == 0
    assert server.bad_frames == 1 and server.received == ["COMMAND_LONG"]
