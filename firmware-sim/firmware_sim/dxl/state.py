"""``--state FILE``: every servo's EEPROM area kept across runs, as real servos keep it across power cycles.

The file is JSON, one entry per servo slot (the ID the servo was created with on the command line, which
stays its key even if the host writes a new ID into its EEPROM)::

    {"format": "firmware-sim-dxl-eeprom", "version": 1,
     "servos": {"1": {"model": "XL430-W250", "eeprom": "<hex of addresses 0..63>"}}}

It is read once at start (a missing file means factory state) and rewritten atomically (temporary file,
then rename) whenever an EEPROM byte changes, so a killed simulator leaves either the old or the new
file, never half of one. Only the final write on exit is fsync'ed: an fsync inside the serving loop can
stall for tens of milliseconds on a busy disk, longer than a host waits for a reply.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

from firmware_sim.errors import SimInputError

log = logging.getLogger(__name__)

FORMAT = "firmware-sim-dxl-eeprom"
VERSION = 1
#: A state file larger than this is refused unread (253 servos' 64-byte EEPROM images are ~40 KB).
MAX_STATE_BYTES = 1 << 20


class EepromHolder(Protocol):
    def eeprom_bytes(self) -> bytes: ...
    def load_eeprom(self, data: bytes) -> None: ...


class EepromStore:
    """The state file for one bus: ``models`` maps each slot to its model name."""

    def __init__(self, path: str | os.PathLike[str], models: Mapping[int, str]) -> None:
        self.path = Path(path)
        self.models = dict(models)
        self._saved: dict[int, bytes] | None = None
        self._unsynced = False  # written since the last fsync
        self._other: dict[str, Any] = {}  # entries for servos not on this bus, written back unchanged

    def read(self) -> dict[int, bytes]:
        """The stored EEPROM images by slot ({} if there is no file); SimInputError naming the field."""
        if not self.path.parent.is_dir():
            raise SimInputError(f"{self.path}: directory {self.path.parent} does not exist")
        try:
            with self.path.open("rb") as fh:
                raw = fh.read(MAX_STATE_BYTES + 1)  # bounded: a huge file is refused, not read whole
        except FileNotFoundError:
            return {}
        except OSError as exc:
            raise SimInputError(f"{self.path}: cannot read the state file: {exc.strerror}") from exc
        if len(raw) > MAX_STATE_BYTES:
            raise SimInputError(f"{self.path}: larger than {MAX_STATE_BYTES // 1024} KiB, not a state file")
        try:
            doc = json.loads(raw.decode("utf-8"))
        except ValueError as exc:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
            raise SimInputError(f"{self.path}:{getattr(exc, 'lineno', 1)}: not JSON: {exc}") from None
        except RecursionError:
            raise SimInputError(f"{self.path}: not JSON: arrays or objects nested too deeply") from None
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise SimInputError(f"{self.path}: format: not a {FORMAT} file")
        if doc.get("version") != VERSION:
            raise SimInputError(
                f"{self.path}: version: {doc.get('version')!r} is not supported (want {VERSION})"
            )
        servos = doc.get("servos")
        if not isinstance(servos, dict):
            raise SimInputError(f"{self.path}: servos: must be an object")
        images: dict[int, bytes] = {}
        self._other = {}
        for key, entry in servos.items():
            where = f"{self.path}: servos.{key}"
            if not key.isdigit():
                raise SimInputError(f"{where}: key must be a servo id")
            slot = int(key)
            if not isinstance(entry, dict):
                raise SimInputError(f"{where}: must be an object")
            if slot not in self.models:
                log.warning("%s: no servo %d on this bus; entry kept in the file untouched", where, slot)
                self._other[key] = entry
                continue
            model = entry.get("model")
            if model != self.models[slot]:
                raise SimInputError(
                    f"{where}.model: {model!r} in the file but servo {slot} is {self.models[slot]!r}"
                )
            try:
                images[slot] = bytes.fromhex(str(entry.get("eeprom")))
            except ValueError:
                raise SimInputError(f"{where}.eeprom: not hex text") from None
        return images

    def load_into(self, servos: Mapping[int, EepromHolder]) -> int:
        """Apply the stored images to ``servos``; returns how many were loaded."""
        images = self.read()
        for slot, image in images.items():
            try:
                servos[slot].load_eeprom(image)
            except (ValueError, KeyError) as exc:
                raise SimInputError(f"{self.path}: servos.{slot}.eeprom: {exc}") from None
        self._saved = {slot: servos[slot].eeprom_bytes() for slot in servos}
        return len(images)

    def save_if_changed(self, servos: Mapping[int, EepromHolder], durable: bool = False) -> bool:
        """Write the file if any EEPROM differs from what was last read or written; True if written.
        ``durable`` also fsyncs it (on exit)."""
        current = {slot: servos[slot].eeprom_bytes() for slot in servos}
        if current == self._saved:
            if durable and self._unsynced:
                fd = os.open(self.path, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
                self._unsynced = False
            return False
        self._write(current, durable)
        return True

    def _write(self, images: Mapping[int, bytes], durable: bool = False) -> None:
        doc: dict[str, Any] = {"format": FORMAT, "version": VERSION, "servos": dict(self._other)}
        for slot in sorted(images):
            doc["servos"][str(slot)] = {"model": self.models[slot], "eeprom": images[slot].hex()}
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, self.path)
        self._saved = dict(images)
        self._unsynced = not durable
        log.info("EEPROM state written to %s", self.path)
