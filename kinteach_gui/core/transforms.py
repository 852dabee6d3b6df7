"""Rigid transforms as numpy arrays: rotation matrices (..., 3, 3), homogeneous poses (..., 4, 4).

Names follow frames: ``world_T_tool`` maps tool coordinates to world coordinates.
"""

from __future__ import annotations

import numpy as np


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation from roll-pitch-yaw (URDF convention, R = Rz(yaw) Ry(pitch) Rx(roll)); rpy (..., 3) [rad]."""
    rpy = np.asarray(rpy, dtype=float)
    cr, sr = np.cos(rpy[..., 0]), np.sin(rpy[..., 0])
    cp, sp = np.cos(rpy[..., 1]), np.sin(rpy[..., 1])
    cy, sy = np.cos(rpy[..., 2]), np.sin(rpy[..., 2])
    out = np.empty(rpy.shape[:-1] + (3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def pose(rotation: np.ndarray | None = None, translation: np.ndarray | None = None) -> np.ndarray:
    """A (4, 4) homogeneous transform."""
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    if translation is not None:
        out[:3, 3] = translation
    return out


def pose_from_xyz_rpy(xyz, rpy) -> np.ndarray:
    """(4, 4) pose from a position [m] and roll-pitch-yaw [rad]."""
    return pose(rpy_to_matrix(np.asarray(rpy, dtype=float)), np.asarray(xyz, dtype=float))


def matrix_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) with w ≥ 0 from rotations (..., 3, 3)."""
    r = np.asarray(rotation, dtype=float)
    flat = r.reshape(-1, 3, 3)
    q = np.empty((flat.shape[0], 4))
    for i, m in enumerate(flat):
        trace = m[0, 0] + m[1, 1] + m[2, 2]
        if trace > 0:
            s = 2.0 * np.sqrt(trace + 1.0)
            q[i] = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
        elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
            s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            q[i] = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
        elif m[1, 1] > m[2, 2]:
            s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            q[i] = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
        else:
            s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            q[i] = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    q[q[:, 0] < 0] *= -1.0
    return q.reshape(r.shape[:-2] + (4,))


def quaternion_to_matrix(quaternion: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) from quaternions (w, x, y, z) (..., 4); normalised first."""
    q = np.asarray(quaternion, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def poses_to_matrices(poses: np.ndarray) -> np.ndarray:
    """(N, 7) poses (x, y, z [m], qw, qx, qy, qz) → (N, 4, 4) transforms."""
    poses = np.asarray(poses, dtype=float)
    out = np.zeros((len(poses), 4, 4))
    out[:, :3, :3] = quaternion_to_matrix(poses[:, 3:7])
    out[:, :3, 3] = poses[:, :3]
    out[:, 3, 3] = 1.0
    return out


def matrices_to_poses(transforms: np.ndarray) -> np.ndarray:
    """(N, 4, 4) transforms → (N, 7) poses (x, y, z, qw, qx, qy, qz)."""
    transforms = np.asarray(transforms, dtype=float)
    return np.column_stack([transforms[:, :3, 3], matrix_to_quaternion(transforms[:, :3, :3])])


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle) [rad] of rotations (..., 3, 3).

    Near 180° the antisymmetric part that gives the axis vanishes (it is 2 sin θ), and the rotation vector taken
    from it was off by up to 0.5° (a tool pointing down from a base is such a rotation); there the axis comes from
    the rotation's quaternion instead.
    """
    r = np.asarray(rotation, dtype=float)
    cos = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    vee = np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], axis=-1)
    sin = np.sin(angle)
    small = sin < 1e-9
    scale = np.where(small, 0.5, angle / (2.0 * np.where(small, 1.0, sin)))
    out = vee * scale[..., None]
    near_pi = angle > 3.0
    if np.any(near_pi):
        q = matrix_to_quaternion(r[near_pi] if r.ndim > 2 else r[None])
        norm = np.linalg.norm(q[:, 1:], axis=1, keepdims=True)
        exact = q[:, 1:] * (2.0 * np.arctan2(norm, q[:, :1]) / np.maximum(norm, 1e-300))
        if r.ndim > 2:
            out[near_pi] = exact
        else:
            out = exact[0]
    return out


def rotation_exp(vector: np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) of a rotation vector (3,) [rad] (Rodrigues): the inverse of `rotation_log`."""
    angle = float(np.linalg.norm(vector))
    if angle < 1e-12:
        return np.eye(3)
    k = vector / angle
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * cross + (1.0 - np.cos(angle)) * cross @ cross


def to_ur_pose(transform: np.ndarray) -> np.ndarray:
    """A (4, 4) transform as a UR pose (6,): x, y, z [m], rx, ry, rz [rad] (a rotation vector)."""
    return np.concatenate([transform[:3, 3], rotation_log(transform[:3, :3])])


def from_ur_pose(ur_pose) -> np.ndarray:
    """The (4, 4) transform of a UR pose (6,): x, y, z [m], rx, ry, rz [rad]."""
    values = np.asarray(ur_pose, dtype=float)
    return pose(rotation_exp(values[3:]), values[:3])
