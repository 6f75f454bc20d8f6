"""Benchmark of the servo bus's per-tick cycle against the stock dynamixel-sdk and a raw loop.

Two XL430-W250 on ``firmware-sim dxl`` (a separate process), Return Delay Time 0 (written by the bus's
setup before the first round). One cycle = a Sync Write of 2 goal positions + a Fast Sync Read of the 2
present positions, with goals that change every cycle. Candidates, run in alternating rounds after a
warm-up round each (A B C D A B C D ...):

- ``bus``: :class:`bridge.servo.bus.DxlBus` (``write_goals`` + ``read``: two writes, as the daemon's
  loop does them; Present Position only, as the baselines read; Bus Watchdog off so the gaps between
  rounds cannot trip it);
- ``bus.cycle``: the same bus, ``DxlBus.cycle`` (both packets in one write);
- ``sdk``: the stock SDK, ``PortHandler`` + ``GroupSyncWrite`` (``changeParam`` + ``txPacket``) +
  ``GroupSyncRead.fastSyncRead`` + ``getData``;
- ``sdk.busport``: the same SDK groups on the bus's port handler (waiting in ``poll()``): what the
  SDK's packet code costs without its busy-wait;
- ``raw``: pre-encoded Sync Write and Fast Sync Read bytes in one ``os.write``, then ``select()`` until the
  known 24-byte reply is in (the floor any host code can reach on this pty; no CRC check, no parsing);
- ``naive``: the stock SDK one servo at a time, ``write4ByteTxRx`` x 2 + ``read4ByteTxRx`` x 2 (where
  users start).

Scenarios: 1 Mbit/s with ``--wire-timing``, 1 Mbit/s without, 4 Mbit/s with. Figures per candidate:
cycles/s and CPU per cycle (``time.process_time``, user + system), median and [min, max] over rounds;
per-round ratios of the bus against the baselines; the share of the wire limit (64 bytes x 10 bits / baud
per cycle, RDT 0) reached. Failed cycles (a read that got no or a bad reply) are counted.

Before the cycles, once: a ping to a silent ID and a broadcast ping (two servos), stock SDK against the
bus's port handler, wall time and CPU each.

``--load N`` starts N busy loops (``python3 -c 'while 1: pass'``) beside the run and puts the simulator
at SCHED_FIFO 60 (it stands in for hardware; root only); ``--priority P`` runs the benchmark's thread at
SCHED_FIFO P with its memory locked, as ``bridge run --realtime P`` runs the loop (refused: plain, with a
note).

    uv run python bench/bench_servo_bus.py [--rounds 10] [--cycles 1000]
                                           [--scenario all|wire1m|nowire1m|wire4m]
                                           [--load 2] [--priority 50]
"""

from __future__ import annotations

import argparse
import math
import os
import select
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import dynamixel_sdk as sdk

from bridge.config import Config
from bridge.servo.bus import DxlBus
from bridge.servo.protocol2 import FastSyncRead, SyncWrite

COMMAND = str(Path(sys.executable).with_name("firmware-sim"))
IDS = (1, 2)
A_GOAL, A_PRESENT = 116, 132
CYCLE_BYTES = 24 + 16 + 24  # Sync Write of 2 x 4 bytes, Fast Sync Read request, its reply

SCENARIOS = {
    "wire1m": (1_000_000, True),
    "nowire1m": (1_000_000, False),
    "wire4m": (4_000_000, True),
}


@dataclass
class Result:
    rates: list[float] = field(default_factory=list)
    cpu_us: list[float] = field(default_factory=list)
    failures: int = 0


class Sim:
    """``firmware-sim dxl`` in its own process, ready when its ``ready`` line is read."""

    #: the simulator at SCHED_FIFO 60 (set by ``--load`` when root): it stands in for hardware
    fifo = False

    def __init__(self, path: Path, baud: int, wire_timing: bool) -> None:
        args = [COMMAND, "dxl", "--ids", "1,2", "--baud", str(baud), "--link", str(path), "--seed", "1"]
        if wire_timing:
            args.append("--wire-timing")
        if self.fifo:
            args = ["chrt", "-f", "60", *args]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], 30.0)
        if not ready or not self.proc.stdout.readline().startswith("ready "):
            raise SystemExit("firmware-sim dxl did not start")

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(10)


def goal_ticks(i: int) -> tuple[int, int]:
    """Goals that change every cycle (a slow back-and-forth within the joint limits)."""
    return 2048 + (i % 200) - 100, 2048 - (i % 200) + 100


def tick_angle(tick: int) -> float:
    return (tick - 2048) * 2.0 * math.pi / 4096.0


# -- candidates: each returns a function running n cycles and giving back its failure count -----------
# (the candidates stay open side by side on one simulator: their ports are opened without the lock)
def make_bus(path: Path, baud: int) -> tuple[Callable[[int], int], Callable[[], None]]:
    cfg = Config().with_overrides(port=str(path), baud=baud)
    cfg = replace(cfg, bus=replace(cfg.bus, watchdog_ms=0))
    bus = DxlBus.from_config(cfg, read_velocity=False, exclusive=False)
    bus.open()
    angles = [(tick_angle(a), tick_angle(b)) for a, b in (goal_ticks(i) for i in range(200))]

    def run(n: int) -> int:
        fails = 0
        write, read = bus.write_goals, bus.read
        for i in range(n):
            write(angles[i % 200])
            if read().positions is None:
                fails += 1
        return fails

    return run, bus.close


def make_bus_cycle(path: Path, baud: int) -> tuple[Callable[[int], int], Callable[[], None]]:
    cfg = Config().with_overrides(port=str(path), baud=baud)
    cfg = replace(cfg, bus=replace(cfg.bus, watchdog_ms=0))
    bus = DxlBus.from_config(cfg, read_velocity=False, exclusive=False)
    bus.open()
    angles = [(tick_angle(a), tick_angle(b)) for a, b in (goal_ticks(i) for i in range(200))]

    def run(n: int) -> int:
        fails = 0
        cycle = bus.cycle
        for i in range(n):
            if cycle(angles[i % 200]).positions is None:
                fails += 1
        return fails

    return run, bus.close


def make_sdk(path: Path, baud: int, port: Any = None) -> tuple[Callable[[int], int], Callable[[], None]]:
    if port is None:
        port = sdk.PortHandler(str(path))
        assert port.openPort() and port.setBaudRate(baud)
    packet = sdk.PacketHandler(2.0)
    gsw = sdk.GroupSyncWrite(port, packet, A_GOAL, 4)
    gsr = sdk.GroupSyncRead(port, packet, A_PRESENT, 4)
    for i in IDS:
        gsw.addParam(i, [0, 8, 0, 0])
        gsr.addParam(i)

    def run(n: int) -> int:
        fails = 0
        for i in range(n):
            for servo_id, tick in zip(IDS, goal_ticks(i), strict=True):
                gsw.changeParam(servo_id, list(tick.to_bytes(4, "little")))
            gsw.txPacket()
            if gsr.fastSyncRead() != sdk.COMM_SUCCESS:
                fails += 1
                continue
            for servo_id in IDS:
                if gsr.isAvailable(servo_id, A_PRESENT, 4):
                    gsr.getData(servo_id, A_PRESENT, 4)
        return fails

    return run, port.closePort


def make_sdk_busport(path: Path, baud: int) -> tuple[Callable[[int], int], Callable[[], None]]:
    """The SDK's groups on the bus's port handler: its packet code's cost without the busy-wait."""
    from bridge.servo.port import BusPort

    port = BusPort(str(path), baud, usb_latency_s=0.001, return_delay_s=0.0, exclusive=False)
    port.open()
    return make_sdk(path, baud, port)


def make_naive(path: Path, baud: int) -> tuple[Callable[[int], int], Callable[[], None]]:
    port = sdk.PortHandler(str(path))
    assert port.openPort() and port.setBaudRate(baud)
    packet = sdk.PacketHandler(2.0)

    def run(n: int) -> int:
        fails = 0
        for i in range(n):
            for servo_id, tick in zip(IDS, goal_ticks(i), strict=True):
                packet.write4ByteTxRx(port, servo_id, A_GOAL, tick)
            for servo_id in IDS:
                try:
                    _, comm, _ = packet.read4ByteTxRx(port, servo_id, A_PRESENT)
                except IndexError:
                    # the SDK took a late status of a timed-out write (no parameters) as this read's
                    # reply, reported success and indexed past its end
                    comm = sdk.COMM_RX_CORRUPT
                if comm != sdk.COMM_SUCCESS:
                    fails += 1
        return fails

    return run, port.closePort


def make_raw(path: Path, baud: int) -> tuple[Callable[[int], int], Callable[[], None]]:
    import serial

    ser = serial.Serial(str(path), baudrate=baud, timeout=0)
    fd = ser.fd
    sw = SyncWrite(A_GOAL, 4, IDS)
    fast = FastSyncRead(A_PRESENT, 4, IDS, "i")
    packets = [sw.encode(goal_ticks(i)) + fast.request for i in range(200)]
    want = fast.reply_length

    def run(n: int) -> int:
        fails = 0
        for i in range(n):
            os.write(fd, packets[i % 200])
            got = 0
            while got < want:
                ready, _, _ = select.select([fd], [], [], 0.1)
                if not ready:
                    fails += 1
                    break
                got += len(os.read(fd, 4096))
        return fails

    return run, ser.close


CANDIDATES: dict[str, Callable[[Path, int], tuple[Callable[[int], int], Callable[[], None]]]] = {
    "bus": make_bus,
    "bus.cycle": make_bus_cycle,
    "sdk": make_sdk,
    "sdk.busport": make_sdk_busport,
    "raw": make_raw,
    "naive": make_naive,
}


def waiting(path: Path, baud: int) -> None:
    """A ping to a silent ID and a broadcast ping: the stock SDK against the bus's port handler."""
    from bridge.servo.link import DxlLink
    from bridge.servo.port import BusPort
    from bridge.servo.scan import scan

    packet = sdk.PacketHandler(2.0)
    stock = sdk.PortHandler(str(path))
    assert stock.openPort() and stock.setBaudRate(baud)
    ours = BusPort(str(path), baud, usb_latency_s=0.001, exclusive=False)
    ours.open()
    link = DxlLink(ours, 2)
    print(f"\n## waiting for replies at {baud} bit/s (usb_latency_ms 1 for ours), 10 each, median")

    def timed(call: Callable[[], object]) -> tuple[float, float]:
        walls, cpus = [], []
        for _ in range(10):
            c0, t0 = time.process_time(), time.perf_counter()
            call()
            t1, c1 = time.perf_counter(), time.process_time()
            walls.append((t1 - t0) * 1e3)
            cpus.append((c1 - c0) * 1e3)
        return statistics.median(walls), statistics.median(cpus)

    rows = [
        ("ping to silent ID 9, stock SDK", timed(lambda: packet.ping(stock, 9))),
        ("ping to silent ID 9, BusPort", timed(lambda: link.ping(9))),
        ("broadcast ping, stock SDK broadcastPing", timed(lambda: packet.broadcastPing(stock))),
        ("broadcast ping, bridge scan (one baud)", timed(lambda: scan(ours, 2, [baud]))),
    ]
    for name, (wall, cpu) in rows:
        print(f"{name:42s} wall {wall:8.2f} ms   CPU {cpu:8.2f} ms")
    stock.closePort()
    ours.close()


def serial_work(path: Path, baud: int, n: int = 2000) -> str:
    """Where the bus's time goes between two replies: from the reply's arrival to ``read()`` returning
    (parse, CRC, radians, the reading), and ``write_goals`` (radians to ticks, clamping, encoding, the
    write). This is the work the raw loop does not do, on the cycle's critical path."""
    cfg = Config().with_overrides(port=str(path), baud=baud)
    bus = DxlBus.from_config(
        replace(cfg, bus=replace(cfg.bus, watchdog_ms=0)), read_velocity=False, exclusive=False
    )
    bus.open()
    assert bus.link is not None
    port = bus.link.port
    exchange = port.exchange
    arrived = [0]

    def stamped(data: bytes, timeout_s: float) -> tuple[bytes, float]:
        got = exchange(data, timeout_s)
        arrived[0] = time.perf_counter_ns()
        return got

    port.exchange = stamped  # type: ignore[method-assign]  # instrumenting one instance for the bench
    angles = [(tick_angle(a), tick_angle(b)) for a, b in (goal_ticks(i) for i in range(200))]
    after_reply, writing = [], []
    for i in range(n):
        t0 = time.perf_counter_ns()
        bus.write_goals(angles[i % 200])
        t1 = time.perf_counter_ns()
        bus.read()
        t2 = time.perf_counter_ns()
        writing.append((t1 - t0) / 1e3)
        after_reply.append((t2 - arrived[0]) / 1e3)
    bus.close()
    return (
        f"bus, between replies ({n} cycles): reply -> read() returns "
        f"{statistics.median(after_reply):.1f} us, write_goals {statistics.median(writing):.1f} us (medians)"
    )


def measure(run: Callable[[int], int], n: int) -> tuple[float, float, int]:
    c0, t0 = time.process_time(), time.perf_counter()
    fails = run(n)
    t1, c1 = time.perf_counter(), time.process_time()
    return n / (t1 - t0), (c1 - c0) / n * 1e6, fails


def med(xs: list[float]) -> str:
    return f"{statistics.median(xs):8.1f} [{min(xs):8.1f}, {max(xs):8.1f}]"


def ratio(xs: list[float]) -> str:
    return f"{statistics.median(xs):5.2f} [{min(xs):5.2f}, {max(xs):5.2f}]"


def scenario(name: str, rounds: int, cycles: int, tmp: Path, first: bool = False) -> None:
    baud, wire = SCENARIOS[name]
    path = tmp / f"dxl-{name}"
    sim = Sim(path, baud, wire)
    try:
        made: dict[str, Any] = {}
        made["bus"] = make_bus(path, baud)  # first: its setup writes Return Delay Time 0
        if first:
            waiting(path, baud)
        for key in ("bus.cycle", "sdk", "sdk.busport", "raw", "naive"):
            made[key] = CANDIDATES[key](path, baud)
        results = {key: Result() for key in made}
        naive_cycles = max(50, cycles // 4)
        for key, (run, _) in made.items():  # warm-up
            measure(run, naive_cycles if key == "naive" else cycles // 4)
        for _ in range(rounds):
            for key, (run, _) in made.items():
                rate, cpu, fails = measure(run, naive_cycles if key == "naive" else cycles)
                results[key].rates.append(rate)
                results[key].cpu_us.append(cpu)
                results[key].failures += fails
        for _, close in made.values():
            close()
        between = serial_work(path, baud) if wire else ""
    finally:
        sim.stop()
    limit = baud / (CYCLE_BYTES * 10)
    wire_text = "wire timing" if wire else "no wire timing"
    print(f"\n## {baud} bit/s, {wire_text}: {rounds} rounds x {cycles} cycles (naive: {naive_cycles})")
    print(f"wire limit {limit:.0f} cycles/s (64 bytes a cycle, RDT 0)")
    head = f"{'candidate':11s} {'cycles/s median [min, max]':>30s} {'CPU us/cycle median [min, max]':>31s}"
    print(f"{head}  wire%  fails")
    for key, r in results.items():
        share = statistics.median(r.rates) / limit * 100
        print(f"{key:11s} {med(r.rates):>30s} {med(r.cpu_us):>31s} {share:6.1f} {r.failures:6d}")
    if between:
        print(between)
    for cand in ("bus", "bus.cycle"):
        b = results[cand]
        for base in ("sdk", "sdk.busport", "raw", "naive"):
            o = results[base]
            rate_r = [x / y for x, y in zip(b.rates, o.rates, strict=True)]
            cpu_r = [x / y for x, y in zip(b.cpu_us, o.cpu_us, strict=True)]
            rates, cpus = ratio(rate_r), ratio(cpu_r)
            print(f"{cand:9s} / {base:11s}: rate x{rates}   CPU per cycle x{cpus}   (per-round)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--cycles", type=int, default=1000, help="cycles per round (naive: a quarter)")
    ap.add_argument("--scenario", choices=["all", *SCENARIOS], default="all")
    ap.add_argument(
        "--load", type=int, default=0, help="busy loops beside the run (the simulator at FIFO 60)"
    )
    ap.add_argument("--priority", type=int, default=0, help="the benchmark's thread at SCHED_FIFO (0: plain)")
    args = ap.parse_args()
    from bridge.daemon.realtime import enter_loop, leave_loop

    load = os.getloadavg()
    print(f"# {os.cpu_count()} CPUs, load average {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} at start")
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, Python {sys.version.split()[0]}")
    Sim.fifo = args.load > 0 and os.geteuid() == 0
    busy = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(args.load)]
    status = enter_loop(args.priority, lock_memory=True)
    sim_text = ", the simulator at SCHED_FIFO 60" if Sim.fifo else ""
    thread_text = f"SCHED_FIFO {status.priority}" if status.priority else "normal scheduling"
    notes = "".join(f"; {p}" for p in status.problems)
    print(f"# {args.load} busy loops beside it{sim_text}; this thread: {thread_text}{notes}")
    names = list(SCENARIOS) if args.scenario == "all" else [args.scenario]
    try:
        with tempfile.TemporaryDirectory(prefix="bench-servo-") as tmp:
            for k, name in enumerate(names):
                scenario(name, args.rounds, args.cycles, Path(tmp), first=k == 0)
    finally:
        leave_loop(status)
        for b in busy:
            b.kill()
            b.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
