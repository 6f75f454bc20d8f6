"""Output paths checked before any work, and files written whole or not at all.

A command that writes files checks every output path first (:func:`check_output_path`), so bad input
fails before anything is written; it then writes each file to a temporary name beside it and renames it
into place (:func:`atomic_output`), so an error or Ctrl-C mid-way never leaves a half-written file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from bridge.errors import InputError


def check_output_path(path: str | os.PathLike[str], option: str) -> Path:
    """``path`` as a :class:`Path` if a file can be created or replaced there; :class:`InputError` if not.

    The message names the option and the path: ``--output out/x.csv: directory out does not exist``.
    """
    p = Path(path)
    where = f"{option} {os.fspath(path)}"
    if p.is_dir():
        raise InputError(f"{where}: is a directory")
    parent = p.parent
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise InputError(f"{where}: directory {os.fspath(parent)} {what}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{where}: directory {os.fspath(parent)} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"{where}: the file is not writable")
    return p


@contextlib.contextmanager
def atomic_output(path: Path, option: str, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it to ``path``, on any error remove it.

    ``suffix`` is the temporary file's extension (matplotlib picks the format from it).
    """
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or ".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"{option} {path}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
