"""Exact, vectorised integration of the linear systems inside DMPs.

A DMP's transformation system is linear with constant coefficients, driven by a forcing
term that depends only on time (through the phase). Stepping it is an affine recursion
``s[k+1] = M s[k] + c[k]``; `affine_scan` evaluates all N steps with O(log N) short loops
of vector operations instead of a Python loop over N samples.
"""

from __future__ import annotations

import numpy as np

BLOCK = 16


def affine_scan(matrix: np.ndarray, offsets: np.ndarray, initial: np.ndarray) -> np.ndarray:
    """All states of ``s[k+1] = M s[k] + c[k]`` for 2-state systems, M constant per system.

    Blocked, recursive scan: the steps are cut into blocks of `BLOCK`; all blocks are stepped
    from a zero state at once, the blocks' end states form the same kind of recursion (with
    M^BLOCK), solved recursively, and each block's true start state is propagated into it
    with powers of M. Equal to the sequential recursion up to rounding (~1e-12 relative).

    Parameters
    ----------
    matrix : (d, 2, 2) array
    offsets : (d, N, 2) array
    initial : (d, 2) array

    Returns
    -------
    states : (d, N + 1, 2) array; ``states[:, 0] = initial``.
    """
    matrix = np.asarray(matrix, dtype=float)
    initial = np.asarray(initial, dtype=float)
    d, n, _ = offsets.shape
    m00, m01 = matrix[:, 0, 0, None], matrix[:, 0, 1, None]
    m10, m11 = matrix[:, 1, 0, None], matrix[:, 1, 1, None]
    out = np.empty((d, n + 1, 2))
    out[:, 0] = initial
    if n <= BLOCK:
        s0, s1 = initial[:, 0], initial[:, 1]
        for k in range(n):
            s0, s1 = (m00[:, 0] * s0 + m01[:, 0] * s1 + offsets[:, k, 0], m10[:, 0] * s0 + m11[:, 0] * s1 + offsets[:, k, 1])
            out[:, k + 1, 0], out[:, k + 1, 1] = s0, s1
        return out
    blocks = -(-n // BLOCK)
    padded = np.zeros((d, blocks * BLOCK, 2))
    padded[:, :n] = offsets
    c = np.ascontiguousarray(padded.reshape(d, blocks, BLOCK, 2).transpose(3, 2, 0, 1))  # (2, BLOCK, d, blocks)
    local = np.empty_like(c)
    s0 = np.zeros((d, blocks))
    s1 = np.zeros((d, blocks))
    for j in range(BLOCK):
        s0, s1 = m00 * s0 + m01 * s1 + c[0, j], m10 * s0 + m11 * s1 + c[1, j]
        local[0, j], local[1, j] = s0, s1
    powers = np.empty((d, BLOCK, 2, 2))  # M^1 .. M^BLOCK
    powers[:, 0] = matrix
    for j in range(1, BLOCK):
        powers[:, j] = powers[:, j - 1] @ matrix
    ends = affine_scan(powers[:, -1], np.stack([local[0, -1], local[1, -1]], axis=-1), initial)  # block start states
    st0, st1 = ends[:, :-1, 0], ends[:, :-1, 1]  # (d, blocks)
    p = powers.transpose(2, 3, 1, 0)[..., None]  # (2, 2, BLOCK, d, 1)
    local[0] += p[0, 0] * st0 + p[0, 1] * st1
    local[1] += p[1, 0] * st0 + p[1, 1] * st1
    out[:, 1:] = local.transpose(2, 3, 1, 0).reshape(d, blocks * BLOCK, 2)[:, :n]
    return out


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential of small square matrices (..., m, m): scaling and squaring with a Taylor series."""
    a = np.asarray(a, dtype=float)
    norm = float(np.max(np.sum(np.abs(a), axis=-1)))
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = a / (2.0**squarings)
    result = np.broadcast_to(np.eye(a.shape[-1]), a.shape).copy()
    term = result.copy()
    for k in range(1, 20):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def second_order_step(k: np.ndarray, d: np.ndarray, tau: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of ``τ ż = -K y - D z + u(t)``, ``τ ẏ = z`` with u linear over each step.

    Parameters
    ----------
    k, d : (n_dims,) arrays
        Stiffness K and damping D.
    tau, dt : float
        Time scale and step [s].

    Returns
    -------
    phi : (n_dims, 2, 2)
    gamma0, gamma1 : (n_dims, 2)
        ``s[k+1] = Φ s[k] + Γ0 u[k] + Γ1 (u[k+1] - u[k])`` with s = (y, z).
    """
    n = len(k)
    big = np.zeros((n, 4, 4))
    big[:, 0, 1] = 1.0 / tau
    big[:, 1, 0] = -np.asarray(k) / tau
    big[:, 1, 1] = -np.asarray(d) / tau
    big[:, 1, 2] = 1.0 / tau
    big[:, 2, 3] = 1.0 / dt
    e = expm(big * dt)
    return e[:, :2, :2], e[:, :2, 2], e[:, :2, 3]
