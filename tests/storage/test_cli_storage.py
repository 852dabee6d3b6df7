"""``kinteach-cli info`` and ``import``: summaries, imports into a workspace, and bad input that changes nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.motion_file import load_motion
from kinteach_gui.storage.workspace import Workspace
from tests.conftest import shared_fixture
from tests.storage.helpers import UR, trajectory, write_ros1_bag
from tests.storage.test_workspace import record, snapshot


def test_import_the_thesis_bag_and_motion(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ws = tmp_path / "ws"
    bag = shared_fixture("roy_dmp/Pick_and_place_1.bag")
    assert cli.main(["import", str(bag), "--workspace", str(ws), "--robot", "ur3"]) == 0
    assert cli.main(["import", str(bag) + ".yaml", "--workspace", str(ws), "--robot", "ur3"]) == 0
    out = capsys.readouterr().out
    assert "imported 2003 samples (16.039 s, joints shoulder_pan_joint, shoulder_lift_joint, elbow_joint" in out
    demo = load_demonstration(ws / "recordings" / "Pick_and_place_1")
    np.testing.assert_allclose(demo.positions, load_demonstration(bag, UR).positions)
    assert demo.robot == "ur3"
    motion = load_motion(ws / "motions" / "Pick_and_place_1" / "v001.yaml")
    assert motion.robot == "ur3" and motion.formulation == "rosdmp"


def test_info_json_for_every_kind(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    workspace = Workspace(tmp_path / "ws")
    path = record(workspace, "demo")
    assert cli.main(["info", str(path), "--json"]) == 0
    bag = json.loads(capsys.readouterr().out)
    assert bag["type"] == "bag" and bag["samples"] == 50 and bag["recording"]["robot"] == "ur5"
    assert cli.main(["info", str(shared_fixture("roy_dmp/polyscope_smooth_pick_place.bag.yaml")), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["weights"] == [6, 51]
    (tmp_path / "cell.yaml").write_text("schema_version: 1\ntable: {size: [1, 1]}\n")
    assert cli.main(["info", str(tmp_path / "cell.yaml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["type"] == "scene"


def test_import_to_csv_and_back(tmp_path: Path) -> None:
    stamps, q = trajectory()
    bag = write_ros1_bag(tmp_path / "other.bag", stamps, q)
    assert cli.main(["import", str(bag), "--out", str(tmp_path / "out.csv"), "--robot", "ur5"]) == 0
    assert cli.main(["import", str(tmp_path / "out.csv"), "--workspace", str(tmp_path / "ws"), "--robot", "ur5"]) == 0
    np.testing.assert_allclose(load_demonstration(tmp_path / "ws" / "recordings" / "out").positions, q, atol=1e-12)


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda p: p / "nothing.bag", "does not exist"),
        (lambda p: (p / "junk.bag").write_bytes(b"#ROSBAG V2.0\n" + b"\x07" * 300) and p / "junk.bag", "junk.bag"),
        (lambda p: (p / "evil.yaml").write_text("!!python/object/apply:os.system ['true']\n") and p / "evil.yaml", "refused"),
        (lambda p: (p / "bad.csv").write_text("t,a\n0,1\n1,x\n") and p / "bad.csv", "'x' is not a number"),
    ],
)
def test_failed_imports_exit_2_and_change_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str], make, problem: str) -> None:
    workspace = Workspace(tmp_path / "ws")
    record(workspace, "precious")
    before = snapshot(workspace.root)
    source = make(tmp_path)
    assert cli.main(["import", str(source), "--workspace", str(workspace.root)]) == 2
    assert problem in capsys.readouterr().err
    assert snapshot(workspace.root) == before


def test_import_never_overwrites(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    workspace = Workspace(tmp_path / "ws")
    stamps, q = trajectory()
    bag = write_ros1_bag(tmp_path / "precious.bag", stamps, q)
    record(workspace, "precious")
    before = snapshot(workspace.root)
    assert cli.main(["import", str(bag), "--workspace", str(workspace.root)]) == 2
    assert "a recording named 'precious' already exists" in capsys.readouterr().err
    assert snapshot(workspace.root) == before
