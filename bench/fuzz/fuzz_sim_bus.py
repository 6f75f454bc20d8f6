"""Fuzz the simulated servo firmware behind the parser: instructions, as a host sends them, executed.

Target: :meth:`firmware_sim.dxl.bus.Bus.feed` on a bus of two XL430-W250 (IDs 1, 2), an XM430-W350 (4)
and an AX-12A (3, Protocol 1.0): the instruction dispatch (Ping, Read, Write, Reg Write, Action, Factory
Reset, Reboot, Clear, Sync/Bulk Read and Write and their Fast forms, Protocol 1.0's set), the control
table checks and the motion model, over time.

Input (a :class:`atheris.FuzzedDataProvider`): a sequence of packets, each a Protocol 2.0 or 1.0
instruction with a chosen ID, instruction and raw parameters, framed with a correct CRC / checksum (or a
corrupted one, or raw bytes), fed at increasing times (microseconds to seconds apart, so the Bus
Watchdog and reboots happen) and at the host baud the link would report.

Accepted: nothing. The simulator answers every bad instruction with a status error, as a servo does; an
exception here would kill ``firmware-sim dxl``. A finding is also a reply that is not a well-formed
status packet (its own encoder's output must decode) or a negative or non-finite return delay.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from firmware_sim.dxl import protocol1 as p1
    from firmware_sim.dxl import protocol2 as p2
    from firmware_sim.dxl.bus import Bus

_IDS = (1, 2, 3, 4, p2.BROADCAST_ID, 0)
_P2 = tuple(int(i) for i in p2.Instruction if i != p2.Instruction.STATUS)
_P1 = (p1.PING, p1.READ, p1.WRITE, p1.REG_WRITE, p1.ACTION, p1.FACTORY_RESET, p1.SYNC_WRITE)
_BAUDS = (None, 1_000_000, 57_600)
_MAX_PACKETS = 24


def _bus() -> Bus:
    return Bus.create([1, 2, 3, 4], "XL430-W250", {3: "AX-12A", 4: "XM430-W350"}, baud=1_000_000)


def _packet(fdp: atheris.FuzzedDataProvider) -> bytes:
    kind = fdp.ConsumeIntInRange(0, 7)
    if kind == 7:
        return fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, 64))
    servo_id = fdp.PickValueInList(list(_IDS)) if fdp.ConsumeBool() else fdp.ConsumeIntInRange(0, 0xFE)
    params = fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, 48))
    if kind >= 5:
        inst = fdp.PickValueInList(list(_P1)) if fdp.ConsumeBool() else fdp.ConsumeIntInRange(0, 0xFF)
        packet = bytearray(p1.encode_instruction(min(servo_id, 0xFE), inst, params[:200]))
    else:
        inst = fdp.PickValueInList(list(_P2)) if fdp.ConsumeBool() else fdp.ConsumeIntInRange(0, 0xFF)
        if servo_id == 0xFD:
            servo_id = 0xFE
        packet = bytearray(p2.encode_instruction(servo_id, inst, params))
    if kind == 4:  # a corrupted CRC / checksum
        packet[-1] ^= 1 + fdp.ConsumeIntInRange(0, 0xFE)
    return bytes(packet)


def _check_reply(data: bytes, delay: float) -> None:
    assert math.isfinite(delay) and delay >= 0.0, delay
    if data.startswith(p2.HEADER):
        if data[4] != p2.BROADCAST_ID:  # a Fast Sync/Bulk Read reply may be cut short by a missing servo
            p2.decode_status(data)
    else:
        p1.decode_status(data)


def TestOneInput(data: bytes) -> None:
    fdp = atheris.FuzzedDataProvider(data)
    bus = _bus()
    now = 0.0
    for _ in range(_MAX_PACKETS):
        if fdp.remaining_bytes() == 0:
            break
        packet = _packet(fdp)
        step = fdp.ConsumeIntInRange(0, 3)
        now += (0.0001, 0.003, 0.2, 3.0)[step] * (1 + fdp.ConsumeIntInRange(0, 9))
        host_baud = _BAUDS[fdp.ConsumeIntInRange(0, 2)] if fdp.ConsumeIntInRange(0, 7) == 0 else None
        for reply in bus.feed(packet, now, host_baud):
            _check_reply(reply.data, reply.return_delay_s)
    bus.advance(now + 10.0)


def seeds() -> list[bytes]:
    # FuzzedDataProvider input is not a packet: a few byte patterns that decode to plausible sequences,
    # plus the golden instruction packets as raw packets (kind 7) to start from.
    out = [bytes(range(256)), bytes(64), b"\xff" * 64]
    for packet in _harness.golden_packets("instruction"):
        out.append(bytes((7, len(packet))) + packet + bytes(4))
    return out


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds)
