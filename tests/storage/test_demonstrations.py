"""Reading demonstrations: the thesis's real UR3 bags, other tools' ROS 1/ROS 2 bags, CSV, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin

from kinteach_gui.core.errors import InputError
from kinteach_gui.storage.demonstration import load_demonstration, resample, trim, write_demonstration_csv
from tests.conftest import shared_fixture
from tests.storage.helpers import ALPHABETICAL, UR, trajectory, write_ros1_bag, write_ros2_bag


@pytest.mark.parametrize(("bag", "messages", "duration", "wrist_3_max"),
                         [("Pick_and_place_1.bag", 2003, 16.04, 9.12), ("polyscope_smooth_pick_place.bag", 1237, 9.90, 5.96)])
def test_the_thesis_bags_load_in_kinematic_order(bag: str, messages: int, duration: float, wrist_3_max: float) -> None:
    path = shared_fixture(f"roy_dmp/{bag}")
    demo = load_demonstration(path, UR)
    # The thesis's motion file lists its demo's first and last poses in kinematic order.
    text = shared_fixture(f"roy_dmp/{bag}.yaml").read_text()
    tail = yaml.safe_load(text[text.index("\nduration:"):text.index("\nname:")])
    assert tail["joints"] == list(UR)
    assert demo.joint_names == UR
    assert demo.positions.shape == (messages, 6)
    np.testing.assert_allclose(demo.positions[0], tail["initial_pose"], atol=1e-9)
    np.testing.assert_allclose(demo.positions[-1], tail["final_pose"], atol=1e-9)
    assert demo.duration == pytest.approx(duration, abs=0.01)
    assert demo.period == pytest.approx(0.008, abs=1e-4)  # 125 Hz, the CB3 driver's rate
    assert demo.positions[:, 5].max() == pytest.approx(wrist_3_max, abs=0.01)  # beyond 2π is real, not an error
    assert len(demo.sha256) == 64


def test_names_are_mapped_from_alphabetical_order(tmp_path: Path) -> None:
    stamps, q = trajectory()
    for path in (write_ros1_bag(tmp_path / "a.bag", stamps, q),
                 write_ros2_bag(tmp_path / "b", stamps, q),
                 write_ros2_bag(tmp_path / "c", stamps, q, plugin=StoragePlugin.SQLITE3)):
        demo = load_demonstration(path, UR)
        np.testing.assert_allclose(demo.positions, q)
        np.testing.assert_allclose(demo.times, (stamps - stamps[0]) / 1e9)
        assert load_demonstration(path).joint_names == ALPHABETICAL  # unasked, the file's order


def test_a_bare_mcap_file_from_another_tool_loads(tmp_path: Path) -> None:
    stamps, q = trajectory()
    bag = write_ros2_bag(tmp_path / "bag", stamps, q)
    demo = load_demonstration(next(bag.glob("*.mcap")), UR)
    np.testing.assert_allclose(demo.positions, q)


def test_irregular_time_stamps_are_detected_and_handled(tmp_path: Path) -> None:
    stamps, q = trajectory(100)
    stamps = stamps.copy()
    stamps[40:] += 100_000_000  # a 100 ms gap
    headers = stamps[np.r_[0:10, 11, 10, 12:100]]  # the driver stamped two messages out of order
    q = q[np.r_[0:10, 11, 10, 12:100]]
    stamps, headers = np.insert(stamps, 50, stamps[50] + 1), np.insert(headers, 50, headers[50])  # a duplicate stamp
    q = np.insert(q, 50, q[50], axis=0)
    demo = load_demonstration(write_ros2_bag(tmp_path / "irregular", stamps, q, header_stamps=headers), UR)
    notes = " | ".join(demo.notes)
    assert "non-increasing time stamps; samples sorted" in notes
    assert "1 duplicate time stamps dropped" in notes
    assert "1 gaps longer than 3× the 8.0 ms period (longest 108.0 ms" in notes
    assert len(demo.times) == 100 and np.all(np.diff(demo.times) > 0)


def test_trim_and_resample(tmp_path: Path) -> None:
    stamps, q = trajectory(300)
    q = q.copy()
    q[:50] = q[50]
    q[250:] = q[250]
    demo = load_demonstration(write_ros2_bag(tmp_path / "still", stamps, q), UR)
    trimmed = trim(demo, 0.001)
    assert trimmed.duration == pytest.approx(200 * 0.008, abs=0.02)
    assert "trimmed 0.400 s motionless at the start and 0.392 s at the end" in trimmed.notes[-1]
    uniform = resample(trimmed, 0.002)
    assert np.allclose(np.diff(uniform.times), 0.002)
    np.testing.assert_allclose(uniform.positions[::4][:10], trimmed.positions[:10], atol=1e-12)
    with pytest.raises(InputError, match="nothing is left after trimming"):
        trim(demo, 100.0)
    with pytest.raises(InputError, match="resampling period must be from 0.0001 to 1 s"):
        resample(demo, 0.0)


def test_csv_round_trip(tmp_path: Path) -> None:
    stamps, q = trajectory()
    demo = load_demonstration(write_ros2_bag(tmp_path / "bag", stamps, q), UR)
    write_demonstration_csv(demo, tmp_path / "demo.csv")
    again = load_demonstration(tmp_path / "demo.csv")
    assert again.joint_names == UR
    np.testing.assert_allclose(again.positions, demo.positions)
    np.testing.assert_allclose(again.times, demo.times, atol=1e-9)


def _bag_with(tmp_path: Path, name: str, **kwargs) -> Path:
    stamps, q = trajectory(20)
    return write_ros2_bag(tmp_path / name, stamps, q, **kwargs)


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda p: p / "missing.bag", "does not exist"),
        (lambda p: (p / "random.bag").write_bytes(np.random.default_rng(0).bytes(5000)) and p / "random.bag", "is not a readable ROS bag"),
        (lambda p: (p / "random.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 50) and p / "random.mcap", "is not a readable ROS bag"),
        (lambda p: _bag_with(p, "other", topic="/arm/joints"), "no /joint_states topic; topics found: /arm/joints (sensor_msgs/msg/JointState)"),
        (lambda p: _bag_with(p, "few", names=UR[:5]), "joint 'wrist_3_joint' is missing; the file has shoulder_pan_joint"),
    ],
)
def test_bad_bags_say_what_is_wrong(tmp_path: Path, make, problem: str) -> None:
    path = make(tmp_path)
    with pytest.raises(InputError) as error:
        load_demonstration(path, UR)
    assert problem in str(error.value)
    assert str(path) in str(error.value)


def test_a_truncated_ros1_bag_is_refused(tmp_path: Path) -> None:
    stamps, q = trajectory(500)
    data = write_ros1_bag(tmp_path / "full.bag", stamps, q).read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="cut.bag"):
        load_demonstration(cut, UR)


def test_nan_positions_are_refused(tmp_path: Path) -> None:
    stamps, q = trajectory(20)
    q = q.copy()
    q[7, 2] = np.nan
    with pytest.raises(InputError, match="sample 7: elbow_joint is nan rad; joint positions must be finite"):
        load_demonstration(write_ros2_bag(tmp_path / "nan", stamps, q), UR)


def test_an_empty_bag_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="/joint_states has no messages"):
        load_demonstration(write_ros2_bag(tmp_path / "empty", np.zeros(0, dtype=np.int64), np.zeros((0, 6))), UR)


def test_wrong_message_type_on_the_joint_topic(tmp_path: Path) -> None:
    from rosbags.rosbag2 import Writer

    from kinteach_gui.storage import messages

    with Writer(tmp_path / "wrong", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        c = writer.add_connection("/joint_states", messages.POSE_STAMPED, typestore=messages.TYPESTORE)
        writer.write(c, 1, messages.pose_stamped(1, np.array([0, 0, 0, 1, 0, 0, 0.0])))
    with pytest.raises(InputError, match="carries geometry_msgs/msg/PoseStamped; expected sensor_msgs/JointState"):
        load_demonstration(tmp_path / "wrong", UR)


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("x,a\n0,1\n", "the header is 'x,a'; expected 't,<joint names>'"),
        ("t,a\n0,1\n1,zz\n", "line 3, column 'a': 'zz' is not a number"),
        ("t,a\n0,1\n1\n", "line 3 has 1 values; the header has 2"),
        ("t,a\n0,nan\n1,2\n", "line 2, column 'a': 'nan' is not a finite number"),
        ("t,a\n0,1\n", "1 sample; a demonstration needs at least 2"),
        ("t,a\n0,1\n0,2\n", "only 1 distinct time stamp"),
    ],
)
def test_bad_csv_recordings(tmp_path: Path, text: str, problem: str) -> None:
    path = tmp_path / "rec.csv"
    path.write_text(text)
    with pytest.raises(InputError) as error:
        load_demonstration(path)
    assert problem in str(error.value)
