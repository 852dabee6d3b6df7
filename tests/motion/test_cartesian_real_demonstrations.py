"""The Cartesian formulation on real UR3 demonstrations: the taught IK branch, the path, a moved
goal, a turned goal, and τ as the duration."""

from __future__ import annotations

import re

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.transforms import matrices_to_poses
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene
from kinteach_gui.robot.validation import validate_plan
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.motion_file import load_motion, save_motion
from kinteach_gui.teaching.learning import LearnParameters, learn
from kinteach_gui.teaching.planning import PathOutOfReach, PlanRequest, plan_timed
from kinteach_gui.teaching.primitives import primitive_from_motion
from tests.conftest import shared_fixture

BAGS = ("Pick_and_place_1.bag", "polyscope_smooth_pick_place.bag")
MODEL, SCENE = load_robot("ur3"), default_scene()


def _tcp(q: np.ndarray) -> np.ndarray:
    return matrices_to_poses(tcp_poses(MODEL, q, SCENE.flange_T_tcp, SCENE.world_T_base))


@pytest.fixture(scope="module", params=BAGS)
def learned(request):
    demo = load_demonstration(shared_fixture(f"roy_dmp/{request.param}"), MODEL.joint_names)
    return demo, learn(demo, LearnParameters("cartesian"), MODEL, SCENE).motion


def test_the_motion_keeps_the_demonstrations_start_joints(learned, tmp_path) -> None:
    demo, motion = learned
    np.testing.assert_array_equal(motion.start_joints, demo.positions[0])
    again = load_motion(save_motion(motion, tmp_path / "m.yaml"))
    np.testing.assert_array_equal(again.start_joints, demo.positions[0])


def test_a_plan_to_its_own_goal_starts_in_the_taught_branch_and_follows_the_demonstration(learned) -> None:
    """IK used to start from the robot's home: 3.1–6.8 rad from the recorded start joints."""
    demo, motion = learned
    planned = plan_timed(motion, PlanRequest(), MODEL, SCENE)
    plan = planned.plan
    assert np.abs(plan.positions[0] - demo.positions[0]).max() < 0.05
    demonstrated, planned_tcp = _tcp(demo.positions), _tcp(plan.positions)
    at_demo_times = np.column_stack([np.interp(demo.times - demo.times[0], plan.times, planned_tcp[:, j]) for j in range(3)])
    rms = np.sqrt(np.mean(np.sum((at_demo_times - demonstrated[:, :3]) ** 2, axis=1)))
    assert rms < 3e-3
    assert plan.duration == pytest.approx(motion.duration, abs=2 * motion.parameters["dt"]) and not planned.notes


def test_a_goal_moved_10_cm_plans_checks_and_arrives(learned) -> None:
    _, motion = learned
    goal = primitive_from_motion(motion).goal_pose_.copy()
    goal[0] -= 0.10
    planned = plan_timed(motion, PlanRequest(goal=goal), MODEL, SCENE)
    report = validate_plan(planned.plan, MODEL, SCENE)
    assert report.ok, report.first_violation
    end = _tcp(planned.plan.positions[-1:])[0]
    assert np.linalg.norm(end[:3] - goal[:3]) < 1e-3
    assert np.degrees(quat.angle_between(end[3:], goal[3:])) < 0.5


@pytest.mark.parametrize("degrees", [20.0, 45.0])
def test_a_turned_goal_is_reached_in_orientation_too_at_tau(learned, degrees: float) -> None:
    """A plan used to end on position alone: 0.68° / 1.53° short of a goal turned 20° / 45°."""
    _, motion = learned
    goal = primitive_from_motion(motion).goal_pose_.copy()
    half = np.radians(degrees) / 2
    goal[3:] = quat.multiply([np.cos(half), 0.0, 0.0, np.sin(half)], goal[3:])
    # Without τ it keeps the demonstration's pace and arrives later, and says when.
    own_pace = plan_timed(motion, PlanRequest(goal=goal), MODEL, SCENE)
    assert own_pace.plan.duration > 1.05 * motion.duration and "give τ to make it that long" in own_pace.notes[0]
    # With τ, τ is the duration: the motion is run faster to arrive then, and the plan says so.
    planned = plan_timed(motion, PlanRequest(goal=goal, tau=motion.duration), MODEL, SCENE)
    for plan in (own_pace.plan, planned.plan):
        end = _tcp(plan.positions[-1:])[0]
        assert np.linalg.norm(end[:3] - goal[:3]) < 1e-3
        assert np.degrees(quat.angle_between(end[3:], goal[3:])) < 0.5
    assert planned.plan.duration == pytest.approx(motion.duration, rel=0.01)
    assert planned.time_constant < planned.tau and "to arrive at τ" in planned.notes[0]


def test_the_ik_seed_can_be_chosen(learned) -> None:
    demo, motion = learned
    other = demo.positions[0].copy()
    other[5] += 2 * np.pi  # the same pose, the last wrist a turn further
    if other[5] > MODEL.upper[5]:
        other[5] -= 4 * np.pi
    plan = plan_timed(motion, PlanRequest(ik_seed=other), MODEL, SCENE).plan
    assert np.abs(plan.positions[0] - other).max() < 0.05
    with pytest.raises(InputError, match="IK seed must be 6 joint positions"):
        plan_timed(motion, PlanRequest(ik_seed=np.zeros(5)), MODEL, SCENE)


def _distance_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Largest-joint distance [rad] of each point (M, n) from the nearest sample of ``path`` (N, n)."""
    return np.array([np.min(np.max(np.abs(path - p), axis=1)) for p in points])


@pytest.mark.parametrize("bag", BAGS)
@pytest.mark.parametrize("turn_at", [0.3, 0.5])
def test_turning_back_part_way_stays_on_the_demonstrated_path(bag: str, turn_at: float) -> None:
    """The backward DMP is fit to the forward one's replay, so a switch lands on its own path
    (fit to the reversed demonstration, it left the path by up to 3.6× the reproduction error)."""
    from kinteach_gui.motion.reversible_dmp import ReversibleDMP

    demo = load_demonstration(shared_fixture(f"roy_dmp/{bag}"), MODEL.joint_names)
    dmp = ReversibleDMP(6).imitate(demo.times, demo.positions)
    _, forward = dmp.forward.open_loop()
    reproduction = _distance_to_path(forward[::4], demo.positions).max()
    dt = dmp.forward.period_
    steps = int(turn_at * dmp.forward.tau / dt)
    for _ in range(steps):
        dmp.step(dt)
    back = np.array([dmp.step(dt, nu=-1.0)[0] for _ in range(int(1.6 * steps) + 200)])
    assert _distance_to_path(back[::4], demo.positions).max() <= 1.5 * reproduction
    assert np.abs(back[-1] - demo.positions[0]).max() < 2e-3


def test_a_reversible_motion_retracts_with_its_backward_dmp_from_where_the_robot_stopped(tmp_path) -> None:
    """``--reverse`` used to reverse the forward plan's samples: it needs the robot at the goal."""
    demo = load_demonstration(shared_fixture("roy_dmp/polyscope_smooth_pick_place.bag"), MODEL.joint_names)
    motion = learn(demo, LearnParameters("reversible"), MODEL, SCENE).motion
    forward = plan_timed(motion, PlanRequest(), MODEL, SCENE).plan
    stopped = forward.positions[len(forward.times) // 2]  # halfway
    planned = plan_timed(motion, PlanRequest(retrace_from=stopped, reverse=True), MODEL, SCENE)
    back = planned.plan
    assert "from 50% of the way along" in planned.notes[0]
    np.testing.assert_allclose(back.positions[0], stopped, atol=1e-12)
    assert np.abs(back.positions[-1] - demo.positions[0]).max() <= 2e-3
    assert _distance_to_path(back.positions[::8], forward.positions).max() < 0.02
    assert not np.array_equal(back.positions, forward.positions[::-1])
    report = validate_plan(back, MODEL, SCENE)
    assert report.ok, report.first_violation  # from rest, within the limits
    with pytest.raises(InputError, match=r"rad from the motion's path \(at most 0\.02\)"):
        plan_timed(motion, PlanRequest(retrace_from=stopped + np.array([0.1, 0, 0, 0, 0, 0]), reverse=True), MODEL, SCENE)
    # From the end of a forward plan to a new start and goal (it runs faster to arrive at τ): back on that path.
    start, goal = demo.positions[0] + 0.2, demo.positions[-1] - 0.1
    moved = plan_timed(motion, PlanRequest(start=start, goal=goal), MODEL, SCENE).plan
    back = plan_timed(motion, PlanRequest(start=start, goal=goal, reverse=True), MODEL, SCENE).plan
    np.testing.assert_allclose(back.positions[0], moved.positions[-1], atol=1e-12)
    assert np.abs(back.positions[-1] - start).max() <= 2e-3
    assert _distance_to_path(back.positions[::8], moved.positions).max() < 0.02
    with pytest.raises(InputError, match="nothing to retrace"):
        plan_timed(motion, PlanRequest(retrace_from=forward.positions[0], reverse=True), MODEL, SCENE)


def test_a_robot_a_hair_from_the_start_retracts_from_the_end_or_is_told_there_is_nothing_to_retrace() -> None:
    """A finished retrace leaves the robot a few µrad from the start, on sample 2–40 of a path that
    starts from rest: that used to plan a 'retrace' that did not move."""
    demo = load_demonstration(shared_fixture("roy_dmp/polyscope_smooth_pick_place.bag"), MODEL.joint_names)
    motion = learn(demo, LearnParameters("reversible"), MODEL, SCENE).motion
    forward = plan_timed(motion, PlanRequest(), MODEL, SCENE).plan
    near_start = forward.positions[0] + 1e-5
    planned = plan_timed(motion, PlanRequest(retrace_from=near_start, reverse=True, end_when_off_path=True), MODEL, SCENE)
    assert "the retrace starts at the path's end" in planned.notes[-1]
    np.testing.assert_allclose(planned.plan.positions[0], forward.positions[-1], atol=1e-12)
    with pytest.raises(InputError, match="nothing to retrace"):
        plan_timed(motion, PlanRequest(retrace_from=near_start, reverse=True), MODEL, SCENE)


def test_a_goal_out_of_reach_names_the_part_of_the_path_and_a_shift_that_stays_within_reach(learned) -> None:
    """+10 cm in x stretches the path past the UR3's edge (it used to name one intermediate pose)."""
    _, motion = learned
    own = primitive_from_motion(motion).goal_pose_
    goal = own.copy()
    goal[0] += 0.10
    with pytest.raises(PathOutOfReach) as caught:
        plan_timed(motion, PlanRequest(goal=goal), MODEL, SCENE)
    problem = caught.value
    assert 0 < problem.first <= problem.last < len(problem.poses) and problem.poses.shape[1] == 7
    assert "leaves the ur3's reach from" in str(problem) and "a slower τ does not change the path" in str(problem)
    shift = problem.fitting_goal[0] - own[0]
    assert 0.0 < shift < 0.10 and f"the goal {shift * 100:.1f} cm instead of 10.0 cm" in str(problem)
    plan_timed(motion, PlanRequest(goal=problem.fitting_goal), MODEL, SCENE)  # plans: within reach


def test_a_start_out_of_reach_gets_a_start_that_stays_within_reach(learned) -> None:
    _, motion = learned
    start = primitive_from_motion(motion).start_pose_.copy()
    start[0] -= 0.20
    with pytest.raises(PathOutOfReach) as caught:
        plan_timed(motion, PlanRequest(start=start), MODEL, SCENE)
    problem = caught.value
    assert problem.fitting_goal is None and problem.fitting_start is not None
    assert f"start {np.round(problem.fitting_start, 4).tolist()}" in str(problem)  # the advice names it
    plan_timed(motion, PlanRequest(start=problem.fitting_start), MODEL, SCENE)


def test_a_motion_without_its_demonstrations_joints_says_where_ik_starts(learned) -> None:
    _, motion = learned
    from dataclasses import replace

    old = replace(motion, start_joints=None)  # a motion file from before they were kept
    planned = plan_timed(old, PlanRequest(), MODEL, SCENE)
    assert any("IK starts from the ur3's home" in note for note in planned.notes)
    wrong = replace(motion, start_joints=motion.start_joints[:5])
    assert any("keeps 5 start joints, the ur3 has 6" in note for note in plan_timed(wrong, PlanRequest(), MODEL, SCENE).notes)
    with pytest.raises(InputError, match="IK seed's shoulder_pan_joint is 100 rad, outside the ur3's limits"):
        plan_timed(motion, PlanRequest(ik_seed=np.array([100.0, 0, 0, 0, 0, 0])), MODEL, SCENE)


def _speed_up(motion, goal) -> float:
    """How much faster than its time constant a plan to ``goal`` runs to arrive at the motion's duration."""
    planned = plan_timed(motion, PlanRequest(goal=goal, tau=motion.duration), MODEL, SCENE)
    return planned.tau / planned.time_constant


def test_the_pace_of_a_joint_plan_is_continuous_in_the_goal() -> None:
    """Fit freely, a goal 57.5 mrad away arrived at 1.00 τ and one 60 mrad away at 1.30 τ: the DMP was
    still moving at τ with the recording's end noise and wandered off the goal and back after it."""
    demo = load_demonstration(shared_fixture("roy_dmp/Pick_and_place_1.bag"), MODEL.joint_names)
    motion = learn(demo, LearnParameters("joint"), MODEL, SCENE).motion
    factors = [_speed_up(motion, motion.goal + shift) for shift in np.arange(0.050, 0.0701, 0.0025)]
    assert np.max(np.abs(np.diff(factors))) < 0.02, np.round(factors, 3)
    assert factors[-1] > 1.01  # far enough to need a faster run: the test looks where the jump was


def test_the_pace_of_a_cartesian_plan_is_continuous_in_a_turned_goal(learned) -> None:
    """Fit freely, a goal turned 3.00° arrived at 1.000 τ and 3.25° at 1.380 τ (Pick_and_place_1);
    3.50° and 3.75° at 1.00 and 1.205 τ (polyscope)."""
    _, motion = learned
    own = primitive_from_motion(motion).goal_pose_

    def turned(degrees: float) -> np.ndarray:
        goal = own.copy()
        goal[3:] = quat.multiply([np.cos(np.radians(degrees) / 2), 0.0, 0.0, np.sin(np.radians(degrees) / 2)], own[3:])
        return goal

    factors = [_speed_up(motion, turned(degrees)) for degrees in np.arange(3.0, 4.51, 0.25)]
    assert np.max(np.abs(np.diff(factors))) < 0.03, np.round(factors, 3)
    assert factors[-1] > 1.01


def test_a_retrace_starts_on_the_pass_the_robot_stopped_on_where_the_path_passes_twice() -> None:
    """Down to the place and back up passes the same joints twice (Pick_and_place_1, at 74 % and 94 % of
    the way): the sample nearest to where the robot stopped may be on the other pass."""
    demo = load_demonstration(shared_fixture("roy_dmp/Pick_and_place_1.bag"), MODEL.joint_names)
    motion = learn(demo, LearnParameters("reversible"), MODEL, SCENE).motion
    path = plan_timed(motion, PlanRequest(), MODEL, SCENE).plan.positions
    last = len(path) - 1
    i, j = _double_pass(path)
    stopped = path[i] + 0.9 * (path[j] - path[i])  # stopped on the later pass, a few mrad off it toward the first
    guessed = plan_timed(motion, PlanRequest(retrace_from=stopped, reverse=True), MODEL, SCENE)
    assert "the path passes the robot's joints at" in guessed.notes[-1]
    told = plan_timed(motion, PlanRequest(retrace_from=stopped, reverse=True, retrace_progress=i / last), MODEL, SCENE)
    share = lambda planned: float(re.search(r"from (\d+)% of the way along", planned.notes[0]).group(1)) / 100  # noqa: E731
    assert abs(share(told) - i / last) <= 0.02 and len(told.notes) == 1
    assert abs(share(guessed) - j / last) <= 0.02
    assert abs(told.plan.duration - guessed.plan.duration) > 0.1 * told.plan.duration  # the loop between the passes
    with pytest.raises(InputError, match="a share of the path from 0 to 1"):
        plan_timed(motion, PlanRequest(retrace_from=stopped, reverse=True, retrace_progress=1.5), MODEL, SCENE)


def _double_pass(path: np.ndarray) -> tuple[int, int]:
    """A sample i on the way back up and j on the way down, 4–20 mrad apart, both clear of the start."""
    last = len(path) - 1
    gaps = np.max(np.abs(path[:, None, :] - path[None, :, :]), axis=2)
    index = np.arange(len(path))
    later, earlier = np.nonzero((gaps > 0.004) & (gaps < 0.02) & (index[:, None] - index > 0.2 * last)
                                & (gaps[:, :1] > 0.006) & (gaps[:1, :] > 0.005))
    return int(later[0]), int(earlier[0])


def test_the_stopped_runs_progress_is_read_on_the_path_when_the_motion_runs_at_a_taught_speed() -> None:
    """The Execute tab's share is of the plan it ran, re-timed by the motion's speed profile: it was read
    as a share of the path (a stop at 60 % of the plan is at 37 % of the path with a 0.5×/2× profile)."""
    import dataclasses

    demo = load_demonstration(shared_fixture("roy_dmp/Pick_and_place_1.bag"), MODEL.joint_names)
    learned = learn(demo, LearnParameters("reversible"), MODEL, SCENE).motion
    profile = [1.0] * 30 + [2.0] * 40 + [0.5] * 30  # faster, then slower, along the path
    motion = dataclasses.replace(learned, parameters=learned.parameters | {"speed_profile": profile})
    path = plan_timed(motion, PlanRequest(speed_profile=False), MODEL, SCENE).plan.positions
    ran = plan_timed(motion, PlanRequest(), MODEL, SCENE).plan.positions
    i, j = _double_pass(path)
    last = len(path) - 1
    k = int(np.argmin(np.max(np.abs(ran - path[i]), axis=1)))  # where the run was when it stopped
    stopped = path[i] + 0.9 * (path[j] - path[i])
    told = plan_timed(motion, PlanRequest(retrace_from=stopped, reverse=True, retrace_progress=k / (len(ran) - 1)),
                      MODEL, SCENE)
    share = float(re.search(r"from (\d+)% of the way along", told.notes[0]).group(1)) / 100
    assert abs(share - i / last) <= 0.02 and len(told.notes) == 1, told.notes
    assert abs(k / (len(ran) - 1) - i / last) > 0.05  # the plan's share and the path's differ here


def test_a_retrace_progress_on_a_path_of_a_few_samples_and_a_pause_are_no_passes() -> None:
    demo = load_demonstration(shared_fixture("roy_dmp/Pick_and_place_1.bag"), MODEL.joint_names)
    motion = learn(demo, LearnParameters("reversible"), MODEL, SCENE).motion
    short = plan_timed(motion, PlanRequest(tau=5.0, dt=0.5), MODEL, SCENE).plan.positions  # 11 samples
    planned = plan_timed(motion, PlanRequest(tau=5.0, dt=0.5, retrace_from=short[7], reverse=True, retrace_progress=0.5),
                         MODEL, SCENE)
    assert "retraces the path back to the start" in planned.notes[0]  # it used to raise on an empty window
    # The first 21 % barely moves (4.7 mrad): a robot stopped there is not on a second pass of the path.
    path = plan_timed(motion, PlanRequest(), MODEL, SCENE).plan.positions
    early = int(0.2 * (len(path) - 1))
    k = int(np.argmax(np.max(np.abs(path[:early] - path[0]), axis=1)))
    planned = plan_timed(motion, PlanRequest(retrace_from=path[k], reverse=True), MODEL, SCENE)
    assert len(planned.notes) == 1, planned.notes
