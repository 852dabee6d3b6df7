"""Which robot backends this installation can build, and how."""

from __future__ import annotations

import importlib.util

from kinteach_gui.backends.catalog import backend_choice
from kinteach_gui.backends.protocol import RobotBackend
from kinteach_gui.core.errors import BackendUnavailable


def unavailable_reason(backend_id: str) -> str | None:
    """Why a backend cannot be used here, or None."""
    choice = backend_choice(backend_id)
    if backend_id == "ur-rtde" and importlib.util.find_spec("rtde_control") is None:
        return (f"{choice.label} needs the ur-rtde package, which is not installed "
                "(pip install ur-rtde==1.6.5; wheels exist for CPython 3.8–3.12)")
    return None


def create_backend(settings, realtime: bool = True) -> RobotBackend:
    """The backend for connection settings; raises `BackendUnavailable` with the reason otherwise."""
    reason = unavailable_reason(settings.backend)
    if reason is not None:
        raise BackendUnavailable(reason)
    from kinteach_gui.robot.scene import load_scene

    scene = load_scene(settings.scene) if settings.scene else None
    if settings.backend == "ur-rtde":
        from kinteach_gui.backends.ur.backend import URBackend

        return URBackend(settings.robot, settings.host, scene)
    from kinteach_gui.backends.simulation import SimulationBackend

    return SimulationBackend(settings.robot, scene, realtime=realtime)

