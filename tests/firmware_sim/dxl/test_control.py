"""The control channel: JSON lines over a Unix socket, each command's effect, each refusal's message."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest
import serial
from firmware_sim.dxl.control import ControlChannel, ControlClient, ControlCommands, parse_hex_bytes
from firmware_sim.dxl.pty_link import PtyLink
from firmware_sim.dxl.server import BusServer
from firmware_sim.errors import SimInputError

from .conftest import FakeReply, ScriptedBus, SimFactory

REQUEST = b"\xff\xff\xfd\x00\x01\x03\x00\x01\x19\x4e"
STATUS = bytes.fromhex("ff ff fd 00 01 07 00 55 00 06 04 26 65 5d")


def commands(tmp_path: Path) -> tuple[ControlCommands, ScriptedBus]:
    bus = ScriptedBus()
    return ControlCommands(BusServer(bus, PtyLink(tmp_path / "dxl")), lambda: bus.servos), bus


def test_state_reports_the_link_faults_and_counters(start_sim: SimFactory) -> None:
    sim = start_sim(ScriptedBus({REQUEST: [FakeReply(1, STATUS)]}))
    with serial.Serial(str(sim.path), 115200, timeout=2.0) as host, sim.control() as ctl:
        host.write(REQUEST)
        assert host.read(len(STATUS)) == STATUS
        state = ctl.send({"cmd": "state"})
    assert state == {
        "ok": True,
        "link": str(sim.path),
        "device": str(Path(sim.path).readlink()),
        "up": True,
        "generation": 1,
        "host_baud": 115200,
        "wire_timing": False,
        "drop_rate": 0.0,
        "corrupt_rate": 0.0,
        "delay_s": 0.0,
        "ids": [1, 2],
        "stats": {
            "replies": 1,
            "dropped": 0,
            "corrupted": 0,
            "delayed": 0,
            "garbage_bytes": 0,
            "overrun_bytes": 0,
            "bytes_in": len(REQUEST),
            "bytes_out": len(STATUS),
        },
        "timing": {"count": 0},
    }


def test_drop_rate_one_silences_replies_until_set_back(start_sim: SimFactory) -> None:
    bus = ScriptedBus({REQUEST: [FakeReply(1, STATUS)]})
    sim = start_sim(bus)
    with serial.Serial(str(sim.path), 57600, timeout=2.0) as host, sim.control() as ctl:
        assert ctl.send({"cmd": "drop_rate", "value": 1}) == {"ok": True, "drop_rate": 1.0}
        bus.fed.clear()
        host.write(REQUEST)
        assert bus.fed.wait(2.0)  # the request was handled, and its reply dropped
        assert ctl.send({"cmd": "drop_rate", "value": 0}) == {"ok": True, "drop_rate": 0.0}
        host.write(REQUEST)
        assert host.read(len(STATUS)) == STATUS
        host.timeout = 0
        assert host.read(100) == b""  # only the second reply arrived
        assert ctl.send({"cmd": "state"})["stats"]["dropped"] == 1


def test_corrupt_rate_one_flips_one_byte_of_each_reply(start_sim: SimFactory) -> None:
    sim = start_sim(ScriptedBus({REQUEST: [FakeReply(1, STATUS)]}), seed=3)
    with serial.Serial(str(sim.path), 57600, timeout=2.0) as host, sim.control() as ctl:
        assert ctl.send({"cmd": "corrupt_rate", "value": 1.0})["ok"] is True
        host.write(REQUEST)
        got = host.read(len(STATUS))
        assert ctl.send({"cmd": "state"})["stats"]["corrupted"] == 1
    assert len(got) == len(STATUS)
    diffs = [i for i in range(len(STATUS)) if got[i] != STATUS[i]]
    assert len(diffs) == 1 and diffs[0] >= 8


def test_garbage_now_and_before_the_next_reply(start_sim: SimFactory) -> None:
    sim = start_sim(ScriptedBus({REQUEST: [FakeReply(1, STATUS)]}))
    with serial.Serial(str(sim.path), 57600, timeout=2.0) as host, sim.control() as ctl:
        assert ctl.send({"cmd": "garbage", "bytes": "ff 00 12"}) == {"ok": True, "bytes": 3, "when": "now"}
        assert host.read(3) == b"\xff\x00\x12"
        reply = ctl.send({"cmd": "garbage", "bytes": "FFFF FD", "when": "next_reply"})
        assert reply == {"ok": True, "bytes": 3, "when": "next_reply"}
        host.timeout = 0
        assert host.read(10) == b""  # held back until a reply goes out
        host.timeout = 2.0
        host.write(REQUEST)
        assert host.read(3 + len(STATUS)) == b"\xff\xff\xfd" + STATUS
        assert ctl.send({"cmd": "state"})["stats"]["garbage_bytes"] == 6


def test_delay_holds_each_reply_back(start_sim: SimFactory) -> None:
    sim = start_sim(ScriptedBus({REQUEST: [FakeReply(1, STATUS)]}))
    with serial.Serial(str(sim.path), 57600, timeout=2.0) as host, sim.control() as ctl:
        assert ctl.send({"cmd": "delay", "seconds": 0.05}) == {"ok": True, "delay_s": 0.05}
        sent = time.monotonic()
        host.write(REQUEST)
        assert host.read(len(STATUS)) == STATUS
        assert time.monotonic() - sent >= 0.05
        assert ctl.send({"cmd": "state"})["stats"]["delayed"] == 1


def test_servo_commands_reach_the_servo(start_sim: SimFactory) -> None:
    bus = ScriptedBus()
    sim = start_sim(bus)
    with sim.control() as ctl:
        assert ctl.send({"cmd": "hardware_error", "id": 1, "kind": "overload"}) == {
            "ok": True,
            "id": 1,
            "kind": "overload",
            "bit": 5,
        }
        assert ctl.send({"cmd": "hardware_error", "id": 2, "kind": "input_voltage"})["bit"] == 0
        assert ctl.send({"cmd": "voltage", "id": 1, "raw": 90}) == {"ok": True, "id": 1, "raw": 90}
        assert ctl.send({"cmd": "temperature", "id": 2, "celsius": 85}) == {
            "ok": True,
            "id": 2,
            "celsius": 85,
        }
    assert bus.servos[1].hardware_errors == [5]
    assert bus.servos[2].hardware_errors == [0]
    assert bus.servos[1].voltage == [90]
    assert bus.servos[2].temperature == [85]


@pytest.mark.parametrize(
    ("request_", "error"),
    [
        (
            {"cmd": "fly"},
            "unknown cmd 'fly' (known: appear, corrupt_rate, delay, drop_rate, garbage, "
            "hardware_error, load, peek, reset_stats, state, temperature, turn, vanish, voltage)",
        ),
        (
            {},
            "unknown cmd None (known: appear, corrupt_rate, delay, drop_rate, garbage, "
            "hardware_error, load, peek, reset_stats, state, temperature, turn, vanish, voltage)",
        ),
        ({"cmd": "drop_rate"}, "drop_rate: missing field 'value'"),
        ({"cmd": "drop_rate", "value": 1.5}, "drop_rate: field 'value' must be in [0, 1], got 1.5"),
        ({"cmd": "corrupt_rate", "value": "x"}, "corrupt_rate: field 'value' must be a number, got 'x'"),
        ({"cmd": "delay", "seconds": -1}, "delay: field 'seconds' must be in [0, 60], got -1"),
        ({"cmd": "garbage", "bytes": "zz"}, "garbage: field 'bytes' is not hex byte text: 'zz'"),
        ({"cmd": "garbage", "bytes": 5}, "garbage: field 'bytes' must be hex text like \"ff 00 12\", got 5"),
        (
            {"cmd": "garbage", "bytes": "00", "when": "later"},
            "garbage: field 'when' must be 'now' or 'next_reply', got 'later'",
        ),
        (
            {"cmd": "hardware_error", "id": 9, "kind": "overload"},
            "hardware_error: no servo with id 9 (ids: [1, 2])",
        ),
        (
            {"cmd": "hardware_error", "id": 1, "kind": "boredom"},
            "hardware_error: field 'kind' must be one of input_voltage, overheating, encoder, "
            "electrical_shock, overload, got 'boredom'",
        ),
        ({"cmd": "voltage", "id": True, "raw": 1}, "voltage: field 'id' must be an integer, got True"),
        ({"cmd": "voltage", "id": 1, "raw": 70000}, "voltage: field 'raw' must be in [0, 65535], got 70000"),
    ],
)
def test_bad_requests_are_refused_with_one_message(
    tmp_path: Path, request_: dict[str, object], error: str
) -> None:
    cmds, bus = commands(tmp_path)
    assert cmds.handle(request_) == {"ok": False, "error": error}
    assert bus.servos[1].hardware_errors == []


def test_lines_that_are_not_json_objects_are_refused(tmp_path: Path) -> None:
    cmds, _ = commands(tmp_path)
    assert cmds.handle_line(b"[1]") == {"ok": False, "error": "request must be a JSON object"}
    reply = cmds.handle_line(b"{nope")
    assert reply["ok"] is False and reply["error"].startswith("not a JSON line: ")


def test_many_lines_in_one_write_get_one_reply_each(start_sim: SimFactory) -> None:
    sim = start_sim(ScriptedBus())
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(2.0)
        s.connect(str(sim.control_path))
        s.sendall(b'{"cmd": "delay", "seconds": 0.5}\n\n{"cmd": "delay", "seconds": 0}\n')
        f = s.makefile("rb")
        assert f.readline() == b'{"ok": true, "delay_s": 0.5}\n'
        assert f.readline() == b'{"ok": true, "delay_s": 0.0}\n'


def test_a_stale_socket_is_replaced_and_a_regular_file_refused(tmp_path: Path) -> None:
    server = BusServer(ScriptedBus(), PtyLink(tmp_path / "dxl"))
    stale = tmp_path / "stale.ctl"
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.bind(str(stale))  # left behind by a killed simulator
    channel = ControlChannel(stale, server, ControlCommands(server, dict))
    channel.open()
    channel.close()
    assert not stale.exists()
    regular = tmp_path / "file.ctl"
    regular.write_text("x")
    with pytest.raises(SimInputError) as err:
        ControlChannel(regular, server, ControlCommands(server, dict)).open()
    assert str(err.value) == f"{regular}: exists and is not a socket; refusing to replace it"


def test_parse_hex_bytes() -> None:
    assert parse_hex_bytes("ff 00 12") == b"\xff\x00\x12"
    assert parse_hex_bytes(" FF\t0012 ") == b"\xff\x00\x12"
    assert parse_hex_bytes("") == b""


def test_client_reports_a_closed_socket(tmp_path: Path) -> None:
    path = tmp_path / "x.ctl"
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as listener:
        listener.bind(str(path))
        listener.listen(1)
        client = ControlClient(path)
        conn, _ = listener.accept()
        conn.shutdown(socket.SHUT_WR)  # the server end hangs up without answering
        with pytest.raises(ConnectionError, match="control socket closed"):
            client.send({"cmd": "state"})
        client.close()
        conn.close()
