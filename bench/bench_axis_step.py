"""Benchmark: the control step on an axis device's batch against a trackball's, in the same run.

- ``trackball``: one step with a ``Motion`` of one report of counts (the arcball, level frame; the
  baseline), the drag in progress;
- ``trackball eye``: the same in the eye frame (the frame's cost: one rotation-vector split, two turns);
- ``game pad``: one step with a game pad's batch (a ``Motion`` with its buttons, then a ``Deflection``,
  the stick deflected: shaping, rates, the integration);
- ``game pad at rest``: the same with the stick centred (a DualShock 4 streams that every 4 ms);
- ``profiles``: the game pad's batch with two ``[[input.profiles]]`` matching it (``Params.for_device``).

Run alternately (A B C ...), ``--rounds`` rounds of ``--calls`` steps each after a warm-up; prints the
median per-step time with its min-max over rounds and the median of the per-round ratios to
``trackball``.

    uv run python bench/bench_axis_step.py [--rounds 31] [--calls 2000]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable

from bridge.config import Config, MappingConfig, parse_config
from bridge.control.events import Deflection, Event, InputDevice, Motion, Present
from bridge.control.params import Params, params_from_config
from bridge.control.step import State, initial_state, step

PROFILES = """
[[input.profiles]]
match = "usage:gamepad"
mapping = { rate_max_deg_s = 60.0 }
[[input.profiles]]
match = "054c:05c4"
mapping = { axis_expo = 0.5 }
"""


def stepper(p: Params, first: list[Event], each: Callable[[float], list[Event]]) -> Callable[[], object]:
    state: list[State] = [initial_state(p)]
    t = [0.0]
    s, _ = step(state[0], [Present((0.1, 0.05)), *first], 0.0, p)
    state[0] = s

    def one() -> object:
        t[0] += 0.005
        s, cmd = step(state[0], each(t[0]), t[0], p)
        if abs(s.target[0]) > 2.5:  # keep it away from the limits (and the drag inside the ball)
            s, _ = step(s, [Present((0.1, 0.05), restarted=True)], t[0], p)
        state[0] = s
        return cmd

    return one


def candidates() -> dict[str, Callable[[], object]]:
    level = params_from_config(Config())
    eye = params_from_config(dataclasses.replace(Config(), mapping=MappingConfig(frame="eye")))
    prof = params_from_config(parse_config(PROFILES, "bench.toml"))
    ds4 = InputDevice(0x054C, 0x05C4, 0x01, 0x05)
    counts = Motion(counts=((3, -2),))
    pad = [Motion(buttons=0)]

    def deflected(t: float) -> list[Event]:
        return [*pad, Deflection((0.7, -0.4, 0.0), t, t, True)]

    def at_rest(t: float) -> list[Event]:
        return [*pad, Deflection((0.004, -0.004, 0.0), t, t, True)]

    return {
        "trackball": stepper(level, [], lambda t: [counts]),
        "trackball eye": stepper(eye, [], lambda t: [counts]),
        "game pad": stepper(level, [], deflected),
        "game pad at rest": stepper(level, [], at_rest),
        "profiles": stepper(prof, [ds4], deflected),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=31)
    ap.add_argument("--calls", type=int, default=2000)
    args = ap.parse_args()
    cands = candidates()
    for f in cands.values():  # warm-up
        for _ in range(args.calls):
            f()
    per_call: dict[str, list[float]] = {k: [] for k in cands}
    for _ in range(args.rounds):
        for name, f in cands.items():
            t0 = time.perf_counter()
            for _ in range(args.calls):
                f()
            per_call[name].append((time.perf_counter() - t0) / args.calls * 1e6)
    base = per_call["trackball"]
    print(f"{args.rounds} rounds x {args.calls} steps; us per step: median (min-max); ratio to trackball")
    for name, times in per_call.items():
        ratios = [t / b for t, b in zip(times, base, strict=True)]
        print(
            f"  {name:<18} {statistics.median(times):7.2f} ({min(times):.2f}-{max(times):.2f})"
            f"  x{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})"
        )


if __name__ == "__main__":
    main()
