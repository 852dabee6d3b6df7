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
    q = normalise(q)
    if len(q) < 2:
        return q.copy()
    flips = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0
    signs = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
    return q * signs[:, None]


def rotation_vectors(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) [rad] of a sequence of rotations (N, 4), continuous along it.

    `log` folds every rotation into at most half a turn; along a motion that turns further
    (200°, several turns) that is a jump of a full turn. Here the axis keeps its direction
    from sample to sample and the angle is unwrapped, so the vectors turn on past π: the
    n-th is 2 log(q_n) up to whole turns about its axis.
    """
    q = continuous(q)
    v = q[:, 1:]
    norm = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(norm, q[:, 0])  # [0, 2π]: the signs are continuous, not folded
    axis = np.divide(v, norm[:, None], out=np.zeros_like(v), where=norm[:, None] > 1e-12)
    # At exactly no rotation or a whole turn the axis is undefined: take the one before it, so a
    # sample that lands on a whole turn keeps its turns (2π·axis, not 0).
    known = norm > 1e-12
    if not np.all(known) and np.any(known):
        index = np.where(known, np.arange(len(q)), 0)
        np.maximum.accumulate(index, out=index)
        first = int(np.argmax(known))
        index[:first] = first  # before any axis is known: the first one
        axis = axis[index]
    # The axis of a rotation by a whole turn is undefined, and −axis with −angle is the same
    # vector: flip wherever the axis reverses, then unwrap the signed angle.
    if len(q) > 1:
        flips = np.einsum("ij,ij->i", axis[1:], axis[:-1]) < 0
        signs = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
        axis, angle = axis * signs[:, None], angle * signs
    return np.unwrap(angle, period=2.0 * np.pi)[:, None] * axis


def nearest_turn(vector: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) [rad] of the same rotation as ``vector`` that is closest to ``reference``.

    Rotation vectors r and r + 2πk·r̂ are one rotation; a goal is reached the way round (and
    as many turns) that the demonstration went.
    """
    vector, reference = np.asarray(vector, dtype=float), np.asarray(reference, dtype=float)
    norm = float(np.linalg.norm(vector))
    if norm > 1e-12:
        axis = vector / norm
    elif np.linalg.norm(reference) > 1e-12:
        axis = reference / np.linalg.norm(reference)
    else:
        return vector.copy()
    turns = round((float(reference @ axis) - norm) / (2.0 * np.pi))
    return (norm + 2.0 * np.pi * turns) * axis
