"""Frames between the daemon and its preparer process: a pickle (protocol 5) whose big buffers (a tour's
numpy arrays) travel out of band, read straight into their final memory in chunks, so that receiving
a tour of a million keyframes never holds the interpreter's lock for long.

A frame: ``u32`` length of the pickle, the pickle, ``u32`` count of buffers, then per buffer ``u64`` length
and its bytes (all big-endian).
"""

from __future__ import annotations

import os
import pickle
import struct
from typing import Any

__all__ = ["CHUNK", "FrameError", "read_frame", "write_frame"]

CHUNK = 1 << 20  # bytes per read: the lock is released for each
MAX_FRAME = 1 << 32  # a frame's pickle or one buffer: 4 GiB is no tour


class FrameError(EOFError):
    """The other end closed the pipe, or sent something that is not a frame."""


def write_frame(fd: int, obj: Any) -> None:
    buffers: list[pickle.PickleBuffer] = []
    head = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
    views = [b.raw() for b in buffers]
    parts = [struct.pack(">I", len(head)), head, struct.pack(">I", len(views))]
    parts += [struct.pack(">Q", v.nbytes) for v in views]
    _write_all(fd, b"".join(parts))
    for v in views:
        _write_all(fd, v)


def _write_all(fd: int, data: bytes | memoryview) -> None:
    view = memoryview(data).cast("B")
    while view:
        n = os.write(fd, view[:CHUNK])
        view = view[n:]


def _read_exact(fd: int, n: int) -> bytearray:
    buf = bytearray(n)
    view = memoryview(buf)
    got = 0
    while got < n:
        k = os.readv(fd, [view[got : got + min(CHUNK, n - got)]])
        if k == 0:
            raise FrameError("the preparer process closed its pipe")
        got += k
    return buf


def read_frame(fd: int) -> Any:
    (n,) = struct.unpack(">I", bytes(_read_exact(fd, 4)))
    head = bytes(_read_exact(fd, n))
    (count,) = struct.unpack(">I", bytes(_read_exact(fd, 4)))
    sizes = struct.unpack(f">{count}Q", bytes(_read_exact(fd, 8 * count))) if count else ()
    if any(s >= MAX_FRAME for s in sizes):
        raise FrameError("a frame buffer larger than 4 GiB")
    buffers = [_read_exact(fd, s) for s in sizes]
    return pickle.loads(head, buffers=buffers)
