"""What every movement primitive shares: the learned-yet check and input vectors of the right size."""

from __future__ import annotations

import numpy as np

from kinteach_gui.core.errors import InputError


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
