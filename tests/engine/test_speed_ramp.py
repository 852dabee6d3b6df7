"""The live speed override and a jog's release, cycle by cycle: never past the acceleration limits, and a
released jog stays released (the tracker driven by an arm that follows its reference exactly)."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.backends.protocol import Mode, RobotState
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.events import RunKind, RunOutcome
from kinteach_gui.engine.jogging import joint_jog_path, timed_path
from kinteach_gui.engine.tracker import JointTracker, SpeedRamp, TrackingLimits
from kinteach_gui.robot.model import load_robot

UR5E = load_robot("ur5e")
RATE_HZ = 500.0


def follow(tracker: JointTracker, q0: np.ndarray, at: dict[int, callable], cycles: int = 20000) -> np.ndarray:
    """The references of every cycle (M, n_joints), calling ``at[k](tracker)`` before cycle k."""
    zero, q, t, out = np.zeros(UR5E.dof), q0.copy(), 0.0, [q0.copy()]
    for k in range(cycles):
        if k in at:
            at[k](tracker)
        target = tracker.step(RobotState(t, q, zero, np.zeros(7), zero, Mode.TRACKING))
        if target is None:
            return np.array(out)
        q = target.q
        out.append(q.copy())
        t += 1.0 / RATE_HZ
    raise AssertionError("the run did not end")


def peak_acceleration(references: np.ndarray) -> float:
    """The largest |q̈| / limit of the references, by differences over 20 ms: two of the plan's 10 ms samples
    (over a shorter span the streamed reference, linear between samples, shows each sample's velocity step)."""
    every = 10
    q = references[::every]
    acceleration = np.diff(q, 2, axis=0) / (every / RATE_HZ) ** 2
    return float(np.max(np.abs(acceleration) / UR5E.acceleration_limits))


def trapezoid(share: float) -> JointPlan:
    """Shoulder pan from rest at ``share`` of its acceleration limit for 0.3 s, 0.6 s at constant speed, to rest
    in 0.3 s; sampled every 10 ms."""
    a, ramp, cruise = share * UR5E.acceleration_limits[0], 0.3, 0.6
    t = np.arange(0.0, 2 * ramp + cruise + 1e-9, 0.01)
    v = a * ramp
    x = np.where(t <= ramp, 0.5 * a * t**2,
                 np.where(t <= ramp + cruise, 0.5 * v * ramp + v * (t - ramp),
                          0.5 * v * ramp + v * cruise + v * (t - ramp - cruise) - 0.5 * a * (t - ramp - cruise) ** 2))
    positions = np.repeat(UR5E.home[None], len(t), axis=0)
    positions[:, 0] += x
    return JointPlan(t, positions, UR5E.joint_names)


@pytest.mark.parametrize(("cycle", "speed", "slower"), [
    (60, 0.05, True),  # while it accelerates at 95 % of the limit: the change waits for the constant-speed part
    (200, 0.05, True),  # at constant speed: at once
    (300, 0.3, True),
    (470, 0.1, False),  # while it decelerates at 95 %: no headroom left before the end, so no change
])
def test_an_override_never_takes_the_plan_past_its_acceleration_limits(cycle: int, speed: float, slower: bool) -> None:
    plan = trapezoid(0.95)
    ramp = SpeedRamp(plan, UR5E.acceleration_limits)
    tracker = JointTracker(1, RunKind.PLAN, plan, 1.0, RATE_HZ, TrackingLimits(), ramp)
    references = follow(tracker, UR5E.home, {cycle: lambda tr: tr.set_speed(speed)})
    assert tracker.outcome is RunOutcome.COMPLETED
    # A fixed ramp (half the limit over the plan's fastest speed) gave 1.2–1.4× the limit here.
    assert peak_acceleration(references) <= 1.0
    unchanged = follow(JointTracker(2, RunKind.PLAN, plan, 1.0, RATE_HZ, TrackingLimits(), ramp), UR5E.home, {})
    assert (len(references) > len(unchanged) + 50) is slower


def test_where_the_plan_has_headroom_the_speed_changes_within_a_fraction_of_a_second() -> None:
    plan = timed_path(UR5E, joint_jog_path(UR5E, UR5E.home, 0, np.radians(90), 0.01), 0.2)
    ramp = SpeedRamp(plan, UR5E.acceleration_limits)
    cruise = ramp.rate(len(plan.times) // 2, 1.0)
    assert 1.0 < cruise <= 10.0  # from full speed to rest in well under a second
    tracker = JointTracker(1, RunKind.MOVE, plan, 1.0, RATE_HZ, TrackingLimits(), ramp)
    references = follow(tracker, UR5E.home, {500: lambda tr: tr.set_speed(0.25)})
    assert peak_acceleration(references) <= 1.0


def test_a_released_jog_ignores_a_later_speed_change_and_halts() -> None:
    plan = timed_path(UR5E, joint_jog_path(UR5E, UR5E.home, 0, np.radians(90), 0.01), 0.2)
    tracker = JointTracker(1, RunKind.MOVE, plan, 1.0, RATE_HZ, TrackingLimits(), SpeedRamp(plan, UR5E.acceleration_limits))
    references = follow(tracker, UR5E.home, {250: JointTracker.release, 260: lambda tr: tr.set_speed(1.0)})
    assert tracker.outcome is RunOutcome.RELEASED
    turned = np.degrees(references[-1, 0] - UR5E.home[0])
    assert 1.0 < turned < 30.0  # it went on the whole 90° when the speed change undid the release
    assert peak_acceleration(references) <= 1.0
