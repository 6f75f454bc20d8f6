"""Benchmark of the web console: the page's round trip (pointer event -> goal on the wire), and the
daemon loop's figures with and without a page connected.

The real daemon loop (200 Hz) steers two XL430-W250 on ``firmware-sim dxl`` (a separate process,
1 Mbit/s, wire timing on) through the real bus; the web console serves in its thread; the page runs in
a headless Chromium (Debian's, through /usr/bin/chromedriver). The loop runs on its own thread for the
whole benchmark.

**Part 1, round trip.** Rounds alternate (W S W S ...), ``--events`` moves each:

- W: mouse moves dispatched into Chromium through CDP (``Input.dispatchMouseEvent``: the browser's own
  input path), a drag on the virtual ball. From each move's ``event.timeStamp`` (the page's clock,
  mapped onto the daemon's monotonic clock by the lowest-round-trip ping of ``bridgeConsole.calibrate``)
  to the write of the goal it caused (``bus.write_goals`` returning, the first write whose target
  changed after it).
- S (baseline): the same ``ball`` messages over the control socket from a client thread, from just before
  ``sendall`` to that write.

**Part 2, the loop with a page.** A trackball (the in-process fake hidraw device fed at 125 Hz, read on the
real reader thread) steers throughout; rounds alternate A B C, ``--seconds`` each after 1 s to settle:

- A: no page (the browser shows about:blank);
- B: the console open in Chromium (telemetry at 30 Hz, pings, the page drawing), on this same machine;
- C: instead of a browser, a WebSocket client in another process that does what a page does on the
  wire (hello, state, every telemetry record read, a ping every 2 s): the server's cost alone.

Per round: ticks/s, overruns, jitter p99, input-to-wire latency p50/p99 (the loop's own figure: the
reader read the report -> its goal written), CPU of the loop and reader threads and of the console's
thread (``pthread_getcpuclockid``) as a share of one core, and Chromium's CPU (all its processes). Medians
over the rounds and the per-round ratios B/A and C/A.

    uv run python bench/bench_web.py [--events 100] [--rounds 3] [--seconds 5]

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
import asyncio
import dataclasses
import json
import random
import shutil
import statistics
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bridge.clock import SystemClock
from bridge.config import Config
from bridge.daemon.inputs import ThreadedInput
from bridge.daemon.loop import Daemon, LoopStats, percentile
from bridge.frontends.socket.client import CtlClient
from bridge.frontends.socket.server import ControlSocketServer
from bridge.frontends.web.server import WebConsole
from bridge.hid.fake import FakeDeviceSpec, FakeHidBackend
from bridge.hid.select import parse_selector
from bridge.hid.source import HidrawSource
from bridge.servo.bus import DxlBus

FSIM = str(Path(sys.executable).with_name("firmware-sim"))
CHROMEDRIVER = "/usr/bin/chromedriver"
SLIMBLADE = bytes.fromhex(
    "05010902a1010901a1000509190129021500250195027501810295017506810305010930093109381581257f7508950381"
    "060600ff1901290215002501950275018102950175068103c0c0"
)
CHROME_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--window-size=1280,1000",
)


class Feeder:
    """The fake trackball's reports at a rate: small back-and-forth motion (started for part 2)."""

    def __init__(self, hz: float) -> None:
        self.backend = FakeHidBackend()
        self.path = self.backend.add_device(FakeDeviceSpec(SLIMBLADE, 0x1209, 0x0001, product="bench ball"))
        self.period = 1.0 / hz
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="bench-feeder", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        t_next = time.monotonic()
        k = 0
        while not self._stop.is_set():
            delay = t_next - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            dx = 6 if (k // 40) % 2 == 0 else -6
            self.backend.push(self.path, bytes([0, dx & 0xFF, 0, 0, 0]))
            k += 1
            t_next += self.period

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


def thread_cpu(t: threading.Thread | None) -> float:
    if t is None or t.ident is None or not t.is_alive():
        return 0.0
    return time.clock_gettime(time.pthread_getcpuclockid(t.ident))


def chromium_cpu(profile: Path) -> float:
    """CPU seconds of every Chromium process using ``profile``."""
    tck = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                if str(profile).encode() not in fh.read():
                    continue
            with open(f"/proc/{pid}/stat") as fh:
                f = fh.read().rsplit(")", 1)[1].split()
            total += (int(f[11]) + int(f[12])) / tck
        except OSError:
            continue
    return total


class Wire:
    """The times goals went on the wire right after the target changed: ``write_goals`` returning (a
    write between ticks), or a tick's ``cycle`` starting (its write goes out first, then the read)."""

    def __init__(self, daemon: Daemon) -> None:
        self.changed: list[float] = []
        bus: Any = daemon.bus
        write, cycle = bus.write_goals, getattr(bus, "cycle", None)

        def changed() -> bool:
            cmd = daemon.command
            return cmd is not None and cmd.target_changed

        def write_goals(goals: Sequence[float]) -> bool:
            ok = write(goals)
            if changed():
                self.changed.append(time.monotonic())
            return bool(ok)

        def cycle_goals(goals: Sequence[float]) -> Any:
            if changed():
                self.changed.append(time.monotonic())
            return cycle(goals)

        bus.write_goals = write_goals  # the benchmark's probes on the wire
        if cycle is not None:
            bus.cycle = cycle_goals

    def next_after(self, n: int, timeout: float = 1.0) -> float | None:
        end = time.monotonic() + timeout
        while len(self.changed) <= n:
            if time.monotonic() > end:
                return None
            time.sleep(0.0005)
        return self.changed[n]


# -- part 1 ---------------------------------------------------------------------------------------------
def web_round(
    driver: Any, wire: Wire, events: int, rect: dict[str, float]
) -> tuple[list[float], list[float], str]:
    cal = driver.execute_async_script(
        "const done = arguments[0]; window.bridgeConsole.calibrate(40).then(done);"
    )
    offset = float(cal["offset_s"])
    cx, cy = rect["left"] + rect["width"] / 2, rect["top"] + rect["height"] / 2
    driver.execute_cdp_cmd("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": cx, "y": cy})
    n_log = len(driver.execute_script("return window.bridgeConsole.ballLog"))
    driver.execute_cdp_cmd(
        "Input.dispatchMouseEvent",
        {"type": "mousePressed", "x": cx, "y": cy, "button": "left", "buttons": 1, "clickCount": 1},
    )
    time.sleep(0.05)
    writes: list[float | None] = []
    for k in range(events):
        n = len(wire.changed)
        dx = 20 + 20 * (k % 2) + random.random()
        driver.execute_cdp_cmd(
            "Input.dispatchMouseEvent",
            {"type": "mouseMoved", "x": cx + dx, "y": cy - dx / 2, "button": "left", "buttons": 1},
        )
        writes.append(wire.next_after(n))
        time.sleep(random.uniform(0.005, 0.02))  # off the tick phase
    driver.execute_cdp_cmd(
        "Input.dispatchMouseEvent",
        {"type": "mouseReleased", "x": cx, "y": cy, "button": "left", "buttons": 0},
    )
    log = driver.execute_script("return window.bridgeConsole.ballLog")[n_log:]
    moves = [e for e in log if e["phase"] == "move" and e.get("event") in ("pointermove", "pointerrawupdate")]
    driver.execute_script("const b = document.getElementById('lease-release'); if (!b.hidden) b.click();")
    if len(moves) != events:
        raise RuntimeError(f"the page sent {len(moves)} pointer moves for {events} events")
    kinds = {e.get("event") for e in moves}
    pairs = [(m, w) for m, w in zip(moves, writes, strict=True) if w is not None]
    return (
        [w - (m["t"] / 1000.0 + offset) for m, w in pairs],
        [w - (m["sent"] / 1000.0 + offset) for m, w in pairs],
        ",".join(sorted(kinds)),
    )


def socket_round(path: Path, wire: Wire, events: int) -> list[float]:
    out: list[float] = []
    with CtlClient(path) as c:
        c.request({"cmd": "lease", "action": "request", "force": True})
        base = {"cmd": "ball", "width": 320.0, "height": 320.0}
        c.request({**base, "phase": "down", "px": 160.0, "py": 160.0})
        for k in range(events):
            n = len(wire.changed)
            dx = 20 + 20 * (k % 2) + random.random()
            t0 = time.monotonic()
            c.request({**base, "phase": "move", "px": 160.0 + dx, "py": 160.0 - dx / 2})
            w = wire.next_after(n)
            if w is not None:
                out.append(w - t0)
            time.sleep(random.uniform(0.005, 0.02))
        c.request({**base, "phase": "up"})
        c.request({"cmd": "lease", "action": "release"})
    return out


# -- part 2 ---------------------------------------------------------------------------------------------
def page_client(url: str) -> int:
    """``--page-client URL``: what a page does on the wire, without a browser (run as a process)."""
    import aiohttp

    async def run() -> None:
        async with aiohttp.ClientSession() as s, s.ws_connect(url.replace("http", "ws", 1) + "ws") as ws:
            await ws.send_json({"cmd": "hello"})
            await ws.send_json({"cmd": "state", "id": 1})
            next_ping = time.monotonic()
            print("connected", flush=True)
            while True:
                if time.monotonic() >= next_ping:
                    await ws.send_json({"cmd": "ping", "id": "p"})
                    next_ping += 2.0
                msg = await ws.receive(timeout=5.0)
                if msg.type != aiohttp.WSMsgType.TEXT:
                    return
                json.loads(msg.data)

    asyncio.run(run())
    return 0


@dataclasses.dataclass
class Probe:
    daemon: Daemon
    loop_thread: threading.Thread
    reader: threading.Thread | None
    console: WebConsole
    profile: Path

    def cpu(self) -> tuple[float, float, float, float]:
        server = self.console._thread  # the console's serving thread, for its CPU
        return (
            thread_cpu(self.loop_thread),
            thread_cpu(self.reader),
            thread_cpu(server),
            chromium_cpu(self.profile),
        )


def loop_round(probe: Probe, seconds: float) -> dict[str, float]:
    d = probe.daemon
    c0 = probe.cpu()
    w0 = time.monotonic()
    d.stats = LoopStats(started_at=w0, cpu_start=time.process_time())
    time.sleep(seconds)
    stats = d.stats
    wall = time.monotonic() - w0
    c1 = probe.cpu()
    lat = list(stats.latency)
    jit = list(stats.jitter)
    return {
        "rate": stats.ticks / wall,
        "overruns": float(stats.overruns),
        "jit_p99": percentile(jit, 99) * 1e3,
        "lat_p50": percentile(lat, 50) * 1e3,
        "lat_p99": percentile(lat, 99) * 1e3,
        "loop_cpu": (c1[0] - c0[0] + c1[1] - c0[1]) / wall,
        "web_cpu": (c1[2] - c0[2]) / wall,
        "chromium_cpu": (c1[3] - c0[3]) / wall,
    }


def fmt_ms(xs: list[float]) -> str:
    if not xs:
        return "no samples"
    return (
        f"p50 {percentile(xs, 50) * 1e3:6.2f} ms  p99 {percentile(xs, 99) * 1e3:6.2f} ms  "
        f"max {max(xs) * 1e3:6.2f} ms  (n = {len(xs)})"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--events", type=int, default=100, help="pointer moves per round in part 1")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=5.0, help="length of a part-2 round")
    ap.add_argument("--page-client", metavar="URL", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.page_client:
        return page_client(args.page_client)
    if shutil.which("chromium") is None or not os.path.exists(CHROMEDRIVER):
        print("needs Debian's chromium and chromium-driver: apt-get install chromium chromium-driver")
        return 2
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    tmp = Path(tempfile.mkdtemp(prefix="bench-web-"))
    link = tmp / "dxl0"
    sim_args = [FSIM, "dxl", "--ids", "1,2", "--baud", "1000000", "--link", str(link), "--wire-timing"]
    sim = subprocess.Popen(sim_args, stdout=subprocess.PIPE, text=True)
    assert sim.stdout is not None
    assert sim.stdout.readline().startswith("ready ")
    base = Config().with_overrides(port=str(link))
    # the Bus Watchdog off (the benchmark pauses between rounds while the browser navigates) and a 10 ms
    # reply budget (the simulator is a Python process on a shared machine)
    cfg = dataclasses.replace(base, bus=dataclasses.replace(base.bus, watchdog_ms=0, usb_latency_ms=10.0))
    clock = SystemClock()
    feeder = Feeder(125.0)
    src = HidrawSource(
        parse_selector("1209:0001"),
        feeder.backend,
        clock,
        access=feeder.backend.access,
        exists=feeder.backend.exists,
    )
    src.open()
    driver_in = ThreadedInput(src)
    daemon = Daemon(cfg, DxlBus(cfg.bus, cfg.joints, cfg.policy, clock), driver_in, clock)
    daemon.open()
    wire = Wire(daemon)
    sock = tmp / "ctl.sock"
    ctl = ControlSocketServer(sock, daemon.service)
    ctl.start()
    console = WebConsole(daemon.service, daemon.config, "127.0.0.1", 0)
    console.start()
    loop_thread = threading.Thread(target=daemon.run, name="loop", daemon=True)
    loop_thread.start()
    profile = tmp / "chromium"
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(shutil.which("chromium"))
    for a in (*CHROME_ARGS, f"--user-data-dir={profile}"):
        opts.add_argument(a)
    browser = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    client: subprocess.Popen[str] | None = None
    load = os.getloadavg()
    print(f"# {os.cpu_count()} CPUs, load average {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} at start")

    def open_page() -> None:
        browser.get(console.url)
        end = time.monotonic() + 20
        while not browser.execute_script(
            "const c = window.bridgeConsole; return !!(c && c.connected && c.record)"
        ):
            if time.monotonic() > end:
                raise RuntimeError("the page did not connect")
            time.sleep(0.05)

    try:
        # part 1
        open_page()
        rect = browser.execute_script(
            "const r = document.getElementById('ball').getBoundingClientRect();"
            "return {left: r.left, top: r.top, width: r.width, height: r.height};"
        )
        print(
            f"## part 1: pointer event -> goal on the wire, {args.rounds} x {args.events} moves per path, "
            "200 Hz loop, 2 x XL430-W250 at 1 Mbit/s, wire timing on"
        )
        web_round(browser, wire, 10, rect)  # warm-up
        socket_round(sock, wire, 10)
        web_all: list[float] = []
        sent_all: list[float] = []
        sock_all: list[float] = []
        ratios: list[float] = []
        kind = ""
        for r in range(args.rounds):
            w, sent, kind = web_round(browser, wire, args.events, rect)
            s = socket_round(sock, wire, args.events)
            web_all += w
            sent_all += sent
            sock_all += s
            ratios.append(percentile(w, 50) / percentile(s, 50))
            print(f"  round {r + 1}: web {fmt_ms(w)}\n           socket {fmt_ms(s)}")
        print(f"  W, browser page ({kind} events dispatched through CDP), event -> wire: {fmt_ms(web_all)}")
        print(f"  W, the page's send -> wire (WebSocket, console, loop, bus): {fmt_ms(sent_all)}")
        print(f"  S, control socket client (baseline), send -> wire: {fmt_ms(sock_all)}")
        lo, hi = min(ratios), max(ratios)
        print(f"  p50 W/S per round: median {statistics.median(ratios):.2f}x [{lo:.2f}, {hi:.2f}]")

        # part 2
        feeder.start()
        probe = Probe(daemon, loop_thread, driver_in._thread, console, profile)
        print(f"## part 2: the loop with the trackball at 125 Hz, {args.rounds} rounds x {args.seconds:g} s;")
        print("   A no page, B the page in Chromium (same machine), C a page's traffic from another process")
        print(
            f"{'round':>5} {'':>2} {'ticks/s':>8} {'overr':>5} {'jit p99':>8} {'lat p50':>8} {'p99':>6} "
            f"{'loop CPU %':>10} {'web CPU %':>9} {'chromium %':>10}"
        )
        results: dict[str, list[dict[str, float]]] = {"A": [], "B": [], "C": []}
        setups: dict[str, Callable[[], None]] = {}

        def stop_client() -> None:
            nonlocal client
            if client is not None:
                client.terminate()
                client.wait()
                client = None

        def setup_a() -> None:
            stop_client()
            browser.get("about:blank")

        def setup_b() -> None:
            stop_client()
            open_page()

        def setup_c() -> None:
            nonlocal client
            browser.get("about:blank")
            client = subprocess.Popen(
                [sys.executable, __file__, "--page-client", console.url], stdout=subprocess.PIPE, text=True
            )
            assert client.stdout is not None
            assert client.stdout.readline().strip() == "connected"

        setups = {"A": setup_a, "B": setup_b, "C": setup_c}
        setup_b()
        time.sleep(1.0)
        loop_round(probe, 1.0)  # warm-up
        for r in range(args.rounds):
            for kind in ("A", "B", "C"):
                setups[kind]()
                time.sleep(1.0)
                res = loop_round(probe, args.seconds)
                results[kind].append(res)
                print(
                    f"{r + 1:>5} {kind:>2} {res['rate']:8.1f} {res['overruns']:5.0f} {res['jit_p99']:8.3f} "
                    f"{res['lat_p50']:8.3f} {res['lat_p99']:6.3f} {100 * res['loop_cpu']:10.2f} "
                    f"{100 * res['web_cpu']:9.2f} {100 * res['chromium_cpu']:10.1f}"
                )
        stop_client()
        med = {k: {f: statistics.median(x[f] for x in v) for f in v[0]} for k, v in results.items()}
        print("## medians over the rounds")
        for k in ("A", "B", "C"):
            m = med[k]
            print(
                f"  {k}: {m['rate']:.1f} ticks/s, jitter p99 {m['jit_p99']:.3f} ms, input-to-wire p50 "
                f"{m['lat_p50']:.3f} ms p99 {m['lat_p99']:.3f} ms, loop CPU {100 * m['loop_cpu']:.2f}%,"
            )
            web, chromium = 100 * m["web_cpu"], 100 * m["chromium_cpu"]
            print(f"     console thread {web:.2f}%, chromium {chromium:.1f}% of a core")
        for k in ("B", "C"):
            for f, name in (("lat_p50", "latency p50"), ("lat_p99", "latency p99"), ("loop_cpu", "loop CPU")):
                rs = [b[f] / a[f] for a, b in zip(results["A"], results[k], strict=True)]
                print(f"  {k}/A {name}: median {statistics.median(rs):.2f}x [{min(rs):.2f}, {max(rs):.2f}]")
    finally:
        if client is not None:
            client.terminate()
            client.wait()
        browser.quit()
        feeder.stop()
        daemon.request_stop()
        loop_thread.join(5.0)
        console.close()
        ctl.close()
        sim.terminate()
        sim.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
