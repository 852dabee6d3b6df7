"""What the user asks to connect to, and the small protocol through which connecting happens.

The connect screen fills a `ConnectionSettings`, validates it, and hands it to an
`EngineLink`. The link connects in the background and reports through a
`ConnectionListener`, whose methods may be called from any thread (the Qt adapter
queues them to the GUI thread).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from kinteach_gui.backends.catalog import backend_choice
from kinteach_gui.backends.hosts import validate_host
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.roles import Identity
from kinteach_gui.robot.catalog import robot_choice
from kinteach_gui.storage.locations import default_workspace

SCENE_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True, slots=True)
class ConnectionSettings:
    """The connect screen's choices.

    Parameters
    ----------
    robot : str
        Robot id (``ur3``, ``ur5``, ``ur10``, ``ur5e``, ``panda``).
    backend : str
        Backend id (``sim`` or ``ur-rtde``).
    host : str
        Robot address, used only by backends that need one.
    workspace : Path
        Folder holding recordings, motions and scenes.
    scene : Path or None
        Scene file; ``None`` selects the default scene.
    timeout_s : float
        Give up connecting after this many seconds [s].
    identity : Identity or None
        Who runs the session: an account that signed in (`storage.accounts.AccountBook.verify`),
        or None: `core.roles.OPEN` on a machine without accounts, a guest on the simulation, and
        refused on a real robot.
    """

    robot: str
    backend: str = "sim"
    host: str = ""
    workspace: Path = field(default_factory=default_workspace)
    scene: Path | None = None
    timeout_s: float = 10.0
    identity: Identity | None = None

    def validated(self) -> ConnectionSettings:
        """A normalised copy; raises `InputError` naming the first problem."""
        robot = robot_choice(self.robot)
        backend = backend_choice(self.backend)
        if backend.vendor and robot.vendor != backend.vendor:
            raise InputError(f"{backend.label} drives {backend.vendor} robots only; {robot.label} is a {robot.vendor} "
                             "robot (choose the Simulation backend for it)")
        host = validate_host(self.host) if backend.needs_host else ""
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise InputError(f"the connection timeout {self.timeout_s!r} s is not a positive number of seconds")
        return ConnectionSettings(
            self.robot, self.backend, host, check_workspace(str(self.workspace)), check_scene(self.scene), self.timeout_s,
            self.identity,
        )


def check_workspace(text: str) -> Path:
    """The workspace folder named by ``text``; it may not exist yet (it is created on connect)."""
    if not text.strip():
        raise InputError("the workspace folder is empty; choose a folder for recordings and motions")
    workspace = Path(text.strip()).expanduser()
    if workspace.exists() and not workspace.is_dir():
        raise InputError(f"the workspace {workspace} is a file; expected a folder (it is created if missing)")
    return workspace


def check_scene(path: str | Path | None) -> Path | None:
    """The scene file, or ``None`` (empty text too) for the default scene."""
    if path is None or not str(path).strip():
        return None
    scene = Path(str(path).strip()).expanduser()
    if scene.suffix.lower() not in SCENE_SUFFIXES:
        raise InputError(f"the scene {scene.name!r} is not a YAML file; expected a .yaml or .yml scene file")
    if not scene.is_file():
        raise InputError(f"the scene file {scene} does not exist; pick an existing file or leave it empty for the default scene")
    return scene


class ConnectionListener(Protocol):
    """Receives the outcome of a connection attempt; called from any thread."""

    def connection_progress(self, text: str) -> None:
        """A step of the attempt, in words for the user."""

    def connection_succeeded(self, summary: str) -> None:
        """Connected, and the first robot state has arrived."""

    def connection_failed(self, reason: str) -> None:
        """The attempt ended without a connection; ``reason`` says why and what to do."""

    def connection_cancelled(self) -> None:
        """The attempt was cancelled (`EngineLink.cancel_connect`) and has ended; nothing is connected."""


class EngineLink(Protocol):
    """The part of the engine the connect screen and main window drive."""

    def unavailable_reason(self, backend_id: str) -> str | None:
        """Why this backend cannot be used here, or ``None`` if it can."""

    def start_connect(self, settings: ConnectionSettings, listener: ConnectionListener) -> None:
        """Begin connecting in the background; returns at once."""

    def cancel_connect(self) -> None:
        """Abandon a connection attempt; returns at once. The listener then gets `connection_cancelled`."""

    def stop(self) -> None:
        """Stop all robot motion now (docs/safety.md, rule 3)."""
