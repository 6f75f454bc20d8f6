"""Benchmark of the daemon loop: input-to-wire latency and CPU at the control rate, on the simulators.

The real daemon loop (``bridge.daemon.loop.Daemon``, 200 Hz) steers two XL430-W250 on ``firmware-sim dxl``
(a separate process, 1 Mbit/s, Return Delay Time 0, wire timing on unless ``--no-wire-timing``) from a
trackball: the in-process fake hidraw device, fed by a thread at ``--report-hz`` (a mouse reports at 125
Hz; 1000 Hz gaming balls exist), read through the real ``HidrawSource`` on its reader thread. Two buses
in alternating rounds (A B A B), each for ``--seconds``:

- A: our bus (``bridge.servo.bus.DxlBus``: the select()-waiting port handler, prepared Sync Write and
  Fast Sync Read);
- B: the same loop on the stock SDK (``PortHandler`` + ``GroupSyncWrite`` + ``GroupSyncRead.fastSyncRead``),
  the baseline users start from.

Figures per round: ticks/s, CPU of the daemon's threads as a share of one core (``time.thread_time`` of the
loop and reader threads; the device thread and the simulator are not counted), input-to-wire latency
(the source read the report -> its goal written: the daemon's own figure) and device-to-wire latency (the
fake device queued the report -> its goal written), p50/p99/max. Medians over the rounds, and the
per-round ratios B/A.

    uv run python bench/bench_daemon.py [--seconds 5] [--rounds 4] [--report-hz 125] [--no-wire-timing]
    uv run python bench/bench_daemon.py --loaded [--load 2] [--priority 50]   # the loaded case (issue 21)

``--loaded``: the machine loaded the way a busy gimbal computer is: ``--load`` busy loops (``python3 -c
'while 1: pass'``, one per core by default) run beside it, ``firmware-sim dxl`` runs at SCHED_FIFO 60
(standing in for hardware, which no other work slows down), and the rounds alternate our bus plain (P)
and under ``--realtime`` (R: SCHED_FIFO ``--priority`` for the loop and the reader, memory locked, the
collector between ticks: ``bridge.daemon.realtime``), with the per-round ratios P/R. Needs root (or
CAP_SYS_NICE) for the FIFO parts; without, it says so and the R rounds are plain.

Where OPENBLAS_CORETYPE is set, this script re-runs itself once without it (it slows numpy's import).
"""

from __future__ import annotations

import os
import sys

if os.environ.get("OPENBLAS_CORETYPE"):
    env = dict(os.environ)
    env.pop("OPENBLAS_CORETYPE")
    os.execve(sys.executable, [sys.executable, *sys.argv], env)

import argparse
import math
import statistics
import subprocess
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import dynamixel_sdk as sdk

from bridge.clock import InterruptibleClock, SystemClock
from bridge.config import Config
from bridge.daemon.inputs import ThreadedInput
from bridge.daemon.loop import Daemon, percentile
from bridge.hid.fake import FakeDeviceSpec, FakeHidBackend
from bridge.hid.select import parse_selector
from bridge.hid.source import HidrawSource
from bridge.servo.bus import DxlBus
from bridge.servo.interface import BusReading, BusStats
from bridge.servo.rig_setup import make_joints
from bridge.servo.units import RigUnits

FSIM = str(Path(sys.executable).with_name("firmware-sim"))
SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
ADDR_GOAL, ADDR_PRESENT, ADDR_TORQUE, ADDR_RDT = 116, 132, 64, 9


class StockSdkBus:
    """The baseline: the same ServoBus interface on the stock SDK's port handler and group objects."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.joints = cfg.joints
        self.units = RigUnits([j.units for j in make_joints(cfg.joints)], [j.name for j in cfg.joints])
        self._stats = BusStats()
        self.port = sdk.PortHandler(cfg.bus.port)
        self.ph = sdk.PacketHandler(2.0)
        self.sw = sdk.GroupSyncWrite(self.port, self.ph, ADDR_GOAL, 4)
        self.sr = sdk.GroupSyncRead(self.port, self.ph, ADDR_PRESENT, 4)
        self.ids = [j.id for j in cfg.joints]
        self.connected = True

    @property
    def stats(self) -> BusStats:
        return self._stats

    def open(self) -> BusReading:
        self.port.openPort()
        self.port.setBaudRate(self.cfg.bus.baud)
        ticks = []
        for i in self.ids:
            self.ph.write1ByteTxRx(self.port, i, ADDR_TORQUE, 0)
            self.ph.write1ByteTxRx(self.port, i, ADDR_RDT, 0)
            pos, _, _ = self.ph.read4ByteTxRx(self.port, i, ADDR_PRESENT)
            ticks.append(pos)
            self.ph.write4ByteTxRx(self.port, i, ADDR_GOAL, pos)
            self.ph.write1ByteTxRx(self.port, i, ADDR_TORQUE, 1)
            self.sw.addParam(i, list(pos.to_bytes(4, "little")))
            self.sr.addParam(i)
        return BusReading(time.monotonic(), self.units.angles(ticks), None, True, True)

    def write_goals(self, angles: Sequence[float]) -> bool:
        ticks, _ = self.units.goals(angles)
        for i, t in zip(self.ids, ticks, strict=True):
            self.sw.changeParam(i, list((t & 0xFFFFFFFF).to_bytes(4, "little")))
        self.sw.txPacket()
        self._stats.writes += 1
        return True

    def read(self) -> BusReading:
        now = time.monotonic()
        if self.sr.fastSyncRead() != sdk.COMM_SUCCESS:
            self._stats.read_failures += 1
            return BusReading(now, None)
        raw = [self.sr.getData(i, ADDR_PRESENT, 4) for i in self.ids]
        ticks = [r - (1 << 32) if r & 0x80000000 else r for r in raw]
        self._stats.reads += 1
        return BusReading(now, self.units.angles(ticks))

    def cycle(self, angles: Sequence[float]) -> BusReading:
        self.write_goals(angles)
        return self.read()

    def hold(self) -> None:
        """Goals stay where they are (the benchmark ends at rest)."""

    def torque_off(self) -> None:
        for i in self.ids:
            self.ph.write1ByteTxRx(self.port, i, ADDR_TORQUE, 0)

    def close(self) -> None:
        self.port.closePort()


class Device:
    """The fake trackball and the thread that feeds it at a report rate (small back-and-forth motion)."""

    def __init__(self, hz: float) -> None:
        self.backend = FakeHidBackend()
        self.path = self.backend.add_device(FakeDeviceSpec(SLIMBLADE, 0x1209, 0x0001, product="bench ball"))
        self.period = 1.0 / hz
        self.sent: list[float] = []
        self._stop = threading.Event()
        self.cpu = 0.0

    def run(self) -> None:
        t_next = time.monotonic() + 0.2
        k = 0
        c0 = time.thread_time()
        while not self._stop.is_set():
            delay = t_next - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            dx = 6 if (k // 40) % 2 == 0 else -6
            self.sent.append(time.monotonic())
            self.backend.push(self.path, bytes([0, dx & 0xFF, 0, 0, 0]))
            k += 1
            t_next += self.period
        self.cpu = time.thread_time() - c0

    def stop(self) -> None:
        self._stop.set()


class ThreadCpu:
    """CPU time of the threads that run the daemon (the caller's, and the reader thread)."""

    def __init__(self) -> None:
        self.totals: dict[int, float] = {}

    def wrap(self, fn: Any) -> Any:
        def run(*a: Any, **k: Any) -> Any:
            c0 = time.thread_time()
            try:
                return fn(*a, **k)
            finally:
                self.totals[threading.get_ident()] = time.thread_time() - c0

        return run


def one_round(kind: str, cfg: Config, seconds: float, hz: float, priority: int = 0) -> dict[str, float]:
    from bridge.daemon.realtime import Collector, enter_loop, leave_loop

    realtime = kind == "R"
    clock = SystemClock()
    dev = Device(hz)
    stop_reader = threading.Event()
    src = HidrawSource(parse_selector("1209:0001"), dev.backend, InterruptibleClock(stop_reader),
                       access=dev.backend.access, exists=dev.backend.exists)  # fmt: skip
    src.open()
    ours = kind != "B"
    bus: Any = DxlBus(cfg.bus, cfg.joints, cfg.policy, clock) if ours else StockSdkBus(cfg)
    driver = ThreadedInput(src, stop_event=stop_reader, realtime_priority=priority if realtime else 0)
    cpu = ThreadCpu()
    driver._run = cpu.wrap(driver._run)  # type: ignore[method-assign]  # count the reader thread's CPU
    daemon = Daemon(cfg, bus, driver, clock, collector=Collector() if realtime else None)
    daemon.open()
    writes: list[float] = []
    real_write = bus.write_goals

    def timed_write(goals: Sequence[float]) -> bool:
        ok = real_write(goals)
        writes.append(time.monotonic())
        return bool(ok)

    bus.write_goals = timed_write
    real_cycle = bus.cycle

    def timed_cycle(goals: Sequence[float]) -> BusReading:
        writes.append(time.monotonic())  # the goals are the first bytes the transaction writes
        reading: BusReading = real_cycle(goals)
        return reading

    if ours:
        bus.cycle = timed_cycle  # (B's cycle calls the timed write_goals itself)
    feeder = threading.Thread(target=dev.run, daemon=True)
    feeder.start()
    status = enter_loop(priority, lock_memory=True) if realtime else None
    w0 = time.monotonic()
    c0 = time.thread_time()
    try:
        summary = daemon.run(seconds)
    finally:
        if status is not None:
            leave_loop(status)
    loop_cpu = time.thread_time() - c0
    wall = time.monotonic() - w0
    dev.stop()
    feeder.join()
    stop_reader.set()
    time.sleep(0.1)
    reader_cpu = sum(cpu.totals.values())
    # device -> wire: each report to the first write after it
    import bisect

    e2e = []
    for t in dev.sent:
        i = bisect.bisect_left(writes, t)
        if i < len(writes):
            e2e.append(writes[i] - t)
    lat = list(daemon.stats.latency)
    return {
        "rate": summary["ticks"] / summary["duration_s"],
        "cpu": (loop_cpu + reader_cpu) / wall,
        "lat_p50": percentile(lat, 50) * 1e3,
        "lat_p99": percentile(lat, 99) * 1e3,
        "lat_max": max(lat) * 1e3 if lat else math.nan,
        "e2e_p50": percentile(e2e, 50) * 1e3,
        "e2e_p99": percentile(e2e, 99) * 1e3,
        "jit_p99": summary["jitter_p99_ms"],
        "gap": summary["read_gap_max_ms"],
        "n": len(lat),
        "fifo": float(bool(status and status.priority)),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--report-hz", type=float, default=125.0)
    ap.add_argument("--no-wire-timing", action="store_true")
    ap.add_argument("--loaded", action="store_true", help="busy loops beside it; plain vs --realtime rounds")
    ap.add_argument("--load", type=int, default=os.cpu_count() or 2, help="busy loops with --loaded")
    ap.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority of the R rounds")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-daemon-"))
    link = tmp / "dxl0"
    sim_args = [FSIM, "dxl", "--ids", "1,2", "--baud", "1000000", "--link", str(link)]
    if not args.no_wire_timing:
        sim_args.append("--wire-timing")
    if args.loaded and os.geteuid() == 0:
        sim_args = ["chrt", "-f", "60", *sim_args]  # the simulator stands in for hardware
    sim = subprocess.Popen(sim_args, stdout=subprocess.PIPE, text=True)
    assert sim.stdout is not None
    assert sim.stdout.readline().startswith("ready ")
    cfg = Config().with_overrides(port=str(link))
    kinds = ("P", "R") if args.loaded else ("A", "B")
    busy: list[subprocess.Popen[bytes]] = []
    load = os.getloadavg()
    print(f"# {os.cpu_count()} CPUs, load average {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} at start")
    what = (
        f"P = our bus plain, R = --realtime {args.priority}; {args.load} busy loops beside it, the simulator "
        "at SCHED_FIFO 60"
        if args.loaded
        else "A = our bus, B = stock SDK port handler"
    )
    print(
        f"## daemon loop at {cfg.motion.rate_hz:g} Hz, 2 x XL430-W250 at 1 Mbit/s, wire timing "
        f"{'off' if args.no_wire_timing else 'on'}, RDT 0, trackball reports at {args.report_hz:g} Hz, "
        f"{args.rounds} rounds x {args.seconds:g} s, {what}"
    )
    head = (
        f"{'round':>5} {'bus':>3} {'ticks/s':>8} {'CPU %':>6} {'lat p50':>8} {'p99':>6} {'max':>6} "
        f"{'dev->wire p50':>14} {'p99':>6} {'jit p99':>8} {'gap max':>8} (ms)"
    )
    print(head)
    results: dict[str, list[dict[str, float]]] = {k: [] for k in kinds}
    try:
        if args.loaded:
            busy = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(args.load)]
        one_round(kinds[0], cfg, 1.0, args.report_hz)  # warm-up
        for r in range(args.rounds):
            for kind in kinds:
                res = one_round(kind, cfg, args.seconds, args.report_hz, args.priority)
                results[kind].append(res)
                note = "" if kind != "R" or res["fifo"] else "  (SCHED_FIFO not permitted: plain)"
                print(
                    f"{r + 1:>5} {kind:>3} {res['rate']:8.1f} {100 * res['cpu']:6.2f} "
                    f"{res['lat_p50']:8.3f} {res['lat_p99']:6.3f} {res['lat_max']:6.2f} "
                    f"{res['e2e_p50']:14.3f} {res['e2e_p99']:6.3f} {res['jit_p99']:8.3f} "
                    f"{res['gap']:8.2f}{note}"
                )
    finally:
        for b in busy:
            b.kill()
            b.wait()
        sim.terminate()
        sim.wait()
    med = {k: {f: statistics.median(x[f] for x in v) for f in v[0]} for k, v in results.items()}
    print("## medians over the rounds")
    for k in kinds:
        m = med[k]
        print(
            f"  {k}: {m['rate']:.1f} ticks/s, CPU {100 * m['cpu']:.2f}% of a core, input-to-wire p50 "
            f"{m['lat_p50']:.3f} ms p99 {m['lat_p99']:.3f} ms max {m['lat_max']:.3f} ms, device-to-wire p50 "
            f"{m['e2e_p50']:.3f} ms p99 {m['e2e_p99']:.3f} ms, longest read gap {m['gap']:.2f} ms"
        )
    a, b = kinds
    for field, label in (("cpu", "CPU"), ("lat_p99", "input-to-wire p99")):
        ratios = [y[field] / x[field] for x, y in zip(results[a], results[b], strict=True)]
        print(
            f"  {label} {b}/{a}: median {statistics.median(ratios):.2f}x "
            f"[{min(ratios):.2f}, {max(ratios):.2f}]"
        )
    if args.loaded:
        print("  targets: R input-to-wire p99 <= 1 ms at 200 Hz with every core loaded")
    else:
        print("  targets: A input-to-wire p99 <= 1 ms, A CPU <= 10% of a core")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
