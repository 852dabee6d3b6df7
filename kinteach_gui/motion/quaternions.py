"""Unit quaternions (w, x, y, z) for orientation DMPs, vectorised over leading axes (numpy only)."""

from __future__ import annotations

import numpy as np


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ∗ b, (..., 4)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def conjugate(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def normalise(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def log(q: np.ndarray) -> np.ndarray:
    """Quaternion logarithm (..., 3): half the rotation vector; q and −q give the same (short way)."""
    q = normalise(q)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = np.arctan2(norm, q[..., :1])
    return np.where(norm > 1e-12, v * angle / np.where(norm > 1e-12, norm, 1.0), v)


def exp(r: np.ndarray) -> np.ndarray:
    """Quaternion exponential of r (..., 3) [half rotation vector]."""
    r = np.asarray(r, dtype=float)
    norm = np.linalg.norm(r, axis=-1, keepdims=True)
    scale = np.where(norm > 1e-12, np.sin(norm) / np.where(norm > 1e-12, norm, 1.0), 1.0)
    return np.concatenate([np.cos(norm), r * scale], axis=-1)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle [rad] from a to b, (...)."""
    return 2.0 * np.linalg.norm(log(multiply(b, conjugate(a))), axis=-1)


def continuous(q: np.ndarray) -> np.ndarray:
    """The same rotations (N, 4) with signs chosen so that neighbours are close (no jumps to −q)."""
    q = normalise(q).copy()
    for i in range(1, len(q)):
        if np.dot(q[i], q[i - 1]) < 0:
            q[i] = -q[i]
    return q
