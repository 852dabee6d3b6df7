"""A joint-space plan: time stamps and joint positions, the thing the validator certifies."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError


@dataclass(frozen=True, eq=False)
class JointPlan:
    """Samples of a joint trajectory, executed by linear interpolation between samples.

    The plan owns read-only copies of its arrays: writing into the arrays it was built from
    changes nothing here.

    Attributes
    ----------
    times : (N,) array [s]
        Strictly increasing.
    positions : (N, n_joints) array [rad]
    joint_names : tuple of str
        Column order of ``positions``.
    """

    times: np.ndarray
    positions: np.ndarray
    joint_names: tuple[str, ...]

    def __post_init__(self) -> None:
        # Copies, never views: a plan that is checked must not change when the caller's array does.
        times = np.array(self.times, dtype=float, copy=True)
        positions = np.array(self.positions, dtype=float, copy=True)
        names = tuple(self.joint_names)
        if times.ndim != 1 or len(times) < 2:
            raise InputError(f"a plan needs at least 2 samples, got {times.size}")
        if positions.shape != (len(times), len(names)):
            raise InputError(
                f"plan positions have shape {positions.shape}; expected ({len(times)}, {len(names)}) for joints {', '.join(names)}"
            )
        if len(set(names)) != len(names):
            raise InputError(f"plan joint names repeat: {', '.join(names)}")
        bad = np.argwhere(~np.isfinite(positions))
        if len(bad):
            row, col = bad[0]
            raise InputError(f"plan sample {row}: {names[col]} is {positions[row, col]}; every position must be a finite number [rad]")
        if not np.all(np.isfinite(times)):
            raise InputError(f"plan sample {int(np.argmax(~np.isfinite(times)))}: time is not a finite number")
        steps = np.diff(times)
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0)) + 1
            raise InputError(f"plan sample {i}: time {times[i]} s does not increase (previous {times[i - 1]} s); times must strictly increase")
        times.setflags(write=False)
        positions.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "joint_names", names)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def digest(self) -> str:
        """sha256 of names, times and positions (float64, little endian)."""
        return JointPlan.digest_of(self.joint_names, self.times, self.positions)

    @staticmethod
    def digest_of(joint_names: tuple[str, ...], times: np.ndarray, positions: np.ndarray) -> str:
        """`digest` of plan arrays that are not (yet) a plan."""
        h = hashlib.sha256("\n".join(joint_names).encode())
        h.update(np.ascontiguousarray(times, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(positions, dtype="<f8").tobytes())
        return h.hexdigest()

    def in_order(self, joint_names: tuple[str, ...]) -> JointPlan:
        """The same plan with columns in ``joint_names`` order; raises if the joints differ."""
        if tuple(joint_names) == self.joint_names:
            return self
        missing = [n for n in joint_names if n not in self.joint_names]
        extra = [n for n in self.joint_names if n not in joint_names]
        if missing or extra:
            raise InputError(
                "plan joints do not match the robot"
                + (f"; missing: {', '.join(missing)}" if missing else "")
                + (f"; unknown: {', '.join(extra)}" if extra else "")
                + f"; expected: {', '.join(joint_names)}"
            )
        order = [self.joint_names.index(n) for n in joint_names]
        return JointPlan(self.times, self.positions[:, order], tuple(joint_names))
