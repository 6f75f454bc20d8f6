"""``look`` and ``track`` over Zenoh (``KEY/ctl``, real sessions on localhost): the same messages as the
control socket, through the same command layer; the track's state in the telemetry."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from bridge.clock import SystemClock
from bridge.config import RemoteConfig, parse_config
from bridge.daemon.inputs import ThreadedInput
from bridge.daemon.loop import Daemon
from bridge.frontends.remote.ctl import request
from bridge.frontends.remote.gimbal import GimbalService
from bridge.frontends.remote.session import close_session, open_session, session_config
from bridge.servo.fake import FakeServoBus
from tests.frontends.remote.test_gimbal_service import free_port

ISS = """ISS (ZARYA)
1 25544U 98067A   18135.61844383  .00002728  00000-0  48567-4 0  9998
2 25544  51.6402 181.0633 0004018  88.8954  22.2246 15.54059185113452
"""


@pytest.fixture
def served() -> Iterator[tuple[Daemon, object]]:
    port = free_port()
    rcfg = RemoteConfig(listen=[f"tcp/127.0.0.1:{port}"])
    gimbal = open_session(session_config(rcfg))
    client = open_session(session_config(RemoteConfig(connect=[f"tcp/127.0.0.1:{port}"])))
    clock = SystemClock()
    cfg = parse_config("[site]\nlat_deg = 48.1375\nlon_deg = 11.5755\n", "rig.toml")
    daemon = Daemon(cfg, FakeServoBus(cfg.joints, clock), ThreadedInput(None), clock)
    daemon.open()
    service = GimbalService(gimbal, "site/a", daemon.service, clock, rcfg, boot="b")
    service.start()
    th = threading.Thread(target=daemon.run, kwargs={"duration": 30.0}, daemon=True)
    th.start()
    try:
        yield daemon, client
    finally:
        daemon.request_stop("test over")
        th.join(5.0)
        service.close()
        close_session(client)
        close_session(gimbal)


def test_look_and_track_over_zenoh(served: tuple[Daemon, object], tmp_path: Path) -> None:
    daemon, client = served
    # the first query goes out once the client's session has reached the gimbal's (a loaded machine
    # connects them late: a query before that gets no reply); a look is idempotent
    end = time.monotonic() + 20.0
    while not (got := request(client, "site/a", {"cmd": "look", "enu": [0.0, 10.0, 10.0], "client": "bob"},
                              timeout=3.0)):  # fmt: skip
        assert time.monotonic() < end, "no reply to a look in 20 s"
    [(_, look)] = got
    assert look == {"ok": True, "az_deg": 0.0, "el_deg": 45.0, "pan_deg": 0.0, "tilt_deg": 45.0,
                    "flipped": False, "range_m": 14.142}  # fmt: skip
    tle = tmp_path / "iss.txt"
    tle.write_text(ISS)
    msg = {"cmd": "track", "tle": str(tle), "name": "ISS (ZARYA)", "client": "bob"}
    [(_, track)] = request(client, "site/a", msg, timeout=10.0)
    assert track == {"ok": True, "name": "ISS (ZARYA)", "target": "satellite"}
    end = time.monotonic() + 10.0
    while (state := daemon.snapshot()["track"]) is None or state["az_deg"] is None:
        assert time.monotonic() < end
        time.sleep(0.01)
    assert state["name"] == "ISS (ZARYA)"
    [(_, stop)] = request(client, "site/a", {"cmd": "track_stop", "client": "bob"}, timeout=3.0)
    assert stop == {"ok": True, "stopped": True}
    [(_, refused)] = request(client, "site/a", {"cmd": "look", "azel": [0, 0], "client": "eve"}, timeout=3.0)
    assert refused == {"ok": False, "error": "look: control is held by remote:bob; request the lease"}
