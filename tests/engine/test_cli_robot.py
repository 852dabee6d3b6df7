"""``kinteach-cli record`` and ``execute``: the whole chain on the simulation, and the exit codes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.robot.model import load_robot
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.joint_csv import write_plan_csv
from tests.backends.ur_rig import ur_ports


def test_record_learn_plan_execute(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "demo"
    assert cli.main(["record", "--robot", "ur3", "--demo", "curve", "--out", str(bag), "--seconds", "3", "--seed", "2"]) == 0
    assert "recorded 2251 samples (4.502 s at 500 Hz) of 'curve'" in capsys.readouterr().out
    demo = load_demonstration(bag)
    assert demo.robot == "ur3" and demo.tcp_pose is not None and demo.wrench is not None
    assert cli.main(["learn", str(bag), "--out", str(tmp_path / "m.yaml")]) == 0
    assert cli.main(["plan", str(tmp_path / "m.yaml"), "--out", str(tmp_path / "p.csv"), "--tau", "6"]) == 0
    capsys.readouterr()
    assert cli.main(["execute", str(tmp_path / "p.csv"), "--robot", "ur3", "--speed", "1"]) == 0
    out = capsys.readouterr().out
    assert "moving to the start" not in out  # the plan starts where the simulated robot is
    assert "executed 3001 samples" in out and "tracking error max" in out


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
