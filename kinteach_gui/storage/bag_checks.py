"""Checks of a bag's structure before rosbags reads it, and plain words for what rosbags raises.

rosbags trusts the lengths a ROS 1 file announces (a damaged one makes it allocate gigabytes) and
reads a ROS 2 bag's ``metadata.yaml`` with a YAML loader that has no bounds. Both are checked
here first, with messages that say what is wrong; whatever rosbags still raises is described
without its internal exception names.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.yaml_files import load_yaml

ROS1_MAGIC = b"#ROSBAG V2.0\n"
#: What every version of a ROS 2 bag's metadata.yaml holds (rosbag2_bagfile_information).
ROS2_METADATA_KEYS = ("version", "storage_identifier", "relative_file_paths", "duration", "starting_time",
                      "message_count", "topics_with_message_count")
#: Top-level records walked at most; a real bag has a few per megabyte.
MAX_ROS1_RECORDS = 1_000_000


def check_bag_structure(path: Path) -> None:
    """Raise `InputError` when ``path`` (a bag file or folder) announces more than it holds."""
    if path.is_dir():
        metadata = path / "metadata.yaml"
        if metadata.exists():
            data = load_yaml(metadata, "bag metadata")
            info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
            if not isinstance(info, dict):
                raise InputError(f"{metadata}: expected a ROS 2 bag's metadata (a mapping with "
                                 "rosbag2_bagfile_information)")
            missing = [key for key in ROS2_METADATA_KEYS if key not in info]
            if missing:
                raise InputError(f"{metadata}: rosbag2_bagfile_information lacks {', '.join(missing)}; "
                                 f"a ROS 2 bag's metadata has {', '.join(ROS2_METADATA_KEYS)}")
    elif path.suffix.lower() == ".bag":
        _check_ros1_records(path)


def _check_ros1_records(path: Path) -> None:
    """Every top-level record's header and data fit in the file (ROS 1 bag format 2.0)."""
    size = path.stat().st_size
    with path.open("rb") as f:
        if f.read(len(ROS1_MAGIC)) != ROS1_MAGIC:
            return  # rosbags says what the version line is
        at = len(ROS1_MAGIC)
        for _ in range(MAX_ROS1_RECORDS):
            if at == size:
                return
            for part in ("header", "data"):
                raw = f.read(4)
                if len(raw) < 4:
                    raise InputError(f"{path} is truncated: it ends inside the {part} length of the record at byte {at}")
                (length,) = struct.unpack("<I", raw)
                left = size - f.tell()
                if length > left:
                    raise InputError(f"{path} is damaged or truncated: the record at byte {at} announces a {part} "
                                     f"of {length:,} bytes, the file has {left:,} left")
                f.seek(length, 1)
            at = f.tell()
    raise InputError(f"{path} has more than {MAX_ROS1_RECORDS:,} records at its top level; not a bag KinTeach reads")


def describe_reader_error(exc: BaseException) -> str:
    """What went wrong inside rosbags, in words (not its exception class names)."""
    text = " ".join(str(exc).split())[:200]
    if isinstance(exc, KeyError):
        return f"a required entry {exc.args[0] if exc.args else ''!r} is missing"
    if isinstance(exc, UnicodeDecodeError):
        return "it holds bytes that are not text where names are expected"
    if isinstance(exc, MemoryError):
        return "it announces more data than it can hold"
    if isinstance(exc, RecursionError):
        return "it nests too deeply"
    if isinstance(exc, (struct.error, EOFError)):
        return f"it ends or breaks off inside a record ({text})"
    return text or _plain_name(exc)


def _plain_name(exc: Any) -> str:
    return "".join(f" {c.lower()}" if c.isupper() else c for c in type(exc).__name__).strip()
