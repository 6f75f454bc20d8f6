"""A pseudo-terminal published at a stable path: the simulated bus's end of the serial line.

The host (dynamixel-sdk over pyserial) opens ``path``, a symlink to the pty's slave device, exactly as it
would open ``/dev/ttyUSB0``. The simulator reads and writes the master side.

Linux pty facts this module relies on (each has a test):

- While no process holds the slave open, the master reports POLLHUP and ``read`` fails with EIO, so a host
  that closes and reopens the port (the SDK does on every ``setBaudRate``) would make a poll loop spin and
  could lose bytes. The link therefore keeps its own slave descriptor open for its whole life.
- The terminal settings belong to the slave tty, so the baud the host chose with ``tcsetattr`` is read back
  with ``tcgetattr`` on our slave descriptor (custom rates, shown as ``BOTHER``, via ``TCGETS2``).
- The slave is put into raw mode at once: a cooked tty would echo the host's bytes back and rewrite
  CR/LF before pyserial configures it.
"""

from __future__ import annotations

import errno
import fcntl
import logging
import os
import struct
import termios
import tty
from pathlib import Path

from firmware_sim.errors import SimInputError

log = logging.getLogger(__name__)

_BOTHER = 0o010000
_TCGETS2 = 0x802C542A  # _IOR('T', 0x2A, struct termios2), x86-64 and aarch64
_TERMIOS2 = struct.Struct("4I c 19s 2I")  # iflag oflag cflag lflag, line, cc[19], ispeed, ospeed

#: termios speed constants -> bits per second, for every rate this platform defines.
_SPEEDS: dict[int, int] = {
    getattr(termios, name): int(name[1:])
    for name in dir(termios)
    if name.startswith("B") and name[1:].isdigit() and int(name[1:]) > 0
}


_CODES = {bps: code for code, bps in _SPEEDS.items()}


def speed_of(code: int) -> int | None:
    """Bits per second for a termios speed constant, or None when it names no fixed rate."""
    return _SPEEDS.get(code)


class PtyLink:
    """One pseudo-terminal, its slave published as a symlink at ``path``.

    ``open()`` creates the pty and the symlink (replacing a stale symlink a killed simulator left behind);
    ``close()`` closes both ends and removes the symlink if it still points at this link's device. Reads
    and writes on the master are non-blocking; the caller waits with ``poll`` on ``fileno()``.
    """

    def __init__(self, path: str | os.PathLike[str], initial_baud: int | None = None) -> None:
        self.path = Path(path)
        # The terminal speed a new pty starts with (38400 otherwise): the servos' own baud, so a host that
        # writes raw bytes without configuring the line (os.open, no termios) is heard, as it would be on a
        # bus whose adapter already runs at the servos' rate. A host that sets another baud is not heard.
        self.initial_baud = initial_baud
        self._master: int | None = None
        self._slave: int | None = None
        self._device: str | None = None

    def _set_initial_speed(self, slave: int) -> None:
        code = _CODES.get(self.initial_baud) if self.initial_baud is not None else None
        if code is None:
            return  # no B-constant for this rate: the pty keeps its default until the host sets one
        attrs = termios.tcgetattr(slave)
        attrs[4] = attrs[5] = code
        termios.tcsetattr(slave, termios.TCSANOW, attrs)

    # -- life cycle ---------------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        return self._master is not None

    @property
    def device(self) -> str:
        """The slave device name (``/dev/pts/N``) the symlink points at."""
        if self._device is None:
            raise RuntimeError("link is not open")
        return self._device

    def fileno(self) -> int:
        if self._master is None:
            raise RuntimeError("link is not open")
        return self._master

    def open(self) -> None:
        if self._master is not None:
            return
        if self.path.is_symlink():
            pass  # a stale link from an earlier run: replaced below, atomically
        elif self.path.exists():
            raise SimInputError(f"{self.path}: exists and is not a symlink; refusing to replace it")
        elif not self.path.parent.is_dir():
            raise SimInputError(f"{self.path}: directory {self.path.parent} does not exist")
        master, slave = os.openpty()
        try:
            tty.setraw(slave)
            self._set_initial_speed(slave)
            os.set_blocking(master, False)
            device = os.ttyname(slave)
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
            if tmp.is_symlink():
                tmp.unlink()
            os.symlink(device, tmp)
            os.replace(tmp, self.path)
        except OSError as exc:
            os.close(master)
            os.close(slave)
            raise SimInputError(f"{self.path}: cannot publish the pty: {exc.strerror}") from exc
        self._master, self._slave, self._device = master, slave, device
        log.info("pty %s published at %s", device, self.path)

    def close(self) -> None:
        """Close the pty (the host sees a hang-up) and remove the symlink if it is still ours."""
        device = self._device
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = self._device = None
        if device is None:
            return
        try:
            if os.readlink(self.path) == device:
                self.path.unlink()
        except OSError:
            pass  # already gone, or replaced by someone else: leave it

    def __enter__(self) -> PtyLink:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- I/O ----------------------------------------------------------------------------------------
    def read(self, limit: int = 65536) -> bytes:
        """Whatever the host has written, b"" when nothing is pending (never blocks)."""
        if self._master is None:
            return b""
        try:
            return os.read(self._master, limit)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EIO):
                return b""
            raise

    def write(self, data: bytes) -> int:
        """Write as much of ``data`` as the pty takes now; returns the count (0 when the buffer is full)."""
        if self._master is None:
            return len(data)  # the bus is gone: the bytes go nowhere, as on a cut wire
        try:
            return os.write(self._master, data)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EIO):
                return 0
            raise

    def host_baud(self) -> int | None:
        """The baud the host set on the terminal, None if unknown (link closed or a speed of 0)."""
        if self._slave is None:
            return None
        attrs = termios.tcgetattr(self._slave)
        code = int(attrs[5])  # ospeed: what the host transmits at; pyserial sets both alike
        if code == _BOTHER:  # a custom rate (B1000000 and up also carry the CBAUDEX bit: compare, not mask)
            buf = fcntl.ioctl(self._slave, _TCGETS2, bytes(_TERMIOS2.size))
            fields = _TERMIOS2.unpack(buf)
            return int(fields[7]) or None
        return speed_of(code)
