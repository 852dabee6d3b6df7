"""``kinteach-cli learn REC REC ...``: one motion from several real-based demonstrations, planned and checked."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinteach_gui import cli
from kinteach_gui.core.errors import InputError
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene
from kinteach_gui.storage.demonstration import Demonstration, load_demonstration, write_demonstration_csv
from kinteach_gui.storage.joint_csv import read_plan_csv
from kinteach_gui.storage.motion_file import load_motion
from kinteach_gui.teaching.learning import LearnParameters, learn
from kinteach_gui.teaching.learning_several import learn_several
from tests.conftest import shared_fixture

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def base() -> Demonstration:
    bag = shared_fixture("roy_dmp/Pick_and_place_1.bag")
    return load_demonstration(bag, load_robot("ur3").joint_names, trim_threshold=0.01)


def variant(base: Demonstration, seed: int, tremor_rad: float = 0.002, offset: tuple[int, float, float, float] | None = None,
            span: tuple[float, float] | None = None) -> Demonstration:
    """The real demonstration re-timed (±4 % speed), with smooth joint tremor; ``offset`` (joint, rad, from, to [phase])
    adds a bump to one joint; ``span`` keeps only that part of it [phase]."""
    rng = np.random.default_rng(seed)
    t, q = base.times, base.positions
    speed = 1 + 0.04 * rng.uniform(-1, 1)
    grid = np.arange(0, t[-1] / speed, 0.008)
    moved = np.column_stack([np.interp(grid * speed, t, q[:, j]) for j in range(q.shape[1])])
    kernel = np.exp(-0.5 * (np.arange(-30, 31) / 10) ** 2)
    noise = np.column_stack([np.convolve(rng.standard_normal(len(grid) + 60), kernel, "valid")[:len(grid)] for _ in q.T])
    moved += noise / noise.std(axis=0) * tremor_rad
    phase = grid / grid[-1]
    if offset is not None:
        joint, size, a, b = offset
        moved[:, joint] += size * np.clip(np.sin(np.pi * (phase - a) / (b - a)), 0, None) * ((phase > a) & (phase < b))
    if span is not None:
        keep = (phase >= span[0]) & (phase <= span[1])
        grid, moved = grid[keep] - grid[keep][0], moved[keep]
    return Demonstration(grid, moved, base.joint_names, Path(f"variant-{seed}.csv"), f"{seed:064d}", robot="ur3")


def write(demo: Demonstration, folder: Path) -> Path:
    path = folder / demo.source.name
    write_demonstration_csv(demo, path)
    return path


def test_learn_from_three_recordings_then_plan_and_check(tmp_path: Path, base: Demonstration,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    paths = [write(variant(base, s), tmp_path) for s in range(3)]
    motion, plan = tmp_path / "m.yaml", tmp_path / "p.csv"
    assert cli.main(["learn", *map(str, paths), "--robot", "ur3", "--out", str(motion)]) == 0
    out = capsys.readouterr().out
    assert "aligned 3 demonstrations" in out and "3 of 3 demonstrations, GMR with" in out
    assert out.count(", DTW cost ") == 3 and "reference, DTW cost 0.0 mm" in out
    stored = load_motion(motion)
    assert stored.parameters["model"] == "gmr" and stored.parameters["n_components"] >= 4
    assert [d["role"] for d in stored.demonstrations].count("reference") == 1
    assert {d["path"] for d in stored.demonstrations} == {str(p) for p in paths}
    assert cli.main(["plan", str(motion), "--out", str(plan)]) == 0
    assert cli.main(["check", str(plan), "--robot", "ur3"]) == 0
    assert read_plan_csv(plan).positions.shape[1] == 6
    capsys.readouterr()
    assert cli.main(["info", str(motion), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["model"] == "gmr" and len(info["demonstrations"]) == 3 and info["uncertain_parts"] == []


def test_a_part_where_the_demonstrations_disagree_is_listed_by_info(tmp_path: Path, base: Demonstration,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    # The shoulder lift differs by ±25 mrad between 40 % and 60 % of the motion (≈ 6 mm at the TCP, 2σ ≈ 20 mm).
    sizes = (-0.025, -0.0125, 0.0, 0.0125, 0.025)
    paths = [write(variant(base, 10 + i, offset=(1, size, 0.4, 0.6)), tmp_path) for i, size in enumerate(sizes)]
    motion = tmp_path / "m.yaml"
    assert cli.main(["learn", *map(str, paths), "--robot", "ur3", "--out", str(motion)]) == 0
    assert "demonstrate again: " in capsys.readouterr().out
    assert cli.main(["info", str(motion), "--json"]) == 0
    parts = json.loads(capsys.readouterr().out)["uncertain_parts"]
    assert len(parts) == 1, parts
    part = parts[0]
    # Within the bump, around its peak at 50 %, where the spread passes 10 mm.
    assert 0.38 <= part["start_phase"] < 0.5 < part["end_phase"] <= 0.62
    assert part["spread_mm"] > 10 and "disagree" in part["reason"] and part["coverage"] == 5
    assert 0 <= part["start_s"] < part["end_s"] <= load_motion(motion).duration


def test_a_partial_demonstration_fills_what_the_bayesian_model_lacks(base: Demonstration) -> None:
    model, scene = load_robot("ur3"), default_scene()
    whole = [variant(base, 20 + i, span=None) for i in range(1)]
    pieces = [variant(base, 30 + i, span=(0.0, 0.4)) for i in range(3)] + [variant(base, 40 + i, span=(0.6, 1.0)) for i in range(3)]
    parameters = LearnParameters("joint")
    # One whole demonstration and pieces of either end: the middle is covered once.
    before = learn_several(whole, parameters, model, scene, method="bgmm", partial=pieces)
    assert before.roles == ("reference", *["partial"] * 6)
    middle = (before.mean_path.times > 0.45 * before.mean_path.times[-1]) & (before.mean_path.times < 0.55 * before.mean_path.times[-1])
    ends = (before.mean_path.times < 0.3 * before.mean_path.times[-1]) | (before.mean_path.times > 0.7 * before.mean_path.times[-1])
    assert np.median(before.mean_path.coverage[middle]) == 1 and np.median(before.mean_path.coverage[ends]) == 4
    extra = [variant(base, 50 + i, span=(0.3, 0.7)) for i in range(3)]
    after = learn_several(whole, parameters, model, scene, method="bgmm", partial=pieces + extra)
    assert np.median(after.mean_path.coverage[middle]) == 4
    assert np.max(after.mean_path.position_spread[middle]) < np.max(before.mean_path.position_spread[middle])
    goal = after.learned.reproduced_tcp[-1]
    assert np.linalg.norm(goal - after.learned.demonstrated_tcp[-1]) < 0.005


def test_several_demonstrations_refuse_what_they_cannot_learn(tmp_path: Path, base: Demonstration,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    paths = [write(variant(base, s), tmp_path) for s in range(2)]
    assert cli.main(["learn", *map(str, paths), "--formulation", "rosdmp", "--robot", "ur3", "--out", str(tmp_path / "a.yaml")]) == 2
    assert "ROS-DMP one reproduces a single recording" in capsys.readouterr().err
    assert cli.main(["learn", *map(str, paths), "--out", str(tmp_path / "b.yaml")]) == 2  # CSV: no robot, no TCP
    assert "has no /tcp_pose; name the robot (command line: --robot)" in capsys.readouterr().err
    other = Demonstration(base.times, base.positions[:, :5], base.joint_names[:5], Path("five.csv"), "0" * 64)
    with pytest.raises(InputError, match="must be of one robot"):
        learn_several([base, other], LearnParameters("joint"), load_robot("ur3"), default_scene())
    with pytest.raises(InputError, match="valid"):
        learn_several([base], LearnParameters("joint"), load_robot("ur3"), default_scene(), method="kmeans")
    assert not (tmp_path / "a.yaml").exists() and not (tmp_path / "b.yaml").exists()


def test_cartesian_from_several(base: Demonstration) -> None:
    model, scene = load_robot("ur3"), default_scene()
    demos = [variant(base, s) for s in range(3)]
    result = learn_several(demos, LearnParameters("cartesian"), model, scene)
    assert result.learned.motion.formulation == "cartesian" and result.learned.motion.start_joints is not None
    reference = result.aligned_tcp[result.roles.index("reference")]
    assert np.max(np.linalg.norm(result.mean_path.position - reference, axis=1)) < 0.006
    assert np.max(np.abs(result.mean_path.mean)) < 0.01  # rotation from the reference's: the tremor's few mrad
    # The DMP follows the mean as it follows one demonstration (this trimmed recording starts moving: ≈ 10 mm each).
    single = learn(demos[result.roles.index("reference")], LearnParameters("cartesian"), model, scene)
    assert result.learned.rms_error < 1.5 * single.rms_error


def test_a_partial_demonstration_of_another_motion_is_left_out(base: Demonstration) -> None:
    model, scene = load_robot("ur3"), default_scene()
    piece = variant(base, 60, span=(0.3, 0.6))
    elsewhere = Demonstration(piece.times, piece.positions + np.array([0.4, 0.3, 0, 0, 0, 0]), piece.joint_names,
                              Path("elsewhere.csv"), "1" * 64, robot="ur3")
    result = learn_several([variant(base, 61), variant(base, 62)], LearnParameters("joint"), model, scene,
                           partial=[piece, elsewhere])
    assert result.roles[2:] == ("partial", "outlier")
    assert any("elsewhere.csv left out: the part it matches best is" in note for note in result.learned.notes)
    assert result.learned.motion.demonstrations[3]["role"] == "outlier"


def test_an_outlier_among_three_a_too_short_one_and_the_same_recording_twice(base: Demonstration) -> None:
    model, scene = load_robot("ur3"), default_scene()
    a, b = variant(base, 70), variant(base, 71)
    other = Demonstration(a.times, a.positions[::-1].copy(), a.joint_names, Path("backwards.csv"), "7" * 64, robot="ur3")
    result = learn_several([a, b, other], LearnParameters("joint"), model, scene)
    assert result.roles[2] == "outlier" and sorted(result.roles[:2]) == ["member", "reference"]
    assert any("backwards.csv left out: it is" in note and "mm RMS from the reference" in note for note in result.learned.notes)
    short = Demonstration(a.times[:40], a.positions[:40], a.joint_names, Path("short.csv"), "8" * 64, robot="ur3")
    result = learn_several([a, b, short], LearnParameters("joint"), model, scene)
    assert result.roles[2] == "outlier"
    assert any("short.csv left out: it lasts 0.04× the median duration" in note for note in result.learned.notes)
    with pytest.raises(InputError, match="the same recording twice"):
        learn_several([a, b, a], LearnParameters("joint"), model, scene)


def test_a_local_bump_in_one_of_five_is_a_part_to_redo_not_an_outlier(base: Demonstration) -> None:
    demos = [variant(base, 80 + i, tremor_rad=0.0005) for i in range(4)] + [variant(base, 84, tremor_rad=0.0005,
                                                                                  offset=(1, 0.08, 0.75, 0.85))]
    result = learn_several(demos, LearnParameters("joint"), load_robot("ur3"), default_scene())
    assert "outlier" not in result.roles
    assert result.parts and all(0.72 <= p.start_phase and p.end_phase <= 0.88 for p in result.parts), \
        [p.to_dict() for p in result.parts]
