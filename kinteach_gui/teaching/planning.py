"""Turn a motion into a joint plan for a new start, goal and duration (IK for Cartesian motions)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError, ValidationFailed
from kinteach_gui.core.plan import FORCE_COLUMN, MAX_PLAN_FORCE_N, MAX_PLAN_SAMPLES, JointPlan, check_sample_count
from kinteach_gui.core.transforms import poses_to_matrices
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.motion.joint_dmp import JointDMP
from kinteach_gui.motion.refinement import SpeedProfile
from kinteach_gui.robot.kinematics import IKSolver, PoseUnreachable
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene
from kinteach_gui.storage.motion_file import MotionFile
from kinteach_gui.teaching.primitives import primitive_from_motion

#: How far past τ a plan may look for the moment it has settled at the goal (in τ).
SETTLE_FACTOR = 3.0
#: Plan periods and durations a request may ask for [s].
MIN_DT, MAX_DT, MAX_TAU = 1e-4, 1.0, 3600.0
SETTLED_RAD = 2e-3  # joint formulations (≈ 1 mm at half a metre)
#: A motion's contact force counts as settled at its goal (0 in the air) this close to it [N].
SETTLED_FORCE_N = 0.1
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
    retrace_from : (n_joints,) array or None [rad]
        Reversible motions with ``reverse``: where the robot is on the forward path (it stopped
        part-way); None: the forward plan's end.
    end_when_off_path : bool
        With ``retrace_from``: when the robot is not on the path (or at its start), retrace from
        the path's end, with a note, instead of refusing. The Execute tab passes where the robot
        stands: after a stop part-way it backs out from there; from elsewhere it is a retract
        from the end, which the approach moves to first.
    retrace_progress : float or None
        With ``retrace_from``: how far along the forward plan the robot stopped, as a share [0, 1]
        of its samples (the Execute tab passes the stopped run's). Where the path passes the same
        joints twice (down to a pick and back up), it says which pass the robot is on; None: the
        nearest sample, with a note when another pass is as near.
    ik_seed : (n_joints,) array or None [rad]
        Cartesian: the joints IK starts from. None: the demonstration's first joints (the branch
        the person taught in), or the robot's home for a motion that does not have them.
    speed_profile : bool
        Run the path at the speed a refinement taught along it (the motion's ``speed_profile``);
        False: at the formulation's own timing (a refinement holds the path that way).
    """

    start: np.ndarray | None = None
    goal: np.ndarray | None = None
    tau: float | None = None
    dt: float | None = None
    reverse: bool = False
    ik_seed: np.ndarray | None = None
    retrace_from: np.ndarray | None = None
    end_when_off_path: bool = False
    retrace_progress: float | None = None
    speed_profile: bool = True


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
    presses = motion.presses
    if presses and motion.formulation != "joint":
        raise InputError(f"motion {motion.name!r} has a contact force ({FORCE_COLUMN}) but the {motion.formulation!r} "
                         "formulation; a force is learned with the joint formulation only")
    if presses and request.reverse:
        raise InputError(f"motion {motion.name!r} presses on its surface ({FORCE_COLUMN}) and runs forward only: run "
                         "back, it would press where it lifted off")
    notes: list[str] = []
    backward = motion.formulation == "reversible" and request.reverse
    if motion.formulation == "cartesian":
        if model is None or scene is None:
            raise InputError("a Cartesian motion is planned to joints by IK: choose the robot and the scene")
        times, poses, time_constant = _cartesian_path(primitive, request.start, request.goal, request.tau, request.dt,
                                                      notes)
        tau = primitive.dmp.tau_ if request.tau is None else request.tau
        seed, seed_source, taught = _ik_seed(motion, model, q_seed if q_seed is not None else request.ik_seed)
        if not taught:
            notes.append(f"IK starts from {seed_source}: the arm posture may differ from the demonstration's")
        ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
        first = ik.solve(poses_to_matrices(poses[:1])[0], seed)
        try:
            if not first.success:
                raise PoseUnreachable(f"the start pose is out of reach (IK from {seed_source}: closest "
                                      f"{first.position_error_m * 1000:.1f} mm away)", 0)
            joints = ik.cartesian_to_joint_path(poses_to_matrices(poses), first.q)
        except PoseUnreachable:
            raise _out_of_reach(primitive, request, ik, times, poses, seed, model.id) from None
        plan = JointPlan(times, joints, model.joint_names)
    elif backward:
        return _retrace(primitive, motion, request)
    else:
        dmp = primitive.forward if motion.formulation == "reversible" else primitive
        start, goal = request.start, request.goal
        if presses:  # the force keeps the start and goal it was learned with (0 in the air)
            start = None if start is None else np.append(np.asarray(start, dtype=float), dmp.start_[-1])
            goal = None if goal is None else np.append(np.asarray(goal, dtype=float), dmp.goal_[-1])
        dmp.configure(start=start, goal=goal, tau=request.tau)
        dt = request.dt if request.dt is not None else dmp.period_
        tau = time_constant = dmp.tau
        if motion.formulation == "rosdmp":  # its own end rule (goal_thresh), as the ROS server plans
            check_sample_count(dmp.tau, dt, "the plan")
            times, values = dmp.open_loop(dt)
            # The server's first point is one step after the start: the robot is at the start at t = 0.
            times, values = np.concatenate([[0.0], times]), np.vstack([dmp.start, values])
        else:
            times, values, time_constant = _arrive_at_tau(_joint_run(dmp, presses), tau, dt, notes, request.tau is not None)
        plan = _joint_plan(times - times[0], values, motion.joint_names)
    profile = motion.parameters.get("speed_profile")
    if profile is not None and request.speed_profile:
        values = plan.positions if plan.force is None else np.column_stack([plan.positions, plan.force])
        times, values = SpeedProfile(len(profile), profile).retime(plan.times, values, tau)
        check_sample_count(float(times[-1]), float(times[1] - times[0]), "the plan at its taught speed")
        plan = _joint_plan(times, values, motion.joint_names)
        notes.append(f"runs at the speed taught along its path ({min(profile):.2f}× to {max(profile):.2f}× its own)")
    if request.reverse and not backward:  # the same samples in reverse order
        plan = JointPlan(plan.times, plan.positions[::-1], plan.joint_names)
    return PlannedMotion(plan, tau, time_constant, tuple(notes))


class PathOutOfReach(ValidationFailed):
    """Part of a Cartesian plan's path is beyond the arm's reach.

    Attributes
    ----------
    times : (N,) array [s]
    poses : (N, 7) array
        The whole TCP path (x, y, z [m], qw, qx, qy, qz), to draw.
    first, last : int
        The samples where the out-of-reach part begins and ends.
    fitting_goal, fitting_start : (7,) arrays or None
        A start and goal on the way from the motion's own to the requested ones whose path
        stays within reach (the largest such shift found, to 1/32); None when none fits or that
        one was left as the motion's own. Only reach: Check still decides on collisions and limits.
    """

    def __init__(self, message: str, times: np.ndarray, poses: np.ndarray, first: int, last: int,
                 fitting_start: np.ndarray | None, fitting_goal: np.ndarray | None) -> None:
        super().__init__(message)
        self.times, self.poses, self.first, self.last = times, poses, first, last
        self.fitting_start, self.fitting_goal = fitting_start, fitting_goal


def _cartesian_path(primitive, start, goal, tau, dt, notes: list[str]) -> tuple[np.ndarray, np.ndarray, float]:
    """Times (N,) [s], TCP poses (N, 7) and time constant [s] of a Cartesian motion arriving at τ."""
    primitive.configure(start=start, goal=goal, tau=tau)
    if primitive.scaling_note:
        notes.append(primitive.scaling_note)
    end = primitive.goal_pose

    def run(time_constant: float, duration: float, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        primitive.dmp.tau = time_constant  # the start and goal stay as configured
        times, poses, _ = primitive.open_loop(step, duration=duration)
        far = np.maximum(np.linalg.norm(poses[:, :3] - end[:3], axis=1) / SETTLED_M,
                         quat.angle_between(poses[:, 3:], end[3:]) / SETTLED_ORIENTATION_RAD)
        return times, poses, far

    return _arrive_at_tau(run, primitive.dmp.tau, dt or primitive.dmp.period_, notes, tau is not None)


#: Poses a reach check looks at along a path (every k-th sample), and the halvings of a fitting shift's search.
REACH_SAMPLES, FIT_STEPS = 120, 5


def _out_of_reach(primitive, request: PlanRequest, ik: IKSolver, times: np.ndarray, poses: np.ndarray,
                  seed: np.ndarray, robot: str) -> PathOutOfReach:
    """Which part of the path is out of reach, and the largest shift of start and goal that fits."""
    stride = max(1, len(poses) // REACH_SAMPLES)
    index = np.arange(0, len(poses), stride)
    far = ik.reach(poses_to_matrices(poses[index]), seed)
    outside = index[far > 0.0]
    first, last = (int(outside[0]), int(outside[-1])) if outside.size else (0, 0)
    own_start, own_goal = primitive.start_pose_, primitive.goal_pose_

    def moved(own: np.ndarray, asked: np.ndarray | None) -> bool:
        """Whether a start or goal was asked away from the motion's own (not a field's rounding)."""
        return asked is not None and bool(np.linalg.norm(asked[:3] - own[:3]) > 1e-4
                                          or quat.angle_between(asked[3:], own[3:]) > 1e-4)

    def between(own: np.ndarray, asked: np.ndarray | None, share: float) -> np.ndarray | None:
        if asked is None:
            return None
        if not moved(own, asked):
            return asked  # kept as it was asked
        q_asked = asked[3:] if asked[3:] @ own[3:] >= 0 else -asked[3:]
        return np.concatenate([own[:3] + share * (asked[:3] - own[:3]), quat.normalise(own[3:] + share * (q_asked - own[3:]))])

    def fits(share: float) -> bool:
        _, path, _ = _cartesian_path(primitive, between(own_start, request.start, share),
                                     between(own_goal, request.goal, share), request.tau, request.dt, [])
        sampled = poses_to_matrices(path[:: max(1, len(path) // REACH_SAMPLES)])
        return not np.any(ik.reach(sampled, seed, first_only=True) > 0.0)

    fitting_start = fitting_goal = None
    advice = " Nothing between the motion's own start and goal and the ones asked for stays within reach."
    if request.start is None and request.goal is None:
        advice = " It is the demonstration's own path: choose the arm posture it was taught in, or another robot."
    elif fits(0.0):
        low, high = 0.0, 1.0
        for _ in range(FIT_STEPS):
            middle = (low + high) / 2
            low, high = (middle, high) if fits(middle) else (low, middle)
        if low > 0.0:
            # Only what was moved is offered: a start or goal left as it was stays None.
            fitting_start = between(own_start, request.start, low) if moved(own_start, request.start) else None
            fitting_goal = between(own_goal, request.goal, low) if moved(own_goal, request.goal) else None
            shifts = [f"the {name} {np.linalg.norm(asked[:3] - own[:3]) * low * 100:.1f} cm instead of "
                      f"{np.linalg.norm(asked[:3] - own[:3]) * 100:.1f} cm"
                      for name, own, asked in (("start", own_start, request.start), ("goal", own_goal, request.goal))
                      if asked is not None and np.linalg.norm(asked[:3] - own[:3]) > 1e-4]
            named = [f"{name} {np.round(pose, 4).tolist()}" for name, pose in (("start", fitting_start), ("goal", fitting_goal))
                     if pose is not None]
            advice = (f" Going {low:.0%} of the way from the demonstration's start and goal to the ones asked for"
                      + (f" ({' and '.join(shifts)})" if shifts else "") + " stays within reach (check it)"
                      + (": " + ", ".join(named) if named else "") + ".")
    return PathOutOfReach(
        f"the path leaves the {robot}'s reach from {times[first]:.2f} s to {times[last]:.2f} s (samples {first}–{last}, "
        f"up to {far.max() * 1000:.0f} mm beyond); a slower τ does not change the path.{advice}",
        times, poses, first, last, fitting_start, fitting_goal)


#: How far from a reversible motion's path [rad, largest joint] the robot may be to retrace it.
ON_PATH_RAD = 0.02
#: A retrace starts from rest: its speed ν rises smoothly from 0 to 1 over this fraction of τ.
RETRACE_RAMP = 0.1


def _joint_run(dmp, presses: bool = False):
    """`_arrive_at_tau`'s ``run`` for a joint-space DMP (its start and goal as configured); ``presses``: its last
    dimension is a contact force [N], settled within `SETTLED_FORCE_N`."""
    tolerance = np.full(dmp.n_dims, SETTLED_RAD)
    if presses:
        tolerance[-1] = SETTLED_FORCE_N

    def run(time_constant: float, duration: float, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dmp.tau = time_constant
        times, values = dmp.open_loop(step, duration=duration)
        return times, values, np.max(np.abs(values - dmp.goal) / tolerance, axis=1)

    return run


def _joint_plan(times: np.ndarray, values: np.ndarray, names: tuple[str, ...]) -> JointPlan:
    """A plan of a joint motion's values; a last value named `FORCE_COLUMN` is its contact force, never below 0
    (the tool presses, it cannot pull) nor above `MAX_PLAN_FORCE_N`."""
    if names[-1] != FORCE_COLUMN:
        return JointPlan(times, values, names)
    return JointPlan(times, values[:, :-1], names[:-1], np.clip(values[:, -1], 0.0, MAX_PLAN_FORCE_N) + 0.0)  # no -0.0


def _retrace(primitive, motion: MotionFile, request: PlanRequest) -> PlannedMotion:
    """A reversible motion run back along its path by a backward DMP, from where the robot is.

    The path is the forward plan of ``request`` (start, goal, τ); ``request.retrace_from`` is
    where the robot is on it (default: its end). A backward DMP fit to that path reversed takes
    over there as it does when the speed ν turns negative (phase e^-α/s, the path's velocity
    reversed), so it runs on along the path; the robot is at rest, so ν rises from 0 to 1 over
    `RETRACE_RAMP` τ (a DMP run at speed ν stays on its path).
    """
    forward = primitive.forward
    forward.configure(start=request.start, goal=request.goal, tau=request.tau)
    tau = forward.tau
    dt = request.dt if request.dt is not None else forward.period_
    times, path, _ = _arrive_at_tau(_joint_run(forward), tau, dt, [], request.tau is not None)
    # Re-fit to this plan's own path, reversed (SPEC: or the two directions drift apart): the
    # stored backward DMP generalises to a new start and goal along another path (0.12 rad away).
    back = JointDMP(forward.n_dims, forward.n_bases, forward.k, forward.d, forward.alpha_x, forward.width,
                    forward.regularization, forward.end_at_rest, forward.names).imitate(times, path[::-1])
    time_constant = back.tau
    here = path[-1] if request.retrace_from is None else back._vector("where the robot is", request.retrace_from)
    gaps = np.max(np.abs(path - here), axis=1)
    progress = request.retrace_progress
    if progress is not None and not (isinstance(progress, (int, float)) and math.isfinite(progress) and 0.0 <= progress <= 1.0):
        raise InputError(f"the retrace progress is a share of the path from 0 to 1, got {progress!r}")
    profile = motion.parameters.get("speed_profile")
    if progress is not None and profile is not None and request.speed_profile:
        # The stopped run was this path run at the taught speed: its share of that plan's time, on the path.
        stretched = SpeedProfile(len(profile), profile).stretch(times, tau)
        progress = float(np.interp(progress * stretched[-1], stretched, times)) / float(times[-1])
    nearest, pass_note = _nearest_pass(gaps, progress)
    # Within the settle tolerance of the start is at the start: the path starts from rest, so its
    # first samples are nearly one point, and a finished retrace leaves the robot a few µrad off.
    at_start = gaps[0] <= SETTLED_RAD
    notes = [] if pass_note is None else [pass_note]
    if request.retrace_from is not None and request.end_when_off_path and (gaps[nearest] > ON_PATH_RAD or at_start):
        where = "at the path's start" if at_start else f"{gaps[nearest]:.3f} rad from the path"
        notes = [f"the robot is {where}: the retrace starts at the path's end (the approach moves there first)"]
        here, nearest = path[-1], len(path) - 1
    elif gaps[nearest] > ON_PATH_RAD:
        raise InputError(f"the robot is {gaps[nearest]:.3f} rad from the motion's path (at most {ON_PATH_RAD:g}): "
                         "retracing runs back along the path from where the robot is on it; move it onto the "
                         "path, or plan a motion from here")
    elif at_start:
        raise InputError("the robot is at the start of the motion's path: there is nothing to retrace")
    done = float(times[nearest])  # how far along the forward run the robot is [s]
    velocity = np.gradient(path, dt, axis=0)[nearest]
    phase = min(1.0, math.exp(-forward.alpha_x * (time_constant - done) / time_constant))
    horizon = min(done + SETTLE_FACTOR * tau, (MAX_PLAN_SAMPLES - 1) * dt)
    run = back.open_loop(dt, duration=horizon, phase=phase, y=here, yd=-velocity)[1]
    arrived = _arrival(np.arange(len(run)) * dt, np.max(np.abs(run - back.goal), axis=1) / SETTLED_RAD, done)
    if arrived is None:
        raise InputError("the backward run does not settle at the start; plan the motion forward instead")
    # The DMP's own time u against the plan's t: dν/dt eases in (smoothstep), then ν = 1.
    ramp = max(RETRACE_RAMP * tau, 5 * dt)
    needed = arrived * dt
    total = needed + ramp / 2
    t = np.arange(int(math.ceil(total / dt)) + 1) * dt
    s = np.clip(t / ramp, 0.0, 1.0)
    u = np.where(t < ramp, ramp * (s**3 - s**4 / 2), ramp / 2 + (t - ramp))
    u[-1] = needed
    grid = np.arange(arrived + 1) * dt
    values = np.column_stack([np.interp(u, grid, run[: arrived + 1, j]) for j in range(run.shape[1])])
    return PlannedMotion(JointPlan(t, values, motion.joint_names), tau, tau,
                         (f"retraces the path back to the start from {done / float(times[-1]):.0%} of the way along, "
                          f"easing in over {ramp:.2f} s from rest", *notes))


#: How far from the stopped run's progress [share of the path] a retrace looks for the robot's pass.
RETRACE_WINDOW = 0.03
#: Another pass of the path: on-path samples this far [share of the path] from the nearest one.
OTHER_PASS = 0.2


def _nearest_pass(gaps: np.ndarray, progress: float | None) -> tuple[int, str | None]:
    """The path sample (index) the robot is at, from its distances ``gaps`` (N,) [rad] to every sample.

    With ``progress`` [0, 1] (checked by the caller), the nearest sample within `RETRACE_WINDOW`
    of it, when that one is on the path; otherwise the nearest of all, and a note when the path
    passes the robot's joints again elsewhere (the retrace then skips, or repeats, the loop
    between the passes).
    """
    last = len(gaps) - 1
    index = np.arange(len(gaps))
    if progress is not None:  # at least the sample nearest to the progress, on a path of a few samples
        window = np.flatnonzero(np.abs(index - progress * last) <= max(RETRACE_WINDOW * last, 0.5))
        best = int(window[np.argmin(gaps[window])])
        if gaps[best] <= ON_PATH_RAD:
            return best, None
    nearest = int(np.argmin(gaps))
    if gaps[nearest] > ON_PATH_RAD:
        return nearest, None
    # Another pass: on the path again, far along it, with the path away from the robot in between (not a pause).
    away = gaps > ON_PATH_RAD
    left = np.maximum.accumulate(np.where(away, index, -1))  # the last sample away from the robot up to each
    others = [int(i) for i in np.flatnonzero((gaps <= ON_PATH_RAD) & (np.abs(index - nearest) > OTHER_PASS * last))
              if left[max(i, nearest)] > min(i, nearest)]
    if not others:
        return nearest, None
    return nearest, (f"the path passes the robot's joints at {nearest / last:.0%} and again at {others[0] / last:.0%} "
                     f"of the way: the retrace starts at {nearest / last:.0%}, the nearest (the Execute tab knows where "
                     "a stopped run was; from the command line, give --retrace-progress)")


def _arrive_at_tau(run, tau: float, dt: float, notes: list[str], asked: bool = True) -> tuple[np.ndarray, np.ndarray, float]:
    """Samples of a DMP run that reaches the goal at ``tau``, and the time constant that does it.

    ``asked``: τ was asked for, so it is the duration. Otherwise (the demonstration's duration by
    default) a plan that arrives later keeps the DMP's own pace and says when it arrives: a new
    goal alone never makes the motion faster than demonstrated.

    ``run(time_constant, duration, dt)`` gives times (N,) [s], values (N, ...) and each sample's
    distance from the goal in units of the settle tolerance (N,). The arrival is looked for at
    ``dt``, or coarser where 3 τ at ``dt`` would be more samples than a plan may have. A DMP's
    phase has decayed to 1 % at its time constant, but after a new goal its spring is still
    closing the last few percent of the way. A plan ends at the first sample from τ on that is within the tolerance
    (the robot holds it after). One that gets there only at T > τ is run again with the time
    constant τ²/T: the same motion, faster by T/τ (a DMP scales exactly in time), there at τ.
    """
    check_sample_count(tau, dt, "the plan")
    search = max(dt, SETTLE_FACTOR * tau / (MAX_PLAN_SAMPLES - 1))
    times, values, far = run(tau, SETTLE_FACTOR * tau, search)
    end = _arrival(times, far, tau)
    if end is None:
        raise InputError(f"the motion does not settle at its goal within {SETTLE_FACTOR:g} τ "
                         f"({SETTLE_FACTOR * tau:.2f} s); choose a goal nearer the demonstration's")
    late = float(times[end])
    longest = (MAX_PLAN_SAMPLES - 1) * dt

    def own_pace() -> tuple[np.ndarray, np.ndarray, float]:
        """The run at the DMP's own time constant, at ``dt``, up to its arrival."""
        if search == dt:
            return times[: end + 1], values[: end + 1], tau
        fine_times, fine_values, fine_far = run(tau, min(late + search, longest), dt)
        fine_end = _arrival(fine_times, fine_far, tau) or len(fine_times) - 1
        return fine_times[: fine_end + 1], fine_values[: fine_end + 1], tau

    if late <= tau * (1.0 + 1e-9) + search:
        return own_pace()
    if not asked:
        planned = own_pace()
        notes.append(f"the DMP is still closing on its goal at its own time constant: the plan arrives at "
                     f"{planned[0][-1]:.3f} s, {planned[0][-1] / tau:.2f}× the demonstration's {tau:.3f} s "
                     "(give τ to make it that long)")
        return planned
    time_constant = tau * tau / late
    fast_times, fast_values, far = run(time_constant, min(1.5 * tau, longest), dt)
    fast_end = _arrival(fast_times, far, time_constant)
    # Run faster, it must arrive at τ to within a sample or 2 %; a step too coarse for that
    # (τ of a few steps) keeps the slower plan and says when it arrives.
    if fast_end is not None and abs(fast_times[fast_end] - tau) <= max(2 * dt, 0.02 * tau):
        notes.append(f"the DMP is still closing on its goal at its own time constant and arrives {late / tau:.2f}× "
                     f"later, so the plan runs it {late / tau:.2f}× faster to arrive at τ = {tau:.3f} s (time "
                     f"constant {time_constant:.3f} s); the path is the same")
        return fast_times[: fast_end + 1], fast_values[: fast_end + 1], time_constant
    planned = own_pace()
    notes.append(f"the plan arrives at its goal at {planned[0][-1]:.3f} s, later than τ = {tau:.3f} s: at a "
                 f"{dt:g} s step it cannot be timed to arrive at τ (a shorter step can)")
    return planned


def _arrival(times: np.ndarray, far: np.ndarray, time_constant: float) -> int | None:
    """The first sample from ``time_constant`` on within the tolerance (``far`` ≤ 1); None if none is."""
    at_tau = int(np.searchsorted(times, time_constant * (1.0 - 1e-9)))
    inside = np.flatnonzero(far[at_tau:] <= 1.0)
    return None if inside.size == 0 else at_tau + int(inside[0])


def _ik_seed(motion: MotionFile, model: RobotModel, chosen: np.ndarray | None) -> tuple[np.ndarray, str, bool]:
    """The joints IK starts from (n_joints,) [rad], where they come from (for messages), and whether
    they are the chosen or the demonstration's (not a fallback)."""
    if chosen is not None:
        seed = np.asarray(chosen, dtype=float).reshape(-1)
        if seed.shape != (model.dof,) or not np.all(np.isfinite(seed)):
            raise InputError(f"the IK seed must be {model.dof} joint positions [rad] for the {model.id} "
                             f"({', '.join(model.joint_names)}), got {np.asarray(chosen).tolist()}")
        outside = np.flatnonzero((seed < model.lower - 1e-9) | (seed > model.upper + 1e-9))
        if outside.size:
            j = int(outside[0])
            raise InputError(f"the IK seed's {model.joint_names[j]} is {seed[j]:g} rad, outside the {model.id}'s limits "
                             f"[{model.lower[j]:g}, {model.upper[j]:g}]")
        return seed, "the chosen joints", True
    if motion.start_joints is not None and len(motion.start_joints) == model.dof:
        return motion.start_joints, "the demonstration's first joints", True
    if motion.start_joints is not None:
        return model.home, (f"the {model.id}'s home (the motion keeps {len(motion.start_joints)} start joints, "
                            f"the {model.id} has {model.dof})"), False
    return model.home, f"the {model.id}'s home (the motion does not keep its demonstration's joints)", False


def joints_for_pose(model: RobotModel, scene: Scene, pose: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
    """Joint positions (n_joints,) [rad] putting the TCP at ``pose`` (7,), solved from ``q_seed``."""
    ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
    result = ik.solve(poses_to_matrices(np.asarray(pose, dtype=float)[None])[0], q_seed)
    if not result.success:
        raise InputError(f"the pose {np.round(pose, 4).tolist()} is out of the {model.id}'s reach "
                         f"(closest {result.position_error_m * 1000:.1f} mm away)")
    return result.q
