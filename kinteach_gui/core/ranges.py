"""One check for the numeric fields of a frozen settings object: each a real number within its range."""

from __future__ import annotations

import math
from collections.abc import Iterable

from kinteach_gui.core.errors import InputError


def check_ranges(settings: object, ranges: Iterable[tuple[str, float, float]], what: str) -> None:
    """Raise `InputError` for the first ``(name, low, high)`` whose attribute of ``settings`` is not a finite number
    (a bool is not) in [low, high]; ``what`` names the settings in the message ("the refinement's")."""
    for name, low, high in ranges:
        value = getattr(settings, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and low <= value <= high):
            raise InputError(f"{what} {name} must be a number from {low:g} to {high:g}, got {value!r}")
