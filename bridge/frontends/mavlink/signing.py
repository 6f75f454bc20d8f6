"""MAVLink 2 signing's secret key from a passphrase, as MAVProxy's ``signing setup PASSPHRASE`` makes it
(the SHA-256 of the passphrase's UTF-8 bytes), so one passphrase serves the rig and the ground station.
pymavlink signs with it (``mav.signing.secret_key``); pure."""

from __future__ import annotations

import hashlib

from bridge.errors import InputError

__all__ = ["signing_key", "signing_key_from_file_text"]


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
