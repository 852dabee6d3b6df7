"""Ude's orientation DMP: the on-sphere RK4 against an independent integrator, and its order."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.motion import quaternions as quat
from kinteach_gui.motion import ude_orientation as ude
from kinteach_gui.motion.cartesian_dmp import CartesianDMP

T = np.linspace(0.0, 4.0, 1000)
S = T / 4.0
BLEND = 10 * S**3 - 15 * S**4 + 6 * S**5


def turning_poses() -> np.ndarray:
    """A demonstration whose axis of rotation keeps changing (about x, y and z at once)."""
    p = np.column_stack([0.3 * BLEND, 0.1 * np.sin(2 * np.pi * BLEND), 0.2 + 0.05 * np.sin(np.pi * BLEND)])
    r = np.column_stack([0.8 * np.sin(np.pi * BLEND), 1.2 * BLEND, 0.6 * np.sin(2 * np.pi * BLEND)])
    return np.column_stack([p, quat.exp(r / 2)])


def turned_goal(poses: np.ndarray, degrees: float) -> np.ndarray:
    goal = poses[-1].copy()
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    angle = np.radians(degrees)
    goal[3:] = quat.multiply(np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis], goal[3:])
    return goal


def embedded_rk4(dmp: CartesianDMP, duration: float, steps: int) -> np.ndarray:
    """Oracle: classical RK4 on (q ∈ ℝ⁴, η) with q̇ = ½ (0, η/τ) ∗ q, renormalised, numpy only.

    A different method from the product's (no rotation vectors, no dexp⁻¹, no Hermite samples).
    Returns the orientation (4,) at ``duration`` [s].
    """
    tau, k, d, alpha = dmp.dmp.tau, dmp.dmp.k, dmp.dmp.d, dmp.dmp.alpha_x
    goal = quat.normalise(dmp.goal_pose[3:])
    h = duration / steps

    def forcing(t: float) -> np.ndarray:
        return dmp._ude_forcing(np.array([np.exp(-alpha * t / tau)]))[0]

    def rates(q: np.ndarray, eta: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        error = 2.0 * quat.log(quat.multiply(goal, quat.conjugate(quat.normalise(q))))
        return 0.5 * quat.multiply(np.r_[0.0, eta / tau], q), (k * error - d * eta + k * forcing(t)) / tau

    q, eta = dmp.q_start.copy(), np.zeros(3)
    for i in range(steps):
        t = i * h
        a_q, a_e = rates(q, eta, t)
        b_q, b_e = rates(q + 0.5 * h * a_q, eta + 0.5 * h * a_e, t + 0.5 * h)
        c_q, c_e = rates(q + 0.5 * h * b_q, eta + 0.5 * h * b_e, t + 0.5 * h)
        d_q, d_e = rates(q + h * c_q, eta + h * c_e, t + h)
        q = quat.normalise(q + h / 6 * (a_q + 2 * b_q + 2 * c_q + d_q))
        eta = eta + h / 6 * (a_e + 2 * b_e + 2 * c_e + d_e)
    return q


@pytest.mark.parametrize("degrees", [0.0, 150.0])
def test_the_plan_agrees_with_an_independent_integrator(degrees: float) -> None:
    poses = turning_poses()
    dmp = CartesianDMP(orientation="ude").imitate(T, poses).configure(goal=turned_goal(poses, degrees))
    for fraction in (0.5, 1.0):  # inside the forced part, and at τ where the forcing stops
        duration = fraction * dmp.dmp.tau
        _, plan, _ = dmp.open_loop(dt=duration / 1000, duration=duration)
        oracle = embedded_rk4(dmp, duration, 2000)
        assert quat.angle_between(plan[-1:, 3:], oracle[None])[0] < 1e-6


def test_the_integrator_is_fourth_order_and_samples_do_not_depend_on_the_step(monkeypatch: pytest.MonkeyPatch) -> None:
    poses = turning_poses()
    dmp = CartesianDMP(orientation="ude").imitate(T, poses).configure(goal=turned_goal(poses, 150.0))
    duration = 2.0 * dmp.dmp.tau  # across τ, where the forcing stops

    def plan(nodes: int, dt: float) -> np.ndarray:
        monkeypatch.setattr(ude, "STEPS_PER_TAU", nodes)
        times, out, _ = dmp.open_loop(dt=dt, duration=duration)
        return out[:, 3:]

    reference = plan(8000, 0.008)
    coarse, fine = (quat.angle_between(plan(n, 0.008), reference).max() for n in (200, 400))
    assert coarse < 1e-6
    assert coarse / fine > 10.0  # 16 for order 4; a first-order slip (e.g. a node missing at τ) gives 2
    # Samples between nodes (Hermite in the rotation vector) match the nodes' accuracy.
    every_ms = plan(200, 0.001)
    assert quat.angle_between(every_ms[::8], plan(200, 0.008)).max() < 1e-8


def test_the_rotation_to_go_keeps_its_turn_past_half_a_turn() -> None:
    """A demonstration turning 270° about z: the goal is reached the way (and turns) it went."""
    angle = np.radians(270) * BLEND
    poses = np.column_stack([0.1 * BLEND, np.zeros_like(BLEND), np.full_like(BLEND, 0.3), np.cos(angle / 2),
                             np.zeros_like(BLEND), np.zeros_like(BLEND), np.sin(angle / 2)])
    dmp = CartesianDMP(orientation="ude").imitate(T, poses)
    _, out, _ = dmp.open_loop(dt=0.004)
    about_z = np.degrees(2 * np.unwrap(np.arctan2(out[:, 6], out[:, 3])))
    assert about_z[-1] == pytest.approx(270.0, abs=0.6)
    assert np.all(np.diff(about_z) > -0.05)  # it turned forward all along, never back the short way


def test_stepping_on_long_after_tau_holds_the_goal() -> None:
    """The phase underflows to 0 some 160 τ on; `step` used to divide by it."""
    poses = turning_poses()
    dmp = CartesianDMP(orientation="ude").imitate(T, poses).configure(tau=0.01)
    for _ in range(600):  # 240 τ
        pose, _ = dmp.step(0.004)
    assert dmp.dmp.phase == 0.0
    assert quat.angle_between(pose[None, 3:], dmp.goal_pose[None, 3:])[0] < 1e-6
