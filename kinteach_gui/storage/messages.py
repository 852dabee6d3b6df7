"""The ROS 2 message types KinTeach records, built and read with rosbags' type store (Humble)."""

from __future__ import annotations

import numpy as np
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)

JOINT_STATE = "sensor_msgs/msg/JointState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"

_T = TYPESTORE.types
_Header, _Time = _T["std_msgs/msg/Header"], _T["builtin_interfaces/msg/Time"]
_JointState, _PoseStamped, _WrenchStamped = _T[JOINT_STATE], _T[POSE_STAMPED], _T[WRENCH_STAMPED]
_Pose, _Point, _Quaternion = _T["geometry_msgs/msg/Pose"], _T["geometry_msgs/msg/Point"], _T["geometry_msgs/msg/Quaternion"]
_Wrench, _Vector3 = _T["geometry_msgs/msg/Wrench"], _T["geometry_msgs/msg/Vector3"]


def header(stamp_ns: int, frame_id: str = "") -> object:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return _Header(stamp=_Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def stamp_ns(message: object) -> int:
    """The header stamp of a stamped message [ns]."""
    stamp = message.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def joint_state(stamp: int, names: tuple[str, ...], q: np.ndarray, qd: np.ndarray, effort: np.ndarray) -> bytes:
    """CDR bytes of a JointState: positions [rad], velocities [rad/s], efforts [N m]."""
    # rosbags serialises arrays by reinterpreting their memory: they must be contiguous float64.
    message = _JointState(header=header(stamp), name=list(names), position=np.ascontiguousarray(q, dtype=np.float64),
                          velocity=np.ascontiguousarray(qd, dtype=np.float64), effort=np.ascontiguousarray(effort, dtype=np.float64))
    return TYPESTORE.serialize_cdr(message, JOINT_STATE)


def pose_stamped(stamp: int, pose: np.ndarray, frame_id: str = "base") -> bytes:
    """CDR bytes of a PoseStamped from (x, y, z [m], qw, qx, qy, qz)."""
    x, y, z, qw, qx, qy, qz = (float(v) for v in pose)
    message = _PoseStamped(header=header(stamp, frame_id),
                           pose=_Pose(position=_Point(x=x, y=y, z=z), orientation=_Quaternion(x=qx, y=qy, z=qz, w=qw)))
    return TYPESTORE.serialize_cdr(message, POSE_STAMPED)


def wrench_stamped(stamp: int, wrench: np.ndarray, frame_id: str = "tool0") -> bytes:
    """CDR bytes of a WrenchStamped from (fx, fy, fz [N], tx, ty, tz [N m])."""
    fx, fy, fz, tx, ty, tz = (float(v) for v in wrench)
    message = _WrenchStamped(header=header(stamp, frame_id),
                             wrench=_Wrench(force=_Vector3(x=fx, y=fy, z=fz), torque=_Vector3(x=tx, y=ty, z=tz)))
    return TYPESTORE.serialize_cdr(message, WRENCH_STAMPED)


def pose_vector(message: object) -> np.ndarray:
    """(7,) x, y, z, qw, qx, qy, qz of a PoseStamped."""
    p, o = message.pose.position, message.pose.orientation
    return np.array([p.x, p.y, p.z, o.w, o.x, o.y, o.z])


def wrench_vector(message: object) -> np.ndarray:
    """(6,) fx, fy, fz, tx, ty, tz of a WrenchStamped."""
    f, t = message.wrench.force, message.wrench.torque
    return np.array([f.x, f.y, f.z, t.x, t.y, t.z])


class _BlockLayout:
    """CDR bytes of many messages of one fixed layout at once (a recording's JointState, PoseStamped,
    WrenchStamped): a template serialised once by rosbags, with the byte offsets of its numbers.

    Messages of one recording differ only in their numbers, never in their layout (the joint
    names and frame ids are fixed), so a block of M messages is the template repeated M times
    with the stamps and values written column-wise: microseconds per message instead of the
    ~10 µs each that building and serialising message objects costs.
    """

    _SEC, _NANOSEC = 0x5EC5EC5E, 0x0A5EC0DE

    def __init__(self, build, n_values: int) -> None:
        sentinels = (np.arange(n_values) + 1.0) * 1.2345678901234567e-123
        template = bytearray(build(self._SEC * 1_000_000_000 + self._NANOSEC, sentinels))
        self.template = np.frombuffer(bytes(template), dtype=np.uint8)
        self.stamp_at = self._find(template, np.array([self._SEC, self._NANOSEC], dtype="<u4").tobytes())
        self.values_at = [self._find(template, np.array([v], dtype="<f8").tobytes()) for v in sentinels]

    @staticmethod
    def _find(template: bytearray, needle: bytes) -> int:
        at = template.find(needle)
        if at < 0 or template.find(needle, at + 1) >= 0:
            raise AssertionError("a message template's field is not unique")
        return at

    def encode(self, stamps_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
        """(M, L) uint8: row i is the CDR message of ``stamps_ns[i]`` [ns] and ``values[i]`` (n_values,)."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        out = np.tile(self.template, (len(stamps), 1))
        sec, nanosec = np.divmod(stamps, 1_000_000_000)
        out[:, self.stamp_at:self.stamp_at + 8] = np.column_stack([sec, nanosec]).astype("<u4").view(np.uint8)
        packed = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(len(stamps), -1, 8)
        for k, at in enumerate(self.values_at):
            out[:, at:at + 8] = packed[:, k]
        return out


class RecordingEncoder:
    """Encodes blocks of recorded cycles as the three messages KinTeach records."""

    def __init__(self, joint_names: tuple[str, ...]) -> None:
        n = len(joint_names)
        self.joints = _BlockLayout(lambda stamp, v: joint_state(stamp, joint_names, v[:n], v[n:2 * n], v[2 * n:]), 3 * n)
        self.pose = _BlockLayout(pose_stamped, 7)
        self.wrench = _BlockLayout(wrench_stamped, 6)
