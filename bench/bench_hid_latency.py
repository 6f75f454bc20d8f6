"""How long after a report arrives is its event available to the daemon loop?

A writer thread sends 8-byte reports (Logitech nano-receiver layout, report ID 2) about every
0.5-1.5 ms over an AF_UNIX SOCK_SEQPACKET socket pair (one datagram per read, as hidraw) and stamps
each just before the send. Two readers, alternated A B A B over many rounds after a warm-up:

A  baseline: ``poll()`` + ``recv()`` on the socket, stamped when recv returns (the kernel wake-up
   and Python's floor: what any reader pays);
B  candidate: :class:`bridge.hid.source.HidrawSource` over a backend whose device reads the socket
   exactly as hidapi's Linux ``hid_read_timeout`` reads hidraw (``poll`` with the timeout, then
   ``read``), driven as the daemon loop drives it: ``wait(0.5)`` then ``drain()``; stamped when
   ``drain()`` returns the decoded event.

The figure is B - A (what the source adds), per round median and p99, and the ratio B / A. Target:
the source adds at most 1 ms. CPU time over wall time shows the readers block rather than spin.

Run: ``uv run python bench/bench_hid_latency.py [--rounds 10] [--reports 300]``
"""

from __future__ import annotations

import argparse
import random
import select
import socket
import statistics
import threading
import time
from typing import Any

from bridge.hid.select import parse_selector
from bridge.hid.source import HidrawSource

NANO = bytes.fromhex(
    "05010902a10185020901a1000509190129101500250195107501810205011601f826ff07750c95020930093181061581"
    "257f7508950109388106050c0a380295018106c0c0"
)


def report(i: int) -> bytes:
    dx = i % 2000 + 1
    return bytes([2, 0, 0, dx & 0xFF, (dx >> 8) & 0x0F, 0, 0, 0])


class SocketDevice:
    """``hidraw.device()`` semantics over a socket: poll with the timeout, then read (hidapi linux/hid.c)."""

    def __init__(self, sock: socket.socket) -> None:
        self._sock = sock
        self._poll = select.poll()
        self._poll.register(sock.fileno(), select.POLLIN)
        self._nonblocking = False

    def open_path(self, path: bytes) -> None:
        del path

    def set_nonblocking(self, v: int) -> int:
        self._nonblocking = bool(v)
        return 0

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        wait = timeout_ms if timeout_ms > 0 else (0 if self._nonblocking else -1)
        if not self._poll.poll(wait):
            return []
        return list(self._sock.recv(max_length))

    def get_report_descriptor(self) -> list[int]:
        return list(NANO)

    def close(self) -> None:
        """Nothing to release: the benchmark owns the socket."""


class SocketBackend:
    def __init__(self, sock: socket.socket) -> None:
        self._dev = SocketDevice(sock)

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, Any]]:
        return [{"path": b"/dev/hidraw0", "vendor_id": 0x046D, "product_id": 0xC534, "serial_number": "",
                 "manufacturer_string": "Logitech", "product_string": "USB Receiver", "usage_page": 1,
                 "usage": 2, "interface_number": 1, "bus_type": 1}]  # fmt: skip

    def device(self) -> SocketDevice:
        return self._dev


def writer(sock: socket.socket, n: int, sent: list[int], seed: int) -> None:
    rng = random.Random(seed)
    time.sleep(0.02)
    for i in range(n):
        time.sleep(rng.uniform(0.0005, 0.0015))
        sent[i] = time.perf_counter_ns()
        sock.send(report(i))


def run_baseline(n: int, seed: int) -> tuple[list[int], float]:
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    sent = [0] * n
    got = [0] * n
    poll = select.poll()
    poll.register(b.fileno(), select.POLLIN)
    t = threading.Thread(target=writer, args=(a, n, sent, seed))
    cpu0, wall0 = time.process_time(), time.perf_counter()
    t.start()
    k = 0
    while k < n:
        if poll.poll(500):
            b.recv(4096)
            got[k] = time.perf_counter_ns()
            k += 1
    t.join()
    cpu = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    a.close()
    b.close()
    return [g - s for g, s in zip(got, sent, strict=True)], cpu


def run_source(n: int, seed: int) -> tuple[list[int], float]:
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    sent = [0] * n
    got = [0] * n
    src = HidrawSource(parse_selector("046d:c534"), SocketBackend(b))
    src.open()
    t = threading.Thread(target=writer, args=(a, n, sent, seed))
    cpu0, wall0 = time.process_time(), time.perf_counter()
    t.start()
    k = 0
    while k < n:
        if src.wait(0.5):
            batch = src.drain()
            now = time.perf_counter_ns()
            for _ in batch.events:
                got[k] = now
                k += 1
    t.join()
    cpu = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    src.close()
    a.close()
    b.close()
    return [g - s for g, s in zip(got, sent, strict=True)], cpu


def p99(xs: list[int]) -> float:
    return statistics.quantiles(xs, n=100)[98]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--reports", type=int, default=300)
    args = ap.parse_args()
    run_baseline(50, 0)  # warm-up
    run_source(50, 0)
    base_med, src_med, added_med, added_p99, ratio, cpu_a, cpu_b = [], [], [], [], [], [], []
    for r in range(args.rounds):
        a, ca = run_baseline(args.reports, r)
        b, cb = run_source(args.reports, r)
        ma, mb = statistics.median(a), statistics.median(b)
        base_med.append(ma / 1000)
        src_med.append(mb / 1000)
        added_med.append((mb - ma) / 1000)
        added_p99.append((p99(b) - p99(a)) / 1000)
        ratio.append(mb / ma)
        cpu_a.append(ca)
        cpu_b.append(cb)

    def fmt(xs: list[float], unit: str = " us") -> str:
        return f"median {statistics.median(xs):.1f}{unit} (rounds {min(xs):.1f}..{max(xs):.1f})"

    print(f"hid latency: report sent -> event available to the loop; {args.rounds} rounds x {args.reports} "
          "reports, A/B alternated, SOCK_SEQPACKET + poll/read as hidapi's hid_read_timeout")  # fmt: skip
    print(f"  A baseline poll+recv          {fmt(base_med)}")
    print(f"  B HidrawSource wait+drain     {fmt(src_med)}")
    print(f"  added by the source (B - A)   {fmt(added_med)}; p99 difference {fmt(added_p99)}")
    print(f"  ratio B / A                   {fmt(ratio, 'x')}")
    print(
        f"  CPU / wall: A {statistics.median(cpu_a):.1%}, B {statistics.median(cpu_b):.1%}"
        " (blocking, no spin)"
    )
    worst = max(max(added_med), max(added_p99))
    verdict = "OK" if worst <= 1000 else "OVER"
    print(f"  target: the source adds <= 1000 us: worst round {worst:.1f} us -> {verdict}")


if __name__ == "__main__":
    main()
