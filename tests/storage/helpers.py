"""Bags written the way other tools write them, for the storage tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from kinteach_gui.storage import messages

UR = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
ALPHABETICAL = tuple(sorted(UR))


def trajectory(n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] at 125 Hz and positions (n, 6) in UR kinematic order."""
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 8_000_000
    q = np.column_stack([np.sin(np.arange(n) * 0.01 * (j + 1)) + j for j in range(6)])
    return stamps, q


def write_ros2_bag(path: Path, stamps, q, names=ALPHABETICAL, plugin=StoragePlugin.MCAP, topic="/joint_states",
                   header_stamps=None) -> Path:
    """A bag as another tool writes it; ``header_stamps`` (default: ``stamps``) go into the messages."""
    order = [UR.index(n) for n in names]
    headers = stamps if header_stamps is None else header_stamps
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        c = writer.add_connection(topic, messages.JOINT_STATE, typestore=messages.TYPESTORE)
        for stamp, header, row in zip(stamps, headers, q, strict=True):
            writer.write(c, int(stamp), messages.joint_state(int(header), names, row[order], np.zeros(len(names)), np.zeros(len(names))))
    return path


def write_ros1_bag(path: Path, stamps, q, names=ALPHABETICAL) -> Path:
    store = get_typestore(Stores.ROS1_NOETIC)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    order = [UR.index(n) for n in names]
    with Ros1Writer(path) as writer:
        c = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for i, (stamp, row) in enumerate(zip(stamps, q, strict=True)):
            sec, nsec = divmod(int(stamp), 1_000_000_000)
            msg = JointState(header=Header(seq=i, stamp=Time(sec=sec, nanosec=nsec), frame_id=""), name=list(names),
                             position=row[order].astype(float), velocity=np.zeros(0), effort=np.zeros(0))
            writer.write(c, int(stamp), store.serialize_ros1(msg, "sensor_msgs/msg/JointState"))
    return path
