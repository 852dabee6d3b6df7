"""Exact, vectorised integration of the linear systems inside DMPs.

A DMP's transformation system is linear with constant coefficients, driven by a forcing
term that depends only on time (through the phase). Stepping it is an affine recursion
``s[k+1] = M s[k] + c[k]``; `affine_scan` evaluates all N steps with O(log N) short loops
of vector operations instead of a Python loop over N samples.
"""

from __future__ import annotations

import numpy as np

BLOCK = 16


def affine_scan(matrix: np.ndarray, offsets: tuple[np.ndarray, np.ndarray], initial: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All states of ``s[k+1] = M s[k] + c[k]`` for 2-state systems, M constant per system.

    Blocked, recursive scan: the steps are cut into blocks of `BLOCK`; all blocks are stepped
    from a zero state at once, the blocks' end states form the same kind of recursion (with
    M^BLOCK), solved recursively, and each block's true start state is propagated into it
    with powers of M. Equal to the sequential recursion up to rounding (~1e-12 relative).

    Parameters
    ----------
    matrix : (d, 2, 2) array
    offsets : pair of (d, N) arrays
        The two components of every step's input c[k].
    initial : (d, 2) array

    Returns
    -------
    first, second : (d, N + 1) arrays
        The two state components; column 0 is ``initial``.
    """
    matrix = np.asarray(matrix, dtype=float)
    initial = np.asarray(initial, dtype=float)
    c0, c1 = offsets
    d, n = c0.shape
    m00, m01 = matrix[:, 0, 0, None], matrix[:, 0, 1, None]
    m10, m11 = matrix[:, 1, 0, None], matrix[:, 1, 1, None]
    first = np.empty((d, n + 1))
    second = np.empty((d, n + 1))
    first[:, 0], second[:, 0] = initial[:, 0], initial[:, 1]
    if n <= BLOCK:
        s0, s1 = initial[:, 0], initial[:, 1]
        for k in range(n):
            s0, s1 = (m00[:, 0] * s0 + m01[:, 0] * s1 + c0[:, k], m10[:, 0] * s0 + m11[:, 0] * s1 + c1[:, k])
            first[:, k + 1], second[:, k + 1] = s0, s1
        return first, second
    blocks = -(-n // BLOCK)
    local0 = np.zeros((BLOCK, d, blocks))  # step in block, system, block
    local1 = np.zeros((BLOCK, d, blocks))
    p0 = np.zeros((d, blocks * BLOCK))
    p1 = np.zeros((d, blocks * BLOCK))
    p0[:, :n], p1[:, :n] = c0, c1
    in0 = p0.reshape(d, blocks, BLOCK).transpose(2, 0, 1)
    in1 = p1.reshape(d, blocks, BLOCK).transpose(2, 0, 1)
    s0 = np.zeros((d, blocks))
    s1 = np.zeros((d, blocks))
    for j in range(BLOCK):
        s0, s1 = m00 * s0 + m01 * s1 + in0[j], m10 * s0 + m11 * s1 + in1[j]
        local0[j], local1[j] = s0, s1
    powers = np.empty((BLOCK, d, 2, 2))  # M^1 .. M^BLOCK
    powers[0] = matrix
    for j in range(1, BLOCK):
        powers[j] = powers[j - 1] @ matrix
    ends0, ends1 = affine_scan(powers[-1], (local0[-1], local1[-1]), initial)  # block start states
    st0, st1 = ends0[:, :-1], ends1[:, :-1]  # (d, blocks)
    q00, q01 = powers[:, :, 0, 0, None], powers[:, :, 0, 1, None]
    q10, q11 = powers[:, :, 1, 0, None], powers[:, :, 1, 1, None]
    local0 += q00 * st0 + q01 * st1
    local1 += q10 * st0 + q11 * st1
    first[:, 1:] = local0.transpose(1, 2, 0).reshape(d, blocks * BLOCK)[:, :n]
    second[:, 1:] = local1.transpose(1, 2, 0).reshape(d, blocks * BLOCK)[:, :n]
    return first, second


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
