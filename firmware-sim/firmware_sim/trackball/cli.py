"""``firmware-sim trackball``: a simulated HID trackball under umockdev.

``firmware-sim trackball build --descriptor FILE (--script MOTION.jsonl | --recording REC.hid) --out DIR``
writes an umockdev testbed (see :mod:`firmware_sim.trackball.umockdev_fixture`);
``firmware-sim trackball build --scenario spacemouse|gamepad|joystick --out DIR`` writes one for a
simulated SpaceNavigator, DualShock 4 or change-only joystick playing its scripted motion
(:mod:`firmware_sim.trackball.scenarios`; ``firmware-sim trackball scenarios`` lists them, and
``scenarios --reports NAME`` prints one's device and timed reports as JSON lines, for a reader that plays
them without umockdev, such as ``bridge demo --device`` on its in-process fake device);
``firmware-sim trackball run DIR -- COMMAND ...`` runs COMMAND inside it with ``umockdev-run``, so the real
hidapi ``hidraw`` module sees the trackball, e.g. ``firmware-sim trackball run DIR -- bridge hid monitor``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

from firmware_sim.errors import SimInputError
from firmware_sim.trackball.descriptor_file import load_descriptor
from firmware_sim.trackball.encoder import ReportEncoder
from firmware_sim.trackball.motion import load_motion
from firmware_sim.trackball.recording import load_recording
from firmware_sim.trackball.scenario import reports_from_motion, reports_from_recording
from firmware_sim.trackball.scenarios import SCENARIOS
from firmware_sim.trackball.umockdev_fixture import FixtureDevice, umockdev_run_argv, write_fixture

DEFAULT_VID = 0x1209  # pid.codes test vendor
DEFAULT_PID = 0x0001


def _hex16(text: str) -> int:
    try:
        value = int(text, 16)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not hex (e.g. 047d)") from None
    if not 0 <= value <= 0xFFFF:
        raise argparse.ArgumentTypeError(f"{text!r} is outside 0000..ffff")
    return value


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = sub.add_parser("trackball", help="a simulated HID trackball (umockdev testbed)")
    tsub = p.add_subparsers(dest="trackball_command", metavar="TRACKBALL_COMMAND", required=True)

    b = tsub.add_parser("build", help="write an umockdev testbed that plays a motion script or recording")
    b.add_argument("--descriptor", type=Path, help="report descriptor: raw binary or hex text")
    src = b.add_mutually_exclusive_group(required=True)
    src.add_argument("--script", type=Path, help="motion as JSON lines {t, dx, dy, wheel, hwheel, buttons}")
    src.add_argument("--recording", type=Path, help="hid-recorder text file (R:, N:, I:, E: lines)")
    src.add_argument(
        "--scenario",
        choices=sorted(SCENARIOS),
        help="a simulated SpaceMouse, game pad or joystick with its own descriptor and scripted motion",
    )
    b.add_argument("--out", type=Path, required=True, help="directory for the testbed files")
    b.add_argument("--vid", type=_hex16, help="vendor ID, hex (default: the recording's, else 1209)")
    b.add_argument("--pid", type=_hex16, help="product ID, hex (default: the recording's, else 0001)")
    b.add_argument("--name", help="product string (default: the recording's N:, else 'Simulated Trackball')")
    b.add_argument(
        "--manufacturer",
        default=None,
        help="manufacturer (default: firmware-sim; none with --recording: its N: line is the full name)",
    )
    b.add_argument("--serial", default="", help="serial number string")
    b.add_argument("--interface", type=int, default=0, help="USB interface number (default 0)")
    b.add_argument("--node", type=int, default=0, help="hidraw node number N for /dev/hidrawN (default 0)")
    b.add_argument("--report-id", type=int, help="input report to encode (default: the one with X and Y)")
    b.add_argument(
        "--start-delay-ms",
        type=int,
        default=500,
        help="delay before the first report, from program start (500)",
    )
    b.add_argument("--min-gap-ms", type=int, default=1, help="minimum spacing of reports (1; see umockdev)")
    b.set_defaults(func=_build)

    sc = tsub.add_parser("scenarios", help="list the scenarios of 'build --scenario'")
    sc.add_argument(
        "--reports",
        metavar="NAME",
        choices=sorted(SCENARIOS),
        help="print that scenario's device and timed reports as JSON lines instead",
    )
    sc.set_defaults(func=_scenarios)

    r = tsub.add_parser("run", help="run COMMAND inside a testbed with umockdev-run")
    r.add_argument("fixture", type=Path, help="directory written by 'firmware-sim trackball build'")
    r.add_argument("cmd", nargs=argparse.REMAINDER, help="-- COMMAND [ARGS ...]")
    r.set_defaults(func=_run)


def check_out_dir(out: Path) -> None:
    """Refuse an ``--out`` that is not (and cannot become) a writable directory, before any work."""
    if out.exists() and not out.is_dir():
        raise SimInputError(f"--out {out}: exists and is not a directory")
    existing = out
    while not existing.exists():  # mkdir -p creates the missing part; the rest must be a directory
        existing = existing.parent
    if not existing.is_dir():
        raise SimInputError(f"--out {out}: {existing} is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise SimInputError(f"--out {out}: directory {existing} is not writable")


def _build(args: argparse.Namespace) -> int:
    for flag in ("start_delay_ms", "min_gap_ms", "node", "interface"):
        if getattr(args, flag) < 0:
            raise SimInputError(f"--{flag.replace('_', '-')} must be >= 0")
    check_out_dir(args.out)
    name = args.name
    vid, pid = args.vid, args.pid
    manufacturer = args.manufacturer
    if args.scenario is not None:
        if args.descriptor is not None or args.report_id is not None:
            raise SimInputError("--scenario brings its own descriptor: drop --descriptor/--report-id")
        scenario = SCENARIOS[args.scenario]
        descriptor = scenario.descriptor
        reports = scenario.reports()
        vid = scenario.vendor_id if vid is None else vid
        pid = scenario.product_id if pid is None else pid
        name = scenario.product if name is None else name
        manufacturer = scenario.manufacturer if manufacturer is None else manufacturer
    elif args.recording is not None:
        rec = load_recording(args.recording)
        if args.descriptor is not None:
            descriptor = load_descriptor(args.descriptor)
        elif rec.descriptor is not None:
            descriptor = rec.descriptor
        else:
            raise SimInputError(f"{args.recording}: no R: line; pass --descriptor")
        reports = reports_from_recording(rec, descriptor)
        vid = rec.vendor_id if vid is None else vid
        pid = rec.product_id if pid is None else pid
        name = rec.name if name is None else name
    else:
        if args.descriptor is None:
            raise SimInputError("--script needs --descriptor")
        descriptor = load_descriptor(args.descriptor)
        encoder = ReportEncoder(descriptor, args.report_id, str(args.descriptor))
        reports = reports_from_motion(load_motion(args.script), encoder)
    device = FixtureDevice(
        descriptor=descriptor,
        vendor_id=DEFAULT_VID if vid is None else vid,
        product_id=DEFAULT_PID if pid is None else pid,
        product=name or "Simulated Trackball",
        manufacturer=manufacturer
        if manufacturer is not None
        else ("" if args.recording is not None else "firmware-sim"),
        serial=args.serial,
        interface=args.interface,
        minor=args.node,
        reports=reports,
    )
    try:
        manifest = write_fixture(args.out, [device], args.start_delay_ms, args.min_gap_ms)
    except OSError as exc:
        raise SimInputError(f"--out {args.out}: cannot write the testbed: {exc.strerror or exc}") from None
    print(
        f"{manifest.parent}: {device.node} {device.vendor_id:04x}:{device.product_id:04x} "
        f"{len(reports)} reports"
    )
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    if args.reports is not None:
        sc = SCENARIOS[args.reports]
        page, usage = sc.collection_usage
        head = {
            "name": sc.name, "vendor_id": f"{sc.vendor_id:04x}", "product_id": f"{sc.product_id:04x}",
            "product": sc.product, "manufacturer": sc.manufacturer, "usage_page": page, "usage": usage,
            "descriptor": sc.descriptor.hex(), "duration": sc.duration,
        }  # fmt: skip
        print(json.dumps(head))
        for r in sc.reports():
            print(json.dumps({"t": round(r.t, 6), "data": r.data.hex()}))
        return 0
    for sc in SCENARIOS.values():
        print(
            f"{sc.name:<11} {sc.vendor_id:04x}:{sc.product_id:04x} {sc.manufacturer} {sc.product}, "
            f"{sc.duration:.1f} s: {sc.description}"
        )
    return 0


def _run(args: argparse.Namespace) -> int:
    cmd = list(args.cmd)
    if cmd and cmd[0] == "--":
        cmd = cmd[1:]
    if not cmd:
        raise SimInputError("run: no command after --")
    if not (args.fixture / "fixture.json").is_file():
        raise SimInputError(
            f"{args.fixture}: not a testbed directory "
            "(no fixture.json; 'firmware-sim trackball build' writes one)"
        )
    argv = umockdev_run_argv(args.fixture, cmd)
    if shutil.which(argv[0]) is None:
        raise SimInputError("umockdev-run not found: install umockdev (apt-get install umockdev)")
    return subprocess.run(argv, check=False).returncode
