"""The contact-force channel: read from a recording, learned with the joints, planned and written as ``force_z``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import FORCE_COLUMN, JointPlan
from kinteach_gui.motion.contact_force import demonstrated_force, pressing_force, tool_axes
from kinteach_gui.robot.model import load_robot
from kinteach_gui.storage.demonstration import Demonstration
from kinteach_gui.storage.joint_csv import read_plan_csv, write_plan_csv
from kinteach_gui.teaching.learning import LearnParameters, learn
from kinteach_gui.teaching.planning import PlanRequest, plan_timed

UR5E = load_robot("ur5e")
DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # w, x, y, z: half a turn about x, the tool's z pointing down


def _pressing_demo(seconds: float = 4.0, peak: float = 5.0) -> Demonstration:
    """Joints moving smoothly while the tool, pointing down, presses with a bump of ``peak`` N in the middle."""
    t = np.arange(0.0, seconds, 0.002)
    s = t / seconds
    q = UR5E.home + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, [0.3, -0.2, 0.25, 0.1, 0.0, 0.2])
    force = peak * np.clip(np.sin(np.pi * (s - 0.25) / 0.5), 0, None) * ((s > 0.25) & (s < 0.75))
    pose = np.tile([0.4, 0.1, 0.0, *DOWN], (len(t), 1))
    wrench = np.zeros((len(t), 6))
    wrench[:, 2] = force  # the surface pushes the tool up, against its axis
    return Demonstration(t, q, UR5E.joint_names, Path("press.bag"), "0" * 64, pose, wrench, robot="ur5e")


def test_the_pressing_force_is_against_the_wrench_along_the_tool_axis() -> None:
    pose = np.array([[0, 0, 0, *DOWN], [0, 0, 0, 1.0, 0, 0, 0]])
    assert np.allclose(tool_axes(pose), [[0, 0, -1], [0, 0, 1]])
    wrench = np.array([[0, 0, 3.0, 0, 0, 0], [1.0, 0, -2.0, 0, 0, 0]])
    assert np.allclose(pressing_force(pose, wrench), [3.0, 2.0])


@pytest.mark.parametrize(("change", "message"), [
    ("none", "no contact force"),
    ("nan", "not a finite number"),
    ("saturated", "saturated"),
    ("huge", "at most 200 N"),
    ("no_pose", "no /tcp_pose"),
])
def test_a_force_that_cannot_be_learned_is_refused_with_the_reason(change: str, message: str) -> None:
    demo = _pressing_demo()
    wrench, pose = demo.wrench.copy(), demo.tcp_pose
    if change == "none":
        wrench[:] = 0.0
    elif change == "nan":
        wrench[700, 2] = np.nan
    elif change == "saturated":
        wrench[:, 2] = np.minimum(wrench[:, 2] * 10, 30.0)  # a 30 N sensor clipping a 50 N push
    elif change == "huge":
        wrench[:, 2] *= 50
    else:
        pose = None
    with pytest.raises(InputError, match=message):
        demonstrated_force(demo.times, pose, wrench)


def test_the_force_is_learned_with_the_joints_and_keeps_its_own_start_and_goal() -> None:
    demo = _pressing_demo()
    result = learn(demo, LearnParameters(force=True))
    assert result.motion.joint_names == (*UR5E.joint_names, FORCE_COLUMN)
    assert result.value_names == UR5E.joint_names and result.demonstrated.shape == demo.positions.shape
    assert result.force_rms_error < 0.05 and "contact force RMS" in result.summary()
    goal = UR5E.home + np.array([0.1, -0.1, 0.1, 0.0, 0.1, 0.0])
    plan = plan_timed(result.motion, PlanRequest(start=UR5E.home, goal=goal, dt=0.002)).plan
    assert plan.joint_names == UR5E.joint_names and np.allclose(plan.positions[-1], goal, atol=2e-3)
    # No start–goal scaling on the force: the same bump whatever the joints' goal, from 0 to 0.
    assert plan.force[0] == 0.0 and plan.force[-1] < 0.1
    assert plan.force.max() == pytest.approx(5.0, abs=0.1) and np.all(plan.force >= 0)
    with pytest.raises(InputError, match="forward only"):
        plan_timed(result.motion, PlanRequest(reverse=True))


def test_only_the_joint_formulation_learns_a_force() -> None:
    with pytest.raises(InputError, match="joint formulation"):
        LearnParameters(formulation="cartesian", force=True).check()
    with pytest.raises(InputError, match="true or false"):
        LearnParameters(force="yes").check()


def test_a_plan_with_its_force_round_trips_through_csv_and_the_force_is_sealed(tmp_path: Path) -> None:
    t = np.linspace(0, 1, 11)
    q = np.tile(UR5E.home, (11, 1))
    force = np.linspace(0, 4, 11)
    plan = JointPlan(t, q, UR5E.joint_names, force)
    assert plan.digest() != JointPlan(t, q, UR5E.joint_names).digest()
    assert plan.digest() != JointPlan(t, q, UR5E.joint_names, force + 0.1).digest()
    write_plan_csv(plan, tmp_path / "p.csv")
    assert (tmp_path / "p.csv").read_text().splitlines()[0].endswith(f",{FORCE_COLUMN}")
    back = read_plan_csv(tmp_path / "p.csv")
    assert back.digest() == plan.digest() and back.joint_names == UR5E.joint_names


@pytest.mark.parametrize(("header_last", "value", "message"), [
    (False, 1.0, "must come last"),
    (True, -1.0, "from 0 to 200 N"),
    (True, 500.0, "from 0 to 200 N"),
])
def test_a_bad_force_column_is_refused_with_its_place(tmp_path: Path, header_last: bool, value: float, message: str) -> None:
    names = list(UR5E.joint_names)
    header = ["t", *names, FORCE_COLUMN] if header_last else ["t", FORCE_COLUMN, *names]
    rows = [",".join(header)]
    for k in range(3):
        joints = [str(v) for v in UR5E.home]
        cells = [*joints, str(value)] if header_last else [str(value), *joints]
        rows.append(",".join([str(0.1 * k), *cells]))
    (tmp_path / "bad.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(InputError, match=message):
        read_plan_csv(tmp_path / "bad.csv")


def test_a_recording_exported_as_csv_keeps_its_wrench_and_learns_the_same_force(tmp_path: Path) -> None:
    from kinteach_gui.storage.demonstration import WRENCH_COLUMNS, load_demonstration, write_demonstration_csv

    demo = _pressing_demo()
    write_demonstration_csv(demo, tmp_path / "press.csv")
    assert (tmp_path / "press.csv").read_text().splitlines()[0].endswith(",".join(WRENCH_COLUMNS))
    back = load_demonstration(tmp_path / "press.csv", UR5E.joint_names)
    assert np.array_equal(back.wrench, demo.wrench) and np.allclose(back.positions, demo.positions)
    # Without /tcp_pose the tool's axis comes from the joints (FK), so the robot and scene are needed.
    from kinteach_gui.robot.scene import default_scene
    learned = learn(back, LearnParameters(force=True), UR5E, default_scene())
    assert learned.reproduced_force is not None
    with pytest.raises(InputError, match="no /tcp_pose"):
        learn(back, LearnParameters(force=True))


@pytest.mark.parametrize(("columns", "message"), [
    (("wrench_fx", "wrench_fy"), "all six"),
    (None, "within ±10000"),
])
def test_bad_wrench_columns_in_a_recording_csv_are_refused(tmp_path: Path, columns, message: str) -> None:
    from kinteach_gui.storage.demonstration import WRENCH_COLUMNS, load_demonstration

    extra = columns or WRENCH_COLUMNS
    rows = [",".join(["t", *UR5E.joint_names, *extra])]
    for k in range(5):
        rows.append(",".join([str(0.01 * k), *map(str, UR5E.home), *(["1e6"] * len(extra) if columns is None else ["1"] * len(extra))]))
    (tmp_path / "r.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(InputError, match=message):
        load_demonstration(tmp_path / "r.csv", UR5E.joint_names)
