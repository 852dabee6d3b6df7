"""Joint trajectory CSV (docs/command-line.md): header ``t,<joint names>``, seconds and radians, one row per sample.

A plan that presses on something has one more column after the joints, ``force_z``: the contact
force [N] along the tool axis, pressing positive.

Plans and recordings share the format; `read_joint_csv` checks every cell once for both.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import read_text_file
from kinteach_gui.core.plan import FORCE_COLUMN, JointPlan
from kinteach_gui.storage.atomic import atomic_write_text

#: Largest joint CSV file read [bytes] (a million rows of seven joints).
MAX_CSV_BYTES = 256_000_000
#: Most rows of a joint CSV file (33 minutes at 500 Hz).
MAX_CSV_ROWS = 1_000_000


def csv_rows(path: Path, what: str, kind: str, max_bytes: int, max_rows: int) -> list[tuple[int, list[str]]]:
    """The non-blank rows of a CSV file as (line number, cells), the header first; `InputError` for a file
    over ``max_bytes`` or ``max_rows`` + 1 rows, or one that is not CSV (``kind`` names it in messages)."""
    text = read_text_file(path, what, max_bytes=max_bytes)
    reader = csv.reader(io.StringIO(text, newline=""))
    rows: list[tuple[int, list[str]]] = []
    try:
        for row in reader:
            if row and any(cell.strip() for cell in row):
                rows.append((reader.line_num, row))
                if len(rows) > max_rows + 1:  # stop before a huge file is in memory as Python lists
                    raise InputError(f"{path}: more than {max_rows:,} rows; {kind} has at most {max_rows:,}")
    except csv.Error as exc:  # a field longer than csv's limit, a NUL byte
        raise InputError(f"{path}: line {reader.line_num}: not {kind} ({exc}); expected numbers separated "
                         "by commas") from None
    return rows


def read_joint_csv(path: Path, what: str) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """Times (N,) [s], joint names and positions (N, n) [rad] of a CSV file.

    Raises `InputError` naming the file, line and column of the first problem; ``what``
    names the file in messages ("plan file").
    """
    rows = csv_rows(path, what, "a joint CSV file", MAX_CSV_BYTES, MAX_CSV_ROWS)
    if not rows:
        raise InputError(f"{path}: the file is empty; expected a header 't,<joint names>' and one row per sample")
    header = [cell.strip() for cell in rows[0][1]]
    if header[0] != "t" or len(header) < 2:
        raise InputError(f"{path}: the header is {','.join(header)[:200]!r}; expected 't,<joint names>' (time in s, "
                         "joints in rad)")
    names = header[1:]
    if not all(names) or len(set(names)) != len(names):
        raise InputError(f"{path}: the header's joint names must be distinct and non-empty; got "
                         f"{', '.join(repr(n) for n in names)[:300]}")
    values = np.empty((len(rows) - 1, len(header)))
    for index, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InputError(f"{path}: line {line} has {len(row)} values; the header has {len(header)}")
        for c, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise InputError(f"{path}: line {line}, column {header[c]!r}: {cell.strip()[:40]!r} is not a number") from None
            if not math.isfinite(value):
                raise InputError(f"{path}: line {line}, column {header[c]!r}: {cell.strip()[:40]!r} is not a finite number")
            values[index, c] = value
    return values[:, 0], tuple(header[1:]), values[:, 1:]


def write_joint_csv(path: Path, names: tuple[str, ...], times: np.ndarray, positions: np.ndarray) -> None:
    """Write times (N,) [s] and positions (N, n) [rad] atomically (temporary file, fsync, rename)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["t", *names])
    for t, q in zip(times, positions, strict=True):
        writer.writerow([repr(float(t)), *(repr(float(v)) for v in q)])
    atomic_write_text(Path(path), out.getvalue())


def read_plan_csv(path: str | Path) -> JointPlan:
    """Read a plan; raises `InputError` naming the row and column of the first problem."""
    path = Path(path)
    times, names, positions = read_joint_csv(path, "plan file")
    force = None
    if FORCE_COLUMN in names:
        if names[-1] != FORCE_COLUMN:
            raise InputError(f"{path}: the column {FORCE_COLUMN!r} (the contact force [N]) must come last, after the joints")
        names, force, positions = names[:-1], positions[:, -1], positions[:, :-1]
        if not names:
            raise InputError(f"{path}: the header has {FORCE_COLUMN!r} but no joints; expected 't,<joint names>,{FORCE_COLUMN}'")
    try:
        return JointPlan(times, positions, names, force)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def write_plan_csv(plan: JointPlan, path: str | Path) -> None:
    """Write a plan atomically (its contact force, if it has one, as the last column)."""
    if plan.force is None:
        write_joint_csv(Path(path), plan.joint_names, plan.times, plan.positions)
    else:
        write_joint_csv(Path(path), (*plan.joint_names, FORCE_COLUMN), plan.times, np.column_stack([plan.positions, plan.force]))
