"""Refining a motion by pushing: the path a refinement holds, and the new motion version it yields.

A refinement holds a motion's own plan (its own start, goal and duration), certified as a
compliant path. What the run learned, a correction c(u) of the TCP path over the progress u
and optionally speed samples, becomes a new version of the motion: the corrected TCP path
(joints by IK for a joint formulation, seeded where the plan starts, so the taught posture is
kept) is fitted by the motion's own formulation and hyperparameters, and the speed samples
become its `SpeedProfile` (motion parameter ``speed_profile``), which planning applies.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.core.transforms import matrices_to_poses, poses_to_matrices
from kinteach_gui.motion.quaternions import continuous
from kinteach_gui.motion.refinement import SpeedProfile, progress_features
from kinteach_gui.robot.kinematics import IKSolver, tcp_poses
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene
from kinteach_gui.storage.motion_file import MotionFile
from kinteach_gui.teaching.planning import PlanRequest, plan_timed
from kinteach_gui.teaching.primitives import motion_from_primitive, primitive_from_motion

#: Bases of a speed profile: 1 % of the path each, so a change of speed takes hold within a few per cent of it.
SPEED_BASES = 100
#: Formulations a refinement can write a new version of.
REFINABLE = ("joint", "reversible", "cartesian", "rosdmp")


@dataclasses.dataclass(frozen=True, eq=False)
class RefinedPath:
    """A refinement's result on the path it held.

    Attributes
    ----------
    times : (N,) array [s]
        The held plan's times.
    poses : (N, 7) array
        The refined TCP path (world; x, y, z [m], qw, qx, qy, qz).
    joints : (N, n_joints) array [rad]
        The same path in joints (IK from the plan's start).
    change : (N,) array [m]
        How far each sample moved from the held path.
    """

    times: np.ndarray
    poses: np.ndarray
    joints: np.ndarray
    change: np.ndarray


def path_for_refinement(motion: MotionFile, model: RobotModel, scene: Scene) -> JointPlan:
    """The plan a refinement of ``motion`` holds: its own start, goal and duration."""
    if motion.formulation not in REFINABLE:
        raise InputError(f"a {motion.formulation} motion cannot be refined; refinable: {', '.join(REFINABLE)}")
    if motion.robot is not None and motion.robot != model.id:
        raise InputError(f"motion {motion.name!r} was learned for the {motion.robot}, not the {model.id}")
    return plan_timed(motion, PlanRequest(speed_profile=False), model, scene).plan


def held_tcp_path(plan: JointPlan, model: RobotModel, scene: Scene) -> np.ndarray:
    """The TCP poses (N, 7) of ``plan`` (world; quaternions continuous)."""
    poses = matrices_to_poses(tcp_poses(model, plan.in_order(model.joint_names).positions, scene.flange_T_tcp,
                                        scene.world_T_base))
    poses[:, 3:] = continuous(poses[:, 3:])
    return poses


def correction_along(plan: JointPlan, weights: np.ndarray, tube_limit: float | None = None) -> np.ndarray:
    """The correction c(u) (N, 3) [m] of ``weights`` (3, n_bases) at the plan's samples, clipped to
    ``tube_limit`` [m] as the refinement run clipped it."""
    times = plan.times
    u = (times - times[0]) / (times[-1] - times[0])
    correction = progress_features(u, weights.shape[1]) @ np.asarray(weights, dtype=float).T
    if tube_limit is not None:
        size = np.linalg.norm(correction, axis=1)
        over = size > tube_limit
        correction[over] *= (tube_limit / size[over])[:, None]
    return correction


def refined_path(plan: JointPlan, weights: np.ndarray, model: RobotModel, scene: Scene,
                 tube_limit: float | None = None) -> RefinedPath:
    """``plan``'s TCP path moved by the correction of ``weights``; joints by IK from the plan's start."""
    plan = plan.in_order(model.joint_names)
    poses = held_tcp_path(plan, model, scene)
    change = correction_along(plan, weights, tube_limit)
    poses[:, :3] += change
    ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
    joints = ik.cartesian_to_joint_path(poses_to_matrices(poses), plan.positions[0])
    return RefinedPath(plan.times - plan.times[0], poses, joints, np.linalg.norm(change, axis=1))


def refined_motion(parent: MotionFile, path: RefinedPath, model: RobotModel, speed_samples: np.ndarray | None = None,
                   passes: int = 0) -> MotionFile:
    """A new version of ``parent`` that follows ``path`` (and the speed profile of ``speed_samples`` (M, 2):
    progress, ν), with the same formulation and hyperparameters; its ``parent_version`` names ``parent``."""
    primitive = primitive_from_motion(parent)
    if parent.formulation == "cartesian":
        primitive.imitate(path.times, path.poses)
        names, start_joints = parent.joint_names, path.joints[0]
    else:
        if tuple(parent.joint_names) != tuple(model.joint_names):
            raise InputError(f"motion {parent.name!r} has the joints {', '.join(parent.joint_names)}, not the "
                             f"{model.id}'s")
        primitive.imitate(path.times, path.joints)
        names, start_joints = parent.joint_names, None
    notes = (f"refined from v{parent.version:03d} by pushing: {passes} pass{'es' if passes != 1 else ''}, "
             f"the path moved up to {float(path.change.max()) * 1000:.1f} mm")
    motion = motion_from_primitive(primitive, parent.name, names, parent.robot or model.id,
                                   source_path=parent.source_path, source_sha256=parent.source_sha256, notes=notes,
                                   start_joints=start_joints)
    parameters = dict(motion.parameters)
    profile = parent.parameters.get("speed_profile")
    if speed_samples is not None and len(speed_samples):
        profile = SpeedProfile(len(profile) if profile else SPEED_BASES).fit(speed_samples[:, 0], speed_samples[:, 1]).weights_
        notes += f"; speed taught along the path ({float(np.min(profile)):.2f}× to {float(np.max(profile)):.2f}×)"
    if profile is not None:
        parameters["speed_profile"] = [float(v) for v in profile]
    return dataclasses.replace(motion, parameters=parameters, notes=notes, version=parent.version + 1,
                               parent_version=parent.version)
