"""Bench group ``motion``.

* ``learn_ms``: a joint DMP (6 joints, 50 bases) from 2,000 samples, against a per-sample Python
  implementation (basis activations and normal equations accumulated sample by sample).
* ``plan_10001_points_ms``: a 10,001-point open-loop plan, against per-sample Python integration
  (semi-implicit Euler, forcing term evaluated sample by sample). The thesis's ROS service took
  68 ms for 10,001 points.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kinteach_gui.bench.results import BenchResult, best_seconds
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
        f = (psi @ dmp.weights_.T) / psi.sum() * x
        zd = (dmp.k * (dmp.goal - y) - dmp.d * z - dmp.k * (dmp.goal - dmp.start) * x + dmp.k * f) / dmp.tau
        z = z + zd * dt
        y = y + z / dmp.tau * dt
        out[i + 1] = y
    return out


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
