"""Jogging: short moves of one joint, or of the tool along or about one axis, from where the arm stands.

A jog is a path (joint samples from the present configuration) and a time law along it
(`timed_path`): from rest, as fast as each stretch of the path allows with no joint above
``speed`` × its velocity limit and the tool at most `TOOL_SPEED_MPS` / `TOOL_TURN_RADPS`, and
back to rest. A step is such a move over the step; a
held button is one over a long reach, released early (`Engine.release`: the jog slows to a halt
on its path). Like every motion, a jog runs only once the gate has certified it.
"""

from __future__ import annotations

import enum

import numpy as np

from kinteach_gui.core.errors import InputError, ValidationFailed
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.core.transforms import quaternion_to_matrix
from kinteach_gui.robot.kinematics import IKSolver
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene

#: Time to reach the cruise speed from rest, and to stop from it [s], at the most.
RAMP_S = 0.3
#: A jog uses at most this share of each joint's acceleration limit.
ACCELERATION_SHARE = 0.25
#: A jog moves some joint at least this far [rad].
MIN_JOG_RAD = 1e-5
#: What the samples' own accelerations may reach (the gate allows 1) [× the acceleration limits].
GUARD_SHARE = 0.9
#: The time law is computed at this many points along the path (and at every sample of it).
NODES = 400
#: Tool speed limits of a Cartesian jog [m/s, rad/s] (a pendant's jog is about this slow).
TOOL_SPEED_MPS = 0.1
TOOL_TURN_RADPS = 0.5
#: The tool path of a Cartesian jog is solved every this far [m, rad].
TOOL_SAMPLE_M = 0.001
TOOL_SAMPLE_RAD = np.radians(0.5)
#: How far a held button may take the arm before it stops by itself [rad, m, rad].
HOLD_REACH_JOINT_RAD = np.radians(90.0)
HOLD_REACH_TOOL_M = 0.3
HOLD_REACH_TOOL_RAD = np.radians(90.0)
AXES = ("x", "y", "z", "rx", "ry", "rz")


class JogFrame(str, enum.Enum):
    """The frame a tool jog's axis is in."""

    BASE = "base"  # the robot base's axes
    TOOL = "tool"  # the tool's own axes (at the TCP)


def joint_jog_path(model: RobotModel, q: np.ndarray, joint: int, delta: float, margin: float) -> np.ndarray:
    """The path (2, n_joints) [rad] turning ``joint`` by ``delta`` [rad] from ``q``, stopped ``margin`` short of
    its limit; raises `InputError` when the joint already stands at that limit."""
    q = np.asarray(q, dtype=float)
    if not 0 <= joint < model.dof:
        raise InputError(f"the {model.id} has joints 0 to {model.dof - 1} ({', '.join(model.joint_names)}), got {joint}")
    if not (np.isfinite(delta) and delta != 0.0):
        raise InputError(f"a jog needs a non-zero finite step [rad], got {delta}")
    low, high = model.lower[joint] + margin, model.upper[joint] - margin
    target = float(np.clip(q[joint] + delta, min(low, q[joint]), max(high, q[joint])))
    if abs(target - q[joint]) < 1e-6:
        side = "upper" if delta > 0 else "lower"
        raise InputError(f"{model.joint_names[joint]} is at its {side} limit ({np.degrees(q[joint]):.1f}°, "
                         f"limit less a {np.degrees(margin):.1f}° margin); jog it the other way")
    out = np.vstack([q, q])
    out[1, joint] = target
    return out


def tool_jog_path(model: RobotModel, scene: Scene, q: np.ndarray, axis: str, delta: float, frame: JogFrame,
                  partial: bool = False) -> tuple[np.ndarray, float]:
    """The joint path (N, n_joints) [rad] moving the TCP from its pose at ``q`` along (x, y, z: ``delta`` [m]) or
    about (rx, ry, rz: [rad], about the TCP) one axis of ``frame``, and the distance it covers [m or rad].

    Each pose is solved from the previous one. Where the line leaves the arm's reach or passes a
    singularity, ``partial`` (a held button) ends the path before that pose; otherwise (a step)
    `ValidationFailed` says where.
    """
    if axis not in AXES:
        raise InputError(f"a tool jog moves along or about one of {', '.join(AXES)}, got {axis!r}")
    if not (np.isfinite(delta) and delta != 0.0):
        raise InputError(f"a jog needs a non-zero finite step, got {delta}")
    k = AXES.index(axis)
    ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
    world_T_tcp = ik.tcp_pose(np.asarray(q, dtype=float))
    direction = np.eye(3)[k % 3]
    if frame is JogFrame.TOOL:
        direction = world_T_tcp[:3, :3] @ direction
    else:
        direction = scene.world_T_base[:3, :3] @ direction  # the base's axis, in the world
    step = TOOL_SAMPLE_M if k < 3 else TOOL_SAMPLE_RAD
    n = max(2, int(np.ceil(abs(delta) / step)) + 1)
    poses = np.repeat(world_T_tcp[None], n, axis=0)
    for i, s in enumerate(np.linspace(0.0, delta, n)):
        if k < 3:
            poses[i, :3, 3] = world_T_tcp[:3, 3] + s * direction
        else:
            turn = np.concatenate([[np.cos(s / 2)], np.sin(s / 2) * direction])  # about the TCP, axis fixed in the world
            poses[i, :3, :3] = quaternion_to_matrix(turn) @ world_T_tcp[:3, :3]
    try:
        path = ik.cartesian_to_joint_path(poses, q, max_joint_step=0.1)
    except ValidationFailed as exc:
        index = getattr(exc, "index", None)
        if not partial:
            raise ValidationFailed(f"the tool cannot move {_size(k, delta)} along {axis} in the {frame.value} frame: {exc}") from None
        # A held button: as far as the arm reaches (found by solving the first part again).
        last_good = (index if index is not None else _first_flip(ik, poses, q)) - 1
        if last_good < 1:
            raise ValidationFailed(f"the tool cannot move along {axis} in the {frame.value} frame from here: {exc}") from None
        path = ik.cartesian_to_joint_path(poses[: last_good + 1], q, max_joint_step=0.1)
        return path, abs(delta) * last_good / (n - 1)
    return path, abs(delta)


def _first_flip(ik: IKSolver, poses: np.ndarray, q: np.ndarray) -> int:
    """The first pose whose solution jumps (a singularity): solved one by one."""
    for m in range(2, len(poses) + 1):
        try:
            ik.cartesian_to_joint_path(poses[:m], q, max_joint_step=0.1)
        except ValidationFailed:
            return m - 1
    return len(poses)


def _size(k: int, delta: float) -> str:
    return f"{delta * 1000:+.1f} mm" if k < 3 else f"{np.degrees(delta):+.1f}°"


def timed_path(model: RobotModel, path: np.ndarray, speed: float, dt: float = 0.01,
               tool_distance: tuple[float, float] = (0.0, 0.0), limit: float = 1.0) -> JointPlan:
    """A rest-to-rest plan along ``path`` (N, n_joints) [rad] (through its samples, see `_through`).

    The speed along the path is as high as each stretch allows: no joint above ``speed`` × its
    velocity limit, the tool at most `TOOL_SPEED_MPS` / `TOOL_TURN_RADPS` (``tool_distance``:
    what it travels and turns along the whole path, in metres and radians, assumed even along
    it), reached from rest and brought back to rest within `RAMP_S` and with at most
    `ACCELERATION_SHARE` of each joint's acceleration limit (a forward and a backward pass
    over the path, as in time-optimal path parametrisation). ``limit`` is the cell's speed limit:
    the share (0, 1] of the rated velocity and acceleration limits that all of this is of.
    """
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != model.dof or len(path) < 2 or not np.all(np.isfinite(path)):
        raise InputError(f"a jog path needs at least 2 finite samples of the {model.id}'s {model.dof} joints")
    if not (0.0 < speed <= 1.0):
        raise InputError(f"the jog's speed must be a fraction in (0, 1] of the velocity limits, got {speed}")
    if float(np.max(np.abs(path - path[0]))) < MIN_JOG_RAD:
        raise InputError(f"a jog must move some joint by at least {MIN_JOG_RAD:g} rad; this one does not move")
    u_path = np.linspace(0.0, 1.0, len(path))
    u = np.unique(np.concatenate([u_path, np.linspace(0.0, 1.0, NODES)]))  # fine enough for the ramps
    du = np.diff(u)
    segment = np.searchsorted(u_path, (u[:-1] + u[1:]) / 2) - 1  # the path segment each node segment lies in
    slope = (np.abs(np.diff(path, axis=0)) / np.diff(u_path)[:, None])[segment]  # |dq/du| (M, n_joints) [rad]
    tiny = 1e-12
    velocity_limits, acceleration_limits = limit * model.velocity_limits, limit * model.acceleration_limits
    v_limit = np.min(speed * velocity_limits / np.maximum(slope, tiny), axis=1)  # du/dt per segment [1/s]
    metres, radians = tool_distance
    if metres > 0:
        v_limit = np.minimum(v_limit, TOOL_SPEED_MPS / metres)
    if radians > 0:
        v_limit = np.minimum(v_limit, TOOL_TURN_RADPS / radians)
    if len(path) > 2:  # where the path bends in joint space, q'' (du/dt)² is acceleration too
        bend = np.abs(np.diff(path, 2, axis=0)) / np.diff(u_path)[1:, None] ** 2  # |d²q/du²| at inner samples
        at_sample = np.zeros((len(path), model.dof))
        at_sample[1:-1] = bend
        nearest = np.clip(np.searchsorted(u_path, (u[:-1] + u[1:]) / 2), 0, len(path) - 1)
        around = np.maximum(at_sample[nearest], at_sample[np.maximum(nearest - 1, 0)])
        v_limit = np.minimum(v_limit, np.min(np.sqrt(ACCELERATION_SHARE * acceleration_limits
                                                      / np.maximum(around, tiny)), axis=1))
    a_limit = np.minimum(np.min(ACCELERATION_SHARE * acceleration_limits / np.maximum(slope, tiny), axis=1),
                         v_limit / RAMP_S)  # d²u/dt² per segment [1/s²]
    node_limit = np.zeros(len(u))  # a node lies in the segments on both sides of it: 0 at both ends (rest)
    node_limit[1:-1] = np.minimum(v_limit[:-1], v_limit[1:])
    v = np.zeros(len(u))  # du/dt at the nodes, each segment within its limits
    for i in range(len(du)):
        v[i + 1] = min(node_limit[i + 1], np.sqrt(v[i] ** 2 + 2 * a_limit[i] * du[i]))
    for i in range(len(du) - 1, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * a_limit[i] * du[i]))
    plan, stretch = _sampled(model, path, u_path, u, v, dt), 1.0
    # What the gate measures (finite differences of the samples) may still come near the limit where the
    # path bends sharply between its samples (near a singularity): then stretch the whole time law until the
    # samples keep `GUARD_SHARE` of it (a uniform stretch k divides the acceleration by k²).
    for _ in range(4):
        ratio = _acceleration_ratio(model, plan) / (GUARD_SHARE * limit)
        if ratio <= 1.0:
            break
        stretch *= np.sqrt(ratio) * 1.01
        plan = _sampled(model, path, u_path, u, v / stretch, dt)
    return plan


def _acceleration_ratio(model: RobotModel, plan: JointPlan) -> float:
    """The largest |q̈| / acceleration limit of ``plan``'s samples, by finite differences (as the gate measures)."""
    if len(plan.times) < 3:
        return 0.0
    velocity = np.diff(plan.positions, axis=0) / np.diff(plan.times)[:, None]
    acceleration = np.diff(velocity, axis=0) / ((plan.times[2:] - plan.times[:-2]) / 2)[:, None]
    return float(np.max(np.abs(acceleration) / model.acceleration_limits))


def _sampled(model: RobotModel, path: np.ndarray, u_path: np.ndarray, u: np.ndarray, v: np.ndarray,
             dt: float) -> JointPlan:
    """The plan through ``path`` (at parameters ``u_path``) with path speed ``v`` = du/dt at the nodes ``u``
    (0 at both ends), sampled every ``dt``: constant acceleration within each node segment, so the path
    speed is continuous (sampled as u = uᵢ + vᵢ τ + ½ aᵢ τ², not linearly between the nodes)."""
    du = np.diff(u)
    t_nodes = np.concatenate([[0.0], np.cumsum(2 * du / (v[:-1] + v[1:]))])
    a = (v[1:] ** 2 - v[:-1] ** 2) / (2 * du)  # d²u/dt² per node segment
    duration = float(t_nodes[-1])
    t = np.arange(0.0, duration + dt / 2, dt)
    if t[-1] < duration - 1e-9:
        t = np.append(t, duration)
    t[-1] = duration
    k = np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, len(du) - 1)
    tau = t - t_nodes[k]
    s = np.minimum(u[k] + v[k] * tau + 0.5 * a[k] * tau**2, u[k + 1])
    positions = _through(path, u_path, s)
    positions[0], positions[-1] = path[0], path[-1]
    return JointPlan(t, positions, model.joint_names)


def _through(path: np.ndarray, u_path: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The path (N, n_joints) at parameters ``s`` (M,), by cubic Hermite pieces with central-difference
    tangents (Catmull-Rom): continuous velocity through every sample, where straight lines between the
    samples would step it (an acceleration spike at each sample, worst near a singularity)."""
    tangent = np.gradient(path, u_path, axis=0)
    i = np.clip(np.searchsorted(u_path, s, side="right") - 1, 0, len(u_path) - 2)
    h = (u_path[i + 1] - u_path[i])[:, None]
    x = ((s - u_path[i]) / h[:, 0])[:, None]
    h00, h10, h01, h11 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
    return h00 * path[i] + h10 * h * tangent[i] + h01 * path[i + 1] + h11 * h * tangent[i + 1]
