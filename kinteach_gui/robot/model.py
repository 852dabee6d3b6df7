"""A robot model loaded from ``resources/robots/<id>/``: kinematic tree, limits, collision hulls.

Pinocchio reads the URDF; `RobotModel` keeps what trajectory-wide numpy kinematics and the
collision checker need: per joint its parent, fixed placement and axis; per link its convex
hull (vertices in the parent joint's frame) as a coal object.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from kinteach_gui.core.errors import KinTeachError
from kinteach_gui.core.resources import resource_path
from kinteach_gui.robot.catalog import RobotChoice, robot_choice
from kinteach_gui.robot.meshes import read_mesh_vertices


@dataclass(frozen=True, eq=False)
class CollisionBody:
    """One link's collision hull.

    Attributes
    ----------
    link : str
        URDF link name.
    joint : int
        Index (0-based, into the robot's joints) of the joint that moves it; -1 for the base.
    joint_T_body : (4, 4) array
        Placement of the hull in that joint's frame [m].
    vertices : (k, 3) array
        Hull vertices in the body frame [m].
    shape : coal.Convex
    """

    link: str
    joint: int
    joint_T_body: np.ndarray
    vertices: np.ndarray
    shape: coal.CollisionGeometry = field(repr=False)


@dataclass(eq=False)
class RobotModel:
    """Kinematics and collision geometry of one robot, base frame = world unless placed by a scene.

    Attributes
    ----------
    joint_names : tuple of str
        Actuated joints in kinematic order.
    lower, upper : (n_joints,) arrays [rad]
        Position limits; ±inf for joints without end stops.
    velocity_limits : (n_joints,) array [rad/s]
    acceleration_limits : (n_joints,) array [rad/s²]
    parents : (n_joints,) int array
        Parent joint of each joint, -1 for the base.
    joint_placements : (n_joints, 4, 4) array
        Parent joint frame → joint frame at q = 0.
    axes : (n_joints, 3) array
        Joint axes in their own frames (unit vectors).
    flange_joint : int
        Joint carrying the flange; ``joint_T_flange`` (4, 4) its placement.
    """

    choice: RobotChoice
    pin_model: pin.Model = field(repr=False)
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limits: np.ndarray
    acceleration_limits: np.ndarray
    home: np.ndarray
    parents: np.ndarray
    joint_placements: np.ndarray
    axes: np.ndarray
    bodies: tuple[CollisionBody, ...]
    flange_joint: int
    joint_T_flange: np.ndarray
    digest: str

    @property
    def id(self) -> str:
        return self.choice.id

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def sampling_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Position limits with endless joints taken as one turn each way (for random sampling)."""
        return np.maximum(self.lower, -2 * np.pi), np.minimum(self.upper, 2 * np.pi)


def _axis_of(joint: pin.JointModel) -> np.ndarray:
    name = joint.shortname()
    simple = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
    if name in simple:
        return np.array(simple[name])
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    raise KinTeachError(f"joint type {name} is not supported; KinTeach handles revolute joints only")


def convex_hull(vertices: np.ndarray) -> coal.ConvexBase:
    """A coal convex shape of the hull of ``vertices`` (k, 3) [m]."""
    points = coal.StdVec_Vec3s()
    points.extend(np.ascontiguousarray(vertices, dtype=float))
    return coal.Convex.convexHull(points, False, None)


def hull_mesh(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of the convex hull of ``vertices`` (k, 3), to draw a body.

    Returns
    -------
    points : (m, 3) array [m]
    faces : (f, 3) int array of indices into ``points``
    """
    points = coal.StdVec_Vec3s()
    points.extend(np.ascontiguousarray(vertices, dtype=float))
    hull = coal.Convex.convexHull(points, True, None)
    corners = np.array(hull.points(), dtype=float).reshape(-1, 3)
    triangles = [hull.polygons(i) for i in range(hull.num_polygons)]
    return corners, outward_faces(corners, np.array([[t[0], t[1], t[2]] for t in triangles], dtype=np.int32))


def outward_faces(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``faces`` (f, 3) of a convex mesh, each wound counter-clockwise seen from outside (normals outward)."""
    a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - points.mean(axis=0)) < 0
    fixed = faces.copy()
    fixed[inward, 1], fixed[inward, 2] = faces[inward, 2], faces[inward, 1]
    return fixed


def robot_dir(robot_id: str) -> Path:
    return resource_path("robots", robot_choice(robot_id).id)


@functools.cache
def load_robot(robot_id: str) -> RobotModel:
    """The model of robot ``robot_id`` (cached: models are immutable once loaded)."""
    choice = robot_choice(robot_id)
    folder = robot_dir(robot_id)
    urdf = folder / f"{robot_id}.urdf"
    model = pin.buildModelFromUrdf(str(urdf))
    geometry = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(folder)])
    n = model.njoints - 1
    names = tuple(model.names[i] for i in range(1, model.njoints))
    placements = np.stack([model.jointPlacements[i].homogeneous for i in range(1, model.njoints)])
    parents = np.array([model.parents[i] - 1 for i in range(1, model.njoints)])
    axes = np.stack([_axis_of(model.joints[i]) for i in range(1, model.njoints)])
    bodies = []
    digest = hashlib.sha256(urdf.read_bytes())
    for obj in geometry.geometryObjects:
        path = Path(obj.meshPath)
        vertices = read_mesh_vertices(path)
        digest.update(path.read_bytes())
        link = model.frames[obj.parentFrame].name
        bodies.append(CollisionBody(link, obj.parentJoint - 1, obj.placement.homogeneous.copy(), vertices, convex_hull(vertices)))
    lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    for name in choice.unlimited_joints:
        lower[names.index(name)], upper[names.index(name)] = -np.inf, np.inf
    flange = model.frames[model.getFrameId(choice.flange_frame)]
    if len(choice.home) != n or len(choice.acceleration_limits) != n:
        raise KinTeachError(f"robot {robot_id}: the catalog's home/acceleration limits do not match its {n} joints")
    return RobotModel(
        choice=choice,
        pin_model=model,
        joint_names=names,
        lower=lower,
        upper=upper,
        velocity_limits=model.velocityLimit.copy(),
        acceleration_limits=np.array(choice.acceleration_limits),
        home=np.array(choice.home),
        parents=parents,
        joint_placements=placements,
        axes=axes,
        bodies=tuple(bodies),
        flange_joint=flange.parentJoint - 1,
        joint_T_flange=flange.placement.homogeneous.copy(),
        digest=digest.hexdigest(),
    )
