"""Bench group ``storage``.

* ``write_60s_500hz_s``: a 60 s, 500 Hz demonstration (joint states, TCP pose, wrench: 90,000
  messages) through `RecordingWriter` in blocks of 25 cycles as the engine's recorder hands
  them over (crash-safe commits every 0.25 s), against rosbags' plain `Writer` serialising and
  writing the same messages in one transaction.
* ``read_100000_messages_s``: `load_demonstration` of a 100,000-message joint-state bag
  (name mapping, checks), against iterating and deserialising it with rosbags' AnyReader.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from kinteach_gui.bench.results import BenchResult, best_seconds
from kinteach_gui.engine.recorder import BLOCK
from kinteach_gui.storage import messages
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter

JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")


def _signals(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) * 2_000_000
    q = np.sin(np.outer(np.arange(n) * 0.002, np.arange(1, 7)))
    pose = np.column_stack([q[:, :3] * 0.1, np.ones(n), np.zeros((n, 3))])
    wrench = np.cos(np.outer(np.arange(n) * 0.002, np.arange(1, 7)))
    return t, q, pose, wrench


def _ours(folder: Path, n: int) -> None:
    t, q, pose, wrench = _signals(n)
    with RecordingWriter(folder, RecordingInfo("ur5", JOINTS, 500.0)) as writer:
        for i in range(0, n, BLOCK):
            part = slice(i, i + BLOCK)
            writer.write_block(t[part], q[part], q[part], pose[part], wrench[part], q[part])


def _plain(folder: Path, n: int) -> None:
    t, q, pose, wrench = _signals(n)
    with Writer(folder, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        js = writer.add_connection("/joint_states", messages.JOINT_STATE, typestore=messages.TYPESTORE)
        ps = writer.add_connection("/tcp_pose", messages.POSE_STAMPED, typestore=messages.TYPESTORE)
        ws = writer.add_connection("/tcp_wrench", messages.WRENCH_STAMPED, typestore=messages.TYPESTORE)
        for i in range(n):
            stamp = int(t[i])
            writer.write(js, stamp, messages.joint_state(stamp, JOINTS, q[i], q[i], q[i]))
            writer.write(ps, stamp, messages.pose_stamped(stamp, pose[i]))
            writer.write(ws, stamp, messages.wrench_stamped(stamp, wrench[i]))


def run(repeat: int, quick: bool = False) -> Iterator[BenchResult]:
    seconds = 6 if quick else 60
    n = seconds * 500
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        runs = iter(range(10 * repeat))  # every run writes a new bag
        ours = best_seconds(lambda: _ours(root / f"ours{next(runs)}", n), repeat)
        plain = best_seconds(lambda: _plain(root / f"plain{next(runs)}", n), repeat)
        yield BenchResult(f"write_{seconds}s_500hz_s", ours, "s", "rosbags_plain_writer", plain,
                          {"messages": 3 * n, "realtime_margin": round(seconds / ours, 1), "repeat": repeat, "statistic": "best of repeat"})

        count = 10_000 if quick else 100_000
        bag = root / "read"
        t, q, _pose, _wrench = _signals(count)
        with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
            js = writer.add_connection("/joint_states", messages.JOINT_STATE, typestore=messages.TYPESTORE)
            for i in range(count):
                writer.write(js, int(t[i]), messages.joint_state(int(t[i]), JOINTS[::-1], q[i], q[i], q[i]))

        def baseline() -> None:
            with AnyReader([bag], default_typestore=messages.TYPESTORE) as reader:
                for connection, _stamp, raw in reader.messages():
                    reader.deserialize(raw, connection.msgtype)

        value = best_seconds(lambda: load_demonstration(bag, JOINTS), repeat)
        base = best_seconds(baseline, repeat)
        yield BenchResult(f"read_{count}_messages_s", value, "s", "rosbags_anyreader_deserialize", base,
                          {"messages": count, "repeat": repeat, "statistic": "best of repeat"})
