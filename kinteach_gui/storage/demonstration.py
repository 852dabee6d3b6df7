"""Demonstrations read from recordings: ROS 1 ``.bag``, ROS 2 bag folders, ``.mcap``/``.db3`` files, CSV.

Joint states are mapped by name to the order the caller asks for (the thesis's bags list
joints alphabetically), time stamps are the messages' header stamps (the bag's receive time
when a header is empty), and irregular timing is detected and reported rather than hidden:
duplicate stamps are dropped, out-of-order samples sorted, gaps counted. On request the
demonstration is resampled to a uniform period and its motionless start and end trimmed.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import sqlite3
import tempfile
import urllib.parse
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from kinteach_gui.core import plan as plan_limits
from kinteach_gui.core.errors import InputError
from kinteach_gui.storage import messages
from kinteach_gui.storage.bag_checks import check_bag_structure, describe_reader_error
from kinteach_gui.storage.joint_csv import read_joint_csv, write_joint_csv
from kinteach_gui.storage.recording import JOINT_TOPIC, POSE_TOPIC, WRENCH_TOPIC, RecordingInfo, unclosed

BAG_SUFFIXES = (".bag", ".mcap", ".db3")
#: A step longer than this many times the median step counts as a gap.
GAP_FACTOR = 3.0
#: Largest joint value taken as a position: a plan's (ten turns). A flipped bit in a float gives 1e125.
MAX_JOINT_RAD = plan_limits.MAX_JOINT_RAD
#: Most samples of a demonstration, as read or after resampling (33 minutes at 500 Hz).
MAX_SAMPLES = 1_000_000
#: A demonstration lasts at most as long as a plan may [s] (a day).
MAX_DURATION_S = plan_limits.MAX_PLAN_TIME
#: Shortest median sampling period [s] (10 kHz).
MIN_PERIOD_S = 1e-4
#: Largest time stamp [s]: the year 2100 in seconds since 1970 (nanoseconds of it fit in 64 bits).
MAX_STAMP_S = 4.1e9
#: A recording CSV's force and torque on the tool, after its joints [N, N m] (world frame, torque about the TCP).
WRENCH_COLUMNS = ("wrench_fx", "wrench_fy", "wrench_fz", "wrench_tx", "wrench_ty", "wrench_tz")
#: Largest force [N] or torque [N m] a recording may hold (a damaged file beyond it).
MAX_WRENCH = 1e4


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration.

    Attributes
    ----------
    times : (N,) array [s], from 0
    positions : (N, n_joints) array [rad]
    joint_names : tuple of str
    tcp_pose : (N, 7) array or None
        x, y, z [m], qw, qx, qy, qz, sampled at ``times`` (nearest earlier message).
    wrench : (N, 6) array or None
        Force [N] and torque [N m] on the tool as recorded (KinTeach's recordings: world frame, torque
        about the TCP; docs/architecture.md, "The wrench contract").
    source : Path
    sha256 : str
        Of the source file (or of every file of a bag folder, in name order).
    notes : list of str
        What was found and done: gaps, duplicates, sorting, resampling, trimming.
    """

    times: np.ndarray
    positions: np.ndarray
    joint_names: tuple[str, ...]
    source: Path
    sha256: str
    tcp_pose: np.ndarray | None = None
    wrench: np.ndarray | None = None
    robot: str | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def period(self) -> float:
        """Median sampling period [s]."""
        return float(np.median(np.diff(self.times)))


def file_sha256(path: Path) -> str:
    """sha256 of a file, or of all files of a folder (names and contents, sorted)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        if path.is_dir():
            h.update(str(file.relative_to(path)).encode())
        with file.open("rb") as f:
            for block in iter(lambda f=f: f.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def list_topics(path: Path) -> dict[str, tuple[str, int]]:
    """topic → (message type, count) of a bag."""
    with _open_bag(path) as reader:
        out: dict[str, tuple[str, int]] = {}
        for c in reader.connections:
            msgtype, count = out.get(c.topic, (c.msgtype, 0))
            out[c.topic] = (msgtype, count + c.msgcount)
        return out


@contextlib.contextmanager
def _open_bag(path: Path) -> Iterator[AnyReader]:
    if not path.exists():
        raise InputError(f"{path} does not exist")
    if not (path.is_file() or path.is_dir()):  # a FIFO or a device would be read forever
        raise InputError(f"{path} is not a regular file or a folder (a pipe or a device?); expected a ROS 1 .bag, "
                         "a ROS 2 bag folder, or an .mcap/.db3 file")
    if unclosed(path):
        with _UnclosedBag(path) as reader:
            yield reader
        return
    check_bag_structure(path)
    with _as_rosbags_sees_it(path) as seen:
        try:
            reader = AnyReader([seen], default_typestore=messages.TYPESTORE)
            reader.open()
        except Exception as exc:  # rosbags raises many types for damaged files, not one base class
            raise InputError(f"{path} is not a readable ROS bag ({describe_reader_error(exc)}); "
                             f"expected a ROS 1 .bag, a ROS 2 bag folder, or an .mcap/.db3 file") from None
        try:
            yield reader
        finally:
            reader.close()


@contextlib.contextmanager
def _as_rosbags_sees_it(path: Path) -> Iterator[Path]:
    """``path``, or for a ROS 2 bag folder named ``*.bag`` a link to it without that suffix.

    rosbags takes every path ending in ``.bag`` for a ROS 1 file; a ROS 2 recording may well be
    named so (``ros2 bag record -o x.bag``, or a recording the user named "x.bag").
    """
    if not (path.is_dir() and path.suffix.lower() == ".bag"):
        yield path
        return
    with tempfile.TemporaryDirectory(prefix="kinteach-bag-") as folder:
        link = Path(folder) / "recording"
        try:
            link.symlink_to(path.resolve(), target_is_directory=True)
        except OSError as exc:
            raise InputError(f"{path} is a ROS 2 bag folder named like a ROS 1 file and could not be opened under "
                             f"another name ({exc.strerror or exc}); rename it without '.bag'") from None
        yield link


@dataclass(frozen=True)
class _Connection:
    topic: str
    msgtype: str
    msgcount: int
    id: int


class _UnclosedBag:
    """The reading side of `AnyReader` for an unclosed ROS 2 bag: its sqlite database, read-only."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.db = next(iter(sorted(path.glob("*.db3"))))

    def __enter__(self) -> _UnclosedBag:
        try:
            uri = f"file:{urllib.parse.quote(str(self.db.resolve()))}?mode=ro"
            self._conn = sqlite3.connect(uri, uri=True)
            topics = self._conn.execute("SELECT id, name, type FROM topics").fetchall()
            counts = dict(self._conn.execute("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id").fetchall())
        except sqlite3.DatabaseError as exc:
            raise InputError(f"{self.path} is an unclosed recording whose database cannot be read ({exc}); "
                             "it was left as it is") from None
        self.connections = [_Connection(name, kind, int(counts.get(tid, 0)), tid) for tid, name, kind in topics]
        return self

    def __exit__(self, *exc) -> None:
        self._conn.close()

    def messages(self, connections):
        wanted = {c.id: c for c in connections}
        rows = self._conn.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        for topic_id, stamp, data in rows:
            if topic_id in wanted:
                yield wanted[topic_id], stamp, data

    @staticmethod
    def deserialize(raw: bytes, msgtype: str):
        return messages.TYPESTORE.deserialize_cdr(raw, msgtype)


def load_demonstration(
    path: str | Path,
    joint_names: tuple[str, ...] | None = None,
    *,
    joint_topic: str = JOINT_TOPIC,
    pose_topic: str = POSE_TOPIC,
    wrench_topic: str = WRENCH_TOPIC,
    resample_period: float | None = None,
    trim_threshold: float | None = None,
) -> Demonstration:
    """Read a demonstration from a bag or a CSV file.

    Parameters
    ----------
    joint_names : tuple of str, optional
        Order (and selection) of joints wanted; default: the order in the file.
    resample_period : float, optional
        Resample to this uniform period [s] (linear interpolation).
    trim_threshold : float, optional
        Drop the motionless start and end: samples before any joint has moved this far from
        its first value, and after the last one that differs this much from the final value [rad].
    """
    path = Path(path)
    if path.suffix.lower() == ".csv" and not path.is_dir():
        demo = _read_csv(path, joint_names)
    else:
        demo = _read_bag(path, joint_names, joint_topic, pose_topic, wrench_topic)
    if trim_threshold is not None:
        demo = trim(demo, trim_threshold)
    if resample_period is not None:
        demo = resample(demo, resample_period)
    return demo


def _read_bag(path: Path, wanted: tuple[str, ...] | None, joint_topic: str, pose_topic: str, wrench_topic: str) -> Demonstration:
    stamps, rows, pose_rows, wrench_rows = [], [], [], []
    names_in_file: tuple[str, ...] | None = None
    orders: dict[tuple[str, ...], list[int]] = {}
    with _open_bag(path) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        if joint_topic not in by_topic:
            found = ", ".join(f"{t} ({c.msgtype})" for t, c in sorted(by_topic.items())) or "none"
            raise InputError(f"{path}: no {joint_topic} topic; topics found: {found}")
        if by_topic[joint_topic].msgtype != messages.JOINT_STATE and by_topic[joint_topic].msgtype != "sensor_msgs/msg/JointState":
            raise InputError(f"{path}: {joint_topic} carries {by_topic[joint_topic].msgtype}; expected sensor_msgs/JointState")
        wanted_topics = [by_topic[t] for t in (joint_topic, pose_topic, wrench_topic) if t in by_topic]
        try:
            for connection, received, raw in reader.messages(connections=wanted_topics):
                message = reader.deserialize(raw, connection.msgtype)
                stamp = messages.stamp_ns(message) or received
                if connection.topic == joint_topic:
                    names = tuple(message.name)
                    if names not in orders and (len(set(names)) != len(names) or not all(names)):
                        raise InputError(f"{path}: a {joint_topic} message names its joints {', '.join(map(repr, names))[:200]}; "
                                         "joint names must be distinct and non-empty")
                    if names_in_file is None:
                        names_in_file = names
                    position = np.asarray(message.position, dtype=float)
                    if len(position) != len(names):
                        raise InputError(f"{path}: a {joint_topic} message at {stamp / 1e9:.3f} s has {len(names)} names "
                                         f"but {len(position)} positions")
                    order = orders.get(names)
                    if order is None:
                        order = orders[names] = _order(path, names, wanted or names_in_file)
                    stamps.append(stamp)
                    rows.append(position[order])
                elif connection.topic == pose_topic:
                    pose_rows.append((stamp, messages.pose_vector(message)))
                else:
                    wrench_rows.append((stamp, messages.wrench_vector(message)))
        except InputError:
            raise
        except Exception as exc:  # a truncated or corrupt message
            raise InputError(f"{path}: a message cannot be read ({describe_reader_error(exc)}); the bag is damaged") from None
    if not rows:
        raise InputError(f"{path}: {joint_topic} has no messages; nothing to learn from")
    if not names_in_file:
        raise InputError(f"{path}: the {joint_topic} messages name no joints; expected joint names and positions")
    info = RecordingInfo.read(path) if path.is_dir() else None
    names = tuple(wanted or names_in_file)
    demo = _regularise(path, np.array(stamps, dtype=np.int64), np.array(rows), names)
    if unclosed(path):
        demo = replace(demo, notes=(*demo.notes, "the recording was not closed (still being written, or its writer "
                                                 "stopped): read from what its database had committed"))
    base = int(demo.start_ns)
    times = demo.times
    pose = _align(pose_rows, base, times) if pose_rows else None
    wrench = _align(wrench_rows, base, times) if wrench_rows else None
    return Demonstration(times, demo.positions, names, path, file_sha256(path), pose, wrench,
                         info.robot if info else None, demo.notes)


def _order(path: Path, names: tuple[str, ...], wanted: tuple[str, ...]) -> list[int]:
    missing = [n for n in wanted if n not in names]
    if missing:
        raise InputError(f"{path}: joint {missing[0]!r} is missing; the file has {', '.join(names)}")
    return [names.index(n) for n in wanted]


@dataclass(frozen=True)
class _Regular:
    times: np.ndarray
    positions: np.ndarray
    notes: tuple[str, ...]
    start_ns: int


def _regularise(path: Path, stamps: np.ndarray, positions: np.ndarray, names: tuple[str, ...]) -> _Regular:
    notes = []
    if len(stamps) < 2:
        raise InputError(f"{path}: {len(stamps)} sample{'s' if len(stamps) != 1 else ''}; a demonstration needs at least 2")
    if len(stamps) > MAX_SAMPLES:
        raise InputError(f"{path}: {len(stamps):,} samples; a demonstration has at most {MAX_SAMPLES:,}")
    bad = np.argwhere(~np.isfinite(positions) | (np.abs(positions) > MAX_JOINT_RAD))
    if len(bad):
        row, col = bad[0]
        raise InputError(f"{path}: sample {row}: {names[col]} is {positions[row, col]:g} rad; joint positions must be "
                         f"finite and within ±{MAX_JOINT_RAD:.1f} rad (a damaged file?)")
    if len(stamps) and (stamps.min() < 0 or stamps.max() - stamps.min() > MAX_DURATION_S * 1e9):
        raise InputError(f"{path}: the time stamps span {stamps.min() / 1e9:g} to {stamps.max() / 1e9:g} s; a "
                         f"demonstration's stamps are non-negative and span at most {MAX_DURATION_S:g} s")
    order = np.argsort(stamps, kind="stable")
    if np.any(order != np.arange(len(order))):
        notes.append(f"{int(np.sum(np.diff(stamps) < 0))} non-increasing time stamps; samples sorted by time")
        stamps, positions = stamps[order], positions[order]
    keep = np.concatenate([[True], np.diff(stamps) > 0])
    if not np.all(keep):
        notes.append(f"{int(np.sum(~keep))} duplicate time stamps dropped")
        stamps, positions = stamps[keep], positions[keep]
    if len(stamps) < 2:
        raise InputError(f"{path}: only {len(stamps)} distinct time stamp ({stamps[0] / 1e9:g} s) in "
                         f"{len(keep)} samples; a demonstration needs at least 2 samples at different times")
    times = (stamps - stamps[0]) / 1e9
    steps = np.diff(times)
    median = float(np.median(steps))
    if median < MIN_PERIOD_S:
        raise InputError(f"{path}: half of the steps between samples are shorter than {median * 1e6:g} µs; a "
                         f"demonstration is sampled at {1 / MIN_PERIOD_S / 1000:g} kHz at most (are the stamps damaged?)")
    gaps = steps > GAP_FACTOR * median
    if np.any(gaps):
        notes.append(f"{int(np.sum(gaps))} gaps longer than {GAP_FACTOR:g}× the {median * 1000:.1f} ms period "
                     f"(longest {np.max(steps) * 1000:.1f} ms at {times[int(np.argmax(steps))]:.3f} s)")
    return _Regular(times, positions, tuple(notes), int(stamps[0]))


def _align(rows: list[tuple[int, np.ndarray]], start_ns: int, times: np.ndarray) -> np.ndarray:
    """Values of a side topic at the joint-state times (the latest message not after each)."""
    stamps = np.array([(s - start_ns) / 1e9 for s, _ in rows])
    values = np.array([v for _, v in rows])
    order = np.argsort(stamps, kind="stable")
    stamps, values = stamps[order], values[order]
    index = np.clip(np.searchsorted(stamps, times, side="right") - 1, 0, len(stamps) - 1)
    return values[index]


def check_resample_period(period: float) -> float:
    """``period`` [s] if it is a resampling period KinTeach accepts; raises `InputError` otherwise."""
    if not (math.isfinite(period) and 1e-4 <= period <= 1.0):
        raise InputError(f"the resampling period must be from 0.0001 to 1 s, got {period!r}")
    return period


def resample(demo: Demonstration, period: float) -> Demonstration:
    """The demonstration on a uniform grid of ``period`` [s] (linear interpolation)."""
    check_resample_period(period)
    count = demo.times[-1] / period + 1
    if count > MAX_SAMPLES:
        raise InputError(f"{demo.source}: resampling {demo.times[-1]:g} s at {period:g} s gives {count:,.0f} samples; "
                         f"at most {MAX_SAMPLES:,}")
    times = np.arange(0.0, demo.times[-1] + period * 1e-9, period)
    positions = np.column_stack([np.interp(times, demo.times, demo.positions[:, j]) for j in range(demo.positions.shape[1])])

    def side(values: np.ndarray | None) -> np.ndarray | None:
        if values is None:
            return None
        return np.column_stack([np.interp(times, demo.times, values[:, k]) for k in range(values.shape[1])])

    note = f"resampled from a {demo.period * 1000:.2f} ms median period to {period * 1000:.2f} ms ({len(times)} samples)"
    return replace(demo, times=times, positions=positions, tcp_pose=side(demo.tcp_pose), wrench=side(demo.wrench),
                   notes=(*demo.notes, note))


def trim(demo: Demonstration, threshold: float) -> Demonstration:
    """Without the motionless start and end (see `load_demonstration`)."""
    if not (math.isfinite(threshold) and threshold > 0):
        raise InputError(f"the trim threshold {threshold!r} rad must be a positive number")
    moved_from_start = np.max(np.abs(demo.positions - demo.positions[0]), axis=1) > threshold
    moved_from_end = np.max(np.abs(demo.positions - demo.positions[-1]), axis=1) > threshold
    if not np.any(moved_from_start):
        raise InputError(f"{demo.source}: no joint moves more than {threshold} rad; nothing is left after trimming")
    first = max(int(np.argmax(moved_from_start)) - 1, 0)
    last = min(len(demo.times) - 1 - int(np.argmax(moved_from_end[::-1])) + 1, len(demo.times) - 1)
    cut = slice(first, last + 1)
    note = f"trimmed {demo.times[first]:.3f} s motionless at the start and {demo.times[-1] - demo.times[last]:.3f} s at the end (threshold {threshold} rad)"
    times = demo.times[cut] - demo.times[first]
    return replace(demo, times=times, positions=demo.positions[cut],
                   tcp_pose=None if demo.tcp_pose is None else demo.tcp_pose[cut],
                   wrench=None if demo.wrench is None else demo.wrench[cut], notes=(*demo.notes, note))


# ---------------------------------------------------------------- CSV
def _read_csv(path: Path, wanted: tuple[str, ...] | None) -> Demonstration:
    times, names, values = read_joint_csv(path, "recording file")
    if len(times) and np.max(np.abs(times)) > MAX_STAMP_S:
        row = int(np.argmax(np.abs(times) > MAX_STAMP_S))
        raise InputError(f"{path}: line {row + 2}: time {times[row]:g} s; times are seconds (from the start, or since "
                         f"1970) up to {MAX_STAMP_S:g}")
    wrench = None
    if names[-len(WRENCH_COLUMNS):] == WRENCH_COLUMNS:  # the force and torque on the tool, after the joints
        names, wrench, values = names[:-len(WRENCH_COLUMNS)], values[:, -len(WRENCH_COLUMNS):], values[:, :-len(WRENCH_COLUMNS)]
        if not names:
            raise InputError(f"{path}: the header has the wrench columns but no joints; expected "
                             f"'t,<joint names>,{','.join(WRENCH_COLUMNS)}'")
        bad = np.argwhere(np.abs(wrench) > MAX_WRENCH)
        if len(bad):
            row, col = bad[0]
            raise InputError(f"{path}: line {row + 2}, column {WRENCH_COLUMNS[col]!r}: {wrench[row, col]:g}; a force [N] "
                             f"or torque [N m] on the tool is within ±{MAX_WRENCH:g}")
    elif any(n in WRENCH_COLUMNS for n in names):
        raise InputError(f"{path}: the wrench columns must come last and all six, in the order {', '.join(WRENCH_COLUMNS)}")
    order = _order(path, names, wanted or names)
    stamps = np.round(times * 1e9).astype(np.int64)
    regular = _regularise(path, stamps, values[:, order], tuple(wanted or names))
    if wrench is not None:
        wrench = _align(list(zip(stamps.tolist(), wrench, strict=True)), regular.start_ns, regular.times)
    return Demonstration(regular.times, regular.positions, tuple(wanted or names), path, file_sha256(path),
                         wrench=wrench, notes=regular.notes)


def write_demonstration_csv(demo: Demonstration, path: Path) -> None:
    """Export joint positions as CSV (``t,<joint names>``), atomically; a recorded wrench follows the joints as
    `WRENCH_COLUMNS` [N, N m, world frame, torque about the TCP]."""
    if demo.wrench is None:
        write_joint_csv(Path(path), demo.joint_names, demo.times, demo.positions)
    else:
        write_joint_csv(Path(path), (*demo.joint_names, *WRENCH_COLUMNS), demo.times, np.column_stack([demo.positions, demo.wrench]))
