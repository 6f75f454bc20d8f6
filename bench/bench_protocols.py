"""Benchmark of the protocol servers: a VISCA over IP command (and a rotctld one) to its goal on the
wire, beside the control socket's, measured in the same run.

The daemon is built as ``bridge run`` builds it (``bridge.daemon.build.build_daemon``: the real loop at
200 Hz, the real bus on ``firmware-sim dxl`` with wire timing, 2 x XL430-W250 at 1 Mbit/s, no trackball)
with three front ends: the control socket, the VISCA over IP server and the rotctld server. Rounds
alternate (V R S V R S ...), ``--events`` moves each, a random 5-20 ms apart (off the tick's phase):

- V: VISCA AbsolutePosition datagrams from a UDP socket on 127.0.0.1 (each answered by its ACK before
  the next);
- R: rotctld ``P az el`` lines on one TCP connection (each answered ``RPRT 0`` before the next);
- S (the baseline): ``goto`` over the control socket from a client thread (``bridge ctl``'s path).

Each event is timed from just before its ``sendto``/``sendall`` to the write of the goal it caused
(``bus.write_goals`` returning, the first write after it whose target changed). The targets alternate
between two poses 10 deg apart, so every event changes the target. Per kind: p50, p99, max over all
events of its rounds; the ratios V/S and R/S of the per-round medians.

    uv run python bench/bench_protocols.py [--events 200] [--rounds 4]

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
import contextlib
import math
import random
import socket
import statistics
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bridge.config import Config, parse_allow
from bridge.daemon.build import build_daemon, tick_tolerance
from bridge.daemon.commands.service import CommandService
from bridge.daemon.loop import Daemon, percentile
from bridge.frontends.rotctld.server import RotatorSettings, RotctldServer
from bridge.frontends.socket.client import CtlClient
from bridge.frontends.socket.server import ControlSocketServer
from bridge.frontends.visca.framing import encode_packet
from bridge.frontends.visca.messages import encode_nibbles
from bridge.frontends.visca.server import ViscaServer
from bridge.frontends.visca.units import ViscaUnits

FSIM = str(Path(sys.executable).with_name("firmware-sim"))
LOOPBACK = parse_allow(["127.0.0.0/8"])


class Wire:
    """The times goals went on the wire right after the target changed (``write_goals`` returning)."""

    def __init__(self, daemon: Daemon) -> None:
        self.changed: list[float] = []
        bus: Any = daemon.bus
        write = bus.write_goals

        def write_goals(goals: Sequence[float]) -> bool:
            ok = write(goals)
            cmd = daemon.command
            if cmd is not None and cmd.target_changed:
                self.changed.append(time.monotonic())
            return bool(ok)

        bus.write_goals = write_goals  # the benchmark's probe on the wire

    def next_after(self, n: int, timeout: float = 1.0) -> float | None:
        end = time.monotonic() + timeout
        while len(self.changed) <= n:
            if time.monotonic() > end:
                return None
            time.sleep(0.0002)
        return self.changed[n]


def pan_of(k: int) -> float:
    return 5.0 if k % 2 == 0 else -5.0


def timed(wire: Wire, events: int, send: Callable[[int], None]) -> list[float]:
    """``send(k)`` for each event; the latency of each to its goal on the wire (s)."""
    out: list[float] = []
    for k in range(events):
        n = len(wire.changed)
        t0 = time.monotonic()
        send(k)
        w = wire.next_after(n)
        if w is not None:
            out.append(w - t0)
        time.sleep(random.uniform(0.005, 0.02))
    return out


def visca_round(port: int, wire: Wire, events: int) -> list[float]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(2.0)
        sock.sendto(bytes.fromhex("020000010000000101"), ("127.0.0.1", port))  # RESET, as clients start
        sock.recv(64)

        def send(k: int) -> None:
            units = round(-pan_of(k) * 14.4)  # Sony's sign: right positive
            body = b"\x81\x01\x06\x02\x18\x18" + encode_nibbles(units) + encode_nibbles(0) + b"\xff"
            sock.sendto(encode_packet(0x0100, k + 2, body), ("127.0.0.1", port))
            while True:  # the ACK of this one (an earlier move's completion may come first)
                got = sock.recv(64)
                if got[8:] == b"\x90\x41\xff" and int.from_bytes(got[4:8], "big") == k + 2:
                    return
                if got[8:] != b"\x90\x51\xff":
                    raise RuntimeError(f"VISCA answered {got.hex(' ')}")

        return timed(wire, events, send)


def rotctld_round(port: int, wire: Wire, events: int) -> list[float]:
    with socket.create_connection(("127.0.0.1", port), timeout=2.0) as conn:

        def send(k: int) -> None:
            conn.sendall(f"P {(-pan_of(k)) % 360.0:.6f} 0.000000\n".encode())  # az = 0 - pan
            got = b""
            while not got.endswith(b"\n"):
                got += conn.recv(64)
            if got != b"RPRT 0\n":
                raise RuntimeError(f"rotctld answered {got!r}")

        return timed(wire, events, send)


def socket_round(path: Path, wire: Wire, events: int) -> list[float]:
    with CtlClient(path) as c:

        def send(k: int) -> None:
            reply = c.request({"cmd": "goto", "pan_deg": pan_of(k), "tilt_deg": 0.0})
            if reply != {"ok": True}:
                raise RuntimeError(f"the control socket answered {reply}")

        return timed(wire, events, send)


def free_lease(path: Path) -> None:
    """Whoever steered last lets go: the next round's client takes the lease at its first command."""
    with CtlClient(path) as c:
        c.request({"cmd": "lease", "action": "request", "force": True})
        c.request({"cmd": "lease", "action": "release"})


def fmt_ms(xs: list[float]) -> str:
    if not xs:
        return "no samples"
    return (
        f"p50 {percentile(xs, 50) * 1e3:6.3f} ms  p99 {percentile(xs, 99) * 1e3:6.3f} ms  "
        f"max {max(xs) * 1e3:6.2f} ms  (n = {len(xs)})"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--events", type=int, default=200, help="moves per round")
    ap.add_argument("--rounds", type=int, default=4)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-protocols-"))
    link = tmp / "dxl0"
    sim = subprocess.Popen([FSIM, "dxl", "--ids", "1,2", "--baud", "1000000", "--link", str(link),
                            "--wire-timing"], stdout=subprocess.PIPE, text=True)  # fmt: skip
    assert sim.stdout is not None
    assert sim.stdout.readline().startswith("ready ")
    cfg = Config().with_overrides(port=str(link))
    sock_path = tmp / "ctl.sock"
    servers: dict[str, Any] = {}

    def control_socket(service: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        srv = ControlSocketServer(sock_path, service)
        srv.start()
        stack.callback(srv.close)

    def visca(service: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        srv = ViscaServer(service, "127.0.0.1", 0, allow=LOOPBACK, units=ViscaUnits(),
                          tolerance=tick_tolerance(config), arrival_timeout=2.0)  # fmt: skip
        srv.start()
        stack.callback(srv.close)
        servers["V"] = srv

    def rotctld(service: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        srv = RotctldServer(service, "127.0.0.1", 0, allow=LOOPBACK, settings=RotatorSettings())
        srv.start()
        stack.callback(srv.close)
        servers["R"] = srv

    load = os.getloadavg()
    print(f"# {os.cpu_count()} CPUs, load average {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} at start")
    print(
        f"## command -> goal on the wire, daemon loop at {cfg.motion.rate_hz:g} Hz, 2 x XL430-W250 at "
        f"1 Mbit/s, wire timing on; {args.rounds} rounds x {args.events} moves; V = VISCA over IP, "
        "R = rotctld, S = control socket (baseline)"
    )
    results: dict[str, list[list[float]]] = {"V": [], "R": [], "S": []}
    try:
        with contextlib.ExitStack() as stack:
            parts = build_daemon(stack, cfg, front_ends=[control_socket, visca, rotctld])
            parts.start()
            daemon = parts.daemon
            loop = threading.Thread(target=daemon.run, kwargs={"duration": None}, daemon=True)
            loop.start()
            wire = Wire(daemon)
            rounds: dict[str, Callable[[int], list[float]]] = {
                "V": lambda n: visca_round(servers["V"].address[1], wire, n),
                "R": lambda n: rotctld_round(servers["R"].address[1], wire, n),
                "S": lambda n: socket_round(sock_path, wire, n),
            }
            try:
                for kind in "VRS":  # warm-up
                    free_lease(sock_path)
                    rounds[kind](20)
                for r in range(args.rounds):
                    for kind in "VRS":
                        free_lease(sock_path)
                        got = rounds[kind](args.events)
                        results[kind].append(got)
                        print(f"  round {r + 1} {kind}: {fmt_ms(got)}", flush=True)
            finally:
                daemon.request_stop("benchmark done")
                loop.join(10.0)
    finally:
        sim.terminate()
        sim.wait()
    print("## over all rounds")
    med = {k: [statistics.median(x) for x in v] for k, v in results.items()}
    for kind, name in (("V", "VISCA over IP"), ("R", "rotctld"), ("S", "control socket")):
        print(f"  {kind} {name:15s} {fmt_ms([x for xs in results[kind] for x in xs])}")
    for kind in "VR":
        ratios = [a / b for a, b in zip(med[kind], med["S"], strict=True)]
        print(
            f"  {kind}/S p50 per round: median {statistics.median(ratios):.2f}x "
            f"[{min(ratios):.2f}, {max(ratios):.2f}]"
        )
    missing = sum(args.events - len(x) for v in results.values() for x in v)
    if missing:
        print(f"  ({missing} events saw no goal on the wire within 1 s)")
    return 0 if not any(math.isnan(x) for v in med.values() for x in v) else 1


if __name__ == "__main__":
    raise SystemExit(main())
