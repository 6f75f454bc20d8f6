"""The remote wire format: the operator's encoder, the gimbal's parser, errors that name the field."""

from __future__ import annotations

import json

import pytest

from bridge.control.events import InputLost, InputResumed, Motion
from bridge.frontends.remote.protocol import (
    MAX_PAYLOAD,
    InputEncoder,
    ProtocolError,
    decode_json,
    has_wildcard,
    parse_input,
    rig_of,
)


def roundtrip(msg_json: bytes) -> object:
    return parse_input(decode_json(msg_json))


def test_encoder_numbers_messages_and_keeps_running_totals() -> None:
    enc = InputEncoder("alice", "s1", boot="b")
    m1 = enc.batch([Motion(counts=((3, -4), (5, 0)), wheel=1, buttons=1, pressed=1)], 10.0, 10.001)
    m2 = enc.heartbeat(10.1)
    m3 = enc.batch([Motion(counts=((-1, 2),), buttons=0, released=1)], 10.2, 10.2005)
    assert [m.seq for m in (m1, m2, m3)] == [1, 2, 3]
    assert m1.total == (8, -4, 1, 0) and m1.presses == (1,) and m1.releases == ()
    assert not m2.batch and m2.total == (8, -4, 1, 0) and m2.buttons == 1
    assert m3.total == (7, -2, 1, 0) and m3.releases == (1,) and m3.buttons == 0
    assert m1.t_read == 10.0 and m1.t == 10.001 and m1.boot == "b"


def test_json_roundtrip_is_exact() -> None:
    enc = InputEncoder("op:alice@desk", "0123abcd", boot="boot-id")
    events = [
        InputResumed(),
        Motion(counts=((1, 2), (-3, 4)), wheel=-1, hwheel=2, buttons=5, pressed=4),
        InputLost(),
    ]
    msg = enc.batch(events, 1.5, 1.25)
    assert roundtrip(msg.encode()) == msg
    hb = enc.heartbeat(2.0)
    assert roundtrip(hb.encode()) == hb
    obj = json.loads(msg.encode())
    assert obj["v"] == 1 and obj["seq"] == 1 and obj["input"] == "lost"
    assert obj["batch"] == {
        "reports": [[1, 2], [-3, 4]],
        "wheel": -1,
        "hwheel": 2,
        "pressed": 4,
        "released": 0,
        "t_read": 1.5,
        "resumed": True,
        "lost": True,
    }
    assert "batch" not in json.loads(hb.encode())


def test_a_resumed_only_batch_is_not_a_heartbeat() -> None:
    enc = InputEncoder("a", "s", input_ok=False)
    msg = enc.batch([InputResumed()], None, 1.0)
    assert msg.batch and msg.resumed and msg.input_ok and not msg.reports


def good() -> dict[str, object]:
    return json.loads(InputEncoder("a", "s").batch([Motion(counts=((1, 1),))], 1.0, 1.0).encode())


@pytest.mark.parametrize(
    ("change", "error"),
    [
        ({"v": 2}, "field 'v': version 2 is not supported (this gimbal reads 1)"),
        ({"v": True}, "field 'v': version true is not supported"),
        ({"seq": 0}, "field 'seq': 0 is outside [1, "),
        ({"seq": "1"}, "field 'seq' must be an integer, got \"1\""),
        ({"client": ""}, "field 'client' must be 1 to 64 letters"),
        ({"client": "a b"}, "field 'client' must be 1 to 64 letters"),
        ({"t": float("nan")}, "field 't' must be a finite number"),
        ({"input": "meh"}, 'field \'input\' must be "ok" or "lost"'),
        ({"total": [1, 2, 3]}, "field 'total' must be [dx, dy, wheel, hwheel]"),
        ({"total": [1, 2, 3, 1.5]}, "field 'total[3]' must be an integer"),
        ({"presses": [-1]}, "field 'presses[0]' must be a counter"),
        ({"presses": [0] * 33}, "field 'presses' must be a list of up to 32 counters"),
        ({"buttons": 1 << 32}, "field 'buttons': 4294967296 is outside"),
        ({"extra": 1}, "unknown field 'extra'"),
        ({"batch": []}, "field 'batch' must be an object"),
    ],
)
def test_bad_fields_are_named(change: dict[str, object], error: str) -> None:
    obj = good()
    obj.update(change)
    with pytest.raises(ProtocolError) as exc:
        parse_input(json.loads(json.dumps(obj)) if "t" not in change else obj)
    assert error in str(exc.value)


@pytest.mark.parametrize(
    ("change", "error"),
    [
        ({"reports": [[1]]}, "batch: field 'reports[0]' must be [dx, dy]"),
        ({"reports": [[1, True]]}, "batch: field 'reports[0]' must be [dx, dy]"),
        ({"reports": [[70000, 0]]}, "batch: field 'reports[0]' must be [dx, dy]"),
        ({"lost": 1}, "batch: field 'lost' must be true or false"),
        ({"pressed": -1}, "batch: field 'pressed': -1 is outside"),
        ({"t_read": "x"}, "batch: field 't_read' must be a finite number"),
        ({"nope": 0}, "batch: unknown field 'nope'"),
    ],
)
def test_bad_batch_fields_are_named(change: dict[str, object], error: str) -> None:
    obj = good()
    batch = obj["batch"]
    assert isinstance(batch, dict)
    batch.update(change)
    with pytest.raises(ProtocolError) as exc:
        parse_input(obj)
    assert error in str(exc.value)


def test_payloads_that_are_not_messages() -> None:
    with pytest.raises(ProtocolError, match="not JSON"):
        decode_json(b"{nope")
    with pytest.raises(ProtocolError, match="larger than"):
        decode_json(b" " * (MAX_PAYLOAD + 1))
    with pytest.raises(ProtocolError, match="must be a JSON object, got \\[1\\]"):
        parse_input([1])


def test_keys() -> None:
    assert rig_of("site/mast1/telemetry", "telemetry") == "site/mast1"
    assert rig_of("site/mast1/ctl", "ctl") == "site/mast1"
    assert has_wildcard("site/*") and has_wildcard("**") and not has_wildcard("site/a*b")
