"""``bridge run --mavlink URL``: the option and the service hook that serve the rig as a MAVLink Gimbal
Protocol v2 gimbal (:mod:`bridge.frontends.mavlink.server`, ``docs/mavlink.md``).

Listed in ``bridge run``'s services (:data:`bridge.cli.run.OPTION_HOOKS`,
:data:`bridge.cli.run.SERVICE_HOOKS`; :mod:`bridge.cli._services`); light, so ``bridge --help`` never
imports pymavlink. The service hook checks everything before any device opens: the URL (``--mavlink``
or ``mavlink.url``; a bad one is exit 2 naming it), that pymavlink is installed (exit 2 with the
install line), the signing passphrase file (unreadable or empty: exit 2 naming it). The front end it
returns opens the link before the rig is set up (one that cannot be opened: exit 1), prints where it
serves on stderr, and registers its close on the run's exit stack.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.cli._say import say
from bridge.errors import InputError

if TYPE_CHECKING:
    from bridge.config import Config
    from bridge.daemon.build import FrontEnd
    from bridge.daemon.commands.service import CommandService

__all__ = ["add_options", "service", "with_option"]


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--mavlink",
        metavar="URL",
        help=(
            "serve the rig as a MAVLink gimbal (Gimbal Protocol v2; system mavlink.system_id, component "
            "mavlink.component_id) on udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or "
            "DEVICE[,BAUD] (docs/mavlink.md)"
        ),
    )


def with_option(args: argparse.Namespace, cfg: Config) -> Config:
    """``cfg`` with ``--mavlink`` as ``mavlink.url`` (what ``--print-config`` shows)."""
    url = getattr(args, "mavlink", None)
    if url is None:
        return cfg
    return dataclasses.replace(cfg, mavlink=dataclasses.replace(cfg.mavlink, url=url))


def _signing_key(cfg: Config) -> bytes | None:
    from bridge.frontends.mavlink.signing import signing_key_from_file_text

    name = cfg.mavlink.signing_key_file
    if not name:
        return None
    path = Path(name).expanduser()
    if not path.is_absolute() and cfg.source not in ("", "<defaults>"):
        path = Path(cfg.source).parent / path  # relative to the config file
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise InputError(f"{cfg.source}: mavlink.signing_key_file: {path}: {why}") from None
    return signing_key_from_file_text(text, f"{cfg.source}: mavlink.signing_key_file: {path}")


def service(args: argparse.Namespace, cfg: Config) -> FrontEnd | None:
    text = getattr(args, "mavlink", None)
    where = "--mavlink"
    if text is None:
        text, where = cfg.mavlink.url, f"{cfg.source}: mavlink.url"
    if not text:
        return None
    from bridge.frontends.mavlink.messages import dialect
    from bridge.frontends.mavlink.url import parse_mavlink_url

    url = parse_mavlink_url(text, where)
    dialect()  # pymavlink missing: exit 2 with the line that installs it
    key = _signing_key(cfg)
    mcfg = cfg.mavlink

    def start(commands: CommandService, config: Any, stack: contextlib.ExitStack) -> None:
        from bridge.frontends.mavlink.server import MavlinkServer

        server = MavlinkServer(
            commands,
            mcfg,
            url,
            lease_ttl=config.policy.lease_ttl_s,
            signing_key=key,
            accept_unsigned=mcfg.accept_unsigned,
        )
        server.start()  # LinkError is a DeviceError: exit 1
        stack.callback(server.close)
        signed = ", signed" if key is not None else ""
        say(
            f"bridge run: MAVLink gimbal (system {mcfg.system_id}, component {mcfg.component_id}{signed}) "
            f"on {server.where}"
        )

    return start
