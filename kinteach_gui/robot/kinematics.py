"""Forward kinematics of whole trajectories at once, Jacobians and damped-least-squares IK.

Trajectory FK is plain numpy over all samples (one pass per joint), which is what makes
validating 10,000 samples cheap; single-configuration work (IK) uses Pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kinteach_gui.core.errors import InputError, ValidationFailed
from kinteach_gui.core.transforms import rotation_log
from kinteach_gui.robot.model import RobotModel


def _as_trajectory(model: RobotModel, q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    q2 = q[None, :] if q.ndim == 1 else q
    if q2.ndim != 2 or q2.shape[1] != model.dof:
        raise InputError(f"expected joint positions of shape (N, {model.dof}) for {model.id}, got {q.shape}")
    return q2


def joint_frames(model: RobotModel, q: np.ndarray, world_T_base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World rotations and positions of every joint frame, samples last (the fast layout).

    Each 3×3 product is done as 27 vector operations over all N samples, which is an order
    of magnitude faster than numpy's stacked matmul for small matrices.

    Returns
    -------
    rotation : (n_joints, 3, 3, N) array
    position : (n_joints, 3, N) array [m]
    """
    q = _as_trajectory(model, q)
    n_samples = len(q)
    base = np.eye(4) if world_T_base is None else np.asarray(world_T_base, dtype=float)
    rotation = np.empty((model.dof, 3, 3, n_samples))
    position = np.empty((model.dof, 3, n_samples))
    for j in range(model.dof):
        parent = model.parents[j]
        placement = model.joint_placements[j]
        local = _local_rotation(placement[:3, :3], model.axes[j], q[:, j])  # (3, 3, N)
        if parent < 0:
            rotation[j] = np.einsum("ab,bcn->acn", base[:3, :3], local)
            position[j] = (base[:3, :3] @ placement[:3, 3] + base[:3, 3])[:, None]
        else:
            parent_r = rotation[parent]
            for a in range(3):
                for c in range(3):
                    rotation[j, a, c] = parent_r[a, 0] * local[0, c] + parent_r[a, 1] * local[1, c] + parent_r[a, 2] * local[2, c]
            offset = placement[:3, 3]
            position[j] = position[parent] + parent_r[:, 0] * offset[0] + parent_r[:, 1] * offset[1] + parent_r[:, 2] * offset[2]
    return rotation, position


def _local_rotation(fixed: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """fixed (3, 3) @ Rot(axis, angle) for all angles (N,): returns (3, 3, N)."""
    c, s = np.cos(angle), np.sin(angle)
    rot = np.empty((3, 3, len(angle)))
    x, y, z = axis
    one_c = 1.0 - c
    rot[0, 0] = c + x * x * one_c
    rot[0, 1] = x * y * one_c - z * s
    rot[0, 2] = x * z * one_c + y * s
    rot[1, 0] = y * x * one_c + z * s
    rot[1, 1] = c + y * y * one_c
    rot[1, 2] = y * z * one_c - x * s
    rot[2, 0] = z * x * one_c - y * s
    rot[2, 1] = z * y * one_c + x * s
    rot[2, 2] = c + z * z * one_c
    return np.einsum("ab,bcn->acn", fixed, rot)


def joint_poses(model: RobotModel, q: np.ndarray, world_T_base: np.ndarray | None = None) -> np.ndarray:
    """World poses of every joint frame along a trajectory.

    Parameters
    ----------
    q : (N, n_joints) or (n_joints,) array [rad]
    world_T_base : (4, 4) array, optional
        Where the robot's base stands; identity by default.

    Returns
    -------
    world_T_joint : (N, n_joints, 4, 4) array
    """
    rotation, position = joint_frames(model, q, world_T_base)
    n_samples = rotation.shape[-1]
    out = np.zeros((n_samples, model.dof, 4, 4))
    out[:, :, :3, :3] = rotation.transpose(3, 0, 1, 2)
    out[:, :, :3, 3] = position.transpose(2, 0, 1)
    out[:, :, 3, 3] = 1.0
    return out


def attach(world_T_joint: np.ndarray, joint: int, joint_T_frame: np.ndarray, world_T_base: np.ndarray | None = None) -> np.ndarray:
    """Poses (N, 4, 4) of a frame fixed to ``joint`` (-1: the base) given `joint_poses` output."""
    if joint < 0:
        base = np.eye(4) if world_T_base is None else world_T_base
        return np.broadcast_to(base @ joint_T_frame, (len(world_T_joint), 4, 4)).copy()
    return world_T_joint[:, joint] @ joint_T_frame


def flange_poses(model: RobotModel, q: np.ndarray, world_T_base: np.ndarray | None = None) -> np.ndarray:
    """world_T_flange (N, 4, 4) along a trajectory q (N, n_joints) [rad]."""
    return attach(joint_poses(model, q, world_T_base), model.flange_joint, model.joint_T_flange)


def tcp_poses(
    model: RobotModel, q: np.ndarray, flange_T_tcp: np.ndarray, world_T_base: np.ndarray | None = None
) -> np.ndarray:
    """world_T_tcp (N, 4, 4) for a tool whose tool centre point is ``flange_T_tcp`` (4, 4)."""
    return flange_poses(model, q, world_T_base) @ flange_T_tcp


def body_poses(model: RobotModel, q: np.ndarray, world_T_base: np.ndarray | None = None) -> np.ndarray:
    """world_T_body (N, n_bodies, 4, 4) of every collision body, e.g. to draw the robot."""
    joints = joint_poses(model, q, world_T_base)
    return np.stack([attach(joints, b.joint, b.joint_T_body, world_T_base) for b in model.bodies], axis=1)


def jacobian(
    model: RobotModel, q: np.ndarray, flange_T_tcp: np.ndarray | None = None, world_T_base: np.ndarray | None = None
) -> np.ndarray:
    """Geometric Jacobian (6, n_joints) of the TCP: rows (v_x, v_y, v_z, ω_x, ω_y, ω_z) in world axes.

    ``v`` is the velocity of the TCP point [m/s per rad/s], ``ω`` the angular velocity.
    """
    q = np.asarray(q, dtype=float)
    tcp = np.eye(4) if flange_T_tcp is None else flange_T_tcp
    joints = joint_poses(model, q, world_T_base)[0]
    point = (attach(joints[None], model.flange_joint, model.joint_T_flange) @ tcp)[0, :3, 3]
    out = np.zeros((6, model.dof))
    ancestors = _ancestors(model, model.flange_joint)
    for j in ancestors:
        axis = joints[j, :3, :3] @ model.axes[j]
        out[:3, j] = np.cross(axis, point - joints[j, :3, 3])
        out[3:, j] = axis
    return out


def _ancestors(model: RobotModel, joint: int) -> list[int]:
    chain = []
    while joint >= 0:
        chain.append(joint)
        joint = model.parents[joint]
    return chain[::-1]


def pose_error(world_T_current: np.ndarray, world_T_target: np.ndarray) -> np.ndarray:
    """(6,) error (position [m], rotation vector [rad]) from current to target, in world axes."""
    position = world_T_target[:3, 3] - world_T_current[:3, 3]
    rotation = rotation_log(world_T_target[:3, :3] @ world_T_current[:3, :3].T)
    return np.concatenate([position, rotation])


class PoseUnreachable(ValidationFailed):
    """A pose of a Cartesian path that IK cannot reach; ``index`` is its sample."""

    def __init__(self, message: str, index: int) -> None:
        super().__init__(message)
        self.index = index


#: When a pose counts as reached.
REACH_POSITION_TOLERANCE_M, REACH_ROTATION_TOLERANCE_RAD = 1e-5, 1e-4
#: How exactly a Cartesian path's samples are solved (see `IKSolver.cartesian_to_joint_path`).
PATH_POSITION_TOLERANCE_M = 1e-10
PATH_ROTATION_TOLERANCE_RAD = 1e-9


@dataclass(frozen=True, slots=True)
class IKResult:
    """Outcome of `solve_ik`: ``q`` (n_joints,) [rad] and the residual errors."""

    q: np.ndarray
    success: bool
    position_error_m: float
    rotation_error_rad: float
    iterations: int


class IKSolver:
    """Damped-least-squares IK on Pinocchio with joint limits and warm start.

    Parameters
    ----------
    flange_T_tcp : (4, 4) array
        Tool centre point on the flange.
    world_T_base : (4, 4) array
        Where the robot stands.
    """

    def __init__(self, model: RobotModel, flange_T_tcp: np.ndarray | None = None, world_T_base: np.ndarray | None = None):
        self.model = model
        self._data = model.pin_model.createData()
        self._frame = model.pin_model.getFrameId(model.choice.flange_frame)
        self._tcp = np.eye(4) if flange_T_tcp is None else np.asarray(flange_T_tcp, dtype=float)
        self._base = np.eye(4) if world_T_base is None else np.asarray(world_T_base, dtype=float)

    def tcp_pose(self, q: np.ndarray) -> np.ndarray:
        """world_T_tcp (4, 4) at one configuration q (n_joints,) [rad]."""
        pin.framesForwardKinematics(self.model.pin_model, self._data, q)
        return self._base @ self._data.oMf[self._frame].homogeneous @ self._tcp

    def _tcp_jacobian(self, q: np.ndarray, world_T_tcp: np.ndarray) -> np.ndarray:
        j = pin.computeFrameJacobian(self.model.pin_model, self._data, q, self._frame, pin.LOCAL_WORLD_ALIGNED)
        r = self._base[:3, :3]
        linear, angular = r @ j[:3], r @ j[3:]
        lever = world_T_tcp[:3, 3] - (self._base @ self._data.oMf[self._frame].homogeneous)[:3, 3]
        linear = linear - np.cross(lever, angular.T).T  # v_tcp = v_flange + ω × lever
        return np.vstack([linear, angular])

    def solve(
        self,
        world_T_target: np.ndarray,
        q_seed: np.ndarray,
        *,
        position_tolerance: float = REACH_POSITION_TOLERANCE_M,
        rotation_tolerance: float = REACH_ROTATION_TOLERANCE_RAD,
        max_iterations: int = 200,
        damping: float = 1e-3,
        max_step: float = 0.2,
    ) -> IKResult:
        """Joint positions reaching ``world_T_target`` (4, 4), starting from ``q_seed`` (n_joints,) [rad]."""
        model = self.model
        q = np.clip(np.asarray(q_seed, dtype=float).copy(), model.lower, model.upper)
        for iteration in range(1, max_iterations + 1):
            current = self.tcp_pose(q)
            error = pose_error(current, world_T_target)
            position_error, rotation_error = float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))
            if position_error < position_tolerance and rotation_error < rotation_tolerance:
                return IKResult(q, True, position_error, rotation_error, iteration)
            jac = self._tcp_jacobian(q, current)
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(6), error)
            largest = np.max(np.abs(step))
            if largest > max_step:
                step *= max_step / largest
            q = np.clip(q + step, model.lower, model.upper)
        current = self.tcp_pose(q)
        error = pose_error(current, world_T_target)
        return IKResult(q, False, float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:])), max_iterations)

    def reach(self, world_T_tcp: np.ndarray, q_seed: np.ndarray, first_only: bool = False) -> np.ndarray:
        """How far [m] each TCP pose (N, 4, 4) is from the arm's reach along a path, (N,); 0 where reached.

        Each pose is solved from the previous answer, reached or not (the closest posture IK
        found), so an out-of-reach stretch is followed to where the path comes back in reach.
        Rotation errors count at 0.1 m per radian. ``first_only``: stop at the first pose out of
        reach (the rest stay 0).
        """
        previous = np.asarray(q_seed, dtype=float)
        out = np.zeros(len(world_T_tcp))
        for index, target in enumerate(np.asarray(world_T_tcp, dtype=float)):
            result = self.solve(target, previous, max_iterations=30)
            if not result.success:
                out[index] = max(result.position_error_m, 0.1 * result.rotation_error_rad)
                if first_only:
                    break
            previous = result.q
        return out

    def cartesian_to_joint_path(
        self, world_T_tcp: np.ndarray, q_seed: np.ndarray, max_joint_step: float = 0.25
    ) -> np.ndarray:
        """Joint path (N, n_joints) [rad] through the TCP poses (N, 4, 4), each solved from the previous.

        Raises `ValidationFailed` naming the first sample that is unreachable, or where the
        solution jumps by more than ``max_joint_step`` [rad] on a joint (a configuration flip).
        """
        poses = np.asarray(world_T_tcp, dtype=float)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) == 0:
            raise InputError(f"expected TCP poses of shape (N, 4, 4), got {poses.shape}")
        out = np.empty((len(poses), self.model.dof))
        previous = np.asarray(q_seed, dtype=float)
        for index, target in enumerate(poses):
            # Solved far past the reach tolerance: each sample's leftover error is a joint offset
            # that differs from its neighbour's, and divided by dt² it is acceleration (1e-4 rad
            # at 2 ms: 25 rad/s², which no slower timing removes). From the previous sample a
            # few more iterations get it to rounding.
            result = self.solve(target, previous, position_tolerance=PATH_POSITION_TOLERANCE_M,
                                rotation_tolerance=PATH_ROTATION_TOLERANCE_RAD, max_iterations=100)
            if (not result.success and result.position_error_m < REACH_POSITION_TOLERANCE_M
                    and result.rotation_error_rad < REACH_ROTATION_TOLERANCE_RAD):
                result = IKResult(result.q, True, result.position_error_m, result.rotation_error_rad, result.iterations)
            if not result.success:
                raise PoseUnreachable(
                    f"pose {index} (x, y, z = {np.round(target[:3, 3], 4).tolist()} m) is unreachable: "
                    f"closest {result.position_error_m * 1000:.1f} mm / {np.degrees(result.rotation_error_rad):.1f}° away",
                    index)
            jump = np.abs(result.q - previous)
            if index > 0 and np.max(jump) > max_joint_step:
                joint = int(np.argmax(jump))
                raise ValidationFailed(
                    f"configuration flip at pose {index}: {self.model.joint_names[joint]} jumps by "
                    f"{np.degrees(jump[joint]):.1f}° (more than {np.degrees(max_joint_step):.1f}° between poses); "
                    "sample the path more finely or move it away from the singularity"
                )
            out[index] = previous = result.q
        return out
