"""Benchmark of the simulated Dynamixel bus over its pty, with the real dynamixel-sdk as the host.

Part 1, wire timing off: transaction round-trip times against ``firmware-sim dxl`` (A) and against a bare
pty responder that answers each request with the same bytes from a lookup table recorded from A (B), in
alternating rounds after a warm-up. A - B is what the simulator's firmware adds to a transaction.

Part 2, wire timing on at 1 Mbit/s: each transaction's time against its computed wire budget
(instruction + replies x 10 / baud + Return Delay Times), with Return Delay Time 0 and 500 us, plus the
simulator's own account of how late each reply left against its deadline (``state`` on the control socket).

    uv run python bench/bench_dxl_sim.py [--rounds 30] [--per-round 40]

Both simulators run as separate processes, as they do for the daemon. Figures go to stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import dynamixel_sdk as sdk

COMMAND = str(Path(sys.executable).with_name("firmware-sim"))
BAUD = 1_000_000
IDS = (1, 2)
A_RETURN_DELAY, A_GOAL, A_PRESENT = 9, 116, 132


# -- the baseline: a bare responder ---------------------------------------------------------------
def responder_main(table_file: str, link_path: str) -> int:
    """Answer each known request with its recorded reply; nothing else (the baseline process)."""
    from firmware_sim.dxl.pty_link import PtyLink

    table = {bytes.fromhex(k): bytes.fromhex(v) for k, v in json.loads(Path(table_file).read_text()).items()}
    longest = max(map(len, table))
    link = PtyLink(link_path)
    link.open()
    stop = False

    def on_signal(signum: int, frame: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_signal)
    poller = select.poll()
    poller.register(link.fileno(), select.POLLIN)
    print("ready", flush=True)
    buf = b""
    while not stop:
        if not poller.poll(200):
            continue
        buf += link.read()
        while buf:
            reply = table.get(buf)  # the usual case: exactly one request
            if reply is not None:
                link.write(reply)
                buf = b""
                break
            key = next((k for k in table if buf.startswith(k)), None)  # several in one read
            if key is None:
                if len(buf) > longest:
                    buf = b""
                break
            if table[key]:
                link.write(table[key])
            buf = buf[len(key) :]
    link.close()
    return 0


# -- hosts ----------------------------------------------------------------------------------------------
class RecordingPort(sdk.PortHandler):
    """A PortHandler that notes every write and the bytes read after it (to build the baseline table)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.log: list[tuple[bytes, bytearray]] = []
        self.recording = False

    def writePort(self, packet: Any) -> int:
        if self.recording:
            self.log.append((bytes(packet), bytearray()))
        return int(super().writePort(packet))

    def readPort(self, length: int) -> Any:
        data = super().readPort(length)
        if self.recording and self.log:
            self.log[-1][1].extend(data)
        return data


@dataclass
class Host:
    port: RecordingPort
    packet: Any
    ops: dict[str, Callable[[], None]] = field(default_factory=dict)


def make_host(path: str) -> Host:
    port = RecordingPort(path)
    assert port.openPort() and port.setBaudRate(BAUD), f"cannot open {path}"
    packet = sdk.PacketHandler(2.0)
    host = Host(port, packet)

    def check(ok: bool, what: str) -> None:
        if not ok:
            raise RuntimeError(f"{path}: {what} failed")

    def ping() -> None:
        _, comm, err = packet.ping(port, 1)
        check(comm == sdk.COMM_SUCCESS and err == 0, "ping")

    sync_read = sdk.GroupSyncRead(port, packet, A_PRESENT, 4)
    for i in IDS:
        sync_read.addParam(i)

    def read_sync() -> None:
        check(sync_read.txRxPacket() == sdk.COMM_SUCCESS, "sync read")

    def read_fast() -> None:
        check(sync_read.fastSyncRead() == sdk.COMM_SUCCESS, "fast sync read")

    sync_write = sdk.GroupSyncWrite(port, packet, A_GOAL, 4)
    for i in IDS:
        sync_write.addParam(i, list((2048).to_bytes(4, "little")))

    def write_then_ping() -> None:
        check(sync_write.txPacket() == sdk.COMM_SUCCESS, "sync write")
        ping()

    host.ops = {
        "ping": ping,
        "sync read x2": read_sync,
        "fast sync read x2": read_fast,
        "sync write x2 + ping": write_then_ping,
    }
    return host


#: Wire budget per transaction: (bytes on the wire, number of Return Delay Times in the chain).
RDT_COUNT = {"ping": 1, "sync read x2": 2, "fast sync read x2": 1, "sync write x2 + ping": 1}


# -- processes ------------------------------------------------------------------------------------------
def start(cmd: list[str]) -> subprocess.Popen[str]:
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], 20.0)
    line = proc.stdout.readline() if ready else ""
    if not line.startswith("ready"):
        proc.kill()
        raise RuntimeError(f"{cmd[0]} did not get ready")
    return proc


def stop(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(signal.SIGTERM)
    proc.wait(10.0)


def cpu_seconds(pid: int) -> float:
    """CPU time of every thread of ``pid`` so far (nanosecond schedstat, not 10 ms ticks)."""
    total = 0
    for task in Path(f"/proc/{pid}/task").iterdir():
        total += int((task / "schedstat").read_text().split()[0])
    return total / 1e9


def timed(op: Callable[[], None], n: int) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        op()
        out.append(time.perf_counter() - t0)
    return out


def pct(samples: list[float], q: float) -> float:
    s = sorted(samples)
    return s[min(len(s) - 1, int(q * len(s)))]


def us(x: float) -> str:
    return f"{x * 1e6:7.1f}"


# -- part 1 ---------------------------------------------------------------------------------------------
def part_overhead(tmp: Path, rounds: int, per_round: int) -> None:
    sim_path, base_path = str(tmp / "sim"), str(tmp / "base")
    sim = start([COMMAND, "dxl", "--ids", "1,2", "--link", sim_path, "--baud", str(BAUD)])
    try:
        a = make_host(sim_path)
        a.port.recording = True
        for op in a.ops.values():
            op()
        a.port.recording = False
        table = {req.hex(): bytes(rep).hex() for req, rep in a.port.log}
        table_file = tmp / "table.json"
        table_file.write_text(json.dumps(table))
        base = start([sys.executable, __file__, "--responder", str(table_file), base_path])
        try:
            b = make_host(base_path)
            for host in (a, b):  # warm-up
                for op in host.ops.values():
                    timed(op, 200)
            idle0 = cpu_seconds(sim.pid)
            t_idle = time.monotonic()
            time.sleep(2.0)  # the simulator idles: no requests
            idle_cpu = (cpu_seconds(sim.pid) - idle0) / (time.monotonic() - t_idle)
            results: dict[str, tuple[list[float], list[float], list[float]]] = {
                name: ([], [], []) for name in a.ops
            }
            for _ in range(rounds):
                for name in a.ops:
                    ta = timed(a.ops[name], per_round)
                    tb = timed(b.ops[name], per_round)
                    results[name][0].extend(ta)
                    results[name][1].extend(tb)
                    results[name][2].append(statistics.median(ta) - statistics.median(tb))
        finally:
            stop(base)
    finally:
        stop(sim)
    n = rounds * per_round
    print(
        f"## wire timing off: simulator (A) vs bare table responder (B), {rounds} rounds x {per_round}, "
        "A B A B"
    )
    print(
        f"{'transaction':22} {'A med':>7} {'A p99':>7} {'B med':>7} {'B p99':>7} "
        f"{'A-B med':>7} {'A-B p99':>7}  per-round A-B median [min, max] {'A max':>7} {'B max':>7} (us)"
    )
    for name, (ta, tb, diffs) in results.items():
        print(
            f"{name:22} {us(statistics.median(ta))} {us(pct(ta, 0.99))} {us(statistics.median(tb))} "
            f"{us(pct(tb, 0.99))} {us(statistics.median(ta) - statistics.median(tb))} "
            f"{us(pct(ta, 0.99) - pct(tb, 0.99))}  {us(statistics.median(diffs))} "
            f"[{us(min(diffs))}, {us(max(diffs))}]        {us(max(ta))} {us(max(tb))}"
        )
    print(f"(n = {n} per cell; simulator CPU while idle: {idle_cpu * 100:.2f} % of a core)")


# -- part 2 ---------------------------------------------------------------------------------------------
def part_wire(tmp: Path, rounds: int, per_round: int) -> None:
    """Wire timing on: A = simulator, B = the bare responder (no timing) for the pty + SDK cost.

    residual = median(A) - budget - median(B): how far the simulator's timing is off the budget once
    the transport's own round-trip cost (which a real adapter has too, differently) is taken out.
    """
    path, base_path = str(tmp / "wire"), str(tmp / "wire-base")
    ctl_path = path + ".ctl"
    sim = start([COMMAND, "dxl", "--ids", "1,2", "--link", path, "--baud", str(BAUD), "--wire-timing"])
    from firmware_sim.dxl.control import ControlClient

    try:
        a = make_host(path)
        a.port.recording = True
        for op in a.ops.values():
            op()
        a.port.recording = False
        table_file = tmp / "wire-table.json"
        table_file.write_text(json.dumps({req.hex(): bytes(rep).hex() for req, rep in a.port.log}))
        wire_bytes: dict[str, int] = {}
        log = iter(a.port.log)
        for name in a.ops:
            req, rep = next(log)
            total = len(req) + len(rep)
            if name.startswith("sync write"):
                req2, rep2 = next(log)
                total += len(req2) + len(rep2)
            wire_bytes[name] = total
        base = start([sys.executable, __file__, "--responder", str(table_file), base_path])
        try:
            b = make_host(base_path)
            print(
                f"\n## wire timing on at {BAUD} bit/s: simulator (A) vs wire budget; "
                "B = bare responder, no timing"
            )
            print(
                f"{'RDT':>4} {'transaction':22} {'bytes':>5} {'budget':>7} {'A med':>7} {'A p99':>7} "
                f"{'B med':>7} {'A-budget-B med':>14} {'per-round [min, max]':>22} (us)"
            )
            for rdt_raw in (0, 250):
                for i in IDS:
                    _, err = a.packet.write1ByteTxRx(a.port, i, A_RETURN_DELAY, rdt_raw)
                    assert err == 0
                rdt = rdt_raw * 2e-6
                with ControlClient(ctl_path) as ctl:
                    for host in (a, b):  # warm-up
                        for op in host.ops.values():
                            timed(op, 50)
                    ctl.send({"cmd": "reset_stats"})
                    res: dict[str, tuple[list[float], list[float], list[float]]] = {
                        n: ([], [], []) for n in a.ops
                    }
                    for _ in range(rounds):
                        for name in a.ops:
                            budget = wire_bytes[name] * 10.0 / BAUD + RDT_COUNT[name] * rdt
                            ta = timed(a.ops[name], per_round)
                            tb = timed(b.ops[name], per_round)
                            res[name][0].extend(ta)
                            res[name][1].extend(tb)
                            res[name][2].append(statistics.median(ta) - budget - statistics.median(tb))
                    timing = ctl.send({"cmd": "state"})["timing"]
                for name, (ta, tb, residuals) in res.items():
                    budget = wire_bytes[name] * 10.0 / BAUD + RDT_COUNT[name] * rdt
                    residual = statistics.median(ta) - budget - statistics.median(tb)
                    med_a = statistics.median(ta)
                    print(
                        f"{rdt * 1e6:4.0f} {name:22} {wire_bytes[name]:5d} {us(budget)} {us(med_a)} "
                        f"{us(pct(ta, 0.99))} {us(statistics.median(tb))} {us(residual):>14} "
                        f"      [{us(min(residuals))}, {us(max(residuals))}]"
                    )
                print(
                    f"     simulator: {timing['count']} replies left {timing['median_us']:.1f} us (median), "
                    f"{timing['p99_us']:.1f} us (p99), {timing['max_us']:.1f} us (max) after their deadlines"
                )
        finally:
            stop(base)
    finally:
        stop(sim)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rounds", type=int, default=30)
    parser.add_argument("--per-round", type=int, default=40)
    parser.add_argument("--part", choices=("overhead", "wire", "both"), default="both")
    parser.add_argument("--responder", nargs=2, metavar=("TABLE", "PATH"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.responder:
        return responder_main(*args.responder)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"# {os.cpu_count()} CPUs, load average {load} at start")
    with tempfile.TemporaryDirectory() as tmp:
        if args.part in ("overhead", "both"):
            part_overhead(Path(tmp), args.rounds, args.per_round)
        if args.part in ("wire", "both"):
            part_wire(Path(tmp), args.rounds, args.per_round)
    return 0


if __name__ == "__main__":
    sys.exit(main())
