"""MAVLink connection URLs as pymavlink's ``mavutil.mavlink_connection`` and MAVProxy write them.

- ``udpin:HOST:PORT``: listen for UDP datagrams on HOST:PORT (``0.0.0.0:14550``: every interface);
  the rig answers the address that last sent to it.
- ``udpout:HOST:PORT``: send UDP datagrams to a ground station at HOST:PORT.
- ``tcp:HOST:PORT``: connect to a TCP server (a GCS or a MAVLink router) at HOST:PORT.
- ``tcpin:HOST:PORT``: listen for one TCP connection on HOST:PORT.
- ``DEVICE[,BAUD]``: a serial link (``/dev/ttyUSB0,57600``; BAUD defaults to 115200, pymavlink's).

A URL that is none of these is an :class:`~bridge.errors.InputError` naming it (exit 2). Opening it is
the adapter's business (a URL that cannot be opened is a DeviceError, exit 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from bridge.errors import InputError

__all__ = ["DEFAULT_BAUD", "MavlinkUrl", "parse_mavlink_url"]

DEFAULT_BAUD = 115200
_NETWORK = ("udpin", "udpout", "tcp", "tcpin")
_LISTENING = ("udpin", "tcpin")
_FORMS = "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or DEVICE[,BAUD]"

Kind = Literal["udpin", "udpout", "tcp", "tcpin", "serial"]


@dataclass(frozen=True)
class MavlinkUrl:
    """A parsed URL: ``kind``, and ``host``/``port`` of a network link or ``device``/``baud`` of a
    serial one."""

    kind: Kind
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def listening(self) -> bool:
        """Whether the rig waits for the other end (udpin, tcpin)."""
        return self.kind in _LISTENING

    def pymavlink_device(self) -> str:
        """The ``device`` argument of ``mavutil.mavlink_connection`` (``baud`` goes separately)."""
        if self.kind == "serial":
            return self.device
        return f"{self.kind}:{self.host}:{self.port}"

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.device},{self.baud}"
        return self.pymavlink_device()


def parse_mavlink_url(text: str, where: str = "--mavlink") -> MavlinkUrl:
    """``text`` as a :class:`MavlinkUrl`; :class:`InputError` (``where: ...``) when it is none."""

    def bad(why: str) -> InputError:
        return InputError(f"{where}: {text!r}: {why} (give {_FORMS})")

    if not text or text != text.strip() or any(c.isspace() or not c.isprintable() for c in text):
        raise bad("empty or with spaces")
    scheme, sep, rest = text.partition(":")
    if sep and scheme in _NETWORK:
        host, sep2, port_text = rest.rpartition(":")
        if not sep2 or not host:
            raise bad("needs HOST:PORT")
        if any(c in "[]/?#@:," for c in host):
            raise bad(f"{host!r} is not a host name or IPv4 address")
        if not (port_text.isascii() and port_text.isdigit()) or len(port_text) > 5:
            raise bad(f"the port must be a number, got {port_text!r}")
        port = int(port_text)
        lowest = 0 if scheme in _LISTENING else 1
        if not lowest <= port <= 65535:
            raise bad(f"port {port} is not from {lowest} to 65535")
        kind: Kind = scheme  # type: ignore[assignment]  # checked against _NETWORK above
        return MavlinkUrl(kind, host=host, port=port)
    if sep and not text.startswith("/"):
        raise bad(f"unknown scheme {scheme!r}")
    device, comma, baud_text = text.partition(",")
    if not device or "," in baud_text:
        raise bad("a serial link is DEVICE or DEVICE,BAUD")
    if not comma:
        return MavlinkUrl("serial", device=device, baud=DEFAULT_BAUD)
    if not (baud_text.isascii() and baud_text.isdigit() and len(baud_text) <= 8) or not (
        50 <= int(baud_text) <= 20_000_000
    ):
        raise bad(f"the baud rate must be a number from 50 to 20000000, got {baud_text!r}")
    return MavlinkUrl("serial", device=device, baud=int(baud_text))
