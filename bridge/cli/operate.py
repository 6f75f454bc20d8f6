"""``bridge operate``: steer remote gimbals with this machine's trackball, over Zenoh.

    bridge operate [--config FILE] [--hid SELECTOR] --remote KEY [--remote KEY]... [--client NAME]
                   [--zenoh-connect ENDPOINT]... [--zenoh-listen ENDPOINT]... [--zenoh-config FILE]
                   [--duration S] [--summary OUT.json]

Every ``--remote`` key without a wildcard is steered: the trackball's input goes to ``KEY/input`` of each
(several keys: the gimbals move together). A key with a wildcard (``site/*``, ``site/**``) is watched:
the telemetry of every rig under it shows on the status line. With only wildcard keys no trackball is
opened. The status line (a live line on a terminal, one line a second otherwise) shows each rig's
present pan/tilt, its input state and who holds control. SIGINT/SIGTERM stop it (exit 0, as the
daemons), and so does ``--duration``. The operator's name in the lease is ``--client``, else
``remote.client``, else ``operate:USER@HOST``; the gimbal calls it ``remote:NAME``.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from types import FrameType
from typing import TYPE_CHECKING, Any

from bridge.cli._say import say

from ._one_line import add_parser
from ._remote import add_zenoh_args, client_name, fleet_key, remote_config
from ._rig import positive_float

if TYPE_CHECKING:
    from bridge.frontends.remote.operator import Operator

log = logging.getLogger(__name__)

#: How long the operator waits for its gimbals to listen before it reads the trackball anyway.
CONNECT_WAIT_S = 2.0


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "operate",
        help="steer remote gimbals with this machine's trackball (Zenoh)",
        description=(
            "Publish this machine's trackball to the gimbals of the --remote keys (bridge run --remote "
            "KEY on their machines) and show their telemetry on a live status line. Several keys steer "
            "several gimbals together; a key with a wildcard (site/*) watches a fleet. docs/remote.md."
        ),
    )
    p.add_argument(
        "--config", metavar="FILE", help="config whose [remote] table and input.device to use (TOML)"
    )
    p.add_argument(
        "--hid", metavar="SELECTOR", help="the trackball (as bridge hid takes it; default input.device)"
    )
    p.add_argument(
        "--remote",
        action="append",
        required=True,
        type=fleet_key,
        metavar="KEY",
        help="a gimbal's key to steer, or a key with a wildcard to watch (repeatable)",
    )
    p.add_argument("--client", type=client_name, metavar="NAME", help="this operator's name in the lease")
    add_zenoh_args(p, listen=True)
    p.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds (exit 0)")
    p.add_argument(
        "--summary", metavar="OUT.json", help="write what was sent and the rigs' last telemetry as JSON"
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from bridge.clock import SystemClock
    from bridge.daemon.build import make_hid, open_hid
    from bridge.frontends.remote.protocol import InputEncoder, has_wildcard
    from bridge.frontends.remote.session import (
        boot_id,
        close_session,
        default_client,
        open_session,
        session_config,
    )

    from ._paths import check_output_path
    from ._rig import load_rig_config

    cfg = load_rig_config(args)
    steer = [k for k in dict.fromkeys(args.remote) if not has_wildcard(k)]
    watch = [k for k in dict.fromkeys(args.remote) if has_wildcard(k)]
    selector = None
    if steer:
        from bridge.hid.select import parse_selector

        selector = args.hid if args.hid is not None else cfg.input.device
        parse_selector(selector)  # a bad selector: exit 2 before anything opens
    summary = None if args.summary is None else check_output_path(args.summary, "--summary")
    rcfg = remote_config(args, cfg)
    zc = session_config(rcfg)  # Zenoh missing, a bad file or endpoint: exit 2
    client = args.client or rcfg.client or default_client("operate")
    clock = SystemClock()
    stop = threading.Event()
    with contextlib.ExitStack() as stack:
        session = open_session(zc)
        stack.callback(close_session, session)
        from bridge.frontends.remote.operator import Operator, run_operator

        op = Operator(session, steer, watch, clock)
        op.start()
        stack.callback(op.close)
        if steer and not op.wait_matched(CONNECT_WAIT_S):
            missing = [k for k, ok in op.matched().items() if not ok]
            log.warning("no gimbal listens on %s yet; sending anyway", ", ".join(missing))
        source = None
        if selector is not None:
            source = make_hid(selector, clock)
            open_hid(source)  # a trackball not plugged in yet is waited for
            stack.callback(source.close)
        encoder = InputEncoder(
            client,
            uuid.uuid4().hex[:16],
            boot=boot_id(),
            input_ok=source is not None and source.connected,
        )
        status = _StatusLine(op, client)
        stack.callback(status.stop)
        with _stop_on_signals(stop) as signals:
            if steer:
                say(f"bridge operate: steering {', '.join(steer)} as {client}")
            if watch:
                say(f"bridge operate: watching {', '.join(watch)}")
            run_operator(
                op,
                source,
                encoder,
                clock,
                heartbeat_s=rcfg.heartbeat_s,
                duration=args.duration,
                stop=stop,
                on_status=status.update,
            )
        stop_reason = signal.Signals(signals[0]).name if signals else "duration"
        if summary is not None:
            from ._rig import write_summary

            s = op.stats
            write_summary(
                summary,
                {
                    "client": client,
                    "session": encoder.session,
                    "steer": steer,
                    "watch": watch,
                    "stop": stop_reason,
                    "messages": encoder.seq,
                    "batches": s.batches,
                    "heartbeats": s.heartbeats,
                    "reports": s.reports,
                    "send_errors": s.send_errors,
                    "total": list(encoder.total),
                    "presses": list(encoder.presses),
                    "releases": list(encoder.releases),
                    "connected_after_s": {k: t - s.started for k, t in s.connected.items()},
                    "rigs": {k: {"records": v.records, "last": v.record} for k, v in op.rigs().items()},
                },
            )
    return 0


@contextlib.contextmanager
def _stop_on_signals(stop: threading.Event) -> Iterator[list[int]]:
    """SIGINT/SIGTERM set ``stop`` (the loop ends within a heartbeat); yields the signals received.
    Safe because the main thread never waits on ``stop`` (it only reads it): the handler's ``set`` takes
    the event's lock, which a ``wait`` it interrupted would hold."""
    got: list[int] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        got.append(signum)
        stop.set()

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield got
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _fmt(j: Any) -> str:
    if not isinstance(j, dict):
        return "   -   /   -  "
    return f"{j.get('pan_deg', 0.0):7.2f}/{j.get('tilt_deg', 0.0):6.2f}"


class _StatusLine:
    """The rigs' newest telemetry: a live line on a terminal, else one line a second (stdout)."""

    def __init__(self, op: Operator, client: str) -> None:
        self.op = op
        self.me = "remote:" + client
        self.tty = sys.stdout.isatty()
        self.every = 0.1 if self.tty else 1.0
        self._next = 0.0
        self._shown = False

    def text(self) -> str:
        now = self.op.clock.monotonic()
        rigs = self.op.rigs()
        parts = []
        for key in self.op.steer:
            if not any(r == key for r in rigs):
                parts.append(f"{key}: no telemetry yet")
        for key, view in rigs.items():
            rec = view.record
            holder = rec.get("controller")
            ctl = "you" if holder == self.me else ("free" if holder is None else str(holder))
            flags = []
            if rec.get("input") != "ok":
                flags.append(f"input {rec.get('input')}")
            if rec.get("hold"):
                flags.append("HOLD")
            if rec.get("fault_hold"):
                flags.append("FAULT")
            age = now - view.received
            stale = f" ({age:.1f} s ago)" if age > 1.0 else ""
            parts.append(
                f"{key}: present {_fmt(rec.get('present'))} control {ctl}"
                + (" " + " ".join(flags) if flags else "")
                + stale
            )
        return " | ".join(parts) if parts else "no telemetry yet"

    def update(self) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.every
        line = self.text()
        if self.tty:
            sys.stdout.write("\r" + line + "\x1b[K")
            self._shown = True
        else:
            sys.stdout.write(line + "\n")
        sys.stdout.flush()

    def stop(self) -> None:
        if self._shown:
            sys.stdout.write("\n")
            sys.stdout.flush()
            self._shown = False
