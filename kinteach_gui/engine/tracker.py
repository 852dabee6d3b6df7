"""Streaming one admitted motion, cycle by cycle, and deciding when it has ended and how.

`JointTracker` streams a joint plan (a certified plan, its approach, a jog): the plan's time
advances by dt × speed × rate × the controller's speed scaling, where the rate falls to 0 as
the tracking error reaches ``phase_stop_error`` (seed 003: an arm held by a person waits and
resumes when released). Every wait is bounded (docs/safety.md, rule 6):

* a tracking error above ``following_error`` for longer than ``following_time``, or above
  ``following_trip`` at all, is a following-error fault, named by joint, error and time;
* a plan time that stands still for longer than ``hold_timeout`` (the arm held or blocked, or
  the controller's speed scaling near 0) is a fault;
* an arm that has not reached the goal ``settle_timeout`` after the plan's end is a fault.

The speed may change while a motion runs (`_Run.set_speed`, a live override) and a jog may be
released (`JointTracker.release`: the plan's time slows to a halt on the certified path). Either
way the speed factor s moves toward its new value at the rate `SpeedRamp` allows where the
plan is: the joints' acceleration is then s² q̈ + ṡ q̇, which stays within the acceleration limits
the gate certified against (where the plan itself is at its limit, s waits until it has passed). The samples streamed stay those of the certified path, only their timing stretches,
and never beyond the certified timing (s ≤ 1).

`CompliantTracker` streams a certified path as Cartesian impedance references and ends the
motion at any excursion from its tube, its force, torque and speed limits, or when any link
comes closer to the scene or to the robot itself than the clearance (rule 7): a compliant arm
is where the person pushes it, so its configuration is checked as it goes, every
`CLEARANCE_EVERY` cycles.

Both keep running sums, not per-cycle lists: a run of any length costs constant memory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinteach_gui.backends.protocol import CartesianTarget, JointTarget, RobotState
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.events import RunKind, RunOutcome, RunResult
from kinteach_gui.engine.gate import CompliantLimits


@dataclass(frozen=True, slots=True)
class TrackingLimits:
    """Bounds of every joint-space motion (docs/safety.md, rule 6).

    Attributes
    ----------
    phase_stop_error : float [rad]
        At this tracking error the plan's time stops (an arm held by a person waits).
    following_error : float [rad]
        A tracking error above this ...
    following_time : float [s]
        ... for longer than this is a following-error fault.
    following_trip : float [rad]
        A tracking error above this is a following-error fault at once (an arm that runs away).
    hold_timeout : float [s]
        The plan's time may stand still (the arm held or blocked) this long, then it is a fault.
    settle_tolerance : float [rad]
        At the plan's end every joint must be this close to the goal.
    settle_timeout : float [s]
        ... within this time after the plan's end, else it is a fault.
    """

    phase_stop_error: float = 0.05
    following_error: float = 0.12
    following_time: float = 0.1
    following_trip: float = 0.25
    hold_timeout: float = 10.0
    settle_tolerance: float = 0.01
    settle_timeout: float = 2.0


#: Below this rate the plan's time counts as standing still (the arm is held).
STALLED_RATE = 0.05
#: A compliant motion has arrived when its TCP is this close to the path's end [m].
SETTLE_DISTANCE_M = 0.005
#: A compliant motion's configuration is checked for collisions every this many cycles (50 Hz at 500 Hz).
CLEARANCE_EVERY = 10


#: A speed change may bring the joints' acceleration to this share of their limits (those the gate certifies).
RAMP_ACCELERATION_SHARE = 0.9
#: The fastest speed change [1/s]: from full speed to rest in 0.1 s at the least.
MAX_RAMP_PER_S = 10.0


class SpeedRamp:
    """How fast the speed factor s of one plan may change where the plan is.

    With the plan's time advancing at s, the joints' acceleration is s² q̈ + ṡ q̇, so |ṡ| may be
    (share × limit − s² |q̈|) / |q̇| at each joint (0 where there is no headroom left: then s waits,
    and as it falls s² frees headroom), capped at `MAX_RAMP_PER_S`. q̇ and q̈ are the finite
    differences of the samples, as the gate measures them; between two samples the larger counts.
    """

    def __init__(self, plan: JointPlan, acceleration_limits: np.ndarray) -> None:
        t, q = plan.times, plan.positions
        self.limits = RAMP_ACCELERATION_SHARE * np.asarray(acceleration_limits, dtype=float)
        if len(t) < 3:
            self.acceleration = self.speed = np.zeros((len(t), q.shape[1]))
            return
        velocity = np.diff(q, axis=0) / np.diff(t)[:, None]  # (N-1, n) per segment
        inner = np.abs(np.diff(velocity, axis=0)) / ((t[2:] - t[:-2]) / 2)[:, None]  # (N-2, n) at inner samples
        self.acceleration = np.vstack([inner[:1], inner, inner[-1:]])
        speed = np.abs(velocity)
        self.speed = np.vstack([speed[:1], np.maximum(speed[:-1], speed[1:]), speed[-1:]])

    def rate(self, i: int, s: float) -> float:
        """The largest |ṡ| [1/s] between samples i and i + 1 at speed factor ``s``."""
        acceleration = np.maximum(self.acceleration[i], self.acceleration[i + 1])
        speed = np.maximum(self.speed[i], self.speed[i + 1])
        headroom = np.maximum(self.limits - s * s * acceleration, 0.0)
        moving = speed > 1e-9
        if not np.any(moving):
            return MAX_RAMP_PER_S
        return float(min(MAX_RAMP_PER_S, np.min(headroom[moving] / speed[moving])))


class _Run:
    """What every tracker shares: plan time, progress, error sums, the outcome."""

    def __init__(self, run_id: int, kind: RunKind, plan: JointPlan, speed: float, rate_hz: float,
                 ramp: SpeedRamp | None = None) -> None:
        self.run_id = run_id
        self.kind = kind
        self.plan = plan
        self.speed = float(speed)  # the factor on the plan's timing this cycle, in [0, 1]
        self.speed_target = self.speed
        self.ramp = ramp  # how fast the speed factor may change; None: at once
        self.released = False
        self.dt = 1.0 / rate_hz
        self.t_plan = float(plan.times[0])
        self.cycles = 0
        self.stalled = 0
        self.max_error = 0.0
        self._sum_sq = 0.0
        self._count = 0
        self.outcome: RunOutcome | None = None
        self.reason = ""
        self.started_at: float | None = None
        self.ended_at: float | None = None
        self.last_q: np.ndarray | None = None
        self.last_reference = plan.positions[0]
        self.tracking_error = 0.0  # the last cycle's worst error [rad, or m for a compliant motion]

    def set_speed(self, speed: float) -> None:
        """A new speed factor in (0, 1] for the rest of the run; a released jog keeps slowing to its halt."""
        if not self.released:
            self.speed_target = float(speed)

    def _ramp(self) -> None:
        if self.speed == self.speed_target:
            return
        if self.ramp is None:
            self.speed = self.speed_target
            return
        times = self.plan.times
        i = int(np.clip(np.searchsorted(times, self.t_plan, side="right") - 1, 0, len(times) - 2))
        step = self.ramp.rate(i, self.speed) * self.dt
        self.speed = min(self.speed + step, self.speed_target) if self.speed < self.speed_target else \
            max(self.speed - step, self.speed_target)

    @property
    def commanded(self) -> np.ndarray | None:
        """The joint reference sent last (n_joints,) [rad]; None for a Cartesian motion."""
        return self.last_reference if self.kind is not RunKind.COMPLIANT else None

    @property
    def progress(self) -> float:
        duration = self.plan.duration
        return (self.t_plan - self.plan.times[0]) / duration if duration > 0 else 1.0

    def reference(self, t: float) -> np.ndarray:
        """The plan's joint positions at time ``t`` (linear between samples), (n_joints,)."""
        times, positions = self.plan.times, self.plan.positions
        i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
        f = min(max((t - times[i]) / (times[i + 1] - times[i]), 0.0), 1.0)
        return positions[i] + (positions[i + 1] - positions[i]) * f

    def _account(self, errors: np.ndarray, measured: RobotState) -> float:
        if self.started_at is None:
            self.started_at = measured.t
        self.cycles += 1
        self.last_q = measured.q
        worst = float(np.max(np.abs(errors)))
        self.tracking_error = worst
        self.max_error = max(self.max_error, worst)
        self._sum_sq += float(errors @ errors)
        self._count += len(errors)
        return worst

    def end(self, outcome: RunOutcome, reason: str, measured: RobotState | None = None) -> None:
        if self.outcome is None:
            self.outcome, self.reason = outcome, reason
            self.ended_at = measured.t if measured is not None else self.started_at
            if measured is not None:
                self.last_q = measured.q

    def result(self, faults: tuple[str, ...] = ()) -> RunResult:
        times = self.plan.times
        executed = int(np.searchsorted(times, self.t_plan + 1e-9, side="right")) if self.cycles else 0
        final = self.last_q if self.last_q is not None else self.plan.positions[0]
        duration = (self.ended_at - self.started_at) if self.started_at is not None and self.ended_at is not None else 0.0
        rms = float(np.sqrt(self._sum_sq / self._count)) if self._count else 0.0
        return RunResult(self.run_id, self.kind, self.outcome or RunOutcome.STOPPED, self.reason, executed, len(times),
                         self.cycles, duration, self.plan.joint_names, np.array(final, copy=True),
                         np.array(self.plan.positions[-1], copy=True), self.max_error, rms, self.stalled, faults)


class JointTracker(_Run):
    """Streams a joint plan (`RunKind.PLAN`, `APPROACH` or `MOVE`)."""

    def __init__(self, run_id: int, kind: RunKind, plan: JointPlan, speed: float, rate_hz: float,
                 limits: TrackingLimits, ramp: SpeedRamp | None = None) -> None:
        super().__init__(run_id, kind, plan, speed, rate_hz, ramp)
        self.limits = limits
        self._over_since: float | None = None
        self._held_since: float | None = None
        self._end_reached_at: float | None = None
        self._halted_at: float | None = None

    def release(self) -> None:
        """The jog button was let go: slow to a halt on the path, then end as `RunOutcome.RELEASED`."""
        self.released = True
        self.speed_target = 0.0

    def step(self, measured: RobotState) -> JointTarget | None:
        """The reference for the next cycle, or None when the run has ended (see `outcome`)."""
        limits = self.limits
        reference = self.last_reference
        error = reference - measured.q
        worst = self._account(error, measured)
        now = measured.t
        if worst > limits.following_error:
            self._over_since = now if self._over_since is None else self._over_since
            if now - self._over_since >= limits.following_time or worst > limits.following_trip:
                joint = int(np.argmax(np.abs(error)))
                bound = (f"above {limits.following_trip} rad" if worst > limits.following_trip else
                         f"above {limits.following_error} rad for {now - self._over_since:.2f} s")
                self.end(RunOutcome.FOLLOWING_ERROR,
                         f"following error: {self.plan.joint_names[joint]} is {abs(error[joint]):.3f} rad from its "
                         f"reference ({bound}), at plan time {self.t_plan - self.plan.times[0]:.2f} s", measured)
                return None
        else:
            self._over_since = None
        rate = 1.0 - min(1.0, worst / limits.phase_stop_error)
        end = float(self.plan.times[-1])
        self._ramp()
        if self.released and self.speed == 0.0 and self.t_plan < end:
            return self._halt(reference, measured)
        if rate * measured.speed_scaling < STALLED_RATE and self.t_plan < end:
            self.stalled += 1
            self._held_since = now if self._held_since is None else self._held_since
            if now - self._held_since >= limits.hold_timeout:
                at = f"at plan time {self.t_plan - self.plan.times[0]:.2f} s"
                if rate < STALLED_RATE:
                    why = f"the arm was held for {limits.hold_timeout:g} s (tracking error {worst:.3f} rad {at}); release it"
                else:
                    why = (f"the motion stood still for {limits.hold_timeout:g} s: the controller's speed scaling is "
                           f"{measured.speed_scaling * 100:.2g} % ({at}); raise the speed slider")
                self.end(RunOutcome.HELD_TOO_LONG, f"{why} and run the motion again", measured)
                return None
        else:
            self._held_since = None
        self.t_plan = min(end, self.t_plan + self.dt * self.speed * rate * measured.speed_scaling)
        target = self.reference(self.t_plan)
        velocity = (target - reference) / self.dt
        self.last_reference = target
        if self.t_plan >= end:
            self._end_reached_at = now if self._end_reached_at is None else self._end_reached_at
            offset = np.abs(self.plan.positions[-1] - measured.q)
            if np.max(offset) < limits.settle_tolerance:
                self.end(RunOutcome.COMPLETED, "completed", measured)
                return None
            if now - self._end_reached_at >= limits.settle_timeout:
                joint = int(np.argmax(offset))
                self.end(RunOutcome.NOT_SETTLED,
                         f"the arm did not reach the goal: {self.plan.joint_names[joint]} is still {offset[joint]:.3f} rad "
                         f"away {limits.settle_timeout:g} s after the plan's end (tolerance {limits.settle_tolerance} rad)",
                         measured)
                return None
        return JointTarget(target, velocity)

    def _halt(self, reference: np.ndarray, measured: RobotState) -> JointTarget | None:
        """Released and the plan's time has stopped: hold the reference until the arm is there."""
        self._halted_at = measured.t if self._halted_at is None else self._halted_at
        offset = np.abs(reference - measured.q)
        if np.max(offset) < self.limits.settle_tolerance:
            self.end(RunOutcome.RELEASED, f"released at plan time {self.t_plan - self.plan.times[0]:.2f} s", measured)
            return None
        if measured.t - self._halted_at >= self.limits.settle_timeout:
            joint = int(np.argmax(offset))
            self.end(RunOutcome.NOT_SETTLED,
                     f"the arm did not come to rest where the jog was released: {self.plan.joint_names[joint]} is "
                     f"{offset[joint]:.3f} rad away {self.limits.settle_timeout:g} s later", measured)
            return None
        return JointTarget(reference, np.zeros_like(reference))


class CompliantTracker(_Run):
    """Streams a certified path as Cartesian impedance references (`RunKind.COMPLIANT`).

    Parameters
    ----------
    tcp_path : (N, 7) array
        The certified path's TCP poses at the plan's samples (world; x, y, z [m], qw, qx, qy, qz).
    clearance_at : callable
        ``q -> (gap [m], pair)``: the smallest gap of any pair at a configuration.
    clearance_m : float
        The gap every pair must keep [m].
    """

    def __init__(self, run_id: int, plan: JointPlan, tcp_path: np.ndarray, limits: CompliantLimits, speed: float,
                 rate_hz: float, clearance_at, clearance_m: float, settle_timeout: float = 2.0,
                 hold_timeout: float = 10.0, ramp: SpeedRamp | None = None) -> None:
        super().__init__(run_id, RunKind.COMPLIANT, plan, speed, rate_hz, ramp)
        self.limits = limits
        self.hold_timeout = hold_timeout
        self._still_since: float | None = None
        self._clearance_at = clearance_at
        self._clearance_m = clearance_m
        self.tcp_path = tcp_path
        self.settle_timeout = settle_timeout
        self._stiffness = np.array(limits.stiffness)
        self._end_reached_at: float | None = None
        self._last_pose = tcp_path[0]
        self._previous = tcp_path[0, :3].copy()
        self._previous_t: float | None = None

    def _pose(self, t: float) -> np.ndarray:
        times, poses = self.plan.times, self.tcp_path
        i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
        f = min(max((t - times[i]) / (times[i + 1] - times[i]), 0.0), 1.0)
        pose = poses[i] + (poses[i + 1] - poses[i]) * f
        pose[3:] /= np.linalg.norm(pose[3:])  # a short chord of a quaternion path: normalising is enough
        return pose

    def distance_to_path(self, point: np.ndarray) -> float:
        """Distance [m] from ``point`` (3,) to the certified path near the present plan time."""
        times = self.plan.times
        i = int(np.searchsorted(times, self.t_plan))
        window = self.tcp_path[max(0, i - 250):i + 250, :3]
        if len(window) == 1:
            return float(np.linalg.norm(point - window[0]))
        a, b = window[:-1], window[1:]
        ab = b - a
        length = np.einsum("ij,ij->i", ab, ab)
        f = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.where(length > 0, length, 1.0), 0.0, 1.0)
        nearest = a + ab * f[:, None]
        return float(np.sqrt(np.min(np.einsum("ij,ij->i", point - nearest, point - nearest))))

    def step(self, measured: RobotState) -> CartesianTarget | None:
        position = measured.tcp_pose[:3]
        reference = self._last_pose
        self._account(reference[:3] - position, measured)
        breach = self.breach(measured)
        if breach is not None:
            self.end(RunOutcome.TUBE, f"{breach} at plan time {self.t_plan - self.plan.times[0]:.2f} s", measured)
            return None
        return self._advance(measured, reference)

    def breach(self, measured: RobotState) -> str | None:
        """Which of rule 7's bounds the measured cycle exceeds, in words; None within all of them."""
        limits = self.limits
        position = measured.tcp_pose[:3]
        off = self.distance_to_path(position)
        force = float(np.linalg.norm(measured.wrench[:3]))
        torque = float(np.linalg.norm(measured.wrench[3:]))
        # Over the time that passed (a client that fell behind steps on the newest of several cycles).
        elapsed = measured.t - self._previous_t if self._previous_t is not None else self.dt
        speed = float(np.linalg.norm(position - self._previous)) / max(elapsed, self.dt) if self.cycles > 1 else 0.0
        self._previous, self._previous_t = position.copy(), measured.t
        breach = None
        if off > limits.tube_m:
            breach = f"the tool left its tube: {off * 1000:.0f} mm from the certified path (limit {limits.tube_m * 1000:.0f} mm)"
        elif force > limits.max_force_n:
            breach = f"the force on the tool reached {force:.1f} N (limit {limits.max_force_n:g} N)"
        elif torque > limits.max_torque_nm:
            breach = f"the torque on the tool reached {torque:.2f} N m (limit {limits.max_torque_nm:g} N m)"
        elif speed > limits.max_speed_mps:
            breach = f"the tool moved at {speed:.2f} m/s (limit {limits.max_speed_mps:g} m/s)"
        elif self.cycles % CLEARANCE_EVERY == 1:
            gap, pair = self._clearance_at(measured.q)
            if gap < self._clearance_m:
                breach = (f"{pair[0]} came within {gap * 1000:.1f} mm of {pair[1]} "
                          f"(at least {self._clearance_m * 1000:.1f} mm required)")
        return breach

    def _advance(self, measured: RobotState, reference: np.ndarray, rate: float = 1.0) -> CartesianTarget | None:
        """The next reference, the plan's time advanced by dt × speed × the controller's scaling × ``rate`` in [0, 1]."""
        position = measured.tcp_pose[:3]
        end = float(self.plan.times[-1])
        if measured.speed_scaling * rate < STALLED_RATE and self.t_plan < end:
            self.stalled += 1
            self._still_since = measured.t if self._still_since is None else self._still_since
            if measured.t - self._still_since >= self.hold_timeout:
                why = (f"the controller's speed scaling is {measured.speed_scaling * 100:.2g} %" if measured.speed_scaling < STALLED_RATE
                       else "the arm was held away from its path; release it")
                self.end(RunOutcome.HELD_TOO_LONG, f"the motion stood still for {self.hold_timeout:g} s: {why}", measured)
                return None
        else:
            self._still_since = None
        self._ramp()
        self.t_plan = min(end, self.t_plan + self.dt * self.speed * measured.speed_scaling * rate)
        pose = self._pose(self.t_plan)
        twist = np.zeros(6)
        twist[:3] = (pose[:3] - reference[:3]) / self.dt
        self._last_pose = pose
        if self.t_plan >= end:
            self._end_reached_at = measured.t if self._end_reached_at is None else self._end_reached_at
            if np.linalg.norm(self.tcp_path[-1, :3] - position) < SETTLE_DISTANCE_M:
                self.end(RunOutcome.COMPLETED, "completed", measured)
                return None
            if measured.t - self._end_reached_at >= self.settle_timeout:
                self.end(RunOutcome.NOT_SETTLED, f"the tool did not reach the path's end within {self.settle_timeout:g} s "
                         f"({np.linalg.norm(self.tcp_path[-1, :3] - position) * 1000:.0f} mm away)", measured)
                return None
        return CartesianTarget(pose, twist, self._stiffness)
