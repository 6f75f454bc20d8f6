"""Benchmark of the MAVLink gimbal server: command -> goal on the wire, beside the control socket's.

The real daemon loop (200 Hz) steers two XL430-W250 on ``firmware-sim dxl`` (a separate process,
1 Mbit/s, wire timing on) through the real bus, with no trackball; the control socket and the MAVLink
server (``udpin:127.0.0.1:0``) serve the same command service. Rounds alternate (M S M S ...),
``--events`` gotos each, between two poses (so the target changes every time), at random moments off
the tick's phase:

- M: a ground station (pymavlink's ``mavutil``, system 255, MAVLink 2 over UDP) sends
  MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (1000) with a pitch and a yaw; from just before the send to the
  first write of goals whose target changed after it (``bus.write_goals`` returning, or a tick's
  ``cycle`` starting: its write goes out first). Also the COMMAND_ACK's round trip.
- S (baseline): a control-socket client sends ``goto`` (``bridge.frontends.socket.client``): from just
  before the request to that write; and the reply's round trip.

Both clients run in this process (the same conditions for both). Per path p50/p99/max over all rounds,
and the per-round ratio of the p50s M/S. Then the MAVLink server's own CPU over ``--idle`` seconds with
a ground station connected and nothing sent to it (its 10 + 5 + 1 Hz broadcasts): no busy wait.

    uv run python bench/bench_mavlink.py [--events 100] [--rounds 5] [--idle 5]

Where OPENBLAS_CORETYPE is set, this script re-runs itself once without it (it slows numpy's import).
"""

from __future__ import annotations

import os
import sys

if os.environ.get("OPENBLAS_CORETYPE"):
    env = dict(os.environ)
    env.pop("OPENBLAS_CORETYPE")
    os.execve(sys.executable, [sys.executable, *sys.argv], env)

os.environ.setdefault("MAVLINK20", "1")

import argparse
import dataclasses
import math
import random
import shutil
import statistics
import subprocess
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from bridge.clock import SystemClock
from bridge.config import Config
from bridge.daemon.inputs import ThreadedInput
from bridge.daemon.loop import Daemon, percentile
from bridge.frontends.mavlink.server import MavlinkServer
from bridge.frontends.mavlink.url import parse_mavlink_url
from bridge.frontends.socket.client import CtlClient
from bridge.frontends.socket.server import ControlSocketServer
from bridge.servo.bus import DxlBus

FSIM = str(Path(sys.executable).with_name("firmware-sim"))
POSES = ((10.0, 0.0), (14.0, 2.0))  # (pan, tilt) degrees, alternately


class Wire:
    """The times goals went on the wire right after the target changed (see the module's text)."""

    def __init__(self, daemon: Daemon) -> None:
        self.changed: list[float] = []
        self.cond = threading.Condition()
        bus: Any = daemon.bus
        write, cycle = bus.write_goals, getattr(bus, "cycle", None)

        def changed() -> bool:
            cmd = daemon.command
            return cmd is not None and cmd.target_changed

        def note() -> None:
            with self.cond:
                self.changed.append(time.monotonic())
                self.cond.notify_all()

        def write_goals(goals: Sequence[float]) -> bool:
            ok = write(goals)
            if changed():
                note()
            return bool(ok)

        def cycle_goals(goals: Sequence[float]) -> Any:
            if changed():
                note()
            return cycle(goals)

        bus.write_goals = write_goals  # the benchmark's probes on the wire
        if cycle is not None:
            bus.cycle = cycle_goals

    def count(self) -> int:
        with self.cond:
            return len(self.changed)

    def after(self, n: int, timeout: float = 1.0) -> float | None:
        with self.cond:
            if not self.cond.wait_for(lambda: len(self.changed) > n, timeout):
                return None
            return self.changed[n]


def mavlink_round(gcs: Any, wire: Wire, events: int) -> tuple[list[float], list[float]]:
    to_wire: list[float] = []
    acks: list[float] = []
    for k in range(events):
        pan, tilt = POSES[k % 2]
        n = wire.count()
        t0 = time.monotonic()
        gcs.mav.command_long_send(1, 154, 1000, 0, tilt, -pan, math.nan, math.nan, 0, 0, 1)
        w = wire.after(n)
        ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=2.0)
        t_ack = time.monotonic()
        if ack is None or ack.result != 0:
            raise RuntimeError(f"the MAVLink goto was not accepted: {ack}")
        acks.append(t_ack - t0)
        if w is not None:
            to_wire.append(w - t0)
        time.sleep(random.uniform(0.005, 0.02))  # off the tick phase
    return to_wire, acks


def socket_round(path: Path, wire: Wire, events: int) -> tuple[list[float], list[float]]:
    to_wire: list[float] = []
    replies: list[float] = []
    with CtlClient(path) as c:
        c.request({"cmd": "lease", "action": "request", "force": True})
        for k in range(events):
            pan, tilt = POSES[k % 2]
            n = wire.count()
            t0 = time.monotonic()
            reply = c.request({"cmd": "goto", "pan_deg": pan, "tilt_deg": tilt})
            t_reply = time.monotonic()
            if reply != {"ok": True}:
                raise RuntimeError(f"the socket goto was refused: {reply}")
            w = wire.after(n)
            replies.append(t_reply - t0)
            if w is not None:
                to_wire.append(w - t0)
            time.sleep(random.uniform(0.005, 0.02))
        c.request({"cmd": "lease", "action": "release"})
    return to_wire, replies


def fmt_ms(xs: list[float]) -> str:
    if not xs:
        return "no samples"
    return (
        f"p50 {percentile(xs, 50) * 1e3:6.2f} ms  p99 {percentile(xs, 99) * 1e3:6.2f} ms  "
        f"max {max(xs) * 1e3:6.2f} ms  (n = {len(xs)})"
    )


def thread_cpu(t: threading.Thread | None) -> float:
    if t is None or t.ident is None or not t.is_alive():
        return 0.0
    return time.clock_gettime(time.pthread_getcpuclockid(t.ident))


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--events", type=int, default=100, help="gotos per round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--idle", type=float, default=5.0, help="seconds of the idle CPU measurement")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="bench-mavlink-"))
    link = tmp / "dxl0"
    sim_args = [FSIM, "dxl", "--ids", "1,2", "--baud", "1000000", "--link", str(link), "--wire-timing"]
    sim = subprocess.Popen(sim_args, stdout=subprocess.PIPE, text=True)
    assert sim.stdout is not None
    assert sim.stdout.readline().startswith("ready ")
    base = Config().with_overrides(port=str(link))
    # the Bus Watchdog off and a 10 ms reply budget (the simulator is a Python process on a shared machine)
    cfg = dataclasses.replace(base, bus=dataclasses.replace(base.bus, watchdog_ms=0, usb_latency_ms=10.0))
    clock = SystemClock()
    daemon = Daemon(cfg, DxlBus(cfg.bus, cfg.joints, cfg.policy, clock), ThreadedInput(None), clock)
    daemon.open()
    wire = Wire(daemon)
    sock = tmp / "ctl.sock"
    ctl = ControlSocketServer(sock, daemon.service)
    ctl.start()
    server = MavlinkServer(
        daemon.service,
        cfg.mavlink,
        parse_mavlink_url("udpin:127.0.0.1:0"),
        lease_ttl=cfg.policy.lease_ttl_s,
    )
    server.start()
    loop_thread = threading.Thread(target=daemon.run, name="loop", daemon=True)
    loop_thread.start()
    port = int(server.where.rsplit(":", 1)[1])
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    load = os.getloadavg()
    print(f"# {os.cpu_count()} CPUs, load average {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} at start")
    try:
        gcs.mav.heartbeat_send(6, 8, 0, 0, 4)
        if gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=10.0) is None:
            raise RuntimeError("no HEARTBEAT from the rig")
        print(
            f"## command -> goal on the wire, {args.rounds} x {args.events} gotos per path, 200 Hz loop, "
            "2 x XL430-W250 at 1 Mbit/s, wire timing on"
        )
        mavlink_round(gcs, wire, 10)  # warm-up
        socket_round(sock, wire, 10)
        m_all: list[float] = []
        m_ack: list[float] = []
        s_all: list[float] = []
        s_reply: list[float] = []
        ratios: list[float] = []
        for r in range(args.rounds):
            m, ma = mavlink_round(gcs, wire, args.events)
            s, sr = socket_round(sock, wire, args.events)
            m_all += m
            m_ack += ma
            s_all += s
            s_reply += sr
            ratios.append(percentile(m, 50) / percentile(s, 50))
            print(f"  round {r + 1}: MAVLink {fmt_ms(m)}\n           socket  {fmt_ms(s)}")
        print(f"  M, MAVLink (pymavlink over UDP, DO_GIMBAL_MANAGER_PITCHYAW), send -> wire: {fmt_ms(m_all)}")
        print(f"  M, send -> COMMAND_ACK received: {fmt_ms(m_ack)}")
        print(f"  S, control socket client (baseline), send -> wire: {fmt_ms(s_all)}")
        print(f"  S, send -> reply received: {fmt_ms(s_reply)}")
        lo, hi = min(ratios), max(ratios)
        print(f"  p50 M/S per round: median {statistics.median(ratios):.2f}x [{lo:.2f}, {hi:.2f}]")
        gcs.mav.heartbeat_send(6, 8, 0, 0, 4)
        c0, w0 = thread_cpu(server._thread), time.monotonic()
        time.sleep(args.idle)
        c1, w1 = thread_cpu(server._thread), time.monotonic()
        share = 100 * (c1 - c0) / (w1 - w0)
        print(
            f"## the MAVLink server idle with a ground station connected: {share:.3f} % of a core over "
            f"{w1 - w0:.1f} s (its broadcasts at 10 + 5 + 1 Hz)"
        )
    finally:
        gcs.close()
        daemon.request_stop()
        loop_thread.join(5.0)
        server.close()
        ctl.close()
        sim.terminate()
        sim.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
