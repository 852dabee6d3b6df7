"""What every movement primitive shares: the learned-yet check and input vectors of the right size."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kinteach_gui.core.errors import InputError


def positive(name: str, value: float) -> float:
    """``value`` as a float; raises `InputError` unless it is a positive finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not math.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a positive number, got {value!r}")
    return float(value)


class Primitive:
    """Base of the DMP classes; subclasses set ``n_dims`` and ``weights_``."""

    n_dims: int
    weights_: np.ndarray | None

    def _require(self) -> np.ndarray:
        if self.weights_ is None:
            raise InputError("the DMP has not learned anything yet; call imitate() first")
        return self.weights_

    def _vector(self, name: str, value) -> np.ndarray:
        vector = np.asarray(value, dtype=float).reshape(-1)
        if vector.shape != (self.n_dims,) or not np.all(np.isfinite(vector)):
            raise InputError(f"{name} must be {self.n_dims} finite numbers, got {np.asarray(value).tolist()}")
        return vector

    def _restore(self, weights: np.ndarray, start, goal, duration: float, parameters: dict[str, Any]):
        """Set the learned state read from a motion file and configure to it; returns self."""
        self.weights_ = weights
        self.start_, self.goal_ = self._vector("start", start), self._vector("goal", goal)
        self.tau_ = positive("duration", duration)
        self.period_ = positive("dt", float(parameters.get("dt", 0.008)))
        self.configure()
        return self
