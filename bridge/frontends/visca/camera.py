"""The rig as a VISCA over IP camera: each datagram turned into what to command and what to answer.

:func:`receive` reads one datagram from one peer (an ``(address, port)``): the framing, the control
commands (RESET), Sony's retransmission rule, and the VISCA message. What needs no rig is answered at
once (:class:`Answer`); a request is handed on (:class:`Incoming`), and :func:`decide` says what it asks
of the rig at its pose: the steering for the command layer, the replies once the command layer took it
(ACK, then a completion at once or on arrival) and the reply when it refused (not executable).

Replies go to the datagram's source address and port with its sequence number
(:func:`~bridge.frontends.visca.framing.reply_packet`).

- A datagram shorter than the 8-byte header is dropped (there is no sequence number to answer with).
- A length field that is not the payload's length: message length error ``90 60 01 FF``.
- A payload type the rig does not take (a reply, a control reply, an unknown type): control ERROR
  ``0F 02``; VISCA device setting commands (01 20): syntax error.
- Control RESET (``02 00``, ``01``): control reply ``01``; the peer's numbering starts again.
- Sony's retransmission rule: a command that repeats the last performed command of the same peer,
  same sequence number and same bytes, is not performed again; it is answered with control ERROR
  ``0F 01`` (abnormality in the sequence number). Inquiries are always answered.
- Pan-tiltDrive, Memory set/reset: ACK and completion at once. AbsolutePosition, RelativePosition,
  Home, Reset and Memory recall: ACK, and completion on arrival (the adapter sends it when the
  command layer reports the goal reached, unless a later command or IF_Clear replaced it).
- A target outside the joint limits, a preset never set (refused by the command layer), or the lease
  held elsewhere: not executable ``90 61 41 FF``, and nothing moves.

Pure: the peer's sequence state is a small object the adapter keeps per peer.
"""

from __future__ import annotations

from dataclasses import dataclass

from bridge.frontends.steering import (
    ClearPreset,
    Goto,
    Home,
    Limits,
    Pose,
    Rate,
    RecallPreset,
    Steering,
    Stop,
    StorePreset,
)
from bridge.frontends.visca import messages as m
from bridge.frontends.visca.framing import (
    CONTROL_RESET,
    FrameError,
    Packet,
    PayloadType,
    control_error,
    control_reset_ack,
    decode_packet,
    reply_packet,
)
from bridge.frontends.visca.units import ViscaUnits

__all__ = [
    "Answer",
    "Decision",
    "Incoming",
    "PeerSequence",
    "decide",
    "preset_name",
    "receive",
]


def preset_name(number: int) -> str:
    """The daemon's preset that VISCA preset ``number`` is: its decimal number (``[presets.3]`` in the
    config is VISCA's preset 3)."""
    return str(number)


@dataclass
class PeerSequence:
    """Sony's retransmission rule for one peer: the last command performed, ``(sequence, bytes)``."""

    last: tuple[int, bytes] | None = None

    def reset(self) -> None:
        self.last = None

    def is_retransmission(self, packet: Packet) -> bool:
        return self.last == (packet.sequence, packet.payload)

    def performed(self, packet: Packet) -> None:
        """Call when a command was taken (ACKed), so that a retransmission of it is not performed."""
        self.last = (packet.sequence, packet.payload)


@dataclass(frozen=True)
class Answer:
    """Datagrams to send back now; nothing for the rig (``why`` says what happened, for the counters)."""

    datagrams: tuple[bytes, ...]
    why: str


@dataclass(frozen=True)
class Incoming:
    """A VISCA request to :func:`decide` on."""

    packet: Packet
    request: m.Request


def receive(data: bytes, peer: PeerSequence) -> Answer | Incoming:
    """Read one datagram of ``peer``; never raises."""
    try:
        packet = decode_packet(data)
    except FrameError as exc:
        if exc.sequence is None:
            return Answer((), str(exc))
        return Answer((reply_packet(exc.sequence, m.LENGTH_ERROR),), str(exc))
    ptype, seq = packet.payload_type, packet.sequence
    if ptype == PayloadType.CONTROL:
        if packet.payload == CONTROL_RESET:
            peer.reset()
            return Answer((control_reset_ack(seq),), "control RESET")
        return Answer((control_error(seq, in_sequence=False),), "unknown control command")
    if ptype == PayloadType.DEVICE_SETTING:
        return Answer((reply_packet(seq, m.SYNTAX_ERROR),), "VISCA device setting command")
    if ptype not in (PayloadType.COMMAND, PayloadType.INQUIRY):
        return Answer((control_error(seq, in_sequence=False),), f"payload type {ptype:04X}")
    request = m.parse_message(packet.payload)
    inquiry = isinstance(request, m.PanTiltPosInquiry) or (
        isinstance(request, m.Unsupported) and request.inquiry
    )
    if not inquiry and peer.is_retransmission(packet):
        return Answer((control_error(seq, in_sequence=True),), "retransmission of a performed command")
    return Incoming(packet, request)


@dataclass(frozen=True)
class Decision:
    """What one request asks of the rig.

    ``steer``: the command layer's command (``None``: none; the answer is ``accepted`` then). If the
    command layer takes it, send ``accepted`` (and call :meth:`PeerSequence.performed`); if it refuses,
    send ``refused``. ``complete_on_arrival``: send :data:`~.messages.COMPLETION` when the rig arrives.
    ``clear``: drop any pending completion (IF_Clear, a cancel, or a new command replacing the old)."""

    steer: Steering | None
    accepted: tuple[bytes, ...]
    refused: tuple[bytes, ...] = ()
    complete_on_arrival: bool = False
    clear: bool = False
    why: str = ""

    def datagrams(self, sequence: int, *, taken: bool = True) -> tuple[bytes, ...]:
        """The replies as datagrams with ``sequence`` (``taken``: the command layer took ``steer``)."""
        return tuple(reply_packet(sequence, r) for r in (self.accepted if taken else self.refused))


_NOT_EXECUTABLE = (m.not_executable(1),)
_ACK_DONE = (m.ACK, m.COMPLETION)


def _move(steer: Steering, why: str) -> Decision:
    return Decision(steer, (m.ACK,), _NOT_EXECUTABLE, complete_on_arrival=True, clear=True, why=why)


def decide(
    request: m.Request, units: ViscaUnits, limits: Limits, pose: Pose | None, *, pending: bool = False
) -> Decision:
    """What ``request`` asks of the rig at ``pose`` (``None``: no reading yet) with these ``limits``;
    ``pending``: a command still waits for its completion in socket 1 (what a cancel cancels)."""
    if isinstance(request, m.Malformed):
        return Decision(None, (request.error,), why=request.why)
    if isinstance(request, m.Unsupported):
        return Decision(None, (request.error,), why="unsupported")
    if isinstance(request, m.IfClear):
        return Decision(None, (m.IF_CLEAR_COMPLETION,), clear=True, why="IF_Clear")
    if isinstance(request, m.PanTiltPosInquiry):
        if pose is None:
            return Decision(None, (m.not_executable(0),), why="no reading of the servos")
        pan_units, tilt_units = units.pan_units(pose.present_pan), units.tilt_units(pose.present_tilt)
        if pan_units is None or tilt_units is None:
            return Decision(None, (m.not_executable(0),), why="position beyond 16 bits")
        return Decision(None, (m.position_reply(pan_units, tilt_units),), why="position")
    if isinstance(request, m.Cancel):
        if request.socket == 1 and pending:
            return Decision(Stop(), (m.canceled(1),), _NOT_EXECUTABLE, clear=True, why="cancel")
        return Decision(None, (m.no_socket(request.socket),), why="nothing to cancel")
    if isinstance(request, m.PanTiltDrive):
        pan_rate, tilt_rate = units.drive_rates(request)
        steer: Steering = Rate(pan_rate, tilt_rate, deadman=False)
        if pan_rate == 0.0 and tilt_rate == 0.0:
            steer = Stop()
        return Decision(steer, _ACK_DONE, _NOT_EXECUTABLE, clear=True, why="drive")
    if isinstance(request, (m.AbsolutePosition, m.RelativePosition)):
        pan, tilt = units.pan_rad(request.pan), units.tilt_rad(request.tilt)
        if isinstance(request, m.RelativePosition):
            if pose is None:
                return Decision(None, _NOT_EXECUTABLE, why="no target to move from")
            pan, tilt = pose.target_pan + pan, pose.target_tilt + tilt
        if not limits.admits(pan, tilt):
            return Decision(None, _NOT_EXECUTABLE, why="outside the joint limits")
        pan = min(max(pan, limits.pan_min), limits.pan_max)
        tilt = min(max(tilt, limits.tilt_min), limits.tilt_max)
        speed = max(units.speed_rad_s(request.pan_speed), units.speed_rad_s(request.tilt_speed))
        return _move(Goto(pan, tilt, speed), "position")
    if isinstance(request, (m.Home, m.Reset)):
        return _move(Home(), "home")
    name = preset_name(request.number)
    if request.action == m.MemoryAction.RECALL:
        return _move(RecallPreset(name), "recall")
    steer = StorePreset(name) if request.action == m.MemoryAction.SET else ClearPreset(name)
    return Decision(steer, _ACK_DONE, _NOT_EXECUTABLE, why="memory")
