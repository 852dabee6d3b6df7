"""Scheduling priority for the processes that keep a controller's rhythm (the UR driver, the emulator)."""

from __future__ import annotations

import os

NICE_STEPS = 10


def raise_priority() -> bool:
    """Lower this process's niceness so a busy machine starves the robot loop last; False when not permitted.

    A starved driver or emulator misses cycles and, after 50 ms without a time stamp, reports stale
    data: a safe stop, but a false one. Unprivileged users keep the normal priority.
    """
    try:
        os.nice(-NICE_STEPS)
    except (PermissionError, OSError):
        return False
    return True
