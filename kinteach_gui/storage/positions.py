"""Named joint positions of a workspace (``positions.yaml``), per robot: where the Move tab can go.

The file maps robot id → position name → joint positions [rad] in the robot's joint order::

    ur5:
      above the tray: [0.1, -1.2, 1.6, -1.9, -1.57, 0.0]

Every write replaces the whole file atomically; a damaged file is reported, never overwritten
(saving into it is refused until it is repaired or removed).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.storage.atomic import atomic_write_text

FILE_NAME = "positions.yaml"
MAX_NAME = 60
_NAME = re.compile(r"^[\w][\w .,()+-]*$")
HOME = "home"  # every robot's own home; not stored, cannot be replaced


class PositionBook:
    """The named positions of ``robot`` (its ``n_joints`` joints) in workspace folder ``root``."""

    def __init__(self, root: Path, robot: str, n_joints: int) -> None:
        self.path = Path(root) / FILE_NAME
        self.robot = robot
        self.n_joints = n_joints

    def _read_all(self) -> dict:
        if not self.path.exists():
            return {}
        data = load_yaml(self.path, "positions file")
        if data is None:
            return {}
        if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
            raise InputError(f"positions file {self.path}: expected robot ids mapping names to joint lists, "
                             f"like `{self.robot}: {{above the tray: [0.1, ...]}}`")
        return data

    def positions(self) -> dict[str, tuple[float, ...]]:
        """Name → joints [rad] of this robot, in the file's order; a bad entry (of any robot) raises
        `InputError` naming it."""
        out = {}
        for robot, entries in self._read_all().items():
            for name, joints in entries.items():
                where = f"position {name!r} of the {robot} in {self.path}"
                if robot == self.robot:
                    if str(name).strip().lower() == HOME:
                        raise InputError(f"{where}: 'home' is the robot's own home position; rename this entry")
                    out[str(name)] = self._joints(joints, where)
                elif not isinstance(joints, (list, tuple)):
                    raise InputError(f"{where}: expected a list of joint positions [rad], got {joints!r}")
        return out

    def save(self, name: str, q) -> None:
        """Store (or replace) position ``name`` at joints ``q`` (n_joints,) [rad]."""
        name = check_name(name)
        joints = self._joints(list(q), f"position {name!r}")
        self.positions()  # a damaged entry is reported, not carried into the rewritten file
        data = self._read_all()
        data.setdefault(self.robot, {})[name] = list(joints)
        self._write(data)

    def delete(self, name: str) -> None:
        self.positions()
        data = self._read_all()
        mine = data.get(self.robot, {})
        if name not in mine:
            raise InputError(f"there is no position {name!r} for the {self.robot}; it has "
                             f"{', '.join(map(repr, mine)) or 'none'}")
        del mine[name]
        self._write(data)

    def _joints(self, joints, where: str) -> tuple[float, ...]:
        if not isinstance(joints, (list, tuple)) or len(joints) != self.n_joints:
            raise InputError(f"{where}: expected {self.n_joints} joint positions [rad], got {joints!r}")
        values = []
        for value in joints:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or abs(value) > 100:
                raise InputError(f"{where}: {value!r} is not a joint position in radians")
            values.append(float(value))
        return tuple(values)

    def _write(self, data: dict) -> None:
        text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
        atomic_write_text(self.path, "# KinTeach named positions [rad], per robot\n" + text)


def check_name(name: str) -> str:
    """A position name as stored, or `InputError` saying what a name may be."""
    name = str(name).strip()
    if not name or len(name) > MAX_NAME or not _NAME.match(name):
        raise InputError(f"a position name is 1 to {MAX_NAME} letters, digits, spaces or . , ( ) + - _, "
                         f"starting with a letter or digit; got {name!r}")
    if name.lower() == HOME:
        raise InputError(f"{name!r} is the robot's own home position; choose another name")
    return name
