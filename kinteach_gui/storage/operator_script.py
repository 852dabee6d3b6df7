"""The scripted person of ``kinteach-cli refine`` (OPERATOR.yaml) and the path they want (a points CSV).

OPERATOR.yaml::

    target_csv: wanted.csv     # x,y,z [m, world frame], one row per point, from the path's start to its end
                               # (relative to this file's folder)
    stiffness: 1000            # [N/m] how hard the person pulls the tool toward that path
    max_force: 40              # [N] the largest force they exert
    passes: 3                  # along the path: forward, back, forward
    speed:                     # optional: a speed pass after the others
      from: 0.33               # phase fractions of the motion (0 its start, 1 its end)
      to: 0.67
      scale: 0.5               # this stretch at half the speed (0.2 to 2)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.storage.joint_csv import csv_rows

MAX_POINTS = 100_000
MAX_COORDINATE_M = 10.0
_KEYS = {"target_csv", "stiffness", "max_force", "passes", "speed"}


@dataclass(frozen=True, eq=False)
class OperatorScript:
    """What OPERATOR.yaml says; ``target`` (M, 3) [m, world]; ``speed`` (from, to, scale) or None."""

    target: np.ndarray
    stiffness: float
    max_force: float
    passes: int
    speed: tuple[float, float, float] | None = None


def read_points_csv(path: Path) -> np.ndarray:
    """Points (M, 3) [m] of a CSV file with the header ``x,y,z``; `InputError` names the line of a problem."""
    rows = csv_rows(path, "points file", "a points CSV file", 16_000_000, MAX_POINTS)
    if not rows or [c.strip() for c in rows[0][1]] != ["x", "y", "z"]:
        raise InputError(f"{path}: the first line must be the header x,y,z (metres, world frame)")
    points = np.empty((len(rows) - 1, 3))
    for index, (line, row) in enumerate(rows[1:]):
        if len(row) != 3:
            raise InputError(f"{path}: line {line} has {len(row)} values; expected 3 (x,y,z)")
        for c, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise InputError(f"{path}: line {line}, column {'xyz'[c]}: {cell.strip()[:40]!r} is not a number") from None
            if not (math.isfinite(value) and abs(value) <= MAX_COORDINATE_M):
                raise InputError(f"{path}: line {line}, column {'xyz'[c]}: {cell.strip()[:40]!r} is not a position "
                                 f"within ±{MAX_COORDINATE_M:g} m")
            points[index, c] = value
    if len(points) < 2:
        raise InputError(f"{path}: {len(points)} point(s); a path needs at least 2")
    return points


def _number(data: dict, key: str, low: float, high: float, path: Path) -> float:
    value = data.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and low <= value <= high):
        raise InputError(f"{path}: {key}: expected a number from {low:g} to {high:g}, got {value!r}"[:300])
    return float(value)


def read_operator_script(path: str | Path) -> OperatorScript:
    """Read and check OPERATOR.yaml and the points it names."""
    path = Path(path)
    data = load_yaml(path, "operator file")
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping with {', '.join(sorted(_KEYS))}")
    unknown = sorted(set(map(str, data)) - _KEYS)
    if unknown:
        raise InputError(f"{path}: unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(_KEYS))}")
    target = data.get("target_csv")
    if not isinstance(target, str) or not target.strip():
        raise InputError(f"{path}: target_csv: expected the name of a CSV file of x,y,z points [m, world frame]")
    stiffness = _number(data, "stiffness", 10.0, 1e4, path)
    max_force = _number(data, "max_force", 1.0, 150.0, path)
    passes = data.get("passes")
    if isinstance(passes, bool) or not isinstance(passes, int) or not 1 <= passes <= 50:
        raise InputError(f"{path}: passes: expected a whole number from 1 to 50, got {passes!r}"[:300])
    speed = data.get("speed")
    request = None
    if speed is not None:
        if not isinstance(speed, dict) or set(map(str, speed)) - {"from", "to", "scale"} or \
                not {"from", "to", "scale"} <= set(speed):
            raise InputError(f"{path}: speed: expected from, to (fractions of the path) and scale (0.2 to 2)")
        request = (_number(speed, "from", 0.0, 1.0, path), _number(speed, "to", 0.0, 1.0, path),
                   _number(speed, "scale", 0.2, 2.0, path))
        if request[0] >= request[1]:
            raise InputError(f"{path}: speed: from ({request[0]:g}) must be below to ({request[1]:g})")
    return OperatorScript(read_points_csv(path.parent / target), stiffness, max_force, passes, request)
