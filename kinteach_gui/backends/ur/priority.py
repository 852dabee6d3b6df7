"""Scheduling for the processes that keep a controller's rhythm (the UR driver, the emulator)."""

from __future__ import annotations

import os
import sys

NICE_STEPS = 10


def raise_priority() -> bool:
    """Give the control loop the GIL back within a cycle and lower this process's niceness, so a busy machine
    starves the robot loop last; False when the niceness could not be lowered.

    A starved driver or emulator misses cycles and, after 50 ms without a time stamp, reports stale
    data: a safe stop, but a false one. Python's default 5 ms switch interval alone is 2.5 cycles at
    500 Hz. Unprivileged users keep the normal priority.
    """
    sys.setswitchinterval(0.0002)
    try:
        os.nice(-NICE_STEPS)
    except (PermissionError, OSError):
        return False
    return True
