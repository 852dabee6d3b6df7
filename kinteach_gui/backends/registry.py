"""Which robot backends this installation can build, and how."""

from __future__ import annotations

from kinteach_gui.backends.catalog import backend_choice
from kinteach_gui.backends.protocol import RobotBackend
from kinteach_gui.core.errors import BackendUnavailable


def unavailable_reason(backend_id: str) -> str | None:
    """Why a backend cannot be used here, or None."""
    choice = backend_choice(backend_id)
    if backend_id == "sim":
        return None
    return f"{choice.label} is not part of this KinTeach installation yet (available: Simulation (MuJoCo))"


def create_backend(settings, realtime: bool = True) -> RobotBackend:
    """The backend for connection settings; raises `BackendUnavailable` with the reason otherwise."""
    reason = unavailable_reason(settings.backend)
    if reason is not None:
        raise BackendUnavailable(reason)
    from kinteach_gui.backends.simulation import SimulationBackend
    from kinteach_gui.robot.scene import load_scene

    scene = load_scene(settings.scene) if settings.scene else None
    return SimulationBackend(settings.robot, scene, realtime=realtime)

