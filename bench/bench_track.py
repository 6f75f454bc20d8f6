"""What a look and a track cost, and where (docs/look-at.md, "Costs").

    uv run python bench/bench_track.py

- **On the loop, per tick**: a running track's tick (``TrackRun.__call__``: locate the sample, interpolate
  the planned joints, one ``Goto``) against a replay's tick (``ReplayRun.__call__`` on a slerp tour) as the
  baseline, alternately (A B A B ...) over many rounds after a warm-up: the median ratio and its range,
  and the absolute CPU time per call.
- **On the loop, per command**: the ``look`` handler (``plan_look``: about 10 us) against the ``goto``
  handler as the baseline.
- **In the preparer, per re-plan**: a ``track_plan`` job (the sky positions over the horizon and
  ``plan_track``) for a satellite (the ISS over 900 s at 1 s) and the sun (1800 s at 10 s), on three
  rigs: pan -170..170 with a 0..180 tilt (the flip), an extended -270..270 pan, and a +-256-turn pan;
  CPU time per job (``time.process_time``), the mean of several.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge.clock import FakeClock
from bridge.config import parse_config
from bridge.control.events import Present
from bridge.control.params import params_from_config
from bridge.control.step import initial_state, step
from bridge.daemon.commands import handlers
from bridge.daemon.commands.schema import Command
from bridge.daemon.prepare.jobs import run_job
from bridge.daemon.replay import ReplayRun
from bridge.daemon.track import TrackRun, TrackTarget
from bridge.keyframes import parse_csv
from bridge.pointing.poses import Pose
from bridge.pointing.tle import parse_tle
from bridge.tour import Tour

ISS = """ISS (ZARYA)
1 25544U 98067A   18135.61844383  .00002728  00000-0  48567-4 0  9998
2 25544  51.6402 181.0633 0004018  88.8954  22.2246 15.54059185113452
"""
OVERHEAD = datetime(2018, 5, 15, 17, 52, 33, tzinfo=UTC)
SITE = "[site]\nlat_deg = 50.9776\nlon_deg = 142.6865\n"


def rig(pan: tuple[float, float], tilt: tuple[float, float]) -> str:
    mode = "extended_position" if pan[1] - pan[0] > 360.0 else "position"
    return (
        f'[[joints]]\nname = "pan"\nid = 1\naxis = "pan"\nmin_deg = {pan[0]}\nmax_deg = {pan[1]}\n'
        f'mode = "{mode}"\n'
        f'[[joints]]\nname = "tilt"\nid = 2\naxis = "tilt"\nmin_deg = {tilt[0]}\nmax_deg = {tilt[1]}\n'
        f"zero_tick = 1024\n{SITE}"
    )


RIGS = {
    "pan -170..170, tilt 0..180": rig((-170.0, 170.0), (0.0, 180.0)),
    "pan -270..270, tilt 0..90": rig((-270.0, 270.0), (0.0, 90.0)),
    "pan +-92160 (256 turns), tilt 0..180": rig((-92160.0, 92160.0), (0.0, 180.0)),
}


def cpu_per_call(fn: Callable[[], object], n: int) -> float:
    t0 = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t0) / n


def ab(
    a: Callable[[], object], b: Callable[[], object], n: int, rounds: int
) -> tuple[float, float, float, float]:
    """A against B (the baseline), alternately: median ratio, min, max; and A's median CPU per call."""
    for _ in range(3):
        cpu_per_call(a, n)
        cpu_per_call(b, n)
    ratios, per_a = [], []
    for _ in range(rounds):
        ta = cpu_per_call(a, n)
        tb = cpu_per_call(b, n)
        ratios.append(ta / tb)
        per_a.append(ta)
    return statistics.median(ratios), min(ratios), max(ratios), statistics.median(per_a)


def main() -> int:
    cfg = parse_config(RIGS["pan -170..170, tilt 0..180"], "bench.toml")
    params = params_from_config(cfg)
    tle = parse_tle(ISS, "iss.txt")[0]

    # -- re-plan jobs (the preparer's) ------------------------------------------------------------------
    print("re-plan job (track_plan: sky positions + plan_track), CPU per job, mean of 5:")
    for label, text in RIGS.items():
        p = params_from_config(parse_config(text, "bench.toml"))
        for target in (TrackTarget(tle.name, tle=tle), TrackTarget("sun", body="sun")):
            payload = {
                "target": target,
                "site": p.site,
                "limits": p.pointing_limits,
                "motion": p.motion_limits,
                "north_pan": p.north_pan,
                "current": Pose(0.0, 0.0),
                "t0": 1000.0,
                "utc0": (OVERHEAD - timedelta(minutes=6)).timestamp(),
            }
            ok, plan = run_job("track_plan", payload)  # warm: the ephemeris loaded, SGP4 initialised
            assert ok, plan
            t0 = time.process_time()
            for _ in range(5):
                run_job("track_plan", payload)
            cpu = (time.process_time() - t0) / 5
            samples = len(plan.t)  # type: ignore[attr-defined]
            print(f"  {label:38s} {target.name:12s} {samples:4d} samples  {cpu * 1e3:6.1f} ms")

    # -- the loop's tick: a track against a replay ------------------------------------------------------
    clock = FakeClock(1000.0, utc_at_zero=(OVERHEAD - timedelta(minutes=6)).timestamp() - 1000.0)
    inbox: list[object] = []

    def submit(kind: str, payload: object, done: Callable[[bool, object], None]) -> object:
        ok, result = run_job(kind, payload)  # type: ignore[arg-type]
        done(ok, result)
        inbox.append(kind)
        return None

    run = TrackRun(TrackTarget(tle.name, tle=tle), params, submit=submit, clock=clock, replan_s=1e9)
    state = initial_state(params, 1000.0)
    state, _ = step(state, [Present((0.0, 0.0))], 1000.0, params)
    run(1000.0, state)  # the first plan (inline here)
    tour = Tour(
        parse_csv("t,pan_deg,tilt_deg\n" + "".join(f"{k},{k % 90},{k % 45}\n" for k in range(900)), "t.csv")
    )
    replay = ReplayRun(tour, params, approach_speed=1.0, arrival_timeout=1.0, tolerance=(0.0, 0.0, 0.0))
    replay.phase, replay._t0 = "play", 1000.0  # playing: the tour's 900 s from t = 1000
    ticks = [1000.0 + 0.005 * k for k in range(200 * 600)]
    it_a, it_b = iter(ticks * 100), iter(ticks * 100)

    def track_tick() -> object:
        return run(next(it_a), state)

    def replay_tick() -> object:
        return replay(next(it_b), state)

    ratio, lo, hi, per = ab(track_tick, replay_tick, 2000, 21)
    print(
        f"track tick vs replay tick (slerp tour): {ratio:.2f}x (min {lo:.2f}, max {hi:.2f}); "
        f"{per * 1e6:.2f} us per tick"
    )

    # -- the look handler against goto's ---------------------------------------------------------------
    class Loop:
        now = 1000.0
        params = params_from_config(parse_config(RIGS["pan -270..270, tilt 0..90"], "bench.toml"))
        state = step(initial_state(params, 0.0), [Present((1.0, 0.2))], 0.0, params)[0]
        bus_ok = True
        plan = None

        def emit(self, events: object) -> None: ...
        def stop_plan(self) -> bool:
            return False

        def faulted_names(self) -> str:
            return ""

    loop = Loop()
    look = Command(
        "look", {"az": math.radians(94.0), "el": math.radians(10.0), "range_m": math.inf, "speed": None}
    )
    goto = Command("goto", {}, ())
    ratio, lo, hi, per = ab(
        lambda: handlers.look(look, loop),  # type: ignore[arg-type]
        lambda: handlers.move(goto, loop),  # type: ignore[arg-type]
        2000,
        21,
    )
    print(
        f"look handler vs goto handler: {ratio:.1f}x (min {lo:.1f}, max {hi:.1f}); "
        f"{per * 1e6:.1f} us per look"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
