"""Recordings: one ROS 2 bag (sqlite3 storage) per demonstration, written while recording.

Why sqlite3 and not MCAP: a SIGKILL at any moment leaves an sqlite database consistent (its
write-ahead log is replayed on the next open), so committing every `COMMIT_INTERVAL_S` of
recorded time bounds the loss to that interval without a custom recovery parser. An MCAP file
cut off before its footer needs exactly such a parser. Both are ROS 2 bag formats that
``ros2 bag`` and rosbags read, and KinTeach reads MCAP bags written by other tools.

A bag folder ``<name>/`` holds ``<name>.db3``, ``metadata.yaml`` (written on close, as ROS 2
expects) and ``kinteach.yaml`` (robot, rate, scene, notes; written atomically when recording
starts, so a bag that lost its ``metadata.yaml`` in a crash still says what it is).
`open_recording` recovers such a bag by copying every committed message into a new bag; the
original moves to the workspace's trash, never deleted.

A recording in progress is owned by its writer: ``.<name>.writing`` beside the bag folder
holds the writer's process id under an exclusive lock for as long as the writer is open
(`recording_in_progress`). A scan leaves such a bag alone; a lock nobody holds any more (the
writer's process died) is stale, and the bag is recovered as any unclosed one.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.storage import messages
from kinteach_gui.storage.atomic import atomic_write_text

if TYPE_CHECKING:  # demonstration.py imports this module
    from kinteach_gui.storage.demonstration import Demonstration

JOINT_TOPIC, POSE_TOPIC, WRENCH_TOPIC = "/joint_states", "/tcp_pose", "/tcp_wrench"
SIDECAR = "kinteach.yaml"
COMMIT_INTERVAL_S = 0.25
BAG_VERSION = 9


@dataclass(frozen=True)
class RecordingInfo:
    """What a recording is: the sidecar's content."""

    robot: str
    joint_names: tuple[str, ...]
    rate_hz: float
    scene: str = ""
    notes: str = ""
    started: str = ""
    extra: dict = field(default_factory=dict)

    def to_yaml(self) -> str:
        return yaml.safe_dump({"format": "kinteach-recording", "format_version": 1, "robot": self.robot,
                               "joint_names": list(self.joint_names), "rate_hz": float(self.rate_hz), "scene": self.scene,
                               "notes": self.notes, "started": self.started, **self.extra}, sort_keys=False)

    @staticmethod
    def read(folder: Path) -> RecordingInfo | None:
        path = folder / SIDECAR
        if not path.exists():
            return None
        data = load_yaml(path, "recording description")
        try:
            names = tuple(str(n) for n in data["joint_names"])
            rate = float(data["rate_hz"])
            if not names or len(set(names)) != len(names) or not all(names) or not (0 < rate <= 1e5):
                raise ValueError(f"joint_names {list(names)!r}, rate_hz {rate!r}")
            return RecordingInfo(str(data["robot"]), names, rate, str(data.get("scene", "")), str(data.get("notes", "")),
                                 str(data.get("started", "")))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{path} is damaged ({exc}); expected robot, distinct non-empty joint_names and a "
                             "rate_hz in (0, 100000]") from None


class RecordingWriter:
    """Writes one demonstration into a new bag folder ``path``.

    Call `write_block` (or `write_sample`) as cycles arrive and `close` at the end, all from one thread
    (the bag is created on the first sample). The data is committed every `COMMIT_INTERVAL_S`
    of recorded time; `close` finishes the bag (metadata.yaml). ``samples_kept`` counts the
    samples committed so far: what survives a crash or a full disk.
    """

    def __init__(self, path: Path, info: RecordingInfo) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise InputError(f"a recording named {self.path.name!r} already exists in {self.path.parent}; choose another name")
        if not self.path.parent.is_dir():
            raise InputError(f"the folder {self.path.parent} for the recording does not exist")
        try:  # a read-only or vanished place fails here, with a message, not later in the writer thread
            self.path.mkdir()
            self.path.rmdir()
        except OSError as exc:
            raise InputError(f"cannot create the recording {self.path}: {exc.strerror or exc}; choose a folder you "
                             "can write to") from None
        self._lock = _own(self.path)
        self.info = info
        self._writer: Writer | None = None
        self._last_commit_ns: int | None = None
        self.samples = 0
        self.samples_kept = 0
        self._encoder = messages.RecordingEncoder(tuple(info.joint_names))

    def _open(self) -> None:
        """Create the bag. Happens on the first sample, in the thread that writes (sqlite's rule)."""
        writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.SQLITE3)
        try:
            writer.open()
        except Exception:
            _remove_empty_bag(self.path)  # nothing was recorded: leave nothing behind
            raise
        self._writer = writer
        # rosbags keeps one transaction open until close; commit it ourselves, durably for a crash.
        self._conn: sqlite3.Connection = self._writer.storage.conn
        self._conn.commit()
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=NORMAL")
        self._joints = self._writer.add_connection(JOINT_TOPIC, messages.JOINT_STATE, typestore=messages.TYPESTORE)
        self._pose = self._writer.add_connection(POSE_TOPIC, messages.POSE_STAMPED, typestore=messages.TYPESTORE)
        self._wrench = self._writer.add_connection(WRENCH_TOPIC, messages.WRENCH_STAMPED, typestore=messages.TYPESTORE)
        self._conn.commit()
        for key in ("robot", "rate_hz", "scene", "notes"):
            self._writer.set_custom_data(f"kinteach.{key}", str(getattr(self.info, key)))
        atomic_write_text(self.path / SIDECAR, self.info.to_yaml())

    def write_sample(
        self,
        stamp_ns: int,
        q: np.ndarray,
        qd: np.ndarray | None = None,
        effort: np.ndarray | None = None,
        tcp_pose: np.ndarray | None = None,
        wrench: np.ndarray | None = None,
    ) -> None:
        """One sample: q, qd, effort (n_joints,) [rad, rad/s, N m]; tcp_pose (7,) [m, quaternion w-first]; wrench (6,) [N, N m]."""
        one = (lambda v: None if v is None else np.asarray(v, dtype=float)[None])
        self.write_block(np.array([int(stamp_ns)]), one(q), one(qd), one(tcp_pose), one(wrench), one(effort))

    def write_block(self, stamps_ns: np.ndarray, q: np.ndarray, qd: np.ndarray | None = None,
                    tcp_pose: np.ndarray | None = None, wrench: np.ndarray | None = None,
                    effort: np.ndarray | None = None) -> None:
        """M samples at once: stamps (M,) [ns]; q, qd, effort (M, n_joints); tcp_pose (M, 7); wrench (M, 6).

        ``None`` for qd or effort records zeros; ``None`` for tcp_pose or wrench records no such message.
        """
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        if len(stamps) and (stamps.min() < 0 or stamps.max() >= 2**31 * 1_000_000_000):
            raise InputError(f"recording stamps must lie in [0, 2^31) s; got {stamps.min()} … {stamps.max()} ns")
        if self._writer is None:
            self._open()
        n = len(self.info.joint_names)
        zeros = np.zeros((len(stamps), n))
        joints = np.hstack([q, zeros if qd is None else qd, zeros if effort is None else effort])
        blocks = [(self._joints, self._encoder.joints.encode(stamps, joints))]
        if tcp_pose is not None:
            blocks.append((self._pose, self._encoder.pose.encode(stamps, tcp_pose)))
        if wrench is not None:
            blocks.append((self._wrench, self._encoder.wrench.encode(stamps, wrench)))
        write = self._writer.write
        for i, stamp in enumerate(stamps.tolist()):
            for connection, encoded in blocks:
                write(connection, stamp, encoded[i].tobytes())
            self.samples += 1
            if self._last_commit_ns is None:
                self._last_commit_ns = stamp
            elif stamp - self._last_commit_ns >= COMMIT_INTERVAL_S * 1e9:
                self._conn.commit()
                self._last_commit_ns = stamp
                self.samples_kept = self.samples

    def close(self, keep_ownership: bool = False) -> Path:
        """Finish the bag and give up its ownership (unless ``keep_ownership``: then `release` does);
        returns its folder. A writer that got no sample writes nothing."""
        try:
            if self._writer is not None:
                writer, self._writer = self._writer, None
                writer.close()
                self.samples_kept = self.samples
        finally:
            if not keep_ownership:
                self.release()
        return self.path

    def release(self) -> None:
        """Give up the ownership of the folder (a scan may then treat it as any other); safe to call twice."""
        if self._lock is not None:
            fd, self._lock = self._lock, None
            try:
                _lock_path(self.path).unlink(missing_ok=True)
            finally:
                os.close(fd)  # closing the descriptor releases the lock

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class RecoveryReport:
    """A bag that lost its metadata in a crash, rebuilt."""

    path: Path
    messages: int
    original_moved_to: Path


def _remove_empty_bag(folder: Path) -> None:
    """Remove what a bag that never got a message consists of (and the folder, if nothing else is in it)."""
    for name in (f"{folder.name}.db3", f"{folder.name}.db3-wal", f"{folder.name}.db3-shm", SIDECAR):
        (folder / name).unlink(missing_ok=True)
    try:
        folder.rmdir()
    except OSError:
        pass  # something else is in it: not ours to delete


def _lock_path(folder: Path) -> Path:
    return folder.parent / f".{folder.name}.writing"


def _owner(path: Path) -> str:
    try:
        return f"process {int(path.read_text().strip())}"
    except (OSError, ValueError):
        return "another program"


def _own(folder: Path) -> int:
    """Take the writer's lock of the recording ``folder``; its descriptor (kept open while writing)."""
    path = _lock_path(folder)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"cannot create the recording {folder}: {exc.strerror or exc}; choose a folder you can "
                             "write to") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise InputError(f"the recording {folder.name!r} is being written by {_owner(path)}; choose another "
                             "name") from None
        try:
            if os.fstat(fd).st_ino == os.stat(path).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # a scan removed this stale lock file while we opened it: take a fresh one
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


def recording_in_progress(folder: Path) -> bool:
    """Whether a live writer owns the recording ``folder`` (its lock is held). A stale lock is removed."""
    path = _lock_path(Path(folder))
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return False
    except OSError:
        return True  # cannot look: leave it alone
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return True
    try:
        path.unlink(missing_ok=True)  # its writer is gone; removed while we hold the lock (see `_own`)
    finally:
        os.close(fd)
    return False


def unclosed(folder: Path) -> bool:
    """A ROS 2 bag folder without its metadata.yaml (written at close): a recording in progress, or one whose
    writer stopped (a crash, a full disk). Its database holds every message committed so far."""
    return folder.is_dir() and not (folder / "metadata.yaml").exists() and any(folder.glob("*.db3"))


def needs_recovery(folder: Path) -> bool:
    """An unclosed bag whose writer is gone: the recording did not close."""
    return unclosed(folder) and not recording_in_progress(folder)


def recover(folder: Path, trash: Path) -> RecoveryReport:
    """Rebuild an unclosed bag from its committed messages; the original moves into ``trash``.

    The recovery owns the recording as its writer would: a second scan (another process) leaves it alone.
    """
    folder = Path(folder)
    lock = _own(folder)
    try:
        return _recover(folder, trash)
    finally:
        try:
            _lock_path(folder).unlink(missing_ok=True)
        finally:
            os.close(lock)


def _recover(folder: Path, trash: Path) -> RecoveryReport:
    (db,) = list(folder.glob("*.db3"))[:1] or [None]
    if db is None:
        raise InputError(f"{folder} has no .db3 database to recover")
    try:
        conn = sqlite3.connect(db)  # replays the write-ahead log of the killed writer
        topics = {row[0]: (row[1], row[2]) for row in conn.execute("SELECT id, name, type FROM topics")}
        rows = conn.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id").fetchall()
        conn.close()
    except sqlite3.DatabaseError as exc:
        raise InputError(f"{db} is not a readable bag database ({exc}); it was left as it is") from None
    info = RecordingInfo.read(folder)
    # Stage under the same folder name so the new bag's files carry the recording's name.
    staging_parent = folder.parent / f".recovering-{folder.name}"
    shutil.rmtree(staging_parent, ignore_errors=True)
    staging_parent.mkdir()
    staged = staging_parent / folder.name
    writer = Writer(staged, version=BAG_VERSION, storage_plugin=StoragePlugin.SQLITE3)
    writer.open()
    if info is not None:
        for key in ("robot", "rate_hz", "scene", "notes"):
            writer.set_custom_data(f"kinteach.{key}", str(getattr(info, key)))
    connections = {tid: writer.add_connection(name, msgtype, typestore=messages.TYPESTORE) for tid, (name, msgtype) in topics.items()}
    for topic_id, stamp, data in rows:
        writer.write(connections[topic_id], stamp, data)
    writer.close()
    if info is not None:
        atomic_write_text(staged / SIDECAR, info.to_yaml())
    trash.mkdir(parents=True, exist_ok=True)
    moved = trash / f"{folder.name}-unclosed-{time.strftime('%Y%m%d-%H%M%S')}"
    folder.rename(moved)
    staged.rename(folder)
    staging_parent.rmdir()
    return RecoveryReport(folder, len(rows), moved)


def write_recording(demo: Demonstration, path: Path, robot: str, notes: str = "") -> Path:
    """Store a demonstration as a KinTeach recording bag at ``path`` (which must not exist)."""
    path = Path(path)
    if path.exists():
        raise InputError(f"a recording named {path.name!r} already exists in {path.parent}; choose another name")
    rate = 1.0 / demo.period
    stamps = np.round(np.asarray(demo.times) * 1e9).astype(np.int64)
    # Written under a hidden name and renamed when complete: an import that is killed half-way is never mistaken
    # for a recording (the workspace scan discards such a leftover and says so).
    staging = path.with_name(f".importing-{path.name}")
    writer = RecordingWriter(staging, RecordingInfo(robot, demo.joint_names, rate, notes=notes))
    try:
        try:
            for block in range(0, len(stamps), 1000):
                part = slice(block, block + 1000)
                writer.write_block(stamps[part], demo.positions[part],
                                   tcp_pose=None if demo.tcp_pose is None else demo.tcp_pose[part],
                                   wrench=None if demo.wrench is None else demo.wrench[part])
            writer.close(keep_ownership=True)  # finished, and ours until it has its name: a scan must not take it
            rename_bag(staging, path)
        finally:
            writer.close()
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise InputError(f"writing {path} failed: {exc.strerror or exc}; nothing was imported") from None
    return path


def rename_bag(source: Path, target: Path, folder: Path | None = None) -> None:
    """Give a ROS 2 bag folder ``source`` the name of ``target``: its database is named after the folder, and
    metadata.yaml says so. ``folder``: the bag is at this (staging) path, still named like ``source``."""
    folder = source if folder is None else folder
    (folder / f"{source.name}.db3").rename(folder / f"{target.name}.db3")
    metadata = folder / "metadata.yaml"
    if metadata.exists():
        atomic_write_text(metadata, metadata.read_text(encoding="utf-8").replace(f"{source.name}.db3", f"{target.name}.db3"))
    os.rename(folder, target)  # not over an existing folder: a recording of that name made meanwhile stays
