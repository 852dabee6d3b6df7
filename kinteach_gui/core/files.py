"""Reading the user's files with messages that say which file and what went wrong."""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

from kinteach_gui.core.errors import InputError

#: Longest name [UTF-8 bytes]: file systems allow 255, and a bag adds ".db3", a lock ".writing".
MAX_NAME_BYTES = 200
MAX_NAME_CHARS = 100
#: Characters a name may not hold: path separators, what cuts a URI (rosbags opens sqlite by URI: ? # %), and what
#: YAML or a shell reads as syntax (` * & ! | > < " : ;); control characters are refused as a class.
_FORBIDDEN = re.compile(r"""[/\\?#%`*&!|<>"':;{}\[\]$]""")
#: Unicode categories of characters a name cannot hold: controls, formats, unassigned, and line or paragraph breaks.
_INVISIBLE = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})


def check_name(name: str, what: str = "the name") -> str:
    """A file or folder name the user chose, stripped; raises `InputError` saying what is allowed.

    Any printable text except the characters of `_FORBIDDEN` (control and line-break characters
    neither), beginning with a letter, a digit or '_'; at most `MAX_NAME_CHARS` characters and
    `MAX_NAME_BYTES` bytes. The message suggests the safe set: letters, digits, spaces, ``-_.,()+=@~^``.
    """
    stripped = name.strip()
    if not stripped:
        raise InputError(f"{what} is empty; type a name")
    try:
        size = len(stripped.encode("utf-8"))
    except UnicodeEncodeError:
        raise InputError(f"{what} is not valid text (it holds bytes that are not UTF-8); type it again") from None
    if len(stripped) > MAX_NAME_CHARS or size > MAX_NAME_BYTES:
        raise InputError(f"{what} is {len(stripped)} characters ({size} bytes) long; at most {MAX_NAME_CHARS} characters and "
                         f"{MAX_NAME_BYTES} bytes")
    bad = next((ch for ch in stripped if _FORBIDDEN.match(ch) or unicodedata.category(ch) in _INVISIBLE), None)
    if bad is not None:
        shown = repr(bad) if unicodedata.category(bad) not in _INVISIBLE else f"the control character U+{ord(bad):04X}"
        raise InputError(f"{what} {stripped[:60]!r} cannot hold {shown}; use letters, digits, spaces and "
                         "- _ . , ( ) + = @ ~ ^")
    if not (stripped[0].isalnum() or stripped[0] == "_"):
        raise InputError(f"{what} {stripped[:60]!r} must begin with a letter, a digit or '_'")
    return stripped


def fit_name(name: str, room: int = 0) -> str:
    """``name`` cut (at a character) so that it leaves ``room`` of `MAX_NAME_CHARS` characters and
    `MAX_NAME_BYTES` bytes for what is added to it (" copy 2", a date in the trash)."""
    name = name[:max(1, MAX_NAME_CHARS - room)]
    while len(name) > 1 and len(name.encode("utf-8", "surrogateescape")) > MAX_NAME_BYTES - room:
        name = name[:-1]
    return name


def check_output_path(path: Path, what: str) -> Path:
    """A new file or folder to write: its name passes `check_name`, its folder exists, and it does not exist yet."""
    path = Path(path)
    check_name(path.name, f"the name of the {what}")  # all of it: a folder's "suffix" is part of its name
    if not path.parent.is_dir():
        raise InputError(f"the folder {path.parent} for the {what} does not exist")
    if path.exists():
        raise InputError(f"{path} exists; choose a new file name for the {what}")
    return path


def read_text_file(path: Path, what: str, max_bytes: int | None = None) -> str:
    """The UTF-8 text of ``path`` (a byte-order mark is dropped); ``what`` names it in errors ("scene file").

    ``max_bytes``: a larger file is refused before it is read.
    """
    try:
        if path.exists() and not path.is_dir() and not path.is_file():
            raise InputError(f"{what} {path} is not a regular file (a device or a pipe); expected a file")
        if max_bytes is not None and path.stat().st_size > max_bytes:
            raise InputError(f"{what} {path} is {path.stat().st_size / 1e6:.1f} MB; a {what} is at most "
                             f"{max_bytes / 1e6:.0f} MB")
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} {path} is a folder; expected a file") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {path} is not UTF-8 text (byte {exc.start}); expected a text file") from None
    except OSError as exc:
        raise InputError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
