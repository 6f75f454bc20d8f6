"""rotctld's command reader and answers: hand-made input for every path, the malformed included."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from bridge.frontends.rotctld.protocol import (
    MAX_PENDING,
    RIG_EINVAL,
    RIG_ERJCTED,
    CommandReader,
    DumpState,
    Overlong,
    Quit,
    Request,
    answer_dump_state,
    answer_error,
    answer_info,
    answer_ok,
    answer_position,
)


def one(data: bytes) -> Request:
    events = CommandReader().feed(data)
    assert len(events) == 1, events
    event = events[0]
    assert isinstance(event, Request)
    return event


def test_short_and_long_names_are_the_same_command() -> None:
    for short, long in [
        (b"P 1 2\n", b"\\set_pos 1 2\n"),
        (b"p\n", b"\\get_pos\n"),
        (b"S\n", b"\\stop\n"),
        (b"K\n", b"\\park\n"),
        (b"M 2 50\n", b"\\move 2 50\n"),
        (b"_\n", b"\\get_info\n"),
        (b"\x8f\n", b"\\dump_state\n"),
    ]:
        a, b = one(short), one(long)
        assert (a.spec, a.args) == (b.spec, b.args), (short, long)


def test_extended_response_prefixes() -> None:
    assert (one(b"+p\n").ext, one(b"+p\n").sep) == (True, "\n")
    for sep in ";|,":
        r = one(sep.encode() + b"p\n")
        assert (r.ext, r.sep) == (True, sep)
    r = one(b"+;\\get_pos\n")
    assert (r.name, r.ext, r.sep) == ("get_pos", True, ";")
    assert one(b"p\n").ext is False


def test_arguments_are_whitespace_separated_tokens_across_lines() -> None:
    assert one(b"P   10\t\t20 \n").args == ("10", "20")
    reader = CommandReader()
    assert reader.feed(b"P 10\n") == []
    assert reader.pending == 5
    [r] = reader.feed(b"20\n")
    assert isinstance(r, Request) and r.args == ("10", "20")


def test_a_question_mark_argument_reads_no_more() -> None:
    assert one(b"P ?\n").args == ("?",)


def test_several_commands_on_a_line_and_newlines_between() -> None:
    events = CommandReader().feed(b"p p\r\n\r\n_S\n")
    assert [e.name for e in events if isinstance(e, Request)] == ["get_pos", "get_pos", "get_info", "stop"]


def test_unknown_commands_answer_rprt_minus_4_and_whitespace_is_skipped() -> None:
    events = CommandReader().feed(b"Z\n\\foo\n \t\x00\x01p\n")
    assert [e.written for e in events if isinstance(e, Request)] == ["Z", "\\foo", "p"]
    assert answer_ok(events[0]) == b"RPRT -4\n"  # type: ignore[arg-type]
    assert answer_error(events[1], RIG_EINVAL) == b"RPRT -4\n"  # type: ignore[arg-type]


def test_quit_ends_reading() -> None:
    reader = CommandReader()
    assert reader.feed(b"S\nq\np\n") == [one(b"S\n"), Quit()]
    assert reader.feed(b"p\n") == []
    assert CommandReader().feed(b"Q")[0] == Quit()


def test_comments_run_to_the_end_of_the_line() -> None:
    assert [e.name for e in CommandReader().feed(b"# P 1 2\np\n")] == ["get_pos"]  # type: ignore[union-attr]


def test_long_names_end_at_the_first_other_character_which_is_consumed() -> None:
    r = one(b"\\stop;")
    assert r.name == "stop"
    # 32 characters at most: the 33rd is consumed with the name, the rest are read as commands
    events = CommandReader().feed(b"\\" + b"z" * 40 + b"\n")
    assert [e.written for e in events if isinstance(e, Request)] == ["\\" + "z" * 32, *["z"] * 7]
    # "a" is hamlib's d_sp2d_lp, which takes an argument: the rest of the name becomes it
    events = CommandReader().feed(b"\\" + b"a" * 40 + b"\n")
    assert [(e.written, e.args) for e in events if isinstance(e, Request)] == [
        ("\\" + "a" * 32, ()),
        ("a", ("a" * 6,)),
    ]


def test_a_token_is_at_most_127_characters() -> None:
    r = one(b"P " + b"9" * 127 + b" 5\n")
    assert r.args == ("9" * 127, "5")
    events = CommandReader().feed(b"P " + b"1" * 130 + b"\n")  # the 128th character starts arg 2
    assert isinstance(events[0], Request) and events[0].args == ("1" * 127, "111")


def test_send_cmd_reads_the_rest_of_the_line() -> None:
    assert one(b"w  AZ EL\n").args == (" AZ EL",)
    assert one(b"w\nnext line\n").args == ("next line",)


def test_an_unfinished_command_is_dropped_past_the_limit() -> None:
    reader = CommandReader()
    assert reader.feed(b"P" + b" " * (MAX_PENDING // 2)) == []
    assert reader.feed(b" " * MAX_PENDING) == [Overlong()]
    assert reader.pending == 0
    assert [e.name for e in reader.feed(b"p\n")] == ["get_pos"]  # type: ignore[union-attr]


def test_answers() -> None:
    assert answer_ok(one(b"S\n")) == b"RPRT 0\n"
    assert answer_ok(one(b"+S\n")) == b"stop:\nRPRT 0\n"
    assert answer_error(one(b";P 1 x\n"), RIG_ERJCTED) == b"set_pos: 1 x;RPRT -9\n"
    assert answer_error(one(b"p\n"), 6) == b"RPRT -6\n"
    assert answer_position(one(b"p\n"), 359.996, -0.004) == b"0.00\n-0.00\n"
    assert answer_position(one(b"|p\n"), 12.345, 45.0) == b"get_pos:|Azimuth: 12.35|Elevation: 45.00|RPRT 0\n"
    assert answer_info(one(b"_\n"), "a\nb") == b"a b\n"
    state = DumpState(min_el=-60.0, max_el=85.0)
    assert answer_dump_state(one(b"\\dump_state\n"), state) == (
        b"1\n2\nmin_az=-180.000000\nmax_az=360.000000\nmin_el=-60.000000\nmax_el=85.000000\n"
        b"south_zero=0\nrot_type=AzEl\ndone\n"
    )


@given(st.binary(max_size=600), st.integers(1, 64))
def test_any_bytes_are_read_without_a_crash_and_in_any_pieces(data: bytes, size: int) -> None:
    whole = CommandReader().feed(data)
    reader = CommandReader()
    pieces = []
    for k in range(0, len(data), size):
        pieces += reader.feed(data[k : k + size])
    assert pieces == whole
    for event in whole:
        if isinstance(event, Request):
            text = answer_ok(event) + answer_error(event, RIG_EINVAL)
            assert text.endswith(b"\n")
