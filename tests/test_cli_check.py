"""``kinteach-cli check``: exit 0 for a safe plan, 1 for an unsafe one, 2 for bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from kinteach_gui import cli
from kinteach_gui.bench.validate import PICK_PLACE_SCENE, pick_and_place
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.storage.joint_csv import read_plan_csv, write_plan_csv

UR_HEADER = "t,shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint"


@pytest.fixture(scope="module")
def safe(tmp_path_factory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("plans")
    plan, _ = pick_and_place(1001)
    write_plan_csv(plan, folder / "pick.csv")
    (folder / "cell.yaml").write_text(yaml.safe_dump(PICK_PLACE_SCENE))
    return folder / "pick.csv", folder / "cell.yaml"


def test_a_safe_plan_passes(safe, capsys: pytest.CaptureFixture[str]) -> None:
    plan, scene = safe
    assert cli.main(["check", str(plan), "--robot", "ur5", "--scene", str(scene)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("OK: 1001 samples over 10.000 s are within limits and collision-free, between samples included.")
    assert "Certificate: " in out


def test_json_report(safe, capsys: pytest.CaptureFixture[str]) -> None:
    plan, scene = safe
    assert cli.main(["check", str(plan), "--robot", "ur5", "--scene", str(scene), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is True and len(report["certificate"]) == 64
    assert report["min_clearance_m"] > 0.005 and report["stats"]["samples"] == 1001


def test_an_unsafe_plan_exits_1_with_the_first_violation(safe, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = read_plan_csv(safe[0])
    positions = plan.positions.copy()
    positions[:, 1] = np.linspace(-1.57, 0.6, len(positions))  # shoulder down into the table
    write_plan_csv(JointPlan(plan.times, positions, plan.joint_names), tmp_path / "down.csv")
    assert cli.main(["check", str(tmp_path / "down.csv"), "--robot", "ur5", "--json"]) == 1
    first = json.loads(capsys.readouterr().out)["first_violation"]
    assert first["kind"] in ("scene_collision", "self_collision") and first["pair"]
    # In words: no clearance is claimed as a bound, since no pair was followed past its first violation.
    assert cli.main(["check", str(tmp_path / "down.csv"), "--robot", "ur5"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("FAILED: ") and "Smallest clearance found: " in out and "at least" not in out


def test_plan_csv_round_trips(safe) -> None:
    plan = read_plan_csv(safe[0])
    again = Path(safe[0]).with_name("again.csv")
    write_plan_csv(plan, again)
    assert read_plan_csv(again).digest() == plan.digest()


ROW = ",".join(["0.0"] * 7)


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("", "the file is empty"),
        (b"t,a\n\xff\xfe,1\n", "is not UTF-8 text"),
        (UR_HEADER + "\n", "a plan needs at least 2 samples, got 0"),
        ("time,a,b\n0,1,2\n", "expected 't,<joint names>'"),
        (UR_HEADER + "\n" + ROW + "\n0.1,0,0,nan,0,0,0\n", "line 3, column 'elbow_joint': 'nan' is not a finite number"),
        (UR_HEADER + "\n" + ROW + "\n0.1,0,0,x,0,0,0\n", "line 3, column 'elbow_joint': 'x' is not a number"),
        (UR_HEADER + "\n" + ROW + "\n0.1,0,0,0\n", "line 3 has 4 values; the header has 7"),
        (UR_HEADER + "\n0.5,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n", "time 0.5 s does not increase"),
        ("t,shoulder_pan_joint,elbow_joint\n0,0,0\n1,0,0\n", "missing: shoulder_lift_joint, wrist_1_joint"),
    ],
)
def test_bad_plans_exit_2_saying_what_is_wrong(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, problem: str) -> None:
    path = tmp_path / "plan.csv"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    assert cli.main(["check", str(path), "--robot", "ur5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinteach-cli check: ")
    assert problem in err


def test_bad_scene_and_options_exit_2(safe, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.yaml").write_text("schema_version: 1\ntable: {size: [1, 1], thickness: 0.001}\n")
    assert cli.main(["check", str(safe[0]), "--robot", "ur5", "--scene", str(tmp_path / "bad.yaml")]) == 2
    assert "too thin" in capsys.readouterr().err
    assert cli.main(["check", str(safe[0]), "--robot", "ur5", "--clearance", "-1"]) == 2
    assert "--clearance -1.0 is out of range" in capsys.readouterr().err


def test_the_installed_command(safe) -> None:
    exe = Path(sys.executable).with_name("kinteach-cli")
    result = subprocess.run([str(exe), "check", str(safe[0]), "--robot", "ur9"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "invalid choice: 'ur9'" in result.stderr
    result = subprocess.run([str(exe), "check", "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "--scene SCENE.yaml" in result.stdout


def test_check_under_a_workspaces_cell_settings(safe, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kinteach_gui.robot.scene import scene_from_dict
    from kinteach_gui.robot.validation import ValidationOptions, safety_digest
    from kinteach_gui.storage.cell_settings import CellSettings, write_cell_settings

    plan, scene = safe
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "pick.yaml").write_text(scene.read_text())
    write_cell_settings(tmp_path, CellSettings(scene="pick.yaml", speed_limit=0.3))
    assert cli.main(["check", str(plan), "--robot", "ur5", "--workspace", str(tmp_path), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert "the cell's speed limit, 30% of rated" in report["first_violation"]["message"]
    expected = safety_digest(scene_from_dict(yaml.safe_load(scene.read_text())).digest, ValidationOptions(speed_limit=0.3))
    assert report["safety_sha256"] == expected
    write_cell_settings(tmp_path, CellSettings(scene="pick.yaml"))
    assert cli.main(["check", str(plan), "--robot", "ur5", "--workspace", str(tmp_path)]) == 0
    assert "Safety settings: " in capsys.readouterr().out


@pytest.mark.parametrize(("extra", "problem"), [
    (["--clearance", "0.01"], "leave out --clearance"),
    (["--speed-limit", "0.5", "--joint-margin", "0.1"], "leave out --joint-margin, --speed-limit"),
    (["--scene", "cell.yaml"], "--workspace checks in the cell's own scene; leave out --scene"),
])
def test_check_with_a_workspace_and_its_own_limits_is_refused(safe, tmp_path: Path, extra: list[str], problem: str,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    plan, _ = safe
    assert cli.main(["check", str(plan), "--robot", "ur5", "--workspace", str(tmp_path), *extra]) == 2
    assert problem in capsys.readouterr().err


def test_check_and_execute_say_when_the_cell_settings_are_damaged(safe, tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    plan, _ = safe
    (tmp_path / "safety.yaml").write_text("schema_version: 1\nspeed_limit: 3\n")
    for command in (["check", str(plan), "--robot", "ur5", "--workspace", str(tmp_path)],
                    ["execute", str(plan), "--robot", "ur5", "--workspace", str(tmp_path)]):
        assert cli.main(command) == 2
        assert "speed_limit must be a number from 0.05 to 1, got 3" in capsys.readouterr().err
    assert cli.main(["check", str(plan), "--robot", "ur5", "--speed-limit", "1.5"]) == 2
    assert "--speed-limit 1.5 is out of range" in capsys.readouterr().err
