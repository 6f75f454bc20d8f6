"""Runtime control channel: a Unix socket speaking JSON lines, to inject faults while the bus runs.

Each request is one JSON object on one line; each gets exactly one JSON line back, ``{"ok": true, ...}``
or ``{"ok": false, "error": "..."}``. Requests are handled in the server's loop thread, between packets,
so a reply means the change is in effect. The commands are listed in ``COMMANDS`` and documented in
docs/firmware-sim.md.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import socket
import stat
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol

from firmware_sim.dxl.server import BusServer, WireStats
from firmware_sim.errors import SimInputError

log = logging.getLogger(__name__)

#: Hardware Error Status (70) bit numbers, by the names the control channel accepts.
HARDWARE_ERROR_BITS: dict[str, int] = {
    "input_voltage": 0,
    "overheating": 2,
    "encoder": 3,
    "electrical_shock": 4,
    "overload": 5,
}

_MAX_LINE = 65536


class ServoControls(Protocol):
    """What the channel needs of a simulated servo (``firmware_sim.dxl.servo.Servo``)."""

    def inject_hardware_error(self, bit: int, now: float | None = None) -> None: ...
    def set_input_voltage(self, raw: int, now: float | None = None) -> None: ...
    def set_temperature(self, celsius: int, now: float | None = None) -> None: ...
    def advance(self, now: float) -> None: ...

    @property
    def mem(self) -> bytearray: ...


class ParserStats(Protocol):
    """The bus's packet-receiver counters (``firmware_sim.dxl.bus.Bus``), reported with ``state``."""

    def parser_stats(self, now: float | None = None) -> dict[str, int]: ...
    def reset_parser_stats(self) -> None: ...


class CommandError(Exception):
    """A request the channel refuses; its message goes back as ``{"ok": false, "error": ...}``."""


def _field(req: Mapping[str, Any], name: str) -> Any:
    if name not in req:
        raise CommandError(f"{req.get('cmd')}: missing field '{name}'")
    return req[name]


def _number(req: Mapping[str, Any], name: str, lo: float, hi: float) -> float:
    value = _field(req, name)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise CommandError(f"{req['cmd']}: field '{name}' must be a number, got {value!r}")
    if not lo <= value <= hi:
        raise CommandError(f"{req['cmd']}: field '{name}' must be in [{lo:g}, {hi:g}], got {value!r}")
    return float(value)


def _integer(req: Mapping[str, Any], name: str, lo: int, hi: int) -> int:
    value = _field(req, name)
    if isinstance(value, bool) or not isinstance(value, int):
        raise CommandError(f"{req['cmd']}: field '{name}' must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise CommandError(f"{req['cmd']}: field '{name}' must be in [{lo}, {hi}], got {value!r}")
    return value


def parse_hex_bytes(text: str) -> bytes:
    """``"ff 00 12"`` (spaces optional) -> bytes; CommandError on anything else."""
    cleaned = "".join(text.split())
    try:
        return bytes.fromhex(cleaned)
    except ValueError:
        raise CommandError(f"garbage: field 'bytes' is not hex byte text: {text!r}") from None


class ControlCommands:
    """The command set, acting on a server and its servos (called in the server's loop thread).

    ``servos`` returns the servos by their current ID (IDs change when the host writes them);
    ``parser``, when given, adds the receiver's counters to ``state``'s ``stats`` (and ``reset_stats``
    zeroes them).
    """

    def __init__(
        self,
        server: BusServer,
        servos: Callable[[], Mapping[int, ServoControls]],
        parser: ParserStats | None = None,
    ) -> None:
        self.server = server
        self.servos = servos
        self.parser = parser
        self.handlers: dict[str, Callable[[Mapping[str, Any]], dict[str, Any]]] = {
            "state": self._state,
            "drop_rate": self._drop_rate,
            "corrupt_rate": self._corrupt_rate,
            "delay": self._delay,
            "garbage": self._garbage,
            "vanish": self._vanish,
            "appear": self._appear,
            "hardware_error": self._hardware_error,
            "voltage": self._voltage,
            "temperature": self._temperature,
            "turn": self._turn,
            "load": self._load,
            "reset_stats": self._reset_stats,
            "peek": self._peek,
        }

    def handle_line(self, line: bytes) -> dict[str, Any]:
        try:
            req = json.loads(line)
        except (ValueError, UnicodeDecodeError) as exc:
            return {"ok": False, "error": f"not a JSON line: {exc}"}
        if not isinstance(req, dict):
            return {"ok": False, "error": "request must be a JSON object"}
        return self.handle(req)

    def handle(self, req: Mapping[str, Any]) -> dict[str, Any]:
        cmd = req.get("cmd")
        handler = self.handlers.get(cmd) if isinstance(cmd, str) else None
        if handler is None:
            known = ", ".join(sorted(self.handlers))
            return {"ok": False, "error": f"unknown cmd {cmd!r} (known: {known})"}
        try:
            result = handler(req)
        except (CommandError, ValueError) as exc:  # ValueError: the servo refused the value
            return {"ok": False, "error": str(exc)}
        log.info("control: %s -> %s", dict(req), result)
        return {"ok": True, **result}

    def _servo(self, req: Mapping[str, Any]) -> tuple[int, ServoControls]:
        servo_id = _integer(req, "id", 0, 252)
        servos = self.servos()
        if servo_id not in servos:
            raise CommandError(f"{req['cmd']}: no servo with id {servo_id} (ids: {sorted(servos)})")
        return servo_id, servos[servo_id]

    def _state(self, req: Mapping[str, Any]) -> dict[str, Any]:
        s = self.server
        stats: dict[str, int] = s.stats.as_dict()
        if self.parser is not None:
            stats.update(self.parser.parser_stats(s.clock()))  # a packet torn by now is counted
        return {
            "link": str(s.link.path),
            "device": s.link.device if s.link_up else None,
            "up": s.link_up,
            "generation": s.generation,
            "host_baud": s.host_baud(),
            "wire_timing": s.wire_timing,
            "drop_rate": s.faults.drop_rate,
            "corrupt_rate": s.faults.corrupt_rate,
            "delay_s": s.faults.delay_s,
            "ids": sorted(self.servos()),
            "stats": stats,
            "timing": s.timing_summary(),
        }

    def _drop_rate(self, req: Mapping[str, Any]) -> dict[str, Any]:
        self.server.faults.drop_rate = _number(req, "value", 0.0, 1.0)
        return {"drop_rate": self.server.faults.drop_rate}

    def _corrupt_rate(self, req: Mapping[str, Any]) -> dict[str, Any]:
        self.server.faults.corrupt_rate = _number(req, "value", 0.0, 1.0)
        return {"corrupt_rate": self.server.faults.corrupt_rate}

    def _delay(self, req: Mapping[str, Any]) -> dict[str, Any]:
        self.server.faults.delay_s = _number(req, "seconds", 0.0, 60.0)
        return {"delay_s": self.server.faults.delay_s}

    def _garbage(self, req: Mapping[str, Any]) -> dict[str, Any]:
        text = _field(req, "bytes")
        if not isinstance(text, str):
            raise CommandError(f"garbage: field 'bytes' must be hex text like \"ff 00 12\", got {text!r}")
        data = parse_hex_bytes(text)
        when = req.get("when", "now")
        if when not in ("now", "next_reply"):
            raise CommandError(f"garbage: field 'when' must be 'now' or 'next_reply', got {when!r}")
        self.server.inject_garbage(data, before_reply=when == "next_reply")
        return {"bytes": len(data), "when": when}

    def _vanish(self, req: Mapping[str, Any]) -> dict[str, Any]:
        seconds = _number(req, "seconds", 0.0, 3600.0) if "seconds" in req else None
        self.server.vanish(seconds)
        return {"up": False, "seconds": seconds}

    def _appear(self, req: Mapping[str, Any]) -> dict[str, Any]:
        self.server.appear()
        return {"up": True, "device": self.server.link.device, "generation": self.server.generation}

    def _hardware_error(self, req: Mapping[str, Any]) -> dict[str, Any]:
        servo_id, servo = self._servo(req)
        kind = _field(req, "kind")
        if kind not in HARDWARE_ERROR_BITS:
            known = ", ".join(HARDWARE_ERROR_BITS)
            raise CommandError(f"hardware_error: field 'kind' must be one of {known}, got {kind!r}")
        servo.inject_hardware_error(HARDWARE_ERROR_BITS[kind], now=self.server.clock())
        return {"id": servo_id, "kind": kind, "bit": HARDWARE_ERROR_BITS[kind]}

    def _voltage(self, req: Mapping[str, Any]) -> dict[str, Any]:
        servo_id, servo = self._servo(req)
        raw = _integer(req, "raw", 0, 65535)
        servo.set_input_voltage(raw, now=self.server.clock())
        return {"id": servo_id, "raw": raw}

    def _temperature(self, req: Mapping[str, Any]) -> dict[str, Any]:
        servo_id, servo = self._servo(req)
        celsius = _integer(req, "celsius", 0, 255)
        servo.set_temperature(celsius, now=self.server.clock())
        return {"id": servo_id, "celsius": celsius}

    def _turn(self, req: Mapping[str, Any]) -> dict[str, Any]:
        """A hand turns the shaft by ``ticks`` (free with torque off; resisted and returned with it on)."""
        servo_id, servo = self._servo(req)
        ticks = _integer(req, "ticks", -1_000_000, 1_000_000)
        turn = getattr(servo, "turn", None)  # the X-series servos' (an AX-12A has no forces model)
        if turn is None:
            raise CommandError(f"turn: servo {servo_id} has no simulated shaft forces (X-series only)")
        turn(ticks, now=self.server.clock())
        return {"id": servo_id, "ticks": ticks}

    def _load(self, req: Mapping[str, Any]) -> dict[str, Any]:
        """A steady external torque (N m, positive toward increasing ticks; 0 removes it)."""
        servo_id, servo = self._servo(req)
        torque = _number(req, "torque", -100.0, 100.0)
        set_load = getattr(servo, "set_load", None)
        if set_load is None:
            raise CommandError(f"load: servo {servo_id} has no simulated shaft forces (X-series only)")
        set_load(torque, now=self.server.clock())
        return {"id": servo_id, "torque": torque}

    def _peek(self, req: Mapping[str, Any]) -> dict[str, Any]:
        """Read a servo's control table as the firmware holds it, without a packet on the wire (a second
        host on the bus would take the replies meant for the one under test)."""
        servo_id, servo = self._servo(req)
        size = len(servo.mem)
        address = _integer(req, "address", 0, size - 1)
        length = _integer(req, "length", 1, size - address) if "length" in req else 1
        servo.advance(self.server.clock())  # present values as of now
        data = bytes(servo.mem[address : address + length])
        value = int.from_bytes(data, "little", signed=length == 4)
        return {"id": servo_id, "address": address, "length": length, "hex": data.hex(" "), "value": value}

    def _reset_stats(self, req: Mapping[str, Any]) -> dict[str, Any]:
        self.server.stats = WireStats()
        self.server.lateness.clear()
        if self.parser is not None:
            self.parser.reset_parser_stats()
        return {}


class ControlChannel:
    """A listening Unix socket at ``path`` whose clients' lines go to ``commands``.

    ``open()`` binds (replacing a stale socket file, refusing anything else) and registers with the
    server's loop; ``close()`` unregisters, closes the clients and removes the socket file.
    """

    def __init__(self, path: str | os.PathLike[str], server: BusServer, commands: ControlCommands) -> None:
        self.path = Path(path)
        self.server = server
        self.commands = commands
        self._listener: socket.socket | None = None
        self._clients: dict[int, tuple[socket.socket, bytearray]] = {}

    def open(self) -> None:
        try:
            mode: int | None = os.lstat(self.path).st_mode
        except FileNotFoundError:
            mode = None
        if mode is not None:
            if not stat.S_ISSOCK(mode):
                raise SimInputError(f"{self.path}: exists and is not a socket; refusing to replace it")
            self.path.unlink()
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            listener.bind(str(self.path))
        except OSError as exc:
            listener.close()
            raise SimInputError(f"{self.path}: cannot create the control socket: {exc.strerror}") from exc
        listener.listen(8)
        listener.setblocking(False)
        self._listener = listener
        self.server.add_reader(listener.fileno(), self._accept)

    def close(self) -> None:
        for fd in list(self._clients):
            self._drop(fd)
        if self._listener is not None:
            self.server.remove_reader(self._listener.fileno())
            self._listener.close()
            self._listener = None
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()

    def _accept(self) -> None:
        assert self._listener is not None
        try:
            conn, _ = self._listener.accept()
        except BlockingIOError:
            return
        conn.setblocking(False)
        fd = conn.fileno()
        self._clients[fd] = (conn, bytearray())
        self.server.add_reader(fd, lambda: self._on_client(fd))

    def _drop(self, fd: int) -> None:
        conn, _ = self._clients.pop(fd)
        self.server.remove_reader(fd)
        conn.close()

    def _on_client(self, fd: int) -> None:
        conn, buf = self._clients[fd]
        try:
            data = conn.recv(65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            self._drop(fd)
            return
        buf += data
        while b"\n" in buf:
            line, _, rest = bytes(buf).partition(b"\n")
            buf[:] = rest
            if line.strip():
                reply = self.commands.handle_line(line)
                try:
                    conn.setblocking(True)
                    conn.sendall(json.dumps(reply).encode() + b"\n")
                    conn.setblocking(False)
                except OSError:
                    self._drop(fd)
                    return
        if len(buf) > _MAX_LINE:
            self._drop(fd)


class ControlClient:
    """A blocking client for tests and scripts: ``ControlClient(path).send({"cmd": "state"})``."""

    def __init__(self, path: str | os.PathLike[str], timeout: float = 5.0) -> None:
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.settimeout(timeout)
        self._sock.connect(str(path))
        self._file = self._sock.makefile("rb")

    def send(self, request: Mapping[str, Any]) -> dict[str, Any]:
        self._sock.sendall(json.dumps(dict(request)).encode() + b"\n")
        line = self._file.readline()
        if not line:
            raise ConnectionError("control socket closed")
        reply: dict[str, Any] = json.loads(line)
        return reply

    def close(self) -> None:
        self._file.close()
        self._sock.close()

    def __enter__(self) -> ControlClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
