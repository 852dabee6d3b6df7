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


def ridge_weights(phi: np.ndarray, target: np.ndarray, regularization: float) -> np.ndarray:
    """Weights (n_out, n_bases) minimising ‖Φ w − target‖² + λ ‖w‖².

    phi : (N, n_bases) basis activations; target : (N, n_out); regularization : λ ≥ 0.
    Raises `InputError` when the bases outnumber what the samples can determine (a basis with
    no samples under it and λ = 0), instead of numpy's singular-matrix error or huge weights.
    """
    n_samples, n_bases = phi.shape
    gram = phi.T @ phi
    support = np.diag(gram).copy()  # how much of the samples lies under each basis
    gram[np.diag_indices(n_bases)] += regularization
    problem = None
    if regularization <= 0 and support.min() <= 1e-12 * support.max():
        problem = f"{int(np.sum(support <= 1e-12 * support.max()))} of them have no samples under them"
    elif regularization <= 0 and n_bases > n_samples:
        problem = "there are more bases than samples"
    else:
        try:
            weights = np.linalg.solve(gram, phi.T @ target).T
        except np.linalg.LinAlgError:
            problem = "the fit is singular"
        else:
            if np.all(np.isfinite(weights)):
                return weights
            problem = "the fit is not finite"
    raise InputError(f"{n_bases} basis functions cannot be fitted to {n_samples} samples with regularisation "
                     f"{regularization:g}: {problem}; use fewer bases or a regularisation above 0 (the default is 1e-8)")


def constrained_ridge_weights(phi: np.ndarray, target: np.ndarray, regularization: float, rows: np.ndarray,
                              values: np.ndarray) -> np.ndarray:
    """`ridge_weights` subject to ``rows @ w_j = values[:, j]`` exactly, for every output j.

    phi : (N, n_bases); target : (N, n_out); rows : (m, n_bases) linear conditions shared by the
    outputs; values : (m, n_out). Solved through the KKT system; raises `InputError` when the
    conditions cannot all hold (fewer bases than conditions, or dependent ones).
    """
    n_bases, m = phi.shape[1], rows.shape[0]
    if n_bases < m:
        raise InputError(f"{n_bases} basis functions cannot meet {m} end conditions; use at least {m} bases, "
                         "or let the motion end free")
    gram = phi.T @ phi
    gram[np.diag_indices(n_bases)] += regularization
    # Each condition row scaled to the size of the normal matrix: the solve's rounding stays small.
    scale = np.sqrt(np.trace(gram) / n_bases) / np.maximum(np.linalg.norm(rows, axis=1), 1e-300)
    rows, values = rows * scale[:, None], values * scale[:, None]
    kkt = np.zeros((n_bases + m, n_bases + m))
    kkt[:n_bases, :n_bases], kkt[:n_bases, n_bases:], kkt[n_bases:, :n_bases] = gram, rows.T, rows
    try:
        solution = np.linalg.solve(kkt, np.vstack([phi.T @ target, values]))
    except np.linalg.LinAlgError:
        solution = None
    if solution is None or not np.all(np.isfinite(solution)):
        raise InputError(f"the end conditions cannot be met with {n_bases} basis functions and regularisation "
                         f"{regularization:g}; use more bases or a regularisation above 0, or let the motion end free")
    return solution[:n_bases].T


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
