"""``kinteach-cli record`` and ``execute``: the whole chain on the simulation, and the exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.backends.operator import APPROACH_S, SETTLE_S
from kinteach_gui import cli
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.robot.model import load_robot
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.joint_csv import read_plan_csv, write_plan_csv
from tests.backends.ur_rig import ur_ports
from tests.conftest import shared_fixture

THESIS_BAGS = ("Pick_and_place_1.bag", "polyscope_smooth_pick_place.bag")


def test_record_learn_plan_execute(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "demo"
    assert cli.main(["record", "--robot", "ur3", "--demo", "curve", "--out", str(bag), "--seconds", "3", "--seed", "2"]) == 0
    samples = int((APPROACH_S + 3.0 + SETTLE_S) * 500) + 1  # the approach, the demonstration, the hold at its end
    assert f"recorded {samples} samples ({(samples - 1) / 500 + 0.002:.3f} s at 500 Hz) of 'curve'" in capsys.readouterr().out
    demo = load_demonstration(bag)
    assert demo.robot == "ur3" and demo.tcp_pose is not None and demo.wrench is not None
    assert cli.main(["learn", str(bag), "--out", str(tmp_path / "m.yaml")]) == 0
    assert cli.main(["plan", str(tmp_path / "m.yaml"), "--out", str(tmp_path / "p.csv"), "--tau", "6"]) == 0
    capsys.readouterr()
    assert cli.main(["execute", str(tmp_path / "p.csv"), "--robot", "ur3", "--speed", "1"]) == 0
    out = capsys.readouterr().out
    assert "moving to the start" not in out  # the plan starts where the simulated robot is
    assert "completed: 3001 of 3001 samples" in out and "tracking error max" in out


def test_execute_moves_to_the_start_first(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    home = load_robot("ur5").home
    t = np.linspace(0, 2, 201)
    plan = JointPlan(t, home + np.outer(np.sin(np.pi * t / 2) ** 2, [0.2, 0, 0, 0, 0, 0]) + [0.3, 0, 0, 0, 0, 0],
                     load_robot("ur5").joint_names)
    write_plan_csv(plan, tmp_path / "p.csv")
    assert cli.main(["execute", str(tmp_path / "p.csv"), "--robot", "ur5"]) == 0
    out = capsys.readouterr().out
    assert "moving to the start" in out and "checked" in out


def test_execute_refuses_an_unsafe_plan_and_an_absent_robot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = load_robot("ur5")
    t = np.linspace(0, 2, 201)
    down = JointPlan(t, np.tile([0, -0.3, 1.6, -1.57, -1.57, 0], (201, 1)), model.joint_names)  # forearm in the table
    write_plan_csv(down, tmp_path / "down.csv")
    assert cli.main(["execute", str(tmp_path / "down.csv"), "--robot", "ur5"]) == 1
    assert "NOT EXECUTED: forearm_link and table penetrate" in capsys.readouterr().out
    safe = JointPlan(t, np.tile(model.home, (201, 1)), model.joint_names)
    write_plan_csv(safe, tmp_path / "safe.csv")
    with ur_ports():  # nothing listens on them: the robot is absent
        assert cli.main(["execute", str(tmp_path / "safe.csv"), "--robot", "ur5", "--backend", "ur-rtde",
                         "--host", "127.0.0.1"]) == 3
    assert "nothing answers on 127.0.0.1:29999 (connection refused)" in capsys.readouterr().err


@pytest.mark.parametrize(("args", "problem"), [(["--seconds", "0.1"], "--seconds must be between"), (["--demo", "dance"], None)])
def test_record_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], problem) -> None:
    base = ["record", "--robot", "ur5", "--demo", "curve", "--out", str(tmp_path / "x")]
    argv = base + args if "--demo" not in args else ["record", "--robot", "ur5", "--out", str(tmp_path / "x"), *args]
    if problem is None:
        with pytest.raises(SystemExit):
            cli.main(argv)
    else:
        assert cli.main(argv) == 2
        assert problem in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
@pytest.mark.parametrize("bag", THESIS_BAGS)
@pytest.mark.parametrize("robot_option", [["--robot", "ur3"], []], ids=["model-order", "bag-order"])
def test_a_thesis_demonstration_runs_end_to_end_on_the_simulated_ur3(tmp_path: Path, capsys, bag: str,
                                                                    robot_option: list[str]) -> None:
    """learn → plan → check → execute --json; without --robot the plan keeps the bag's alphabetical columns."""
    source = shared_fixture(f"roy_dmp/{bag}")
    motion, plan_csv = tmp_path / "m.yaml", tmp_path / "p.csv"
    assert cli.main(["learn", str(source), "--out", str(motion), *robot_option]) == 0
    assert cli.main(["plan", str(motion), "--out", str(plan_csv), "--tau", "20", *robot_option]) == 0
    assert cli.main(["check", str(plan_csv), "--robot", "ur3"]) == 0
    capsys.readouterr()
    assert cli.main(["execute", str(plan_csv), "--robot", "ur3", "--speed", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    plan = read_plan_csv(plan_csv)
    if not robot_option:
        assert plan.joint_names[0] == "elbow_joint"  # the bag's order, which the gate must bring into the robot's
    goal = dict(zip(plan.joint_names, plan.positions[-1], strict=True))
    final = report["final_joint_positions"]
    assert report["completed"] and report["samples_executed"] == len(plan.times) and set(final) == set(goal)
    assert max(abs(final[name] - goal[name]) for name in goal) < 0.01
    assert report["approach"]["completed"]  # the simulated arm starts at home, away from the demonstration
    assert report["max_tracking_error_rad"] < 0.05 and report["faults"] == []
    assert report["duration_s"] >= 20.0


def test_execute_json_reports_a_failed_run(tmp_path: Path, capsys, monkeypatch) -> None:
    import functools

    from kinteach_gui.commands import execute
    from kinteach_gui.engine.tracker import TrackingLimits

    # An arm that must follow within 0.1 mrad cannot: the run ends as a following-error fault.
    tight = TrackingLimits(following_error=1e-4, following_time=0.0)
    monkeypatch.setattr(execute, "Engine", functools.partial(execute.Engine, limits=tight))
    model = load_robot("ur5")
    t = np.linspace(0, 1, 101)
    plan = JointPlan(t, model.home + np.outer(np.sin(np.pi * t / 2) ** 2, [0.5, 0, 0, 0, 0, 0]), model.joint_names)
    write_plan_csv(plan, tmp_path / "p.csv")
    assert cli.main(["execute", str(tmp_path / "p.csv"), "--robot", "ur5", "--speed", "1", "--json"]) == 3
    report = json.loads(capsys.readouterr().out)
    assert not report["completed"] and report["outcome"] == "following_error"
    assert "following error" in report["reason"] and report["faults"] == [report["reason"]]


def _home_plan(tmp_path: Path, robot: str = "ur5") -> Path:
    model = load_robot(robot)
    t = np.linspace(0, 1, 101)
    plan = JointPlan(t, model.home + np.outer(np.sin(np.pi * t / 2) ** 2, [0.2] + [0.0] * (model.dof - 1)),
                     model.joint_names)
    write_plan_csv(plan, tmp_path / "p.csv")
    return tmp_path / "p.csv"


@pytest.mark.parametrize(("extra", "problem"), [
    (["--backend", "ur-rtde"], "--host is required with --backend ur-rtde"),
    (["--robot", "panda", "--backend", "ur-rtde", "--host", "127.0.0.1"], "drives Universal Robots robots only"),
    (["--scene", "missing.yaml"], "does not exist"),
    (["--record", "/proc/kinteach-recording"], "cannot create the recording /proc/kinteach-recording"),
])
def test_execute_refuses_bad_options_before_connecting(tmp_path: Path, capsys, extra, problem) -> None:
    argv = ["execute", str(_home_plan(tmp_path)), "--robot", "ur5", *extra]
    if "--robot" in extra:
        argv = ["execute", str(_home_plan(tmp_path)), *extra]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert problem in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_record_refuses_a_missing_scene(tmp_path: Path, capsys) -> None:
    code = cli.main(["record", "--robot", "ur5", "--demo", "curve", "--out", str(tmp_path / "r"), "--scene", "nope.yaml"])
    assert code == 2 and "does not exist" in capsys.readouterr().err and not (tmp_path / "r").exists()


def test_execute_json_reports_a_connection_failure(tmp_path: Path, capsys) -> None:
    with ur_ports():  # nothing listens on them
        code = cli.main(["execute", str(_home_plan(tmp_path)), "--robot", "ur5", "--backend", "ur-rtde",
                         "--host", "127.0.0.1", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 3 and report["outcome"] == "connection_failed" and "connection refused" in report["reason"]
    assert set(report) >= {"completed", "samples_total", "final_joint_positions", "faults", "approach", "recording"}


def test_execute_reports_a_recording_that_failed_during_the_run(tmp_path: Path, capsys, monkeypatch) -> None:
    import errno

    from kinteach_gui.storage.recording import RecordingWriter

    original = RecordingWriter.write_block
    calls = {"n": 0}

    def fills_up(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 20:
            raise OSError(errno.ENOSPC, "No space left on device", str(self.path))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(RecordingWriter, "write_block", fills_up)
    out = tmp_path / "run"
    code = cli.main(["execute", str(_home_plan(tmp_path)), "--robot", "ur5", "--speed", "1", "--record", str(out),
                     "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["completed"]  # the motion is not the recording's business
    assert "No space left on device" in report["recording"]["error"]
    assert 0 < report["recording"]["samples"] <= 20 * 25  # what the bag committed, not what was handed over
