"""The per-operator tracker (pure): remote messages -> the events the local trackball would have given.

In sequence the events are exactly those of the batch; a duplicate or a message overtaken by a later one
is ignored; after a gap no count and no click is lost; a silent operator loses its input once.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

from hypothesis import given
from hypothesis import strategies as st

from bridge.control.events import Event, InputLost, InputResumed, Motion
from bridge.frontends.remote.protocol import InputEncoder, InputMessage, parse_input
from bridge.frontends.remote.tracker import OperatorTracker, held_before, input_time

Batch = list[Event]


def motion(
    *counts: tuple[int, int], buttons: int = 0, pressed: int = 0, released: int = 0, wheel: int = 0
) -> Motion:
    return Motion(counts=tuple(counts), wheel=wheel, buttons=buttons, pressed=pressed, released=released)


def encode(batches: Sequence[Batch | None], *, session: str = "s1") -> list[InputMessage]:
    """Messages for ``batches`` (``None``: a heartbeat), passed through JSON as the network does."""
    enc = InputEncoder("alice", session, boot="b")
    out = []
    for i, b in enumerate(batches):
        t = 100.0 + 0.01 * i
        m = enc.heartbeat(t) if b is None else enc.batch(b, t, t)
        out.append(parse_input(json.loads(m.encode())))
    return out


def feed(tracker: OperatorTracker, msgs: Sequence[InputMessage], t0: float = 0.0) -> list[Event]:
    out: list[Event] = []
    for i, m in enumerate(msgs):
        evs = tracker.receive(m, t0 + 0.01 * i)
        if evs:
            out.extend(evs)
    return out


BATCHES: list[Batch | None] = [
    [motion((5, -3), (7, -1))],
    None,
    [motion((1, 0), buttons=1, pressed=1)],
    [motion((10, 10), (0, 2), buttons=1)],
    [motion(buttons=0, pressed=2, released=3)],  # button 2 clicked, button 1 released, in one batch
    None,
    [motion((-4, 4), wheel=1)],
    [motion(buttons=0, released=0), InputLost()],
    [InputResumed()],
    [motion((2, 2))],
]


def test_in_sequence_the_events_are_the_batches_events() -> None:
    tr = OperatorTracker(timeout=0.5)
    got = feed(tr, encode(BATCHES))
    want: list[Event] = [InputResumed()]  # the first contact: the operator's input is there
    for b in BATCHES:
        if b is not None:
            want.extend(b)
    assert got == want
    assert tr.stats.applied == 10 and tr.stats.gaps == 0 and tr.stats.stale == 0


def test_duplicates_and_overtaken_messages_are_ignored() -> None:
    msgs = encode(BATCHES)
    tr = OperatorTracker(timeout=0.5)
    order = [0, 1, 1, 2, 4, 3, 5, 5, 6, 7, 8, 9, 9, 0]  # a duplicate, a swap (3 arrives after 4), repeats
    out: list[Event] = []
    results = []
    for k, i in enumerate(order):
        evs = tr.receive(msgs[i], 0.01 * k)
        results.append(evs is None)
        out.extend(evs or [])
    assert results == [
        False,
        False,
        True,
        False,
        False,
        True,
        False,
        True,
        False,
        False,
        False,
        False,
        True,
        True,
    ]
    assert tr.stats.stale == 5 and tr.stats.gaps == 1 and tr.stats.missed == 1
    assert counts_of(out) == counts_of(flat(BATCHES))
    assert presses_of(out) == presses_of(flat(BATCHES))


def flat(batches: Sequence[Batch | None]) -> list[Event]:
    return [e for b in batches if b is not None for e in b]


def counts_of(events: Sequence[Event]) -> tuple[int, int, int]:
    ms = [e for e in events if isinstance(e, Motion)]
    return (
        sum(c[0] for m in ms for c in m.counts),
        sum(c[1] for m in ms for c in m.counts),
        sum(m.wheel for m in ms),
    )


def presses_of(events: Sequence[Event]) -> tuple[list[int], list[int]]:
    ms = [e for e in events if isinstance(e, Motion)]
    return (
        [sum(m.pressed >> i & 1 for m in ms) for i in range(4)],
        [sum(m.released >> i & 1 for m in ms) for i in range(4)],
    )


def test_a_gap_gives_the_missing_counts_as_one_report_and_each_click() -> None:
    batches: list[Batch | None] = [
        [motion((5, 5))],
        [motion((3, 0), buttons=2, pressed=2)],  # lost: button 2 down
        [motion((4, 0), buttons=0, released=2)],  # lost: button 2 up
        [motion((0, 0), buttons=2, pressed=2)],  # lost: down again
        [motion((1, 1), buttons=0, released=2)],  # received: up
    ]
    msgs = encode(batches)
    tr = OperatorTracker(timeout=0.5)
    out = feed(tr, [msgs[0], msgs[4]])
    assert out == [
        InputResumed(),
        motion((5, 5)),
        motion((7, 0), buttons=2, pressed=2, released=2),  # before the last batch, button 2 was down
        motion(buttons=2, pressed=2),
        motion((1, 1), buttons=0, released=2),
    ]
    assert tr.stats.gaps == 1 and tr.stats.missed == 3


def test_a_late_join_applies_from_its_own_batch_on() -> None:
    msgs = encode([[motion((100, 0))], [motion((200, 0), buttons=1, pressed=1)], [motion((3, 0), buttons=1)]])
    tr = OperatorTracker(timeout=0.5)
    assert feed(tr, msgs[1:]) == [
        InputResumed(),
        motion((200, 0), buttons=1, pressed=1),
        motion((3, 0), buttons=1),
    ]


def test_a_new_session_restarts_the_tracking() -> None:
    tr = OperatorTracker(timeout=0.5)
    feed(tr, encode([[motion((100, 0))], [motion((5, 0))]], session="old"))
    new = encode([[motion((1, 0))], [motion((2, 0))]], session="new")
    assert feed(tr, new) == [motion((1, 0)), motion((2, 0))]
    assert tr.stats.sessions == 2


def test_silence_loses_the_input_once_and_the_next_message_resumes_it() -> None:
    msgs = encode([None, None, [motion((1, 0))]])
    tr = OperatorTracker(timeout=0.5)
    assert tr.receive(msgs[0], 10.0) == [InputResumed()]
    assert tr.deadline() == 10.5
    assert tr.check(10.4999) == []
    assert tr.check(10.5) == [InputLost()]
    assert tr.check(11.0) == [] and tr.deadline() is None
    assert tr.receive(msgs[1], 12.0) == [InputResumed()]
    assert tr.receive(msgs[2], 12.1) == [motion((1, 0))]
    assert tr.deadline() == 12.6 and tr.stats.timeouts == 1


def test_the_operators_own_trackball_loss_and_a_gap_over_it() -> None:
    msgs = encode([[motion((1, 0))], [motion(buttons=0), InputLost()], None, [InputResumed()], None])
    tr = OperatorTracker(timeout=0.5)
    assert feed(tr, msgs[:3]) == [InputResumed(), motion((1, 0)), motion(), InputLost()]
    assert tr.check(10.0) == []  # already lost: a timeout adds nothing
    tr2 = OperatorTracker(timeout=0.5)
    # the loss and the return both fell into a gap: the state is what the later message says
    assert feed(tr2, [msgs[0], msgs[4]]) == [InputResumed(), motion((1, 0))]
    tr3 = OperatorTracker(timeout=0.5)
    # the loss arrived, the return was missed: the heartbeat after it resumes
    assert feed(tr3, [msgs[0], msgs[1], msgs[4]]) == [
        InputResumed(),
        motion((1, 0)),
        motion(),
        InputLost(),
        InputResumed(),
    ]


def test_held_before() -> None:
    enc = InputEncoder("a", "s")
    m = enc.batch([motion(buttons=0b0110, pressed=0b0011, released=0b1001)], None, 0.0)
    # bit 0: pressed and released, up after -> up before; bit 1: pressed only -> up before;
    # bit 2: neither, down -> down; bit 3: released only -> down before
    assert held_before(m) == 0b1100


def test_input_time_uses_the_operators_clock_only_on_the_same_boot() -> None:
    enc = InputEncoder("a", "s", boot="B")
    m = enc.batch([motion((1, 1))], 5.0, 5.001)
    assert input_time(m, 5.002, "B") == 5.0
    assert input_time(m, 5.002, "other") == 5.002
    assert input_time(m, 4.0, "B") == 4.0  # a read time in the future is not believed
    assert input_time(enc.heartbeat(6.0), 6.1, "B") is None


clicks = st.lists(
    st.tuples(
        st.lists(st.tuples(st.integers(-50, 50), st.integers(-50, 50)), min_size=1, max_size=4),
        st.integers(0, 3),  # buttons after the batch
        st.integers(-1, 1),  # wheel
    ),
    min_size=1,
    max_size=30,
)


@given(clicks, st.data())
def test_no_motion_and_no_click_is_lost_whatever_is_dropped_duplicated_or_reordered(
    spec: list[tuple[list[tuple[int, int]], int, int]], data: st.DataObject
) -> None:
    batches: list[Batch | None] = []
    state = 0
    for counts, after, wheel in spec:
        changed = after ^ state
        batches.append([Motion(tuple(counts), wheel, 0, after, changed & after, changed & state)])
        state = after
    msgs = encode(batches)
    # the network: any messages between the session's first and the last one dropped, some duplicated,
    # all reordered (the first one must arrive first: a session joined later starts from where it is)
    keep = [m for m in msgs[1:-1] if data.draw(st.booleans())]
    dups = [m for m in keep if data.draw(st.integers(0, 4)) == 0]
    arrived = [msgs[0], *data.draw(st.permutations(keep + dups))] + ([msgs[-1]] if len(msgs) > 1 else [])
    tr = OperatorTracker(timeout=0.5)
    out = feed(tr, arrived)
    assert counts_of(out) == counts_of(flat(batches))
    want_p, want_r = presses_of(flat(batches))
    got_p, got_r = presses_of(out)
    assert got_p == want_p and got_r == want_r
    assert [m.buttons for m in out if isinstance(m, Motion)][-1] == state
