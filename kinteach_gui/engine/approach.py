"""Slow point-to-point joint moves: the approach to a plan's start, jogging, going home.

Each is a quintic blend (rest to rest) timed so that no joint exceeds a fraction of its
velocity limit; like any plan it is validated and certified by the gate before it runs.
"""

from __future__ import annotations

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.robot.model import RobotModel

#: Fraction of the velocity limits for the move to a plan's start and for jogging.
APPROACH_SPEED = 0.2
#: The quintic blend's peak velocity is this many times its mean.
_QUINTIC_PEAK = 1.875
#: Peak acceleration of the quintic blend, in units of Δq / T² (10 / √3).
_QUINTIC_PEAK_ACCELERATION = 10.0 / np.sqrt(3.0)


def point_to_point(model: RobotModel, q_from: np.ndarray, q_to: np.ndarray, speed: float = APPROACH_SPEED,
                   dt: float = 0.01, limit: float = 1.0) -> JointPlan:
    """A rest-to-rest quintic move from ``q_from`` to ``q_to`` (n_joints,) [rad], at least 1 s long.

    ``speed`` is the fraction (0, 1] of each joint's velocity limit its peak velocity may reach, and of its
    acceleration limit its peak acceleration; ``limit`` the cell's speed limit, the share (0, 1] of the rated
    limits both are of.
    """
    q_from, q_to = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    if q_from.shape != (model.dof,) or q_to.shape != (model.dof,):
        raise InputError(f"a move of {model.id} needs {model.dof} joint values at each end")
    if not (np.all(np.isfinite(q_from)) and np.all(np.isfinite(q_to))):
        raise InputError("a move's joint values must be finite numbers [rad]")
    if not (0.0 < speed <= 1.0):
        raise InputError(f"the move's speed must be a fraction in (0, 1] of the velocity limits, got {speed}")
    delta = np.abs(q_to - q_from)
    if not (0.0 < limit <= 1.0):
        raise InputError(f"the cell's speed limit is a share in (0, 1] of the rated limits, got {limit}")
    duration = max(1.0, float(np.max(_QUINTIC_PEAK * delta / (speed * limit * model.velocity_limits))),
                   float(np.sqrt(np.max(_QUINTIC_PEAK_ACCELERATION * delta / (speed * limit * model.acceleration_limits)))))
    t = np.arange(0.0, duration + dt / 2, dt)
    s = t / t[-1]
    blend = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    return JointPlan(t, q_from + (q_to - q_from) * blend, model.joint_names)
