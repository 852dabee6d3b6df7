"""The ROS DMP formulation (sniekum/dmp 0.4–0.5, Fourier basis), so the thesis's motions replay as planned.

Per dimension, with phase s = exp(−ln(100) t/τ) and f(u) = Σᵢ wᵢ cos(π i u), i = 0..order:

    τ v̇ = K (g − x) − D v − K (g − x₀) s + K f(t/τ) s,      τ ẋ = v

Learning follows the original: velocities and accelerations of the demonstration by backward
differences (zero at the first sample), targets divided by the phase, least squares through
the SVD pseudo-inverse of the normal matrix with singular values under 1e-10 dropped.
Planning follows the original's explicit Euler scheme exactly: ``integrate_iter`` sub-steps
per output step, the forcing term held at the output step's start time (and zero from t = τ
on), the position advanced with the velocity before the update; the first plan point is one
step after the start, and planning goes on for at least τ, then until every dimension is
within ``goal_thresh`` of the goal (at most 1000 s). All steps are evaluated at once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion.base import Primitive, positive
from kinteach_gui.motion.demonstration import uniform_demo
from kinteach_gui.motion.linear import affine_scan

ALPHA = -math.log(0.01)
MAX_PLAN_SECONDS = 1000.0
PINV_CUTOFF = 1e-10


class RosDMP(Primitive):
    """A ROS-DMP over ``n_dims`` dimensions.

    Parameters
    ----------
    n_dims : int
    n_bases : int
        Order of the Fourier series; ``n_bases + 1`` weights per dimension (default 50 → 51).
    k, d : float or (n_dims,) array
        Gains K and D (the thesis used 100 and 20).
    integrate_iter : int
        Euler sub-steps per plan step (default 1).
    goal_thresh : (n_dims,) array, optional
        After τ, keep planning until within this of the goal (entries ≤ 0 are ignored).

    Attributes
    ----------
    weights_ : (n_dims, n_bases + 1) array
    start_, goal_ : (n_dims,) arrays
    tau_ : float [s]
    period_ : float [s]
    """

    formulation = "rosdmp"

    def __init__(self, n_dims: int, n_bases: int = 50, k: float | np.ndarray = 100.0, d: float | np.ndarray = 20.0,
                 integrate_iter: int = 1, goal_thresh: np.ndarray | None = None) -> None:
        if isinstance(n_dims, bool) or not isinstance(n_dims, int) or n_dims < 1:
            raise InputError(f"n_dims must be a positive whole number, got {n_dims!r}")
        if isinstance(n_bases, bool) or not isinstance(n_bases, int) or n_bases < 1:
            raise InputError(f"the Fourier order (number of bases) must be at least 1, got {n_bases!r}")
        if isinstance(integrate_iter, bool) or not isinstance(integrate_iter, int) or integrate_iter < 1:
            raise InputError(f"integrate_iter must be a whole number ≥ 1, got {integrate_iter!r}")
        self.n_dims, self.n_bases, self.integrate_iter = n_dims, n_bases, integrate_iter
        self.k = self._gains("K", k)
        self.d = self._gains("D", d)
        self.goal_thresh = None if goal_thresh is None else np.asarray(goal_thresh, dtype=float).reshape(n_dims)
        self.weights_: np.ndarray | None = None
        self.notes_: list[str] = []

    def _gains(self, name: str, value) -> np.ndarray:
        gains = np.broadcast_to(np.asarray(value, dtype=float), (self.n_dims,)).copy()
        if not np.all(np.isfinite(gains)) or np.any(gains <= 0):
            raise InputError(f"{name} must be positive numbers, got {np.asarray(value).tolist()}")
        return gains

    def _features(self, u: np.ndarray) -> np.ndarray:
        return np.cos(np.pi * np.outer(u, np.arange(self.n_bases + 1)))

    def imitate(self, times: np.ndarray, values: np.ndarray) -> RosDMP:
        """Learn from times (N,) [s] and values (N, n_dims), as the ROS DMP server's LearnDMPFromDemo."""
        t, x, period, note = uniform_demo(times, values)
        if x.shape[1] != self.n_dims:
            raise InputError(f"the demonstration has {x.shape[1]} dimensions; this DMP has {self.n_dims}")
        tau = float(t[-1])
        dt = np.diff(t)[:, None]
        v = np.vstack([np.zeros(self.n_dims), np.diff(x, axis=0) / dt])
        vdot = np.vstack([np.zeros(self.n_dims), np.diff(v, axis=0) / dt])
        x0, goal = x[0], x[-1]
        phase = np.exp(-ALPHA * t / tau)[:, None]
        targets = ((tau * tau * vdot + self.d * tau * v) / self.k - (goal - x) + (goal - x0) * phase) / phase
        design = self._features(t / tau)
        u, s, vt = np.linalg.svd(design.T @ design)
        inverse = (vt.T * np.where(s > PINV_CUTOFF, 1.0 / np.where(s > PINV_CUTOFF, s, 1.0), 0.0)) @ u.T
        self.weights_ = (inverse @ design.T @ targets).T
        self.start_, self.goal_, self.tau_, self.period_ = x0.copy(), goal.copy(), tau, period
        self.notes_ = [note] if note else []
        self.configure()
        return self

    def configure(self, start=None, goal=None, tau: float | None = None, start_velocity=None) -> RosDMP:
        """Start, goal (n_dims,), τ [s] and the starting ẋ (the original passes it on as v) of the next plan."""
        self._require()
        self.start = self._vector("start", self.start_ if start is None else start)
        self.goal = self._vector("goal", self.goal_ if goal is None else goal)
        self.tau = self.tau_ if tau is None else positive("tau", tau)
        self.start_velocity = np.zeros(self.n_dims) if start_velocity is None else self._vector("start_velocity", start_velocity)
        return self

    def _plan(self, dt: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` plan steps: their end times (steps,) and positions (steps, n_dims)."""
        weights = self._require()
        sub = dt / self.integrate_iter
        starts = np.concatenate([[0.0], np.cumsum(np.full(steps - 1, dt))])  # accumulated like the original
        u = starts / self.tau
        forcing = self._features(u) @ weights.T  # (steps, n_dims) before the phase factor
        forcing[u >= 1.0] = 0.0
        sub_times = (starts[:, None] + sub * np.arange(self.integrate_iter)).reshape(-1)
        phase = np.exp(-(ALPHA / self.tau) * sub_times)
        held = np.repeat(forcing, self.integrate_iter, axis=0) * phase[:, None]
        ratio = sub / self.tau
        drive = ratio * self.k * ((self.goal - (self.goal - self.start) * phase[:, None]) + held)  # (n_sub, n_dims)
        matrix = np.zeros((self.n_dims, 2, 2))
        matrix[:, 0, 0] = 1.0
        matrix[:, 0, 1] = ratio
        matrix[:, 1, 0] = -self.k * ratio
        matrix[:, 1, 1] = 1.0 - self.d * ratio
        offsets = (np.zeros((self.n_dims, len(sub_times))), drive.T)
        x, _ = affine_scan(matrix, offsets, np.column_stack([self.start, self.start_velocity]))
        positions = x[:, self.integrate_iter::self.integrate_iter].T
        return starts + dt, positions

    def open_loop(self, dt: float = 0.008) -> tuple[np.ndarray, np.ndarray]:
        """Plan as the ROS DMP server's GetDMPPlan: times (N,) [s], the first one step after the start, and positions (N, n_dims)."""
        dt = positive("dt", dt)
        accumulated = np.cumsum(np.full(int(self.tau / dt) + 3, dt))
        steps = int(np.argmax(accumulated >= self.tau)) + 1
        times, positions = self._plan(dt, steps)
        if self.goal_thresh is None or not np.any(self.goal_thresh > 0):
            return times, positions
        checked = self.goal_thresh > 0
        horizon = steps
        while True:
            close = np.all(np.abs(positions[:, checked] - self.goal[checked]) <= self.goal_thresh[checked], axis=1)
            done = np.nonzero(close[steps - 1:])[0]
            if len(done):
                end = steps + int(done[0])
                return times[:end], positions[:end]
            if times[-1] >= MAX_PLAN_SECONDS:
                return times, positions
            horizon = min(horizon * 2, int(MAX_PLAN_SECONDS / dt) + 1)
            times, positions = self._plan(dt, horizon)

    def get_params(self) -> dict[str, Any]:
        return {"formulation": self.formulation, "weights": self._require().copy(), "start": self.start_.copy(),
                "goal": self.goal_.copy(), "duration": self.tau_,
                "parameters": {"K": self.k.tolist(), "D": self.d.tolist(), "n_bases": self.n_bases + 1, "basis": "fourier",
                               "integrate_iter": self.integrate_iter, "dt": self.period_}}

    @classmethod
    def from_params(cls, weights, start, goal, duration: float, parameters: dict[str, Any]) -> RosDMP:
        """Rebuild from a motion file (``n_bases`` there counts the weights, order + 1)."""
        weights = np.asarray(weights, dtype=float)
        if weights.ndim != 2 or weights.shape[1] < 2:
            raise InputError(f"ROS-DMP weights must be (n_dims, order + 1) with order ≥ 1, got shape {weights.shape}")
        try:
            dmp = cls(weights.shape[0], n_bases=weights.shape[1] - 1, k=parameters["K"], d=parameters["D"],
                      integrate_iter=int(parameters.get("integrate_iter", 1)))
        except KeyError as exc:
            raise InputError(f"ROS-DMP parameters lack {exc}; expected K and D") from None
        return dmp._restore(weights, start, goal, duration, parameters)
