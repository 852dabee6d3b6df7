"""Cartesian path → joint path: smooth paths convert; unreachable poses and flips name their sample."""

from __future__ import annotations

import re

import numpy as np
import pytest

from kinteach_gui.core.errors import ValidationFailed
from kinteach_gui.core.transforms import pose_from_xyz_rpy
from kinteach_gui.robot.kinematics import IKSolver
from kinteach_gui.robot.model import load_robot


@pytest.fixture
def ik() -> IKSolver:
    return IKSolver(load_robot("ur5"), pose_from_xyz_rpy([0, 0, 0.15], [0, 0, 0]))


def line(start, end, count: int, rpy=(np.pi, 0, 0)) -> np.ndarray:
    return np.stack([pose_from_xyz_rpy(p, rpy) for p in np.linspace(start, end, count)])


SEED = np.array([-0.5, -1.6, 1.8, -1.8, -1.57, 0.0])


def test_a_straight_line_becomes_a_smooth_joint_path(ik: IKSolver) -> None:
    poses = line((0.45, -0.2, 0.3), (0.45, 0.2, 0.3), 41)
    q = ik.cartesian_to_joint_path(poses, SEED)
    assert q.shape == (41, 6)
    assert np.max(np.abs(np.diff(q, axis=0))) < 0.1
    reached = np.stack([ik.tcp_pose(row) for row in q])
    np.testing.assert_allclose(reached[:, :3, 3], poses[:, :3, 3], atol=1e-5)


def test_a_finely_sampled_path_has_no_acceleration_from_ik_leftovers(ik: IKSolver) -> None:
    """Each sample solved only to the reach tolerance left a different joint offset, which at
    2 ms was ~25 rad/s² of acceleration that no slower timing removes."""
    dt = 0.002
    s = np.linspace(0.0, 1.0, 1001)
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5  # 2 s, at rest at both ends
    poses = np.stack([pose_from_xyz_rpy((0.45, -0.2 + 0.4 * b, 0.3), (np.pi, 0.3 * b, 0)) for b in blend])
    q = ik.cartesian_to_joint_path(poses, SEED)
    qdd = np.diff(q, 2, axis=0) / dt**2
    coarse = np.diff(q[::4], 2, axis=0) / (4 * dt) ** 2
    assert np.abs(qdd).max() < 1.2 * np.abs(coarse).max() + 0.05  # the path's own, not the solver's


def test_the_first_unreachable_pose_is_named(ik: IKSolver) -> None:
    poses = line((0.45, 0.0, 0.3), (1.45, 0.0, 0.3), 201)  # 5 mm steps, out of the UR5's reach
    with pytest.raises(ValidationFailed) as error:
        ik.cartesian_to_joint_path(poses, SEED)
    match = re.match(r"pose (\d+) \(x, y, z = \[([0-9.]+), .*\] m\) is unreachable", str(error.value))
    assert match, str(error.value)
    index, x = int(match.group(1)), float(match.group(2))
    assert x == pytest.approx(poses[index, 0, 3], abs=1e-4)
    assert 0.7 < x < 0.9  # the wrist centre is then ~0.82 m (upper arm + forearm) from the shoulder
    ik.cartesian_to_joint_path(poses[:index], SEED)  # everything before it converts


def test_a_configuration_flip_is_named(ik: IKSolver) -> None:
    poses = line((0.45, -0.2, 0.3), (0.45, 0.0, 0.3), 6)
    poses[4:] = line((0.45, -0.04, 0.3), (0.45, 0.0, 0.3), 2, rpy=(np.pi, 0, np.pi))  # tool turned 180° at pose 4
    with pytest.raises(ValidationFailed, match=r"configuration flip at pose 4: wrist_3_joint jumps by 1[0-9]{2}\.[0-9]°"):
        ik.cartesian_to_joint_path(poses, SEED)
