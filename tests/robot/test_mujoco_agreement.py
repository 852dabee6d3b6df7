"""Collision verdicts agree with an independent MuJoCo pass on 1,000 random configurations per robot.

Both sides use the same convex hulls and primitives (MuJoCo collides meshes as their convex
hulls) but different algorithms: coal's GJK/EPA here, MuJoCo's own convex collision there.
Pairs closer than 1 mm to touching are left out: at that depth the libraries' tolerances,
not the geometry, decide, and the validator's 5 mm clearance makes such a pair fail anyway.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.kinematics import joint_frames
from kinteach_gui.robot.mjcf import build_mjcf
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import scene_from_dict
from kinteach_gui.robot.validation import PlanValidator, _PairDistance

pytestmark = pytest.mark.slow

CELL = {
    "schema_version": 1,
    "table": {"size": [1.0, 1.0], "thickness": 0.1},
    "tool": {"tcp": {"xyz": [0, 0, 0.15]}, "shapes": [
        {"name": "body", "type": "cylinder", "radius": 0.04, "length": 0.08, "xyz": [0, 0, 0.045]},
        {"name": "fingers", "type": "box", "size": [0.09, 0.025, 0.06], "xyz": [0, 0, 0.115]}]},
    "obstacles": [
        {"name": "bin", "type": "box", "size": [0.3, 0.2, 0.2], "xyz": [0.35, 0.25, 0.1], "rpy": [0, 0, 0.3]},
        {"name": "post", "type": "cylinder", "radius": 0.05, "length": 0.6, "xyz": [-0.3, 0.3, 0.3]},
        {"name": "ball", "type": "sphere", "radius": 0.08, "xyz": [0.0, -0.4, 0.3]},
    ],
}
AMBIGUOUS_M = 1e-3


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_collision_verdicts_agree_with_mujoco(robot_id: str) -> None:
    model = load_robot(robot_id)
    scene = scene_from_dict(CELL)
    world = PlanValidator(model, scene).world
    solvers = [_PairDistance(p) for p in world.pairs]
    mj = mujoco.MjModel.from_xml_string(build_mjcf(model, scene))
    data = mujoco.MjData(mj)
    rng = np.random.default_rng(7)
    agree = colliding = 0
    disagreements = []
    for q in rng.uniform(*model.sampling_bounds(), size=(1000, model.dof)):
        rotation, position = joint_frames(model, q)
        data.qpos[:] = q
        mujoco.mj_forward(mj, data)
        # A link of several convex pieces is one geom per piece ("link.i"): compare per link pair, the
        # pieces' closest.
        theirs = {frozenset((mj.geom(c.geom1).name.split(".")[0], mj.geom(c.geom2).name.split(".")[0]))
                  for c in data.contact[: data.ncon] if c.dist < 0}
        ours = set()
        closest: dict[frozenset[str], float] = {}
        for solve in solvers:
            d, _ = solve(world.object_pose(solve.pair.a, rotation, position, 0), world.object_pose(solve.pair.b, rotation, position, 0))
            key = frozenset(solve.pair.names)
            closest[key] = min(d, closest.get(key, np.inf))
        for key, d in closest.items():
            if abs(d) < AMBIGUOUS_M:
                theirs.discard(key)
                continue
            if d < 0:
                ours.add(key)
            if (d < 0) == (key in theirs):
                agree += 1
            else:
                disagreements.append((sorted(key), round(d, 4)))
        colliding += len(ours)
        # MuJoCo must not report a contact for a pair the validator skips (allowed pairs).
        assert theirs <= {frozenset(s.pair.names) for s in solvers}, theirs
    assert disagreements == []
    assert agree > 30_000 and colliding > 300  # the sample really contains collisions
