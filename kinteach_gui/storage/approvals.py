"""Approved motion versions (``motions/<name>/approvals.yaml``): which version a programmer released for operators.

An approval names the version's file, who approved it, when, and the sha256 of the file's bytes;
it holds only while the file is exactly what was approved (a version changed, or renamed with its
motion, must be approved again). A damaged approvals file approves nothing and says why.
"""

from __future__ import annotations

import datetime as dt
import hashlib
from dataclasses import dataclass
from pathlib import Path

import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.storage.atomic import atomic_write_text

FILE_NAME = "approvals.yaml"


@dataclass(frozen=True)
class Approval:
    by: str
    at: str
    sha256: str


def _read(folder: Path) -> dict:
    path = folder / FILE_NAME
    if not path.exists():
        return {}
    data = load_yaml(path, "approvals file")
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise InputError(f"approvals file {path}: expected version file → {{by, at, sha256}}")
    return data


def approval(version: Path) -> Approval | None:
    """The approval of motion version file ``version`` while the file is what was approved, else None."""
    entry = _read(version.parent).get(version.name)
    if entry is None:
        return None
    try:
        found = Approval(str(entry["by"]), str(entry["at"]), str(entry["sha256"]))
    except KeyError as exc:
        raise InputError(f"approvals file {version.parent / FILE_NAME}: {version.name} has no {exc}") from None
    return found if found.sha256 == _sha256(version) else None


def approve(version: Path, by: str) -> Approval:
    """Approve motion version file ``version`` as it is now, by account ``by``."""
    version = Path(version)
    if not version.is_file():
        raise InputError(f"there is no motion version {version}")
    data = _read(version.parent)
    made = Approval(by or "everyone", dt.datetime.now(dt.UTC).isoformat(timespec="seconds"), _sha256(version))
    data[version.name] = {"by": made.by, "at": made.at, "sha256": made.sha256}
    atomic_write_text(version.parent / FILE_NAME, "# KinTeach: motion versions released for operators\n"
                      + yaml.safe_dump(data, sort_keys=True))
    return made


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


#: Beside a plan CSV written by ``kinteach-cli plan``: the version it was planned from (``PLAN.csv.origin.yaml``).
ORIGIN_SUFFIX = ".origin.yaml"


def record_plan_origin(plan: Path, version: Path) -> Path:
    """Note beside ``plan`` the motion version file it was planned from, with both files' sha256."""
    plan, version = Path(plan), Path(version)
    origin = plan.with_name(plan.name + ORIGIN_SUFFIX)
    atomic_write_text(origin, yaml.safe_dump({"plan_sha256": _sha256(plan), "motion": str(version.resolve()),
                                              "motion_sha256": _sha256(version)}, sort_keys=False))
    return origin


def unapproved_plan(plan: Path) -> str | None:
    """Why ``plan`` is not a plan of an approved version (as approved, and unchanged since it was planned), or None."""
    plan = Path(plan)
    origin = plan.with_name(plan.name + ORIGIN_SUFFIX)
    if not origin.is_file():
        return f"{plan.name} was not planned by `kinteach-cli plan` from a motion version (no {origin.name} beside it)"
    try:
        data = load_yaml(origin, "plan origin file")
        version = Path(str(data["motion"]))
        if data["plan_sha256"] != _sha256(plan):
            return f"{plan.name} changed after it was planned"
        if not version.is_file() or data["motion_sha256"] != _sha256(version):
            return f"the motion version {version} it was planned from changed or is gone"
        found = approval(version)
    except (InputError, KeyError, TypeError, OSError) as exc:
        return f"{origin.name} cannot be read ({exc})"
    return None if found is not None else f"it was planned from {version.parent.name}/{version.name}, which is not approved"
