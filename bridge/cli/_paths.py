"""Output paths checked before any work, and files written whole or not at all.

A command that writes files checks every output path first (:func:`check_output_path`), so bad input
fails before anything is written; it then writes each file to a temporary name beside it and renames it
into place (:func:`atomic_output`), so an error or Ctrl-C mid-way never leaves a half-written file.
"""

from __future__ import annotations

import contextlib
import os
import shutil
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
    """Yield a temporary path to write; on success it becomes ``path``, on any error it is removed.

    A regular file (or a new one) is replaced by renaming the temporary file beside it, through a
    symlink to its target, keeping an existing file's permissions. Something else (``/dev/null``, a FIFO,
    ``/dev/stdout``) is never replaced: the finished temporary file is copied into it. ``suffix`` is
    the temporary file's extension (matplotlib picks the format from it).
    """
    target = Path(os.path.realpath(path))
    special = target.exists() and not target.is_file()
    try:
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=suffix or ".tmp", dir=None if special else target.parent
        )
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if special:
            with tmp.open("rb") as src, target.open("wb") as dst:
                shutil.copyfileobj(src, dst)
        else:
            mode = target.stat().st_mode & 0o7777 if target.exists() else 0o666 & ~_umask()
            os.chmod(tmp, mode)
            os.replace(tmp, target)
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write: {exc.strerror or exc}") from None
    finally:
        tmp.unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
