"""The bad-input corpus: configs, keyframe files, descriptor files, hid-recorder recordings, CLI
arguments and control-socket messages, each answered in one line naming the place, and nothing moved.

- The data files sit next to this module (``configs/``, ``keyframes/``, ``descriptors/``,
  ``recordings/``; every file is a case, and every case names its file); cases too big to keep in git
  (a 1 MiB line, nesting 5000 deep, an integer of 5000 digits) are generated here.
- Commands that would drive servos (``bridge run``, ``bridge replay``, ``bridge record``, ``bridge servo
  set``) run against a real ``firmware-sim dxl`` (IDs 1 and 2, 1 Mbit/s): exit code 2, exactly one line
  on stderr starting ``bridge: error: FILE:LINE:`` / ``FILE: KEY:`` / ``--OPTION``, nothing on stdout,
  and nothing reached the servos (the simulator's ``bytes_in`` did not move). ``bridge servo set`` must
  ping the servo to know its control table, so there the Goal Position, Torque Enable and LED read back
  unchanged instead.
- Control-socket messages go to a ``bridge run`` process steering a second simulator: each gets
  ``{"ok": false, "error": ...}`` naming the field, the daemon's goal stays where it was, and after the
  session the servos' Goal Position read back with dynamixel_sdk is where they started.

Cases already covered elsewhere are not repeated here: tests/test_cli_bad_input.py (dry-run keyframes,
descriptor and HID arguments, the simulators' arguments, motion scripts, some recordings),
tests/test_config.py (config keys at the parser), tests/frontends/socket/test_control_socket.py (messages on
the in-process daemon), tests/servo/test_cli_servo.py (``servo set`` names and values), tests/fuzz/
(what the fuzzers found, at the unit that was wrong).
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from firmware_sim import cli as sim_cli
from firmware_sim.dxl.control import ControlClient

from bridge import cli as bridge_cli
from bridge.config import Config, dump_config
from tests.cli_helpers import run
from tests.servo.conftest import Probe, Sim, launch

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
TOUR = ROOT / "configs" / "tours" / "survey.csv"

# -- helpers ----------------------------------------------------------------------------------------------


def assert_one_line(err: str, prefix: str) -> None:
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith(prefix), err
    assert "Traceback" not in err


def bytes_in(sim: Sim) -> int:
    with ControlClient(sim.control_path) as c:
        stats: dict[str, int] = c.send({"cmd": "state"})["stats"]
    return stats["bytes_in"]


SERVO_ITEMS = ("Goal Position", "Present Position", "Torque Enable", "LED", "Profile Velocity")


def registers(sim: Sim) -> dict[tuple[int, str], int]:
    with Probe(sim) as p:
        return {(i, name): p.get(i, name) for i in (1, 2) for name in SERVO_ITEMS}


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sim]:
    """The simulator the refused commands would have driven (nothing may reach it)."""
    s = launch(tmp_path_factory.mktemp("sim"))
    yield s
    s.stop()


@pytest.fixture(scope="module")
def good_config(sim: Sim, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A config that is fine and points at ``sim`` (the CLI-argument cases break something else)."""
    cfg = Config().with_overrides(port=str(sim.path))
    cfg = dataclasses.replace(cfg, bus=dataclasses.replace(cfg.bus, usb_latency_ms=10.0))
    path = tmp_path_factory.mktemp("cfg") / "rig.toml"
    path.write_text(dump_config(cfg))
    return path


@pytest.fixture
def work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    return tmp_path


def case_files(kind: str) -> list[str]:
    return sorted(p.name for p in (HERE / kind).iterdir())


def case(
    kind: str, name: str, cases: dict[str, str], generated: dict[str, tuple[bytes, str]], work: Path
) -> tuple[Path, str]:
    """The file of case ``name`` and the error it must get: a file of ``HERE/kind``, or one generated
    into ``work`` (too big for git)."""
    if name in generated:
        data, message = generated[name]
        path = work / name
        path.write_bytes(data)
        return path, message
    return HERE / kind / name, cases[name]


# -- configs: bridge run / replay / record / servo set -----------------------------------------------------

CONFIG_CASES = {
    "ax_extended.toml": "joints[0].mode: the AX-12A has no extended position mode",
    "ax_on_protocol2.toml": "joints[0].model: AX-12A speaks Protocol 1 but bus.protocol is 2",
    "bool_baud.toml": "bus.baud: expected an integer, got true",
    "button_not_string.toml": "buttons.1: expected a string, got 5",
    "odd_baud.toml": (
        "bus.baud: 12345 is not a baud rate of Protocol 2.0 servos "
        "(9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, 4500000)"
    ),
    "curve.toml": "mapping.curve: 5.0 is above the maximum 4.0",
    "direction.toml": "joints[0].direction: must be 1 or -1, got 0",
    "duplicate_key.toml": "not valid TOML: Cannot overwrite a value (at line 4, column 15)",
    "empty_port.toml": "bus.port: must not be empty (a serial device such as /dev/ttyUSB0)",
    "empty_range.toml": "joints[0].min_deg: 10.0 must be below max_deg 10.0",
    "huge_int_float.toml": "motion.max_speed_deg_s: expected a finite number, got an integer of 401 digits",
    "inf_literal.toml": "motion.rate_hz: expected a finite number, got inf",
    "joint_id.toml": "joints[0].id: 253 is above the maximum 252",
    "joint_name_twice.toml": "joints[2].name: 'pan' is already used by joints[0]",
    "joint_unknown_key.toml": "joints[0].speed: unknown key",
    "joints_not_array.toml": "joints: expected an array, got 3",
    "mavlink_system_id.toml": "mavlink.system_id: 0 is below the minimum 1",
    "profile_mapping.toml": "input.profiles[0].mapping.axis_exp: unknown key (did you mean 'axis_expo'?)",
    "hat_direction.toml": "hat.north: unknown direction (one of up, up-right, right, down-right, down, ",
    "not_utf8.toml": "not UTF-8 text (byte 60)",
    "policy.toml": "policy.shutdown: the string 'explode' is not one of hold, torque_off",
    "preset_key.toml": "presets.a.zoom: unknown key",
    "remote_wildcard.toml": "remote.key: 'rig/*' has a wildcard; a rig's key names one rig",
    "rotator_allow_empty.toml": (
        'rotator.allow: empty: nobody could connect (give networks, e.g. ["127.0.0.0/8"])'
    ),
    "shutdown_bit.toml": "joints[0].shutdown[1]: unknown hardware error 'meltdown'",
    "socket_mode_string.toml": "socket.mode: expected an integer, got the string '0660'",
    "table_device.toml": "input.device: expected a string, got a table",
    "table_twice.toml": "not valid TOML: Cannot declare ('bus',) twice (at line 4, column 5)",
    "web_bind.toml": "web.bind: '0.0.0.0:99999': the port must be a number from 0 to 65535, got '99999'",
    "visca_allow.toml": "visca.allow[0]: '192.168.1.5/24' has host bits set (did you mean '192.168.1.0/24'?)",
    "wheel_action.toml": "wheel.up: unknown action 'zoom'",
    "zero_tick_limit.toml": "joints[0].max_deg: 170 deg is tick 4982 with zero_tick 3048, outside 0..4095",
}
GENERATED_CONFIGS: dict[str, tuple[bytes, str]] = {
    "nested.toml": (
        b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n",
        "not valid TOML: arrays or tables nested too",
    ),
    "int_5001_digits.toml": (
        b"[bus]\nwatchdog_ms = 1" + b"0" * 5000 + b"\n",
        "not valid TOML: Exceeds the limit (4300 digits) for integer string conversion",
    ),
}


def servo_commands(config: str, sim: Sim, work: Path) -> dict[str, list[str]]:
    """The four commands that drive servos, with ``config`` (and the port of ``sim``)."""
    port = ["--port", str(sim.path)]
    return {
        "run": [
            "run",
            "--config",
            config,
            *port,
            "--no-socket",
            "--duration",
            "1",
            "--hid",
            "path:/dev/none",
        ],
        "replay": ["replay", str(TOUR), "--config", config, *port],
        "record": ["record", str(work / "out.jsonl"), "--config", config, *port, "--duration", "1"],
        "servo-set": ["servo", "--config", config, *port, "--id", "1", "set", "led", "1"],
    }


def test_every_config_file_is_a_case() -> None:
    assert case_files("configs") == sorted(CONFIG_CASES)


CONFIG_RUNS = [
    (name, command)
    for name in sorted(CONFIG_CASES) + sorted(GENERATED_CONFIGS)
    for command in ("run", "replay", "record", "servo-set")
    # bridge servo reads the [bus] of a config; joint ticks are checked where the joints are driven
    if (name, command) != ("zero_tick_limit.toml", "servo-set")
]


@pytest.mark.parametrize(("name", "command"), CONFIG_RUNS)
def test_bad_config_moves_nothing(
    name: str, command: str, sim: Sim, work: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, message = case("configs", name, CONFIG_CASES, GENERATED_CONFIGS, work)
    argv = servo_commands(str(path), sim, work)[command]
    if name == "empty_port.toml":  # --port would override the key under test
        i = argv.index("--port")
        del argv[i : i + 2]
    before = bytes_in(sim)
    code, out, err = run(bridge_cli.main, argv, capsys)
    assert (code, out) == (2, "")
    assert_one_line(err, f"bridge: error: {path}: {message}")
    assert bytes_in(sim) == before
    assert not (work / "out.jsonl").exists()


# -- keyframe files: a live bridge replay ------------------------------------------------------------------

KEYFRAME_CASES = {
    "csv_quote.csv": ":2: missing column 'qx' (2 of 5 values)",
    "extra_values.csv": ":2: 4 values for 3 columns",
    "missing_column.csv": ":2: missing column 'qz' (4 of 5 values)",
    "missing_t.jsonl": ":1: missing key 't'",
    "mixed.txt": ":2: not valid JSON: Expecting value",
    "neither.jsonl": ":1: missing key 'q' (or 'pan_deg' and 'tilt_deg', or 'az_deg' and 'el_deg')",
    "no_form.csv": ":1: header must be t,qw,qx,qy,qz, t,pan_deg,tilt_deg or t,az_deg,el_deg, got t,x,y",
    "no_t.csv": ":1: missing column 't' (header must be t,qw,qx,qy,qz, t,pan_deg,tilt_deg or "
    "t,az_deg,el_deg)",
    "not_object.jsonl": ":1: expected a JSON object, got list",
    "nul.csv": ":2: pan_deg is not a number: '0\\x00'",
    "pan_only.jsonl": ":1: missing key 'tilt_deg'",
    "partial_quat.csv": ":1: missing column 'qy'",
    "q_nan.jsonl": ":1: q[0] is not a finite number: nan",
    "q_string.jsonl": ":1: q must be a list of 4 numbers [w, x, y, z], got '1,0,0,0'",
    "span_beyond_float.csv": ": the keyframe times span more seconds than a float holds",
    "t_int_beyond_float.jsonl": ":1: t is not a finite number: an integer of 401 digits",
    "t_string.jsonl": ':1: t is not a number: "0.5"',
    "tilt_up.csv": (
        ":3: keyframe 2 (t=1) points outside the joint limits (nearest reachable: pan 0.00, tilt 85"
    ),
    "tilt_over_the_top.csv": (
        ":3: tilt_deg 100 is outside [-90, 90] (tilt is elevation; looking back over the top is pan + 180)"
    ),
    "truncated.jsonl": ":2: not valid JSON: Expecting property name enclosed in double quotes",
}
GENERATED_KEYFRAMES: dict[str, tuple[bytes, str]] = {
    "nested.jsonl": (b"[" * 5000 + b"\n", ":1: not valid JSON: arrays or objects nested too deeply"),
    "int_5001_digits.jsonl": (
        b'{"t": 1' + b"0" * 5000 + b', "q": [1, 0, 0, 0]}\n',
        ":1: not valid JSON: Exceeds the limit (4300 digits)",
    ),
    "long_field.csv": (
        b"t,pan_deg,tilt_deg\n0," + b"1" * (1 << 20) + b",0\n",
        ":2: field larger than field limit (131072)",
    ),
}


def test_every_keyframe_file_is_a_case() -> None:
    assert case_files("keyframes") == sorted(KEYFRAME_CASES)


@pytest.mark.parametrize("name", sorted(KEYFRAME_CASES) + sorted(GENERATED_KEYFRAMES))
def test_bad_keyframes_move_nothing(
    name: str, sim: Sim, good_config: Path, work: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, message = case("keyframes", name, KEYFRAME_CASES, GENERATED_KEYFRAMES, work)
    before = bytes_in(sim)
    argv = ["replay", str(path), "--config", str(good_config), "--telemetry", str(work / "t.csv")]
    code, out, err = run(bridge_cli.main, argv, capsys)
    assert (code, out) == (2, "")
    assert_one_line(err, f"bridge: error: {path}{message}")
    assert bytes_in(sim) == before
    assert not (work / "t.csv").exists()


# -- CLI arguments of the commands that drive servos -------------------------------------------------------

CLI_CASES = [
    (["run", "--baud", "12"], "bridge: error: --baud: 12 bit/s is below the minimum 9600 bit/s"),
    (["run", "--baud", "1M"], "bridge run: error: argument --baud: not an integer: '1M'"),
    (
        ["run", "--duration", "nan"],
        "bridge run: error: argument --duration: must be a positive number, got 'nan'",
    ),
    (["run", "--hid", "usage:zz"], "bridge: error: device selector 'usage:zz': usage must be mouse, pointer"),
    (
        ["run", "--telemetry", "missing/t.csv"],
        "bridge: error: --telemetry missing/t.csv: directory missing does",
    ),
    (["run", "--summary", "adir"], "bridge: error: --summary adir: is a directory"),
    (["run", "--config", "nofile.toml"], "bridge: error: nofile.toml: no such file"),
    (["run", "--config", "adir"], "bridge: error: adir: is a directory, not a config file"),
    (["run", "--remote", "rig/*"], "bridge run: error: argument --remote: 'rig/*' has a wildcard"),
    (["run", "--socket", "s", "--no-socket"], "bridge run: error: argument --no-socket: not allowed with"),
    (
        ["replay", str(TOUR), "--speed", "0"],
        "bridge replay: error: argument --speed: must be a positive number",
    ),
    (
        ["replay", str(TOUR), "--loop", "0"],
        "bridge replay: error: argument --loop: must be at least 1, got '0'",
    ),
    (
        ["replay", str(TOUR), "--approach-speed", "-1"],
        "bridge replay: error: argument --approach-speed: must be",
    ),
    (["replay", str(TOUR), "--telemetry", "adir"], "bridge: error: --telemetry adir: is a directory"),
    (["replay", "nofile.csv"], "bridge: error: nofile.csv: no such file"),
    (
        ["record", "out.jsonl", "--rate", "0"],
        "bridge record: error: argument --rate: must be a positive number",
    ),
    (
        ["record", "out.jsonl", "--rate", "inf"],
        "bridge record: error: argument --rate: must be a positive number",
    ),
    (
        ["record", "out.jsonl", "--on-button", "40"],
        "bridge record: error: argument --on-button: button numbers",
    ),
    (
        ["record", "out.jsonl", "--rate", "5", "--on-button", "1"],
        "bridge record: error: argument --on-button: not",
    ),
    (
        ["record", "missing/out.jsonl"],
        "bridge: error: OUT missing/out.jsonl: directory missing does not exist",
    ),
    (["record", "adir"], "bridge: error: OUT adir: is a directory"),
    (["record", "afile/out.jsonl"], "bridge: error: OUT afile/out.jsonl: directory afile is not a directory"),
    (
        ["servo", "--id", "1", "set", "led"],
        "bridge servo set: error: the following arguments are required: VALUE",
    ),
    (["servo", "--id", "x", "set", "led", "1"], "bridge servo: error: argument --id: not an integer: 'x'"),
    (["servo", "--id", "-1", "set", "led", "1"], "bridge: error: --id: -1 is not a servo ID (0-252)"),
    (
        ["servo", "--baud", "5", "--id", "1", "set", "led", "1"],
        "bridge: error: --baud: 5 bit/s is below the min",
    ),
]


@pytest.mark.parametrize(("args", "prefix"), CLI_CASES, ids=[" ".join(a)[:60] for a, _ in CLI_CASES])
def test_bad_arguments_move_nothing(
    args: list[str], prefix: str, sim: Sim, good_config: Path, work: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    command, rest = args[0], args[1:]
    rig = ["--config", str(good_config)] if "--config" not in rest else []
    argv = [command, *rig, *rest]
    if command in ("run", "record"):  # an accepted command would end, and would not wait for a trackball
        argv += [] if "--duration" in rest else ["--duration", "1"]
        argv += [] if "--hid" in rest else ["--hid", "path:/dev/none"]
    before = bytes_in(sim)
    code, out, err = run(bridge_cli.main, argv, capsys)
    assert (code, out) == (2, "")
    assert_one_line(err, prefix)
    assert bytes_in(sim) == before
    assert sorted(p.name for p in work.iterdir()) == ["adir", "afile"]


SERVO_SET_VALUES = [
    (["profile_velocity", "1e308rpm"], "bridge: error: VALUE: '1e308rpm' is not a finite number"),
    (["goal_position", "nandeg"], "bridge: error: VALUE: 'nandeg' is not a finite number"),
    (
        ["goal_position", "1" + "0" * 30],
        "bridge: error: VALUE: 1000000000000000000000000000000 is outside Goal",
    ),
    (["led", "on"], "bridge: error: VALUE: 'on' is not an integer"),
    (["hardware_error_status", "0"], "bridge: error: NAME: Hardware Error Status is read-only"),
    (
        ["baud_rate", "3"],
        "bridge: error: NAME: the baud is changed with set-baud, which verifies the new baud",
    ),
]


@pytest.mark.parametrize(
    ("args", "prefix"), SERVO_SET_VALUES, ids=[" ".join(a)[:40] for a, _ in SERVO_SET_VALUES]
)
def test_servo_set_refuses_before_writing(
    args: list[str], prefix: str, sim: Sim, good_config: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bridge servo set pings the servo (its model gives the control table) before it reads the value
    before = registers(sim)
    code, out, err = run(
        bridge_cli.main, ["servo", "--config", str(good_config), "--id", "1", "set", *args], capsys
    )
    assert (code, out) == (2, "")
    assert_one_line(err, prefix)
    assert registers(sim) == before


# -- descriptor files and recordings: bridge hid describe, firmware-sim trackball build --------------------

DESCRIPTOR_CASES = {
    "collection_open.bin": ": byte 4: Collection is never closed (descriptor ends at byte 49)",
    "comment_unclosed.txt": ": no descriptor bytes in the file",
    "end_collection_first.txt": ":2: byte 0: End Collection without an open Collection",
    "hex_too_long.txt": ":2: '0x123' is not a hex byte (write 0x05 or 05)",
    "item_truncated.txt": ":2: byte 6: item 0x26 needs 2 data bytes, 1 left",
    "long_item_truncated.txt": ":2: byte 2: long item needs 16 data bytes, 2 left",
    "nested_delimiter.txt": ":3: byte 8: nested Delimiter",
    "no_controls.txt": ": no mouse collection (usage page 0x01, usage 0x02) with input controls in the",
    "only_comments.txt": ": no descriptor bytes in the file",
    "pop_without_push.txt": ":3: byte 2: Pop without Push",
    "push_too_deep.txt": ":3: byte 54: Push nested deeper than 4",
    "recorder_length.txt": ":2: R: line declares 10 bytes but holds 4",
    "report_id_zero.txt": ":3: byte 6: Report ID 0 is invalid (must be 1..255)",
    "unknown_global.txt": ":3: byte 6: unknown global item tag 0xc",
}
GENERATED_DESCRIPTORS: dict[str, tuple[bytes, str]] = {
    "deep_collections.bin": (
        bytes.fromhex("05010902") + bytes.fromhex("a100") * 300 + bytes.fromhex("c0") * 300,
        ": byte 516: collections nested too deep",
    ),
    "huge.txt": (b"05 01 " * 200_000, ": larger than 1024 KiB, not a report descriptor"),
}


def test_every_descriptor_file_is_a_case() -> None:
    assert case_files("descriptors") == sorted(DESCRIPTOR_CASES)


@pytest.mark.parametrize("name", sorted(DESCRIPTOR_CASES) + sorted(GENERATED_DESCRIPTORS))
def test_bad_descriptor_files(name: str, work: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, message = case("descriptors", name, DESCRIPTOR_CASES, GENERATED_DESCRIPTORS, work)
    for command in (["describe"], ["describe", "--json"], ["decode", "--quirks", "056e:010c"]):
        reports = ["00 00 00"] if command[0] == "decode" else []
        code, out, err = run(bridge_cli.main, ["hid", *command, "--descriptor", str(path), *reports], capsys)
        assert (code, out) == (2, ""), command
        assert_one_line(err, f"bridge: error: {path}{message}")


RECORDING_CASES = {
    "back_in_time.hid": ":3: E: timestamp 000000.500000 goes back in time",
    "descriptor_short.hid": ":1: R: says 50 bytes but holds 6",
    "empty_report.hid": ":2: E: empty report",
    "event_not_hex.hid": ":2: '0g' is not a hex byte",
    "info_short.hid": ":2: I: needs 'bus vendor product' in hex",
    "length_not_number.hid": ":2: E: length 'x' is not a number",
    "not_a_line.hid": ":2: expected a line 'X: ...' (R, N, I, P, D or E)",
    "two_descriptors.hid": ":2: a second R: line (one device per recording)",
    "two_devices.hid": ":2: D: 1 (only single-device recordings are supported)",
    "unknown_line.hid": ":3: unknown line type 'Z':",
    "usec_beyond_float.hid": ":2: E: timestamp 000000.1000",
}


def test_every_recording_is_a_case() -> None:
    assert case_files("recordings") == sorted(RECORDING_CASES)


@pytest.mark.parametrize("name", [*sorted(RECORDING_CASES), "/dev/zero"])
def test_bad_recordings(name: str, work: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = Path(name) if name.startswith("/") else HERE / "recordings" / name
    message = ": larger than 64 MiB, not a recording" if name == "/dev/zero" else RECORDING_CASES[name]
    argv = ["trackball", "build", "--recording", str(path), "--out", "bed"]
    code, out, err = run(sim_cli.main, argv, capsys)
    assert (code, out) == (2, "")
    assert_one_line(err, f"firmware-sim: error: {path}{message}")
    assert sorted(p.name for p in work.iterdir()) == ["adir", "afile"]  # no half-built testbed


def test_a_recording_whose_descriptor_is_short_is_refused_by_bridge_too(
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = HERE / "recordings" / "descriptor_short.hid"
    code, out, err = run(bridge_cli.main, ["hid", "describe", "--descriptor", str(path)], capsys)
    assert (code, out) == (2, "")
    assert_one_line(err, f"bridge: error: {path}:1: R: line declares 50 bytes but holds 6")


# -- control-socket messages: a bridge run process against a second simulator ------------------------------


@dataclass
class Daemon:
    proc: subprocess.Popen[str]
    socket: Path
    sim: Sim
    log: Path  # its stderr
    start: dict[tuple[int, str], int]  # the servos' registers before the daemon started

    def request(self, line: bytes) -> dict[str, Any]:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(10.0)
            s.connect(str(self.socket))
            s.sendall(line + b"\n")
            buf = b""
            while not buf.endswith(b"\n"):
                chunk = s.recv(65536)
                assert chunk, "the daemon closed the connection without a reply"
                buf += chunk
        reply: dict[str, Any] = json.loads(buf)
        return reply

    def goal(self) -> dict[str, float]:
        goal: dict[str, float] = self.request(b'{"cmd": "state"}')["state"]["goal"]
        return goal


@pytest.fixture(scope="module")
def daemon(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Daemon]:
    where = tmp_path_factory.mktemp("daemon")
    rig_sim = launch(where, name="dxl-daemon")
    start = registers(rig_sim)
    cfg = Config().with_overrides(port=str(rig_sim.path))
    cfg = dataclasses.replace(cfg, bus=dataclasses.replace(cfg.bus, usb_latency_ms=10.0))
    (where / "rig.toml").write_text(dump_config(cfg))
    sock = where / "ctl.sock"
    (where / "bad.csv").write_text("t,pan_deg,tilt_deg\n0,0,0\n1,zero,0\n")
    log = where / "stderr.txt"
    with log.open("w") as err:
        argv = ["run", "--config", str(where / "rig.toml"), "--socket", str(sock), "--hid", "path:/dev/none"]
        proc = subprocess.Popen(
            [sys.executable, "-m", "bridge", *argv],
            stdout=subprocess.DEVNULL,
            stderr=err,
            text=True,
            cwd=where,
        )
    d = Daemon(proc, sock, rig_sim, log, start)
    deadline = time.monotonic() + 30.0
    while True:
        assert proc.poll() is None, log.read_text()
        try:
            if d.request(b'{"cmd": "state"}')["ok"]:
                break
        except OSError:
            pass  # the socket is not served yet: ask again until the deadline
        assert time.monotonic() < deadline, "bridge run did not serve its socket"
        time.sleep(0.1)
    yield d
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
    rig_sim.stop()


DEEP = b"[" * 60_000
MESSAGES: list[tuple[bytes | dict[str, Any], str]] = [
    (b'"goto"', 'a message must be a JSON object, got "goto"'),
    (b'{"cmd": "\xff"}', "not a JSON line: 'utf-8' codec can't decode byte 0xff in position 9"),
    (DEEP, "not a JSON line: maximum recursion depth exceeded"),
    (
        b'{"cmd": "goto", "pan_deg": 1' + b"0" * 5000 + b"}",
        "not a JSON line: Exceeds the limit (4300 digits)",
    ),
    (b'{"cmd": "goto", "pan_deg": NaN}', "goto: field 'pan_deg' must be finite, got nan"),
    (b'{"cmd": "goto", "pan_deg": 1e999}', "goto: field 'pan_deg' must be finite, got inf"),
    (b'{"cmd": "goto", "pan_deg": 1' + b"0" * 400 + b"}", "goto: field 'pan_deg' must be finite, got 10000"),
    ({"cmd": "goto", "pan_deg": True}, "goto: field 'pan_deg' must be a number, got true"),
    ({"cmd": "goto", "tilt_deg": 90}, "goto: field 'tilt_deg': 90 is outside the joint limits [-60, 85]"),
    ({"cmd": "goto", "roll_deg": 5}, "goto: field 'roll_deg': this rig has no roll joint"),
    ({"cmd": "goto", "q": [1, 0, 0, 0], "pan_deg": 1}, "goto: give either 'q' or pan_deg/tilt_deg, not both"),
    ({"cmd": "goto", "q": [0, 0, 0, 1]}, "goto: field 'q' points outside the joint limits"),
    ({"cmd": "goto", "q": [1, 0, 0, "x"]}, "goto: field 'q[3]' must be a finite number, got \"x\""),
    ({"cmd": "ball", "phase": "move", "px": 1}, "ball: field 'py' is missing"),
    (
        {"cmd": "ball", "phase": "down", "px": 1, "py": 1, "width": 0, "height": 1},
        "ball: fields 'width' and 'height' must be positive",
    ),
    (
        {"cmd": "ball", "phase": "move", "px": 1e308, "py": 1, "width": 400, "height": 300},
        "ball: fields 'px', 'py': (1e+308, 1) is more than 1e+06 ball radii from the centre",
    ),
    ({"cmd": "store", "name": "a b"}, "store: field 'name' must be up to 64 letters, digits, - or _"),
    ({"cmd": "store", "name": "x" * 65}, "store: field 'name' must be up to 64 letters, digits, - or _"),
    ({"cmd": "preset"}, "preset: field 'name' must be a non-empty string, got null"),
    ({"cmd": "hold", "on": 1}, "hold: field 'on' must be true, false or absent (toggle), got 1"),
    (
        {"cmd": "mapping"},
        "mapping: field 'mode' must be one of arcball, trackball, rate, euler, next; got null",
    ),
    (
        {"cmd": "lease", "action": "grab"},
        "lease: field 'action' must be request, release or status, got \"grab\"",
    ),
    ({"cmd": "lease", "force": "yes"}, "lease: field 'force' must be true or false, got \"yes\""),
    ({"cmd": "state", "x": 1}, "state: unknown field 'x'"),
    ({"cmd": "watch", "x": 1}, "watch: unknown field 'x'"),
    ({"cmd": "replay", "file": "nofile.csv"}, "replay: nofile.csv: no such file"),
    ({"cmd": "replay", "file": "bad.csv"}, "replay: bad.csv:3: pan_deg is not a number: 'zero'"),
    ({"cmd": "replay", "file": str(TOUR), "speed": 0}, "replay: field 'speed' must be positive, got 0.0"),
    (
        {"cmd": "replay", "file": str(TOUR), "interp": "cubic"},
        "replay: field 'interp' must be slerp, nlerp or squad",
    ),
]


def _line(message: bytes | dict[str, Any]) -> bytes:
    return message if isinstance(message, bytes) else json.dumps(message).encode()


@pytest.mark.parametrize(("message", "error"), MESSAGES, ids=[e[:50] for _, e in MESSAGES])
def test_bad_messages_name_the_field_and_move_nothing(
    message: bytes | dict[str, Any], error: str, daemon: Daemon
) -> None:
    before = daemon.goal()
    reply = daemon.request(_line(message))
    assert reply["ok"] is False, reply
    assert reply["error"].startswith(error), reply["error"]
    assert "\n" not in reply["error"]
    assert daemon.goal() == before


def test_after_the_bad_messages_the_servos_are_where_they_started(daemon: Daemon) -> None:
    daemon.proc.send_signal(signal.SIGTERM)
    assert daemon.proc.wait(10) == 0
    err = daemon.log.read_text()
    assert "Traceback" not in err and "ERROR" not in err, err
    after = registers(daemon.sim)
    for servo in (1, 2):
        start = daemon.start[(servo, "Present Position")]
        # the daemon set the goal where the servo was, and no message moved it (one tick of settling)
        assert abs(after[(servo, "Goal Position")] - start) <= 1, (servo, after, daemon.start)
        assert abs(after[(servo, "Present Position")] - start) <= 1, (servo, after, daemon.start)
    assert os.path.exists(daemon.socket) is False  # the socket file went with the daemon
