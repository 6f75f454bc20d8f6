"""``bridge run --visca [HOST:]PORT``: the option and the service hook that start the VISCA over IP server
(:mod:`bridge.frontends.visca.server`).

Listed in ``bridge run``'s services (:data:`bridge.cli.run.OPTION_HOOKS`,
:data:`bridge.cli.run.SERVICE_HOOKS`, :data:`bridge.cli.run.CONFIG_HOOKS`; :mod:`bridge.cli._services`).
The service hook checks ``--visca`` (or ``visca.bind``) and the allow-list before any device opens (a
bad value: exit 2 naming it); the front end it returns binds the UDP port (in use: exit 1, before the
rig is set up), prints where it listens on stderr, and registers its shutdown on the run's exit stack.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
from typing import TYPE_CHECKING, Any

from bridge.cli._say import say
from bridge.config import parse_allow, parse_bind
from bridge.errors import InputError

if TYPE_CHECKING:
    from bridge.config import Config
    from bridge.daemon.build import FrontEnd
    from bridge.daemon.commands.service import CommandService

__all__ = ["add_options", "service", "with_option"]


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--visca",
        metavar="[HOST:]PORT",
        help=(
            "serve VISCA over IP on this UDP port (usual 52381; default host 127.0.0.1; port 0: any free "
            "one): PTZ controllers steer the rig (docs/visca.md); peers outside visca.allow are ignored"
        ),
    )


def with_option(args: argparse.Namespace, cfg: Any) -> Any:
    """``cfg`` with ``--visca`` in ``visca.bind`` (what ``--print-config`` shows)."""
    text = getattr(args, "visca", None)
    if text is None:
        return cfg
    return dataclasses.replace(cfg, visca=dataclasses.replace(cfg.visca, bind=text))


def service(args: argparse.Namespace, cfg: Config) -> FrontEnd | None:
    text = getattr(args, "visca", None)
    where = "--visca"
    if text is None:
        text, where = cfg.visca.bind, f"{cfg.source}: visca.bind"
    if not text:
        return None
    try:
        host, port = parse_bind(text)
    except ValueError as exc:
        raise InputError(f"{where}: {text!r}: {exc}") from None
    try:
        allow = parse_allow(cfg.visca.allow)
    except ValueError as exc:  # checked with the config already; kept for a config built in code
        raise InputError(f"{cfg.source}: visca.allow: {exc}") from None
    vc = cfg.visca

    def start(commands: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        from bridge.daemon.build import tick_tolerance
        from bridge.frontends.visca.server import ViscaServer
        from bridge.frontends.visca.units import ViscaUnits

        units = ViscaUnits(vc.pan_units_per_deg, vc.tilt_units_per_deg, vc.pan_positive, vc.drive_speed_deg_s)
        server = ViscaServer(
            commands,
            host,
            port,
            allow=allow,
            units=units,
            tolerance=tick_tolerance(config),
            arrival_timeout=config.motion.arrival_timeout_s,
        )
        server.start()  # ViscaServerError is a DeviceError: exit 1
        stack.callback(server.close)
        bound_host, bound_port = server.address
        shown = f"[{bound_host}]" if ":" in bound_host else bound_host
        say(f"bridge run: VISCA over IP on udp {shown}:{bound_port}")

    return start
