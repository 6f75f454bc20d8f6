"""The MAVLink link of a URL: sockets and serial ports of our own, read and written by one thread.

pymavlink's generated codec parses and packs the frames (:mod:`.server`); the transports are ours
rather than ``mavutil``'s, so that one ``selectors`` loop waits on every socket and a wake-up pipe at
once (no polling, no busy wait), a close from another thread takes effect at once, a TCP connection
that drops is re-established, and every peer of a listening link gets its own parser and its own
bounds.

- ``udpin:HOST:PORT``: one UDP socket bound there (port 0: any free one). Each source address is a peer
  (at most :data:`MAX_UDP_PEERS`, each forgotten :data:`UDP_PEER_TTL_S` after its last datagram);
  replies go to the peer that asked, broadcasts to every peer. Nothing is sent before a peer is heard.
- ``udpout:HOST:PORT``: one UDP socket connected to HOST:PORT: everything is sent there, and only
  datagrams from there are read (the kernel filters the rest).
- ``tcp:HOST:PORT``: one connection, opened at start (refused: the link cannot be opened); when it
  drops it is re-opened, after :data:`RECONNECT_MIN_S` doubling to :data:`RECONNECT_MAX_S`.
- ``tcpin:HOST:PORT``: a listening socket; each accepted connection is a peer (at most
  :data:`MAX_TCP_PEERS`; more are closed at once).
- ``DEVICE[,BAUD]``: a serial port (pyserial, raw 8N1, no flow control); when it fails (unplugged) it
  is re-opened as a TCP connection is.

A stream peer's sends are buffered up to :data:`MAX_BUFFERED` bytes; what does not fit is dropped and
counted (a stalled ground station never grows the daemon's memory). A peer's reads can be paused (its
token bucket is empty): the kernel's buffers then push back on the sender. Not thread-safe except
:meth:`Link.wake`: one thread (the server's) does everything else.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import selectors
import socket
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from bridge.errors import DeviceError
from bridge.frontends.mavlink.url import MavlinkUrl

log = logging.getLogger(__name__)

__all__ = [
    "MAX_BUFFERED",
    "MAX_TCP_PEERS",
    "MAX_UDP_PEERS",
    "RECONNECT_MAX_S",
    "RECONNECT_MIN_S",
    "UDP_PEER_TTL_S",
    "Link",
    "LinkError",
    "Peer",
]

MAX_UDP_PEERS = 16
UDP_PEER_TTL_S = 10.0
MAX_TCP_PEERS = 8
MAX_BUFFERED = 64 * 1024
RECONNECT_MIN_S = 0.25
RECONNECT_MAX_S = 5.0
CONNECT_TIMEOUT_S = 5.0
READ_SIZE = 65536
_DATAGRAMS_PER_WAKE = 64  # then the other peers and the timers get their turn


class LinkError(DeviceError):
    """The link cannot be opened (an address in use, a refused connection, no such serial port): one
    line naming the URL, exit 1."""


@dataclass(eq=False)
class Peer:
    """One other end of the link: its name (for the logs), the parser of its bytes (made by the
    server), its state (:attr:`state`: the server's, per peer) and how to send it a frame."""

    name: str
    parser: Any
    state: Any = None
    last_heard: float = 0.0
    dropped: int = 0  # bytes that did not fit the send buffer, datagrams the socket refused
    _send: Callable[[bytes], bool] = field(default=lambda data: False, repr=False)

    def send(self, data: bytes) -> bool:
        """Queue one frame to this peer: ``False`` when it was dropped (counted)."""
        ok = self._send(data)
        if not ok:
            self.dropped += 1
        return ok


Sink = Callable[[Peer, bytes, float], None]


class _Stream:
    """A connected stream (a TCP connection or a serial port's file descriptor) and its peer."""

    def __init__(self, link: Link, fd: int, sock: socket.socket | None, peer: Peer, on_close: Any) -> None:
        self.link = link
        self.fd = fd
        self.sock = sock
        self.peer = peer
        self.out = bytearray()
        self.paused_until = 0.0
        self.on_close = on_close
        self.closed = False
        self.registered = 0  # the events the selector has for it
        peer._send = self.send

    def fileno(self) -> int:
        return self.fd

    def events(self) -> int:
        ev = 0 if self.paused_until else selectors.EVENT_READ
        return ev | (selectors.EVENT_WRITE if self.out else 0)

    def send(self, data: bytes) -> bool:
        if self.closed:
            return False
        if len(self.out) + len(data) > MAX_BUFFERED:
            return False
        self.out += data
        self.flush()
        return True

    def flush(self) -> None:
        if not self.out or self.closed:
            return
        try:
            n = self.sock.send(self.out) if self.sock is not None else os.write(self.fd, self.out)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError as exc:
            self.close(f"write failed: {exc.strerror or exc}")
            return
        del self.out[:n]
        self.link._update(self)

    def read(self, now: float) -> None:
        try:
            data = self.sock.recv(READ_SIZE) if self.sock is not None else os.read(self.fd, READ_SIZE)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self.close(f"read failed: {exc.strerror or exc}")
            return
        if not data:
            self.close("closed by the other end")
            return
        self.peer.last_heard = now
        self.link.sink(self.peer, data, now)

    def close(self, why: str) -> None:
        if self.closed:
            return
        self.closed = True
        self.link._forget(self)
        with contextlib.suppress(OSError):
            if self.sock is not None:
                self.sock.close()
        self.on_close(self, why)


class Link:
    """The link of ``url``; ``sink(peer, data, now)`` gets what each peer sends, ``parser()`` makes a
    peer's parser, ``clock()`` is the monotonic clock (s)."""

    def __init__(
        self, url: MavlinkUrl, sink: Sink, parser: Callable[[], Any], clock: Callable[[], float]
    ) -> None:
        self.url = url
        self.sink = sink
        self._parser = parser
        self._clock = clock
        self._sel = selectors.DefaultSelector()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._sel.register(self._wake_r, selectors.EVENT_READ, self._woken)
        self._udp: socket.socket | None = None
        self._udp_peers: dict[Any, Peer] = {}
        self._udp_target: Peer | None = None
        self._listener: socket.socket | None = None
        self._streams: list[_Stream] = []
        self._serial: Any = None
        self._reconnect_at: float | None = None
        self._tcp_address: tuple[int, Any] = (socket.AF_INET, ("", 0))
        self._connecting: tuple[socket.socket, float] | None = None
        self._backoff = RECONNECT_MIN_S
        self._down_logged = False
        self.where = str(url)
        self.refused_connections = 0
        self.reconnects = 0
        self._closed = False

    # -- opening ----------------------------------------------------------------------------------
    def open(self) -> None:
        """Open the link now: :class:`LinkError` (exit 1) when it cannot be."""
        u = self.url
        try:
            if u.kind in ("udpin", "udpout"):
                self._open_udp()
            elif u.kind == "tcpin":
                self._open_listener()
            elif u.kind == "tcp":
                self._connect(blocking=True)
            else:
                self._open_serial()
        except LinkError:
            self.close()
            raise
        except OSError as exc:
            self.close()
            raise LinkError(f"--mavlink {u}: cannot open it: {exc.strerror or exc}") from None

    def _address(self, kind: int) -> tuple[int, Any]:
        u = self.url
        try:
            infos = socket.getaddrinfo(u.host, u.port, 0, kind)
        except socket.gaierror as exc:
            raise LinkError(f"--mavlink {u}: cannot resolve {u.host!r}: {exc.strerror or exc}") from None
        family, _, _, _, address = infos[0]
        return family, address

    def _open_udp(self) -> None:
        family, address = self._address(socket.SOCK_DGRAM)
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            if self.url.kind == "udpin":
                sock.bind(address)
                host, port = sock.getsockname()[:2]
                self.where = f"udpin:{host}:{port}"
            else:
                sock.connect(address)
                peer = Peer(f"udp {address[0]}:{address[1]}", self._parser())
                peer._send = lambda data: self._sendto(data, None)
                self._udp_target = peer
        except OSError:
            sock.close()
            raise
        self._udp = sock
        self._sel.register(sock, selectors.EVENT_READ, self._read_udp)

    def _open_listener(self) -> None:
        family, address = self._address(socket.SOCK_STREAM)
        sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(address)
            sock.listen(MAX_TCP_PEERS)
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
        host, port = sock.getsockname()[:2]
        self.where = f"tcpin:{host}:{port}"
        self._listener = sock
        self._sel.register(sock, selectors.EVENT_READ, self._accept)

    def _connect(self, *, blocking: bool) -> bool:
        """Connect ``tcp:``: at start, blocking (:class:`LinkError` when it fails); later, without
        blocking the thread (the outcome arrives in :meth:`_connected`)."""
        u = self.url
        if blocking:
            self._tcp_address = self._address(socket.SOCK_STREAM)  # resolved once
        family, address = self._tcp_address
        sock = socket.socket(family, socket.SOCK_STREAM)
        if blocking:
            sock.settimeout(CONNECT_TIMEOUT_S)
            try:
                sock.connect(address)
            except OSError as exc:
                sock.close()
                raise LinkError(f"--mavlink {u}: cannot connect: {exc.strerror or exc}") from None
            self._connected_stream(sock)
            return True
        sock.setblocking(False)
        err = sock.connect_ex(address)
        if err not in (0, errno.EINPROGRESS):
            sock.close()
            return False
        self._connecting = (sock, self._clock() + CONNECT_TIMEOUT_S)
        self._sel.register(sock, selectors.EVENT_WRITE, self._connect_done)
        return True

    def _connect_done(self, now: float) -> None:
        if self._connecting is None:
            return
        sock, _ = self._connecting
        self._connecting = None
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(sock)
        err = sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
        if err:
            sock.close()
            self._retry_later(now, os.strerror(err))
            return
        self._connected_stream(sock)
        self.reconnects += 1
        self._down_logged = False

    def _connected_stream(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._add_stream(sock.fileno(), sock, f"tcp {self.url.host}:{self.url.port}", self._lost)
        self._backoff = RECONNECT_MIN_S

    def _open_serial(self) -> bool:
        import serial

        u = self.url
        try:
            port = serial.Serial(u.device, u.baud, timeout=0, write_timeout=0, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"--mavlink {u}: cannot open the serial port: {_first_line(exc)}") from None
        self._serial = port
        self._add_stream(port.fileno(), None, f"serial {u.device}", self._lost)
        self._backoff = RECONNECT_MIN_S
        return True

    def _add_stream(self, fd: int, sock: socket.socket | None, name: str, on_close: Any) -> _Stream:
        os.set_blocking(fd, False)
        stream = _Stream(self, fd, sock, Peer(name, self._parser(), last_heard=self._clock()), on_close)
        self._streams.append(stream)
        self._update(stream)
        log.info("MAVLink: %s connected", name)
        return stream

    # -- the thread's work ------------------------------------------------------------------------
    def poll(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for something to do, and do it (reads go to the sink)."""
        now = self._clock()
        if self._reconnect_at is not None:
            timeout = min(timeout, max(0.0, self._reconnect_at - now))
        if self._connecting is not None:
            timeout = min(timeout, max(0.0, self._connecting[1] - now))
        for stream in self._streams:
            if stream.paused_until:
                timeout = min(timeout, max(0.0, stream.paused_until - now))
        for key, mask in self._sel.select(max(timeout, 0.0)):
            handler = key.data
            if isinstance(handler, _Stream):
                if mask & selectors.EVENT_WRITE:
                    handler.flush()
                if mask & selectors.EVENT_READ and not handler.closed:
                    handler.read(self._clock())
            else:
                handler(self._clock())
        now = self._clock()
        for stream in list(self._streams):
            if stream.paused_until and now >= stream.paused_until:
                stream.paused_until = 0.0
                self._update(stream)
        if self._reconnect_at is not None and now >= self._reconnect_at:
            self._reconnect(now)
        if self._connecting is not None and now >= self._connecting[1]:
            sock, _ = self._connecting
            self._connecting = None
            with contextlib.suppress(KeyError, ValueError):
                self._sel.unregister(sock)
            sock.close()
            self._retry_later(now, "connecting timed out")
        if self._udp_peers:
            for addr in [a for a, p in self._udp_peers.items() if now - p.last_heard > UDP_PEER_TTL_S]:
                log.info(
                    "MAVLink: %s silent for %.0f s: no longer sent to",
                    self._udp_peers[addr].name,
                    UDP_PEER_TTL_S,
                )
                del self._udp_peers[addr]

    def wake(self) -> None:
        """Make :meth:`poll` return at once (from any thread)."""
        with contextlib.suppress(BlockingIOError, OSError):
            os.write(self._wake_w, b"\0")

    def pause(self, peer: Peer, seconds: float) -> None:
        """Stop reading ``peer`` for ``seconds`` (a stream peer; a UDP peer's datagrams are dropped
        by the caller instead)."""
        for stream in self._streams:
            if stream.peer is peer and seconds > 0:
                stream.paused_until = self._clock() + seconds
                self._update(stream)

    def peers(self) -> list[Peer]:
        """Who a broadcast goes to now."""
        if self._udp_target is not None:
            return [self._udp_target]
        if self._udp is not None:
            return list(self._udp_peers.values())
        return [s.peer for s in self._streams if not s.closed]

    @property
    def connected(self) -> bool:
        return bool(self.peers())

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for stream in list(self._streams):
            stream.on_close = lambda s, why: None
            stream.close("link closed")
        if self._connecting is not None:
            self._connecting[0].close()
            self._connecting = None
        for sock in (self._udp, self._listener):
            if sock is not None:
                with contextlib.suppress(OSError):
                    self._sel.unregister(sock)
                sock.close()
        if self._serial is not None:
            with contextlib.suppress(Exception):
                self._serial.close()
            self._serial = None
        with contextlib.suppress(OSError, KeyError, ValueError):
            self._sel.unregister(self._wake_r)
        self._sel.close()
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)

    # -- inside -----------------------------------------------------------------------------------
    def _woken(self, now: float) -> None:
        with contextlib.suppress(BlockingIOError, OSError):
            while os.read(self._wake_r, 4096):
                pass

    def _read_udp(self, now: float) -> None:
        assert self._udp is not None
        for _ in range(_DATAGRAMS_PER_WAKE):
            try:
                data, addr = self._udp.recvfrom(READ_SIZE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                # udpout: an ICMP "port unreachable" from a ground station not listening yet
                if exc.errno not in (errno.ECONNREFUSED, errno.EHOSTUNREACH, errno.ENETUNREACH):
                    log.debug("MAVLink: UDP read failed: %s", exc)
                return
            peer = self._udp_target or self._udp_peer(addr, now)
            peer.last_heard = now
            self.sink(peer, data, now)

    def _udp_peer(self, addr: Any, now: float) -> Peer:
        peer = self._udp_peers.get(addr)
        if peer is None:
            if len(self._udp_peers) >= MAX_UDP_PEERS:
                oldest = min(self._udp_peers, key=lambda a: self._udp_peers[a].last_heard)
                del self._udp_peers[oldest]
            peer = Peer(f"udp {addr[0]}:{addr[1]}", self._parser(), last_heard=now)
            peer._send = lambda data: self._sendto(data, addr)
            self._udp_peers[addr] = peer
            log.info("MAVLink: %s heard", peer.name)
        return peer

    def _sendto(self, data: bytes, addr: Any) -> bool:
        sock = self._udp
        if sock is None:
            return False
        try:
            if addr is None:
                sock.send(data)
            else:
                sock.sendto(data, addr)
        except OSError:  # full (dropped), or nobody listening there yet (udpout)
            return False
        return True

    def _accept(self, now: float) -> None:
        assert self._listener is not None
        try:
            conn, addr = self._listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            log.warning("MAVLink: accept failed: %s", exc.strerror or exc)
            return
        if len([s for s in self._streams if not s.closed]) >= MAX_TCP_PEERS:
            self.refused_connections += 1
            log.warning("MAVLink: %s:%s refused: %d connections already", addr[0], addr[1], MAX_TCP_PEERS)
            conn.close()
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._add_stream(conn.fileno(), conn, f"tcp {addr[0]}:{addr[1]}", self._gone)

    def _gone(self, stream: _Stream, why: str) -> None:
        log.info("MAVLink: %s %s", stream.peer.name, why)

    def _lost(self, stream: _Stream, why: str) -> None:
        """The one connection of ``tcp:`` or a serial link dropped: re-open it later."""
        log.warning("MAVLink: %s %s; re-opening it", stream.peer.name, why)
        if self._serial is not None:
            with contextlib.suppress(Exception):
                self._serial.close()
            self._serial = None
        self._reconnect_at = self._clock() + self._backoff

    def _reconnect(self, now: float) -> None:
        self._reconnect_at = None
        if self.url.kind == "tcp":
            if not self._connect(blocking=False):
                self._retry_later(now, "cannot connect")
            return
        try:
            self._open_serial()
        except LinkError as exc:
            self._retry_later(now, str(exc))
            return
        self.reconnects += 1
        self._down_logged = False

    def _retry_later(self, now: float, why: str) -> None:
        if not self._down_logged:
            log.warning("MAVLink: %s: %s; trying again every %g s at most", self.url, why, RECONNECT_MAX_S)
            self._down_logged = True
        self._backoff = min(self._backoff * 2, RECONNECT_MAX_S)
        self._reconnect_at = now + self._backoff

    def _update(self, stream: _Stream) -> None:
        """Register what ``stream`` waits for now (reading unless paused, writing while output waits)."""
        events = stream.events()
        if stream.closed or events == stream.registered:
            return
        if stream.registered and events:
            self._sel.modify(stream, events, stream)
        elif events:
            self._sel.register(stream, events, stream)
        else:
            self._sel.unregister(stream)
        stream.registered = events

    def _forget(self, stream: _Stream) -> None:
        if stream.registered:
            with contextlib.suppress(KeyError, ValueError, OSError):
                self._sel.unregister(stream)
            stream.registered = 0
        if stream in self._streams:
            self._streams.remove(stream)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
