"""Bench group ``motion``.

* ``learn_ms``: a joint DMP (6 joints, 50 bases) from 2,000 samples, against a per-sample Python
  implementation (basis activations and normal equations accumulated sample by sample).
* ``plan_10001_points_ms``: a 10,001-point open-loop plan, against per-sample Python integration
  (semi-implicit Euler, forcing term evaluated sample by sample). The thesis's ROS service took
  68 ms for 10,001 points.
* ``cartesian_<orientation>_plan_10001_points_ms``: a Cartesian DMP's 10,001-point plan over τ,
  to a goal 10 cm and 30° away, for both orientation models. Baselines: the non-oscillating model
  against the per-sample Python integration above on its 6 channels; Ude's against an RK4 on
  the same nodes in the embedding (quaternion arrays in numpy, renormalised), the same system.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kinteach_gui.bench.results import BenchResult, best_seconds
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.motion import ude_orientation as ude
from kinteach_gui.motion.cartesian_dmp import CartesianDMP, vectors_to_poses
from kinteach_gui.motion.joint_dmp import JointDMP


def demo(n: int = 2000, duration: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, duration, n)
    s = t / duration
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    return t, np.column_stack([blend * (j + 1) * 0.2 + 0.1 * np.sin(2 * np.pi * s * (j + 1)) for j in range(6)])


def learn_per_sample(t: np.ndarray, y: np.ndarray, dmp: JointDMP) -> np.ndarray:
    """The same fit, written sample by sample."""
    tau, dt = t[-1], t[1] - t[0]
    yd = np.gradient(y, dt, axis=0)
    ydd = np.gradient(yd, dt, axis=0)
    gram = dmp.regularization * np.eye(dmp.n_bases)
    rhs = np.zeros((dmp.n_bases, y.shape[1]))
    for i in range(len(t)):
        x = np.exp(-dmp.alpha_x * t[i] / tau)
        psi = np.exp(-dmp._widths * (x - dmp._centres) ** 2)
        phi = psi * x / psi.sum()
        target = (tau**2 * ydd[i] + dmp.d * tau * yd[i]) / dmp.k - (y[-1] - y[i]) + (y[-1] - y[0]) * x
        gram += np.outer(phi, phi)
        rhs += np.outer(phi, target)
    return np.linalg.solve(gram, rhs).T


def plan_per_sample(dmp: JointDMP, dt: float, steps: int) -> np.ndarray:
    y, z = dmp.start.copy(), np.zeros(dmp.n_dims)
    out = np.empty((steps + 1, dmp.n_dims))
    out[0] = y
    for i in range(steps):
        x = np.exp(-dmp.alpha_x * i * dt / dmp.tau)
        psi = np.exp(-dmp._widths * (x - dmp._centres) ** 2)
        f = (psi @ dmp.weights_.T) / psi.sum() * x @ dmp.scaling.T
        zd = (dmp.k * (dmp.goal - y) - dmp.d * z - dmp.k * (dmp.goal - dmp.start) * x + dmp.k * f) / dmp.tau
        z = z + zd * dt
        y = y + z / dmp.tau * dt
        out[i + 1] = y
    return out


def cartesian_demo(n: int = 2000, duration: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """Poses (n, 7): the demo's first three channels as a path [m], the last three as a rotation vector."""
    t, y = demo(n, duration)
    return t, np.column_stack([0.3 * y[:, :3], quat.exp(0.25 * y[:, 3:])])


def ude_per_node_numpy(dmp: CartesianDMP, times: np.ndarray) -> np.ndarray:
    """Ude's orientation at ``times`` by RK4 on the product's nodes, with numpy quaternion arrays."""
    tau, k, d, alpha = dmp.dmp.tau, dmp.dmp.k, dmp.dmp.d, dmp.dmp.alpha_x
    n = int(np.ceil(times[-1] * ude.nodes_per_tau(k, dmp.dmp.n_bases) / tau))
    h = times[-1] / n
    forcing = dmp._ude_forcing(np.exp(-alpha * np.arange(2 * n + 1) * (0.5 * h) / tau))
    goal = quat.normalise(dmp.goal_pose[3:])

    def rates(q, eta, f):
        error = 2.0 * quat.log(quat.multiply(goal, quat.conjugate(q)))
        return 0.5 * quat.multiply(np.r_[0.0, eta / tau], q), (k * error - d * eta + k * f) / tau

    q, eta = dmp.q_start.copy(), np.zeros(3)
    nodes = [q]
    for i in range(n):
        a_q, a_e = rates(q, eta, forcing[2 * i])
        b_q, b_e = rates(quat.normalise(q + 0.5 * h * a_q), eta + 0.5 * h * a_e, forcing[2 * i + 1])
        c_q, c_e = rates(quat.normalise(q + 0.5 * h * b_q), eta + 0.5 * h * b_e, forcing[2 * i + 1])
        d_q, d_e = rates(quat.normalise(q + h * c_q), eta + h * c_e, forcing[2 * i + 2])
        q = quat.normalise(q + h / 6 * (a_q + 2 * b_q + 2 * c_q + d_q))
        eta = eta + h / 6 * (a_e + 2 * b_e + 2 * c_e + d_e)
        nodes.append(q)
    return np.array(nodes)


def _best(action, repeat: int) -> float:
    return best_seconds(action, repeat) * 1000.0


def run(repeat: int, quick: bool = False) -> Iterator[BenchResult]:
    t, y = demo()
    dmp = JointDMP(6)
    value = _best(lambda: dmp.imitate(t, y), repeat * 4)
    baseline = _best(lambda: learn_per_sample(t, y, dmp), max(1, repeat // 2))
    error = float(np.max(np.abs(learn_per_sample(t, y, dmp) - dmp.weights_)) / np.max(np.abs(dmp.weights_)))
    yield BenchResult("learn_ms", value, "ms", "per_sample_python", baseline,
                      {"samples": len(t), "joints": 6, "bases": 50, "relative_weight_difference": error, "statistic": "best"})
    points = 1001 if quick else 10001
    dt = dmp.tau / (points - 1)
    value = _best(lambda: dmp.open_loop(dt=dt), repeat * 4)
    baseline = _best(lambda: plan_per_sample(dmp, dt, points - 1), max(1, repeat // 2))
    yield BenchResult(f"plan_{points}_points_ms", value, "ms", "per_sample_python", baseline,
                      {"points": points, "joints": 6, "bases": 50, "thesis_ros_service_ms": 68.0, "statistic": "best"})
    t, poses = cartesian_demo()
    goal = poses[-1].copy()
    goal[:3] += [0.1, 0.0, 0.0]
    goal[3:] = quat.multiply(quat.exp(np.array([0.0, 0.0, np.pi / 6])), goal[3:])
    for orientation in ("nonoscillating", "ude"):
        dmp = CartesianDMP(orientation=orientation).imitate(t, poses).configure(goal=goal)
        dt = dmp.dmp.tau / (points - 1)
        value = _best(lambda: dmp.open_loop(dt=dt), repeat * 4)
        extra = {}
        if orientation == "ude":
            times = np.arange(points) * dt
            name, baseline = "numpy_rk4_same_nodes", _best(lambda: ude_per_node_numpy(dmp, times), max(1, repeat // 2))
            nodes = ude_per_node_numpy(dmp, times)
            plan = dmp.open_loop(dt=times[-1] / (len(nodes) - 1))[1][:, 3:]  # sampled at the nodes
            extra["baseline_difference_rad"] = float(quat.angle_between(plan, nodes).max())
        else:
            name = "per_sample_python"
            baseline = _best(lambda: vectors_to_poses(plan_per_sample(dmp.dmp, dt, points - 1)[:, :6], dmp.q_start),
                             max(1, repeat // 2))
            # Semi-implicit Euler against the exact discretisation: the same motion to within its step.
            same = plan_per_sample(dmp.dmp, dt, points - 1)[:, :3] - dmp.open_loop(dt=dt)[1][:, :3]
            extra["baseline_difference_m"] = float(np.abs(same).max())
        yield BenchResult(f"cartesian_{orientation}_plan_{points}_points_ms", value, "ms", name, baseline,
                          {"points": points, "bases": 50, "goal_shift_m": 0.1, "goal_turn_deg": 30.0,
                           "issue_target_ms": 30.0, "statistic": "best"} | extra)
