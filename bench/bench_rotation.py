"""Rotation benchmarks: our plain-float / numpy rotation core against scipy.spatial.transform.

Run from the repository root::

    uv run python bench/bench_rotation.py            # all sections (about 2-3 minutes)
    uv run python bench/bench_rotation.py --quick    # fewer rounds, for a smoke run
    uv run python bench/bench_rotation.py --accuracy # also the worst errors vs the mpmath reference

Sections (each a ratio measured in the same run: A B A B ... alternation after a warm-up, median of
the per-round ratios with min-max, CPU time beside wall time):

1. one control tick of scalar math: slerp + multiply + rotate a vector + pan/tilt of the forward vector,
   ours (tuples of floats) vs the same tick with scipy ``Rotation`` objects (target >= 20x);
2. batch slerp of 1e6 samples: one pair and many ``t`` vs scipy ``Slerp([0, 1], ...)`` (target >= 8x), and a
   64-key track (searchsorted + gather + batch slerp) vs scipy ``Slerp(times, ...)``;
3. ``bridge --help`` start-up: neither scipy nor matplotlib may be imported; time vs ``python -c pass``.

If ``OPENBLAS_CORETYPE`` is set, the script re-executes itself without it (and without
``OPENBLAS_L2_SIZE``) and says so; it slows numpy on these machines.
"""

from __future__ import annotations

import os
import sys

_OPENBLAS_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
if any(v in os.environ for v in _OPENBLAS_VARS) and "--keep-openblas-env" not in sys.argv:
    removed = {v: os.environ[v] for v in _OPENBLAS_VARS if v in os.environ}
    env = {k: v for k, v in os.environ.items() if k not in _OPENBLAS_VARS}
    env["BENCH_ROTATION_UNSET"] = ",".join(f"{k}={v}" for k, v in removed.items())
    os.execve(sys.executable, [sys.executable, *sys.argv], env)

import argparse
import math
import resource
import statistics
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from bridge.rotation.gimbal import pan_tilt_from_quat
from bridge.rotation.interpolation import slerp
from bridge.rotation.quaternion import Quat, angle_between, multiply, normalize, rotate

PAN_TILT_SOURCE = "bridge.rotation.gimbal.pan_tilt_from_quat"


ROOT = Path(__file__).resolve().parent.parent


# --------------------------------------------------------------------------------------------------
# measurement


def _cpu() -> float:
    return time.process_time()


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def alternate(
    a: Callable[[], object],
    b: Callable[[], object],
    rounds: int,
    warmup: int = 2,
    cpu: Callable[[], float] = _cpu,
) -> dict[str, list[float]]:
    """Run a, b, a, b, ... ``rounds`` times after ``warmup`` pairs; wall and CPU seconds per run."""
    out: dict[str, list[float]] = {"a_wall": [], "b_wall": [], "a_cpu": [], "b_cpu": []}
    for i in range(warmup + rounds):
        for name, f in (("a", a), ("b", b)) if i % 2 == 0 else (("b", b), ("a", a)):
            c0 = cpu()
            t0 = time.perf_counter()
            f()
            t1 = time.perf_counter()
            c1 = cpu()
            if i >= warmup:
                out[f"{name}_wall"].append(t1 - t0)
                out[f"{name}_cpu"].append(c1 - c0)
    return out


def ratio_line(res: dict[str, list[float]], kind: str) -> str:
    ratios = [b / a for a, b in zip(res[f"a_{kind}"], res[f"b_{kind}"], strict=True) if a > 0]
    if not ratios:
        return "n/a"
    return f"{statistics.median(ratios):6.1f}x (min {min(ratios):.1f}, max {max(ratios):.1f})"


def report(
    title: str,
    res: dict[str, list[float]],
    per: int,
    unit: str,
    scale: float,
    a: str,
    b: str,
    ratio: str = "speed-up (b / a)",
) -> None:
    def med(key: str) -> float:
        return statistics.median(res[key]) / per * scale

    print(f"\n{title}")
    print(f"  a: {a:<46} wall {med('a_wall'):9.3f} {unit}   cpu {med('a_cpu'):9.3f} {unit}")
    print(f"  b: {b:<46} wall {med('b_wall'):9.3f} {unit}   cpu {med('b_cpu'):9.3f} {unit}")
    print(f"  {ratio} wall: {ratio_line(res, 'wall')}")
    print(f"  {ratio} cpu:  {ratio_line(res, 'cpu')}")


# --------------------------------------------------------------------------------------------------
# 1. one control tick


def _random_quats(rng: np.random.Generator, n: int) -> list[Quat]:
    out = []
    for _ in range(n):
        q = normalize(tuple(float(x) for x in rng.normal(size=4)))
        out.append(q)
    return out


def bench_tick(rounds: int) -> None:
    rng = np.random.default_rng(1)
    n = 500
    cmd = _random_quats(rng, n)
    tgt = _random_quats(rng, n)
    drag = _random_quats(rng, n)
    vec = [tuple(float(x) for x in rng.normal(size=3)) for _ in range(n)]
    alpha = 0.05
    r_cmd = [Rotation.from_quat(q, scalar_first=True) for q in cmd]
    r_tgt = [Rotation.from_quat(q, scalar_first=True) for q in tgt]
    r_drag = [Rotation.from_quat(q, scalar_first=True) for q in drag]
    v_np = [np.array(v) for v in vec]
    fwd = np.array([1.0, 0.0, 0.0])
    sink: list[object] = []

    def ours() -> None:
        for i in range(n):
            q = slerp(cmd[i], tgt[i], alpha)
            q = multiply(drag[i], q)
            v = rotate(q, vec[i])
            pan, tilt = pan_tilt_from_quat(q)
        sink.append((v, pan, tilt))

    def scipy_tick() -> None:
        for i in range(n):
            r0 = r_cmd[i]
            r = r0 * (r0.inv() * r_tgt[i]) ** alpha  # scipy's own slerp step (Rotation.__pow__, short way)
            r = r_drag[i] * r
            v = r.apply(v_np[i])
            d = r.apply(fwd)
            pan = math.atan2(d[1], d[0])
            tilt = math.atan2(d[2], math.hypot(d[0], d[1]))
        sink.append((v, pan, tilt))

    # both compute the same tick (check once)
    q = multiply(drag[0], slerp(cmd[0], tgt[0], alpha))
    r = r_drag[0] * (r_cmd[0] * (r_cmd[0].inv() * r_tgt[0]) ** alpha)
    err = float(np.max(np.abs(np.array(rotate(q, vec[0])) - r.apply(v_np[0]))))
    res = alternate(ours, scipy_tick, rounds)
    report(
        f"1. control tick (slerp + multiply + rotate + pan/tilt), {n} ticks per run, {rounds} rounds",
        res,
        n,
        "us/tick",
        1e6,
        "ours (plain floats)",
        "scipy Rotation objects (prebuilt)",
    )
    print(f"  pan/tilt: {PAN_TILT_SOURCE}; same rotated vector to {err:.1e}")


# --------------------------------------------------------------------------------------------------
# 2. batch slerp


def bench_batch(rounds: int, n: int) -> None:
    rng = np.random.default_rng(2)
    q0 = np.array(normalize(tuple(float(x) for x in rng.normal(size=4))))
    q1 = np.array(normalize(tuple(float(x) for x in rng.normal(size=4))))
    T = rng.random(n)
    pair = Rotation.from_quat(np.stack((q0, q1)), scalar_first=True)

    def ours() -> object:
        return slerp(q0, q1, T)

    def theirs() -> Rotation:
        return Slerp([0.0, 1.0], pair)(T)

    ref = theirs().as_quat(scalar_first=True)
    mine = ours()
    assert isinstance(mine, np.ndarray)
    worst = float(np.max(angle_between(mine, ref)))
    res = alternate(ours, theirs, rounds)
    report(
        f"2a. batch slerp, one pair, {n:.0e} samples, {rounds} rounds",
        res,
        n,
        "ns/sample",
        1e9,
        "ours slerp(q0 (4,), q1 (4,), t (n,))",
        "scipy Slerp([0, 1], r)(t) -> Rotation",
    )
    print(f"  largest angle between the two results: {worst:.1e} rad")

    keys = make_track(rng, 64)
    times = np.sort(rng.random(64)) * 10.0
    times[0] = 0.0
    ts = rng.random(n) * times[-1]
    track = Rotation.from_quat(keys, scalar_first=True)
    slerp_track = Slerp(times, track)

    def ours_track() -> object:
        i = np.clip(np.searchsorted(times, ts, side="right") - 1, 0, len(times) - 2)
        h = (ts - times[i]) / (times[i + 1] - times[i])
        return slerp(keys[i], keys[i + 1], h)

    def theirs_track() -> object:
        return slerp_track(ts)

    res = alternate(ours_track, theirs_track, rounds)
    report(
        f"2b. keyframe track, 64 keys, {n:.0e} random samples, {rounds} rounds",
        res,
        n,
        "ns/sample",
        1e9,
        "ours searchsorted + gather + slerp",
        "scipy Slerp(times, r)(t) -> Rotation",
    )

    grid = np.linspace(0.0, times[-1], n)  # a replay grid: sorted sample times
    bounds = np.searchsorted(grid, times, side="left")
    bounds[-1] = n

    def ours_segments() -> object:
        out = np.empty((n, 4))
        for k in range(len(times) - 1):
            lo, hi = bounds[k], bounds[k + 1]
            if hi > lo:
                h = (grid[lo:hi] - times[k]) / (times[k + 1] - times[k])
                out[lo:hi] = slerp(keys[k], keys[k + 1], h)
        return out

    def theirs_grid() -> object:
        return slerp_track(grid)

    seg = ours_segments()
    assert isinstance(seg, np.ndarray)
    worst = float(np.max(angle_between(seg, slerp_track(grid).as_quat(scalar_first=True))))
    res = alternate(ours_segments, theirs_grid, rounds)
    report(
        f"2c. keyframe track, 64 keys, {n:.0e} sorted samples (replay grid), {rounds} rounds",
        res,
        n,
        "ns/sample",
        1e9,
        "ours one slerp(key_k, key_k+1, h) per segment",
        "scipy Slerp(times, r)(t) -> Rotation",
    )
    print(f"  largest angle between the two results: {worst:.1e} rad")


def make_track(rng: np.random.Generator, n: int) -> np.ndarray:
    from bridge.rotation.interpolation import make_continuous

    return make_continuous(normalize(rng.normal(size=(n, 4))))


# --------------------------------------------------------------------------------------------------
# 3. start-up


def bench_startup(rounds: int) -> None:
    exe = Path(sys.executable)
    script = exe.parent / "bridge"
    cmd = [str(script), "--help"] if script.exists() else [sys.executable, "-m", "bridge", "--help"]
    probe = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "bridge", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    modules = {line.rsplit("|", 1)[-1].strip() for line in probe.stderr.splitlines() if "|" in line}
    heavy = sorted(m for m in modules if m.split(".")[0] in ("scipy", "matplotlib"))
    has_numpy = any(m.split(".")[0] == "numpy" for m in modules)

    def run(argv: list[str]) -> Callable[[], None]:
        def f() -> None:
            subprocess.run(argv, capture_output=True, check=True)

        return f

    res = alternate(run([sys.executable, "-c", "pass"]), run(cmd), rounds, cpu=_children_cpu)
    report(
        f"3. start-up, {rounds} rounds",
        res,
        1,
        "ms",
        1e3,
        "python -c pass",
        " ".join(Path(c).name if i == 0 else c for i, c in enumerate(cmd)),
        ratio="cost ratio (b / a)",
    )
    print(f"  modules imported by `bridge --help`: {len(modules)}; numpy among them: {has_numpy}")
    print(f"  scipy / matplotlib imported: {heavy if heavy else 'none'}")
    if heavy:
        raise SystemExit("FAIL: bridge --help imports " + ", ".join(heavy))


# --------------------------------------------------------------------------------------------------
# accuracy summary (optional)


def accuracy_summary() -> None:
    import importlib.util

    path = ROOT / "tests" / "rotation" / "test_accuracy.py"
    spec = importlib.util.spec_from_file_location("rotation_accuracy_reference", path)
    assert spec is not None and spec.loader is not None
    ref = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ref)
    from bridge.rotation.interpolation import rotate_towards
    from bridge.rotation.quaternion import canonical, inverse, power

    groups: dict[str, dict[str, float]] = {}
    err = ref.err  # rotation angle to the unrounded reference, computed in mpmath

    def note(group: str, kind: str, e: float) -> None:
        g = groups.setdefault(group, {})
        g[kind] = max(g.get(kind, 0.0), e)

    inside = [t for t in ref.TS if 0.0 <= t <= 1.0]
    outside = [t for t in ref.TS if not 0.0 <= t <= 1.0]
    for _name, q0, q1 in ref.PAIRS:
        for ts, label in ((inside, "t in [0,1]"), (outside, "t outside")):
            for t in ts:
                expect = ref.mp_slerp(q0, q1, t)
                note(label, "slerp scalar", err(slerp(q0, q1, t), expect))
                pair = slerp(np.array(q0), np.array(q1), np.array([t]))[0]
                note(label, "slerp batch pair", err(pair.tolist(), expect))
                many = slerp(np.array([q0, q0]), np.array([q1, q1]), np.array([t, t]))[0]
                note(label, "slerp batch many", err(many.tolist(), expect))
                r = canonical(multiply(q1, inverse(q0)))
                note(label, "power", err(power(r, t), ref.mp_power(r, t)))
        for m in ref._max_angles(q0, q1):
            expect = ref.mp_rotate_towards(q0, q1, m)
            note("rotate_towards", "scalar", err(rotate_towards(q0, q1, m), expect))
            b = rotate_towards(np.array([q0]), np.array([q1]), np.array([m]))[0]
            note("rotate_towards", "batch", err(b.tolist(), expect))
    print(f"\naccuracy vs the mpmath reference ({len(ref.PAIRS)} pairs, angles 1e-12 .. pi; rad)")
    for group, kinds in groups.items():
        print(f"  {group:<16} " + "  ".join(f"{k}: {v:.1e}" for k, v in kinds.items()))


# --------------------------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("--quick", action="store_true", help="fewer rounds (smoke run)")
    p.add_argument("--accuracy", action="store_true", help="also print the worst errors vs mpmath")
    p.add_argument("--keep-openblas-env", action="store_true", help="do not unset OPENBLAS_CORETYPE")
    args = p.parse_args(argv)
    unset = os.environ.get("BENCH_ROTATION_UNSET")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, cores {os.cpu_count()}")
    if unset:
        print(f"note: unset for this command: {unset}")
    tick_rounds, batch_rounds, n, start_rounds = (5, 3, 200_000, 5) if args.quick else (30, 15, 1_000_000, 20)
    bench_tick(tick_rounds)
    bench_batch(batch_rounds, n)
    bench_startup(start_rounds)
    if args.accuracy:
        accuracy_summary()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
