"""The collision world of one robot in one scene: objects, the pairs to check, and motion bounds.

Every robot link, every tool shape and every scene object becomes a `CollisionObject` with a
coal shape. `CollisionWorld.pairs` lists the pairs that must never touch (allowed pairs
removed), each with per-joint weights ``w`` such that, when the joints move by Δq along a
straight joint-space segment, no point of one object moves relative to the other by more
than ``w · |Δq|`` metres. That bound is what makes the between-sample guarantee of the
validator possible (see `kinteach_gui.robot.validation`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import coal
import numpy as np
import yaml

from kinteach_gui.robot.model import RobotModel, convex_hull, robot_dir
from kinteach_gui.robot.scene import Scene, Shape


@dataclass(frozen=True, eq=False)
class CollisionObject:
    """A shape that moves with joint ``joint`` (-1: the robot base; None: fixed in the world).

    ``frame_T_object`` (4, 4) places it in that joint's frame (or in the world when fixed).
    ``kind`` is ``"link"``, ``"tool"`` or ``"scene"``.
    """

    name: str
    kind: str
    joint: int | None
    frame_T_object: np.ndarray
    shape: coal.CollisionGeometry = field(repr=False)
    radius: float  # farthest point from the frame origin [m]


@dataclass(frozen=True, eq=False)
class CollisionPair:
    """Two objects that must keep apart; ``weights`` (n_joints,) [m/rad] bound their relative motion."""

    a: CollisionObject
    b: CollisionObject
    weights: np.ndarray

    @property
    def names(self) -> tuple[str, str]:
        return (self.a.name, self.b.name)

    @property
    def is_self(self) -> bool:
        return self.b.kind != "scene"


def shape_geometry(shape: Shape) -> tuple[coal.CollisionGeometry, np.ndarray]:
    """The coal geometry of a scene or tool shape and points (k, 3) bounding it in its own frame."""
    if shape.type == "box":
        hx, hy, hz = (s / 2 for s in shape.size)
        corners = np.array([[x, y, z] for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)])
        return coal.Box(*shape.size), corners
    if shape.type == "cylinder":
        h = shape.length / 2
        ring = np.array([[np.cos(a) * shape.radius, np.sin(a) * shape.radius] for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)])
        points = np.vstack([np.column_stack([ring, np.full(16, z)]) for z in (-h, h)])
        # A 16-gon inscribes the circle; scale out so the points bound the cylinder.
        return coal.Cylinder(shape.radius, shape.length), points * np.array([1 / np.cos(np.pi / 16)] * 2 + [1])
    if shape.type == "sphere":
        r = shape.radius
        return coal.Sphere(r), np.array([[sx * r, sy * r, sz * r] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return convex_hull(shape.vertices), shape.vertices


def _radius(frame_T_object: np.ndarray, points: np.ndarray) -> float:
    placed = points @ frame_T_object[:3, :3].T + frame_T_object[:3, 3]
    return float(np.max(np.linalg.norm(placed, axis=1)))


#: Reasons of allowed pairs that hold whatever the clearance (the rest rest on distances seen in sampling).
STRUCTURAL_REASONS = ("adjacent", "always in contact")
#: A pair allowed because sampling never saw it closer than its ``min_distance_m`` is checked after all when
#: the clearance asked for comes within this of that distance [m]: sampling found no closer pose, not that none exists.
SAMPLED_GAP_MARGIN_M = 0.005


def load_allowed_pairs(robot_id: str, clearance_m: float | None = None) -> set[frozenset[str]]:
    """Link pairs of this robot that are not checked against each other (see its YAML file).

    With ``clearance_m`` [m], a pair allowed only on the distances seen in sampling (the vendor's
    SRDF, or never close) stays checked unless the smallest distance seen is at least
    ``clearance_m + SAMPLED_GAP_MARGIN_M`` (the UR3's forearm and wrist 2 come within 5.2 mm).
    """
    path = robot_dir(robot_id) / "allowed_collisions.yaml"
    if not path.exists():
        return set()
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    return {frozenset(entry["links"]) for entry in data["allowed"]
            if clearance_m is None or entry["reason"] in STRUCTURAL_REASONS
            or entry["min_distance_m"] >= clearance_m + SAMPLED_GAP_MARGIN_M}


class CollisionWorld:
    """Objects and pairs for ``model`` in ``scene``.

    Allowed (never checked): the robot's allowed link pairs (for ``clearance_m``, see
    `load_allowed_pairs`), the base link against the table it stands on, and the tool against the
    link carrying the flange.
    """

    def __init__(self, model: RobotModel, scene: Scene, allowed: set[frozenset[str]] | None = None,
                 clearance_m: float | None = None) -> None:
        self.model = model
        self.scene = scene
        self.world_T_base = scene.world_T_base
        # The clearance a check asks for: pairs sampling saw closer than it (plus a margin) stay checked.
        self.allowed = load_allowed_pairs(model.id, clearance_m) if allowed is None else allowed
        links = [
            CollisionObject(b.link, "link", b.joint, b.joint_T_body, b.shape, _radius(b.joint_T_body, b.vertices))
            for b in model.bodies
        ]
        flange = model.joint_T_flange
        tool = []
        for shape in scene.tool_shapes:
            geometry, points = shape_geometry(shape)
            placement = flange @ shape.parent_T_shape
            tool.append(CollisionObject(f"tool:{shape.name}", "tool", model.flange_joint, placement, geometry, _radius(placement, points)))
        fixed = []
        for shape in (scene.table, *scene.obstacles):
            geometry, points = shape_geometry(shape)
            fixed.append(CollisionObject(shape.name, "scene", None, shape.parent_T_shape, geometry, 0.0))
        self.links, self.tool, self.fixed = tuple(links), tuple(tool), tuple(fixed)
        self.moving = self.links + self.tool
        flange_link = next(b.link for b in model.bodies if b.joint == model.flange_joint)
        base_link = next((b.link for b in model.bodies if b.joint < 0), None)
        self._always_allowed = {frozenset((base_link, "table"))} | {frozenset((t.name, flange_link)) for t in self.tool}
        self._chain_length = self._chain_lengths()
        self.pairs = tuple(self._pairs())

    def is_allowed(self, a: str, b: str) -> bool:
        pair = frozenset((a, b))
        return pair in self.allowed or pair in self._always_allowed

    def _ancestors(self, joint: int) -> set[int]:
        out = set()
        while joint >= 0:
            out.add(joint)
            joint = self.model.parents[joint]
        return out

    def _chain_lengths(self) -> np.ndarray:
        """L[k, j]: distance bound from joint k's origin to joint j's origin (k an ancestor of j) [m]."""
        n = self.model.dof
        lengths = np.zeros((n, n))
        offsets = np.linalg.norm(self.model.joint_placements[:, :3, 3], axis=1)
        for j in range(n):
            k, total = j, 0.0
            while k >= 0:
                lengths[k, j] = total
                total += offsets[k]
                k = self.model.parents[k]
        return lengths

    def reach(self, obj: CollisionObject) -> np.ndarray:
        """(n_joints,) bound on the distance of any point of ``obj`` from each joint's origin [m]; 0 off its chain."""
        out = np.zeros(self.model.dof)
        if obj.joint is None or obj.joint < 0:
            return out
        for k in self._ancestors(obj.joint):
            out[k] = self._chain_length[k, obj.joint] + obj.radius
        return out

    def _weights(self, a: CollisionObject, b: CollisionObject) -> np.ndarray:
        reach_a, reach_b = self.reach(a), self.reach(b)
        anc_a = self._ancestors(a.joint) if a.joint is not None else set()
        anc_b = self._ancestors(b.joint) if b.joint is not None else set()
        # Joints moving both objects together do not change their distance.
        common = np.array([k in anc_a and k in anc_b for k in range(self.model.dof)])
        return np.where(common, 0.0, reach_a + reach_b)

    def _pairs(self):
        moving = self.moving
        for i, a in enumerate(moving):
            for b in moving[i + 1:]:
                if a.kind == "tool" and b.kind == "tool":
                    continue
                if a.joint == b.joint or self.is_allowed(a.name, b.name):
                    continue
                yield CollisionPair(a, b, self._weights(a, b))
        for a in moving:
            for b in self.fixed:
                if not self.is_allowed(a.name, b.name):
                    yield CollisionPair(a, b, self._weights(a, b))

    def object_pose(self, obj: CollisionObject, rotation: np.ndarray, position: np.ndarray, sample: int) -> tuple[np.ndarray, np.ndarray]:
        """World rotation (3, 3) and position (3,) of ``obj`` at ``sample`` of `joint_frames` output."""
        if obj.joint is None:
            return obj.frame_T_object[:3, :3], obj.frame_T_object[:3, 3]
        if obj.joint < 0:
            world = self.world_T_base @ obj.frame_T_object
            return world[:3, :3], world[:3, 3]
        r = rotation[obj.joint, :, :, sample]
        p = position[obj.joint, :, sample]
        return r @ obj.frame_T_object[:3, :3], r @ obj.frame_T_object[:3, 3] + p


def allowed_pairs_file(robot_id: str) -> Path:
    return robot_dir(robot_id) / "allowed_collisions.yaml"

