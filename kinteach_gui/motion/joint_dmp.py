"""Joint-space DMP (Ijspeert et al. 2013; the Pastor et al. 2009 form), any number of dimensions.

    τ ẋ = −α_x x                                         canonical system (phase, 1 → 0)
    τ ż = K (g − y) − D z − K (g − y₀) x + K S f(x)      transformation system
    τ ẏ = z
    f(x) = Σᵢ ψᵢ(x) wᵢ / Σᵢ ψᵢ(x) · x,   ψᵢ(x) = exp(−hᵢ (x − cᵢ)²)

Basis centres cᵢ are spaced evenly in time over the demonstration; widths follow from their
spacing. Weights are fitted by regularised least squares. ``S`` is the identity here; the
Cartesian DMP sets it for spatial scaling. Open-loop plans integrate the transformation
system exactly (first-order hold on the drive), all samples at once. Extra dimensions (a
contact-force channel, say) are learned alongside the joints like any other.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion.base import Primitive, constrained_ridge_weights, positive, ridge_weights
from kinteach_gui.motion.demonstration import uniform_demo
from kinteach_gui.motion.linear import affine_scan, second_order_step

ALPHA_X = math.log(100.0)  # the phase reaches 0.01 at t = τ
#: A dimension ends at rest when its mean speed over the demonstration's last `END_WINDOW` is under
#: this fraction of its peak speed: sensor noise on the thesis's bags is 0.2–1 %; a simulated
#: demonstration trimmed 2 mrad before its rest point, up to 10 %; a recording stopped mid-motion, 50 %.
END_REST_SPEED = 0.15
END_WINDOW = 0.02
NOISE_SPEED = 0.01
END_CHUNK = 8192  # steps integrated at once for the end conditions
#: Where the fit held at rest reproduces a dimension this many times worse than the free fit, the free one stays.
HELD_WORSE = 1.5
HELD_COST = 1e-3


def phase_rate(tracking_error: np.ndarray | None, error_limit: np.ndarray | None) -> float:
    """Seed 003's progression rate 1 − min(1, maxⱼ |eⱼ| / e_max,ⱼ); 1 without an error."""
    if tracking_error is None:
        return 1.0
    if error_limit is None:
        raise InputError("a tracking error needs its error limit (e_max per dimension)")
    e = np.abs(np.asarray(tracking_error, dtype=float))
    limit = np.asarray(error_limit, dtype=float)
    if np.any(limit <= 0) or not np.all(np.isfinite(e)):
        raise InputError("error limits must be positive and tracking errors finite")
    return 1.0 - min(1.0, float(np.max(e / limit)))


class JointDMP(Primitive):
    """A DMP over ``n_dims`` dimensions sharing one phase.

    Parameters
    ----------
    n_dims : int
    n_bases : int
        Gaussian basis functions per dimension (default 50, the thesis's value).
    k : float
        Stiffness K (default 100).
    d : float, optional
        Damping D; default 2√K (critically damped).
    alpha_x : float
        Canonical decay (default ln 100: the phase is 0.01 at t = τ).
    width : float
        Basis overlap: hᵢ = 1 / (width · Δcᵢ)², Δcᵢ the spacing of the centres.
    regularization : float
        Ridge term λ of the least-squares fit.
    end_at_rest : bool
        In each dimension where the demonstration ends at rest (`resting_at_end`), fit the weights
        so that the replay is at the goal, at rest and with a continuous drive at t = τ (three
        linear conditions on the least squares; with fewer than 3 bases the fit stays free).
        A recorded demonstration ends with sensor noise (3–9 mrad/s on the thesis's bags): fit
        freely, the DMP is still moving at τ and its spring wanders a few mrad off the goal and
        back after it, so the time at which a plan settles jumps with the goal. False: the plain
        least-squares fit (Ijspeert et al.; dfki's movement_primitives).
    names : tuple of str, optional
        The dimensions' names, for notes (default "0", "1", …).

    Attributes
    ----------
    weights_ : (n_dims, n_bases) array
    start_, goal_ : (n_dims,) arrays
        The demonstration's first and last values.
    tau_ : float [s]
        Duration of the demonstration.
    period_ : float [s]
        Its sampling period (after resampling, if that was needed).
    notes_ : list of str
    """

    formulation = "joint"

    def __init__(self, n_dims: int, n_bases: int = 50, k: float = 100.0, d: float | None = None,
                 alpha_x: float = ALPHA_X, width: float = 1.0, regularization: float = 1e-8,
                 end_at_rest: bool = True, names: tuple[str, ...] | None = None) -> None:
        if isinstance(n_dims, bool) or not isinstance(n_dims, int) or n_dims < 1:
            raise InputError(f"n_dims must be a positive whole number, got {n_dims!r}")
        if isinstance(n_bases, bool) or not isinstance(n_bases, int) or n_bases < 1:
            raise InputError(f"the number of basis functions must be at least 1, got {n_bases!r}")
        self.n_dims = n_dims
        self.n_bases = n_bases
        self.k = positive("K", k)
        self.d = 2.0 * math.sqrt(self.k) if d is None else positive("D", d)
        self.alpha_x = positive("alpha_x", alpha_x)
        self.width = positive("width", width)
        if isinstance(regularization, bool) or not (math.isfinite(regularization) and regularization >= 0):
            raise InputError(f"regularization must be a number ≥ 0, got {regularization!r}")
        self.regularization = float(regularization)
        if not isinstance(end_at_rest, (bool, np.bool_)):
            raise InputError(f"end_at_rest must be true or false, got {end_at_rest!r}")
        self.end_at_rest = bool(end_at_rest)
        if names is not None and len(names) != n_dims:
            raise InputError(f"{len(names)} dimension names for {n_dims} dimensions")
        self.names = tuple(str(n) for n in names) if names is not None else tuple(str(j) for j in range(n_dims))
        self.weights_: np.ndarray | None = None
        self.notes_: list[str] = []
        self.scaling = np.eye(n_dims)
        centres = np.exp(-self.alpha_x * np.linspace(0.0, 1.0, n_bases))
        spacing = np.abs(np.diff(centres))
        spacing = np.append(spacing, spacing[-1]) if n_bases > 1 else np.ones(1)  # the last basis as wide as its neighbour
        self._centres = centres
        self._widths = 1.0 / (self.width * spacing) ** 2

    # -------------------------------------------------------------- bases
    def features(self, phase: np.ndarray) -> np.ndarray:
        """Normalised, phase-scaled basis activations (N, n_bases) at phases (N,)."""
        phase = np.asarray(phase, dtype=float)
        windows = self._windows(phase)
        if windows is None:
            psi = np.exp(-self._widths * (phase[:, None] - self._centres) ** 2)
        else:  # a decreasing phase: each basis only where it is above e^-36 of its peak
            psi = np.zeros((len(phase), self.n_bases))
            for i, (first, last) in enumerate(zip(*windows, strict=True)):
                psi[first:last, i] = np.exp(-self._widths[i] * np.square(phase[first:last] - self._centres[i]))
        total = psi.sum(axis=1)
        if np.any(total == 0.0):  # beyond every basis: use them all
            far = total == 0.0
            psi[far] = np.exp(-self._widths * (phase[far, None] - self._centres) ** 2)
            total[far] = psi[far].sum(axis=1)
        return psi * (phase / np.maximum(total, 1e-300))[:, None]

    def _windows(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Per basis, the sample range where it matters, for a decreasing phase; None otherwise."""
        if len(phase) < 4 * self.n_bases or np.any(np.diff(phase) > 0):
            return None
        reach = 6.0 / np.sqrt(self._widths)
        first = np.searchsorted(-phase, -(self._centres + reach), side="left")
        last = np.searchsorted(-phase, -(self._centres - reach), side="right")
        return first, last

    def forcing(self, phase: np.ndarray) -> np.ndarray:
        """f(x), (N, n_dims).

        For a decreasing phase (a plan), each basis is evaluated only over the samples where it
        is above e^-36 of its peak: exact to rounding and several times cheaper than all
        N × n_bases activations.
        """
        weights = self._require()
        phase = np.asarray(phase, dtype=float)
        windows = self._windows(phase)
        if windows is None:
            return self.features(phase) @ weights.T
        first, last = windows
        numerator = np.zeros((self.n_dims, len(phase)))
        denominator = np.zeros(len(phase))
        for i in range(self.n_bases):
            window = slice(first[i], last[i])
            psi = np.exp(-self._widths[i] * np.square(phase[window] - self._centres[i]))
            denominator[window] += psi
            numerator[:, window] += weights[:, i, None] * psi
        numerator = numerator.T
        uncovered = denominator == 0.0  # beyond every basis (planning past τ): use them all
        if np.any(uncovered):
            numerator[uncovered] = self.features(phase[uncovered]) @ weights.T / phase[uncovered, None]
            denominator[uncovered] = 1.0
        return numerator * (phase / denominator)[:, None]

    # ----------------------------------------------------------- learning
    def imitate(self, times: np.ndarray, values: np.ndarray) -> JointDMP:
        """Learn from one demonstration: times (N,) [s], values (N, n_dims)."""
        t, y, period, note = uniform_demo(times, values)
        if y.shape[1] != self.n_dims:
            raise InputError(f"the demonstration has {y.shape[1]} dimensions; this DMP has {self.n_dims}")
        tau = float(t[-1])
        yd = np.gradient(y, period, axis=0)
        ydd = np.gradient(yd, period, axis=0)
        start, goal = y[0], y[-1]
        phase = np.exp(-self.alpha_x * t / tau)
        target = (tau**2 * ydd + self.d * tau * yd) / self.k - (goal - y) + (goal - start) * phase[:, None]
        phi = self.features(phase)
        free = ridge_weights(phi, target, self.regularization)  # also says when the bases cannot be fitted
        self.weights_ = free
        self.start_, self.goal_, self.tau_, self.period_ = start.copy(), goal.copy(), tau, period
        self.notes_ = [note] if note else []
        held = self.end_at_rest and self.n_bases >= 3  # three conditions need three weights
        resting = self.resting_at_end(t, yd) if held else np.zeros(self.n_dims, dtype=bool)
        if np.any(resting):
            rows, values = self._end_conditions(start, goal, tau, period)
            weights = free.copy()
            weights[resting] = constrained_ridge_weights(phi, target[:, resting], self.regularization, rows,
                                                         values[:, resting])
            # Few bases cannot hold the end and follow the path too (polyscope, 20 bases: 7.3 mrad RMS
            # held against 1.9 free): where holding costs more than `HELD_WORSE` times the free fit's
            # error and `HELD_COST` of the largest dimension's range, the free fit stays.
            rms_free, rms_held = self._replay_rms(t, y, free), self._replay_rms(t, y, weights)
            costly = resting & (rms_held > HELD_WORSE * rms_free) & (rms_held - rms_free > HELD_COST * np.ptp(y, axis=0).max())
            weights[costly] = free[costly]
            self.weights_ = weights
            if np.any(costly):
                named = ", ".join(self.names[j] for j in np.flatnonzero(costly))
                self.notes_.append(f"holding the end at rest would make the reproduction of {named} over "
                                   f"{HELD_WORSE:g}× worse with {self.n_bases} basis functions: fitted freely there, it "
                                   "may still be moving at τ and settle after it (more bases hold it)")
        if self.end_at_rest and not held:
            self.notes_.append(f"{self.n_bases} basis functions cannot also hold the end at rest (that needs 3): "
                               "fitted freely, the motion may still be moving at τ and settle after it")
        elif self.end_at_rest and not np.all(resting):
            moving = ", ".join(self.names[j] for j in np.flatnonzero(~resting))
            self.notes_.append(f"the demonstration is still moving at its end in {moving} (over "
                               f"{END_REST_SPEED:.0%} of their peak speed): fitted freely there, they are still moving "
                               "at τ and settle after it")
        self.configure()
        return self

    def _replay_rms(self, t: np.ndarray, y: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """RMS (n_dims,) of the replay with ``weights`` against the demonstration y (N, n_dims) at times t (N,)."""
        self.weights_ = weights
        self.configure()
        times, replay = self.open_loop()
        return np.sqrt(np.mean((np.column_stack([np.interp(t, times, replay[:, j]) for j in range(self.n_dims)]) - y) ** 2,
                               axis=0))

    @staticmethod
    def resting_at_end(times: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """Which dimensions (n_dims,) bool the demonstration ends at rest in.

        times : (N,) [s] uniform; yd : (N, n_dims) its velocities. Mean speed over the last
        `END_WINDOW` of the duration (at least 5 samples) under `END_REST_SPEED` of its own peak, or
        under `NOISE_SPEED` of the fastest dimension's.
        """
        last = max(5, int(math.ceil(END_WINDOW * len(times))))
        speed = np.abs(yd)
        peak = speed.max(axis=0)
        end = speed[-last:].mean(axis=0)
        # A dimension that hardly moves (a constant one, with sensor noise) is at rest at the noise's speed
        # too: measured against the fastest dimension's peak.
        return (end <= END_REST_SPEED * peak) | (end <= NOISE_SPEED * peak.max())

    def _end_conditions(self, start: np.ndarray, goal: np.ndarray, tau: float, period: float) -> tuple[np.ndarray, np.ndarray]:
        """Linear conditions on the weights, rows (3, n_bases) and values (3, n_dims): at the end of
        the replay `open_loop` makes at ``period``, position = goal, velocity = 0, and at τ the forcing
        cancels the −K (g − y₀) x term (so the drive has no step when both stop).

        The replay is linear in the weights: each basis's contribution to the end state is the
        response of the transformation system to that basis alone, all integrated at once.
        """
        steps = max(1, int(round(tau / period)))
        n = self.n_bases + self.n_dims
        phi, gamma0, gamma1 = second_order_step(np.full(n, self.k), np.full(n, self.d), tau, period)
        hold = gamma0 - gamma1
        state = np.zeros((n, 2))
        state[self.n_bases:, 0] = start
        # A chunk of steps at a time, carrying the state: only the end is needed, and a 10-minute
        # recording's full (n_bases + n_dims) × N responses would take gigabytes.
        for first in range(0, steps, END_CHUNK):
            phase = np.exp(-self.alpha_x * np.arange(first, min(first + END_CHUNK, steps) + 1) * period / tau)
            forced = self.forced(phase)
            drive = np.vstack([(self.k * self.features(phase) * forced[:, None]).T,  # per unit weight
                               (self.k * (goal - (goal - start) * np.where(forced, phase, 0.0)[:, None])).T])
            offsets = (hold[:, 0, None] * drive[:, :-1] + gamma1[:, 0, None] * drive[:, 1:],
                       hold[:, 1, None] * drive[:, :-1] + gamma1[:, 1, None] * drive[:, 1:])
            y, z = affine_scan(phi, offsets, state)
            state = np.column_stack([y[:, -1], z[:, -1]])
        y_end, z_end = state[:, 0], state[:, 1]
        at_tau = math.exp(-self.alpha_x)
        rows = np.vstack([y_end[:self.n_bases], z_end[:self.n_bases], self.features(np.array([at_tau]))[0]])
        values = np.vstack([goal - y_end[self.n_bases:], -z_end[self.n_bases:], (goal - start) * at_tau])
        return rows, values

    # ----------------------------------------------------------- planning
    def configure(self, start: np.ndarray | None = None, goal: np.ndarray | None = None, tau: float | None = None) -> JointDMP:
        """Start, goal (n_dims,) and duration τ [s] of the next plan; each defaults to the demonstration's."""
        self._require()
        self.start = self._vector("start", self.start_ if start is None else start)
        self.goal = self._vector("goal", self.goal_ if goal is None else goal)
        self.tau = self.tau_ if tau is None else positive("tau", tau)
        self.reset()
        return self

    def forced(self, phase: np.ndarray) -> np.ndarray:
        """Where the phase terms act, (N,) bool: up to t = τ (phase e^-α_x).

        The weights were fit on t ∈ [0, τ] only; evaluated further, the narrow last basis fades
        before the wider ones and f swings to far weights (0.27 rad off the goal at 1.5 τ on a
        recorded pick-and-place). Past τ the system is the bare spring to the goal. Both phase
        terms stop together: at τ, K S f cancels −K (g − y₀) x to within the fit, so the drive
        is continuous; stopping f alone is a step of 1 % of the travel that pushes a settled
        reproduction 2 mm off and back. `open_loop` and `step` share this rule, so they agree.
        """
        return np.asarray(phase, dtype=float) >= math.exp(-self.alpha_x * (1.0 + 1e-9))

    def _drive(self, phase: np.ndarray) -> np.ndarray:
        """u(x) = K g − K (g − y₀) x + K S f(x) up to τ, K g after (see `forced`), (N, n_dims)."""
        terms = self.forcing(phase) @ self.scaling.T - (self.goal - self.start) * phase[:, None]
        terms[~self.forced(phase)] = 0.0
        return self.k * (self.goal + terms)

    def open_loop(self, dt: float | None = None, duration: float | None = None, phase: float = 1.0,
                  y: np.ndarray | None = None, yd: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Plan: times (N,) [s] from 0 to τ (or ``duration``) and values (N, n_dims).

        By default from the configured start at rest, phase 1; a run resumed part-way starts at
        ``phase`` (0, 1] with position ``y`` (n_dims,) and velocity ``yd`` (n_dims,) [/s].
        """
        self._require()
        dt = self.period_ if dt is None else positive("dt", dt)
        horizon = self.tau if duration is None else positive("duration", duration)
        if not (math.isfinite(phase) and 0.0 < phase <= 1.0):
            raise InputError(f"the phase must be in (0, 1], got {phase!r}")
        y0 = self.start if y is None else self._vector("y", y)
        z0 = np.zeros(self.n_dims) if yd is None else self.tau * self._vector("yd", yd)
        steps = max(1, int(round(horizon / dt)))
        times = np.arange(steps + 1) * dt
        drive = self._drive(phase * np.exp(-self.alpha_x * times / self.tau))
        dims = self.n_dims
        phi, gamma0, gamma1 = second_order_step(np.full(dims, self.k), np.full(dims, self.d), self.tau, dt)
        u = drive.T  # (n_dims, N + 1)
        hold = gamma0 - gamma1
        offsets = (hold[:, 0, None] * u[:, :-1] + gamma1[:, 0, None] * u[:, 1:],
                   hold[:, 1, None] * u[:, :-1] + gamma1[:, 1, None] * u[:, 1:])
        positions, _ = affine_scan(phi, offsets, np.column_stack([y0, z0]))
        return times, positions.T

    # -------------------------------------------------------- closed loop
    def reset(self) -> None:
        """Back to the configured start, at rest, phase 1."""
        self.phase = 1.0
        self.y = self.start.copy()
        self.z = np.zeros(self.n_dims)

    def step(self, dt: float, tracking_error: np.ndarray | None = None,
             error_limit: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``dt`` [s]; returns the reference position (n_dims,) and velocity (n_dims,) [/s].

        With a ``tracking_error`` (n_dims,) and its ``error_limit`` (n_dims,), time progresses at
        the rate 1 − min(1, maxⱼ |eⱼ| / e_max,ⱼ) (seed 003): a blocked robot makes the motion wait
        where it is instead of pulling on, and it resumes as the error shrinks.
        """
        rate = phase_rate(tracking_error, error_limit)
        h = positive("dt", dt) * rate
        if h == 0.0:
            return self.y.copy(), np.zeros(self.n_dims)
        phases = self.phase * np.exp(-self.alpha_x * np.array([0.0, h]) / self.tau)
        u = self._drive(phases)
        dims = self.n_dims
        phi, gamma0, gamma1 = second_order_step(np.full(dims, self.k), np.full(dims, self.d), self.tau, h)
        state = np.einsum("dij,dj->di", phi, np.stack([self.y, self.z], axis=1))
        state += (gamma0 - gamma1) * u[0][:, None] + gamma1 * u[1][:, None]
        self.y, self.z = state[:, 0], state[:, 1]
        self.phase = float(phases[1])
        return self.y.copy(), self.z / self.tau * rate

    # ------------------------------------------------------ serialisation
    def get_params(self) -> dict[str, Any]:
        """What a motion file stores: weights (n_dims, n_bases), start, goal, duration, parameters."""
        return {"formulation": self.formulation, "weights": self._require().copy(), "start": self.start_.copy(),
                "goal": self.goal_.copy(), "duration": self.tau_,
                "parameters": {"K": self.k, "D": self.d, "n_bases": self.n_bases, "alpha_x": self.alpha_x,
                               "width": self.width, "regularization": self.regularization, "dt": self.period_,
                               "end_at_rest": self.end_at_rest}}

    @classmethod
    def from_params(cls, weights, start, goal, duration: float, parameters: dict[str, Any]) -> JointDMP:
        """Rebuild a learned DMP from `get_params` output (as read from a motion file)."""
        weights = np.asarray(weights, dtype=float)
        try:
            dmp = cls(weights.shape[0], n_bases=int(parameters.get("n_bases", weights.shape[1])), k=float(parameters["K"]),
                      d=float(parameters["D"]), alpha_x=float(parameters.get("alpha_x", ALPHA_X)),
                      width=float(parameters.get("width", 1.0)), regularization=float(parameters.get("regularization", 1e-8)),
                      end_at_rest=parameters.get("end_at_rest", True))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"joint DMP parameters are incomplete or not numbers ({exc}); expected K, D, n_bases") from None
        if weights.shape != (dmp.n_dims, dmp.n_bases):
            raise InputError(f"weights have shape {weights.shape}; expected ({dmp.n_dims}, {dmp.n_bases})")
        return dmp._restore(weights, start, goal, duration, parameters)
