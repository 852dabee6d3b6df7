"""Logging to stderr and to a rotating file the user can attach to a bug report."""

from __future__ import annotations

import logging
import logging.handlers
from pathlib import Path

LOG_FORMAT = "%(asctime)s %(levelname)-7s %(threadName)s %(name)s: %(message)s"
LOG_FILE = "kinteach.log"

_configured = False
_folder: Path | None = None


def configure_logging(folder: Path | None, level: int = logging.INFO, console: bool = True) -> Path | None:
    """Log ``kinteach_gui.*`` to stderr (unless ``console`` is False: the command line, whose
    stderr carries one-line messages) and to ``folder/kinteach.log`` (1 MB × 4 files).

    Returns the log file, or ``None`` when there is none: no folder given, or one that cannot
    be written (read-only home, full disk). Calling it again does nothing.
    """
    global _configured, _folder
    if _configured:
        return None
    _configured = True
    root = logging.getLogger("kinteach_gui")
    root.setLevel(level)
    if console:
        stream = logging.StreamHandler()
        stream.setFormatter(logging.Formatter(LOG_FORMAT))
        root.addHandler(stream)
    if folder is None:
        return None
    path = folder / LOG_FILE
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handler = logging.handlers.RotatingFileHandler(path, maxBytes=1_000_000, backupCount=3, encoding="utf-8")
    except OSError as exc:
        root.warning("not logging to a file: cannot write %s (%s)", path, exc)
        return None
    handler.setFormatter(logging.Formatter(LOG_FORMAT))
    root.addHandler(handler)
    _folder = folder
    return path


def log_folder() -> Path | None:
    """The folder `configure_logging` logs into, if any (other processes of KinTeach log beside it)."""
    return _folder
