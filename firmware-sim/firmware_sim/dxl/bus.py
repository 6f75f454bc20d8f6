"""A bus of simulated servos: host bytes in, status packets out, in wire order.

Pure code, no I/O, no clock: the transport (``server.py``) passes ``now`` and the baud the host set, and
puts each :class:`Reply` on the wire after its ``return_delay_s``.

Which instruction gets which answer (e-manual Protocol 2.0, Status Return Level):

- Ping is always answered; Read, Sync Read, Bulk Read and their Fast forms need Status Return Level >= 1;
  everything else needs level 2. A servo answers only packets to its own ID; packets to its Secondary ID
  (12) are executed without a reply, and cannot modify the EEPROM area (e-manual Secondary ID).
- Broadcast (0xFE): Ping -> every servo answers, in ID order; Write, Reg Write, Action, Reboot, Clear,
  Factory Reset (0x01/0x02; 0xFF is ignored on broadcast, firmware >= 42), Sync Write, Bulk Write -> no
  reply; Read -> nothing.
- Sync Read / Bulk Read: one status packet per listed servo, in list order; a listed ID nobody has is
  skipped (the host times out on it). Fast Sync Read / Fast Bulk Read: ONE status packet (ID 0xFE) with
  every servo's block and running CRCs (``protocol2.encode_fast_status``), returned as a single Reply
  carrying the first listed servo's ID and Return Delay Time: each later servo appends its block as soon
  as it has heard the previous one, so return delays do not add up. If a listed servo is missing, the
  packet stops before its block (its LEN still counts every listed servo, as the first servo wrote it):
  the host sees a short packet and times out, as on a real bus. A Fast read whose reply would be longer
  than :data:`MAX_PACKET_LEN` (1024 bytes, the firmware's packet buffer) is not answered at all.
- A packet with a bad CRC addressed to a servo's own ID is answered with error 3 (CRC Error), under the
  same Status Return Level rule as the instruction byte it carried; broadcast ones are dropped silently.
  (The e-manual lists error 3 as "CRC of the sent Packet does not match" without saying when it is sent;
  answering it when the ID is readable is what makes the error number observable at all.)
- The status of an instruction goes out under the ID and Return Delay Time the servo had when the packet
  arrived (a Write that changes the ID is answered from the old one, which the SDK waits for); whether
  to answer at all is decided by the Status Return Level after the instruction ran. Undefined
  instructions (and Control Table Backup, 0x20, not simulated) get error 2 (Instruction Error).
- Servos whose Baud Rate register does not match ``host_baud`` (when given; within 3 %, the UART
  tolerance, which matters for the AX-12A's 2 Mbps/(n+1) rates), servos restarting after a Reboot, and
  X-series servos switched to Protocol 1.0 (register 13) neither see nor answer the packet.
- Protocol 1.0: AX-12A servos (``protocol1.AxServo``) on the same bus get the Protocol 1.0 packets: Ping,
  Read, Write, Reg Write, Action, Factory Reset, Sync Write; broadcast gets no reply in Protocol 1.0.
  X-series servos are not simulated in Protocol 1.0 mode (they go silent).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from . import protocol1 as p1
from .control_table import EEPROM_END, model_spec
from .protocol2 import (
    BROADCAST_ID,
    MAX_PACKET_LEN,
    ErrorNumber,
    InstructionPacket,
    PacketParser,
    encode_fast_status,
    encode_status,
)
from .servo import Servo

AnyServo = Servo | p1.AxServo
_BAUD_TOLERANCE = 0.03

_PING = 0x01
_READ = 0x02
_WRITE = 0x03
_REG_WRITE = 0x04
_ACTION = 0x05
_FACTORY_RESET = 0x06
_REBOOT = 0x08
_CLEAR = 0x10
_SYNC_READ = 0x82
_SYNC_WRITE = 0x83
_FAST_SYNC_READ = 0x8A
_BULK_READ = 0x92
_BULK_WRITE = 0x93
_FAST_BULK_READ = 0x9A
_READS = frozenset({_READ, _SYNC_READ, _FAST_SYNC_READ, _BULK_READ, _FAST_BULK_READ})
_CHANGES_IDS = frozenset({_WRITE, _ACTION, _FACTORY_RESET, _SYNC_WRITE, _BULK_WRITE, _REBOOT})


@dataclass(frozen=True, slots=True)
class Reply:
    servo_id: int
    data: bytes  # the whole status packet as it goes on the wire (stuffed, with CRC)
    return_delay_s: float  # this servo's Return Delay Time in seconds (2 us units * register 9)


def _level_needed(instruction: int) -> int:
    if instruction == _PING:
        return 0
    return 1 if instruction in _READS else 2


class Bus:
    def __init__(self, servos: Iterable[AnyServo]) -> None:
        self._all: list[AnyServo] = list(servos)
        self._parser = PacketParser()
        self._parser1: p1.Protocol1Parser | None = None
        self._by_id: dict[int, list[AnyServo]] = {}
        self._first: dict[int, AnyServo] = {}
        self._ordered: list[Servo] = []
        self._ordered1: list[p1.AxServo] = []
        self._ids: list[int] = []
        self._reindex()

    @classmethod
    def create(
        cls,
        ids: Sequence[int],
        model: str,
        models_of: Mapping[int, str] | None = None,
        baud: int = 57600,
        *,
        firmware: int | None = None,
        hard_stops: Mapping[int, tuple[int, int]] | None = None,
    ) -> Bus:
        """Factory-fresh servos with these IDs, all at ``baud`` bps; raises ValueError on bad input.
        ``firmware``: every X-series servo's Firmware Version (default: the model's); ``hard_stops``:
        by ID, the shaft's mechanical stops (world ticks, :mod:`firmware_sim.dxl.forces`)."""
        servos: list[AnyServo] = []
        seen: set[int] = set()
        for servo_id in ids:
            if not 0 <= servo_id <= 252:
                raise ValueError(f"servo ID {servo_id} is not 0-252")
            if servo_id in seen:
                raise ValueError(f"servo ID {servo_id} given twice")
            seen.add(servo_id)
            name = (models_of or {}).get(servo_id, model)
            if name.strip().upper() in ("AX-12A", "AX-12"):
                servos.append(p1.AxServo(servo_id=servo_id, baud_index=ax_baud_index(baud)))
                continue
            try:
                spec = model_spec(name)
            except KeyError as exc:
                raise ValueError(str(exc.args[0])) from None
            index = next((k for k, v in spec.baud_rates.items() if v == baud), None)
            if index is None:
                rates = ", ".join(str(v) for v in spec.baud_rates.values())
                raise ValueError(f"baud {baud} is not a {spec.name} baud rate ({rates})")
            stop = (hard_stops or {}).get(servo_id)
            servos.append(Servo(spec, servo_id=servo_id, baud_index=index, firmware=firmware, hard_stop=stop))
        for servo_id in models_of or {}:
            if servo_id not in seen:
                raise ValueError(f"model given for ID {servo_id}, which is not on the bus")
        for servo_id in hard_stops or {}:
            if servo_id not in seen:
                raise ValueError(f"hard stop given for ID {servo_id}, which is not on the bus")
            if isinstance(next(s for s in servos if s.id == servo_id), p1.AxServo):
                raise ValueError(f"hard stop given for ID {servo_id}, an AX-12A (X-series only)")
        return cls(servos)

    # ----------------------------------------------------------------- bookkeeping
    @property
    def servos(self) -> dict[int, AnyServo]:
        """Servos by current ID (if two share an ID, the first added)."""
        return self._first

    @property
    def all_servos(self) -> list[AnyServo]:
        """Every servo, in the order given."""
        return list(self._all)

    def add(self, servo: AnyServo) -> None:
        self._all.append(servo)
        self._reindex()

    def _reindex(self) -> None:
        by_id: dict[int, list[AnyServo]] = {}
        ordered = sorted(self._all, key=lambda s: s.id)
        for s in ordered:
            by_id.setdefault(s.id, []).append(s)
        self._ordered = [s for s in ordered if isinstance(s, Servo)]
        self._ordered1 = [s for s in ordered if isinstance(s, p1.AxServo)]
        if self._ordered1 and self._parser1 is None:
            self._parser1 = p1.Protocol1Parser()
        self._by_id = by_id
        self._first = {k: v[0] for k, v in by_id.items()}
        self._ids = [x.id for x in self._all]

    def advance(self, now: float) -> None:
        self._parser.expire(now)  # a packet torn at the end is dropped (and counted) without a next byte
        for s in self._all:
            s.advance(now)

    def parser_stats(self, now: float | None = None) -> dict[str, int]:
        """The Protocol 2.0 receiver's counters: ``torn_packets`` (dropped part-way after the 1.5 ms
        byte-to-byte time), ``skipped_bytes`` (no part of a whole packet: noise, false starts, packets
        whose CRC failed), ``crc_errors`` (instruction packets with a bad CRC), ``pending_bytes`` (held
        now, waiting for the rest of a packet). A host that sends only whole packets leaves the first
        three at 0, and ``pending_bytes`` at 0 between its packets. With ``now``, a partial packet
        overdue by then is dropped (and counted) first."""
        p = self._parser
        if now is not None:
            p.expire(now)
        return {
            "torn_packets": p.torn,
            "skipped_bytes": p.skipped,
            "crc_errors": p.crc_errors,
            "pending_bytes": p.pending,
        }

    def reset_parser_stats(self) -> None:
        p = self._parser
        p.torn = p.skipped = p.crc_errors = 0

    # ----------------------------------------------------------------- packets
    def feed(self, data: bytes, now: float, host_baud: int | None = None) -> list[Reply]:
        """Bytes from the host; returns the replies in wire order."""
        packets = self._parser.feed(data, now)
        packets1 = self._parser1.feed(data, now) if self._parser1 is not None else []
        if not packets and not packets1:
            return []
        self.advance(now)
        out: list[Reply] = []
        for pkt in packets:
            self._handle(pkt, now, host_baud, out)
        for pkt in packets1:
            self._handle1(pkt, now, host_baud, out)
        return out

    @staticmethod
    def _hears(s: AnyServo, now: float, host_baud: int | None) -> bool:
        if (
            host_baud is not None
            and s.baud != host_baud
            and abs(s.baud - host_baud) > _BAUD_TOLERANCE * host_baud
        ):
            return False
        return s.listening(now)

    def _handle(self, pkt: InstructionPacket, now: float, host_baud: int | None, out: list[Reply]) -> None:
        hearing = [s for s in self._ordered if s.protocol == 2 and self._hears(s, now, host_baud)]
        if not hearing:
            return
        target = pkt.servo_id
        inst = pkt.instruction
        if not pkt.crc_ok:
            if target != BROADCAST_ID:
                for s in hearing:
                    if s.id == target and s.status_return_level >= _level_needed(inst):
                        out.append(self._status(s, ErrorNumber.CRC))
            return
        if target == BROADCAST_ID:
            for s in hearing:
                s.note_instruction(now)
            self._broadcast(pkt, hearing, now, out)
        else:
            for s in hearing:
                if s.id == target:
                    s.note_instruction(now)
                    self._unicast(pkt, s, now, out, reply=True)
                elif s.secondary_id == target:
                    s.note_instruction(now)
                    self._unicast(pkt, s, now, out, reply=False)
        if inst in _CHANGES_IDS and self._ids != [x.id for x in self._all]:
            self._reindex()

    @staticmethod
    def _status(
        s: Servo, error: int, params: bytes = b"", servo_id: int | None = None, delay: float | None = None
    ) -> Reply:
        sid = s.id if servo_id is None else servo_id
        rdt = s.return_delay_s if delay is None else delay
        return Reply(sid, encode_status(sid, s.status_error(error), params), rdt)

    def _unicast(self, pkt: InstructionPacket, s: Servo, now: float, out: list[Reply], reply: bool) -> None:
        inst = pkt.instruction
        p = pkt.params
        params = b""
        reboot = False
        status_id = s.id  # the status goes out under the ID (and delay) the packet was addressed to
        delay = s.return_delay_s
        if inst == _PING:
            err: int = ErrorNumber.NONE
            params = s.ping_params()
        elif inst == _READ:
            if len(p) != 4:
                err = ErrorNumber.DATA_LENGTH
            else:
                err, params = _read_reply(s, p[0] | p[1] << 8, p[2] | p[3] << 8)
        elif inst in (_WRITE, _REG_WRITE):
            if len(p) < 3:
                err = ErrorNumber.DATA_LENGTH
            elif not reply and (p[0] | p[1] << 8) < EEPROM_END:
                err = ErrorNumber.ACCESS  # e-manual: the Secondary ID cannot modify the EEPROM area
            elif inst == _WRITE:
                err = s.write(p[0] | p[1] << 8, p[2:], now)
            else:
                err = s.reg_write(p[0] | p[1] << 8, p[2:])
        elif inst == _ACTION:
            err = s.action(now)
        elif inst == _FACTORY_RESET:
            if len(p) != 1:
                err = ErrorNumber.DATA_LENGTH
            elif not reply:
                err = ErrorNumber.ACCESS
            else:
                err = s.factory_reset(p[0], now)
                reboot = err == ErrorNumber.NONE
        elif inst == _REBOOT:
            err = ErrorNumber.NONE
            reboot = True
        elif inst == _CLEAR:
            err = s.clear(p, now)
        else:
            err = ErrorNumber.INSTRUCTION
        if reply and s.status_return_level >= _level_needed(inst):
            out.append(self._status(s, err, params, status_id, delay))
        if reboot:
            s.reboot(now)

    def _broadcast(self, pkt: InstructionPacket, hearing: list[Servo], now: float, out: list[Reply]) -> None:
        inst = pkt.instruction
        p = pkt.params
        if inst == _PING:
            for s in hearing:  # already in ID order
                out.append(self._status(s, ErrorNumber.NONE, s.ping_params()))
        elif inst == _WRITE:
            if len(p) >= 3:
                for s in hearing:
                    s.write(p[0] | p[1] << 8, p[2:], now)
        elif inst == _REG_WRITE:
            if len(p) >= 3:
                for s in hearing:
                    s.reg_write(p[0] | p[1] << 8, p[2:])
        elif inst == _ACTION:
            for s in hearing:
                s.action(now)
        elif inst == _REBOOT:
            for s in hearing:
                s.reboot(now)
        elif inst == _FACTORY_RESET:
            if len(p) == 1:
                for s in hearing:  # "reset all" to the broadcast ID is ignored from firmware 42 on
                    if (p[0] != 0xFF or s.firmware < 42) and s.factory_reset(p[0], now) == ErrorNumber.NONE:
                        s.reboot(now)
        elif inst == _CLEAR:
            for s in hearing:
                s.clear(p, now)
        elif inst in (_SYNC_READ, _FAST_SYNC_READ):
            if len(p) >= 5:
                address = p[0] | p[1] << 8
                length = p[2] | p[3] << 8
                requests = [(sid, address, length) for sid in p[4:]]
                self._group_read(requests, hearing, inst == _FAST_SYNC_READ, out)
        elif inst in (_BULK_READ, _FAST_BULK_READ):
            if len(p) >= 5 and len(p) % 5 == 0:
                requests = []
                listed: set[int] = set()
                for i in range(0, len(p), 5):
                    sid = p[i]
                    if sid in listed:
                        continue  # each ID may appear once
                    listed.add(sid)
                    requests.append((sid, p[i + 1] | p[i + 2] << 8, p[i + 3] | p[i + 4] << 8))
                self._group_read(requests, hearing, inst == _FAST_BULK_READ, out)
        elif inst == _SYNC_WRITE:
            if len(p) >= 5:
                address = p[0] | p[1] << 8
                length = p[2] | p[3] << 8
                stride = length + 1
                body = p[4:]
                if length and len(body) % stride == 0:
                    by_id = {s.id: s for s in reversed(hearing)}
                    for i in range(0, len(body), stride):
                        s2 = by_id.get(body[i])
                        if s2 is not None:
                            s2.write(address, body[i + 1 : i + stride], now)
        elif inst == _BULK_WRITE:
            by_id = {s.id: s for s in reversed(hearing)}
            i = 0
            while i + 5 <= len(p):
                sid = p[i]
                address = p[i + 1] | p[i + 2] << 8
                length = p[i + 3] | p[i + 4] << 8
                data = p[i + 5 : i + 5 + length]
                if len(data) != length:
                    break
                s3 = by_id.get(sid)
                if s3 is not None:
                    s3.write(address, data, now)
                i += 5 + length
        # any other instruction on broadcast: no reply

    def _group_read(
        self,
        requests: list[tuple[int, int, int]],
        hearing: list[Servo],
        fast: bool,
        out: list[Reply],
    ) -> None:
        by_id = {s.id: s for s in reversed(hearing)}
        if not fast:
            for sid, address, length in requests:
                s = by_id.get(sid)
                if s is None or s.status_return_level < 1:
                    continue
                err, data = _read_reply(s, address, length)
                out.append(self._status(s, err, data))
            return
        if 8 + sum(length + 4 for _, _, length in requests) > MAX_PACKET_LEN:
            return  # the one reply packet would not fit the firmware's buffer: nobody answers
        blocks: list[tuple[int, int, bytes]] = []
        complete = True
        for sid, address, length in requests:
            s = by_id.get(sid)
            if s is None or s.status_return_level < 1 or not s.has_fast_read:
                complete = False  # a firmware without the instruction ignores it: the chain stops here
                break
            err, data = s.read(address, length)
            if err:
                data = bytes(length)  # keep the block's size so the host can still frame the packet
            blocks.append((sid, s.status_error(err), data))
        if not blocks:
            return
        first = by_id[requests[0][0]]
        if complete:
            packet = encode_fast_status(blocks)
        else:
            full = blocks + [(sid, 0, bytes(length)) for sid, _, length in requests[len(blocks) :]]
            end = 8 + sum(len(d) + 4 for _, _, d in blocks)
            packet = encode_fast_status(full)[:end]
        out.append(Reply(first.id, packet, first.return_delay_s))

    # ----------------------------------------------------------------- protocol 1.0
    def _handle1(self, pkt: InstructionPacket, now: float, host_baud: int | None, out: list[Reply]) -> None:
        hearing = [s for s in self._ordered1 if self._hears(s, now, host_baud)]
        target = pkt.servo_id
        inst = pkt.instruction
        p = pkt.params
        if target == p1.BROADCAST_ID:
            if not pkt.crc_ok:
                return
            if inst == p1.WRITE and len(p) >= 2:
                for s in hearing:
                    s.write(p[0], p[1:], now)
            elif inst == p1.REG_WRITE and len(p) >= 2:
                for s in hearing:
                    s.reg_write(p[0], p[1:])
            elif inst == p1.ACTION:
                for s in hearing:
                    s.action(now)
            elif inst == p1.FACTORY_RESET:
                for s in hearing:
                    s.factory_reset(now)
            elif inst == p1.SYNC_WRITE and len(p) >= 2:
                address, length = p[0], p[1]
                body = p[2:]
                if length and len(body) % (length + 1) == 0:
                    by_id = {s.id: s for s in reversed(hearing)}
                    for i in range(0, len(body), length + 1):
                        s1 = by_id.get(body[i])
                        if s1 is not None:
                            s1.write(address, body[i + 1 : i + 1 + length], now)
            if self._ids != [x.id for x in self._all]:
                self._reindex()
            return
        for s in hearing:
            if s.id != target:
                continue
            sid = s.id
            delay = s.return_delay_s
            params = b""
            if not pkt.crc_ok:
                err: int = p1.ErrorBit.CHECKSUM
            elif inst == p1.PING:
                err = 0
            elif inst == p1.READ:
                err, params = s.read(p[0], p[1]) if len(p) == 2 else (p1.ErrorBit.RANGE, b"")
            elif inst == p1.WRITE:
                err = s.write(p[0], p[1:], now) if len(p) >= 2 else p1.ErrorBit.RANGE
            elif inst == p1.REG_WRITE:
                err = s.reg_write(p[0], p[1:]) if len(p) >= 2 else p1.ErrorBit.RANGE
            elif inst == p1.ACTION:
                err = s.action(now)
            elif inst == p1.FACTORY_RESET:
                s.factory_reset(now)
                err = 0
            else:
                err = p1.ErrorBit.INSTRUCTION
            needed = 0 if inst == p1.PING else 1 if inst == p1.READ else 2
            if s.status_return_level >= needed:
                out.append(Reply(sid, p1.encode_status(sid, err | s.error_bits(), params), delay))
        if self._ids != [x.id for x in self._all]:
            self._reindex()


def _read_reply(s: Servo, address: int, length: int) -> tuple[int, bytes]:
    """A Read's status: the data, or with an error number the data of the length asked for, zeros (the
    status keeps the Read's layout, as a Fast Sync Read's error block does)."""
    err, data = s.read(address, length)
    if err and 0 < length <= MAX_PACKET_LEN - 11:
        data = bytes(length)
    return err, data


def ax_baud_index(baud: int) -> int:
    """The AX-12A Baud Rate register value (2 Mbps / (n + 1)) closest to ``baud``; ValueError if none is
    within the UART tolerance."""
    n = max(0, min(254, round(2_000_000 / baud) - 1))
    best = min((k for k in (n - 1, n, n + 1) if 0 <= k <= 254), key=lambda k: abs(2_000_000 / (k + 1) - baud))
    if abs(2_000_000 / (best + 1) - baud) > _BAUD_TOLERANCE * baud:
        raise ValueError(f"baud {baud} is not an AX-12A baud rate (2000000 / (n + 1))")
    return best
