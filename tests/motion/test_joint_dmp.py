"""The joint DMP: it reproduces real demonstrations, generalises, waits when blocked, refuses bad input."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion.joint_dmp import JointDMP, phase_rate
from kinteach_gui.motion.linear import affine_scan, expm
from kinteach_gui.storage.demonstration import load_demonstration
from tests.conftest import shared_fixture
from tests.storage.helpers import UR


def smooth_demo(n: int = 1000, duration: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, duration, n)
    s = t / duration
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    y = np.column_stack([blend * (j + 1) * 0.3 + 0.2 * np.sin(2 * np.pi * s) * (j % 2) for j in range(3)])
    return t, y


def test_the_scan_equals_the_sequential_recursion() -> None:
    rng = np.random.default_rng(0)
    matrix = np.array([[[1.0, 0.001], [-0.1, 0.998]], [[0.99, 0.01], [-0.2, 0.97]]])
    offsets = rng.normal(size=(2, 1000, 2))
    start = rng.normal(size=(2, 2))
    expected = np.empty((2, 1001, 2))
    expected[:, 0] = start
    for k in range(1000):
        expected[:, k + 1] = np.einsum("dij,dj->di", matrix, expected[:, k]) + offsets[:, k]
    for n in (1, 15, 16, 17, 255, 1000):
        first, second = affine_scan(matrix, (offsets[:, :n, 0], offsets[:, :n, 1]), start)
        np.testing.assert_allclose(np.stack([first, second], axis=-1), expected[:, : n + 1], rtol=0, atol=1e-11)


def test_expm_matches_a_known_exponential() -> None:
    a = np.array([[0.0, 1.0], [-100.0, -20.0]])  # critically damped, ω = 10
    t = 0.05
    expected = np.exp(-10 * t) * np.array([[1 + 10 * t, t], [-100 * t, 1 - 10 * t]])
    np.testing.assert_allclose(expm(a * t), expected, atol=1e-14)


@pytest.mark.parametrize(("bag", "limit_mrad"), [("Pick_and_place_1.bag", 5.0), ("polyscope_smooth_pick_place.bag", 5.0)])
def test_the_real_demonstrations_are_reproduced(bag: str, limit_mrad: float) -> None:
    demo = load_demonstration(shared_fixture(f"roy_dmp/{bag}"), UR)
    dmp = JointDMP(6).imitate(demo.times, demo.positions)
    times, plan = dmp.open_loop()
    reference = np.column_stack([np.interp(times, demo.times, demo.positions[:, j]) for j in range(6)])
    rms = np.sqrt(np.mean((plan - reference) ** 2))
    assert rms * 1000 < limit_mrad
    assert np.abs(plan[-1] - demo.positions[-1]).max() < 0.01  # ends at the goal
    assert dmp.notes_ and "resampled to a uniform" in dmp.notes_[0]  # real stamps jitter


def test_a_new_goal_is_reached_without_overshoot() -> None:
    t = np.linspace(0.0, 4.0, 1000)
    s = t / 4.0
    y = np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, [0.3, 0.6, -0.9])  # point to point, no detour
    dmp = JointDMP(3).imitate(t, y)
    goal = y[-1] + np.array([0.5, -0.4, 0.3])
    _, plan = dmp.configure(goal=goal).open_loop(duration=3 * dmp.tau_)
    assert np.abs(plan[-1] - goal).max() < 1e-3
    travel = goal - y[0]
    past_goal = np.max((plan - goal) * np.sign(travel), axis=0)
    # Stated bound: never beyond the new goal by more than 5 % of how far the goal moved.
    assert np.all(past_goal < 0.05 * np.abs(goal - y[-1]))


def test_equal_start_and_goal_still_reproduces_the_shape() -> None:
    t = np.linspace(0, 2, 500)
    loop = np.column_stack([np.sin(np.pi * t / 2) ** 2 * 0.3, np.zeros_like(t) + 0.1])  # there and back: start == goal
    dmp = JointDMP(2).imitate(t, loop)
    _, plan = dmp.open_loop()
    assert np.abs(plan[:, 0] - loop[:, 0]).max() < 0.01


def test_extra_dimensions_are_learned_alongside() -> None:
    t, y = smooth_demo()
    force = 5.0 + 2.0 * np.sin(np.linspace(0, 3, len(t))) ** 2  # a contact-force channel [N], from rest
    dmp = JointDMP(4).imitate(t, np.column_stack([y, force]))
    _, plan = dmp.open_loop()
    assert np.abs(plan[:, 3] - np.interp(np.arange(len(plan)) * dmp.period_, t, force)).max() < 0.05


def test_a_blocked_arm_stops_the_phase_and_resumes() -> None:
    t, y = smooth_demo()
    dmp = JointDMP(3).imitate(t, y)
    limit = np.full(3, 0.05)
    for _ in range(200):
        dmp.step(0.002)
    phase, held = dmp.phase, dmp.y.copy()
    for _ in range(100):  # someone holds the arm: tracking error at the limit
        reference, velocity = dmp.step(0.002, tracking_error=np.array([0.0, 0.06, 0.0]), error_limit=limit)
    assert dmp.phase == phase and np.array_equal(reference, held) and not velocity.any()
    assert phase_rate(np.array([0.0, 0.025, 0.0]), limit) == pytest.approx(0.5)
    while dmp.phase > 1e-4:  # released
        dmp.step(0.002)
    assert np.abs(dmp.y - y[-1]).max() < 1e-2


def test_closed_loop_steps_follow_the_open_loop_plan() -> None:
    t, y = smooth_demo()
    dmp = JointDMP(3).imitate(t, y)
    times, plan = dmp.open_loop(dt=0.004)
    dmp.reset()
    stepped = np.array([dmp.start] + [dmp.step(0.004)[0] for _ in times[1:]])
    np.testing.assert_allclose(stepped, plan, atol=1e-9)


def test_stepping_past_tau_agrees_with_the_plan_on_a_real_demonstration() -> None:
    """Past τ both switch the forcing term off (they used to differ by 161–185 mrad at 1.25 τ)."""
    demo = load_demonstration(shared_fixture("roy_dmp/Pick_and_place_1.bag"), UR)
    dmp = JointDMP(6).imitate(demo.times, demo.positions).configure(goal=demo.positions[-1] + 0.2)
    dt = dmp.period_
    times, plan = dmp.open_loop(dt, duration=1.5 * dmp.tau)
    dmp.reset()
    stepped = np.array([dmp.start] + [dmp.step(dt)[0] for _ in times[1:]])
    assert np.abs(stepped - plan).max() < 1e-9
    assert np.abs(stepped[-1] - dmp.goal).max() < 5e-3  # and both are settling on the goal


def test_parameters_round_trip() -> None:
    t, y = smooth_demo()
    dmp = JointDMP(3, n_bases=30, k=150.0).imitate(t, y)
    params = dmp.get_params()
    again = JointDMP.from_params(params["weights"], params["start"], params["goal"], params["duration"], params["parameters"])
    np.testing.assert_array_equal(again.open_loop()[1], dmp.open_loop()[1])
    assert again.end_at_rest and params["parameters"]["end_at_rest"] is True
    free = JointDMP(3, end_at_rest=False).imitate(t, y).get_params()
    assert not JointDMP.from_params(free["weights"], free["start"], free["goal"], free["duration"], free["parameters"]).end_at_rest


@pytest.mark.parametrize(
    ("times", "values", "problem"),
    [
        ([0.0], [[1.0]], "at least 3 samples"),
        ([0.0, 0.1, 0.2], [[1.0], [np.nan], [2.0]], "sample 1 is not a finite number"),
        ([0.0, 0.1, 0.2], [[1.0], [1.0], [1.0]], "does not move"),
        ([0.0, 0.0, 0.0], [[1.0], [2.0], [3.0]], "does not increase"),
    ],
)
def test_bad_demonstrations(times, values, problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        JointDMP(1).imitate(np.array(times), np.array(values))


@pytest.mark.parametrize(
    ("kwargs", "problem"),
    [({"n_bases": 0}, "at least 1"), ({"k": -1.0}, "K must be a positive number"), ({"d": float("nan")}, "D must be"),
     ({"regularization": -1.0}, "regularization must be")],
)
def test_bad_hyperparameters(kwargs: dict, problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        JointDMP(2, **kwargs)


@pytest.mark.parametrize(("samples", "problem"), [(121, "have no samples under them"), (600, "more bases than samples")])
def test_more_bases_than_the_samples_determine_is_refused_with_the_remedies(samples: int, problem: str) -> None:
    """1,000 bases and no regularisation used to end in numpy's LinAlgError (an "internal error")."""
    from kinteach_gui.motion.cartesian_dmp import CartesianDMP
    from kinteach_gui.motion import quaternions as quat

    t = np.linspace(0.0, 6.0, samples)
    y = np.column_stack([np.sin(t), np.cos(t), 0.1 * t])
    expected = rf"1000 basis functions cannot be fitted to {samples} samples with regularisation 0: .*{problem}; use fewer bases or a regularisation above 0"
    with pytest.raises(InputError, match=expected):
        JointDMP(3, n_bases=1000, regularization=0.0).imitate(t, y)
    poses = np.column_stack([y, quat.exp(np.column_stack([0.1 * t, 0 * t, 0 * t]))])
    with pytest.raises(InputError, match=expected):
        CartesianDMP(n_bases=1000, regularization=0.0, orientation="ude").imitate(t, poses)
    JointDMP(3, n_bases=1000).imitate(t, y)  # the default regularisation determines every weight


def test_planning_before_learning_says_so() -> None:
    with pytest.raises(InputError, match="has not learned anything yet"):
        JointDMP(2).open_loop()


@pytest.mark.parametrize("bag", ["Pick_and_place_1.bag", "polyscope_smooth_pick_place.bag"])
def test_a_real_demonstration_is_learned_to_end_at_rest_at_tau(bag: str) -> None:
    """Fit freely, the recording's end noise (3–9 mrad/s) leaves the DMP moving at τ: its spring then
    wanders 2.8–5.6 mrad off the goal and back, and a plan's arrival jumps with the goal."""
    demo = load_demonstration(shared_fixture(f"roy_dmp/{bag}"), UR)
    free = JointDMP(6, end_at_rest=False).imitate(demo.times, demo.positions)
    held = JointDMP(6).imitate(demo.times, demo.positions)
    wander = {}
    for name, dmp in (("free", free), ("held", held)):
        times, plan = dmp.open_loop(duration=1.5 * dmp.tau)
        after = times >= dmp.tau - 1e-9
        wander[name] = np.abs(plan[after] - dmp.goal).max()
    assert wander["free"] > 2e-3
    assert wander["held"] < 1e-6
    times, plan = held.open_loop()
    velocity = np.gradient(plan, held.period_, axis=0)
    assert np.abs(velocity[-1]).max() < 1e-4  # [rad/s], at rest at τ
    # The reproduction is as close as the free fit's (within 0.3 mrad RMS).
    reference = np.column_stack([np.interp(times, demo.times - demo.times[0], demo.positions[:, j]) for j in range(6)])
    rms = {name: np.sqrt(np.mean((dmp.open_loop()[1] - reference) ** 2)) for name, dmp in (("free", free), ("held", held))}
    assert rms["held"] < rms["free"] + 3e-4
    # Stepping past τ stays at the goal too (the drive has no step there).
    held.configure()
    for _ in range(int(1.3 * held.tau / 0.002)):
        y, _ = held.step(0.002)
    assert np.abs(y - held.goal).max() < 1e-6


def test_a_dimension_still_moving_at_the_end_of_the_demonstration_is_fitted_freely_and_said() -> None:
    t, y = smooth_demo()
    cut = t < 3.0  # the recording stopped mid-motion: every dimension still moving (0.2–0.6 rad/s)
    dmp = JointDMP(3, names=("a", "b", "c")).imitate(t[cut], y[cut])
    assert "still moving at its end in a, b, c (" in dmp.notes_[-1]
    np.testing.assert_array_equal(dmp.weights_, JointDMP(3, end_at_rest=False).imitate(t[cut], y[cut]).weights_)
    # The whole demonstration: dimensions 0 and 2 end at rest, 1 (its sine) at 0.31 rad/s.
    assert "still moving at its end in 1 (" in JointDMP(3).imitate(t, y).notes_[-1]
    assert not JointDMP(2).imitate(t, y[:, [0, 2]]).notes_


def test_two_bases_cannot_hold_the_end_and_say_so() -> None:
    t, y = smooth_demo()
    dmp = JointDMP(3, n_bases=2).imitate(t, y)
    assert "2 basis functions cannot also hold the end at rest" in dmp.notes_[-1]
    with pytest.raises(InputError, match="end_at_rest must be true or false"):
        JointDMP(3, end_at_rest="yes")


def test_the_end_conditions_do_not_depend_on_the_chunks_they_are_integrated_in(monkeypatch) -> None:
    """Integrated a chunk of steps at a time (memory stays bounded on a long recording), exactly."""
    import kinteach_gui.motion.joint_dmp as joint_dmp

    t, y = smooth_demo()
    whole = JointDMP(3).imitate(t, y).weights_
    monkeypatch.setattr(joint_dmp, "END_CHUNK", 7)
    np.testing.assert_allclose(JointDMP(3).imitate(t, y).weights_, whole, rtol=0, atol=1e-9 * np.abs(whole).max())


def test_few_bases_keep_the_free_fit_where_holding_the_end_costs_the_path() -> None:
    """Three conditions on three weights ignore the demonstration (0.70 off on a 1 rad move, free 0.09)."""
    t = np.linspace(0.0, 4.0, 1000)
    s = t / 4.0
    y = np.column_stack([10 * s**3 - 15 * s**4 + 6 * s**5] * 2)
    for n_bases, held in ((3, False), (5, False), (50, True)):
        dmp = JointDMP(2, n_bases=n_bases).imitate(t, y)
        np.testing.assert_array_equal(dmp.weights_ == JointDMP(2, n_bases=n_bases, end_at_rest=False).imitate(t, y).weights_,
                                      not held)
        assert any("would make the reproduction of 0, 1 over 1.5× worse" in n for n in dmp.notes_) == (not held)
    with pytest.raises(InputError, match="the number of basis functions must be at least 1"):
        JointDMP(2, n_bases=0)
    assert np.isfinite(JointDMP(2, n_bases=1).imitate(t, y).open_loop()[1]).all()  # one basis: its width was off by one


def test_a_dimension_that_only_has_sensor_noise_ends_at_rest() -> None:
    t, y = smooth_demo()
    noisy = np.column_stack([y[:, 0], 0.2 + np.random.default_rng(0).normal(0.0, 3e-6, len(t))])  # a still joint: 0.5 % of the other's peak speed
    dmp = JointDMP(2).imitate(t, noisy)
    assert not dmp.notes_
    _, plan = dmp.open_loop(duration=1.5 * dmp.tau)
    assert np.abs(plan[-300:, 1] - dmp.goal[1]).max() < 1e-6
