"""Motion files and the thesis's motion YAML: round trips, validation, and hostile YAML that runs nothing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.storage.motion_file import MotionFile, load_motion, save_motion
from kinteach_gui.storage.thesis_motion import load_thesis_motion
from tests.conftest import shared_fixture
from tests.storage.helpers import UR


def motion(**changes) -> MotionFile:
    fields = dict(name="pick", formulation="joint", joint_names=UR, parameters={"K": 100.0, "D": 20.0, "n_bases": 50},
                  weights=np.arange(300.0).reshape(6, 50) / 7, start=np.zeros(6), goal=np.ones(6), duration=4.5, robot="ur5",
                  source_path="recordings/pick", source_sha256="ab" * 32)
    return MotionFile(**(fields | changes))


PART = {"start_s": 1.0, "end_s": 2.0, "start_phase": 0.2, "end_phase": 0.4, "reason": "the demonstrations disagree",
        "spread_mm": 14.0, "coverage": 5}


def test_a_motion_from_several_demonstrations_keeps_them_and_its_uncertain_parts(tmp_path: Path) -> None:
    sources = ({"path": "recordings/a", "sha256": "1" * 64, "role": "reference", "cost_mm": 0.0},
               {"path": "recordings/b", "sha256": "2" * 64, "role": "partial", "cost_mm": 81.5})
    original = motion(demonstrations=sources, uncertain_parts=(PART,))
    again = load_motion(save_motion(original, tmp_path / "m.yaml"))
    assert again.demonstrations == sources and again.uncertain_parts == (PART,)
    assert "demonstrations" not in motion().to_dict()  # one recording: the file is as before


def test_round_trip(tmp_path: Path) -> None:
    original = motion()
    again = load_motion(save_motion(original, tmp_path / "m.yaml"))
    assert again.to_dict() == original.to_dict()
    np.testing.assert_array_equal(again.weights, original.weights)  # floats survive YAML exactly
    assert "weights:" in (tmp_path / "m.yaml").read_text()  # human-readable


def _broken(tmp_path: Path, **edits) -> Path:
    data = motion().to_dict()
    for key, value in edits.items():
        if value is ...:
            del data[key]
        else:
            data[key] = value
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("edits", "problem"),
    [
        ({"schema_version": 7}, "schema_version: version 7 is not supported"),
        ({"formulation": "promp"}, "unknown formulation 'promp'; valid: joint, cartesian, rosdmp"),
        ({"weights": [[1.0, 2.0]] * 5}, "weights: expected 6 rows"),
        ({"weights": [[1.0, 2.0]] * 5 + [[1.0]]}, "rows have different lengths [1, 2]"),
        ({"weights": [[1.0, float("nan")]] * 6}, "weights[0][1]: expected a finite number, got nan"),
        ({"start": [0.0] * 5}, "start: has 5 values; expected 6"),
        ({"goal": "home"}, "goal: expected a non-empty list of numbers"),
        ({"duration": -1}, "duration: expected a number of seconds from 0.001 to 86400"),
        ({"duration": ...}, "missing key 'duration'"),
        ({"joint_names": ["a", "a", "b", "c", "d", "e"]}, "joint_names: expected a list of distinct"),
        ({"parameters": {"K": None}}, "parameters.K: expected a finite number"),
        ({"version": 2, "parent_version": 5}, "parent_version: expected null or a version below 2"),
        ({"created": "yesterday"}, "created: expected an ISO 8601 time"),
        ({"extra": 1}, "unknown key 'extra'"),
        ({"demonstrations": "a.bag"}, "demonstrations: expected a list of at most 1000 mappings"),
        ({"demonstrations": [{"path": "a", "sha256": "b", "role": "boss", "cost_mm": 0}]},
         "demonstrations[0].role: unknown role 'boss'; valid: reference, member, outlier, partial"),
        ({"demonstrations": [{"path": "a", "sha256": "b", "role": "member", "cost_mm": float("nan")}]},
         "demonstrations[0].cost_mm: expected a number from 0 to 1e+09, got nan"),
        ({"demonstrations": [{"path": "a", "role": "member", "cost_mm": 1}]},
         "demonstrations[0]: expected a mapping with exactly path, sha256, role, cost_mm"),
        ({"demonstrations": [{"path": "a", "sha256": "b", "role": "member", "cost_mm": 1}] * 1001},
         "demonstrations: expected a list of at most 1000"),
        ({"uncertain_parts": [PART | {"end_s": 99.0}]}, "uncertain_parts[0]: expected 0 ≤ start ≤ end ≤ the duration (4.5 s)"),
        ({"uncertain_parts": [PART | {"spread_mm": -1}]}, "uncertain_parts[0].spread_mm: expected a number from 0"),
        ({"uncertain_parts": [PART | {"coverage": 1.5}]}, "coverage as a whole number of demonstrations"),
    ],
)
def test_validation_names_the_first_problem(tmp_path: Path, edits: dict, problem: str) -> None:
    path = _broken(tmp_path, **edits)
    with pytest.raises(InputError) as error:
        load_motion(path)
    assert problem in str(error.value)
    assert str(path) in str(error.value)


HOSTILE = [
    "!!python/object/apply:os.system ['touch {marker}']\n",
    "x: !!python/object/apply:subprocess.check_call [['touch', '{marker}']]\n",
    "x: !!python/object/new:os.system ['touch {marker}']\n",
    "x: !!python/name:os.system\n",
    "computed_dmp: !!python/object/new:dmp.srv._LearnDMPFromDemo.LearnDMPFromDemoResponse\n"
    "  state: [[!!python/object/apply:os.system ['touch {marker}']], 1.0]\n",
]


@pytest.mark.parametrize("template", HOSTILE)
def test_hostile_yaml_is_refused_and_runs_nothing(tmp_path: Path, template: str) -> None:
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.yaml"
    path.write_text(template.format(marker=marker))
    for loader in (load_motion, load_thesis_motion):
        with pytest.raises(InputError) as error:
            loader(path)
        assert "evil.yaml" in str(error.value)
    assert not marker.exists()


@pytest.mark.parametrize("name", ["Pick_and_place_1", "polyscope_smooth_pick_place"])
def test_the_thesis_motions_import(tmp_path: Path, name: str) -> None:
    motion = load_thesis_motion(shared_fixture(f"roy_dmp/{name}.bag.yaml"))
    assert motion.formulation == "rosdmp" and motion.name == name
    assert motion.joint_names == UR
    assert motion.weights.shape == (6, 51)  # 51 Fourier weights per joint
    assert motion.parameters["K"] == [100.0] * 6 and motion.parameters["D"] == [20.0] * 6
    assert motion.parameters["dt"] == 0.008
    assert motion.duration == pytest.approx({"Pick_and_place_1": 16.016}.get(name, motion.duration))
    stored = load_motion(save_motion(motion, tmp_path / "m.yaml"))
    np.testing.assert_array_equal(stored.weights, motion.weights)
    assert stored.source_sha256 == motion.source_sha256 and len(stored.source_sha256) == 64
