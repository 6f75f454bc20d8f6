"""The daemon loop of two trees (this one and another checkout, e.g. an older commit in a worktree), in
alternating runs: the A round of each tree's own ``bench/bench_daemon.py`` (our bus, 200 Hz, the simulator
with wire timing), with the loop thread's CPU and the trackball reader's apart.

    git worktree add /tmp/before <commit>   # and `uv sync` there
    uv run python bench/compare_trees.py /tmp/before . [--pairs 2] [--rounds 2] [--seconds 5] [--fake]

``--fake``: instead, the CPU of a tick on the fake clock (``tests/daemon/conftest.make_rig``: the fake
bus, a trackball's 125 Hz reports through the fake HID backend, 20 s of the loop per round): the Python
of a step alone, without the wake-ups and the wire.

Each run is a fresh process of that tree's interpreter (``TREE/.venv/bin/python``) importing that tree's
``bridge``; the figures are per round, then the medians per tree and their ratio (second / first).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ONE_TREE = r"""
import json, subprocess, sys, tempfile
from pathlib import Path
sys.path.insert(0, "bench")
import bench_daemon as bd
from bridge.config import Config
tmp = Path(tempfile.mkdtemp()); link = tmp / "dxl0"
sim = subprocess.Popen([bd.FSIM, "dxl", "--ids", "1,2", "--baud", "1000000", "--link", str(link),
                        "--wire-timing"], stdout=subprocess.PIPE, text=True)
assert sim.stdout.readline().startswith("ready ")
cfg = Config().with_overrides(port=str(link))
made = []
class Counted(bd.ThreadCpu):
    def __init__(self):
        super().__init__()
        made.append(self)
bd.ThreadCpu = Counted
try:
    bd.one_round("A", cfg, 1.0, 125.0)  # warm-up
    for _ in range(int(sys.argv[1])):
        r = bd.one_round("A", cfg, float(sys.argv[2]), 125.0)
        reader = sum(made[-1].totals.values()) / float(sys.argv[2])
        print(json.dumps({"loop": r["cpu"] - reader, "reader": reader, "p50": r["lat_p50"],
                          "p99": r["lat_p99"], "rate": r["rate"]}), flush=True)
finally:
    sim.terminate()
    sim.wait()
"""


ONE_FAKE = r"""
import json, sys, time
sys.path.insert(0, ".")
from tests.daemon.conftest import make_rig, slim
for _ in range(int(sys.argv[1])):
    rig = make_rig()
    t0 = rig.clock.monotonic()
    for i in range(20 * 125):
        rig.backend.schedule(rig.path, t0 + 0.001 + i / 125.0, slim(dx=3, dy=-2))
    c0 = time.process_time()
    s = rig.daemon.run(20.0)
    us = (time.process_time() - c0) / s["ticks"] * 1e6
    print(json.dumps({"tick_us": us}), flush=True)
"""


def run_tree(tree: Path, rounds: int, seconds: float, fake: bool = False) -> list[dict[str, float]]:
    out = subprocess.run(
        [
            str(tree / ".venv" / "bin" / "python"),
            "-c",
            ONE_FAKE if fake else ONE_TREE,
            str(rounds),
            str(seconds),
        ],
        cwd=tree,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs=2, type=Path)
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--fake", action="store_true", help="the CPU of a tick on the fake clock instead")
    args = ap.parse_args()
    if args.fake:
        return fake_ticks(args.trees, args.pairs, args.rounds)
    got: dict[int, list[dict[str, float]]] = {0: [], 1: []}
    print(f"{'tree':40s} {'ticks/s':>8} {'loop CPU %':>10} {'reader %':>9} {'p50 ms':>7} {'p99 ms':>7}")
    for _ in range(args.pairs):
        for k, tree in enumerate(args.trees):
            for r in run_tree(tree.resolve(), args.rounds, args.seconds):
                got[k].append(r)
                print(
                    f"{tree!s:40s} {r['rate']:8.1f} {100 * r['loop']:10.2f} {100 * r['reader']:9.2f} "
                    f"{r['p50']:7.3f} {r['p99']:7.3f}"
                )
    med = [{f: statistics.median(x[f] for x in got[k]) for f in got[k][0]} for k in (0, 1)]
    for k, tree in enumerate(args.trees):
        m = med[k]
        print(
            f"median {tree}: loop {100 * m['loop']:.2f} %, reader {100 * m['reader']:.2f} %, "
            f"p50 {m['p50']:.3f} ms, p99 {m['p99']:.3f} ms"
        )
    print(
        f"second / first: loop CPU {med[1]['loop'] / med[0]['loop']:.2f}x, "
        f"p99 {med[1]['p99'] / med[0]['p99']:.2f}x"
    )
    return 0


def fake_ticks(trees: list[Path], pairs: int, rounds: int) -> int:
    got: dict[int, list[float]] = {0: [], 1: []}
    for _ in range(pairs):
        for k, tree in enumerate(trees):
            us = [r["tick_us"] for r in run_tree(tree.resolve(), rounds, 0.0, fake=True)]
            got[k].extend(us)
            print(f"{tree!s:40s} CPU a tick (us): {' '.join(f'{u:.1f}' for u in us)}")
    med = [statistics.median(got[k]) for k in (0, 1)]
    for k, tree in enumerate(trees):
        print(f"median {tree}: {med[k]:.1f} us a tick [{min(got[k]):.1f}, {max(got[k]):.1f}]")
    print(f"second / first: {med[1] / med[0]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
