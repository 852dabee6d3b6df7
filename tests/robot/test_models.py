"""Robot registry: the shipped models load, agree with Pinocchio and MuJoCo, and carry their licences."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yaml

from kinteach_gui.core.transforms import quaternion_to_matrix, rotation_exp, rotation_log
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.collision import load_allowed_pairs
from kinteach_gui.robot.kinematics import IKSolver, body_poses, flange_poses, jacobian, joint_poses, tcp_poses
from kinteach_gui.robot.mjcf import collision_geom_names
from kinteach_gui.robot.mjcf import build_mjcf
from kinteach_gui.robot.model import load_robot, robot_dir
from kinteach_gui.robot.scene import default_scene

UR_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")


def random_configurations(model, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    low, high = model.sampling_bounds()
    return rng.uniform(np.maximum(low, -np.pi), np.minimum(high, np.pi), size=(count, model.dof))


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_every_robot_ships_complete(robot_id: str) -> None:
    model = load_robot(robot_id)
    folder = robot_dir(robot_id)
    assert (folder / "LICENSE").stat().st_size > 500
    assert "From " in (folder / "SOURCE.md").read_text()
    expected = UR_JOINTS if robot_id.startswith("ur") else tuple(f"panda_joint{i}" for i in range(1, 8))
    assert model.joint_names == expected
    assert np.all(model.lower < model.home) and np.all(model.home < model.upper)
    assert np.all(np.isfinite(model.lower)) == (robot_id != "ur3")  # the UR3's wrist 3 turns endlessly
    assert np.all(model.velocity_limits > 0) and np.all(model.acceleration_limits > 0)
    links = [b.link for b in model.bodies]
    assert len(set(links)) == model.dof + 1  # base plus one link per joint
    # The UR's upper arm and forearm, a tube between two housings, are three convex pieces each.
    assert all(links.count(link) == (3 if robot_id.startswith("ur") and link in ("upper_arm_link", "forearm_link") else 1)
               for link in set(links))
    assert all(len(body.vertices) >= 4 for body in model.bodies)
    allowed = yaml.safe_load((folder / "allowed_collisions.yaml").read_text())
    assert allowed["method"]["samples"] >= 20_000
    links = {b.link for b in model.bodies}
    for pair in load_allowed_pairs(robot_id):
        assert pair <= links


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_trajectory_fk_equals_pinocchio(robot_id: str) -> None:
    model = load_robot(robot_id)
    q = random_configurations(model, 100, seed=1)
    ours = flange_poses(model, q)
    data = model.pin_model.createData()
    frame = model.pin_model.getFrameId(model.choice.flange_frame)
    for i in range(len(q)):
        pin.framesForwardKinematics(model.pin_model, data, q[i])
        np.testing.assert_allclose(ours[i], data.oMf[frame].homogeneous, atol=1e-12)


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_fk_agrees_with_mujoco(robot_id: str) -> None:
    model = load_robot(robot_id)
    mj = mujoco.MjModel.from_xml_string(build_mjcf(model, default_scene()))
    data = mujoco.MjData(mj)
    q = random_configurations(model, 200, seed=2)
    ours = joint_poses(model, q)
    tcp = tcp_poses(model, q, default_scene().flange_T_tcp)
    site = mj.site("tcp").id
    for i in range(len(q)):
        data.qpos[:] = q[i]
        mujoco.mj_kinematics(mj, data)
        for j in range(model.dof):
            body = mj.body(j + 2).id  # world, robot_base, then one body per joint
            np.testing.assert_allclose(data.xpos[body], ours[i, j, :3, 3], atol=1e-8)
            np.testing.assert_allclose(data.xmat[body].reshape(3, 3), ours[i, j, :3, :3], atol=1e-8)
        np.testing.assert_allclose(data.site_xpos[site], tcp[i, :3, 3], atol=1e-8)
        drawn = body_poses(model, q[i])[0]
        for k, name in enumerate(collision_geom_names(model)):
            geom = mj.geom(name)
            # MuJoCo re-centres a mesh geom on the mesh's own centre (mesh_pos in the mesh frame).
            centre = drawn[k, :3, :3] @ mj.mesh_pos[geom.dataid[0]] + drawn[k, :3, 3]
            np.testing.assert_allclose(data.geom_xpos[geom.id], centre, atol=1e-8)


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_jacobian_matches_finite_differences(robot_id: str) -> None:
    model = load_robot(robot_id)
    tool = default_scene().flange_T_tcp
    eps = 1e-6
    for q in random_configurations(model, 5, seed=3):
        analytic = jacobian(model, q, tool)
        numeric = np.zeros_like(analytic)
        for k in range(model.dof):
            dq = np.zeros(model.dof)
            dq[k] = eps
            plus, minus = tcp_poses(model, q + dq, tool)[0], tcp_poses(model, q - dq, tool)[0]
            numeric[:3, k] = (plus[:3, 3] - minus[:3, 3]) / (2 * eps)
            numeric[3:, k] = rotation_log(plus[:3, :3] @ minus[:3, :3].T) / (2 * eps)
        np.testing.assert_allclose(analytic, numeric, atol=1e-6)


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_ik_round_trips(robot_id: str) -> None:
    model = load_robot(robot_id)
    ik = IKSolver(model, default_scene().flange_T_tcp)
    rng = np.random.default_rng(4)
    for q in random_configurations(model, 20, seed=5):
        target = ik.tcp_pose(q)
        seed = np.clip(q + rng.uniform(-0.2, 0.2, model.dof), model.lower, model.upper)
        result = ik.solve(target, seed)
        assert result.success, result
        np.testing.assert_allclose(ik.tcp_pose(result.q)[:3, 3], target[:3, 3], atol=1e-5)
        assert np.linalg.norm(rotation_log(ik.tcp_pose(result.q)[:3, :3] @ target[:3, :3].T)) < 1e-4


def test_ik_reports_an_unreachable_pose() -> None:
    model = load_robot("ur5")
    ik = IKSolver(model)
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.5)  # the UR5 reaches 0.85 m
    result = ik.solve(far, model.home)
    assert not result.success
    assert result.position_error_m > 1.0


@pytest.mark.parametrize("w", [0.0, 2e-7, -2e-7, 1e-4, 0.05, 0.3, 1.0])
def test_a_rotation_vector_round_trips_near_half_a_turn_too(w: float) -> None:
    """A tool pointing down from its base is a rotation of almost 180°: its UR pose (a rotation vector) must give the
    same rotation back, singly and in a batch (it was 0.5° off at w = 2e-7)."""
    q = np.array([w, -0.7071, 0.7071, -1e-4])
    rotation = quaternion_to_matrix(q / np.linalg.norm(q))
    assert np.abs(rotation_exp(rotation_log(rotation)) - rotation).max() < 1e-12
    batch = rotation_log(np.stack([rotation, np.eye(3), rotation.T]))
    for vector, wanted in zip(batch, (rotation, np.eye(3), rotation.T), strict=True):
        assert np.abs(rotation_exp(vector) - wanted).max() < 1e-12
    assert np.linalg.norm(rotation_log(rotation)) <= np.pi + 1e-12
