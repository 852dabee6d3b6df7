"""Bench group ``validate``: certifying a realistic UR5 pick-and-place plan.

The plan moves a UR5 with a gripper on a 1 × 1 m table from home over a part, down to it,
up, across a post to a bin and down into it: eight joint-space segments with quintic timing
between IK solutions, 10 s long, sampled at 1,001 and 10,001 points. Every check runs (limits,
rates, workspace, self and scene collision, between samples too).

Baseline ``naive_fcl_per_sample``: what a peer would write first — for every sample,
Pinocchio FK then python-fcl collision of every checked pair (the same hulls as meshes), and
no guarantee between samples.
"""

from __future__ import annotations

from collections.abc import Iterator

import coal
import fcl
import numpy as np
import pinocchio as pin

from kinteach_gui.bench.results import BenchResult, best_seconds
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.core.transforms import pose_from_xyz_rpy
from kinteach_gui.robot.collision import CollisionWorld
from kinteach_gui.robot.kinematics import IKSolver
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import Scene, scene_from_dict
from kinteach_gui.robot.validation import PlanValidator

PICK_PLACE_SCENE = {
    "schema_version": 1,
    "name": "UR5 pick and place bench cell",
    "table": {"size": [1.0, 1.0], "thickness": 0.1},
    "tool": {
        "name": "gripper",
        "tcp": {"xyz": [0, 0, 0.15]},
        "shapes": [
            {"name": "gripper_body", "type": "cylinder", "radius": 0.04, "length": 0.08, "xyz": [0, 0, 0.045]},
            {"name": "gripper_fingers", "type": "box", "size": [0.09, 0.025, 0.06], "xyz": [0, 0, 0.115]},
        ],
    },
    "obstacles": [
        {"name": "bin", "type": "box", "size": [0.16, 0.16, 0.08], "xyz": [-0.05, 0.45, 0.04]},
        {"name": "post", "type": "cylinder", "radius": 0.03, "length": 0.3, "xyz": [0.38, 0.38, 0.15]},
    ],
    "workspace": {"type": "sphere", "center": [0, 0, 0.1], "radius": 0.9},
}

#: TCP waypoints (x, y, z) [m], gripper pointing down.
WAYPOINTS = [(0.45, -0.2, 0.30), (0.45, -0.2, 0.14), (0.45, -0.2, 0.30), (0.15, 0.45, 0.32), (-0.05, 0.45, 0.24), (0.15, 0.45, 0.32)]


def pick_and_place(n_samples: int, duration: float = 10.0) -> tuple[JointPlan, Scene]:
    """The bench's UR5 plan (n_samples, 6) and its scene."""
    model = load_robot("ur5")
    scene = scene_from_dict(PICK_PLACE_SCENE)
    ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
    seed = np.array([-0.5, -1.6, 1.8, -1.8, -1.57, 0.0])
    knots = [model.home]
    for xyz in WAYPOINTS:
        result = ik.solve(pose_from_xyz_rpy(xyz, [np.pi, 0, 0]), knots[-1] if len(knots) > 1 else seed)
        if not result.success:
            raise RuntimeError(f"bench waypoint {xyz} unreachable")
        knots.append(result.q)
    knots.append(model.home)
    knots = np.array(knots)
    t = np.linspace(0.0, duration, n_samples)
    segment = np.minimum((t / duration * (len(knots) - 1)).astype(int), len(knots) - 2)
    u = t / duration * (len(knots) - 1) - segment
    blend = (10 * u**3 - 15 * u**4 + 6 * u**5)[:, None]
    q = knots[segment] + (knots[segment + 1] - knots[segment]) * blend
    return JointPlan(t, q, model.joint_names), scene


class NaiveFclChecker:
    """Per-sample Pinocchio FK + python-fcl mesh collision of the same pairs; no between-sample check."""

    def __init__(self, world: CollisionWorld) -> None:
        self.world = world
        model = world.model
        self.pin_model = model.pin_model
        self.data = self.pin_model.createData()
        self.objects = {}
        for obj in (*world.moving, *world.fixed):
            vertices, triangles = _triangles(obj.shape)
            mesh = fcl.BVHModel()
            mesh.beginModel(len(vertices), len(triangles))
            mesh.addSubModel(vertices, triangles)
            mesh.endModel()
            self.objects[id(obj)] = fcl.CollisionObject(mesh, fcl.Transform())  # a link may be several pieces
        self.pairs = [(self.objects[id(p.a)], self.objects[id(p.b)], p.a, p.b) for p in world.pairs]
        for obj in world.fixed:
            self.objects[id(obj)].setTransform(fcl.Transform(obj.frame_T_object[:3, :3], obj.frame_T_object[:3, 3]))

    def collides(self, plan: JointPlan) -> int:
        """Index of the first colliding sample, or -1."""
        base = self.world.world_T_base
        for index, q in enumerate(plan.positions):
            pin.forwardKinematics(self.pin_model, self.data, q)
            for obj in self.world.moving:
                frame = base if obj.joint < 0 else base @ self.data.oMi[obj.joint + 1].homogeneous
                pose = frame @ obj.frame_T_object
                self.objects[id(obj)].setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
            for fa, fb, _a, _b in self.pairs:
                if fcl.collide(fa, fb, fcl.CollisionRequest(), fcl.CollisionResult()):
                    return index
        return -1


def _triangles(shape) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of a coal shape (convex hull, box, cylinder) for python-fcl."""
    if hasattr(shape, "polygons"):
        vertices = np.array(shape.points())
        return vertices, np.array([[p[0], p[1], p[2]] for p in (shape.polygons(i) for i in range(shape.num_polygons))])
    if isinstance(shape, coal.ConvexBase):
        vertices = np.array(shape.points())
    elif isinstance(shape, coal.Box):
        hx, hy, hz = shape.halfSide
        vertices = np.array([[x, y, z] for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)])
    elif isinstance(shape, coal.Cylinder):
        angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        ring = np.column_stack([np.cos(angles), np.sin(angles)]) * shape.radius
        vertices = np.vstack([np.column_stack([ring, np.full(24, z)]) for z in (-shape.halfLength, shape.halfLength)])
    else:
        raise TypeError(f"no mesh for {type(shape).__name__}")
    hull = coal.Convex.convexHull(_vec3s(vertices), True, None)
    return _triangles(hull)


def _vec3s(points: np.ndarray) -> coal.StdVec_Vec3s:
    out = coal.StdVec_Vec3s()
    out.extend(np.ascontiguousarray(points, dtype=float))
    return out


def run(repeat: int, quick: bool = False) -> Iterator[BenchResult]:
    sizes = (101, 1001) if quick else (1001, 10001)
    for n in sizes:
        plan, scene = pick_and_place(n)
        validator = PlanValidator(load_robot("ur5"), scene)
        report = validator.validate(plan)
        if not report.ok:
            raise RuntimeError(f"bench plan must be safe; got: {report.first_violation.message}")
        naive = NaiveFclChecker(validator.world)
        if naive.collides(plan) != -1:
            raise RuntimeError("the naive checker disagrees with the validator on the bench plan")
        value = best_seconds(lambda: validator.validate(plan), repeat)
        baseline = best_seconds(lambda: naive.collides(plan), max(1, repeat // 2))
        params = {"samples": n, "pairs": len(validator.world.pairs), "distance_queries": report.stats["distance_queries"],
                  "min_clearance_m": round(report.min_clearance_m, 4), "repeat": repeat, "statistic": "best of repeat"}
        yield BenchResult(f"validate_{n}_points_s", value, "s", "naive_fcl_per_sample", baseline, params)
