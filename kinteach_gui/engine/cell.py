"""A workspace's cell settings (`storage.cell_settings`) as the gate uses them: a scene and `ValidationOptions`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from kinteach_gui.core.errors import InputError
from kinteach_gui.robot.scene import Scene, default_scene, load_scene
from kinteach_gui.robot.validation import ValidationOptions
from kinteach_gui.storage.cell_settings import CellSettings


def cell_options(settings: CellSettings) -> ValidationOptions:
    """The gate's options under ``settings`` (the product's defaults where they set nothing)."""
    return dataclasses.replace(ValidationOptions(), **settings.limits())


def cell_scene(root: Path, settings: CellSettings) -> Scene:
    """The scene ``settings`` name (from ``root``'s scenes/ folder), or the built-in default cell."""
    if settings.scene is None:
        return default_scene()
    path = Path(root) / "scenes" / settings.scene
    if not path.is_file():
        raise InputError(f"the cell settings name the scene {settings.scene!r}, which is not in {path.parent}; "
                         "put it back, or fix safety.yaml (a safety administrator can also connect with a scene "
                         "chosen on the connect screen and save the cell again on the Settings tab)")
    return load_scene(path)
