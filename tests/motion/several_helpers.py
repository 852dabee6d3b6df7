"""Synthetic demonstrations of one known TCP path: tremor, speed variation, a spread segment, gaps."""

from __future__ import annotations

import numpy as np

PERIOD = 0.01
DURATION = 5.0


def true_path(t: np.ndarray) -> np.ndarray:
    """A smooth 3-D pick-and-place-like curve [m] at times t [s] (peak speed ≈ 0.3 m/s)."""
    s = np.asarray(t) / DURATION
    return np.column_stack([0.3 * np.cos(np.pi * s) + 0.1, 0.2 * np.sin(2 * np.pi * s) + 0.3, 0.25 + 0.12 * np.sin(np.pi * s) ** 2])


def tremor(rng: np.random.Generator, n: int, sigma: float, corner_hz: float = 8.0) -> np.ndarray:
    """Band-limited noise (n, 3) with standard deviation ``sigma`` per axis, smoothed below ``corner_hz``."""
    width = 1.0 / (2 * np.pi * corner_hz) / PERIOD
    half = int(4 * width) + 1
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) / width) ** 2)
    white = rng.standard_normal((n + 2 * half, 3))
    smooth = np.column_stack([np.convolve(white[:, k], kernel, "valid") for k in range(3)])[:n]
    return smooth / smooth.std(axis=0) * sigma


def warped_times(rng: np.random.Generator, speed_variation: float) -> tuple[np.ndarray, np.ndarray]:
    """A demonstration's clock: sample times (n,) [s] and the true-path time at each (n,) [s].

    Speed differs by up to ``speed_variation`` overall and varies smoothly along the motion.
    """
    speed = 1 + speed_variation * rng.uniform(-1, 1)
    dense = np.linspace(0, DURATION, 5001)
    rate = speed * (1 + 0.5 * speed_variation * np.sin(2 * np.pi * dense / DURATION * rng.uniform(0.5, 1.5) + rng.uniform(0, 6)))
    clock = np.concatenate([[0], np.cumsum(1 / rate[1:] * np.diff(dense))])  # demonstration time at each true time
    times = np.arange(0, clock[-1], PERIOD)
    return times, np.interp(times, clock, dense)


def demonstrations(seed: int, count: int = 5, tremor_m: float = 0.0015, speed_variation: float = 0.04,
                   offsets: np.ndarray | None = None, segment: tuple[float, float] | None = None):
    """``count`` demonstrations: list of (times (n,), positions (n, 3), true times (n,)).

    ``offsets`` (count, 3) [m] are added inside ``segment`` (true-time seconds, tapered over 0.25 s).
    """
    rng = np.random.default_rng(seed)
    out = []
    for d in range(count):
        times, truth_t = warped_times(rng, speed_variation)
        positions = true_path(truth_t) + tremor(rng, len(times), tremor_m)
        if offsets is not None:
            positions = positions + offsets[d] * taper(truth_t, segment)[:, None]
        out.append((times, positions, truth_t))
    return out


def taper(t: np.ndarray, segment: tuple[float, float], ramp: float = 0.25) -> np.ndarray:
    """1 inside ``segment``, 0 outside, with cosine ramps of ``ramp`` s inside its ends."""
    a, b = segment
    up = np.clip((t - a) / ramp, 0, 1)
    down = np.clip((b - t) / ramp, 0, 1)
    return 0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down))


def exact_spread(count: int, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Offsets (count, 3) whose population standard deviation is exactly ``sigma`` in y and z, 0 in x."""
    base = np.arange(count) - (count - 1) / 2
    base = base / base.std() * sigma
    return np.column_stack([np.zeros(count), rng.permutation(base), rng.permutation(base)])


def nearest_distance(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Distance from each point (n, 3) to the nearest of ``reference`` (m, 3) [m]."""
    out = np.empty(len(points))
    for start in range(0, len(points), 500):
        chunk = points[start:start + 500]
        out[start:start + 500] = np.sqrt(np.min(np.sum((chunk[:, None, :] - reference[None]) ** 2, axis=2), axis=1))
    return out


def jerk_rms(positions: np.ndarray, period: float = PERIOD) -> float:
    """RMS of the third derivative by finite differences [m/s³]."""
    return float(np.sqrt(np.mean(np.sum((np.diff(positions, 3, axis=0) / period**3) ** 2, axis=1))))
