"""A joint-space plan: time stamps and joint positions, the thing the validator certifies."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError

#: Most samples of a plan: 400 s at 500 Hz, 27 min at 125 Hz. Checking is linear in samples, and
#: memory too (~0.9 KB a sample while checking).
MAX_PLAN_SAMPLES = 200_000
#: Latest time of a plan sample [s] (a day).
MAX_PLAN_TIME = 86_400.0
#: Largest joint value of a plan [rad]: ten turns (no robot joint turns further).
MAX_JOINT_RAD = 20 * np.pi
#: Largest contact force a plan may ask for [N] (SPEC §3: the force controller's limit).
MAX_PLAN_FORCE_N = 200.0
#: The column of a plan's contact force in a plan CSV, after the joints.
FORCE_COLUMN = "force_z"


def check_sample_count(duration: float, dt: float, what: str) -> int:
    """The number of samples of ``duration`` [s] at ``dt`` [s]; raises `InputError` before anything is
    allocated when it is not a finite count of at most `MAX_PLAN_SAMPLES`."""
    if not (np.isfinite(duration) and np.isfinite(dt) and duration >= 0 and dt > 0):
        raise InputError(f"{what}: duration {duration} s and step {dt} s must be finite, the step positive")
    count = duration / dt + 1
    if count > MAX_PLAN_SAMPLES:
        raise InputError(f"{what}: {duration:g} s at {dt:g} s steps is {count:,.0f} samples; at most "
                         f"{MAX_PLAN_SAMPLES:,} (a longer step, or a shorter duration)")
    return int(count)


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
    force : (N,) array [N] or None
        The contact force the tool is to press with along its own z axis at each sample (pressing
        positive, 0 in the air); None for a motion that touches nothing.
    """

    times: np.ndarray
    positions: np.ndarray
    joint_names: tuple[str, ...]
    force: np.ndarray | None = None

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
        if not all(isinstance(n, str) and n.strip() for n in names):
            raise InputError(f"plan joint names must be non-empty; got {', '.join(repr(n) for n in names)}")
        if len(times) > MAX_PLAN_SAMPLES:
            raise InputError(f"a plan has at most {MAX_PLAN_SAMPLES:,} samples, this one {len(times):,}; use a longer "
                             "time step")
        bad = np.argwhere(~np.isfinite(positions) | (np.abs(positions) > MAX_JOINT_RAD))
        if len(bad):
            row, col = bad[0]
            raise InputError(f"plan sample {row}: {names[col]} is {positions[row, col]:g}; every position must be a "
                             f"finite number of radians within ±{MAX_JOINT_RAD:.1f}")
        if not np.all(np.isfinite(times)):
            raise InputError(f"plan sample {int(np.argmax(~np.isfinite(times)))}: time is not a finite number")
        if np.any(np.abs(times) > MAX_PLAN_TIME):
            i = int(np.argmax(np.abs(times) > MAX_PLAN_TIME))
            raise InputError(f"plan sample {i}: time {times[i]:g} s is beyond {MAX_PLAN_TIME:g} s; times are seconds "
                             "from the plan's start")
        steps = np.diff(times)
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0)) + 1
            raise InputError(f"plan sample {i}: time {times[i]} s does not increase (previous {times[i - 1]} s); times must strictly increase")
        if self.force is not None:
            force = np.array(self.force, dtype=float, copy=True)
            if force.shape != times.shape:
                raise InputError(f"a plan's contact force needs one value per sample ({len(times)}), got shape {force.shape}")
            bad = np.flatnonzero(~np.isfinite(force) | (force < 0) | (force > MAX_PLAN_FORCE_N))
            if len(bad):
                raise InputError(f"plan sample {bad[0]}: {FORCE_COLUMN} is {force[bad[0]]:g} N; a contact force is a "
                                 f"finite number from 0 to {MAX_PLAN_FORCE_N:g} N (pressing along the tool axis)")
            force.setflags(write=False)
            object.__setattr__(self, "force", force)
        times.setflags(write=False)
        positions.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "joint_names", names)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def digest(self) -> str:
        """sha256 of names, times, positions and the contact force (float64, little endian)."""
        return JointPlan.digest_of(self.joint_names, self.times, self.positions, self.force)

    @staticmethod
    def digest_of(joint_names: tuple[str, ...], times: np.ndarray, positions: np.ndarray,
                  force: np.ndarray | None = None) -> str:
        """`digest` of plan arrays that are not (yet) a plan."""
        h = hashlib.sha256("\n".join(joint_names).encode())
        h.update(np.ascontiguousarray(times, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(positions, dtype="<f8").tobytes())
        if force is not None:  # a plan without one keeps the digest it always had
            h.update(FORCE_COLUMN.encode())
            h.update(np.ascontiguousarray(force, dtype="<f8").tobytes())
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
        return JointPlan(self.times, self.positions[:, order], tuple(joint_names), self.force)
