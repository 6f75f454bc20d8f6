"""The Zenoh session: built from the ``[remote]`` table and the command line's endpoints.

Order of precedence: the JSON5 file of ``remote.zenoh_config`` (TLS, access control, anything else Zenoh
takes) is the base; ``remote.mode`` and ``remote.multicast_scouting`` are applied on top; the endpoints
are the command line's (``--zenoh-listen``/``--zenoh-connect``) when given, else the table's, else the
file's. Without any listen endpoint (and without multicast scouting) the session listens nowhere: an
operator or ``bridge ctl`` opens no port unless asked to. Everything is checked before any device
opens: a bad endpoint, mode or file is an :class:`~bridge.errors.InputError` (exit 2) naming it; a
session that cannot open (a port in use) is a :class:`~bridge.errors.DeviceError` (exit 1). Zenoh is an
optional extra: without it the error says how to install it.
"""

from __future__ import annotations

import dataclasses
import getpass
import json
import re
import socket
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from bridge.config import MAX_CONFIG_BYTES, RemoteConfig
from bridge.errors import DeviceError, InputError

if TYPE_CHECKING:
    import zenoh

__all__ = [
    "ZENOH_INSTALL_HINT",
    "boot_id",
    "close_session",
    "default_client",
    "import_zenoh",
    "merged",
    "open_session",
    "session_config",
    "zenoh_error",
]

ZENOH_INSTALL_HINT = (
    "remote operation needs Zenoh (the eclipse-zenoh package), an optional extra: install it with "
    "`uv sync --extra remote` (or, from the checkout, `pip install '.[remote]'`)"
)


def import_zenoh() -> ModuleType:
    """The ``zenoh`` module, or an :class:`InputError` saying how to install it."""
    try:
        import zenoh
    except ImportError:
        raise InputError(ZENOH_INSTALL_HINT) from None
    return zenoh


_WHERE = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")
_MSG = re.compile(r'msg: "((?:[^"\\]|\\.)*)"')


def zenoh_error(exc: BaseException) -> str:
    """A Zenoh error as one readable line (without the Rust source locations)."""
    text = str(exc)
    m = _MSG.search(text)
    if m:
        text = m.group(1)
    text = _WHERE.sub("", text).strip()
    return " ".join(text.split())


def merged(
    rcfg: RemoteConfig,
    *,
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
    zenoh_config: str | None = None,
) -> RemoteConfig:
    """``rcfg`` with the command line's endpoints and config file, when given, in place of its own."""
    out = rcfg
    if listen:
        out = dataclasses.replace(out, listen=list(listen))
    if connect:
        out = dataclasses.replace(out, connect=list(connect))
    if zenoh_config:
        out = dataclasses.replace(out, zenoh_config=zenoh_config)
    return out


def session_config(rcfg: RemoteConfig, *, what: str = "remote") -> zenoh.Config:
    """The Zenoh configuration of ``rcfg`` (see the module docstring); errors name the key or file."""
    z = import_zenoh()
    if rcfg.zenoh_config:
        path = Path(rcfg.zenoh_config).expanduser()
        if not path.is_file():
            why = "not a regular file" if path.exists() else "no such file"
            raise InputError(f"{what}.zenoh_config: {rcfg.zenoh_config}: {why}")
        if path.stat().st_size > MAX_CONFIG_BYTES:  # Zenoh would read it whole
            raise InputError(
                f"{what}.zenoh_config: {rcfg.zenoh_config}: larger than {MAX_CONFIG_BYTES} bytes"
            )
        try:
            zc: zenoh.Config = z.Config.from_file(str(path))
        except z.ZError as exc:
            raise InputError(f"{what}.zenoh_config: {rcfg.zenoh_config}: {zenoh_error(exc)}") from None
    else:
        zc = z.Config()
    settings: list[tuple[str, str, object]] = [
        ("mode", "mode", rcfg.mode),
        ("multicast_scouting", "scouting/multicast/enabled", rcfg.multicast_scouting),
    ]
    if rcfg.listen:
        settings.append(("listen", "listen/endpoints", list(rcfg.listen)))
    elif not rcfg.multicast_scouting and zc.get_json("listen/endpoints") == z.Config().get_json(
        "listen/endpoints"
    ):
        # no endpoint asked for, none in the file, no scouting: listen nowhere (Zenoh's default for a peer
        # is a random TCP port on every interface, which only scouting could tell anyone about)
        settings.append(("listen", "listen/endpoints", []))
    if rcfg.connect:
        settings.append(("connect", "connect/endpoints", list(rcfg.connect)))
    for name, key, value in settings:
        try:
            zc.insert_json5(key, json.dumps(value))
        except z.ZError as exc:
            raise InputError(f"{what}.{name}: {zenoh_error(exc)}") from None
    return zc


def open_session(zc: zenoh.Config) -> zenoh.Session:
    """Open the session (a listen endpoint in use, an unusable TLS file: :class:`DeviceError`)."""
    z = import_zenoh()
    try:
        session: zenoh.Session = z.open(zc)
    except z.ZError as exc:
        raise DeviceError(f"cannot open the Zenoh session: {zenoh_error(exc)}") from None
    return session


def close_session(session: zenoh.Session) -> None:
    """Close the session (its subscribers, queryables and links)."""
    session.close()  # type: ignore[no-untyped-call]  # zenoh's stub leaves close() unannotated


def boot_id() -> str:
    """This machine's boot ID: two programs with the same one share the monotonic clock."""
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()[:64]
    except OSError:
        return ""


def default_client(role: str) -> str:
    """``operate:USER@HOST``: the name a remote client steers under when none is configured."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = "user"
    host = socket.gethostname().split(".")[0] or "host"
    name = f"{role}:{user}@{host}"
    clean = "".join(c if c.isalnum() or c in "-_.:@" else "_" for c in name)
    return clean[:64]
