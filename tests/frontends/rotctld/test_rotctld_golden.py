"""The answers are hamlib's, byte for byte: every session recorded from hamlib 4.5.4's real rotctld
(``rotctld -m 1``, the dummy rotator; tests/frontends/rotctld/record_golden.py wrote
tests/data/rotctld-golden.json) is answered identically by the reader and the formatter, given the
dummy's numbers (az -180..450, el 0..90, model 1, info "Dummy rotator", at az 0 el 0)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from bridge.frontends.rotctld.protocol import CommandReader, DumpState, Quit, Request, answer_dump_state
from bridge.frontends.rotctld.rotator import RotatorRig, handle
from bridge.frontends.steering import Limits, Pose

GOLDEN = json.loads((Path(__file__).resolve().parents[2] / "data" / "rotctld-golden.json").read_text())
DUMMY = RotatorRig(Limits.from_degrees((-180.0, 180.0), (0.0, 90.0)), info="Dummy rotator")
DUMMY_STATE = DumpState(min_el=0.0, max_el=90.0, min_az=-180.0, max_az=450.0, model=1)
AT_ZERO = Pose(0.0, 0.0, 0.0, 0.0)


def serve(sent: bytes) -> bytes:
    reader = CommandReader()
    out = b""
    for event in reader.feed(sent):
        if isinstance(event, Quit):
            break
        assert isinstance(event, Request)
        if event.name == "dump_state":
            out += answer_dump_state(event, DUMMY_STATE)
        else:
            out += handle(event, DUMMY, AT_ZERO).reply()
    return out


def test_the_golden_data_is_hamlibs() -> None:
    assert GOLDEN["source"].startswith("rotctl(d), Hamlib 4.5.4")
    assert len(GOLDEN["vectors"]) == 47


@pytest.mark.parametrize("vector", GOLDEN["vectors"], ids=lambda v: repr(v["sent"]))
def test_answered_as_rotctld_answers(vector: dict[str, str]) -> None:
    assert serve(vector["sent"].encode("latin-1")) == vector["answer"].encode("latin-1")


@pytest.mark.parametrize("split", [1, 2, 3, 5])
def test_answered_the_same_however_the_bytes_arrive(split: int) -> None:
    for vector in GOLDEN["vectors"]:
        sent = vector["sent"].encode("latin-1")
        reader = CommandReader()
        events = []
        for k in range(0, len(sent), split):
            events += reader.feed(sent[k : k + split])
        assert events == CommandReader().feed(sent), vector


def test_the_dummys_rig_is_what_the_golden_data_says() -> None:
    assert math.degrees(DUMMY.limits.tilt_max) == 90.0
