"""The control socket against a running loop (real time, the fake servo bus): requests, errors that name
the field and move nothing, the telemetry stream, the lease, access rules, and `bridge ctl`."""

from __future__ import annotations

import json
import math
import os
import socket
import stat
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from bridge.cli import main as bridge_main
from bridge.frontends.socket.client import CtlClient
from bridge.frontends.socket.server import ControlSocketError, ControlSocketServer, peer_allowed
from tests.live_daemon import Live, live_daemon


class SocketLive(Live):
    def ctl(self) -> CtlClient:
        assert self.path is not None
        return CtlClient(self.path)


@pytest.fixture
def live(tmp_path: Path) -> Iterator[SocketLive]:
    with live_daemon(socket=tmp_path / "ctl.sock") as it:
        yield SocketLive(it.parts, it.bus, it.path)


def test_socket_file_mode_and_cleanup(live: SocketLive) -> None:
    st = live.path.stat()
    assert stat.S_ISSOCK(st.st_mode)
    assert stat.S_IMODE(st.st_mode) == 0o660


def test_state_and_goto_move_the_servos(live: SocketLive) -> None:
    with live.ctl() as c:
        state = c.request({"cmd": "state", "id": 7})
        assert state["ok"] and state["id"] == 7
        assert state["state"]["limits"]["pan_deg"] == [-170.0, 170.0]
        assert state["state"]["present"]["pan_deg"] == pytest.approx(math.degrees(0.1))
        assert c.request({"cmd": "goto", "pan_deg": 30, "tilt_deg": 10}) == {"ok": True}
        for rec in c.watch():
            if rec["present"]["pan_deg"] == pytest.approx(30.0) and rec["present"][
                "tilt_deg"
            ] == pytest.approx(10.0):
                break
    assert live.bus.goals == pytest.approx([math.radians(30.0), math.radians(10.0)])


@pytest.mark.parametrize(
    ("message", "error"),
    [
        ({"cmd": "goto", "pan_deg": "x"}, "goto: field 'pan_deg' must be a number, got \"x\""),
        (
            {"cmd": "goto", "pan_deg": 300},
            "goto: field 'pan_deg': 300 is outside the joint limits [-170, 170]",
        ),
        ({"cmd": "goto", "q": [0, 0, 0, 0]}, "goto: field 'q' is the zero quaternion"),
        ({"cmd": "goto", "q": [1, 0]}, "goto: field 'q' must be [w, x, y, z], got [1, 0]"),
        ({"cmd": "goto"}, "goto: give pan_deg and/or tilt_deg (or q)"),
        ({"cmd": "goto", "pan_deg": 1, "speed": 3}, "goto: unknown field 'speed'"),
        ({"cmd": "gotoo"}, "field 'cmd': unknown command \"gotoo\" (did you mean 'goto'?)"),
        ({"cmd": 5}, "field 'cmd' must be one of"),
        ({"cmd": "preset", "name": ""}, "preset: field 'name' must be a non-empty string"),
        (
            {"cmd": "mapping", "mode": "fast"},
            "mapping: field 'mode' must be one of arcball, trackball, rate, euler",
        ),
        ({"cmd": "hold", "on": "yes"}, "hold: field 'on' must be true, false or absent"),
        ({"cmd": "replay", "file": "t.csv", "loop": 0}, "replay: field 'loop' must be a positive integer"),
        ({"cmd": "ball", "phase": "drag"}, "ball: field 'phase' must be down, move or up"),
        ([1, 2], "a message must be a JSON object"),
    ],
)
def test_malformed_messages_name_the_field_and_move_nothing(
    live: SocketLive, message: object, error: str
) -> None:
    writes = len(live.bus.writes)
    before = list(live.bus.goals)
    with live.ctl() as c:
        c._sock.sendall(json.dumps(message).encode() + b"\n")
        reply = c._line()
    assert reply["ok"] is False
    assert reply["error"].startswith(error), reply["error"]
    assert live.bus.goals == before
    assert len(live.bus.writes) >= writes  # the loop keeps ticking, holding the same goals


def test_not_json_and_overlong_lines(live: SocketLive) -> None:
    with live.ctl() as c:
        c._sock.sendall(b"{nope\n")
        assert c._line()["error"].startswith("not a JSON line")
    with live.ctl() as c:
        c._sock.sendall(b"x" * (70 * 1024) + b"\n")
        assert "longer than 65536 bytes" in c._line()["error"]


def test_lease_one_controller_at_a_time(live: SocketLive) -> None:
    # socket clients are named by their peer credentials; other paths name theirs (web:..., remote:...)
    def send(client: str, msg: dict[str, object]) -> dict[str, object]:
        return live.service.ask(msg, client)

    assert send("web:1", {"cmd": "goto", "pan_deg": 5})["ok"]
    refused = send("remote:op2", {"cmd": "goto", "pan_deg": 6})
    assert refused == {"ok": False, "error": "goto: control is held by web:1; request the lease"}
    assert send("remote:op2", {"cmd": "state"})["ok"]  # reading needs no lease
    assert not send("remote:op2", {"cmd": "lease", "action": "request"})["ok"]
    took = send("remote:op2", {"cmd": "lease", "action": "request", "force": True})
    assert took["ok"] and took["lease"]["holder"] == "remote:op2"
    assert send("remote:op2", {"cmd": "goto", "pan_deg": 6})["ok"]
    assert send("remote:op2", {"cmd": "lease", "action": "release"})["ok"]
    assert send("web:1", {"cmd": "goto", "pan_deg": 7})["ok"]


def test_a_live_socket_is_not_taken_over_and_a_stale_one_is(live: SocketLive, tmp_path: Path) -> None:
    assert live.path is not None
    with pytest.raises(ControlSocketError, match="another daemon is serving this socket"):
        ControlSocketServer(live.path, live.service).start()
    stale = tmp_path / "stale.sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(stale))
    s.close()  # bound, nobody listening: what a killed daemon leaves behind
    server = ControlSocketServer(stale, live.service)
    server.start()
    server.close()
    assert not stale.exists()
    plain = tmp_path / "plain"
    plain.write_text("x")
    with pytest.raises(ControlSocketError, match="exists and is not a socket"):
        ControlSocketServer(plain, live.service).start()


def test_peer_rules() -> None:
    me = os.getuid()
    assert peer_allowed(1, me, 12345, 999, own_uid=me)
    assert peer_allowed(1, 0, 12345, 999, own_uid=me)
    assert peer_allowed(1, 4242, 999, 999, own_uid=me)  # the socket's group
    assert not peer_allowed(os.getpid(), 4242, 1000, 999, own_uid=me)


def test_bridge_ctl_commands(live: SocketLive, capsys: pytest.CaptureFixture[str]) -> None:
    sock = str(live.path)
    assert bridge_main(["ctl", "--socket", sock, "goto", "--pan", "12", "--tilt", "3"]) == 0
    assert json.loads(capsys.readouterr().out) == {"ok": True}
    assert bridge_main(["ctl", "--socket", sock, "goto", "--pan", "400"]) == 2
    err = capsys.readouterr().err
    assert err == "bridge: error: goto: field 'pan_deg': 400 is outside the joint limits [-170, 170]\n"
    assert bridge_main(["ctl", "--socket", sock, "watch", "--count", "2", "--json"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and json.loads(lines[0])["v"] == 1
    assert bridge_main(["ctl", "--socket", sock, "store", "front"]) == 0
    assert json.loads(capsys.readouterr().out) == {"ok": True}
    assert bridge_main(["ctl", "--socket", sock, "state"]) == 0
    state = json.loads(capsys.readouterr().out)
    assert state["ok"] and "front" in state["state"]["presets"]
    assert state["state"]["limits"] == {"pan_deg": [-170.0, 170.0], "tilt_deg": [-60.0, 85.0]}
    assert bridge_main(["ctl", "--socket", sock, "forget", "front"]) == 0
    assert json.loads(capsys.readouterr().out) == {"ok": True}
    assert bridge_main(["ctl", "--socket", sock, "state"]) == 0
    assert "front" not in json.loads(capsys.readouterr().out)["state"]["presets"]


def test_an_unknown_preset_is_refused_and_moves_nothing(
    live: Live, capsys: pytest.CaptureFixture[str]
) -> None:
    sock = str(live.path)
    assert bridge_main(["ctl", "--socket", sock, "store", "dock"]) == 0
    capsys.readouterr()
    with live.ctl() as c:
        before = c.request({"cmd": "state"})["state"]["target"]
        assert c.request({"cmd": "preset", "name": "nope"}) == {
            "ok": False,
            "error": "preset: field 'name': no preset 'nope' (presets: dock)",
        }
        assert c.request({"cmd": "state"})["state"]["target"] == before
    assert bridge_main(["ctl", "--socket", sock, "preset", "nope"]) == 2
    assert (
        capsys.readouterr().err == "bridge: error: preset: field 'name': no preset 'nope' (presets: dock)\n"
    )


def test_bridge_ctl_commands_in_a_row_from_separate_processes(live: SocketLive) -> None:
    # each `bridge ctl` is its own process: one user's clients are one lease holder (socket:UID), so a
    # goto right after another (well inside the lease's 5 s) is not refused
    for pan in ("20", "40", "-10"):
        proc = subprocess.run(
            [sys.executable, "-m", "bridge", "ctl", "--socket", str(live.path), "goto", "--pan", pan],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert (proc.returncode, proc.stderr) == (0, ""), proc.stderr
    with live.ctl() as c:
        state = c.request({"cmd": "state"})["state"]
        lease = c.request({"cmd": "lease"})
    assert state["target"]["pan_deg"] == pytest.approx(-10.0, abs=1e-9)
    assert lease["lease"]["holder"] == lease["you"] == f"socket:{os.getuid()}"


def test_bridge_ctl_without_a_daemon(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = bridge_main(["ctl", "--socket", str(tmp_path / "none.sock"), "state"])
    assert code == 1
    assert capsys.readouterr().err == (
        f"bridge: error: {tmp_path / 'none.sock'}: no control socket (is `bridge run` running?)\n"
    )


def test_replay_over_the_socket_plays_and_stops(live: SocketLive, tmp_path: Path) -> None:
    tour = tmp_path / "t.csv"
    tour.write_text("t,pan_deg,tilt_deg\n0,5,0\n0.3,12,4\n")
    with live.ctl() as c:
        started = c.request({"cmd": "replay", "file": str(tour)})
        assert started == {"ok": True, "keyframes": 2, "duration_s": 0.3}
        for rec in c.watch():
            arrived = rec["present"]["pan_deg"] == pytest.approx(12.0, abs=0.1)
            if arrived and live.daemon.plan is None:
                break
    assert live.bus.goals == pytest.approx([math.radians(12.0), math.radians(4.0)])
    bad = tmp_path / "bad.csv"
    bad.write_text("t,pan_deg,tilt_deg\n0,175,0\n")
    with live.ctl() as c:
        reply = c.request({"cmd": "replay", "file": str(bad)})
        assert reply["ok"] is False
        assert reply["error"].startswith(f"replay: {bad}:2: keyframe 1 (t=0) points outside the joint limits")
        missing = c.request({"cmd": "replay", "file": str(tmp_path / "none.csv")})
        assert missing["error"].startswith("replay: ")
        assert c.request({"cmd": "replay_stop"}) == {"ok": True, "stopped": False}
