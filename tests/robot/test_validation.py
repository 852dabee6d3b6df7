"""The validator: known collisions are found, tunnelling between samples is refused, limits and
rates are enforced, and a pass carries a certificate bound to plan, robot and scene."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.bench.validate import NaiveFclChecker, pick_and_place
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.robot.collision import CollisionWorld, load_allowed_pairs
from kinteach_gui.robot.kinematics import IKSolver, joint_frames
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, scene_from_dict
from kinteach_gui.robot.validation import PlanValidator, ValidationOptions, ViolationKind, _PairDistance

UR5 = load_robot("ur5")
HALF_PI = np.pi / 2


def hold(q, model=UR5) -> JointPlan:
    return JointPlan([0.0, 1.0], [q, q], model.joint_names)


def scene_with(**extra) -> dict:
    base = {"schema_version": 1, "table": {"size": [1.0, 1.0], "thickness": 0.1},
            "tool": {"tcp": {"xyz": [0, 0, 0.15]}, "shapes": [
                {"name": "gripper_body", "type": "cylinder", "radius": 0.04, "length": 0.08, "xyz": [0, 0, 0.045]}]}}
    return base | extra


@pytest.fixture(scope="module")
def validator() -> PlanValidator:
    return PlanValidator(UR5, default_scene())


def test_a_folded_elbow_is_a_self_collision(validator: PlanValidator) -> None:
    report = validator.validate(hold([0, -HALF_PI, 3.0, -HALF_PI, -HALF_PI, 0]))
    first = report.first_violation
    assert not report.ok and report.certificate is None
    assert first.kind is ViolationKind.SELF_COLLISION
    assert first.sample == 0 and first.distance_m < -0.005 and len(first.point) == 3
    assert "penetrate by" in first.message


def test_the_forearm_in_the_table_is_a_scene_collision(validator: PlanValidator) -> None:
    report = validator.validate(hold([0, -0.3, 1.6, -HALF_PI, -HALF_PI, 0]))
    first = report.first_violation
    assert first.kind is ViolationKind.SCENE_COLLISION
    assert first.pair == ("forearm_link", "table")
    # Two of the forearm's three pieces are in the table; the deepest is reported (5.9 cm: its lowest point
    # is 20 cm under the top, through the table, so separating sideways is shorter).
    assert -0.25 < first.distance_m < -0.05


def test_home_is_safe_and_certified(validator: PlanValidator) -> None:
    report = validator.validate(hold(UR5.home))
    assert report.ok and report.certificate is not None
    assert report.min_clearance_m > 0.005


def test_a_link_tunnelling_through_a_thin_wall_between_samples_is_refused() -> None:
    wall = {"name": "wall", "type": "box", "size": [0.3, 0.01, 0.4], "xyz": [0.55, 0.0, 0.3]}
    scene = scene_from_dict(scene_with(obstacles=[wall]))
    ik = IKSolver(UR5, scene.flange_T_tcp)
    reach = ik.solve(np.array([[1, 0, 0, 0.55], [0, -1, 0, 0.0], [0, 0, -1, 0.3], [0, 0, 0, 1.0]]),
                     np.array([0, -1.6, 1.8, -1.8, -HALF_PI, 0]))
    assert reach.success
    start, end = reach.q.copy(), reach.q.copy()
    start[0] -= 0.45  # tool 25 cm on one side of the wall ...
    end[0] += 0.45  # ... and 25 cm on the other, one sample later
    plan = JointPlan([0.0, 1.0], [start, end], UR5.joint_names)

    validator = PlanValidator(UR5, scene)
    report = validator.validate(plan)
    first = report.first_violation
    assert first is not None and first.between_samples
    assert first.kind is ViolationKind.SCENE_COLLISION and "wall" in first.pair
    assert 0.0 < first.time < 1.0
    # Checking the samples alone, as a per-sample checker does, sees nothing wrong.
    assert NaiveFclChecker(validator.world).collides(plan) == -1
    assert all(validator.validate(hold(q)).ok for q in (start, end))


def test_joint_limits_keep_a_margin(validator: PlanValidator) -> None:
    q = np.tile(UR5.home, (3, 1))
    q[2, 5] = UR5.upper[5] - 0.005  # inside the limit, but within the 0.01 rad margin
    report = validator.validate(JointPlan([0, 10, 20], q, UR5.joint_names))
    first = report.first_violation
    assert first.kind is ViolationKind.JOINT_LIMIT and first.joint == "wrist_3_joint" and first.sample == 2
    assert "allowed [" in first.message


def test_too_fast_is_refused_with_the_time_scaling_that_fixes_it(validator: PlanValidator) -> None:
    plan, scene = pick_and_place(1001, duration=2.0)
    fast = PlanValidator(UR5, scene).validate(plan)
    assert fast.first_violation.kind in (ViolationKind.VELOCITY, ViolationKind.ACCELERATION)
    assert fast.time_scale > 1.0
    assert f"{fast.time_scale:.2f}×" in fast.first_violation.message
    slowed = JointPlan(plan.times * fast.time_scale * 1.001, plan.positions, plan.joint_names)
    report = PlanValidator(UR5, scene).validate(slowed)
    assert report.ok, report.first_violation
    assert report.time_scale <= 1.0 + 1e-9


def test_the_workspace_limit_holds_at_and_between_samples() -> None:
    scene = scene_from_dict(scene_with(workspace={"type": "box", "min": [-0.5, -0.5, 0.0], "max": [0.5, 0.5, 1.0]}))
    ik = IKSolver(UR5, scene.flange_T_tcp)
    mid = ik.solve(np.array([[1, 0, 0, 0.56], [0, -1, 0, 0.0], [0, 0, -1, 0.3], [0, 0, 0, 1.0]]),
                   np.array([0, -1.6, 1.8, -1.8, -HALF_PI, 0])).q
    start, end = mid.copy(), mid.copy()
    start[0], end[0] = -0.7, 0.7  # x = 0.56 cos(0.7) ≈ 0.43 at both samples, 0.56 in between
    validator = PlanValidator(UR5, scene)
    first = validator.validate(JointPlan([0, 2], [start, end], UR5.joint_names)).first_violation
    assert first.kind is ViolationKind.WORKSPACE and first.between_samples
    outside = validator.validate(hold(mid)).first_violation
    assert outside.kind is ViolationKind.WORKSPACE and not outside.between_samples
    assert "by 6" in outside.message  # 0.56 m against the 0.5 m face


def test_find_all_lists_every_pair_once(validator: PlanValidator) -> None:
    folded = hold([0, -HALF_PI, 3.0, -HALF_PI, -HALF_PI, 0])
    all_of_them = PlanValidator(UR5, default_scene(), ValidationOptions(find_all=True)).validate(folded)
    pairs = [v.pair for v in all_of_them.violations]
    assert len(pairs) > 5 and len(set(pairs)) == len(pairs)
    assert all_of_them.first_violation == validator.validate(folded).first_violation


def test_the_certificate_is_bound_to_plan_robot_and_scene() -> None:
    plan, scene = pick_and_place(1001)
    validator = PlanValidator(UR5, scene)
    first = validator.validate(plan)
    assert first.ok
    assert validator.validate(plan).certificate.digest == first.certificate.digest
    nudged = plan.positions.copy()
    nudged[500, 3] += 1e-9
    other_plan = validator.validate(JointPlan(plan.times, nudged, plan.joint_names))
    other_scene = PlanValidator(UR5, default_scene()).validate(plan)
    digests = {first.certificate.digest, other_plan.certificate.digest}
    assert len(digests) == 2
    if other_scene.ok:
        assert other_scene.certificate.digest not in digests
    assert first.certificate.robot == "ur5" and first.certificate.scene_sha256 == scene.digest


def test_joints_are_matched_by_name(validator: PlanValidator) -> None:
    plan, _ = pick_and_place(101)
    order = [5, 3, 1, 0, 2, 4]
    shuffled = JointPlan(plan.times, plan.positions[:, order], tuple(plan.joint_names[i] for i in order))
    assert shuffled.digest() != plan.digest()
    assert validator.validate(shuffled).certificate.plan_sha256 == plan.digest()
    wrong = JointPlan(plan.times, plan.positions, (*plan.joint_names[:5], "wrist_4_joint"))
    with pytest.raises(InputError, match="missing: wrist_3_joint; unknown: wrist_4_joint; expected: shoulder_pan_joint"):
        validator.validate(wrong)


@pytest.mark.parametrize(
    ("times", "positions", "problem"),
    [
        ([0.0], [[0.0] * 6], "at least 2 samples"),
        ([0.0, 1.0], [[0.0] * 6, [np.nan] + [0.0] * 5], "sample 1: shoulder_pan_joint is nan"),
        ([0.0, 1.0, 1.0], [[0.0] * 6] * 3, "sample 2: time 1.0 s does not increase"),
        ([0.0, 1.0], [[0.0] * 5] * 2, "shape (2, 5); expected (2, 6)"),
    ],
)
def test_malformed_plans_are_input_errors(times, positions, problem) -> None:
    with pytest.raises(InputError) as error:
        JointPlan(times, positions, UR5.joint_names)
    assert problem in str(error.value)


def test_the_cells_speed_limit_scales_the_velocity_and_acceleration_limits() -> None:
    plan, scene = pick_and_place(1001)
    full = PlanValidator(UR5, scene).validate(plan)
    assert full.ok
    # The share of the rated limits the plan uses (finite differences, as the validator measures): it passes any
    # speed limit above that and fails any below.
    t, q = plan.times, plan.positions
    velocity = np.diff(q, axis=0) / np.diff(t)[:, None]
    acceleration = np.diff(velocity, axis=0) / ((t[2:] - t[:-2]) / 2)[:, None]
    share = max(float(np.max(np.abs(velocity) / UR5.velocity_limits)),
                float(np.max(np.abs(acceleration) / UR5.acceleration_limits)))
    assert 0.05 < share < 0.95
    below = PlanValidator(UR5, scene, ValidationOptions(speed_limit=share * 0.95)).validate(plan)
    assert below.first_violation.kind in (ViolationKind.VELOCITY, ViolationKind.ACCELERATION)
    assert f"(the cell's speed limit, {share * 0.95:.0%} of rated)" in below.first_violation.message
    assert below.time_scale > 1.0
    assert PlanValidator(UR5, scene, ValidationOptions(speed_limit=share * 1.05)).validate(plan).ok


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5, float("nan"), "1"])
def test_a_speed_limit_outside_0_1_is_refused(bad) -> None:
    with pytest.raises(InputError, match=r"speed limit is a share in \(0, 1\]"):
        ValidationOptions(speed_limit=bad)


def test_the_safety_checksum_follows_the_cells_settings_not_per_check_switches() -> None:
    from kinteach_gui.robot.validation import safety_digest

    scene = default_scene()
    base = safety_digest(scene.digest, ValidationOptions())
    changed = {safety_digest(scene.digest, ValidationOptions(clearance_m=0.006)),
               safety_digest(scene.digest, ValidationOptions(joint_margin_rad=0.02)),
               safety_digest(scene.digest, ValidationOptions(speed_limit=0.5)),
               safety_digest(scene_from_dict(scene_with(name="other")).digest, ValidationOptions())}
    assert base not in changed and len(changed) == 4
    for switch in ({"find_all": True}, {"escape_start": True}, {"tool_clearance_m": 0.05}):
        assert safety_digest(scene.digest, ValidationOptions(**switch)) == base
    report = PlanValidator(UR5, scene, ValidationOptions(speed_limit=0.5)).validate(hold(UR5.home))
    assert report.certificate.safety_sha256 == safety_digest(scene.digest, ValidationOptions(speed_limit=0.5))


def test_every_link_pair_is_reported_once_when_all_violations_are_asked_for() -> None:
    """The forearm is three convex pieces, two of them in the table: one violation for the link pair."""
    report = PlanValidator(UR5, default_scene(), ValidationOptions(find_all=True)).validate(hold([0, -0.3, 1.6, -HALF_PI, -HALF_PI, 0]))
    pairs = [v.pair for v in report.violations if v.kind is ViolationKind.SCENE_COLLISION]
    assert ("forearm_link", "table") in pairs and len(pairs) == len(set(pairs))


def test_a_folded_wrist_beside_the_ur3_forearm_is_not_a_collision() -> None:
    """A pose of the thesis's down_up_curve demonstration, recorded on a real UR3: the forearm's single
    convex hull filled the waist of its tube and overlapped wrist 2 by 12.2 mm; the vendor meshes are
    13.8 mm apart there. The forearm is now three slab hulls (the pair is checked at a 5 mm clearance:
    sampling saw it 5.2 mm apart)."""
    ur3 = load_robot("ur3")
    q = np.array([-0.7674, -2.352, -1.8599, 1.0785, 0.7717, 4.6589])
    report = PlanValidator(ur3, default_scene()).validate(hold(q, ur3))
    assert report.ok, report.first_violation
    world = CollisionWorld(ur3, default_scene(), allowed=set())  # every pair, forearm–wrist 2 included
    pieces = [p for p in world.pairs if set(p.names) == {"forearm_link", "wrist_2_link"}]
    rotation, position = joint_frames(ur3, q[None])
    gaps = [_PairDistance(p)(world.object_pose(p.a, rotation, position, 0), world.object_pose(p.b, rotation, position, 0))[0]
            for p in pieces]
    assert len(pieces) == 3 and 0.010 < min(gaps) < 0.016


def test_a_pair_allowed_on_sampled_distances_is_checked_when_the_clearance_comes_near_them() -> None:
    """The SRDF disables the UR3's forearm–wrist 2 pair and 20,000 samples never saw it closer than
    5.2 mm: allowed, it was never checked, so a cell asking 10 mm passed a pose 5.19 mm apart."""
    ur3 = load_robot("ur3")
    pair = frozenset(("forearm_link", "wrist_2_link"))
    assert pair in load_allowed_pairs("ur3") and pair not in load_allowed_pairs("ur3", clearance_m=0.005)
    assert frozenset(("wrist_1_link", "wrist_3_link")) in load_allowed_pairs("ur3", clearance_m=0.005)  # 11.4 mm seen
    folded = hold([0.0, -1.57, 1.57, 1.5708, 0.5236, 0.0], ur3)  # the closest pose of a 121 × 121 grid: 5.19 mm
    assert PlanValidator(ur3, default_scene()).validate(folded).ok
    report = PlanValidator(ur3, default_scene(), ValidationOptions(clearance_m=0.010)).validate(folded)
    assert not report.ok and report.first_violation.pair == ("forearm_link", "wrist_2_link")
