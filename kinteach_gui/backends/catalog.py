"""The robot backends KinTeach knows, by id (docs/screens.md, docs/command-line.md).

Whether a backend can be used in this installation is the engine's answer
(`EngineLink.unavailable_reason`), not this list's.
"""

from __future__ import annotations

from dataclasses import dataclass

from kinteach_gui.core.errors import UnknownChoiceError


@dataclass(frozen=True, slots=True)
class BackendChoice:
    """A backend as the user picks it.

    ``needs_host`` says whether a robot address must be given (real robots do, the simulation
    does not). ``notice`` is what the user must know before connecting; ``vendor`` limits the
    robot models it drives (empty: any).
    """

    id: str
    label: str
    needs_host: bool
    notice: str = ""
    vendor: str = ""


BACKENDS: tuple[BackendChoice, ...] = (
    BackendChoice("sim", "Simulation (MuJoCo)", needs_host=False),
    BackendChoice(
        "ur-rtde", "Universal Robots (RTDE)", needs_host=True, vendor="Universal Robots",
        notice="Before connecting: connecting stops the program running on the robot and uploads KinTeach's control "
               "script. Remote control must be on (e-Series: switch the pendant from Local to Remote), the robot "
               "powered on with its brakes released, and its safety status normal (no protective or emergency "
               "stop). Keep the emergency stop within reach.",
    ),
)

BACKEND_IDS: tuple[str, ...] = tuple(b.id for b in BACKENDS)
DEFAULT_BACKEND = "sim"


def backend_choice(backend_id: str) -> BackendChoice:
    """The backend with this id; raises `UnknownChoiceError` naming the valid ids."""
    for backend in BACKENDS:
        if backend.id == backend_id:
            return backend
    raise UnknownChoiceError("backend", backend_id, BACKEND_IDS)
