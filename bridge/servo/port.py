"""The serial port under the bus: a :class:`dynamixel_sdk.PortHandler` that waits in the kernel.

The stock handler opens pyserial with ``timeout=0`` and its packet code loops on ``readPort`` until a
fixed 34 ms timeout (``2 * LATENCY_TIMER + 2``, on the wall clock) runs out: a ping to a silent ID spins a
core for 34 ms. :class:`BusPort` keeps the SDK's interface (the PacketHandler drives it unchanged) but

- ``readPort`` waits in ``poll()`` on the serial descriptor until bytes arrive or the transaction's
  deadline passes, so waiting costs no CPU;
- the deadline comes from :func:`bridge.servo.timing.reply_timeout_s`: the bytes just written and the
  reply expected at the baud, Return Delay Time and the USB latency timer; time is ``time.monotonic``;
- the port is opened with :func:`serial.serial_for_url`, so pyserial URLs work: ``spy:///dev/ttyUSB0``
  (a hex trace of the wire on stderr; ``?file=trace.txt``) waits on the descriptor and reads through
  pyserial so the trace sees every byte; a URL without a descriptor (``loop://``, ``socket://``) falls
  back to pyserial's own blocking read with the remaining time as its timeout;
- an I/O error (EIO from an unplugged adapter, a hung-up pty) resets the SDK's ``is_using`` flag, which
  the SDK itself would leave set for ever (every later call answering ``COMM_PORT_BUSY``), and raises
  :class:`~bridge.servo.errors.PortGoneError`;
- any baud pyserial can set is accepted (4.5 Mbit/s too; the SDK's list stops at 4 M), set in place
  without closing the port.

The snake_case methods (:meth:`send`, :meth:`receive`, :meth:`flush_input`) are the bus's own per-tick
path, over the same descriptor.
"""

from __future__ import annotations

import errno
import logging
import os
import select
import termios
import time

import dynamixel_sdk
import serial

from bridge.servo.errors import PortGoneError
from bridge.servo.interface import ServoBusError
from bridge.servo.timing import DEFAULT_SLACK_S, MAX_RETURN_DELAY_S, reply_timeout_s

__all__ = ["BusPort"]

log = logging.getLogger(__name__)

_IO_ERRORS = (OSError, serial.SerialException, termios.error)
_POLL_IN = select.POLLIN | select.POLLPRI | select.POLLERR | select.POLLHUP


def _reason(exc: BaseException) -> str:
    """The short reason of an I/O error: ``No such file or directory``."""
    if isinstance(exc, termios.error) and len(exc.args) >= 2:
        return str(exc.args[1])
    text = (exc.strerror if isinstance(exc, OSError) else None) or str(exc)
    if "exclusively lock" in text:  # pyserial: "Could not exclusively lock port /dev/x: [Errno 11] ..."
        return "in use by another program (it holds the port's lock)"
    # pyserial: "could not open port /dev/x: [Errno 2] No such file or directory: '/dev/x'"
    if "[Errno" in text and "] " in text:
        text = text.split("] ", 1)[1].split(": '", 1)[0]
    return text or type(exc).__name__


class BusPort(dynamixel_sdk.PortHandler):  # type: ignore[misc]  # the SDK ships no type information
    """A serial port (path or pyserial URL) at ``baud`` that never busy-waits.

    ``usb_latency_s`` is the adapter's latency timer; ``return_delay_s`` the servos' Return Delay Time
    (the largest possible until setup has written it); ``slack_s`` what the host's scheduling may add.
    """

    def __init__(
        self,
        port_name: str,
        baud: int,
        *,
        usb_latency_s: float = 0.001,
        return_delay_s: float = MAX_RETURN_DELAY_S,
        slack_s: float = DEFAULT_SLACK_S,
        exclusive: bool = True,
    ) -> None:
        super().__init__(port_name)
        #: take the port's lock (flock) at open: a second program on the bus is refused
        self.exclusive = exclusive
        self.baudrate = baud
        self.usb_latency_s = usb_latency_s
        self.return_delay_s = return_delay_s
        self.slack_s = slack_s
        self.ser: serial.Serial | None = None
        self.last_tx_len = 0
        #: times the SDK's port state (``is_using``) was reset after an I/O error or a stuck flag
        self.recoveries = 0
        self._fd = -1
        self._direct = False  # os.read/os.write on the descriptor (plain pyserial Serial)
        self._poller: select.poll | None = None
        self._deadline = 0.0
        #: the reply timeout the SDK's last transaction got (seconds)
        self.last_timeout_s = 0.0

    # -- opening and closing -------------------------------------------------------------------------
    def open(self) -> None:
        """Open the port; :class:`ServoBusError` (one line naming the port) when it cannot be."""
        if self.ser is not None:
            self.close()
        try:
            # exclusive: an flock on the port, so a second program on the same bus (another daemon,
            # ``bridge scan`` while one runs) is refused rather than mixing its packets into ours
            ser = serial.serial_for_url(
                self.port_name, baudrate=self.baudrate, timeout=0, exclusive=self.exclusive or None
            )
        except (ValueError, *_IO_ERRORS) as exc:
            raise ServoBusError(f"{self.port_name}: cannot open: {_reason(exc)}") from None
        self.ser = ser
        self.is_open = True
        self.is_using = False
        fd = getattr(ser, "fd", None)
        if isinstance(fd, int) and fd >= 0:
            self._fd = fd
            self._direct = type(ser) is serial.Serial
            self._poller = select.poll()
            self._poller.register(fd, _POLL_IN)
            self._low_latency(ser)
        else:
            self._fd = -1
            self._direct = False
            self._poller = None
        self.tx_time_per_byte = 10_000.0 / self.baudrate  # ms per byte, as the SDK keeps it
        self.flush_input()

    @staticmethod
    def _low_latency(ser: serial.SerialBase) -> None:
        """ASYNC_LOW_LATENCY where the driver has it (FTDI: latency timer 1 ms); a pty refuses it."""
        set_low_latency = getattr(ser, "set_low_latency_mode", None)
        if set_low_latency is None:
            return
        try:
            set_low_latency(True)
        except (ValueError, OSError) as exc:
            log.debug("%s: no low-latency mode (%s)", ser.port, exc)

    def close(self) -> None:
        ser, self.ser = self.ser, None
        self.is_open = False
        self.is_using = False
        self._poller = None
        self._fd = -1
        self._direct = False
        if ser is not None:
            try:
                ser.close()
            except _IO_ERRORS as exc:
                log.debug("%s: close: %s", self.port_name, exc)

    def set_baud(self, baud: int) -> None:
        """Change the bit rate in place; :class:`ServoBusError` if the port cannot take it."""
        self.baudrate = baud
        self.tx_time_per_byte = 10_000.0 / baud
        if self.ser is None:
            return
        try:
            self.ser.baudrate = baud
        except (ValueError, *_IO_ERRORS) as exc:
            raise ServoBusError(f"{self.port_name}: cannot set {baud} bit/s: {_reason(exc)}") from None
        self.flush_input()

    # -- the bus's own I/O (per-tick path) -----------------------------------------------------------
    def _gone(self, exc: BaseException) -> PortGoneError:
        self.recoveries += 1
        self.is_using = False  # the SDK would leave it set for ever
        return PortGoneError(f"{self.port_name}: {_reason(exc)}")

    def _require(self) -> serial.Serial:
        if self.ser is None:
            raise PortGoneError(f"{self.port_name}: not open")
        return self.ser

    def send(self, data: bytes) -> None:
        """Write ``data`` whole; :class:`PortGoneError` on an I/O error."""
        ser = self._require()
        try:
            if self._direct:
                n = os.write(self._fd, data)
                if n != len(data):
                    ser.write(data[n:])
            else:
                ser.write(data)
        except _IO_ERRORS as exc:
            raise self._gone(exc) from None
        self.last_tx_len = len(data)

    def flush_input(self) -> None:
        """Discard received bytes nobody asked for (a late reply, line noise)."""
        ser = self._require()
        try:
            if self._direct:
                termios.tcflush(self._fd, termios.TCIFLUSH)
            else:
                ser.reset_input_buffer()
        except _IO_ERRORS as exc:
            raise self._gone(exc) from None

    def wait_quiet(self, silence_s: float = 0.02, limit_s: float = 0.5) -> int:
        """Discard what arrives until the line has been silent for ``silence_s`` (at most ``limit_s``
        in all), then the input buffer: a late reply to an earlier transaction is gone before the next
        one (Protocol 2.0 has no sequence number to tell it from the next one's reply). The bytes
        discarded."""
        start = time.monotonic()
        dropped = 0
        while True:
            now = time.monotonic()
            if now - start >= limit_s:
                break
            got = self.receive(4096, min(now + silence_s, start + limit_s))
            if not got:
                break
            dropped += len(got)
        self.flush_input()
        return dropped

    def receive(self, max_bytes: int, deadline: float) -> bytes:
        """Bytes that arrive before ``deadline`` (``time.monotonic``), up to ``max_bytes``; ``b""`` when
        none did. Waits in the kernel; :class:`PortGoneError` when the port hangs up or fails."""
        ser = self._require()
        poller = self._poller
        try:
            if poller is None:
                ser.timeout = max(0.0, deadline - time.monotonic())
                return bytes(ser.read(max_bytes))
            if not poller.poll(max(0.0, (deadline - time.monotonic()) * 1000.0)):
                return b""
            if self._direct:
                data = os.read(self._fd, max_bytes)
                if not data:  # readable but empty: hung up (the pty's other end closed)
                    raise self._gone(OSError(errno.EIO, "the port hung up"))
                return data
            return bytes(ser.read(max_bytes))
        except BlockingIOError:
            return b""
        except _IO_ERRORS as exc:
            raise self._gone(exc) from None

    def exchange(self, data: bytes, timeout_s: float) -> tuple[bytes, float]:
        """Flush the input, send ``data`` and return the first bytes of the reply (``b""`` when none
        came within ``timeout_s``) with the deadline, in one call: the per-tick path's transaction."""
        if not self._direct or self._poller is None:
            self.flush_input()
            self.send(data)
            deadline = time.monotonic() + timeout_s
            return self.receive(4096, deadline), deadline
        fd = self._fd
        try:
            termios.tcflush(fd, termios.TCIFLUSH)
            n = os.write(fd, data)
            deadline = time.monotonic() + timeout_s
            if n != len(data):
                self._require().write(data[n:])
            if not self._poller.poll(timeout_s * 1000.0):
                return b"", deadline
            got = os.read(fd, 4096)
        except BlockingIOError:
            return b"", deadline
        except _IO_ERRORS as exc:
            raise self._gone(exc) from None
        if not got:
            raise self._gone(OSError(errno.EIO, "the port hung up"))
        return got, deadline

    def timeout_s(self, tx_bytes: int, rx_bytes: int, replies: int = 1) -> float:
        """:func:`~bridge.servo.timing.reply_timeout_s` with this port's baud, delay and latency."""
        return reply_timeout_s(
            baud=self.baudrate,
            tx_bytes=tx_bytes,
            rx_bytes=rx_bytes,
            return_delay_s=self.return_delay_s,
            usb_latency_s=self.usb_latency_s,
            replies=replies,
            slack_s=self.slack_s,
        )

    # -- dynamixel_sdk.PortHandler (the SDK's camelCase) ---------------------------------------------
    def openPort(self) -> bool:
        self.open()
        return True

    def closePort(self) -> None:
        self.close()

    def clearPort(self) -> None:
        self.flush_input()

    def setBaudRate(self, baudrate: int) -> bool:
        self.set_baud(baudrate)
        return True

    def setupPort(self, cflag_baud: int) -> bool:
        self.set_baud(cflag_baud)
        return True

    def getBytesAvailable(self) -> int:
        ser = self._require()
        try:
            return int(ser.in_waiting)
        except _IO_ERRORS as exc:
            raise self._gone(exc) from None

    def readPort(self, length: int) -> bytes:
        if length <= 0:
            return b""
        return self.receive(length, self._deadline)

    def writePort(self, packet: list[int] | bytes) -> int:
        data = bytes(packet)
        self.send(data)
        return len(data)

    def setPacketTimeout(self, packet_length: int) -> None:
        self._arm(self.timeout_s(self.last_tx_len, packet_length))

    def setPacketTimeoutMillis(self, msec: float) -> None:
        self._arm(msec / 1000.0)

    def _arm(self, seconds: float) -> None:
        self.last_timeout_s = seconds
        now = time.monotonic()
        self._deadline = now + seconds
        self.packet_start_time = now * 1000.0
        self.packet_timeout = seconds * 1000.0

    def isPacketTimeout(self) -> bool:
        if time.monotonic() > self._deadline:
            self.packet_timeout = 0
            return True
        return False

    def getCurrentTime(self) -> float:
        return time.monotonic() * 1000.0

    def getTimeSinceStart(self) -> float:
        return self.getCurrentTime() - float(self.packet_start_time)
