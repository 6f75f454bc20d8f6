"""Cost of the simulated servo's motion model: ``Motor.sample()`` and the register update around it.

Every figure is a ratio against a baseline measured in the same run: constructing a bare ``MotorState``
(the least any sample must do: one frozen dataclass with six fields). Candidate and baseline alternate
A B A B for ``--rounds`` rounds of ``--calls`` calls each, after a warm-up; the report is the median of
the per-round ratios with min-max, and the candidate's median time per call.

Cases:

1. ``Motor.sample()`` in the middle of a trapezoid (position mode, velocity-based profile);
2. ``Motor.sample()`` during a velocity-mode ramp;
3. ``Motor.sample()`` at rest after arrival (the common case between moves);
4. ``Servo.advance()``: watchdog check, sample and the packing of registers 120-143 (what the bus does
   for every servo on each incoming packet and on the server's 50 Hz advance).

    uv run python bench/bench_dxl_motor.py [--rounds 15] [--calls 20000]
"""

from __future__ import annotations

import argparse
import statistics
import timeit
from collections.abc import Callable
from dataclasses import dataclass

from firmware_sim.dxl.control_table import XL430_W250
from firmware_sim.dxl.motor import MotionSettings, Motor, MotorState
from firmware_sim.dxl.servo import Servo


@dataclass(frozen=True)
class Figure:
    name: str
    ratio: float
    ratio_min: float
    ratio_max: float
    per_call_us: float
    baseline_us: float


def measure(name: str, cand: Callable[[], object], rounds: int, calls: int) -> Figure:
    def base() -> object:
        return MotorState(1, 2, True, 3, 4, 5)

    for f in (cand, base, cand, base):  # warm-up
        timeit.timeit(f, number=calls // 4)
    ratios, c_times, b_times = [], [], []
    for _ in range(rounds):
        x = timeit.timeit(cand, number=calls) / calls
        y = timeit.timeit(base, number=calls) / calls
        ratios.append(x / y)
        c_times.append(x)
        b_times.append(y)
    return Figure(
        name,
        statistics.median(ratios),
        min(ratios),
        max(ratios),
        statistics.median(c_times) * 1e6,
        statistics.median(b_times) * 1e6,
    )


def cases() -> list[tuple[str, Callable[[], object]]]:
    pos = MotionSettings(3, False, False, 10, 100, 0, 0, 4095, 265, 10)
    trapezoid = Motor()
    trapezoid.set_torque(True, 0.0)
    trapezoid.command_position(4000, pos, 0.0)

    vel = MotionSettings(1, False, False, 5, 0, 0, 0, 4095, 265, 10)
    ramp = Motor()
    ramp.set_torque(True, 0.0)
    ramp.command_velocity(200, vel, 0.0)

    rest = Motor()
    rest.set_torque(True, 0.0)
    rest.command_position(3000, pos, 0.0)
    rest.sample(60.0, pos)

    servo = Servo(XL430_W250)
    servo.write(64, b"\x01", 0.0)
    servo.write(112, (100).to_bytes(4, "little"), 0.0)
    servo.write(108, (10).to_bytes(4, "little"), 0.0)
    servo.write(116, (4000).to_bytes(4, "little"), 0.0)

    return [
        ("Motor.sample, mid-trapezoid", lambda: trapezoid.sample(0.9, pos)),
        ("Motor.sample, velocity ramp", lambda: ramp.sample(0.05, vel)),
        ("Motor.sample, at rest", lambda: rest.sample(61.0, pos)),
        ("Servo.advance (sample + registers)", lambda: servo.advance(0.9)),
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--calls", type=int, default=20000)
    args = ap.parse_args(argv)
    print(f"baseline: MotorState(...) construction; {args.rounds} alternating rounds x {args.calls} calls")
    print(f"{'case':38} {'ratio':>6} {'min-max':>13} {'per call':>10} {'baseline':>9}")
    for name, fn in cases():
        f = measure(name, fn, args.rounds, args.calls)
        spread = f"{f.ratio_min:.2f}-{f.ratio_max:.2f}"
        print(f"{f.name:38} {f.ratio:6.2f} {spread:>13} {f.per_call_us:8.2f}us {f.baseline_us:7.3f}us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
