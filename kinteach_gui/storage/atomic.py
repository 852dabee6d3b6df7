"""Atomic file writes: a temporary file in the same folder, fsync, rename, fsync the folder.

A reader (or a crash) sees either the old file or the new one, never a half-written one.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path


def fsync_dir(folder: Path) -> None:
    """Make a rename or a new file in ``folder`` durable."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes, exclusive: bool = False, mode: int = 0o666) -> None:
    """Replace ``path`` with ``data`` atomically.

    ``exclusive``: create ``path`` only if it does not exist, atomically too (`FileExistsError`
    otherwise): two processes writing the same new name never overwrite each other. ``mode``: the
    new file's permissions (less the umask) from its creation on, never wider even for a moment.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{threading.get_ident()}")
    try:
        with open(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode), "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if exclusive:
            os.link(tmp, path)  # fails if the name is taken, whoever took it
        else:
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    fsync_dir(path.parent)


def atomic_write_text(path: Path, text: str, exclusive: bool = False, mode: int = 0o666) -> None:
    """Replace (``exclusive``: create) ``path`` with UTF-8 ``text`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"), exclusive, mode)
