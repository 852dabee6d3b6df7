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
