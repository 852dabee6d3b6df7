"""Turn a motion into a joint plan for a new start, goal and duration (IK for Cartesian motions)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import JointPlan, check_sample_count
from kinteach_gui.core.transforms import poses_to_matrices
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.robot.kinematics import IKSolver
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene
from kinteach_gui.storage.motion_file import MotionFile
from kinteach_gui.teaching.primitives import primitive_from_motion

#: How far past τ a plan may look for the moment it has settled at the goal (in τ).
SETTLE_FACTOR = 3.0
#: Plan periods and durations a request may ask for [s].
MIN_DT, MAX_DT, MAX_TAU = 1e-4, 1.0, 3600.0
SETTLED_RAD = 2e-3  # joint formulations (≈ 1 mm at half a metre)
SETTLED_M = 1e-3  # Cartesian formulation, TCP position
SETTLED_ORIENTATION_RAD = 2e-3  # Cartesian formulation, TCP orientation (0.11°)


@dataclass(frozen=True, eq=False)
class PlanRequest:
    """What to plan.

    Attributes
    ----------
    start, goal : arrays or None
        Joint positions (n_joints,) [rad] for joint formulations; TCP poses (7,) (x, y, z [m],
        qw, qx, qy, qz) for the Cartesian one. None keeps the motion's own.
    tau : float or None
        Duration [s]: the plan reaches the goal then; None keeps the demonstration's.
    dt : float or None
        Sample period [s]; None keeps the demonstration's.
    reverse : bool
        Run the motion backwards along the same path (to retract).
    ik_seed : (n_joints,) array or None [rad]
        Cartesian: the joints IK starts from. None: the demonstration's first joints (the branch
        the person taught in), or the robot's home for a motion that does not have them.
    """

    start: np.ndarray | None = None
    goal: np.ndarray | None = None
    tau: float | None = None
    dt: float | None = None
    reverse: bool = False
    ik_seed: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class PlannedMotion:
    """A plan and how it was timed.

    Attributes
    ----------
    plan : JointPlan
    tau : float [s]
        The requested duration: the plan reaches its goal (within the settle tolerance) then.
    time_constant : float [s]
        The DMP's τ that makes it so. A new goal leaves the spring still closing at the DMP's
        own τ (1.7–1.8 τ to settle on the thesis's demonstrations); the whole motion is then run
        faster by tau / time_constant, along the same path.
    notes : tuple of str
    """

    plan: JointPlan
    tau: float
    time_constant: float
    notes: tuple[str, ...] = ()


def plan_motion(motion: MotionFile, request: PlanRequest, model: RobotModel | None = None, scene: Scene | None = None,
                q_seed: np.ndarray | None = None) -> JointPlan:
    """The joint plan of ``motion`` for ``request`` (see `plan_timed`)."""
    return plan_timed(motion, request, model, scene, q_seed).plan


def plan_timed(motion: MotionFile, request: PlanRequest, model: RobotModel | None = None, scene: Scene | None = None,
               q_seed: np.ndarray | None = None) -> PlannedMotion:
    """The joint plan of ``motion`` for ``request``, timed to arrive at τ.

    ``model``/``scene`` are needed for Cartesian motions; ``q_seed`` (n_joints,) [rad], if
    given, overrides ``request.ik_seed``. ``InputError`` names what is wrong with the request.
    """
    if request.dt is not None and not (math.isfinite(request.dt) and MIN_DT <= request.dt <= MAX_DT):
        raise InputError(f"dt must be a number of seconds from {MIN_DT:g} to {MAX_DT:g}, got {request.dt}")
    if request.tau is not None and not (math.isfinite(request.tau) and 0 < request.tau <= MAX_TAU):
        raise InputError(f"tau must be a positive number of seconds up to {MAX_TAU:g}, got {request.tau}")
    primitive = primitive_from_motion(motion)
    notes: list[str] = []
    backward = motion.formulation == "reversible" and request.reverse
    if motion.formulation == "cartesian":
        if model is None or scene is None:
            raise InputError("a Cartesian motion is planned to joints by IK: choose the robot and the scene")
        primitive.configure(start=request.start, goal=request.goal, tau=request.tau)
        if primitive.scaling_note:
            notes.append(primitive.scaling_note)
        goal = primitive.goal_pose

        def run(time_constant: float, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            primitive.dmp.tau = time_constant  # the start and goal stay as configured
            times, poses, _ = primitive.open_loop(request.dt, duration=duration)
            far = np.maximum(np.linalg.norm(poses[:, :3] - goal[:3], axis=1) / SETTLED_M,
                             quat.angle_between(poses[:, 3:], goal[3:]) / SETTLED_ORIENTATION_RAD)
            return times, poses, far

        tau = primitive.dmp.tau
        times, poses, time_constant = _arrive_at_tau(run, tau, request.dt or primitive.dmp.period_, notes)
        seed, seed_source = _ik_seed(motion, model, q_seed if q_seed is not None else request.ik_seed)
        ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
        first = ik.solve(poses_to_matrices(poses[:1])[0], seed)
        if not first.success:
            raise InputError(f"the start pose {np.round(poses[0], 4).tolist()} is out of the {model.id}'s reach "
                             f"(IK from {seed_source}: closest {first.position_error_m * 1000:.1f} mm away)")
        plan = JointPlan(times, ik.cartesian_to_joint_path(poses_to_matrices(poses), first.q), model.joint_names)
    else:
        if backward:
            return _retrace(primitive, motion, request)
        else:
            dmp = primitive.forward if motion.formulation == "reversible" else primitive
            dmp.configure(start=request.start, goal=request.goal, tau=request.tau)
        dt = request.dt if request.dt is not None else dmp.period_
        tau = time_constant = dmp.tau
        if motion.formulation == "rosdmp":  # its own end rule (goal_thresh), as the ROS server plans
            check_sample_count(SETTLE_FACTOR * dmp.tau, dt, "the plan")
            times, values = dmp.open_loop(dt)
        else:
            def run(time_constant: float, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                dmp.tau = time_constant
                times, values = dmp.open_loop(dt, duration=duration)
                return times, values, np.max(np.abs(values - dmp.goal), axis=1) / SETTLED_RAD

            times, values, time_constant = _arrive_at_tau(run, tau, dt, notes)
        plan = JointPlan(times - times[0], values, motion.joint_names)
    if request.reverse and not backward:  # the same samples in reverse order
        plan = JointPlan(plan.times, plan.positions[::-1], plan.joint_names)
    return PlannedMotion(plan, tau, time_constant, tuple(notes))


#: How far from a reversible motion's path [rad, largest joint] the robot may be to retrace it.
ON_PATH_RAD = 0.02
#: A retrace starts from rest: its speed ν rises smoothly from 0 to 1 over this fraction of τ.
RETRACE_RAMP = 0.1


def _retrace(primitive, motion: MotionFile, request: PlanRequest) -> PlannedMotion:
    """A reversible motion run back along its path with its backward DMP, from where the robot is.

    ``request.goal`` is where the robot is (default: the path's end); it must be on the path
    (the forward motion from ``request.start``, default the demonstration's, to the motion's
    goal). The backward DMP takes over there as it does when the speed ν turns negative
    (phase e^-α/s, the path's velocity reversed), so it runs on along the path; the robot is at
    rest, so ν rises from 0 to 1 over `RETRACE_RAMP` τ (a DMP run at speed ν stays on its path).
    """
    forward, back = primitive.forward, primitive.backward
    forward.configure(start=request.start, tau=request.tau)
    back.configure(start=forward.goal, goal=forward.start, tau=forward.tau)
    tau = forward.tau
    dt = request.dt if request.dt is not None else forward.period_
    check_sample_count(SETTLE_FACTOR * tau, dt, "the plan")
    times, path = forward.open_loop(dt)
    here = path[-1] if request.goal is None else back._vector("where the robot is", request.goal)
    gaps = np.max(np.abs(path - here), axis=1)
    nearest = int(np.argmin(gaps))
    if gaps[nearest] > ON_PATH_RAD:
        raise InputError(f"the robot is {gaps[nearest]:.3f} rad from the motion's path (at most {ON_PATH_RAD:g}): "
                         "retracing runs back along the path from where the robot is on it; move it onto the "
                         "path, or plan a motion from here")
    done = float(times[nearest])  # how far along the forward run the robot is [s]
    velocity = np.gradient(path, dt, axis=0)[nearest]
    phase = min(1.0, math.exp(-forward.alpha_x * (tau - done) / tau))
    run = back.open_loop(dt, duration=done + SETTLE_FACTOR * tau, phase=phase, y=here, yd=-velocity)[1]
    arrived = _arrival(np.arange(len(run)) * dt, np.max(np.abs(run - back.goal), axis=1) / SETTLED_RAD, done)
    if arrived is None:
        raise InputError("the backward run does not settle at the start; plan the motion forward instead")
    # The DMP's own time u against the plan's t: dν/dt eases in (smoothstep), then ν = 1.
    ramp = RETRACE_RAMP * tau
    needed = arrived * dt
    total = needed + ramp / 2
    t = np.arange(int(math.ceil(total / dt)) + 1) * dt
    s = np.clip(t / ramp, 0.0, 1.0)
    u = np.where(t < ramp, ramp * (s**3 - s**4 / 2), ramp / 2 + (t - ramp))
    u[-1] = needed
    grid = np.arange(arrived + 1) * dt
    values = np.column_stack([np.interp(u, grid, run[: arrived + 1, j]) for j in range(run.shape[1])])
    return PlannedMotion(JointPlan(t, values, motion.joint_names), tau, tau,
                         (f"retraces the path from {done / tau:.0%} of the way back to the start, "
                          f"easing in over {ramp:.2f} s from rest",))


def _arrive_at_tau(run, tau: float, dt: float, notes: list[str]) -> tuple[np.ndarray, np.ndarray, float]:
    """Samples of a DMP run that reaches the goal at ``tau``, and the time constant that does it.

    ``run(time_constant, duration)`` gives times (N,) [s], values (N, ...) and each sample's
    distance from the goal in units of the settle tolerance (N,). A DMP's phase has decayed to
    1 % at its time constant, but after a new goal its spring is still closing the last few
    percent of the way. A plan ends at the first sample from τ on that is within the tolerance
    (the robot holds it after). One that gets there only at T > τ is run again with the time
    constant τ²/T: the same motion, faster by T/τ (a DMP scales exactly in time), there at τ.
    """
    check_sample_count(SETTLE_FACTOR * tau, dt, "the plan")
    times, values, far = run(tau, SETTLE_FACTOR * tau)
    end = _arrival(times, far, tau)
    if end is None:
        raise InputError(f"the motion does not settle at its goal within {SETTLE_FACTOR:g} τ "
                         f"({SETTLE_FACTOR * tau:.2f} s); choose a goal nearer the demonstration's")
    late = float(times[end])
    if late <= tau * (1.0 + 1e-9) + dt:
        return times[: end + 1], values[: end + 1], tau
    time_constant = tau * tau / late
    times, values, far = run(time_constant, 1.5 * tau)
    end = _arrival(times, far, time_constant) or len(times) - 1
    notes.append(f"a new goal leaves the DMP still closing on it at its own time constant: it arrives "
                 f"{late / tau:.2f}× later, so the plan runs it {late / tau:.2f}× faster to arrive at "
                 f"τ = {tau:.3f} s (time constant {time_constant:.3f} s); the path is the same")
    return times[: end + 1], values[: end + 1], time_constant


def _arrival(times: np.ndarray, far: np.ndarray, time_constant: float) -> int | None:
    """The first sample from ``time_constant`` on within the tolerance (``far`` ≤ 1); None if none is."""
    at_tau = int(np.searchsorted(times, time_constant * (1.0 - 1e-9)))
    inside = np.flatnonzero(far[at_tau:] <= 1.0)
    return None if inside.size == 0 else at_tau + int(inside[0])


def _ik_seed(motion: MotionFile, model: RobotModel, chosen: np.ndarray | None) -> tuple[np.ndarray, str]:
    """The joints IK starts from (n_joints,) [rad], and where they come from (for messages)."""
    if chosen is not None:
        seed = np.asarray(chosen, dtype=float).reshape(-1)
        if seed.shape != (model.dof,) or not np.all(np.isfinite(seed)):
            raise InputError(f"the IK seed must be {model.dof} joint positions [rad] for the {model.id} "
                             f"({', '.join(model.joint_names)}), got {np.asarray(chosen).tolist()}")
        return seed, "the chosen joints"
    if motion.start_joints is not None and len(motion.start_joints) == model.dof:
        return motion.start_joints, "the demonstration's first joints"
    return model.home, f"the {model.id}'s home (the motion does not keep its demonstration's joints)"


def joints_for_pose(model: RobotModel, scene: Scene, pose: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
    """Joint positions (n_joints,) [rad] putting the TCP at ``pose`` (7,), solved from ``q_seed``."""
    ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
    result = ik.solve(poses_to_matrices(np.asarray(pose, dtype=float)[None])[0], q_seed)
    if not result.success:
        raise InputError(f"the pose {np.round(pose, 4).tolist()} is out of the {model.id}'s reach "
                         f"(closest {result.position_error_m * 1000:.1f} mm away)")
    return result.q
