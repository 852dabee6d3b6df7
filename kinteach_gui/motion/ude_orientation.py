"""Ude et al.'s orientation DMP (2014), integrated on the unit sphere.

    τ η̇ = K · 2 log(g ∗ q̄) − D η + K f(x),        τ q̇ = ½ η ∗ q

η = τ ω, ω the world angular velocity [rad/s]. The system is nonlinear in the orientation, so it
is integrated step by step: a Runge–Kutta–Munthe-Kaas scheme of order 4 (RK4 in the rotation
vector r of q = exp(r/2) ∗ qₙ, with dexp⁻¹ truncated after the r² term, which keeps order 4)
on nodes ``STEPS_PER_TAU`` per τ, written on Python floats (a 4-vector in numpy costs more in call
overhead than in arithmetic). Samples between nodes come from a cubic Hermite curve in r, whose
end slopes are the angular velocities at the nodes (error O(h⁴)), evaluated for all samples at
once. The result does not depend on the sampling step, and `CartesianDMP.step` uses the same
integrator, so stepping and planning agree.

Quaternions are (w, x, y, z).
"""

from __future__ import annotations

import math

import numpy as np

from kinteach_gui.motion import quaternions as quat

#: Integration nodes per τ at least; more for stiff gains (20 √K: ωₙ h = 0.05, ωₙ = √K / τ) and
#: narrow bases (4 per basis). Error against an independent integrator: test_ude_orientation.py.
STEPS_PER_TAU = 200


def nodes_per_tau(k: float, n_bases: int) -> int:
    """Integration nodes per τ for stiffness ``k`` and ``n_bases`` basis functions."""
    return max(STEPS_PER_TAU, math.ceil(20.0 * math.sqrt(k)), 4 * n_bases)


_HALF_TURN_SQ = (0.5 * math.pi) ** 2


def _rotate(rx: float, ry: float, rz: float, w: float, x: float, y: float, z: float):
    """exp(r/2) ∗ q for a rotation vector r [rad]."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        cw, s = 1.0, 0.5
    else:
        cw, s = math.cos(0.5 * angle), math.sin(0.5 * angle) / angle
    cx, cy, cz = s * rx, s * ry, s * rz
    return (cw * w - cx * x - cy * y - cz * z, cw * x + cx * w + cy * z - cz * y,
            cw * y - cx * z + cy * w + cz * x, cw * z + cx * y - cy * x + cz * w)


def _to_goal(gw: float, gx: float, gy: float, gz: float, w: float, x: float, y: float, z: float,
             ex: float, ey: float, ez: float):
    """The rotation vector [rad] taking q to the goal, the turn closest to e (continuity)."""
    rw = gw * w + gx * x + gy * y + gz * z  # goal ∗ q̄
    rx = -gw * x + gx * w - gy * z + gz * y
    ry = -gw * y + gx * z + gy * w - gz * x
    rz = -gw * z - gx * y + gy * x + gz * w
    if rw < 0.0:
        rw, rx, ry, rz = -rw, -rx, -ry, -rz
    norm = math.sqrt(rx * rx + ry * ry + rz * rz)
    angle = 2.0 * math.atan2(norm, rw)
    if ex * ex + ey * ey + ez * ez < _HALF_TURN_SQ:
        if norm < 1e-12:
            return 2.0 * rx, 2.0 * ry, 2.0 * rz
        scale = angle / norm
        return rx * scale, ry * scale, rz * scale
    # As quaternions.nearest_turn: the same rotation, as many turns as e has.
    if norm >= 1e-12:
        ax, ay, az = rx / norm, ry / norm, rz / norm
    else:
        length = math.sqrt(ex * ex + ey * ey + ez * ez)
        ax, ay, az = ex / length, ey / length, ez / length
    length = angle + 2.0 * math.pi * round((ex * ax + ey * ay + ez * az - angle) / (2.0 * math.pi))
    return length * ax, length * ay, length * az


def _dexp_inv(rx: float, ry: float, rz: float, wx: float, wy: float, wz: float):
    """ṙ for q = exp(r/2) ∗ q₀ turning at world angular velocity w: w − ½ r×w + (1/12) r×(r×w)."""
    cx, cy, cz = ry * wz - rz * wy, rz * wx - rx * wz, rx * wy - ry * wx
    return (wx - 0.5 * cx + (ry * cz - rz * cy) / 12.0, wy - 0.5 * cy + (rz * cx - rx * cz) / 12.0,
            wz - 0.5 * cz + (rx * cy - ry * cx) / 12.0)


def integrate(q, eta, error, goal, forcing: np.ndarray, h: float, tau: float, k: float, d: float):
    """Integrate over ``len(forcing) // 2`` steps of ``h`` [s].

    Parameters
    ----------
    q : (4,) orientation at the start; eta : (3,) η = τω [rad]; error : (3,) [rad] the rotation
        still to go at the start, which picks the turn of the goal (continuity past half a turn).
    goal : (4,) goal orientation.
    forcing : (2 n + 1, 3) the forcing term f at times 0, h/2, h, …, n h.
    h : step [s]; tau : τ [s]; k, d : stiffness and damping.

    Returns
    -------
    q : (n + 1, 4), eta : (n + 1, 3) at the nodes, and the rotation to go (3,) at the end.
    """
    n = (len(forcing) - 1) // 2
    f = forcing.tolist()
    gw, gx, gy, gz = (float(v) for v in goal)
    w, x, y, z = (float(v) for v in q)
    nx, ny, nz = (float(v) for v in eta)
    ex, ey, ez = (float(v) for v in error)
    kt, dt, it, half, sixth = k / tau, d / tau, 1.0 / tau, 0.5 * h, h / 6.0
    qs, etas = [(w, x, y, z)], [(nx, ny, nz)]

    def stage(step, rx, ry, rz, ax, ay, az, fx, fy, fz):
        """(ṙ, η̇) at r = step·ṙ_prev, η = ηₙ + step·η̇_prev from the node (w, x, y, z), (nx, ny, nz)."""
        sx, sy, sz = step * rx, step * ry, step * rz
        mx, my, mz = nx + step * ax, ny + step * ay, nz + step * az
        ux, uy, uz = _to_goal(gw, gx, gy, gz, *_rotate(sx, sy, sz, w, x, y, z), ex, ey, ez)
        return (*_dexp_inv(sx, sy, sz, mx * it, my * it, mz * it),
                kt * (ux + fx) - dt * mx, kt * (uy + fy) - dt * my, kt * (uz + fz) - dt * mz)

    for i in range(n):
        (fax, fay, faz), (fbx, fby, fbz), (fcx, fcy, fcz) = f[2 * i], f[2 * i + 1], f[2 * i + 2]
        # Stage derivatives in (r, η): ṙ = dexp⁻¹_r(η/τ), η̇ = (K e − D η + K f)/τ; r = 0 at the node.
        e1x, e1y, e1z = _to_goal(gw, gx, gy, gz, w, x, y, z, ex, ey, ez)
        r1x, r1y, r1z = nx * it, ny * it, nz * it
        a1x, a1y, a1z = kt * (e1x + fax) - dt * nx, kt * (e1y + fay) - dt * ny, kt * (e1z + faz) - dt * nz

        r2x, r2y, r2z, a2x, a2y, a2z = stage(half, r1x, r1y, r1z, a1x, a1y, a1z, fbx, fby, fbz)
        r3x, r3y, r3z, a3x, a3y, a3z = stage(half, r2x, r2y, r2z, a2x, a2y, a2z, fbx, fby, fbz)
        r4x, r4y, r4z, a4x, a4y, a4z = stage(h, r3x, r3y, r3z, a3x, a3y, a3z, fcx, fcy, fcz)

        w, x, y, z = _rotate(sixth * (r1x + 2.0 * (r2x + r3x) + r4x), sixth * (r1y + 2.0 * (r2y + r3y) + r4y),
                             sixth * (r1z + 2.0 * (r2z + r3z) + r4z), w, x, y, z)
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        nx += sixth * (a1x + 2.0 * (a2x + a3x) + a4x)
        ny += sixth * (a1y + 2.0 * (a2y + a3y) + a4y)
        nz += sixth * (a1z + 2.0 * (a2z + a3z) + a4z)
        ex, ey, ez = _to_goal(gw, gx, gy, gz, w, x, y, z, ex, ey, ez)
        qs.append((w, x, y, z))
        etas.append((nx, ny, nz))
    return np.array(qs), np.array(etas), np.array([ex, ey, ez])


def dense(times: np.ndarray, nodes: np.ndarray, q: np.ndarray, eta: np.ndarray, tau: float) -> np.ndarray:
    """Orientations (M, 4) at ``times`` (M,) [s] between the nodes at ``nodes`` (n+1,) [s].

    q : (n + 1, 4), eta : (n + 1, 3) at the nodes, as `integrate` returns them.
    """
    times = np.asarray(times, dtype=float)
    if len(nodes) == 1:
        return np.repeat(q, len(times), axis=0)
    index = np.clip(np.searchsorted(nodes, times, side="right") - 1, 0, len(nodes) - 2)
    h = (nodes[index + 1] - nodes[index])[:, None]
    s = np.clip((times[:, None] - nodes[index, None]) / h, 0.0, 1.0)
    q0 = q[index]
    # The step from node to node as a rotation vector r₁, and the slopes of r(t) at both ends.
    r1 = 2.0 * quat.log(quat.multiply(q[index + 1], quat.conjugate(q0)))
    w0, w1 = eta[index] / tau, eta[index + 1] / tau
    cross = np.cross(r1, w1)
    m1 = w1 - 0.5 * cross + np.cross(r1, cross) / 12.0
    s2, s3 = s * s, s * s * s
    r = (3.0 * s2 - 2.0 * s3) * r1 + h * ((s3 - 2.0 * s2 + s) * w0 + (s3 - s2) * m1)
    return quat.multiply(quat.exp(0.5 * r), q0)
