"""Cartesian impedance on a position-controlled UR: an admittance around the reference, driven by the wrench its
force/torque sensor measures.

A UR follows positions (servoL); it has no torque interface. So the spring-damper a `CartesianTarget` asks for is
made the other way round: each cycle the measured wrench F pushes a virtual mass-spring-damper,

    M ë + D ė + K e = F,        D = 2ζ √(K M) per axis,

and the robot is sent the reference displaced by e. Pushed by a hand or a surface, the tool then gives way as the
spring would; unpushed, it holds the reference. Along a force-controlled axis (`CartesianReference.force_axis`) the
robot's own force mode moves the tool, so e stays zero there.

The virtual mass is what a person feels as inertia: 4 kg and 0.05 kg m² keep the loop at 22 rad/s for 2000 N/m
(63 rad/s for 200 N m/rad), far below the 500 Hz of an e-Series. A soft or zero stiffness is damped as if it were
`MIN_DAMPED_STIFFNESS`, so a free axis glides under a push instead of drifting away.
"""

from __future__ import annotations

import numpy as np

from kinteach_gui.backends.ur.shared_state import CartesianReference
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.transforms import quaternion_to_matrix, rotation_exp, rotation_log

#: [kg ×3, kg m² ×3] along and about the reference frame's axes.
VIRTUAL_MASS = np.array([4.0, 4.0, 4.0, 0.05, 0.05, 0.05])
#: [N/m ×3, N m/rad ×3] The damping of a softer axis is that of this stiffness.
MIN_DAMPED_STIFFNESS = np.array([100.0, 100.0, 100.0, 5.0, 5.0, 5.0])
#: [m ×3, rad ×3] The offset never grows beyond this (the engine's tube ends a run long before).
MAX_OFFSET = np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.5])
#: The fastest an axis may be for the cycle: ω dt, ω = √(K / M).
MAX_OMEGA_DT = 0.5
#: [s] The measured wrench is low-passed over this (sensor noise would otherwise shake the arm).
WRENCH_FILTER_S = 0.008


class Admittance:
    """The offset e (6,) [m, rad] of the commanded pose from the reference, along the reference frame's axes."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Start from the reference itself, at rest (a new run, or after a STOP)."""
        self.offset = np.zeros(6)
        self.rate = np.zeros(6)
        self._wrench: np.ndarray | None = None

    @staticmethod
    def _mass(stiffness: np.ndarray, damping_ratio: float, dt: float) -> np.ndarray:
        """The virtual mass (6,), made heavier where the axis would be too fast for the cycle.

        Semi-implicit Euler on a damped spring is stable only while ω dt and 2ζ ω dt stay small: with ζ = 1 it
        diverges beyond ω dt = 0.83 (8,600 N m/rad at 0.05 kg m² and 500 Hz). Each axis keeps ω dt ≤ 0.5 and
        2ζ ω dt ≤ 1: a stiff axis then feels heavier, not unstable."""
        limit = min(MAX_OMEGA_DT, 1.0 / (2.0 * max(damping_ratio, 1e-6)))
        return np.maximum(VIRTUAL_MASS, stiffness * (dt / limit) ** 2)

    def step(self, reference: CartesianReference, wrench: np.ndarray, dt: float) -> np.ndarray:
        """One cycle: the pose to send, x, y, z [m], rx, ry, rz [rad] (a UR pose), in the base frame.

        Parameters
        ----------
        reference : CartesianReference
        wrench : (6,) array [N, N m]
            What the environment exerts on the tool, base frame, torque about the TCP.
        dt : float [s]

        Raises `InputError` when the wrench is not 6 finite numbers (a failed sensor): nothing is sent on it.
        """
        wrench = np.asarray(wrench, dtype=float)
        if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
            raise InputError(f"the force/torque sensor reads {np.round(wrench, 3).tolist()}, not 6 finite numbers: "
                             "the compliant motion stopped; check the sensor (or its cable), then acknowledge")
        if self._wrench is None:
            self._wrench = wrench.copy()
        share = min(1.0, dt / WRENCH_FILTER_S)
        self._wrench += share * (wrench - self._wrench)
        rotation = reference.base_R_frame
        pushed = np.concatenate([rotation.T @ self._wrench[:3], rotation.T @ self._wrench[3:]])
        stiffness = np.maximum(reference.stiffness, 0.0)
        damped = np.maximum(stiffness, MIN_DAMPED_STIFFNESS)
        mass = self._mass(damped, reference.damping_ratio, dt)
        damping = 2.0 * reference.damping_ratio * np.sqrt(damped * mass)
        # Semi-implicit Euler: the rate first, then the offset with the new rate.
        self.rate += dt * (pushed - damping * self.rate - stiffness * self.offset) / mass
        self.offset += dt * self.rate
        if reference.force_axis >= 0:
            self.offset[reference.force_axis] = self.rate[reference.force_axis] = 0.0
        beyond = np.abs(self.offset) > MAX_OFFSET
        self.offset = np.clip(self.offset, -MAX_OFFSET, MAX_OFFSET)
        self.rate[beyond] = 0.0
        base_R_tcp = quaternion_to_matrix(reference.pose[3:])
        position = reference.pose[:3] + rotation @ self.offset[:3]
        turned = rotation_exp(rotation @ self.offset[3:]) @ base_R_tcp
        return np.concatenate([position, rotation_log(turned)])
