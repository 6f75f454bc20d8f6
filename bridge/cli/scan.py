"""``bridge scan [--config FILE] [--port PATH] [--baud N | --all-bauds] [--protocol 1|2] [--json]``.

Finds every servo on the bus (Protocol 2.0: one broadcast ping per baud, listening until the replies
stop; Protocol 1.0: a ping to every ID) and prints one line per servo: ID, model name, model number,
firmware version and baud. ``--json``: a JSON list of objects with exactly the keys ``id``, ``model``,
``model_number``, ``firmware`` and ``baud``. Nothing found: an empty list (text: one line saying so) and
exit code 0; a port that cannot be opened: one line on stderr, exit code 1.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from typing import Any

from bridge.errors import DeviceError, InputError

from ._one_line import add_parser
from ._rig import add_rig_args, load_rig_config

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "scan",
        help="find every servo on a bus: ID, model, firmware, baud",
        description="Find every servo on a bus and print its ID, model, model number, firmware and baud.",
    )
    add_rig_args(p)
    p.add_argument("--all-bauds", action="store_true", help="try every baud the protocol's servos support")
    p.add_argument("--protocol", type=int, choices=(1, 2), help="Dynamixel protocol (default: bus.protocol)")
    p.add_argument(
        "--json", action="store_true", help="a JSON list of {id, model, model_number, firmware, baud}"
    )
    p.set_defaults(func=_run)


def format_table(rows: list[dict[str, Any]]) -> str:
    """The text output: a header and one aligned line per servo."""
    lines = [f"{'ID':>3}  {'model':<14} {'model number':>12}  {'firmware':>8}  {'baud':>8}"]
    for r in rows:
        lines.append(
            f"{r['id']:>3}  {r['model']:<14} {r['model_number']:>12}  {r['firmware']:>8}  {r['baud']:>8}"
        )
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:

    if args.all_bauds and args.baud is not None:
        raise InputError("--baud and --all-bauds: give one of them")
    cfg = load_rig_config(args)
    protocol = args.protocol if args.protocol is not None else cfg.bus.protocol

    from bridge.servo.interface import ServoBusError
    from bridge.servo.port import BusPort
    from bridge.servo.protocols import protocol_of
    from bridge.servo.scan import scan

    bauds = protocol_of(protocol).scan_bauds if args.all_bauds else (cfg.bus.baud,)
    port = BusPort(cfg.bus.port, bauds[0], usb_latency_s=cfg.bus.usb_latency_ms / 1000.0)
    start = time.monotonic()
    try:
        port.open()
        found = scan(port, protocol, bauds)
    except ServoBusError as exc:
        raise DeviceError(str(exc)) from None
    finally:
        port.close()
    log.info("scanned %d baud(s) in %.3f s", len(bauds), time.monotonic() - start)
    rows = [f.as_json() for f in found]
    if args.json:
        print(json.dumps(rows))
    elif rows:
        print(format_table(rows))
    else:
        rates = ", ".join(str(b) for b in bauds)
        print(f"no servo answered on {cfg.bus.port} (Protocol {protocol}.0 at {rates} bit/s)")
    return 0
