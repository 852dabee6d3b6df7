"""``kinteach-cli ur-emulator`` and ``kinteach-cli execute --backend ur-rtde`` against it, as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.robot.model import load_robot
from kinteach_gui.storage.joint_csv import write_plan_csv
from tests.backends.ur_rig import ur_ports

pytestmark = pytest.mark.slow


def _start_emulator(robot: str) -> subprocess.Popen:
    process = subprocess.Popen([sys.executable, "-m", "kinteach_gui.cli", "ur-emulator", "--robot", robot,
                                "--unlock-delay", "0.3", "--lockstep"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        banner = process.stdout.readline()
        assert banner.startswith("UR emulator: UR5 (CB3, PolyScope 3.15.7.106331, 125 Hz) on 127.0.0.1"), banner
        assert "protective-stop" in process.stdout.readline()
    except BaseException:
        process.kill()
        raise
    return process


def _ask(process: subprocess.Popen, line: str) -> str:
    process.stdin.write(line + "\n")
    process.stdin.flush()
    return process.stdout.readline().strip()


def test_execute_on_the_emulated_ur_from_the_command_line(tmp_path: Path, capsys) -> None:
    model = load_robot("ur5")
    t = np.linspace(0, 2, 201)
    plan = JointPlan(t, model.home + np.outer(np.sin(np.pi * t / 2) ** 2, [0.3, -0.2, 0.2, 0, 0, 0.4]) + [0.2, 0, 0, 0, 0, 0],
                     model.joint_names)
    write_plan_csv(plan, tmp_path / "p.csv")
    with ur_ports():
        emulator = _start_emulator("ur5")
        try:
            code = cli.main(["execute", str(tmp_path / "p.csv"), "--robot", "ur5", "--backend", "ur-rtde",
                             "--host", "127.0.0.1", "--speed", "1"])
            status = json.loads(_ask(emulator, "status"))
            assert _ask(emulator, "bogus-fault").startswith("error: unknown fault 'bogus-fault'; valid: drop,")
            assert _ask(emulator, "quit") == "UR emulator stopped"
            assert emulator.wait(10) == 0
        finally:
            if emulator.poll() is None:
                emulator.kill()
    out = capsys.readouterr().out
    assert code == 0, out
    assert "moving to the start" in out and "completed: 201 of 201 samples" in out
    assert np.abs(np.array(status["q"]) - plan.positions[-1]).max() < 0.01  # the emulated arm is at the goal
