"""Command-line pieces shared by the remote commands (``bridge run --remote``, ``bridge operate``,
``bridge ctl --remote``): Zenoh endpoint options, key checks, the merged ``[remote]`` settings.

Nothing here imports Zenoh: the commands import :mod:`bridge.frontends.remote` modules inside their functions.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bridge.config import Config, RemoteConfig

__all__ = ["add_zenoh_args", "client_name", "endpoint", "fleet_key", "remote_config", "rig_key"]


def endpoint(text: str) -> str:
    """An argparse type: a Zenoh endpoint ``PROTOCOL/ADDRESS`` (``tcp/127.0.0.1:7447``)."""
    proto, sep, address = text.partition("/")
    if not (sep and proto and address) or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a Zenoh endpoint (PROTOCOL/ADDRESS, e.g. tcp/192.168.1.5:7447)"
        )
    return text


def rig_key(text: str) -> str:
    """An argparse type: the key expression of one rig (no wildcards)."""
    from bridge.config import key_expr_problem

    problem = key_expr_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return text


def fleet_key(text: str) -> str:
    """An argparse type: a rig's key, or a key with ``*``/``**`` wildcards naming several rigs."""
    from bridge.config import key_expr_problem

    problem = key_expr_problem(text, wildcards=True)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return text


def client_name(text: str) -> str:
    """An argparse type: a client name for the lease (``remote:`` is put in front by the gimbal)."""
    if not 0 < len(text) <= 64 or not all(c.isalnum() or c in "-_.:@" for c in text):
        raise argparse.ArgumentTypeError(f"{text!r}: a client name is 1 to 64 letters, digits and - _ . : @")
    return text


def add_zenoh_args(p: argparse.ArgumentParser, *, listen: bool) -> None:
    g = p.add_argument_group("Zenoh (remote operation; docs/remote.md)")
    if listen:
        g.add_argument(
            "--zenoh-listen",
            action="append",
            type=endpoint,
            metavar="ENDPOINT",
            help=(
                "listen on ENDPOINT, e.g. tls/0.0.0.0:7447 with --zenoh-config for the certificates "
                "(plain tcp/ only on a network you trust: docs/SECURITY.md; repeatable; replaces "
                "remote.listen)"
            ),
        )
    g.add_argument(
        "--zenoh-connect",
        action="append",
        type=endpoint,
        metavar="ENDPOINT",
        help="connect to ENDPOINT, a peer or a router (repeatable; replaces remote.connect)",
    )
    g.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a Zenoh JSON5 config file: TLS, access control (replaces remote.zenoh_config)",
    )


def remote_config(args: argparse.Namespace, cfg: Config) -> RemoteConfig:
    """``[remote]`` of ``cfg`` with the command line's Zenoh options applied."""
    from bridge.frontends.remote.session import merged

    return merged(
        cfg.remote,
        listen=getattr(args, "zenoh_listen", None),
        connect=getattr(args, "zenoh_connect", None),
        zenoh_config=getattr(args, "zenoh_config", None),
    )
