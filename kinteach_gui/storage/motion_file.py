"""Motion files: a learned movement primitive as human-readable YAML (``motions/<name>/vNNN.yaml``).

Schema version 1::

    schema_version: 1
    kind: kinteach-motion
    name: pick and place
    version: 2                     # refinement writes a new version ...
    parent_version: 1              # ... naming the one it started from (null for the first)
    formulation: joint             # joint | cartesian | rosdmp | reversible
    robot: ur3                     # null when unknown (an imported file)
    joint_names: [shoulder_pan_joint, ...]   # or the Cartesian dimensions' names
    parameters: {K: 100.0, D: 20.0, n_bases: 50, dt: 0.008}   # numbers, strings, lists of numbers
    weights: [[...], ...]          # (n_dims, n_weights)
    start: [...]                   # (n_dims,)
    goal: [...]
    duration: 16.016               # [s]
    source: {path: recordings/pick, sha256: 3f2a...}
    created: '2026-12-14T14:36:24+00:00'
    notes: ''
    # parameters.speed_profile: optional, 2-1001 factors 0.2-2 on the path's speed over its progress (a refinement's
    # speed pass; evenly spaced normalised Gaussian bases, `kinteach_gui.motion.refinement.SpeedProfile`)
    start_joints: [...]            # optional, Cartesian: the demonstration's first joints [rad] in
                                   # the robot's order; a plan's IK starts there (the taught branch)
    demonstrations:                # optional: learned from several; each one's role and DTW cost to the reference
      - {path: recordings/pick-1, sha256: 3f2a..., role: reference, cost_mm: 0.0}   # role: reference | member |
                                                                                   # outlier | partial
    uncertain_parts:               # optional: where to demonstrate again (times on the mean path's clock)
      - {start_s: 2.1, end_s: 2.9, start_phase: 0.42, end_phase: 0.58, reason: ..., spread_mm: 14.2, coverage: 1}
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import FORCE_COLUMN, MAX_JOINT_RAD, MAX_PLAN_TIME
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.storage.atomic import atomic_write_text

SCHEMA_VERSION = 1
KIND = "kinteach-motion"
FORMULATIONS = ("joint", "cartesian", "rosdmp", "reversible")
_KEYS = {"schema_version", "kind", "name", "version", "parent_version", "formulation", "robot", "joint_names",
         "parameters", "weights", "start", "goal", "duration", "source", "created", "notes", "start_joints",
         "demonstrations", "uncertain_parts"}
_REQUIRED = _KEYS - {"parent_version", "robot", "notes", "source", "version", "start_joints", "demonstrations",
                     "uncertain_parts"}
DEMONSTRATION_ROLES = ("reference", "member", "outlier", "partial")
#: Most demonstrations and uncertain parts a motion file lists.
MAX_LISTED = 1000


@dataclass(frozen=True, eq=False)
class MotionFile:
    """The contents of a motion file; arrays are numpy, shapes as in the schema."""

    name: str
    formulation: str
    joint_names: tuple[str, ...]
    parameters: dict[str, Any]
    weights: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    duration: float
    robot: str | None = None
    version: int = 1
    parent_version: int | None = None
    source_path: str = ""
    source_sha256: str = ""
    created: str = field(default_factory=lambda: dt.datetime.now(dt.UTC).isoformat(timespec="seconds"))
    notes: str = ""
    start_joints: np.ndarray | None = None
    #: Learned from several: ({"path", "sha256", "role", "cost_mm"}, ...) and the parts to demonstrate again.
    demonstrations: tuple[dict[str, Any], ...] = ()
    uncertain_parts: tuple[dict[str, Any], ...] = ()

    @property
    def presses(self) -> bool:
        """Whether the motion carries a contact force (its last dimension, `core.plan.FORCE_COLUMN` [N])."""
        return self.joint_names[-1] == FORCE_COLUMN

    @property
    def joint_start(self) -> np.ndarray:
        """The start without the contact force: what a robot's joints (or the Cartesian pose's dimensions) start at."""
        return self.start[:-1] if self.presses else self.start

    @property
    def joint_goal(self) -> np.ndarray:
        """The goal without the contact force."""
        return self.goal[:-1] if self.presses else self.goal

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema_version": SCHEMA_VERSION, "kind": KIND, "name": self.name, "version": self.version,
            "parent_version": self.parent_version, "formulation": self.formulation, "robot": self.robot,
            "joint_names": list(self.joint_names), "parameters": _plain(self.parameters),
            "weights": self.weights.tolist(), "start": self.start.tolist(), "goal": self.goal.tolist(),
            "duration": float(self.duration), "source": {"path": self.source_path, "sha256": self.source_sha256},
            "created": self.created, "notes": self.notes,
        } | ({} if self.start_joints is None else {"start_joints": self.start_joints.tolist()}) | (
            {"demonstrations": [_plain(d) for d in self.demonstrations],
             "uncertain_parts": [_plain(p) for p in self.uncertain_parts]} if self.demonstrations or self.uncertain_parts
            else {})

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False, width=120, default_flow_style=None)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _fail(where: str, problem: str) -> InputError:
    return InputError(f"motion file: {where}: {problem}")


def _numbers(value: Any, where: str) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise _fail(where, f"expected a non-empty list of numbers, got {value!r}"[:200])
    out = np.empty(len(value))
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise _fail(f"{where}[{i}]", f"expected a finite number, got {v!r}")
        out[i] = v
    return out


#: Largest start or goal value [rad or m] and weight a motion may hold.
MAX_POSE_VALUE = 1e3
MAX_WEIGHT = 1e9
#: Parameter → (lowest, highest, whole number): what a motion's numbers may be (learning checks these too; its dt
#: at most 0.1 s).
PARAMETER_RANGES: dict[str, tuple[float, float, bool]] = {
    "K": (1e-6, 1e5, False), "D": (0.0, 1e4, False), "n_bases": (1, 1000, True), "alpha_x": (1e-6, 100.0, False),
    "width": (1e-6, 100.0, False), "regularization": (0.0, 1e3, False), "dt": (1e-4, 1.0, False),
    "integrate_iter": (1, 100, True), "path_extent": (0.0, MAX_POSE_VALUE, False),
}


def motion_from_dict(data: Any) -> MotionFile:
    """Check parsed YAML and build a `MotionFile`; raises `InputError` naming the first problem."""
    if not isinstance(data, dict):
        raise _fail("top level", f"expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(map(str, data)) - _KEYS)
    if unknown:
        raise _fail("top level", f"unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(_KEYS))}")
    missing = sorted(_REQUIRED - set(data))
    if missing:
        raise _fail("top level", f"missing key {missing[0]!r}")
    if data["schema_version"] != SCHEMA_VERSION:
        raise _fail("schema_version", f"version {data['schema_version']!r} is not supported; this KinTeach reads {SCHEMA_VERSION}")
    if data["kind"] != KIND:
        raise _fail("kind", f"expected {KIND!r}, got {data['kind']!r}")
    if data["formulation"] not in FORMULATIONS:
        raise _fail("formulation", f"unknown formulation {data['formulation']!r}; valid: {', '.join(FORMULATIONS)}")
    names = data["joint_names"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
        raise _fail("joint_names", "expected a list of distinct, non-empty names")
    n = len(names)
    weights_in = data["weights"]
    if not isinstance(weights_in, list) or len(weights_in) != n:
        raise _fail("weights", f"expected {n} rows (one per joint), got {len(weights_in) if isinstance(weights_in, list) else weights_in!r}")
    rows = [_numbers(row, f"weights[{i}]") for i, row in enumerate(weights_in)]
    if len({len(r) for r in rows}) != 1:
        raise _fail("weights", f"rows have different lengths {sorted({len(r) for r in rows})}; every joint needs the same number of weights")
    start, goal = _numbers(data["start"], "start"), _numbers(data["goal"], "goal")
    for key, vector in (("start", start), ("goal", goal)):
        if len(vector) != n:
            raise _fail(key, f"has {len(vector)} values; expected {n}, one per joint")
    duration = data["duration"]
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not (math.isfinite(duration)
                                                                                   and 1e-3 <= duration <= MAX_PLAN_TIME):
        raise _fail("duration", f"expected a number of seconds from 0.001 to {MAX_PLAN_TIME:g}, got {duration!r}")
    for key, values, top in (("start", start, MAX_POSE_VALUE), ("goal", goal, MAX_POSE_VALUE),
                             ("weights", np.vstack(rows), MAX_WEIGHT)):
        if np.any(np.abs(values) > top):
            raise _fail(key, f"a value is {float(np.max(np.abs(values))):g}; at most {top:g} in size")
    parameters = data["parameters"]
    if not isinstance(parameters, dict):
        raise _fail("parameters", "expected a mapping of names to numbers, strings or lists of numbers")
    for key, value in parameters.items():
        ok = isinstance(value, (str, bool, int)) or (isinstance(value, float) and math.isfinite(value))
        if isinstance(value, list):
            _numbers(value, f"parameters.{key}")
            ok = True
        if not ok:
            raise _fail(f"parameters.{key}", f"expected a finite number, a string or a list of numbers, got {value!r}")
        if key in PARAMETER_RANGES:
            low, high, whole = PARAMETER_RANGES[key]
            for item in value if isinstance(value, list) else [value]:  # a number, or one per joint
                number = isinstance(item, (int, float)) and not isinstance(item, bool) and (not whole or isinstance(item, int))
                if not number or not low <= item <= high:
                    kind = "whole numbers" if whole else "numbers"
                    raise _fail(f"parameters.{key}", f"expected {kind} from {low:g} to {high:g}, got {value!r}"[:300])
            if isinstance(value, list) and len(value) != len(names):
                raise _fail(f"parameters.{key}", f"{len(value)} values for {len(names)} joints; give one number, or one "
                                                 "per joint")
    profile = parameters.get("speed_profile")
    if profile is not None and (not isinstance(profile, list) or not 2 <= len(profile) <= 1001
                                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0.2 <= v <= 2.0
                                           for v in profile)):
        raise _fail("parameters.speed_profile", "expected 2 to 1001 speed factors from 0.2 to 2 (the speed a "
                                                "refinement taught along the path)")
    if len(rows[0]) > 1001:
        raise _fail("weights", f"{len(rows[0])} weights per joint; a motion has at most 1001")
    version = data.get("version", 1)
    parent = data.get("parent_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise _fail("version", f"expected a positive whole number, got {version!r}")
    if parent is not None and (isinstance(parent, bool) or not isinstance(parent, int) or not 1 <= parent < version):
        raise _fail("parent_version", f"expected null or a version below {version}, got {parent!r}")
    source = data.get("source") or {}
    if not isinstance(source, dict):
        raise _fail("source", "expected a mapping with path and sha256")
    robot = data.get("robot")
    if robot is not None and not isinstance(robot, str):
        raise _fail("robot", f"expected a robot id or null, got {robot!r}")
    if not isinstance(data["name"], str) or not data["name"].strip():
        raise _fail("name", f"expected the motion's name as text, got {data['name']!r}")
    if data.get("notes") is not None and not isinstance(data["notes"], str):
        raise _fail("notes", f"expected text, got {type(data['notes']).__name__}")
    start_joints = data.get("start_joints")
    if start_joints is not None:
        start_joints = _numbers(start_joints, "start_joints")
        if len(start_joints) > 64 or np.any(np.abs(start_joints) > MAX_JOINT_RAD):
            raise _fail("start_joints", f"expected one joint position per robot joint, each within ±{MAX_JOINT_RAD:.1f} rad")
    demonstrations = _demonstrations(data.get("demonstrations"))
    parts = _uncertain_parts(data.get("uncertain_parts"), float(duration))
    created = data["created"]
    try:
        dt.datetime.fromisoformat(str(created))
    except ValueError:
        raise _fail("created", f"expected an ISO 8601 time, got {created!r}") from None
    return MotionFile(str(data["name"]), data["formulation"], tuple(names), dict(parameters), np.vstack(rows), start, goal,
                      float(duration), robot, version, parent, str(source.get("path", "")), str(source.get("sha256", "")),
                      str(created), str(data.get("notes") or ""), start_joints, demonstrations, parts)


def _mappings(value: Any, key: str, keys: tuple[str, ...]) -> list[tuple[str, dict[str, Any]]]:
    """The entries of the list ``key``: (where, mapping) each, with exactly ``keys``."""
    if value is None:
        return []
    if not isinstance(value, list) or len(value) > MAX_LISTED:
        raise _fail(key, f"expected a list of at most {MAX_LISTED} mappings ({', '.join(keys)})")
    for i, item in enumerate(value):
        if not isinstance(item, dict) or set(item) != set(keys):
            raise _fail(f"{key}[{i}]", f"expected a mapping with exactly {', '.join(keys)}")
    return [(f"{key}[{i}]", item) for i, item in enumerate(value)]


def _bounded(value: Any, where: str, top: float = 1e9) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and 0 <= value <= top):
        raise _fail(where, f"expected a number from 0 to {top:g}, got {value!r}")
    return float(value)


def _demonstrations(value: Any) -> tuple[dict[str, Any], ...]:
    out = []
    for where, item in _mappings(value, "demonstrations", ("path", "sha256", "role", "cost_mm")):
        if not isinstance(item["path"], str) or not isinstance(item["sha256"], str):
            raise _fail(where, "path and sha256 must be text")
        if item["role"] not in DEMONSTRATION_ROLES:
            raise _fail(f"{where}.role", f"unknown role {item['role']!r}; valid: {', '.join(DEMONSTRATION_ROLES)}")
        out.append({**item, "cost_mm": _bounded(item["cost_mm"], f"{where}.cost_mm")})
    return tuple(out)


_PART_NUMBERS = ("start_s", "end_s", "start_phase", "end_phase", "spread_mm")


def _uncertain_parts(value: Any, duration: float) -> tuple[dict[str, Any], ...]:
    out = []
    for where, item in _mappings(value, "uncertain_parts", (*_PART_NUMBERS, "reason", "coverage")):
        numbers = {key: _bounded(item[key], f"{where}.{key}") for key in _PART_NUMBERS}
        if not (numbers["start_s"] <= numbers["end_s"] <= duration * (1 + 1e-6)
                and numbers["start_phase"] <= numbers["end_phase"] <= 1):
            raise _fail(where, f"expected 0 ≤ start ≤ end ≤ the duration ({duration:g} s), phases from 0 to 1")
        coverage = item["coverage"]
        if not isinstance(item["reason"], str) or isinstance(coverage, bool) or not isinstance(coverage, int) \
                or not 0 <= coverage <= MAX_LISTED:
            raise _fail(where, "expected reason as text and coverage as a whole number of demonstrations")
        out.append({**item, **numbers})
    return tuple(out)


def load_motion(path: str | Path) -> MotionFile:
    """Read and check a motion file (safe YAML: no tags that build Python objects)."""
    path = Path(path)
    data = load_yaml(path, "motion file")
    try:
        return motion_from_dict(data)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def save_motion(motion: MotionFile, path: str | Path, exclusive: bool = False) -> Path:
    """Write a motion file atomically (``exclusive``: only as a new file; `FileExistsError` otherwise)."""
    path = Path(path)
    atomic_write_text(path, motion.to_yaml(), exclusive)
    return path
