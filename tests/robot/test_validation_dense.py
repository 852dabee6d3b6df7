"""The validator against an independent dense check: every pair's distance every ≤ 0.5 mm of motion.

Random slow plans of a UR5 in a cell with an obstacle in reach. The validator's verdict, its
first violation (time within one dense step, the same pair) and its smallest clearance (a proven
lower bound: never above the dense minimum) must agree with what the dense check finds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinteach_gui.core.plan import JointPlan
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import scene_from_dict
from kinteach_gui.robot.validation import PlanValidator

pytestmark = pytest.mark.slow

UR5 = load_robot("ur5")
SCENE = scene_from_dict({"schema_version": 1, "table": {"size": [1.2, 1.2]},
                         "obstacles": [{"name": "post", "type": "box", "size": [0.12, 0.12, 0.5], "xyz": [0.45, 0.1, 0.25]}]})
VALIDATOR = PlanValidator(UR5, SCENE)
STEP_M = 0.0005  # the dense check's largest motion of any pair between two of its samples


def dense(plan: JointPlan):
    """Every pair's distance at sub-samples ≤ `STEP_M` apart: (times, pair names, distances (M, pairs), dt per sample)."""
    options = VALIDATOR.options
    world = VALIDATOR.world
    pairs = VALIDATOR._distances
    weights = np.array([p.pair.weights for p in pairs])
    times, rows, steps = [], [], []
    q, t = plan.positions, plan.times
    for k in range(len(t) - 1):
        bound = float(np.max(weights @ np.abs(q[k + 1] - q[k])))
        n = max(1, math.ceil(bound / STEP_M))
        for s in np.linspace(0.0, 1.0, n + 1)[:-1] if k < len(t) - 2 else np.linspace(0.0, 1.0, n + 1):
            rotation, position = VALIDATOR._frames_at(q[k] + s * (q[k + 1] - q[k]))
            rows.append([pd(world.object_pose(pd.pair.a, rotation, position, 0),
                            world.object_pose(pd.pair.b, rotation, position, 0))[0] for pd in pairs])
            times.append(t[k] + s * (t[k + 1] - t[k]))
            steps.append((t[k + 1] - t[k]) / n)
    need = np.array([options.clearance_for(p.pair) for p in pairs])
    return np.array(times), [p.pair.names for p in pairs], np.array(rows), np.array(steps), need


offsets = st.lists(st.floats(-0.9, 0.9), min_size=6, max_size=6)


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(offsets, min_size=2, max_size=3))
def test_verdict_first_contact_and_clearance_agree_with_a_dense_check(waypoints) -> None:
    q = UR5.home + np.array(waypoints) * np.array([1.0, 0.6, 0.6, 1.0, 1.0, 1.0])
    plan = JointPlan(np.arange(len(q)) * 20.0, q, UR5.joint_names)  # slow: velocity and acceleration never bind
    report = VALIDATOR.validate(plan)
    if report.violations and report.first_violation.kind.value in ("joint_limit", "workspace"):
        return
    times, names, distances, steps, need = dense(plan)
    resolution = VALIDATOR.options.resolution_m
    closer = distances <= need + resolution + STEP_M  # (M, pairs): within the validator's tolerance (plus one dense step)
    inside = np.flatnonzero((distances < need).any(axis=1))  # truly closer than required
    hit = np.flatnonzero(closer.any(axis=1))
    true_min = float(distances.min())
    if report.ok:
        # Passing: never when a pair truly comes closer than required (by more than the dense step), and the
        # proven clearance is a lower bound of the dense minimum.
        assert not (distances < need - STEP_M).any(), f"dense: too close at t = {times[inside[0]]:.4f} s"
        assert report.min_clearance_m <= true_min + 1e-9, (report.min_clearance_m, true_min)
        return
    assert hit.size, f"the validator failed a plan the dense check finds clear: {report.first_violation}"
    first = hit[0]
    violation = report.first_violation
    step = steps[max(first - 1, 0)]
    # First contact: the validator flags a pair within `resolution` of its required clearance and proves it
    # was farther than required before. So the time it names lies between the first dense sub-sample within
    # the tolerance band and the first one truly closer than required, each within one dense step.
    latest = times[inside[0]] if inside.size else times[hit[-1]]
    assert times[first] - step - 1e-9 <= violation.time <= latest + step + 1e-9, \
        (violation.time, times[first], latest, step)
    # The same pair, unless another pair also enters the band in that interval (then either is the first).
    window = (times >= times[first] - step - 1e-9) & (times <= latest + step + 1e-9)
    candidates = {names[j] for j in np.flatnonzero(closer[window].any(axis=0))}
    assert violation.pair in candidates, (violation.pair, candidates)
