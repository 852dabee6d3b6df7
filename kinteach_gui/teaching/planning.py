"""Turn a motion into a joint plan for a new start, goal and duration (IK for Cartesian motions)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import JointPlan, check_sample_count
from kinteach_gui.core.transforms import poses_to_matrices
from kinteach_gui.robot.kinematics import IKSolver
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene
from kinteach_gui.storage.motion_file import MotionFile
from kinteach_gui.teaching.primitives import primitive_from_motion

#: A plan runs on past τ (up to this many τ) until it has settled at the goal.
SETTLE_FACTOR = 2.0
#: Plan periods and durations a request may ask for [s].
MIN_DT, MAX_DT, MAX_TAU = 1e-4, 1.0, 3600.0
SETTLED_RAD = 2e-3  # joint formulations (≈ 1 mm at half a metre)
SETTLED_M = 1e-3  # Cartesian formulation, TCP position


@dataclass(frozen=True, eq=False)
class PlanRequest:
    """What to plan.

    Attributes
    ----------
    start, goal : arrays or None
        Joint positions (n_joints,) [rad] for joint formulations; TCP poses (7,) (x, y, z [m],
        qw, qx, qy, qz) for the Cartesian one. None keeps the motion's own.
    tau : float or None
        Duration [s]; None keeps the demonstration's.
    dt : float or None
        Sample period [s]; None keeps the demonstration's.
    reverse : bool
        Run the motion backwards along the same path (to retract).
    """

    start: np.ndarray | None = None
    goal: np.ndarray | None = None
    tau: float | None = None
    dt: float | None = None
    reverse: bool = False


def plan_motion(motion: MotionFile, request: PlanRequest, model: RobotModel | None = None, scene: Scene | None = None,
                q_seed: np.ndarray | None = None) -> JointPlan:
    """The joint plan of ``motion`` for ``request``.

    ``model``/``scene`` are needed for Cartesian motions (IK from ``q_seed``, default the
    robot's home); ``InputError`` names what is wrong with the request.
    """
    if request.dt is not None and not (math.isfinite(request.dt) and MIN_DT <= request.dt <= MAX_DT):
        raise InputError(f"dt must be a number of seconds from {MIN_DT:g} to {MAX_DT:g}, got {request.dt}")
    if request.tau is not None and not (math.isfinite(request.tau) and 0 < request.tau <= MAX_TAU):
        raise InputError(f"tau must be a positive number of seconds up to {MAX_TAU:g}, got {request.tau}")
    primitive = primitive_from_motion(motion)
    if motion.formulation == "cartesian":
        if model is None or scene is None:
            raise InputError("a Cartesian motion is planned to joints by IK: choose the robot and the scene")
        primitive.configure(start=request.start, goal=request.goal, tau=request.tau)
        check_sample_count(SETTLE_FACTOR * primitive.dmp.tau, request.dt or primitive.dmp.period_, "the plan")
        times, poses, _ = primitive.open_loop(request.dt, duration=SETTLE_FACTOR * primitive.dmp.tau)
        end = _settled(times, poses[:, :3], poses[-1, :3] if request.goal is None else request.goal[:3],
                       primitive.dmp.tau, SETTLED_M)
        times, poses = times[:end], poses[:end]
        ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
        first = ik.solve(poses_to_matrices(poses[:1])[0], model.home if q_seed is None else q_seed)
        if not first.success:
            raise InputError(f"the start pose {np.round(poses[0], 4).tolist()} is out of the {model.id}'s reach")
        plan = JointPlan(times - times[0], ik.cartesian_to_joint_path(poses_to_matrices(poses), first.q), model.joint_names)
    else:
        dmp = primitive.forward if motion.formulation == "reversible" else primitive
        dmp.configure(start=request.start, goal=request.goal, tau=request.tau)
        dt = request.dt if request.dt is not None else dmp.period_
        check_sample_count(SETTLE_FACTOR * dmp.tau, dt, "the plan")
        if motion.formulation == "rosdmp":  # its own end rule (goal_thresh), as the ROS server plans
            times, values = dmp.open_loop(dt)
        else:
            times, values = dmp.open_loop(dt, duration=SETTLE_FACTOR * dmp.tau)
            end = _settled(times, values, dmp.goal, dmp.tau, SETTLED_RAD)
            times, values = times[:end], values[:end]
        plan = JointPlan(times - times[0], values, motion.joint_names)
    if request.reverse:
        plan = JointPlan(plan.times, plan.positions[::-1], plan.joint_names)
    return plan


def _settled(times: np.ndarray, values: np.ndarray, goal: np.ndarray, tau: float, tolerance: float) -> int:
    """Samples to keep: up to τ, then on until every value is within ``tolerance`` of the goal.

    At t = τ a DMP's phase has decayed to 1 % but its spring is still closing the last few
    percent of the way: a plan cut there would stop short of the goal the user asked for.
    """
    at_tau = int(np.searchsorted(times, times[0] + tau - 1e-9))
    close = np.max(np.abs(values - goal), axis=1) <= tolerance
    after = np.flatnonzero(close[at_tau:])
    return len(times) if after.size == 0 else at_tau + int(after[0]) + 1


def joints_for_pose(model: RobotModel, scene: Scene, pose: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
    """Joint positions (n_joints,) [rad] putting the TCP at ``pose`` (7,), solved from ``q_seed``."""
    ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
    result = ik.solve(poses_to_matrices(np.asarray(pose, dtype=float)[None])[0], q_seed)
    if not result.success:
        raise InputError(f"the pose {np.round(pose, 4).tolist()} is out of the {model.id}'s reach "
                         f"(closest {result.position_error_m * 1000:.1f} mm away)")
    return result.q
