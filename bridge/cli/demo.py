"""``bridge demo [--device trackball|spacemouse|gamepad|joystick] [--duration S] [--plot OUT.png]``: the
daemon steering simulated servos from a simulated trackball (or SpaceMouse, game pad, joystick), on this
machine, with nothing to set up.

1. ``firmware-sim dxl`` (run as a command, never imported) serves two XL430-W250 servos with wire timing
   at 1 Mbit/s on a pseudo-terminal in a temporary directory.
2. A simulated trackball plays the built-in motion (:mod:`bridge.cli.demo_scenario`): under umockdev
   through the real hidapi ``hidraw`` backend when ``umockdev-run`` is installed (the daemon then runs as
   ``bridge run`` under ``firmware-sim trackball run``), otherwise through the in-process fake hidraw
   device (the daemon then runs in this process). It says which.
3. The real daemon steers; a live status line shows on a terminal; at the end a summary: ticks, achieved
   rate, input-to-wire latency p50 and p99, worst tracking error, CPU share.

``--device spacemouse|gamepad|joystick`` plays firmware-sim's scenario of that device instead (a
SpaceNavigator, a DualShock 4, a change-only joystick, with their real descriptors and report timing:
``firmware-sim trackball scenarios``), steering by rate; without umockdev the scenario's reports
(``firmware-sim trackball scenarios --reports NAME``) play through the in-process fake device.

Everything it started is stopped and its temporary files removed on every exit, Ctrl-C included.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib.util
import json
import logging
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType
from typing import IO, Any

from bridge.cli._say import say
from bridge.errors import DeviceError, InputError

from ._one_line import add_parser
from ._paths import atomic_output, check_output_path
from ._rig import positive_float

log = logging.getLogger(__name__)

DEFAULT_DURATION_S = 7.0
DEVICES = ("trackball", "spacemouse", "gamepad", "joystick")
SIM_INSTALL_HINT = (
    "bridge demo needs the simulators (the firmware-sim command), which are not installed: from the "
    "checkout run `uv run bridge demo` (uv installs them), or install them with `uv sync --extra sim` "
    "or `pip install ./firmware-sim`"
)
PLOT_INSTALL_HINT = (
    "--plot needs matplotlib, which is an optional extra: install it with `uv sync --extra plot` "
    "(or, from the checkout, `pip install '.[plot]'`)"
)


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "demo",
        help="the daemon steering simulated servos from a simulated trackball (no hardware needed)",
        description=(
            "Start firmware-sim's servos (2 x XL430-W250, wire timing, 1 Mbit/s) and a simulated trackball "
            "playing a built-in motion (a sweep right and up, a pan limit hit, a preset recall), run the "
            "real daemon against them, show a live status line and end with a summary (rate, input-to-wire "
            "latency p50/p99, tracking error, CPU). The trackball runs under umockdev through the real "
            "hidraw backend when umockdev-run is installed, otherwise through an in-process fake device."
        ),
    )
    p.add_argument(
        "--device",
        choices=DEVICES,
        default="trackball",
        help="what steers: the trackball (default), or a simulated SpaceMouse, game pad or joystick "
        "(rate control; firmware-sim's scenarios)",
    )
    p.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        metavar="S",
        help=f"how long the daemon steers (default {DEFAULT_DURATION_S:g}: the trackball's motion takes "
        "about 5 s; a device's scenario: its length and 1.5 s)",
    )
    p.add_argument("--plot", metavar="OUT.png", help="also plot target, commanded and present pan/tilt")
    p.add_argument(
        "--frame",
        choices=("auto", "level", "eye"),
        default=None,
        help="the trackball's frame (mapping.frame; default auto: level on this pan-tilt rig); eye is the "
        "lecture's arcball, whose long horizontal sweep lowers the tilt",
    )
    p.add_argument(
        "--fake-trackball",
        action="store_true",
        help="use the in-process fake device even when umockdev-run is installed",
    )
    from .run import add_realtime_arg

    add_realtime_arg(p)  # the daemon's loop under SCHED_FIFO, as bridge run --realtime
    p.set_defaults(func=_run)


def firmware_sim_command() -> str | None:
    """The ``firmware-sim`` executable: beside this Python (a venv), else on PATH."""
    beside = Path(sys.executable).with_name("firmware-sim")
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("firmware-sim")


@contextlib.contextmanager
def _terminate_on_sigterm() -> Iterator[None]:
    """SIGTERM ends the demo like Ctrl-C does (so the cleanup runs)."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _stop(proc: subprocess.Popen[Any], name: str) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            log.warning("%s did not stop; killing it", name)
            proc.kill()
            proc.wait()


def _start_servos(fsim: str, tmp: Path, stack: contextlib.ExitStack) -> Path:
    link = tmp / "dxl0"
    proc = subprocess.Popen(
        [
            fsim,
            "dxl",
            "--ids",
            "1,2",
            "--model",
            "XL430-W250",
            "--baud",
            "1000000",
            "--wire-timing",
            "--link",
            str(link),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    stack.callback(_stop, proc, "firmware-sim dxl")
    assert proc.stdout is not None
    line = _readline(proc.stdout, 20.0)
    if not line.startswith("ready "):
        err = proc.stderr.read() if proc.stderr and proc.poll() is not None else ""
        raise DeviceError(f"firmware-sim dxl did not start: {(err or line).strip() or 'no ready line'}")
    log.info("servos: %s", line.strip())
    return link


def _readline(stream: IO[str], timeout: float) -> str:
    out: list[str] = []
    th = threading.Thread(target=lambda: out.append(stream.readline()), daemon=True)
    th.start()
    th.join(timeout)
    return out[0] if out else ""


def _run(args: argparse.Namespace) -> int:
    fsim = firmware_sim_command()
    if fsim is None:
        raise InputError(SIM_INSTALL_HINT)
    if args.plot is not None and importlib.util.find_spec("matplotlib") is None:
        raise InputError(PLOT_INSTALL_HINT)
    plot_path = None if args.plot is None else check_output_path(args.plot, "--plot")
    umockdev = None if args.fake_trackball else shutil.which("umockdev-run")
    with contextlib.ExitStack() as stack, _terminate_on_sigterm():
        tmp = Path(tempfile.mkdtemp(prefix="bridge-demo-"))
        stack.callback(shutil.rmtree, tmp, ignore_errors=True)
        if args.device != "trackball":
            summary, mode = _run_device(args, fsim, umockdev, tmp, stack)
        else:
            link = _start_servos(fsim, tmp, stack)
            from bridge.cli.demo_scenario import demo_config
            from bridge.config import Config, dump_config

            cfg = _with_realtime(demo_config(Config(), link, tmp / "control.sock"), args)
            if args.frame is not None:
                cfg = dataclasses.replace(cfg, mapping=dataclasses.replace(cfg.mapping, frame=args.frame))
            config_file = tmp / "demo.toml"
            config_file.write_text(dump_config(cfg))
            duration = DEFAULT_DURATION_S if args.duration is None else args.duration
            if umockdev is not None:
                mode = "umockdev: the real hidapi hidraw backend reads a simulated SlimBlade-layout trackball"
                say(f"bridge demo: trackball via {mode}")
                summary = _run_under_umockdev(fsim, tmp, config_file, duration, tmp / "telemetry.csv", stack)
            else:
                mode = "the in-process fake hidraw device (umockdev-run is not installed)"
                say(f"bridge demo: trackball via {mode}")
                summary = _run_in_process(cfg, duration, tmp / "telemetry.csv")
        print(_summary_text(summary, mode, args.device))
        if plot_path is not None:
            with atomic_output(plot_path, "--plot", suffix=".png") as tmp_plot:
                _plot(tmp / "telemetry.csv", tmp_plot, args.device, args.frame)
            say(f"bridge demo: plot written to {args.plot}")
    return 0


def _with_realtime(cfg: Any, args: argparse.Namespace) -> Any:
    """``--realtime``: the daemon's loop under SCHED_FIFO, as ``bridge run --realtime`` runs it."""
    if args.realtime is None:
        return cfg
    return dataclasses.replace(cfg, daemon=dataclasses.replace(cfg.daemon, realtime_priority=args.realtime))


def _scenario_reports(fsim: str, name: str) -> tuple[dict[str, Any], list[tuple[float, bytes]]]:
    """A firmware-sim scenario's device (its header line) and its timed reports, from the command."""
    out = subprocess.run(
        [fsim, "trackball", "scenarios", "--reports", name], capture_output=True, text=True, check=False
    )
    if out.returncode != 0:
        raise DeviceError(f"firmware-sim trackball scenarios --reports {name} failed: {out.stderr.strip()}")
    lines = out.stdout.splitlines()
    head: dict[str, Any] = json.loads(lines[0])
    reports = [(float(r["t"]), bytes.fromhex(r["data"])) for r in map(json.loads, lines[1:])]
    return head, reports


def _run_device(
    args: argparse.Namespace, fsim: str, umockdev: str | None, tmp: Path, stack: contextlib.ExitStack
) -> tuple[dict[str, Any], str]:
    """The demo with a simulated SpaceMouse, game pad or joystick playing its scenario."""
    from bridge.cli.demo_scenario import device_demo_config
    from bridge.config import Config, dump_config

    head, reports = _scenario_reports(fsim, args.device)
    vid_pid = f"{head['vendor_id']}:{head['product_id']}"
    link = _start_servos(fsim, tmp, stack)
    cfg = _with_realtime(device_demo_config(Config(), link, tmp / "control.sock", args.device, vid_pid), args)
    config_file = tmp / "demo.toml"
    config_file.write_text(dump_config(cfg))
    duration = float(head["duration"]) + 1.5 if args.duration is None else args.duration
    what = f"a simulated {head['manufacturer']} {head['product']} ({vid_pid}, firmware-sim's {args.device})"
    telemetry = tmp / "telemetry.csv"
    if umockdev is not None:
        mode = f"umockdev: the real hidapi hidraw backend reads {what}"
        say(f"bridge demo: {args.device} via {mode}; it steers by rate")
        testbed = tmp / "device"
        build = subprocess.run(
            [fsim, "trackball", "build", "--scenario", args.device, "--start-delay-ms", "2000",
             "--out", str(testbed)],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        if build.returncode != 0:
            raise DeviceError(f"firmware-sim trackball build failed: {build.stderr.strip()}")
        return _run_daemon_under_umockdev(
            fsim, tmp, testbed, config_file, vid_pid, duration, telemetry, stack
        ), mode
    mode = f"the in-process fake hidraw device playing {what} (--fake-trackball, or no umockdev-run)"
    say(f"bridge demo: {args.device} via {mode}; it steers by rate")
    from bridge.hid import fake

    backend = fake.FakeHidBackend()
    path = backend.add_device(
        fake.FakeDeviceSpec(
            bytes.fromhex(head["descriptor"]), int(head["vendor_id"], 16), int(head["product_id"], 16),
            product=head["product"], manufacturer=head["manufacturer"],
            usages=((int(head["usage_page"]), int(head["usage"])),),
        )
    )  # fmt: skip

    def play() -> None:  # the motion starts once the daemon steers, as under umockdev
        start = time.monotonic() + 0.3
        for t, data in reports:
            backend.schedule(path, start + t, data)

    return _run_fake(cfg, vid_pid, duration, telemetry, backend, play), mode


def _run_under_umockdev(
    fsim: str, tmp: Path, config_file: Path, duration: float, telemetry: Path, stack: contextlib.ExitStack
) -> dict[str, Any]:
    from bridge.cli.demo_scenario import (
        DEMO_PRODUCT,
        DEMO_VID_PID,
        SLIMBLADE_DESCRIPTOR,
        demo_motion,
        motion_jsonl,
    )

    descriptor = tmp / "trackball-descriptor.txt"
    descriptor.write_text(SLIMBLADE_DESCRIPTOR.hex(" ") + "\n")
    script = tmp / "motion.jsonl"
    script.write_text(motion_jsonl(demo_motion()))
    vid, pid = DEMO_VID_PID.split(":")
    testbed = tmp / "trackball"
    build = subprocess.run(
        [
            fsim,
            "trackball",
            "build",
            "--descriptor",
            str(descriptor),
            "--script",
            str(script),
            "--vid",
            vid,
            "--pid",
            pid,
            "--name",
            DEMO_PRODUCT,
            "--start-delay-ms",
            "2000",
            "--out",
            str(testbed),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if build.returncode != 0:
        raise DeviceError(f"firmware-sim trackball build failed: {build.stderr.strip()}")
    return _run_daemon_under_umockdev(
        fsim, tmp, testbed, config_file, DEMO_VID_PID, duration, telemetry, stack
    )


def _run_daemon_under_umockdev(
    fsim: str,
    tmp: Path,
    testbed: Path,
    config_file: Path,
    hid: str,
    duration: float,
    telemetry: Path,
    stack: contextlib.ExitStack,
) -> dict[str, Any]:
    """``bridge run`` inside the testbed (``firmware-sim trackball run``), with the status line."""
    summary_file = tmp / "summary.json"
    argv = [
        fsim, "trackball", "run", str(testbed), "--",
        sys.executable, "-m", "bridge", "run", "--config", str(config_file), "--hid", hid,
        "--duration", repr(duration), "--telemetry", str(telemetry), "--summary", str(summary_file),
    ]  # fmt: skip
    daemon = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stack.callback(_stop, daemon, "the daemon")
    status = _StatusLine()
    watcher = threading.Thread(target=status.watch_socket, args=(tmp / "control.sock", daemon), daemon=True)
    watcher.start()
    try:
        _, err = daemon.communicate()
    finally:
        status.stop()
    if daemon.returncode != 0:
        last = [ln for ln in (err or "").splitlines() if ln.strip()]
        raise DeviceError(f"the daemon exited with {daemon.returncode}: {last[-1] if last else 'no message'}")
    summary: dict[str, Any] = json.loads(summary_file.read_text())
    return summary


def _run_in_process(cfg: Any, duration: float, telemetry: Path) -> dict[str, Any]:
    from bridge.cli.demo_scenario import DEMO_PRODUCT, SLIMBLADE_DESCRIPTOR, demo_motion
    from bridge.hid import fake

    backend = fake.FakeHidBackend()
    vid = int(cfg.input.device.split(":")[0], 16)
    pid = int(cfg.input.device.split(":")[1], 16)
    path = backend.add_device(
        fake.FakeDeviceSpec(SLIMBLADE_DESCRIPTOR, vid, pid, product=DEMO_PRODUCT, manufacturer="bridge")
    )

    def play() -> None:  # the motion starts once the daemon steers, as under umockdev
        start = time.monotonic() + 0.3
        for r in demo_motion():
            backend.schedule(path, start + r.t, bytes([r.buttons & 3, r.dx & 0xFF, r.dy & 0xFF, 0, 0]))

    return _run_fake(cfg, cfg.input.device, duration, telemetry, backend, play)


def _run_fake(
    cfg: Any, hid: str, duration: float, telemetry: Path, backend: Any, play: Callable[[], None]
) -> dict[str, Any]:
    """The daemon in this process on the fake hidraw ``backend``; ``play`` schedules the reports."""
    from bridge.cli.run import run_daemon

    summary_holder: dict[str, Any] = {}
    status = _StatusLine()
    result_file = Path(tempfile.mkdtemp(prefix="bridge-demo-summary-")) / "summary.json"
    try:
        watcher = threading.Thread(
            target=status.watch_socket, args=(Path(cfg.socket.path), None), daemon=True
        )
        watcher.start()
        run_daemon(
            cfg,
            hid=hid,
            duration=duration,
            telemetry=telemetry,
            summary=result_file,
            hid_backend=backend,
            on_start=play,
        )
        summary_holder = json.loads(result_file.read_text())
    finally:
        status.stop()
        shutil.rmtree(result_file.parent, ignore_errors=True)
    return summary_holder


class _StatusLine:
    """A live status line from the daemon's telemetry, on a terminal only."""

    def __init__(self) -> None:
        self.enabled = sys.stdout.isatty()
        self._stop = threading.Event()
        self._shown = False

    def watch_socket(self, path: Path, proc: subprocess.Popen[Any] | None) -> None:
        if not self.enabled:
            return
        from bridge.frontends.socket.client import CtlClient, CtlConnectionError

        deadline = time.monotonic() + 20.0
        while not self._stop.is_set() and time.monotonic() < deadline:
            if proc is not None and proc.poll() is not None:
                return
            try:
                client = CtlClient(path, timeout=1.0)
            except CtlConnectionError:
                time.sleep(0.1)
                continue
            last = 0.0
            with client:
                for rec in client.watch():
                    if self._stop.is_set():
                        break
                    now = time.monotonic()
                    if now - last >= 0.1:
                        last = now
                        self._show(rec)
            return

    def _show(self, rec: dict[str, Any]) -> None:
        def j(x: dict[str, float] | None) -> str:
            return "   -   /   -  " if x is None else f"{x['pan_deg']:7.1f}/{x['tilt_deg']:5.1f}"

        flags = " ".join(f for f in (rec.get("mode", ""), "HOLD" if rec.get("hold") else "") if f)
        text = (
            f"\r pan/tilt deg: target {j(rec.get('target'))}  goal {j(rec.get('goal'))}  present "
            f"{j(rec.get('present'))}  {rec.get('rate_hz', 0.0):5.1f} Hz  input {rec.get('input')}  {flags} "
        )
        sys.stdout.write(text)
        sys.stdout.flush()
        self._shown = True

    def stop(self) -> None:
        self._stop.set()
        if self._shown:
            sys.stdout.write("\n")
            sys.stdout.flush()
            self._shown = False


def _summary_text(s: dict[str, Any], mode: str, device: str = "trackball") -> str:
    def ms(key: str) -> str:
        v = s.get(key)
        return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f} ms"

    final = s.get("final") or {}
    present = final.get("present")
    where = (
        f"pan {present['pan_deg']:.2f} deg, tilt {present['tilt_deg']:.2f} deg"
        if isinstance(present, dict)
        else "unknown"
    )
    return "\n".join(
        [
            f"bridge demo: {s['ticks']} ticks in {s['duration_s']:.2f} s = {s['rate_hz']:.1f} Hz "
            f"({s['overruns']} overruns, jitter p99 {ms('jitter_p99_ms')})",
            f"  input-to-wire latency: p50 {ms('latency_p50_ms')}, p99 {ms('latency_p99_ms')} "
            f"over {s['latency_count']} {'trackball' if device == 'trackball' else device} batches",
            f"  worst tracking error {s['worst_tracking_deg']:.2f} deg; "
            f"CPU {100 * s['cpu_share']:.1f}% of a core; "
            f"{s.get('limit_violations', 0)} goals outside the joint limits",
            f"  ended at {where}",
            f"  servos: firmware-sim dxl, 2 x XL430-W250, 1 Mbit/s, wire timing; {device}: {mode}",
        ]
    )


def _plot(telemetry: Path, out: Path, device: str = "trackball", frame: str | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [ln.split(",") for ln in telemetry.read_text().splitlines()[1:] if ln]
    t = [float(r[0]) for r in rows]

    def col(i: int) -> list[float]:
        return [float(r[i]) if r[i] else math.nan for r in rows]

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for ax, (name, base) in zip(axes, (("pan", 1), ("tilt", 2)), strict=True):
        ax.plot(t, col(base), label="target", lw=1.0)
        ax.plot(t, col(base + 2), label="commanded (goal)", lw=1.5)
        ax.plot(t, col(base + 4), label="present", lw=1.0, ls="--")
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    what = f" ({device}: rate control)" if device != "trackball" else f" (frame {frame})" if frame else ""
    fig.suptitle(f"bridge demo{what}: target, commanded and present orientation")
    fig.tight_layout()
    fig.savefig(out, format="png", dpi=100)
    plt.close(fig)
