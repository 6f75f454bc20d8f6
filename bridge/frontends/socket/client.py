"""The control socket's client side: send one request, read its reply; or read a telemetry stream."""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from bridge.errors import DeviceError

__all__ = ["CtlClient", "CtlConnectionError"]


class CtlConnectionError(DeviceError):
    """No daemon answers at the socket path (one line, exit code 1)."""


class CtlClient:
    """A connection to a daemon's control socket."""

    def __init__(self, path: Path, timeout: float = 5.0) -> None:
        self.path = path
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.settimeout(timeout)
        try:
            sock.connect(str(path))
        except FileNotFoundError:
            sock.close()
            raise CtlConnectionError(f"{path}: no control socket (is `bridge run` running?)") from None
        except OSError as exc:
            sock.close()
            raise CtlConnectionError(f"{path}: cannot connect: {exc.strerror or exc}") from None
        self._sock = sock
        self._buf = b""

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> CtlClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _line(self) -> dict[str, Any]:
        while b"\n" not in self._buf:
            try:
                chunk = self._sock.recv(65536)
            except TimeoutError:
                raise CtlConnectionError(f"{self.path}: the daemon did not answer in time") from None
            except OSError as exc:
                raise CtlConnectionError(f"{self.path}: {exc.strerror or exc}") from None
            if not chunk:
                raise CtlConnectionError(f"{self.path}: the daemon closed the connection")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        obj = json.loads(line)
        if not isinstance(obj, dict):
            raise CtlConnectionError(f"{self.path}: unexpected reply {line[:80]!r}")
        return obj

    def request(self, message: dict[str, Any]) -> dict[str, Any]:
        """Send ``message``; return the reply object (``ok`` true or false)."""
        self._sock.sendall(json.dumps(message).encode() + b"\n")
        return self._line()

    def watch(self) -> Iterator[dict[str, Any]]:
        """Telemetry records until the daemon goes away."""
        head = self.request({"cmd": "watch"})
        if not head.get("ok"):
            raise CtlConnectionError(f"{self.path}: {head.get('error')}")
        self._sock.settimeout(None)
        while True:
            try:
                yield self._line()
            except CtlConnectionError:
                return
