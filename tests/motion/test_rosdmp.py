"""ROS-DMP compatibility: the thesis's motion files replay their demonstrations, as the original planned."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion.joint_dmp import JointDMP
from kinteach_gui.motion.rosdmp import RosDMP
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.thesis_motion import load_thesis_motion
from tests.conftest import shared_fixture
from tests.storage.helpers import UR

BAGS = ["Pick_and_place_1", "polyscope_smooth_pick_place"]


def straightforward_plan(weights, k, d, x0, goal, tau, dt, integrate_iter=1):
    """The ROS DMP planning equations, one scalar at a time (an independent reference)."""
    alpha = -math.log(0.01)
    plan = []
    x, v = list(x0), [0.0] * len(x0)
    t = 0.0
    while t < tau:
        for i in range(len(x0)):
            sub = dt / integrate_iter
            for it in range(integrate_iter):
                s = math.exp(-(alpha / tau) * (t + sub * it))
                u = t / tau
                f = 0.0 if u >= 1.0 else sum(w * math.cos(math.pi * j * u) for j, w in enumerate(weights[i])) * s
                v_dot = (k[i] * ((goal[i] - x[i]) - (goal[i] - x0[i]) * s + f) - d[i] * v[i]) / tau
                x_dot = v[i] / tau
                v[i] += v_dot * sub
                x[i] += x_dot * sub
        t += dt
        plan.append(list(x))
    return np.array(plan)


@pytest.fixture(scope="module", params=BAGS)
def thesis(request):
    name = request.param
    return name, load_thesis_motion(shared_fixture(f"roy_dmp/{name}.bag.yaml")), load_demonstration(shared_fixture(f"roy_dmp/{name}.bag"), UR)


def replay(motion) -> RosDMP:
    dmp = RosDMP.from_params(motion.weights, motion.start, motion.goal, motion.duration, motion.parameters)
    return dmp


def test_a_thesis_motion_replays_its_bag(thesis) -> None:
    name, motion, demo = thesis
    times, plan = replay(motion).open_loop(0.008)
    assert times[0] == pytest.approx(0.008)  # the original's first point is one step in
    n = min(len(plan), len(demo.positions) - 1)
    rms = np.sqrt(np.mean((plan[:n] - demo.positions[1 : n + 1]) ** 2))
    assert rms < 0.005, f"{name}: {rms * 1000:.2f} mrad"


@pytest.mark.parametrize("integrate_iter", [1, 3])
def test_the_vectorised_plan_equals_the_straightforward_equations(thesis, integrate_iter: int) -> None:
    _, motion, _ = thesis
    dmp = replay(motion)
    dmp.integrate_iter = integrate_iter
    _, plan = dmp.open_loop(0.008)
    reference = straightforward_plan(motion.weights, dmp.k, dmp.d, motion.start, motion.goal, motion.duration, 0.008, integrate_iter)
    assert plan.shape == reference.shape
    np.testing.assert_allclose(plan, reference, rtol=0, atol=1e-9)


def test_learning_reproduces_the_thesis_weights(thesis) -> None:
    _, motion, demo = thesis
    # The thesis rebuilt its demo times as 0.008 i before learning (fixtures README).
    learned = RosDMP(6).imitate(0.008 * np.arange(len(demo.positions)), demo.positions)
    np.testing.assert_allclose(learned.weights_, motion.weights, rtol=0, atol=1e-8)


def test_the_joint_dmp_is_at_least_as_faithful_as_the_thesis(thesis, capsys) -> None:
    name, motion, demo = thesis
    _, ros_plan = replay(motion).open_loop(0.008)
    n = min(len(ros_plan), len(demo.positions) - 1)
    ros_rms = np.sqrt(np.mean((ros_plan[:n] - demo.positions[1 : n + 1]) ** 2))
    dmp = JointDMP(6).imitate(demo.times, demo.positions)  # K = 100, D = 20, 50 bases
    times, plan = dmp.configure(start=demo.positions[0], goal=demo.positions[-1], tau=demo.duration).open_loop()
    reference = np.column_stack([np.interp(times, demo.times, demo.positions[:, j]) for j in range(6)])
    joint_rms = np.sqrt(np.mean((plan - reference) ** 2))
    with capsys.disabled():
        print(f"\n{name}: joint DMP RMS {joint_rms * 1000:.2f} mrad, thesis ROS-DMP replay RMS {ros_rms * 1000:.2f} mrad")
    assert joint_rms <= ros_rms


def test_goal_threshold_extends_the_plan() -> None:
    t = np.linspace(0, 2, 251)
    y = np.column_stack([np.sin(np.pi * t / 4) ** 2])
    dmp = RosDMP(1).imitate(t, y)
    dmp.configure(goal=[2.0])  # far away: not reached by τ
    short_times, _ = dmp.open_loop(0.008)
    dmp.goal_thresh = np.array([1e-3])
    times, plan = dmp.open_loop(0.008)
    assert times[-1] > short_times[-1] and abs(plan[-1, 0] - 2.0) <= 1e-3


def test_learning_on_sample_indices_is_offered_as_the_original(thesis) -> None:
    """`learn --stamps index` is what the thesis did; the recorded stamps give other weights."""
    from kinteach_gui.teaching.learning import LearnParameters, learn

    _, motion, demo = thesis
    index = learn(demo, LearnParameters("rosdmp", n_bases=50, k=100.0, d=20.0, stamps="index")).motion
    np.testing.assert_allclose(index.weights, motion.weights, rtol=0, atol=1e-8)
    assert "sample index" in index.notes
    recorded = learn(demo, LearnParameters("rosdmp", n_bases=50, k=100.0, d=20.0)).motion
    assert np.abs(recorded.weights - motion.weights).max() > 1e-3
    with pytest.raises(InputError, match="ROS-DMP formulation's"):
        LearnParameters("joint", stamps="index").check()


def test_a_planned_thesis_motion_keeps_the_servers_timing(thesis) -> None:
    """The server's first point is one step after the start: a plan used to label it t = 0 (8 ms early)."""
    from kinteach_gui.teaching.planning import PlanRequest, plan_motion

    _, motion, _ = thesis
    server_times, server = replay(motion).open_loop(0.008)
    plan = plan_motion(motion, PlanRequest(dt=0.008))
    np.testing.assert_array_equal(plan.positions[0], motion.start)
    np.testing.assert_allclose(plan.times[1:], server_times, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(plan.positions[1:], server)
