"""Regression tests for what the fuzz harnesses of bench/fuzz/ found (docs/RELIABILITY.md, "Fuzzing").

Each test is the smallest input of one finding, at the layer that was wrong: an exception other than the
module's documented error type (a traceback from the CLI, a dead control loop), or an accepted value the
next stage could not use.
"""

from __future__ import annotations

import json
import math

import pytest

from bridge.config import Config, parse_config
from bridge.control.events import Present
from bridge.control.params import params_from_config
from bridge.control.step import initial_state, step
from bridge.daemon.messages import MAX_BALL, MessageError, parse_message
from bridge.errors import InputError
from bridge.hid.layout import parse_pointer_layout
from bridge.keyframes import parse_keyframes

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
    from bridge.cli._rig import make_bus
    from bridge.clock import FakeClock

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
        parse_message(json.loads(line), PARAMS)
    assert str(info.value).startswith(error)


@pytest.mark.parametrize("q", [[1.7e308] * 4, [1e200, 0, 0, 0], [1e-320, 0, 0, 0]])
def test_goto_quaternions_whose_squares_overflow_or_underflow(q: list[float]) -> None:
    # The norm was sqrt(sum of squares): inf for these (or 0: "zero quaternion"), so the "unit"
    # quaternion was (0, 0, 0, 0) and the projection onto the joints raised ValueError.
    (goto,) = parse_message({"cmd": "goto", "q": q}, PARAMS)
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
            events = parse_message(msg, PARAMS)
            assert isinstance(events, list)
            now += 0.005
            state, cmd = step(state, events, now, PARAMS)
            assert cmd.goals is not None and all(math.isfinite(g) for g in cmd.goals), (mode, cmd)
            assert PARAMS.limits.contains(state.target), (mode, state.target)
