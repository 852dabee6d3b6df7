"""Scenes: the table, the tool on the flange, obstacles and an optional workspace limit.

One `Scene` object is the single source of truth for collision checking here and for the
MuJoCo world. Scene files are YAML (``scenes/*.yaml``), read with the safe loader and checked
field by field; the first problem is reported with its place in the file and what is valid.

Schema (version 1), lengths in metres, angles in radians::

    schema_version: 1
    name: Thesis cell
    robot_base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}       # where the robot stands (world_T_base)
    table: {size: [1.0, 1.0], thickness: 0.1, center: [0, 0], top: 0.0}
    tool:                                              # shapes in the flange frame
      name: gripper
      tcp: {xyz: [0, 0, 0.16], rpy: [0, 0, 0]}
      shapes:
        - {type: cylinder, radius: 0.04, length: 0.06, xyz: [0, 0, 0.03]}
    obstacles:
      - {name: bin, type: box, size: [0.3, 0.2, 0.15], xyz: [0.4, 0.2, 0.075], rpy: [0, 0, 0]}
      - {name: post, type: cylinder, radius: 0.03, length: 0.5, xyz: [...]}
      - {name: ball, type: sphere, radius: 0.05, xyz: [...]}
      - {name: fixture, type: mesh, file: fixture.stl, scale: 1.0, xyz: [...]}   # its convex hull
      - {name: pad, type: box, size: [...], xyz: [...],                           # mounted on a spring along
         spring: {stiffness: 2000, damping: 40, travel: 0.03}}                    # its z axis (the contact surface)
    workspace: {type: sphere, center: [0, 0, 0.1], radius: 0.6}   # or {type: box, min: [..], max: [..]}
    contact: {tool: tip, surface: table}   # the one contact a motion that presses may make (rule 7)
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.resources import resource_path
from kinteach_gui.core.transforms import pose_from_xyz_rpy
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.robot.meshes import read_mesh_vertices

SCHEMA_VERSION = 1
#: Thinner tables let a fast link pass through between physics steps in MuJoCo.
MIN_TABLE_THICKNESS = 0.05
SHAPE_TYPES = ("box", "cylinder", "sphere", "mesh")
#: Largest number in a scene [m, rad, or a scale]: a cell is metres across.
MAX_SCENE_VALUE = 1e3
#: A mesh's vertices must spread this far [m, RMS] in their thinnest direction.
MIN_MESH_THICKNESS_M = 1e-4
#: What a sprung surface may be (`Spring`): stiffness [N/m], damping [N s/m], travel [m].
SPRING_RANGES = {"stiffness": (10.0, 1e5), "damping": (0.0, 1e4), "travel": (0.001, 0.1)}
#: A sprung surface gives downward: its z axis within this many degrees of straight up.
MAX_SPRING_TILT_DEG = 30.0


@dataclass(frozen=True)
class Spring:
    """A surface mounted on a spring along its own z axis: pushed down, it gives ``stiffness`` [N/m] per metre, damped
    with ``damping`` [N s/m], until it rests on a stop ``travel`` [m] below where it stands.

    Only the scene's declared contact surface may be sprung: the check takes every obstacle where it stands at rest,
    and only that surface is pressed on. The simulation mounts it so (its weight carried, as a spring preloaded to
    hold it where it stands would carry it).
    """

    stiffness: float
    damping: float = 40.0
    travel: float = 0.03


@dataclass(frozen=True)
class Shape:
    """A primitive or a mesh hull placed in its parent frame (world for obstacles, flange for the tool).

    ``size`` is (x, y, z) full lengths for a box; ``radius``/``length`` for cylinders (along z)
    and spheres; ``vertices`` (k, 3) for meshes, already scaled.
    """

    name: str
    type: str
    parent_T_shape: np.ndarray
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None
    vertices: np.ndarray | None = field(default=None, repr=False)
    spring: Spring | None = None


@dataclass(frozen=True)
class Workspace:
    """Where the tool centre point may go: a sphere (``center``, ``radius``) or a box (``low``, ``high``)."""

    type: str
    center: np.ndarray | None = None
    radius: float | None = None
    low: np.ndarray | None = None
    high: np.ndarray | None = None

    def margin(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) [m] from points (N, 3) to the boundary; positive inside."""
        if self.type == "sphere":
            return self.radius - np.linalg.norm(points - self.center, axis=-1)
        return np.min(np.minimum(points - self.low, self.high - points), axis=-1)


@dataclass(frozen=True)
class Scene:
    """Everything around the robot. ``tool_shapes`` are in the flange frame, the rest in the world."""

    name: str
    world_T_base: np.ndarray
    table: Shape
    tool_name: str
    flange_T_tcp: np.ndarray
    tool_shapes: tuple[Shape, ...]
    obstacles: tuple[Shape, ...]
    workspace: Workspace | None
    source: dict[str, Any] = field(repr=False)
    contact: tuple[str, str] | None = None  # (a tool shape's name, the table's or an obstacle's): declared contact

    @functools.cached_property  # a frozen scene: hashed once, not at every admission of a plan
    def digest(self) -> str:
        """sha256 of the scene's content (not of its file's bytes), for validation certificates: its mapping and
        the vertices of its meshes (a mesh file changed under the same name is another scene)."""
        meshes = [hashlib.sha256(np.ascontiguousarray(s.vertices, dtype=np.float64).tobytes()).hexdigest()
                  for s in (*self.tool_shapes, *self.obstacles) if s.vertices is not None]
        content = [self.source, meshes] if meshes else self.source
        return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


class _Reader:
    """Walks the parsed YAML, naming the place of every problem (``obstacles[2].size``)."""

    def __init__(self, base_dir: Path | None) -> None:
        self.base_dir = base_dir

    @staticmethod
    def fail(where: str, problem: str) -> InputError:
        return InputError(f"scene: {where}: {problem}")

    def mapping(self, value: Any, where: str, allowed: set[str], required: set[str] = frozenset()) -> dict:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a mapping with keys {', '.join(sorted(allowed))}, got {type(value).__name__}")
        unknown = sorted(set(map(str, value)) - allowed)
        if unknown:
            raise self.fail(where, f"unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(allowed))}")
        missing = sorted(required - set(value))
        if missing:
            raise self.fail(where, f"missing key {missing[0]!r}")
        return value

    def number(self, value: Any, where: str, positive: bool = False, limit: float = MAX_SCENE_VALUE) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {value!r}")
        number = float(value) if abs(value) <= 1e300 else math.inf  # a 400-digit integer is not a float
        if not math.isfinite(number) or abs(number) > limit:
            size = f" up to {limit:g} in size" if math.isfinite(limit) else ""
            raise self.fail(where, f"expected a finite number{size}, got {value!r}")
        if positive and number <= 0:
            raise self.fail(where, f"expected a positive length, got {number}")
        return number

    def vector(self, value: Any, where: str, length: int, positive: bool = False) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != length:
            raise self.fail(where, f"expected a list of {length} numbers, got {value!r}")
        return np.array([self.number(v, f"{where}[{i}]", positive) for i, v in enumerate(value)])

    def placement(self, item: dict, where: str) -> np.ndarray:
        xyz = self.vector(item.get("xyz", [0, 0, 0]), f"{where}.xyz", 3)
        rpy = self.vector(item.get("rpy", [0, 0, 0]), f"{where}.rpy", 3)
        return pose_from_xyz_rpy(xyz, rpy)

    def shape(self, item: Any, where: str, default_name: str, sprung: bool = False) -> Shape:
        """One shape; an obstacle (``sprung``) may carry a ``spring``."""
        common = {"name", "type", "xyz", "rpy"} | ({"spring"} if sprung else set())
        if not isinstance(item, dict) or item.get("type") not in SHAPE_TYPES:
            kind = item.get("type") if isinstance(item, dict) else item
            raise self.fail(f"{where}.type", f"unknown shape type {kind!r}; valid: {', '.join(SHAPE_TYPES)}")
        kind = item["type"]
        extra = {"box": {"size"}, "cylinder": {"radius", "length"}, "sphere": {"radius"}, "mesh": {"file", "scale"}}[kind]
        self.mapping(item, where, common | extra, {"type"} | (extra - {"scale"}))
        name = str(item.get("name", default_name))
        placement = self.placement(item, where)
        spring = self.spring(item["spring"], f"{where}.spring") if "spring" in item else None
        if kind == "box":
            size = tuple(float(v) for v in self.vector(item["size"], f"{where}.size", 3, positive=True))
            return Shape(name, kind, placement, size=size, spring=spring)
        if kind == "cylinder":
            return Shape(name, kind, placement, radius=self.number(item["radius"], f"{where}.radius", True),
                         length=self.number(item["length"], f"{where}.length", True), spring=spring)
        if kind == "sphere":
            return Shape(name, kind, placement, radius=self.number(item["radius"], f"{where}.radius", True), spring=spring)
        return Shape(name, kind, placement, vertices=self.mesh_vertices(item, where), spring=spring)

    def spring(self, value: Any, where: str) -> Spring:
        self.mapping(value, where, set(SPRING_RANGES), {"stiffness"})
        numbers = {}
        for key, (low, high) in SPRING_RANGES.items():
            if key in value:
                number = self.number(value[key], f"{where}.{key}", limit=math.inf)  # its range is said below
                if not low <= number <= high:
                    unit = {"stiffness": "N/m", "damping": "N s/m", "travel": "m"}[key]
                    raise self.fail(f"{where}.{key}", f"expected {low:g} to {high:g} {unit}, got {number:g}")
                numbers[key] = number
        return Spring(**numbers)

    def mesh_vertices(self, item: dict, where: str) -> np.ndarray:
        scale = self.number(item.get("scale", 1.0), f"{where}.scale", positive=True)
        path = Path(str(item["file"]))
        if not path.is_absolute() and self.base_dir is not None:
            path = self.base_dir / path
        try:
            vertices = read_mesh_vertices(path) * scale
        except InputError as exc:
            raise self.fail(f"{where}.file", str(exc)) from None
        if not np.all(np.isfinite(vertices)):
            raise self.fail(f"{where}.file", f"{path.name} has coordinates that are not finite numbers")
        # Its convex hull is the collision shape: it must enclose a volume (a flat or thin mesh has no hull).
        extent = vertices - vertices.mean(axis=0)
        thickness = np.linalg.svd(extent, compute_uv=False)[-1] / np.sqrt(len(vertices)) if len(vertices) >= 4 else 0.0
        if thickness < MIN_MESH_THICKNESS_M:
            raise self.fail(f"{where}.file", f"{path.name} is flat or a line ({len(vertices)} vertices, "
                            f"{thickness * 1000:.3g} mm thick); a mesh obstacle must enclose a volume at least "
                            f"{MIN_MESH_THICKNESS_M * 1000:g} mm thick (or use a box)")
        return vertices


def scene_from_dict(data: Any, base_dir: Path | None = None) -> Scene:
    """Build and check a scene from parsed YAML; mesh files are relative to ``base_dir``."""
    r = _Reader(base_dir)
    top = r.mapping(data, "top level", {"schema_version", "name", "robot_base", "table", "tool", "obstacles", "workspace",
                                        "contact"}, {"schema_version", "table"})
    if top["schema_version"] != SCHEMA_VERSION:
        raise r.fail("schema_version", f"version {top['schema_version']!r} is not supported; this KinTeach reads version {SCHEMA_VERSION}")
    base = r.mapping(top.get("robot_base", {}), "robot_base", {"xyz", "rpy"})
    world_T_base = r.placement(base, "robot_base")

    table = r.mapping(top["table"], "table", {"size", "thickness", "center", "top"}, {"size"})
    size = r.vector(table["size"], "table.size", 2, positive=True)
    thickness = r.number(table.get("thickness", 0.1), "table.thickness", positive=True)
    if thickness < MIN_TABLE_THICKNESS:
        raise r.fail("table.thickness", f"{thickness} m is too thin; use at least {MIN_TABLE_THICKNESS} m (thin geoms let fast links pass through)")
    center = r.vector(table.get("center", [0, 0]), "table.center", 2)
    top_z = r.number(table.get("top", 0.0), "table.top")
    table_shape = Shape("table", "box", pose_from_xyz_rpy([center[0], center[1], top_z - thickness / 2], [0, 0, 0]),
                        size=(float(size[0]), float(size[1]), thickness))

    tool = r.mapping(top.get("tool", {"name": "none"}), "tool", {"name", "tcp", "shapes"})
    tcp = r.placement(r.mapping(tool.get("tcp", {}), "tool.tcp", {"xyz", "rpy"}), "tool.tcp")
    shapes_in = tool.get("shapes", [])
    if not isinstance(shapes_in, list):
        raise r.fail("tool.shapes", "expected a list of shapes")
    tool_shapes = tuple(r.shape(s, f"tool.shapes[{i}]", f"tool_{i}") for i, s in enumerate(shapes_in))

    obstacles_in = top.get("obstacles", [])
    if not isinstance(obstacles_in, list):
        raise r.fail("obstacles", "expected a list of shapes")
    obstacles = tuple(r.shape(s, f"obstacles[{i}]", f"obstacle_{i}", sprung=True) for i, s in enumerate(obstacles_in))
    names = [s.name for s in obstacles] + ["table"]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise r.fail("obstacles", f"the name {duplicates[0]!r} is used twice; every obstacle needs its own name")

    workspace = None
    if top.get("workspace") is not None:
        w = top["workspace"]
        if not isinstance(w, dict) or w.get("type") not in ("sphere", "box"):
            raise r.fail("workspace.type", "expected 'sphere' (center, radius) or 'box' (min, max)")
        if w["type"] == "sphere":
            r.mapping(w, "workspace", {"type", "center", "radius"}, {"type", "center", "radius"})
            workspace = Workspace("sphere", center=r.vector(w["center"], "workspace.center", 3),
                                  radius=r.number(w["radius"], "workspace.radius", positive=True))
        else:
            r.mapping(w, "workspace", {"type", "min", "max"}, {"type", "min", "max"})
            low, high = r.vector(w["min"], "workspace.min", 3), r.vector(w["max"], "workspace.max", 3)
            if np.any(low >= high):
                raise r.fail("workspace", f"min {low.tolist()} must be below max {high.tolist()} on every axis")
            workspace = Workspace("box", low=low, high=high)
    contact = None
    if top.get("contact") is not None:
        c = r.mapping(top["contact"], "contact", {"tool", "surface"}, {"tool", "surface"})
        tips = [shape.name for shape in tool_shapes]
        if c["tool"] not in tips:
            raise r.fail("contact.tool", f"{c['tool']!r} is not one of the tool's shapes; valid: {', '.join(tips) or 'none (the tool has no shapes)'}")
        if c["surface"] not in names:
            raise r.fail("contact.surface", f"{c['surface']!r} is not in the scene; valid: {', '.join(names)}")
        contact = (str(c["tool"]), str(c["surface"]))
    for i, shape in enumerate(obstacles):
        if shape.spring is not None and shape.parent_T_shape[2, 2] < math.cos(math.radians(MAX_SPRING_TILT_DEG)):
            raise r.fail(f"obstacles[{i}].spring", f"{shape.name!r} is sprung along its own z axis, which points "
                         f"{math.degrees(math.acos(max(-1.0, min(1.0, shape.parent_T_shape[2, 2])))):.0f}° from straight up; "
                         f"a sprung surface gives downward, its z axis within {MAX_SPRING_TILT_DEG:g}° of up (rpy near 0)")
        if shape.spring is not None and (contact is None or contact[1] != shape.name):
            raise r.fail(f"obstacles[{i}].spring", f"{shape.name!r} is sprung, but only the declared contact surface may be "
                         f"(contact: {{tool: ..., surface: {shape.name}}}); the check takes every other obstacle to stand still")
    return Scene(str(top.get("name", "scene")), world_T_base, table_shape, str(tool.get("name", "tool")), tcp,
                 tool_shapes, obstacles, workspace, _jsonable(data), contact)


def _jsonable(data: Any) -> Any:
    return json.loads(json.dumps(data, default=str))


def load_scene(path: str | Path) -> Scene:
    """Read a scene file; raises `InputError` saying what is wrong and where."""
    path = Path(path)
    data = load_yaml(path, "scene file")
    try:
        return scene_from_dict(data, base_dir=path.parent)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def default_scene() -> Scene:
    """The thesis's cell: the robot in the middle of a 1 × 1 m table, a gripper on the flange."""
    return load_scene(resource_path("scenes", "default.yaml"))

