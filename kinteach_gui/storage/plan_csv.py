"""Plan CSV files (SPEC §9): header ``t,<joint names>``, seconds and radians, one row per sample."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import read_text_file
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.storage.atomic import atomic_write_text


def read_plan_csv(path: str | Path) -> JointPlan:
    """Read a plan; raises `InputError` naming the row and column of the first problem."""
    path = Path(path)
    text = read_text_file(path, "plan file")
    rows = [row for row in csv.reader(text.splitlines()) if row and any(cell.strip() for cell in row)]
    if not rows:
        raise InputError(f"{path}: the file is empty; expected a header 't,<joint names>' and one row per sample")
    header = [cell.strip() for cell in rows[0]]
    if header[0] != "t" or len(header) < 2:
        raise InputError(f"{path}: the header is {','.join(header)!r}; expected 't,<joint names>' (time in s, joints in rad)")
    values = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{path}: line {r} has {len(row)} values; the header has {len(header)}")
        for c, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise InputError(f"{path}: line {r}, column {header[c]!r}: {cell.strip()!r} is not a number") from None
            if not math.isfinite(value):
                raise InputError(f"{path}: line {r}, column {header[c]!r}: {cell.strip()!r} is not a finite number")
            values[r - 2, c] = value
    try:
        return JointPlan(values[:, 0], values[:, 1:], tuple(header[1:]))
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def write_plan_csv(plan: JointPlan, path: str | Path) -> None:
    """Write a plan atomically (temporary file, fsync, rename)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["t", *plan.joint_names])
    for t, q in zip(plan.times, plan.positions, strict=True):
        writer.writerow([repr(float(t)), *(repr(float(v)) for v in q)])
    atomic_write_text(Path(path), out.getvalue())
