"""``look`` and ``track`` from a web page: they pass through the command layer like any steering
command; a ``track`` naming a TLE file is refused (the console never makes the daemon read a file), a
``track`` of the sun is not."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator

import pytest

from bridge.clock import SystemClock
from bridge.config import parse_config
from bridge.daemon.inputs import ThreadedInput
from bridge.daemon.loop import Daemon
from bridge.frontends.web.server import WebConsole
from bridge.servo.fake import FakeServoBus
from tests.frontends.web.test_server import page, serving, wait_for


@pytest.fixture
def daemon() -> Iterator[Daemon]:
    cfg = parse_config("[site]\nlat_deg = 48.1375\nlon_deg = 11.5755\nalt_m = 567.0\n", "rig.toml")
    clock = SystemClock()
    d = Daemon(cfg, FakeServoBus(cfg.joints, clock), ThreadedInput(None), clock)
    d.open()
    loop = threading.Thread(target=d.run, name="loop", daemon=True)
    loop.start()
    yield d
    d.request_stop()
    loop.join(5.0)


def test_look_track_and_track_stop_from_a_page(daemon: Daemon) -> None:
    async def scenario(console: WebConsole) -> None:
        async with page(console) as p:
            look = await p.request({"cmd": "look", "azel": [30.0, 20.0]})
            assert look == {"type": "reply", "cmd": "look", "id": look["id"], "ok": True, "az_deg": 30.0,
                            "el_deg": 20.0, "pan_deg": -30.0, "tilt_deg": 20.0, "flipped": False}  # fmt: skip
            tle = await p.request({"cmd": "track", "tle": "/etc/passwd"})
            assert tle["ok"] is False and tle["error"].startswith("track: a TLE file is read on the daemon's")
            sun = await p.request({"cmd": "track", "body": "sun"})
            assert sun["ok"] is True and sun["name"] == "sun"
            rec = await p.next("telemetry")
            for _ in range(200):
                if rec["record"]["track"] is not None and rec["record"]["track"]["az_deg"] is not None:
                    break
                rec = await p.next("telemetry")
            assert rec["record"]["track"]["name"] == "sun"
            stop = await p.request({"cmd": "track_stop"})
            assert stop["ok"] is True and stop["stopped"] is True

    assert daemon.snapshot()["track"] is None
    with serving(daemon) as console:
        asyncio.run(scenario(console))
    wait_for(lambda: daemon.snapshot()["track"] is None)
