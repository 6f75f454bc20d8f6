"""The local control and telemetry socket: a Unix stream socket carrying JSON lines.

Each request line is one JSON object (``docs/control-socket.md``); each gets one JSON line back,
``{"ok": true, ...}`` or ``{"ok": false, "error": "..."}`` naming the field, and a request's ``"id"`` is
echoed. ``{"cmd": "watch"}`` turns the connection into a telemetry stream: one record per line until the
client goes away. An adapter on the command layer: every request goes through the
:class:`~bridge.daemon.commands.service.CommandService` under the client's name, so a reply reflects
the state after the request was applied, and a request that timed out was never applied.

Bounds: at most :data:`MAX_CONNECTIONS` connections (more are refused in one line), taken at most
:data:`ACCEPTS_PER_S` a second; each connection may
send :data:`LINES_PER_S` lines a second (blank ones included) with a burst of :data:`BURST`, beyond
which the server stops reading from it for a while (the kernel's buffers then push back on the sender),
so no client, however fast, costs the loop time; lines are split in linear time.

Access: the socket file has mode ``socket.mode`` (0660 by default: owner and group); a connection whose
peer (``SO_PEERCRED``) is neither this user, root, nor a member of the socket's group is refused. Lines
longer than :data:`MAX_LINE` bytes are refused and the connection closed. A stale socket file left by a
killed daemon is replaced; a live one (another daemon answers) is an error.
"""

from __future__ import annotations

import contextlib
import grp
import json
import logging
import os
import socket
import stat
import struct
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bridge.daemon.commands.limits import TokenBucket
from bridge.daemon.commands.service import CommandService
from bridge.errors import DeviceError

log = logging.getLogger(__name__)

__all__ = ["MAX_LINE", "ControlSocketError", "ControlSocketServer", "peer_allowed"]

MAX_LINE = 64 * 1024
MAX_CONNECTIONS = 32
LINES_PER_S = 200.0
BURST = 400.0
ACCEPTS_PER_S = 100.0  # new connections taken a second (the kernel's backlog holds the rest meanwhile)


class ControlSocketError(DeviceError):
    """The socket cannot be served (path in use by a live daemon, not creatable): one line, exit 1."""


def _peer(conn: socket.socket) -> tuple[int, int, int]:
    creds = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    pid, uid, gid = struct.unpack("3i", creds)
    return pid, uid, gid


def _groups_of(pid: int) -> set[int]:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("Groups:"):
                return {int(g) for g in line.split()[1:]}
    except OSError:
        pass
    return set()


def _check_directory(directory: Path) -> None:
    """The socket's directory must be this user's or root's, and not writable by every user (unless it
    is sticky, as /tmp is): whoever controls it could swap the socket, or (with a set-group-ID
    directory) hand the socket file, and so the peer check, to a group of their own (the
    ``/tmp/bridge-UID`` fallback is a name any local user can create first)."""
    st = directory.stat()
    if st.st_uid not in (os.getuid(), 0):
        raise ControlSocketError(
            f"{directory}: owned by another user (uid {st.st_uid}); not serving a socket in it"
        )
    if st.st_mode & stat.S_IWOTH and not st.st_mode & stat.S_ISVTX:
        raise ControlSocketError(f"{directory}: every user may write to it; not serving a socket in it")


def peer_allowed(pid: int, uid: int, gid: int, sock_gid: int, own_uid: int | None = None) -> bool:
    """Whether a peer may use the socket: this user, root, or a member of the socket file's group."""
    me = os.getuid() if own_uid is None else own_uid
    if uid in (me, 0):
        return True
    return gid == sock_gid or sock_gid in _groups_of(pid)


class ControlSocketServer:
    """Serves the socket at ``path`` in background threads until :meth:`close`."""

    def __init__(
        self,
        path: Path,
        service: CommandService,
        *,
        mode: int = 0o660,
        client_name: Callable[[int, int], str] | None = None,
    ) -> None:
        self.path = path
        self.service = service
        self.mode = mode
        self._client_name = client_name or (lambda pid, uid: f"socket:{uid}")
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()
        self._conns: set[socket.socket] = set()
        self._lock = threading.Lock()
        self.refused = 0

    # -- lifecycle --------------------------------------------------------------------------------------
    def start(self) -> None:
        path = self.path
        try:
            if not path.parent.exists():
                path.parent.mkdir(parents=True, mode=0o750)
            _check_directory(path.parent)
            if path.exists() or path.is_symlink():
                if not stat.S_ISSOCK(path.lstat().st_mode):
                    raise ControlSocketError(f"{path}: exists and is not a socket")
                if self._alive(path):
                    raise ControlSocketError(f"{path}: another daemon is serving this socket")
                path.unlink()
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            old = os.umask(0o777 & ~self.mode)
            try:
                sock.bind(str(path))
            finally:
                os.umask(old)
            os.chmod(path, self.mode)
            sock.listen(64)
        except ControlSocketError:
            raise
        except OSError as exc:
            raise ControlSocketError(
                f"{path}: cannot serve the control socket: {exc.strerror or exc}"
            ) from None
        self._sock = sock
        self._thread = threading.Thread(target=self._accept, name="control-socket", daemon=True)
        self._thread.start()
        log.info("control socket at %s", path)

    @staticmethod
    def _alive(path: Path) -> bool:
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        probe.settimeout(0.5)
        try:
            probe.connect(str(path))
        except OSError:
            return False
        finally:
            probe.close()
        return True

    def close(self) -> None:
        self._closing.set()
        sock = self._sock
        self._sock = None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            sock.close()
            with contextlib.suppress(OSError):
                if stat.S_ISSOCK(self.path.lstat().st_mode):
                    self.path.unlink()
        with self._lock:
            conns = list(self._conns)
        for c in conns:
            with contextlib.suppress(OSError):
                c.shutdown(socket.SHUT_RDWR)
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    # -- serving ----------------------------------------------------------------------------------------
    def _accept(self) -> None:
        clock = self.service.clock
        bucket = TokenBucket(ACCEPTS_PER_S, MAX_CONNECTIONS, clock.monotonic())
        while not self._closing.is_set():
            sock = self._sock
            if sock is None:
                return
            wait = bucket.take(clock.monotonic())
            if wait > 0 and self._closing.wait(wait):
                return
            try:
                conn, _ = sock.accept()
            except OSError:
                return
            try:
                pid, uid, gid = _peer(conn)
                sock_gid = os.stat(self.path).st_gid
            except OSError:
                conn.close()
                continue
            if not peer_allowed(pid, uid, gid, sock_gid):
                self.refused += 1
                log.warning("control socket: refused uid %d (pid %d)", uid, pid)
                with contextlib.suppress(OSError):
                    conn.sendall(b'{"ok": false, "error": "permission denied"}\n')
                conn.close()
                continue
            with self._lock:
                full = len(self._conns) >= MAX_CONNECTIONS
                if not full:
                    self._conns.add(conn)
            if full:
                self.refused += 1
                with contextlib.suppress(OSError):
                    conn.settimeout(0.1)
                    conn.sendall(
                        b'{"ok": false, "error": "%d connections are open (the most this socket serves)"}\n'
                        % MAX_CONNECTIONS
                    )
                conn.close()
                continue
            threading.Thread(
                target=self._serve,
                args=(conn, self._client_name(pid, uid)),
                name="control-client",
                daemon=True,
            ).start()

    def _serve(self, conn: socket.socket, client: str) -> None:
        buf = bytearray()
        clock = self.service.clock
        bucket = TokenBucket(LINES_PER_S, BURST, clock.monotonic())
        try:
            while not self._closing.is_set():
                chunk = conn.recv(65536)
                if not chunk:
                    return
                buf += chunk
                start = 0
                while True:
                    end = buf.find(b"\n", start)
                    if end < 0:
                        break
                    line = bytes(buf[start:end])
                    start = end + 1
                    if len(line) > MAX_LINE:
                        self._send(conn, {"ok": False, "error": f"line longer than {MAX_LINE} bytes"})
                        return
                    wait = bucket.take(clock.monotonic())
                    # too fast: stop reading for a while (the sender is pushed back)
                    if wait > 0 and self._closing.wait(wait):
                        return
                    if line.strip() and not self._handle(conn, line, client):
                        return
                del buf[:start]
                if len(buf) > MAX_LINE:
                    self._send(conn, {"ok": False, "error": f"line longer than {MAX_LINE} bytes"})
                    return
        except OSError:
            return
        finally:
            with self._lock:
                self._conns.discard(conn)
            conn.close()

    @staticmethod
    def _send(conn: socket.socket, obj: dict[str, Any]) -> None:
        conn.sendall(json.dumps(obj, separators=(", ", ": ")).encode() + b"\n")

    def _handle(self, conn: socket.socket, line: bytes, client: str) -> bool:
        """One request; False ends the connection."""
        try:
            msg = json.loads(line)
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:  # RecursionError: nested too deep
            self._send(conn, {"ok": False, "error": f"not a JSON line: {exc}"})
            return True
        ident = msg.get("id") if isinstance(msg, dict) else None
        if isinstance(msg, dict) and msg.get("cmd") == "watch":
            extra = set(msg) - {"cmd", "id"}
            if extra:
                self._send(conn, {"ok": False, "error": f"watch: unknown field '{sorted(extra)[0]}'"})
                return True
            self._watch(conn, ident)
            return False
        reply = self.service.ask(msg, client)
        if ident is not None:
            reply = {**reply, "id": ident}
        self._send(conn, reply)
        return True

    def _watch(self, conn: socket.socket, ident: object) -> None:
        sub = self.service.subscribe()
        try:
            head: dict[str, Any] = {"ok": True, "watching": True}
            if ident is not None:
                head["id"] = ident
            self._send(conn, head)
            conn.settimeout(0.0)
            while not self._closing.is_set() and not sub.closed:
                rec = sub.get(0.5)
                try:
                    if conn.recv(1, socket.MSG_PEEK) == b"":
                        return  # the client closed its end
                except BlockingIOError:
                    pass
                if rec is not None:
                    conn.settimeout(2.0)
                    self._send(conn, rec)
                    conn.settimeout(0.0)
        except OSError:
            return
        finally:
            sub.close()


def group_name(gid: int) -> str:
    try:
        return grp.getgrgid(gid).gr_name
    except KeyError:
        return str(gid)
