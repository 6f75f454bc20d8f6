"""MAVLink 2 signing: the secret key from a passphrase, as MAVProxy's ``signing setup PASSPHRASE`` makes it
(the SHA-256 of the passphrase's UTF-8 bytes), so one passphrase serves the rig and the ground station;
pymavlink signs with it (``mav.signing.secret_key``). The signing timestamp, and the check of an
incoming frame's signature and timestamp (:func:`check_signature`). Pure."""

from __future__ import annotations

import hashlib
import hmac
from typing import Any

from bridge.errors import InputError

__all__ = [
    "check_signature",
    "signing_key",
    "signing_key_from_file_text",
    "signing_timestamp",
]


def signing_key(passphrase: str) -> bytes:
    """The 32-byte key of ``passphrase``."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def signing_key_from_file_text(text: str, where: str) -> bytes:
    """The key of a passphrase file's text (one line; its newline is not part of the passphrase);
    :class:`InputError` naming ``where`` for an empty file."""
    passphrase = text.rstrip("\r\n")
    if not passphrase:
        raise InputError(f"{where}: the signing passphrase file is empty")
    if "\n" in passphrase:
        raise InputError(f"{where}: the signing passphrase is one line")
    return signing_key(passphrase)


#: MAVLink 2 signing's epoch: 1 January 2015, 00:00 UTC, in Unix seconds.
SIGNING_EPOCH = 1420070400
#: A stream new to the receiver is taken if its timestamp is at most this far behind the receiver's
#: (10 us units: one minute), as pymavlink and the MAVLink specification have it.
NEW_STREAM_SLACK = 6_000_000
#: Streams whose last timestamp a receiver keeps (link id, system, component); the oldest is dropped.
MAX_STREAMS = 256


def signing_timestamp(unix_time: float) -> int:
    """The signing timestamp of a Unix time: 10 us units since :data:`SIGNING_EPOCH`."""
    return max(0, int((unix_time - SIGNING_EPOCH) * 100_000))


def check_signature(signing: Any, msgbuf: bytes | bytearray, src_system: int, src_component: int) -> bool:
    """Whether a signed frame ``msgbuf`` carries a valid signature and a fresh timestamp, updating the
    replay state of ``signing`` (pymavlink's ``MAVLinkSigning``: ``secret_key``, ``timestamp``,
    ``stream_timestamps``) only when it does.

    A stand-in for pymavlink's ``MAVLink.check_signature``, which records a stream's timestamp before
    it checks the signature: one forged frame with a timestamp far ahead would then make every
    genuine frame of that stream look replayed. Here the signature (SHA-256 of the key and the frame
    up to it, first 6 bytes) is checked first, in constant time."""
    key = signing.secret_key
    if key is None or len(msgbuf) < 13:
        return False
    digest = hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6]
    if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
        return False
    link_id = msgbuf[-13]
    timestamp = int.from_bytes(bytes(msgbuf[-12:-6]), "little")
    streams: dict[tuple[int, int, int], int] = signing.stream_timestamps
    stream = (link_id, src_system, src_component)
    last = streams.get(stream)
    if last is not None:
        if timestamp <= last:
            return False
        del streams[stream]  # re-inserted below: the dict's order is the streams' recency
    elif timestamp + NEW_STREAM_SLACK < signing.timestamp:
        return False
    streams[stream] = timestamp
    while len(streams) > MAX_STREAMS:
        del streams[next(iter(streams))]
    signing.timestamp = max(signing.timestamp, timestamp)
    return True
