"""Where the read-only files under ``resources/`` are, in every way KinTeach is run.

A source checkout reads ``<repo>/resources``; an installed wheel carries them as
``kinteach_gui/resources``; the PyInstaller bundle unpacks them next to the executable.
"""

from __future__ import annotations

import sys
from pathlib import Path

from kinteach_gui.core.errors import KinTeachError

_PACKAGE_DIR = Path(__file__).resolve().parents[1]


def _candidates() -> list[Path]:
    found = [_PACKAGE_DIR / "resources", _PACKAGE_DIR.parent / "resources"]
    bundle = getattr(sys, "_MEIPASS", None)
    if bundle:
        found.insert(0, Path(bundle) / "resources")
    return found


def resource_dir() -> Path:
    """The folder holding KinTeach's icons, robot models and scenes."""
    for candidate in _candidates():
        if (candidate / "icons").is_dir():
            return candidate
    searched = ", ".join(str(c) for c in _candidates())
    raise KinTeachError(f"KinTeach's resources folder is missing; looked in: {searched}. Reinstall KinTeach.")


def resource_path(*parts: str) -> Path:
    """A file under the resources folder; raises if it does not exist."""
    path = resource_dir().joinpath(*parts)
    if not path.exists():
        raise KinTeachError(f"resource {'/'.join(parts)} is missing from {resource_dir()}; reinstall KinTeach")
    return path
