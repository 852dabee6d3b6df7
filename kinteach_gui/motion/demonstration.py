"""Checking and regularising a demonstration before learning (numpy only)."""

from __future__ import annotations

import numpy as np

from kinteach_gui.core.errors import InputError


def uniform_demo(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, str | None]:
    """A demonstration on a uniform time grid.

    Parameters
    ----------
    times : (N,) array [s]
    values : (N, n_dims) array

    Returns
    -------
    times : (M,) array [s], from 0, uniform
    values : (M, n_dims) array
    period : float [s]
    note : str or None
        Says how the demonstration was resampled, when it was.
    """
    t = np.asarray(times, dtype=float)
    y = np.asarray(values, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if t.ndim != 1 or y.ndim != 2 or len(t) != len(y):
        raise InputError(f"times {t.shape} and values {y.shape} do not match; expected (N,) and (N, n_dims)")
    if len(t) < 3:
        raise InputError(f"a demonstration needs at least 3 samples, got {len(t)}")
    finite = np.isfinite(t) & np.all(np.isfinite(y), axis=1)
    if not np.all(finite):
        raise InputError(f"demonstration sample {int(np.argmin(finite))} is not a finite number; times and values must be finite")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        raise InputError(f"demonstration time {t[i]} s at sample {i} does not increase; times must strictly increase")
    if np.max(np.ptp(y, axis=0)) == 0:
        raise InputError("the demonstration does not move (every value is constant); there is nothing to learn")
    t = t - t[0]
    period = float(np.median(steps))
    if np.max(np.abs(steps - period)) <= 1e-6 * period:
        return t, y, period, None
    grid = np.arange(0.0, t[-1] + 0.5 * period, period)
    grid[-1] = min(grid[-1], t[-1])
    resampled = np.column_stack([np.interp(grid, t, y[:, j]) for j in range(y.shape[1])])
    note = f"non-uniform time stamps resampled to a uniform {period * 1000:.3f} ms period ({len(grid)} samples)"
    return grid, resampled, period, note
