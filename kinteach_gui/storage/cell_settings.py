"""The cell's safety settings of a workspace (``safety.yaml``): its scene, clearance, joint margin, speed limit.

Set by the cell's safety administrator on the Settings tab; every check of every motion in this
workspace is made under them, and their checksum (`safety_digest`) is shown in the status bar
and carried by every certificate. Lengths in metres, angles in radians, as in scene files::

    schema_version: 1
    scene: press cell.yaml          # a file in the workspace's scenes/ folder; absent: the default cell
    clearance_m: 0.005
    joint_margin_rad: 0.01
    speed_limit: 1.0              # share of the robot's rated joint velocity and acceleration limits

A missing file or key means the product's default (`robot.validation.ValidationOptions`; the
engine's `engine.cell` turns these settings into the gate's options and scene). A damaged one is reported, never replaced by the defaults
behind the administrator's back: connecting fails and says which field is wrong and what is valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.storage.atomic import atomic_write_text

FILE_NAME = "safety.yaml"
SCHEMA_VERSION = 1
#: (low, high) of each number, in the file's units.
RANGES = {
    "clearance_m": (0.001, 0.1),
    "joint_margin_rad": (0.0, 0.35),
    "speed_limit": (0.05, 1.0),
}


@dataclass(frozen=True)
class CellSettings:
    """What counts as safe in this workspace's cell.

    Attributes
    ----------
    scene : str or None
        File name of the scene in the workspace's ``scenes/`` folder; None: the built-in default cell.
    clearance_m : float or None [m]
        Gap every pair that must not touch keeps.
    joint_margin_rad : float or None [rad]
        Distance kept inside every joint's position limits.
    speed_limit : float or None
        Share (0, 1] of each joint's rated velocity and acceleration limits a motion may use.

    None: the product's default.
    """

    scene: str | None = None
    clearance_m: float | None = None
    joint_margin_rad: float | None = None
    speed_limit: float | None = None

    def __post_init__(self) -> None:
        for name, (low, high) in RANGES.items():
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or not low <= value <= high:
                raise InputError(f"{name} must be a number from {low:g} to {high:g}, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.scene is not None:
            object.__setattr__(self, "scene", check_scene_name(self.scene))

    def limits(self) -> dict[str, float]:
        """The numbers set (name → value), without the defaults."""
        return {name: getattr(self, name) for name in RANGES if getattr(self, name) is not None}


def check_scene_name(name: str) -> str:
    """A scene file name as stored (``name.yaml`` in ``scenes/``), or `InputError` saying what one may be."""
    name = str(name).strip()
    if not name.endswith((".yaml", ".yml")) or Path(name).name != name or name.startswith(".") \
            or any(ord(c) < 32 or ord(c) == 127 for c in name) or len(name) > 120:
        raise InputError(f"the cell's scene is a file name in the workspace's scenes/ folder ending in .yaml, "
                         f"like 'press cell.yaml', got {name!r}")
    return name


def read_cell_settings(root: Path) -> CellSettings:
    """The settings stored in workspace ``root`` (defaults when it has none); `InputError` naming the file
    and the field when they are damaged."""
    path = Path(root) / FILE_NAME
    if not path.exists():
        return CellSettings()
    data = load_yaml(path, "cell settings file")
    where = f"cell settings {path}"
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a mapping with keys schema_version, scene, "
                         f"{', '.join(RANGES)}; got {type(data).__name__}")
    if "table" in data:
        raise InputError(f"{where}: this is a scene file, not the cell's safety settings; keep scenes in the "
                         "workspace's scenes/ folder")
    allowed = {"schema_version", "scene", *RANGES}
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(allowed))}")
    if type(data.get("schema_version")) is not int or data.get("schema_version") != SCHEMA_VERSION:
        raise InputError(f"{where}: schema_version {data.get('schema_version')!r} is not supported; "
                         f"this KinTeach reads version {SCHEMA_VERSION}")
    try:
        return CellSettings(**{k: v for k, v in data.items() if k != "schema_version"})
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def write_cell_settings(root: Path, settings: CellSettings) -> Path:
    """Store ``settings`` in workspace ``root`` atomically; returns the file's path."""
    path = Path(root) / FILE_NAME
    data = {"schema_version": SCHEMA_VERSION}
    if settings.scene is not None:
        data["scene"] = settings.scene
    data.update(settings.limits())
    header = "# KinTeach cell safety settings (metres, radians; speed_limit: share of rated joint limits)\n"
    atomic_write_text(path, header + yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
    return path
