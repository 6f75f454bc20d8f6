"""``bridge run``: the daemon. Steer the gimbal from the trackball until stopped.

    bridge run [--config FILE] [--port PATH] [--baud N] [--hid SELECTOR] [--duration S] [--print-config]
               [--socket PATH | --no-socket] [--telemetry OUT.csv] [--summary OUT.json]

Order: the config is checked (exit 2 naming the key, nothing opened), then the servo bus is set up
(target and command start where the servos are), the trackball opened (or waited for), the control
socket served, and the loop runs. SIGINT/SIGTERM stop it within a control period and apply
``policy.shutdown``; SIGHUP re-reads the config and takes its safe parameters (mapping, motion limits,
buttons, presets, policies). ``--duration`` ends a bounded run with exit 0, holding the last position.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.cli._say import say

from . import _mavlink_opts, _remote_opts, _rotctld_opts, _visca_opts, _web_opts
from ._one_line import add_parser
from ._paths import atomic_output, check_output_path
from ._rig import add_rig_args, handle_signals, load_rig_config, positive_float, write_summary
from ._services import ConfigHook, OptionHook, ServiceHook

if TYPE_CHECKING:
    from bridge.daemon.build import DaemonParts, FrontEnd
    from bridge.daemon.commands.service import CommandService
    from bridge.daemon.loop import TickInfo

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "run",
        help="the daemon: steer the gimbal from the trackball",
        description=(
            "Steer the gimbal from the trackball: arcball/trackball/rate/euler mapping, speed- and "
            "acceleration-limited motion within the joint limits, a control socket (bridge ctl). "
            "SIGINT/SIGTERM stop (policy.shutdown), SIGHUP reloads the config's safe parameters."
        ),
    )
    add_rig_args(p)
    p.add_argument(
        "--hid", metavar="SELECTOR", help="the trackball (as bridge hid takes it; default input.device)"
    )
    p.add_argument(
        "--duration", type=positive_float, metavar="S", help="stop after S seconds (exit 0, holding)"
    )
    p.add_argument("--print-config", action="store_true", help="print the merged configuration and exit")
    sock = p.add_mutually_exclusive_group()
    sock.add_argument("--socket", metavar="PATH", help="control socket path (overrides socket.path)")
    sock.add_argument("--no-socket", action="store_true", help="serve no control socket")
    p.add_argument(
        "--telemetry", metavar="OUT.csv", help="write every tick's target, goal and present pan/tilt as CSV"
    )
    p.add_argument("--summary", metavar="OUT.json", help="write the run's summary (rates, latency) as JSON")
    add_realtime_arg(p)
    for add_options in OPTION_HOOKS:
        add_options(p)
    p.set_defaults(func=_run, fast_exit=True)


#: The front ends beside the control socket (``_services``: remote operation, the web console): their
#: option hooks add options to ``bridge run``, their service hooks return the front end to start.
OPTION_HOOKS: list[OptionHook] = [
    _remote_opts.add_run_options,
    _web_opts.add_options,
    _mavlink_opts.add_options,
    _visca_opts.add_options,
    _rotctld_opts.add_options,
]
SERVICE_HOOKS: list[ServiceHook] = [
    _remote_opts.remote_service,
    _web_opts.service,
    _mavlink_opts.service,
    _visca_opts.service,
    _rotctld_opts.service,
]
#: What the front ends' options set in the config this run uses (``--print-config`` shows it).
CONFIG_HOOKS: list[ConfigHook] = [
    _mavlink_opts.with_option,
    _visca_opts.with_option,
    _rotctld_opts.with_option,
]


def _run(args: argparse.Namespace) -> int:
    from bridge.config import dump_config

    cfg = load_rig_config(args)
    if args.hid is not None:
        from bridge.hid.select import parse_selector

        parse_selector(args.hid)  # bad selector: exit 2 before anything opens
    telemetry = None if args.telemetry is None else check_output_path(args.telemetry, "--telemetry")
    summary = None if args.summary is None else check_output_path(args.summary, "--summary")
    front_ends = [fe for hook in SERVICE_HOOKS if (fe := hook(args, cfg)) is not None]
    cfg = with_options(
        args, cfg
    )  # the configuration this run uses: --print-config shows it, the run takes it
    if args.print_config:
        sys.stdout.write(dump_config(cfg))
        sys.stdout.write(realtime_note(cfg))
        return 0
    no_trackball = args.hid is None and getattr(args, "no_default_hid", False)  # --remote without --hid
    return run_daemon(
        cfg,
        hid=None if no_trackball else cfg.input.device,
        duration=args.duration,
        telemetry=telemetry,
        summary=summary,
        config_path=args.config,
        overrides={"port": args.port, "baud": args.baud},
        front_ends=front_ends,
    )


def priority_arg(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a priority: {text!r}") from None
    if not 1 <= value <= 99:
        raise argparse.ArgumentTypeError(f"a SCHED_FIFO priority is 1 to 99, got {value}")
    return value


def add_realtime_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--realtime",
        nargs="?",
        type=priority_arg,
        const=50,
        metavar="PRIORITY",
        help="run the loop under SCHED_FIFO (default priority 50; daemon.realtime_priority), memory locked; "
        "where not permitted, one warning and normal scheduling",
    )


def with_options(args: argparse.Namespace, cfg: Any) -> Any:
    """``cfg`` with what the command line sets in its place (``--port``/``--baud`` are in it already):
    the configuration this run uses, as ``--print-config`` shows it."""
    import dataclasses

    if getattr(args, "realtime", None) is not None:
        cfg = dataclasses.replace(
            cfg, daemon=dataclasses.replace(cfg.daemon, realtime_priority=args.realtime)
        )

    if args.hid is not None:
        cfg = dataclasses.replace(cfg, input=dataclasses.replace(cfg.input, device=args.hid))
    if args.no_socket:
        cfg = dataclasses.replace(cfg, socket=dataclasses.replace(cfg.socket, enabled=False))
    elif args.socket:
        cfg = dataclasses.replace(cfg, socket=dataclasses.replace(cfg.socket, path=args.socket))
    if getattr(args, "web", None) is not None:
        cfg = dataclasses.replace(cfg, web=dataclasses.replace(cfg.web, bind=args.web))
    if getattr(args, "remote", None):
        from ._remote import remote_config

        remote = remote_config(args, cfg)
        cfg = dataclasses.replace(cfg, remote=dataclasses.replace(remote, key=args.remote))
    for hook in CONFIG_HOOKS:
        cfg = hook(args, cfg)
    return cfg


def run_daemon(
    cfg: Any,
    *,
    hid: str | None,
    duration: float | None,
    telemetry: Path | None,
    summary: Path | None,
    config_path: str | None = None,
    overrides: dict[str, Any] | None = None,
    hid_backend: Any = None,
    on_start: Callable[[], None] | None = None,
    front_ends: list[FrontEnd] | None = None,
    tick_observers: list[Callable[[TickInfo], None]] | None = None,
    on_built: Callable[[DaemonParts], None] | None = None,
    teach: bool = False,
) -> int:
    """Build the daemon (:func:`bridge.daemon.build.build_daemon`), run the loop, close everything.
    Shared with ``bridge record`` (``teach``: the rig limp, moved by hand, until the end) and
    ``bridge demo``."""
    from bridge.daemon.build import build_daemon
    from bridge.daemon.sdnotify import notifier_from_env
    from bridge.daemon.telemetry import CSV_HEADER, CsvWriter, joints_deg

    with contextlib.ExitStack() as stack:
        observers: list[Callable[[TickInfo], None]] = list(tick_observers or ())
        writer: CsvWriter | None = None
        if telemetry is not None:
            tmp = stack.enter_context(atomic_output(telemetry, "--telemetry"))
            fh = stack.enter_context(tmp.open("w", encoding="utf-8"))
            fh.write(CSV_HEADER + "\n")
            writer = CsvWriter(fh)
            stack.callback(writer.close)  # (before the file closes)
            csv = writer

            def write_row(info: TickInfo) -> None:
                csv.add(info.t, info.state.target, info.state.command, info.present)

            observers.append(write_row)

        def built(parts: DaemonParts) -> None:
            # from here on a SIGINT/SIGTERM is a stop request: one that comes while the front ends start
            # or the rig is set up is taken as soon as the loop runs, which applies policy.shutdown at once
            stack.enter_context(handle_signals(parts.daemon))
            if on_built is not None:
                on_built(parts)

        parts = build_daemon(
            stack,
            cfg,
            hid=hid,
            hid_backend=hid_backend,
            observers=observers,
            notifier=notifier_from_env(),
            config_path=config_path,
            overrides=overrides,
            front_ends=[*socket_front_end(cfg), *(front_ends or ())],
            on_built=built,
        )
        parts.start()
        daemon = parts.daemon
        status = parts.enter_realtime()  # this thread runs the loop
        if status.warning():
            say(f"bridge run: warning: {status.warning()}")
        if writer is not None:
            writer.t0 = parts.clock.monotonic()  # the telemetry's times count from here
        log.info("steering (%s)", cfg.source)
        if on_start is not None:
            on_start()
        if teach:
            daemon.teach()
            say("bridge record: teach mode: move the rig by hand (Ctrl-C ends)")
            try:
                result = daemon.run(duration, shutdown=False)
            finally:
                daemon.end_teach()  # torque on where the rig was left, before the shutdown policy
                daemon.shutdown("hold")
        else:
            result = daemon.run(duration)
        result["stop"] = daemon.stop_reason or "duration"
        result["input"] = "none" if parts.source is None else "hidraw"
        st = daemon.state
        result["final"] = {
            "target": joints_deg(st.target, cfg.has_roll),
            "goal": joints_deg(st.command, cfg.has_roll),
            "present": joints_deg(st.present, cfg.has_roll),
        }
        write_summary(summary, result)
        log.info("stopped (%s): %d ticks, %.1f Hz", result["stop"], result["ticks"], result["rate_hz"])
    return 0


def realtime_note(cfg: Any) -> str:
    """``--print-config``'s last lines: whether real-time operation would be in effect here."""
    from bridge.daemon.realtime import probe

    d = cfg.daemon
    if not d.realtime_priority:
        return "\n# real-time: off (daemon.realtime_priority = 0)\n"
    problems = probe(d.realtime_priority, d.lock_memory)
    if not problems:
        locked = ", memory locked" if d.lock_memory else ""
        return f"\n# real-time: in effect here: SCHED_FIFO {d.realtime_priority}{locked}\n"
    return "\n" + "".join(f"# real-time: not in effect here: {p}\n" for p in problems)


def socket_front_end(cfg: Any) -> list[FrontEnd]:
    """The control socket, when ``socket.enabled``: served before the rig is set up."""
    if not cfg.socket.enabled:
        return []

    def start(service: CommandService, config: Any, stack: contextlib.ExitStack) -> None:
        from bridge.frontends.socket.server import ControlSocketServer

        server = ControlSocketServer(config.socket.resolved_path(), service, mode=config.socket.mode)
        server.start()  # ControlSocketError is a DeviceError: exit 1
        stack.callback(server.close)

    return [start]
