"""Cartesian DMP (global vs classical scaling, two orientation models) and the reversible DMP."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.motion.cartesian_dmp import CartesianDMP, rotation_between
from kinteach_gui.motion.reversible_dmp import ReversibleCartesianDMP, ReversibleDMP

T = np.linspace(0.0, 4.0, 1000)
S = T / 4.0
BLEND = 10 * S**3 - 15 * S**4 + 6 * S**5


def planar_poses(z: float = 0.2) -> np.ndarray:
    """A path with a loop in the plane z = const, orientation turning about z."""
    p = np.column_stack([0.3 * BLEND + 0.05 * np.sin(4 * np.pi * BLEND), 0.1 * np.sin(2 * np.pi * BLEND), np.full_like(BLEND, z)])
    angle = np.pi / 3 * BLEND
    q = np.column_stack([np.cos(angle / 2), np.zeros_like(angle), np.zeros_like(angle), np.sin(angle / 2)])
    return np.column_stack([p, q])


def test_the_demonstration_is_reproduced() -> None:
    poses = planar_poses()
    _, out, _ = CartesianDMP().imitate(T, poses).open_loop()
    assert np.abs(out[:, :3] - poses[:, :3]).max() < 1e-4
    assert quat.angle_between(out[:, 3:], poses[:, 3:]).max() < 1e-4


@pytest.mark.parametrize("orientation", ["nonoscillating", "ude"])
@pytest.mark.parametrize("turn_deg", [200.0, 270.0, 400.0])
def test_a_demonstration_turning_past_half_a_turn_is_reproduced(orientation: str, turn_deg: float) -> None:
    """The rotation is unwrapped along the demonstration (it used to be folded back: 176–180° off)."""
    poses = planar_poses()
    angle = np.radians(turn_deg) * BLEND
    axis = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    poses[:, 3:] = np.column_stack([np.cos(angle / 2), np.outer(np.sin(angle / 2), axis)])
    dmp = CartesianDMP(orientation=orientation).imitate(T, poses)
    _, out, _ = dmp.open_loop()
    # Ude's integration on the sphere is less exact: 0.1 % of the turn here.
    assert quat.angle_between(out[:, 3:], poses[:, 3:]).max() < (2e-3 if orientation == "nonoscillating" else 1e-2)
    # A goal a little further on turns on the same way round, not back the short way.
    goal = poses[-1].copy()
    extra = np.radians(turn_deg + 10.0)
    goal[3:] = [np.cos(extra / 2), *(np.sin(extra / 2) * axis)]
    _, out, _ = dmp.configure(goal=goal).open_loop(duration=2 * dmp.dmp.tau)
    turned = np.degrees(np.cumsum(quat.angle_between(out[:-1, 3:], out[1:, 3:])))
    assert turned[-1] == pytest.approx(turn_deg + 10.0, abs=1.0)
    assert np.degrees(quat.angle_between(out[-1, 3:], goal[3:])) < 0.1


@pytest.mark.parametrize(("turn_deg", "tilt", "said"), [(400.0, 0.1, True), (400.0, 0.0, False), (350.0, 0.3, False)])
def test_a_whole_turn_about_a_changing_axis_is_said(turn_deg: float, tilt: float, said: bool) -> None:
    """Near a whole turn from the start the start-relative rotation is ill-defined when the axis
    changes: 400° tilted by 0.1 rad is reproduced 15° off. It used to go unsaid (and a plan then
    failed on a 'configuration flip' blamed on a singularity)."""
    poses = planar_poses()
    angle = np.radians(turn_deg) * BLEND
    turn = np.column_stack([np.cos(angle / 2), 0 * angle, 0 * angle, np.sin(angle / 2)])
    poses[:, 3:] = quat.multiply(np.column_stack([np.cos(tilt * BLEND / 2), np.sin(tilt * BLEND / 2), 0 * BLEND, 0 * BLEND]), turn)
    dmp = CartesianDMP().imitate(T, poses)
    notes = [n for n in dmp.notes_ if "whole turn" in n]
    assert bool(notes) == said, dmp.notes_
    _, out, _ = dmp.open_loop()
    error = np.degrees(quat.angle_between(out[:, 3:], poses[:, 3:])).max()
    assert error > 5.0 if said else error < 0.5  # the note is about a real error, and only then
    if said:
        assert "turns 35" in notes[0] and "learn it as a joint motion" in notes[0]


@pytest.mark.parametrize("count", [400, 401])  # 401: samples land exactly on whole turns
def test_continuous_rotation_vectors_unwrap_several_turns(count: int) -> None:
    angle = np.linspace(0.0, 4 * np.pi if count == 401 else 5 * np.pi, count)  # two (and a half) turns about x
    q = np.column_stack([np.cos(angle / 2), np.sin(angle / 2), np.zeros_like(angle), np.zeros_like(angle)])
    q[1::2] *= -1.0  # signs as a sensor may send them
    vectors = quat.rotation_vectors(q)
    np.testing.assert_allclose(vectors[:, 0], angle, atol=1e-9)
    np.testing.assert_allclose(vectors[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(quat.continuous(q)[:, 0], np.cos(angle / 2), atol=1e-12)


def test_global_scaling_moves_the_path_by_a_similarity_transform() -> None:
    poses = planar_poses()
    dmp = CartesianDMP(scaling="global").imitate(T, poses)
    goal = poses[-1].copy()
    goal[:3] = [0.05, 0.4, 0.2]  # a new goal in the same plane, other direction and distance
    _, out, _ = dmp.configure(goal=goal).open_loop()
    assert np.ptp(out[:, 2]) < 1e-9  # stays in its plane
    demo_dir, new_dir = poses[-1, :3] - poses[0, :3], goal[:3] - poses[0, :3]
    similarity = np.linalg.norm(new_dir) / np.linalg.norm(demo_dir) * rotation_between(demo_dir, new_dir)
    expected = poses[0, :3] + (poses[:, :3] - poses[0, :3]) @ similarity.T
    assert np.abs(out[:, :3] - expected).max() < 1e-3  # the same shape, scaled and turned


def test_equal_start_and_goal_on_an_axis_still_generalises() -> None:
    poses = planar_poses()  # z starts and ends at 0.2
    goal = poses[-1].copy()
    goal[:3] += [0.0, 0.0, 0.15]  # now the path must also rise
    for scaling in ("global", "classical"):
        dmp = CartesianDMP(scaling=scaling).imitate(T, poses).configure(goal=goal)
        _, out, _ = dmp.open_loop(duration=2 * dmp.dmp.tau_)
        assert np.abs(out[-1, :3] - goal[:3]).max() < 1e-3
    global_path = CartesianDMP(scaling="global").imitate(T, poses).configure(goal=goal).open_loop()[1]
    classical_path = CartesianDMP(scaling="classical").imitate(T, poses).configure(goal=goal).open_loop()[1]
    # Global scaling turns the loop with the new direction; classical cannot scale the axis that did not move.
    assert np.ptp(global_path[:, 2]) > np.ptp(classical_path[:, 2]) - 1e-9


@pytest.mark.parametrize("scaling", ["global", "classical"])
def test_scaling_is_continuous_as_the_goal_nears_the_start(scaling: str) -> None:
    """Goal = start is the limit of goals ever closer to it (it used to keep the full path there,
    and shrink it to nothing 1 µm away)."""
    poses = planar_poses()
    dmp = CartesianDMP(scaling=scaling).imitate(T, poses)
    sizes = []
    for distance in (0.1, 1e-3, 1e-6, 0.0):
        goal = poses[0].copy()
        goal[:3] += distance * np.array([0.6, 0.8, 0.0])
        _, out, _ = dmp.configure(goal=goal).open_loop()
        sizes.append(np.max(np.linalg.norm(out[:, :3] - poses[0, :3], axis=1)))
    assert sizes[3] == pytest.approx(sizes[2], abs=1e-5)  # 1 µm away and exactly there: the same path
    if scaling == "global":  # a similarity transform: the path shrinks with the start-to-goal distance
        assert sizes[0] > sizes[1] > sizes[2] and sizes[2] < 1e-4
    else:  # per axis: the axis along which the demonstration ended where it began keeps its loop
        assert sizes[2] == pytest.approx(np.ptp(poses[:, 1]) / 2, rel=0.05)


def test_a_nearly_closed_demonstration_is_moved_not_blown_up() -> None:
    """A loop that ends 1 mm from its start gives no direction: a goal 10 cm away moves it (it
    used to be scaled ×100)."""
    angle = 2 * np.pi * BLEND
    loop = np.column_stack([0.05 * np.sin(angle) + 0.001 * BLEND, 0.05 * (1 - np.cos(angle)), np.full_like(angle, 0.2)])
    poses = np.column_stack([loop, np.tile([1.0, 0.0, 0.0, 0.0], (len(loop), 1))])
    dmp = CartesianDMP().imitate(T, poses)
    assert not dmp.gives_direction and "no direction to scale" in dmp.scaling_note
    goal = poses[-1].copy()
    goal[:3] += [0.0, 0.1, 0.0]
    _, out, _ = dmp.configure(goal=goal).open_loop(duration=2 * dmp.dmp.tau)
    assert np.ptp(out[:, 0]) < 2 * np.ptp(loop[:, 0])  # the loop's size, not 100 times it
    assert np.abs(out[-1, :3] - goal[:3]).max() < 1e-3
    assert CartesianDMP().imitate(T, planar_poses()).scaling_note is None


def test_the_non_oscillating_orientation_reaches_a_far_goal_monotonically() -> None:
    poses = planar_poses()  # turns +60° about z
    goal_angle = np.radians(-170)  # far, and the other way
    goal = poses[-1].copy()
    goal[3:] = [np.cos(goal_angle / 2), 0.0, 0.0, np.sin(goal_angle / 2)]
    results = {}
    for model in ("nonoscillating", "ude"):
        dmp = CartesianDMP(orientation=model).imitate(T, poses).configure(goal=goal)
        times, out, _ = dmp.open_loop(dt=0.004, duration=4 * dmp.dmp.tau_)
        to_goal = quat.angle_between(out[:, 3:], goal[3:])
        about_z = np.degrees(2 * np.unwrap(np.arctan2(out[:, 6], out[:, 3])))
        results[model] = (to_goal, about_z)
    to_goal, about_z = results["nonoscillating"]
    assert np.all(np.diff(to_goal) <= 1e-9) and to_goal[-1] < 1e-4
    assert about_z.min() > -170.0 - 1e-6  # never past the goal
    to_goal, about_z = results["ude"]
    assert to_goal[-1] < 1e-3  # Ude's model gets there too ...
    assert about_z.min() < -190.0  # ... after swinging more than 20° past the goal
    assert np.sum(np.diff(to_goal) > 1e-6) > 10  # and back: it oscillates


@pytest.mark.parametrize("orientation", ["nonoscillating", "ude"])
def test_closed_loop_steps_follow_the_plan_and_wait_when_blocked(orientation: str) -> None:
    poses = planar_poses()
    dmp = CartesianDMP(orientation=orientation).imitate(T, poses)
    times, plan, _ = dmp.open_loop(dt=0.004)
    dmp.reset()
    stepped = [dmp.step(0.004)[0] for _ in times[1:201]]
    assert np.abs(np.array(stepped)[:, :3] - plan[1:201, :3]).max() < 1e-9
    assert quat.angle_between(np.array(stepped)[:, 3:], plan[1:201, 3:]).max() < 1e-6
    held = dmp.step(0.004, tracking_error=np.full(6, 1.0), error_limit=np.full(6, 0.5))[0]
    np.testing.assert_array_equal(held, stepped[-1])


@pytest.mark.parametrize("orientation", ["nonoscillating", "ude"])
def test_stepping_past_tau_agrees_with_the_plan(orientation: str) -> None:
    """A new goal, stepped on to 1.5 τ: the same poses as the open-loop plan (Ude's used to be 10–18° off)."""
    poses = planar_poses()
    goal = poses[-1].copy()
    goal[:3] += [0.05, -0.04, 0.03]
    angle = np.radians(100)
    goal[3:] = [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]
    dmp = CartesianDMP(orientation=orientation).imitate(T, poses).configure(goal=goal)
    times, plan, _ = dmp.open_loop(dt=0.004, duration=1.5 * dmp.dmp.tau)
    dmp.reset()
    stepped = np.array([dmp.step(0.004)[0] for _ in times[1:]])
    assert np.abs(stepped[:, :3] - plan[1:, :3]).max() < 1e-9
    assert quat.angle_between(stepped[:, 3:], plan[1:, 3:]).max() < 1e-6


def test_bad_cartesian_input() -> None:
    with pytest.raises(InputError, match="unknown scaling 'diagonal'; valid: global, classical, none"):
        CartesianDMP(scaling="diagonal")
    poses = planar_poses()
    poses[:, 3] = 2.0
    with pytest.raises(InputError, match="unit quaternions"):
        CartesianDMP().imitate(T, poses)


def demo_values() -> np.ndarray:
    return np.column_stack([0.5 * BLEND, 0.2 * np.sin(np.pi * BLEND), -0.3 * BLEND])


def distance_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    return np.min(np.linalg.norm(points[:, None, :] - path[None, :, :], axis=2), axis=1)


@pytest.mark.parametrize("forward_steps", [400, 1000, 1500])  # turn back early, late, after the end
def test_running_backwards_retraces_the_path(forward_steps: int) -> None:
    dmp = ReversibleDMP(3).imitate(T, demo_values())
    forward = np.array([dmp.step(0.004)[0] for _ in range(forward_steps)])
    backward = np.array([dmp.step(0.004, nu=-1.0)[0] for _ in range(forward_steps + 600)])
    assert distance_to_path(backward, forward).max() < 2e-3  # stated tolerance: 2 mm on a 0.6 m path
    assert np.abs(backward[-1] - demo_values()[0]).max() < 2e-3
    assert dmp.progress == 0.0


def test_zero_speed_halts_and_half_speed_is_slower() -> None:
    dmp = ReversibleDMP(3).imitate(T, demo_values())
    for _ in range(300):
        dmp.step(0.004)
    held = dmp.active.y.copy()
    for _ in range(50):
        y, velocity = dmp.step(0.004, nu=0.0)
    assert np.array_equal(y, held) and not velocity.any()
    slow, fast = ReversibleDMP(3).imitate(T, demo_values()), ReversibleDMP(3).imitate(T, demo_values())
    for _ in range(300):
        slow.step(0.004, nu=0.5)
        fast.step(0.004, nu=1.0)
    assert slow.progress == pytest.approx(fast.progress / 2, rel=1e-6)


def test_a_learned_speed_profile_slows_part_of_the_path() -> None:
    dmp = ReversibleDMP(3).imitate(T, demo_values())
    phases = np.exp(-np.log(100) * np.linspace(0, 1, 200))
    dmp.learn_speed_profile(phases, np.where(phases < 0.1, 0.5, 1.0))
    assert dmp.speed_profile(0.9) == pytest.approx(1.0, abs=0.05)
    assert dmp.speed_profile(0.03) == pytest.approx(0.5, abs=0.05)


def test_reversible_cartesian_poses() -> None:
    poses = planar_poses()
    dmp = ReversibleCartesianDMP().imitate(T, poses)
    out = [dmp.step(0.004) for _ in range(1200)]
    back = [dmp.step(0.004, nu=-1.0) for _ in range(1800)]
    assert np.abs(out[-1][:3] - poses[-1, :3]).max() < 2e-3
    assert np.abs(back[-1][:3] - poses[0, :3]).max() < 2e-3
    assert quat.angle_between(back[-1][3:], poses[0, 3:]) < 2e-3


def test_parameters_round_trip_for_every_formulation() -> None:
    from kinteach_gui.motion import FORMULATIONS

    poses = planar_poses()
    built = {
        "joint": FORMULATIONS["joint"](3).imitate(T, demo_values()),
        "rosdmp": FORMULATIONS["rosdmp"](3).imitate(T, demo_values()),
        "reversible": FORMULATIONS["reversible"](3).imitate(T, demo_values()),
        "cartesian": FORMULATIONS["cartesian"](orientation="ude").imitate(T, poses),
    }
    for name, dmp in built.items():
        p = dmp.get_params()
        again = FORMULATIONS[name].from_params(p["weights"], p["start"], p["goal"], p["duration"], p["parameters"])
        first = dmp.forward.open_loop() if name == "reversible" else dmp.open_loop()
        second = again.forward.open_loop() if name == "reversible" else again.open_loop()
        np.testing.assert_allclose(second[1], first[1], atol=1e-12, err_msg=name)
