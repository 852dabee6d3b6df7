"""The user's workspace: ``recordings/``, ``motions/``, ``scenes/``, ``trash/``.

Opening scans everything; a file that cannot be read is listed as damaged with the reason and
never stops the rest from loading. A recording whose writer was killed is recovered on the
scan (the original kept in the trash). Delete moves to ``trash/`` and can be undone; rename
and duplicate keep names unique. Nothing here overwrites a user's file.
"""

from __future__ import annotations

import enum
import json
import re
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import check_name, fit_name
from kinteach_gui.core.yaml_files import load_yaml
from kinteach_gui.storage.approvals import FILE_NAME as APPROVALS_FILE
from kinteach_gui.storage.approvals import approval
from kinteach_gui.storage.atomic import atomic_write_bytes, atomic_write_text
from kinteach_gui.storage.demonstration import BAG_SUFFIXES, list_topics
from kinteach_gui.storage.locations import default_workspace
from kinteach_gui.storage.motion_file import MotionFile, load_motion, save_motion
from kinteach_gui.storage.recording import (
    JOINT_TOPIC,
    RecordingInfo,
    needs_recovery,
    recording_in_progress,
    recover,
    rename_bag,
)

FOLDERS = ("recordings", "motions", "scenes", "trash")
ORIGIN_SUFFIX = ".origin.json"


class EntryKind(str, enum.Enum):
    RECORDING = "recording"
    MOTION = "motion"
    SCENE = "scene"


@dataclass(frozen=True)
class LibraryEntry:
    """One item of the library. ``damaged`` is the reason it cannot be used, or None."""

    kind: EntryKind
    name: str
    path: Path
    damaged: str | None = None
    summary: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TrashItem:
    """A deleted item: where it is now and where it came from."""

    path: Path
    original: Path
    deleted: str


def validate_name(name: str) -> str:
    """A file or folder name the user typed; raises `InputError` saying what is allowed (`check_name`)."""
    return check_name(name)


class Workspace:
    """A workspace folder (created with its sub-folders if missing)."""

    def __init__(self, root: str | Path | None = None) -> None:
        self.root = Path(root) if root is not None else default_workspace()
        if self.root.exists() and not self.root.is_dir():
            raise InputError(f"the workspace {self.root} is a file; expected a folder")
        for folder in FOLDERS:
            (self.root / folder).mkdir(parents=True, exist_ok=True)
        self.recovered: list[str] = []

    @property
    def recordings(self) -> Path:
        return self.root / "recordings"

    @property
    def motions(self) -> Path:
        return self.root / "motions"

    @property
    def scenes(self) -> Path:
        return self.root / "scenes"

    @property
    def trash(self) -> Path:
        return self.root / "trash"

    # ------------------------------------------------------------- scanning
    def scan(self) -> list[LibraryEntry]:
        """Every recording, motion version and scene, damaged ones included."""
        entries: list[LibraryEntry] = []
        for path in sorted(self.recordings.iterdir()):
            if path.name.startswith(".importing-") and path.is_dir() and not recording_in_progress(path):
                self._discard_interrupted_import(path)
                continue
            if path.name.startswith(".") or recording_in_progress(path):
                continue  # hidden files, and recordings their writers still own: they are listed once finished
            entries.append(_guarded(EntryKind.RECORDING, path, self._recording_entry))
        for path in sorted(self.motions.rglob("*.yaml")):
            if path.name == APPROVALS_FILE:  # which versions are approved, not a motion
                continue
            if not any(part.startswith(".") for part in path.relative_to(self.motions).parts):
                entries.append(_guarded(EntryKind.MOTION, path, self._motion_entry))
        for path in sorted(self.scenes.glob("*.y*ml")):
            entries.append(_guarded(EntryKind.SCENE, path, self._scene_entry))
        return entries

    def _discard_interrupted_import(self, staging: Path) -> None:
        """An import that was killed before it finished leaves its hidden staging bag: into the trash, said so."""
        try:
            moved = self._unique(self.trash, f"{staging.name.removeprefix('.importing-')}-interrupted-import", "")
            staging.rename(moved)
            self.recovered.append(f"{staging.name.removeprefix('.importing-')}: an import that did not finish was "
                                  f"discarded (moved to {moved})")
        except OSError as exc:
            self.recovered.append(f"{staging.name}: an unfinished import could not be removed: {exc.strerror or exc}")

    def _recording_entry(self, path: Path) -> LibraryEntry:
        name = path.stem if path.is_file() else path.name
        if path.is_file() and path.suffix.lower() not in (*BAG_SUFFIXES, ".csv"):
            return LibraryEntry(EntryKind.RECORDING, name, path, f"{path.suffix or 'no'} suffix; expected a bag folder, .bag, .mcap, .db3 or .csv")
        try:
            if needs_recovery(path):
                report = recover(path, self.trash)
                self.recovered.append(f"{name}: recovered {report.messages} messages after an unfinished recording; "
                                      f"the original is in {report.original_moved_to}")
            if path.suffix.lower() == ".csv" and path.is_file():
                return LibraryEntry(EntryKind.RECORDING, name, path, None, {"format": "csv"})
            topics = list_topics(path)
            info = RecordingInfo.read(path) if path.is_dir() else None
            summary = {"topics": {t: n for t, (_, n) in topics.items()}}
            if info is not None:
                summary |= {"robot": info.robot, "rate_hz": info.rate_hz, "notes": info.notes}
            if JOINT_TOPIC not in topics:
                return LibraryEntry(EntryKind.RECORDING, name, path, f"no {JOINT_TOPIC} topic (found: {', '.join(topics) or 'none'})", summary)
            return LibraryEntry(EntryKind.RECORDING, name, path, None, summary)
        except InputError as exc:
            return LibraryEntry(EntryKind.RECORDING, name, path, str(exc))

    def _motion_entry(self, path: Path) -> LibraryEntry:
        try:
            motion = load_motion(path)
        except InputError as exc:
            return LibraryEntry(EntryKind.MOTION, path.stem, path, str(exc))
        return LibraryEntry(EntryKind.MOTION, motion.name, path, None,
                            {"version": motion.version, "formulation": motion.formulation, "robot": motion.robot,
                             "parent_version": motion.parent_version, "created": motion.created,
                             "duration": motion.duration, "source": Path(motion.source_path).name if motion.source_path else "",
                             "notes": motion.notes, "approved": _approved_by(path)})

    def _scene_entry(self, path: Path) -> LibraryEntry:
        try:
            data = load_yaml(path, "scene file")
            if not isinstance(data, dict) or "schema_version" not in data:
                raise InputError(f"{path} is not a scene file (no schema_version)")
        except InputError as exc:
            return LibraryEntry(EntryKind.SCENE, path.stem, path, str(exc))
        return LibraryEntry(EntryKind.SCENE, str(data.get("name", path.stem)), path)

    # ------------------------------------------------------------- naming
    def new_recording_path(self, name: str) -> Path:
        """Where a new recording called ``name`` goes; raises if the name is taken."""
        path = self.recordings / validate_name(name)
        if path.exists():
            raise InputError(f"a recording named {path.name!r} already exists; choose another name")
        return path

    def _unique(self, folder: Path, stem: str, suffix: str) -> Path:
        """A free path ``folder/<stem>[ N]<suffix>``, the stem cut so that the name stays a valid one
        (a copy of a 200-byte name, or its trash name with the date, would not fit the file system)."""
        stem = fit_name(stem, room=len(suffix.encode("utf-8")) + 5)
        candidate = folder / f"{stem}{suffix}"
        index = 2
        while candidate.exists():
            candidate = folder / f"{stem} {index}{suffix}"
            index += 1
        return candidate

    # ---------------------------------------------------------- motions
    def motion_versions(self, name: str) -> list[Path]:
        folder = self.motions / validate_name(name)
        return sorted(folder.glob("v[0-9][0-9][0-9].yaml"))

    def save_motion_version(self, motion: MotionFile) -> Path:
        """Store ``motion`` as the next version of its name; its ``version`` field is set to match."""
        folder = self.motions / validate_name(motion.name)
        folder.mkdir(exist_ok=True)
        versions = [int(p.stem[1:]) for p in self.motion_versions(motion.name)]
        if motion.parent_version is not None and motion.parent_version not in versions:
            raise InputError(f"motion {motion.name!r} has no version {motion.parent_version} to refine; versions: {versions or 'none'}")
        # A number in the trash is not given again: Undo must be able to put that version back.
        trashed = [int(i.original.stem[1:]) for i in self.trash_items()
                   if i.original.parent == folder and _VERSION_FILE.fullmatch(i.original.name)]
        version = max(versions + trashed, default=0) + 1
        while version <= 999:  # another process may take a number first: each version file is created exclusively
            stored = MotionFile(**{**motion.__dict__, "version": version})
            try:
                return save_motion(stored, folder / f"v{version:03d}.yaml", exclusive=True)
            except FileExistsError:
                version += 1
        raise InputError(f"motion {motion.name!r} has 999 versions; save it under another name")

    def rename_motion(self, name: str, new_name: str) -> Path:
        """Rename motion ``name`` (its folder and the name inside every version); returns the new folder.

        The folder moves first (one rename); then each version is rewritten with its new name, each
        atomically. A version that cannot be rewritten is reported (the others are renamed).
        """
        folder = self.motions / validate_name(name)
        new = validate_name(new_name)
        if not folder.is_dir():
            raise InputError(f"there is no motion {name!r} in {self.motions}")
        folder = self._inside(folder)
        target = self.motions / new
        if target.exists():
            raise InputError(f"a motion {new!r} exists already; choose another name")
        versions = {}
        for path in sorted(folder.glob("v[0-9][0-9][0-9].yaml")):  # all read before anything moves
            try:
                versions[path.name] = load_motion(path)
            except InputError as exc:
                raise InputError(f"not renamed: {path.name} is damaged ({exc}); delete it (or repair it) first") from None
        folder.rename(target)
        failed = []
        for file_name, motion in versions.items():
            try:
                save_motion(MotionFile(**{**motion.__dict__, "name": new}), target / file_name)
            except OSError as exc:
                failed.append(f"{file_name}: {exc.strerror or exc}")
        if failed:
            raise InputError(f"the folder is now {new!r}, but these versions could not be rewritten with the new name "
                             f"and still carry the old one: {'; '.join(failed)}")
        return target

    def import_motion(self, source: Path, name: str | None = None) -> Path:
        """A motion file from elsewhere, checked like any, stored as the next version of ``name`` (default:
        its own name); returns the new version's file. Its history (parent) stays behind."""
        motion = load_motion(source)
        name = validate_name(name or motion.name)
        for path in self.motion_versions(name):
            try:
                existing = load_motion(path)
            except InputError:
                continue  # a damaged version is listed as such; it is no reason to refuse this one
            if existing.robot != motion.robot:
                raise InputError(f"the motion {name!r} in the library is for the {existing.robot or 'unknown robot'}; "
                                 f"this file is for the {motion.robot or 'unknown robot'}: import it under another name")
            if _same_motion(existing, motion):
                raise InputError(f"{Path(source).name} is the same motion as {name} {path.stem}; nothing imported")
        stored = MotionFile(**{**motion.__dict__, "name": name, "parent_version": None,
                               "notes": (motion.notes + "\n" if motion.notes else "") + f"imported from {Path(source).name}"})
        return self.save_motion_version(stored)

    def export_motion(self, path: Path, target: Path) -> Path:
        """A copy of motion version ``path`` at ``target`` (written atomically; an existing file is replaced)."""
        path = self._inside(path)
        load_motion(path)  # only a motion that reads back is handed on
        if self.root.resolve() in Path(target).resolve().parents:
            raise InputError(f"{target} is inside the workspace; export to a folder outside it "
                             "(inside, the library is changed with Import, Rename and Delete)")
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(Path(target), path.read_bytes())
        return Path(target)

    # ------------------------------------------------------ delete, undo
    def delete(self, path: Path) -> TrashItem:
        """Move a library item into the trash; `restore` brings it back."""
        path = self._inside(path)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        target = self._unique(self.trash, f"{stamp} {path.name}", "")
        marker = target.with_name(target.name + ORIGIN_SUFFIX)
        # The marker first: an item in the trash without it could not be restored.
        atomic_write_text(marker, json.dumps({"original": str(path.relative_to(self.root)), "deleted": stamp}))
        try:
            path.rename(target)
        except OSError:
            marker.unlink(missing_ok=True)
            raise
        return TrashItem(target, path, stamp)

    def trash_items(self) -> list[TrashItem]:
        items = []
        for marker in sorted(self.trash.glob(f"*{ORIGIN_SUFFIX}")):
            item = marker.with_name(marker.name.removesuffix(ORIGIN_SUFFIX))
            try:
                origin = json.loads(marker.read_text(encoding="utf-8"))
                items.append(TrashItem(item, self.root / origin["original"], str(origin["deleted"])))
            except (OSError, ValueError, KeyError):
                continue  # a marker without its item, or garbage: not restorable, left alone
        return [i for i in items if i.path.exists()]

    def restore(self, item: TrashItem) -> Path:
        """Put a deleted item back where it was; raises if that place is taken meanwhile, or (a motion version)
        when its motion has been renamed or deleted since."""
        if item.original.exists():
            raise InputError(f"cannot restore {item.original.name!r}: an item of that name exists again; rename it first")
        if item.original.parent.parent == self.motions and not item.original.parent.is_dir():
            raise InputError(f"cannot restore {item.original.parent.name} {item.original.stem}: that motion was renamed "
                             f"or deleted since; the version stays in the trash ({item.path}), import it from there")
        item.original.parent.mkdir(parents=True, exist_ok=True)
        item.path.rename(item.original)
        item.path.with_name(item.path.name + ORIGIN_SUFFIX).unlink(missing_ok=True)
        return item.original

    # ---------------------------------------------------- rename, duplicate
    def rename(self, path: Path, new_name: str) -> Path:
        path = self._inside(path)
        name = validate_name(new_name)
        target = path.with_name(name + (path.suffix if path.is_file() else ""))
        if target.exists():
            raise InputError(f"{target.name!r} already exists; choose another name")
        if _is_sqlite_bag(path):
            _copy_bag(path, target)
            shutil.rmtree(path)
        else:
            path.rename(target)
        return target

    def duplicate(self, path: Path) -> Path:
        """A copy named "<name> copy" (or "<name> copy 2", ...)."""
        path = self._inside(path)
        if path.is_dir():
            target = self._unique(path.parent, f"{path.name} copy", "")
            if _is_sqlite_bag(path):
                _copy_bag(path, target)
            else:
                shutil.copytree(path, target)
            return target
        target = self._unique(path.parent, f"{path.stem} copy", path.suffix)
        shutil.copy2(path, target)
        return target

    def _inside(self, path: Path) -> Path:
        path = Path(path)
        resolved = path.resolve()
        if self.root.resolve() not in resolved.parents or not path.exists():
            raise InputError(f"{path} is not an item of the workspace {self.root}")
        return path


_VERSION_FILE = re.compile(r"v\d{3}\.yaml")


def _approved_by(path: Path) -> str | None:
    """Who approved this version as it is ("" for everyone on an open machine), or None (damaged approvals: None)."""
    try:
        found = approval(path)
    except InputError:
        return None
    return None if found is None else found.by


def _same_motion(a: MotionFile, b: MotionFile) -> bool:
    """The same learned motion (what it does), whatever its name, version, notes or time of creation."""
    return (a.formulation == b.formulation and a.joint_names == b.joint_names and a.duration == b.duration
            and a.weights.shape == b.weights.shape and np.array_equal(a.weights, b.weights)
            and np.array_equal(a.start, b.start) and np.array_equal(a.goal, b.goal) and a.parameters == b.parameters)


def _guarded(kind: EntryKind, path: Path, read) -> LibraryEntry:
    """``read(path)``, or a damaged entry saying why: one bad item never stops the library."""
    try:
        return read(path)
    except InputError as exc:
        return LibraryEntry(kind, path.stem, path, str(exc))
    except Exception as exc:  # a file that breaks a reader (a recursion, an OS error, a library's own exception)
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else f"{type(exc).__name__}: {exc}"
        return LibraryEntry(kind, path.stem, path, f"{path} cannot be read: {' '.join(str(reason).split())[:300]}")


def _is_sqlite_bag(path: Path) -> bool:
    return path.is_dir() and (path / f"{path.name}.db3").exists()


def _copy_bag(path: Path, target: Path) -> None:
    """Copy a ROS 2 bag folder: its database is named after the folder, and metadata.yaml says so."""
    staging = target.with_name(f".{target.name}.copying")
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(path, staging)
    rename_bag(path, target, folder=staging)
