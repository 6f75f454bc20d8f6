"""Regression tests for what the fuzz harnesses of bench/fuzz/ found (docs/RELIABILITY.md, "Fuzzing").

Each test is the smallest input of one finding, at the layer that was wrong: an exception other than the
module's documented error type (a traceback from the CLI, a dead control loop), or an accepted value the
next stage could not use.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from bridge.clock import SystemClock
from bridge.config import Config, parse_config
from bridge.control.events import Present
from bridge.control.params import params_from_config
from bridge.control.step import initial_state, step
from bridge.daemon.commands.registry import REGISTRY
from bridge.daemon.commands.schema import MAX_BALL, MessageError
from bridge.daemon.inputs import ThreadedInput
from bridge.daemon.loop import Daemon
from bridge.errors import InputError
from bridge.frontends.socket.client import CtlClient
from bridge.frontends.socket.server import ControlSocketServer
from bridge.hid.layout import parse_pointer_layout
from bridge.keyframes import parse_keyframes
from bridge.servo.fake import FakeServoBus

PARAMS = params_from_config(Config())

# -- HID layout (fuzz_descriptor) -------------------------------------------------------------------------


def test_padding_buttons_quirk_next_to_a_one_bit_button_array() -> None:
    # A mouse whose buttons are a 1-bit Button-page *array* control, then constant padding; with the
    # VID:PID of an ELECOM (whose quirk turns the padding after the last button into buttons) the
    # layout builder asserted that every 1-bit Button-page control had a button number.
    desc = bytes.fromhex(
        "05010902a1010901a100050919012903150025017501950181007507950181010501093009311581257f750895028106c0c0"
    )
    layout = parse_pointer_layout(desc, vid=0x056E, pid=0x010C)
    assert layout.quirks == ("elecom-padding-buttons",)
    assert [f.role for f in layout.reports[None].fields] == ["button", "x", "y"]


# -- config (fuzz_config) ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[motion]\nmax_speed_deg_s = 1" + "0" * 400 + "\n",
            "f.toml: motion.max_speed_deg_s: expected a finite number, got an integer of 401 digits",
        ),
        (
            "[bus]\nwatchdog_ms = 1" + "0" * 5000 + "\n",
            "f.toml: not valid TOML: Exceeds the limit (4300 digits)",
        ),
        (
            "a = " + "[" * 5000 + "]" * 5000 + "\n",
            "f.toml: not valid TOML: arrays or tables nested too deeply",
        ),
        ("a = " + "{b=" * 3000 + "1" + "}" * 3000 + "\n", "f.toml: not valid TOML: arrays or tables nested"),
    ],
    ids=["int-beyond-float", "int-of-5001-digits", "nested-arrays", "nested-inline-tables"],
)
def test_config_numbers_and_nesting_python_cannot_hold(text: str, message: str) -> None:
    with pytest.raises(InputError) as info:
        parse_config(text, "f.toml")
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_a_limit_no_tick_expresses_is_bad_input_before_the_port() -> None:
    from bridge.clock import FakeClock
    from bridge.daemon.build import make_bus

    cfg = parse_config("[[joints]]\nname='pan'\nid=1\naxis='pan'\nzero_tick=3048\n" + _TILT, "rig.toml")
    with pytest.raises(InputError) as info:
        make_bus(cfg, FakeClock())
    assert str(info.value).startswith("rig.toml: joints[0].max_deg: 170 deg is tick 4982 with zero_tick 3048")


_TILT = "[[joints]]\nname='tilt'\nid=2\naxis='tilt'\nmin_deg=-60.0\nmax_deg=85.0\n"

# -- keyframes (fuzz_keyframes) ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("k.jsonl", "[" * 5000 + "\n", "k.jsonl:1: not valid JSON: arrays or objects nested too deeply"),
        ("k.jsonl", '{"t": 1' + "0" * 5000 + ', "q": [1, 0, 0, 0]}\n', "k.jsonl:1: not valid JSON: Exceeds"),
        ("k.jsonl", '{"t": 1' + "0" * 400 + ', "q": [1, 0, 0, 0]}\n', "k.jsonl:1: t is not a finite number"),
        (
            "k.jsonl",
            '{"t": 0, "pan_deg": -1' + "0" * 400 + ', "tilt_deg": 0}\n',
            "k.jsonl:1: pan_deg is not a",
        ),
        (
            "k.csv",
            "t,pan_deg,tilt_deg\n-1e308,0,0\n1e308,0,0\n",
            "k.csv: the keyframe times span more seconds",
        ),
        ("k.jsonl", '{"t": -1e308, "q": [1,0,0,0]}\n{"t": 1e308, "q": [1,0,0,0]}\n', "k.jsonl: the keyframe"),
    ],
    ids=["nested", "int-of-5001-digits", "t-beyond-float", "pan-beyond-float", "span-csv", "span-jsonl"],
)
def test_keyframes_python_cannot_hold(name: str, text: str, message: str) -> None:
    # The span was checked by the dry run only: a live replay (and the socket's replay) of such a tour
    # failed in math.ceil(inf) while it looked for limit crossings.
    with pytest.raises(InputError) as info:
        parse_keyframes(text, name)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


# -- control messages (fuzz_messages) ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("line", "error"),
    [
        ('{"cmd": "goto", "pan_deg": 1' + "0" * 400 + "}", "goto: field 'pan_deg' must be finite, got 1000"),
        ('{"cmd": "goto", "q": [1' + "0" * 400 + ", 0, 0, 0]}", "goto: field 'q[0]' must be a finite number"),
        (
            '{"cmd": "ball", "phase": "move", "px": 1e308, "py": 1, "width": 400, "height": 300}',
            "ball: fields 'px', 'py': (1e+308, 1) is more than 1e+06 ball radii",
        ),
        (
            '{"cmd": "ball", "phase": "down", "px": 1, "py": 1, "width": 5e-324, "height": 300}',
            "ball: fields 'px', 'py': (1, 1) is more than 1e+06 ball radii",
        ),
    ],
    ids=["pan-int-beyond-float", "q-int-beyond-float", "ball-far-off", "ball-radius-underflows"],
)
def test_messages_python_cannot_hold_are_refused(line: str, error: str) -> None:
    with pytest.raises(MessageError) as info:
        REGISTRY.parse(json.loads(line), PARAMS)
    assert str(info.value).startswith(error)


@pytest.mark.parametrize("q", [[1.7e308] * 4, [1e200, 0, 0, 0], [1e-320, 0, 0, 0]])
def test_goto_quaternions_whose_squares_overflow_or_underflow(q: list[float]) -> None:
    # The norm was sqrt(sum of squares): inf for these (or 0: "zero quaternion"), so the "unit"
    # quaternion was (0, 0, 0, 0) and the projection onto the joints raised ValueError.
    _, command = REGISTRY.parse({"cmd": "goto", "q": q}, PARAMS)
    (goto,) = command.events
    assert goto.q is not None and math.fsum(c * c for c in goto.q) == pytest.approx(1.0)


def test_a_ball_drag_at_the_bound_keeps_the_step_finite() -> None:
    # Past MAX_BALL a message is refused; up to it every mapping's step stays finite and in the limits
    # (a ball point of 1e308 / 150 px made the arcball's sphere point NaN, and the loop died of it).
    for mode in ("arcball", "trackball", "rate", "euler"):
        state, _ = step(initial_state(PARAMS), [Present((0.1, 0.05))], 0.0, PARAMS)
        now = 0.0
        for msg in (
            {"cmd": "mapping", "mode": mode},
            {"cmd": "ball", "phase": "down", "px": 200, "py": 150, "width": 400, "height": 300},
            {
                "cmd": "ball",
                "phase": "move",
                "px": 200 + 150 * MAX_BALL,
                "py": 150,
                "width": 400,
                "height": 300,
            },
            {
                "cmd": "ball",
                "phase": "move",
                "px": 200,
                "py": 150 - 150 * MAX_BALL,
                "width": 400,
                "height": 300,
            },
        ):
            _, command = REGISTRY.parse(msg, PARAMS)
            events = list(command.events)
            now += 0.005
            state, cmd = step(state, events, now, PARAMS)
            assert cmd.goals is not None and all(math.isfinite(g) for g in cmd.goals), (mode, cmd)
            assert PARAMS.limits.contains(state.target), (mode, state.target)


# -- JSON nested deeper than Python's json recurses (fuzz_messages, fuzz_keyframes) ---------------------

DEEP = "[" * 60_000  # under the 64 KiB line and message limits


def test_remote_payload_nested_too_deep_is_a_protocol_error() -> None:
    from bridge.frontends.remote.protocol import ProtocolError, decode_json

    with pytest.raises(ProtocolError, match="not JSON: maximum recursion depth exceeded"):
        decode_json(DEEP.encode())


def test_control_socket_line_nested_too_deep_is_answered(tmp_path: Path) -> None:
    # The client's thread died of the RecursionError: no reply, a traceback in the daemon's log.
    with _socket_daemon(tmp_path) as path, CtlClient(path) as c:
        c._sock.sendall(DEEP.encode() + b"\n")
        assert c._line()["error"].startswith("not a JSON line: maximum recursion depth exceeded")
        assert c.request({"cmd": "state"})["ok"]  # the connection still serves


def test_web_message_nested_too_deep_is_answered() -> None:
    pytest.importorskip("aiohttp")
    import asyncio

    import aiohttp

    from bridge.frontends.web.server import WebConsole

    async def scenario(port: int) -> None:
        async with aiohttp.ClientSession() as s, s.ws_connect(f"http://127.0.0.1:{port}/ws") as ws:
            await ws.send_str(DEEP)  # as the hello: refused as no hello, not a dead handler
            reply = json.loads((await ws.receive(timeout=5.0)).data)
            assert reply["ok"] is False and "hello" in reply["error"]
        async with aiohttp.ClientSession() as s, s.ws_connect(f"http://127.0.0.1:{port}/ws") as ws:
            await ws.send_json({"cmd": "hello"})
            while json.loads((await ws.receive(timeout=5.0)).data).get("type") != "hello":
                pass  # skip what comes before the hello reply (telemetry)
            await ws.send_str(DEEP)
            while True:
                reply = json.loads((await ws.receive(timeout=5.0)).data)
                if reply.get("type") == "reply":
                    break
            assert reply["ok"] is False and reply["error"].startswith("not JSON: maximum recursion depth")

    with _in_process_daemon() as daemon:
        console = WebConsole(daemon.service, daemon.config, "127.0.0.1", 0)
        console.start()
        try:
            asyncio.run(scenario(console.port))
        finally:
            console.close()


@contextlib.contextmanager
def _in_process_daemon() -> Iterator[Daemon]:
    cfg = Config()
    clock = SystemClock()
    daemon = Daemon(cfg, FakeServoBus(cfg.joints, clock), ThreadedInput(None), clock)
    daemon.open()
    loop = threading.Thread(target=daemon.run, name="loop", daemon=True)
    loop.start()
    try:
        yield daemon
    finally:
        daemon.request_stop("test")
        loop.join(5.0)


@contextlib.contextmanager
def _socket_daemon(tmp_path: Path) -> Iterator[Path]:
    with _in_process_daemon() as daemon:
        path = tmp_path / "ctl.sock"
        server = ControlSocketServer(path, daemon.service, mode=0o660)
        server.start()
        try:
            yield path
        finally:
            server.close()


# -- the simulators' files (fuzz_recording; review) ------------------------------------------------------


@pytest.mark.parametrize(
    "line",
    ["E: 0.1" + "0" * 400 + " 1 00", "E: 1" + "0" * 5000 + ".0 1 00"],
    ids=["usec-beyond-float", "sec-of-5001-digits"],
)
def test_recording_timestamps_python_cannot_hold(line: str) -> None:
    from firmware_sim.errors import SimInputError
    from firmware_sim.trackball.recording import parse_recording

    with pytest.raises(SimInputError, match=r"^r\.hid:1: E: timestamp .* is later than 86400 s"):
        parse_recording(line + "\n", "r.hid")


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (DEEP, "m.jsonl:1: not JSON: arrays or objects nested too deeply"),
        ('{"t": 1' + "0" * 5000 + "}", "m.jsonl:1: not JSON: Exceeds the limit (4300 digits)"),
    ],
    ids=["nested", "int-of-5001-digits"],
)
def test_motion_script_json_python_cannot_hold(line: str, message: str) -> None:
    from firmware_sim.errors import SimInputError
    from firmware_sim.trackball.motion import parse_motion

    with pytest.raises(SimInputError) as info:
        parse_motion(line + "\n", "m.jsonl")
    assert str(info.value).startswith(message)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (DEEP.encode(), "not JSON: arrays or objects nested too deeply"),
        (b"\xff\xfe{}", "not JSON: 'utf-8' codec can't decode byte 0xff"),
        (b" " * ((1 << 20) + 1), "larger than 1024 KiB, not a state file"),
    ],
    ids=["nested", "not-utf8", "too-large"],
)
def test_simulator_state_file_is_bounded_and_checked(tmp_path: Path, content: bytes, message: str) -> None:
    from firmware_sim.dxl.state import EepromStore
    from firmware_sim.errors import SimInputError

    path = tmp_path / "state.json"
    path.write_bytes(content)
    with pytest.raises(SimInputError) as info:
        EepromStore(path, {1: "XL430-W250"}).read()
    assert message in str(info.value) and str(info.value).startswith(str(path))


def test_zenoh_config_file_is_bounded(tmp_path: Path) -> None:
    pytest.importorskip("zenoh")
    import dataclasses

    from bridge.frontends.remote.session import session_config

    big = tmp_path / "zenoh.json5"
    big.write_bytes(b" " * ((1 << 20) + 1))
    rcfg = dataclasses.replace(Config().remote, zenoh_config=str(big))
    with pytest.raises(InputError, match=rf"^remote.zenoh_config: {big}: larger than 1048576 bytes$"):
        session_config(rcfg)


# -- a device that declares huge fields (fuzz_descriptor, through the control step) ----------------------


def test_a_cursor_move_is_cut_into_a_bounded_number_of_pieces() -> None:
    # A mouse whose X/Y are 72-bit fields sends counts of 2**71; the arcball and trackball mappings cut
    # every move into half-radius pieces, so one step looped ~1e17 times (the loop hung).
    from bridge.control.mappings import MAX_PIECES, _pieces

    n, sx, sy = _pieces(3e70, -4e70, 0.8)
    assert n == MAX_PIECES
    assert math.hypot(sx, sy) == pytest.approx(0.4) and sx / sy == pytest.approx(-0.75)
    assert _pieces(0.3, 0.4, 0.8) == (2, 0.15, 0.2)  # ordinary moves are cut as before
    assert _pieces(math.inf, 0.0, 0.8) == (0, 0.0, 0.0)


def test_a_64_bit_mouse_at_full_scale_steers_within_the_limits() -> None:
    from bridge.control.events import Motion, SetMapping
    from bridge.hid.decode import decode

    desc = bytes.fromhex(  # buttons 1-3, then X and Y of 64 bits each (Report Size 0x40)
        "05010902a1010901a100050919012903150025019503750181029501750581030501093009311700000080"
        "27ffffff7f754095028106c0c0"
    )
    layout = parse_pointer_layout(desc)
    ev = decode(layout, bytes([0]) + (2**63 - 1).to_bytes(8, "little") + (2**63).to_bytes(8, "little"))
    assert (ev.dx, ev.dy) == (2**63 - 1, -(2**63))
    for mode in ("arcball", "trackball", "rate", "euler"):
        state, _ = step(initial_state(PARAMS), [Present((0.1, 0.05))], 0.0, PARAMS)
        state, _ = step(state, [SetMapping(mode)], 0.001, PARAMS)
        state, cmd = step(state, [Motion(((ev.dx, ev.dy),) * 8)], 0.005, PARAMS)
        assert cmd.goals is not None and all(math.isfinite(g) for g in cmd.goals), mode
        assert PARAMS.limits.contains(state.target), mode


# -- the simulated firmware (fuzz_sim_bus) ----------------------------------------------------------------


@pytest.mark.parametrize("ids", [b"\x01\x02", b"\x01\x02\x09"], ids=["all-there", "one-missing"])
def test_a_fast_sync_read_too_long_for_one_packet_gets_no_reply(ids: bytes) -> None:
    # A Fast Sync Read of 30000 bytes: the simulator padded each block to the length asked for, and the
    # packet's LEN did not fit in two bytes (ValueError in the server's loop: firmware-sim died).
    from firmware_sim.dxl.bus import Bus
    from firmware_sim.dxl.protocol2 import Instruction, decode_fast_status, encode_instruction

    bus = Bus.create([1, 2], "XL430-W250", baud=1_000_000)
    params = (132).to_bytes(2, "little") + (30000).to_bytes(2, "little") + ids
    assert bus.feed(encode_instruction(0xFE, Instruction.FAST_SYNC_READ, params), 1.0) == []
    ok = (132).to_bytes(2, "little") + (4).to_bytes(2, "little") + b"\x01\x02"
    (reply,) = bus.feed(encode_instruction(0xFE, Instruction.FAST_SYNC_READ, ok), 1.1)
    assert len(decode_fast_status(reply.data, [4, 4])) == 2  # the bus still answers what fits


# -- --print-config and dry-run sampling (fuzz_config, fuzz_keyframes) ------------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "[presets.'\u00e9']\npan_deg = 10\n",  # a letter that is no bare TOML key
        '[bus]\nport = "/dev/tty\\nUSB0"\n',  # a control character in a string
        '[bus]\nport = "/dev/\\u007f"\n',
        '[bus]\nport = "/dev/a\\"b\\\\c"\n',
    ],
    ids=["preset-name", "newline", "delete", "quote-backslash"],
)
def test_print_config_writes_toml_that_loads_back(text: str) -> None:
    from bridge.config import dump_config

    cfg = parse_config(text, "rig.toml")
    assert parse_config(dump_config(cfg), "dumped.toml") == cfg


@pytest.mark.parametrize("t", [1e20, 2.4e89])
def test_dry_run_times_a_float_cannot_tell_apart_are_refused(t: float) -> None:
    # t0 + k / rate equals t0 for every k below ulp(t0) * rate / 2: 409,600 samples of one time at
    # 1e20 s, and a loop that never ended at 2.4e89 s.
    from bridge.tour import TooManySamplesError, sample

    kf = parse_keyframes(json.dumps({"t": t, "q": [1, 0, 0, 0]}) + "\n", "k.jsonl")
    with pytest.raises(TooManySamplesError, match=r"a float cannot tell times 0\.02 s apart there"):
        sample(kf, 50.0)
    assert len(sample(parse_keyframes('{"t": 1.7e9, "q": [1, 0, 0, 0]}\n', "k.jsonl"), 50.0).t) == 1
