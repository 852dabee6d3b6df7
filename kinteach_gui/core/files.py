"""Reading the user's files with messages that say which file and what went wrong."""

from __future__ import annotations

from pathlib import Path

from kinteach_gui.core.errors import InputError


def read_text_file(path: Path, what: str) -> str:
    """The UTF-8 text of ``path`` (a byte-order mark is dropped); ``what`` names it in errors ("scene file")."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} {path} is a folder; expected a file") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {path} is not UTF-8 text (byte {exc.start}); expected a text file") from None
    except OSError as exc:
        raise InputError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
