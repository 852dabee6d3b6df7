"""``kinteach-cli learn`` and ``plan``: from a real recording to a checked joint plan, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.storage.joint_csv import read_plan_csv
from kinteach_gui.storage.motion_file import load_motion
from tests.conftest import shared_fixture
from tests.storage.helpers import UR


@pytest.fixture(scope="module")
def bag() -> Path:
    return shared_fixture("roy_dmp/polyscope_smooth_pick_place.bag")


@pytest.mark.parametrize("formulation", ["joint", "rosdmp", "reversible", "cartesian"])
def test_learn_plan_check(tmp_path: Path, capsys: pytest.CaptureFixture[str], bag: Path, formulation: str) -> None:
    motion, plan = tmp_path / "m.yaml", tmp_path / "p.csv"
    assert cli.main(["learn", str(bag), "--robot", "ur3", "--formulation", formulation, "--out", str(motion)]) == 0
    out = capsys.readouterr().out
    assert f"learned a {formulation} motion from 1237 samples" in out
    if formulation == "cartesian":  # the distance from the demonstrated path, and the tool's angle
        assert "reproduction error: position RMS" in out and " mm, max " in out and "orientation RMS" in out and "°)" in out
    else:
        assert "reproduction error: RMS" in out and "mrad (over every joint)" in out
    stored = load_motion(motion)
    assert stored.formulation == formulation and stored.robot == "ur3" and len(stored.source_sha256) == 64
    assert cli.main(["plan", str(motion), "--out", str(plan)]) == 0
    planned = read_plan_csv(plan)
    assert planned.joint_names == UR
    assert planned.duration == pytest.approx(9.9, abs=0.05)
    assert cli.main(["check", str(plan), "--robot", "ur3"]) == 0


def test_learn_free_end_keeps_the_plain_fit(tmp_path: Path, bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    held, free = tmp_path / "held.yaml", tmp_path / "free.yaml"
    assert cli.main(["learn", str(bag), "--robot", "ur3", "--out", str(held)]) == 0
    assert cli.main(["learn", str(bag), "--robot", "ur3", "--free-end", "--out", str(free)]) == 0
    held_motion, free_motion = load_motion(held), load_motion(free)
    assert held_motion.parameters["end_at_rest"] is True and free_motion.parameters["end_at_rest"] is False
    assert not np.allclose(held_motion.weights, free_motion.weights)
    rosdmp = tmp_path / "rosdmp.yaml"
    assert cli.main(["learn", str(bag), "--robot", "ur3", "--formulation", "rosdmp", "--free-end", "--out", str(rosdmp)]) == 2
    assert not rosdmp.exists() and "the ROS-DMP formulation keeps the original's fit" in capsys.readouterr().err


def test_plan_to_a_new_goal_and_reverse(tmp_path: Path, bag: Path) -> None:
    motion = tmp_path / "m.yaml"
    assert cli.main(["learn", str(bag), "--robot", "ur3", "--out", str(motion)]) == 0
    goal = load_motion(motion).goal + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert cli.main(["plan", str(motion), "--out", str(tmp_path / "a.csv"), "--goal=" + ",".join(map(str, goal)),
                     "--tau", "12", "--dt", "0.004"]) == 0
    forward = read_plan_csv(tmp_path / "a.csv")
    # τ is the duration: the plan arrives at the goal then (it used to creep on to 1.7 τ)
    assert forward.duration == pytest.approx(12.0, rel=0.01) and np.abs(forward.positions[-1] - goal).max() <= 0.002
    assert cli.main(["plan", str(motion), "--out", str(tmp_path / "b.csv"), "--goal=" + ",".join(map(str, goal)),
                     "--tau", "12", "--dt", "0.004", "--reverse"]) == 0
    np.testing.assert_array_equal(read_plan_csv(tmp_path / "b.csv").positions, forward.positions[::-1])


def test_a_long_plan_finds_its_arrival_at_a_coarser_step_and_keeps_its_own(tmp_path: Path, bag: Path) -> None:
    """τ = 150 s at 2 ms: 3 τ of search would be 225,000 samples, more than a plan may have; the plan
    itself (75,000) is fine."""
    from kinteach_gui.teaching.planning import PlanRequest, plan_timed

    motion = tmp_path / "m.yaml"
    assert cli.main(["learn", str(bag), "--robot", "ur3", "--out", str(motion)]) == 0
    learned = load_motion(motion)
    planned = plan_timed(learned, PlanRequest(goal=learned.goal + 0.1, tau=150.0, dt=0.002))
    assert planned.plan.duration == pytest.approx(150.0, rel=0.01)
    assert np.allclose(np.diff(planned.plan.times), 0.002)
    assert np.abs(planned.plan.positions[-1] - (learned.goal + 0.1)).max() <= 0.002


def test_a_step_too_coarse_to_time_the_arrival_keeps_the_slower_plan_and_says_so(tmp_path: Path, bag: Path) -> None:
    from kinteach_gui.teaching.planning import PlanRequest, plan_timed

    motion = tmp_path / "m.yaml"
    assert cli.main(["learn", str(bag), "--robot", "ur3", "--out", str(motion)]) == 0
    learned = load_motion(motion)
    goal = learned.goal + np.array([0.2, 0, 0, 0, 0, 0])
    planned = plan_timed(learned, PlanRequest(goal=goal, tau=0.5, dt=1.0))  # a step twice τ
    assert planned.plan.duration > 0.5 and "later than τ = 0.500 s" in planned.notes[-1]
    assert np.abs(planned.plan.positions[-1] - goal).max() <= 0.002  # it still arrives


@pytest.mark.parametrize(
    ("args", "problem"),
    [
        (["plan", "{motion}", "--out", "{tmp}/x.csv", "--goal", "1,2"], "goal must be 6 finite numbers"),
        (["plan", "{motion}", "--out", "{tmp}/x.csv", "--tau", "-1"], "tau must be a positive number"),
        (["plan", "{motion}", "--out", "{tmp}/x.csv", "--dt", "0"], "dt must be a number of seconds from 0.0001 to 1"),
        (["plan", "{motion}", "--out", "{motion}"], "exists; choose a new file name"),
        (["learn", "{tmp}/none.bag", "--out", "{tmp}/y.yaml"], "does not exist"),
        (["learn", "{bag}", "--out", "{tmp}/y.yaml", "--bases", "0"], "basis functions must be a whole number from 1 to 1000, got 0 (options --bases"),
        (["learn", "{bag}", "--out", "{tmp}/y.yaml", "--k", "nan"], "K (stiffness) must be a number from 1e-06 to 100000"),
        (["learn", "{bag}", "--out", "{tmp}/y.yaml", "--formulation", "cartesian"], "--robot"),
    ],
)
def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], bag: Path, args: list[str], problem: str) -> None:
    motion = tmp_path / "m.yaml"
    assert cli.main(["learn", str(bag), "--robot", "ur3", "--out", str(motion)]) == 0
    capsys.readouterr()
    filled = [a.format(motion=motion, tmp=tmp_path, bag=bag) for a in args]
    assert cli.main(filled) == 2
    assert problem in capsys.readouterr().err


def test_a_constant_recording_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "still.csv"
    csv.write_text("t,a,b\n" + "".join(f"{i * 0.01},1.0,2.0\n" for i in range(50)))
    assert cli.main(["learn", str(csv), "--out", str(tmp_path / "m.yaml")]) == 2
    assert "does not move" in capsys.readouterr().err
