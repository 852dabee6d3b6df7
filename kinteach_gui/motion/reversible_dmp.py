"""Speed-scaled, reversible DMP (Nemec et al.): ν > 0 runs forward, ν = 0 halts, ν < 0 runs back.

Two DMPs are learned: one on the demonstration, one on the demonstration reversed in time.
Running backwards switches to the second at the same point of the path with the map
s̄ = e^{−α}/s (its phase there), z̄ = −z (the same velocity, reversed), so the motion retraces
its path; switching again maps back. The speed ν(s) = ν_cmd · ν_profile(s), where the profile
is a normalised Gaussian-basis function of the phase (1 everywhere until one is learned, e.g.
by the final pass of refinement). Poses can be used through `ReversibleCartesianDMP`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.motion.base import positive
from kinteach_gui.motion.cartesian_dmp import poses_to_vectors, vectors_to_poses
from kinteach_gui.motion.joint_dmp import JointDMP, phase_rate


class ReversibleDMP:
    """A `JointDMP` pair that can run either way along the demonstrated path.

    Parameters are those of `JointDMP`. Attributes ``forward`` and ``backward`` are the two DMPs;
    ``speed_weights_`` (n_bases,) encode ν_profile(s).
    """

    formulation = "reversible"

    def __init__(self, n_dims: int, **kwargs: Any) -> None:
        self.forward = JointDMP(n_dims, **kwargs)
        self.backward = JointDMP(n_dims, **kwargs)
        self.n_dims = n_dims
        self.speed_weights_ = np.ones(self.forward.n_bases)
        self.direction = 1

    def imitate(self, times: np.ndarray, values: np.ndarray) -> ReversibleDMP:
        """Learn both directions from times (N,) [s] and values (N, n_dims).

        The backward DMP is fit to the forward one's replay, reversed, not to the reversed
        demonstration: each fit has its own error, and a switch puts one DMP's state into the
        other, so two fits of the demonstration differ where they meet (on recorded
        demonstrations, 25–70 mrad off the path after turning back half-way). Fit to the same
        replay, they describe one path.
        """
        self.forward.imitate(times, values)
        self.fit_backward()
        self.configure()
        return self

    def fit_backward(self) -> None:
        """Re-fit the backward DMP to the forward one's replay (after the forward one has changed)."""
        forward = self.forward
        saved = (forward.start, forward.goal, forward.tau)
        forward.configure()
        times, replay = forward.open_loop()
        self.backward.imitate(times, replay[::-1])
        self.backward.start_, self.backward.goal_ = forward.goal_.copy(), forward.start_.copy()
        forward.configure(*saved)

    def configure(self, start=None, goal=None, tau: float | None = None) -> ReversibleDMP:
        self.forward.configure(start, goal, tau)
        self.backward.configure(self.forward.goal, self.forward.start, self.forward.tau)
        self.reset()
        return self

    def reset(self) -> None:
        """At the start, running forward."""
        self.forward.reset()
        self.backward.reset()
        self.direction = 1

    @property
    def notes_(self) -> list[str]:
        """The forward fit's notes (resampling, an end still moving)."""
        return self.forward.notes_

    @property
    def active(self) -> JointDMP:
        return self.forward if self.direction > 0 else self.backward

    @property
    def progress(self) -> float:
        """Where along the motion the reference is: 0 at the start, 1 at the end (in phase time)."""
        alpha = self.forward.alpha_x
        s = self.forward.phase if self.direction > 0 else math.exp(-alpha) / self.backward.phase
        return min(1.0, max(0.0, -math.log(s) / alpha))

    def speed_profile(self, phase: float) -> float:
        """ν_profile at a forward phase s."""
        psi = np.exp(-self.forward._widths * (phase - self.forward._centres) ** 2)
        return float(psi @ self.speed_weights_ / max(psi.sum(), 1e-300))

    def learn_speed_profile(self, phases: np.ndarray, speeds: np.ndarray, regularization: float = 1e-6) -> None:
        """Fit ν_profile(s) to samples of phase (M,) and speed (M,) (ridge regression)."""
        phases, speeds = np.asarray(phases, dtype=float), np.asarray(speeds, dtype=float)
        if phases.shape != speeds.shape or phases.ndim != 1 or len(phases) < 2 or not np.all(np.isfinite(speeds)):
            raise InputError("speed samples must be two equally long 1-D arrays of finite numbers")
        psi = np.exp(-self.forward._widths * (phases[:, None] - self.forward._centres) ** 2)
        phi = psi / np.maximum(psi.sum(axis=1, keepdims=True), 1e-300)
        gram = phi.T @ phi + regularization * np.eye(len(self.speed_weights_))
        self.speed_weights_ = np.linalg.solve(gram, phi.T @ speeds + regularization * np.ones(len(self.speed_weights_)))

    def _switch(self) -> None:
        source, target = (self.forward, self.backward) if self.direction > 0 else (self.backward, self.forward)
        # Past the end (phase under e^-α) the other DMP starts at its own beginning.
        target.phase = min(1.0, math.exp(-source.alpha_x) / source.phase)
        target.y = source.y.copy()
        target.z = -source.z
        self.direction = -self.direction

    def step(self, dt: float, nu: float = 1.0, tracking_error=None, error_limit=None) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``dt`` [s] at commanded speed ``nu``; returns position and velocity (n_dims,).

        ``nu`` < 0 runs back along the path, 0 holds; a tracking error slows it as in `JointDMP.step`.
        """
        positive("dt", dt)
        if not math.isfinite(nu):
            raise InputError(f"the speed ν must be a finite number, got {nu!r}")
        if nu == 0.0:
            return self.active.y.copy(), np.zeros(self.n_dims)
        if (nu > 0) != (self.direction > 0):
            self._switch()
        forward_phase = self.forward.phase if self.direction > 0 else math.exp(-self.forward.alpha_x) / self.backward.phase
        speed = abs(nu) * self.speed_profile(forward_phase) * phase_rate(tracking_error, error_limit)
        if speed <= 0.0:
            return self.active.y.copy(), np.zeros(self.n_dims)
        y, yd = self.active.step(dt * speed)
        return y, yd * speed

    def get_params(self) -> dict[str, Any]:
        forward, backward = self.forward.get_params(), self.backward.get_params()
        params = dict(forward)
        params["formulation"] = self.formulation
        params["parameters"] = forward["parameters"] | {"backward_weights": backward["weights"].ravel().tolist(),
                                                        "speed_weights": self.speed_weights_.tolist()}
        return params

    @classmethod
    def from_params(cls, weights, start, goal, duration: float, parameters: dict[str, Any]) -> ReversibleDMP:
        weights = np.asarray(weights, dtype=float)
        dmp = cls(weights.shape[0])
        dmp.forward = JointDMP.from_params(weights, start, goal, duration, parameters)
        try:
            backward = np.asarray(parameters["backward_weights"], dtype=float).reshape(weights.shape)
        except (KeyError, ValueError) as exc:
            raise InputError(f"reversible DMP parameters lack matching backward_weights ({exc})") from None
        dmp.backward = JointDMP.from_params(backward, goal, start, duration, parameters)
        dmp.speed_weights_ = np.asarray(parameters.get("speed_weights", np.ones(dmp.forward.n_bases)), dtype=float)
        dmp.configure()
        return dmp


class ReversibleCartesianDMP:
    """`ReversibleDMP` over TCP poses (x, y, z, qw, qx, qy, qz), orientation in the start-relative log space."""

    formulation = "reversible-cartesian"

    def __init__(self, **kwargs: Any) -> None:
        self.dmp = ReversibleDMP(6, **kwargs)

    def imitate(self, times: np.ndarray, poses: np.ndarray) -> ReversibleCartesianDMP:
        poses = np.asarray(poses, dtype=float)
        self.q0_ = quat.continuous(poses[:, 3:7])[0]
        self.dmp.imitate(times, poses_to_vectors(poses, self.q0_))
        return self

    def reset(self) -> None:
        self.dmp.reset()

    def step(self, dt: float, nu: float = 1.0, tracking_error=None, error_limit=None) -> np.ndarray:
        """Advance; returns the reference pose (7,)."""
        y, _ = self.dmp.step(dt, nu, tracking_error, error_limit)
        return vectors_to_poses(y[None], self.q0_)[0]
