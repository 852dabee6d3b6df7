"""A refinement run: the robot holds a certified path compliantly and a person corrects it by pushing.

`RefinementTracker` is a `CompliantTracker` (the same tube, force, torque, speed and clearance
bounds of rule 7, checked every cycle) whose reference does not run on the clock:

* **Phase from the push.** The force along the path's tangent t (a look-ahead chord of the
  refined path, defined when the reference is at rest; see `RefinementTracker.tangent`) moves the progress u forward or back:
  ν = k₁ sign(F·t) max(0, |F·t| − dead band), |ν| ≤ ν_max, du/dt = ν / T (T the plan's
  duration), the reference's TCP speed kept below the refinement limit.
* **Compliant across, stiff along.** The impedance frame is (t, n, b) with stiffness
  3000 / 500 / 500 N/m: pushing across deflects the tool, pushing along moves the phase.
* **Refine path** (`RefineMode.PATH`): at ~100 Hz the displacement across the path, d − (d·t)t
  between the measured TCP and the refined reference, updates the correction by RLS
  (`RecursiveRefiner`); the covariance is reset when the push changes direction. The refined
  reference never leaves the tube (its correction is clipped short of the tube's radius).
* **Teach speed** (`RefineMode.SPEED`): nothing is learned about the path; the samples of
  (u, ν) are kept for `SpeedProfile.fit`.
* **Inspect** (`RefineMode.INSPECT`): nothing is learned; the path is felt through the
  stiffness across it.

A pass ends when the reference comes within `PASS_END_M` of the end it was heading for. The run ends when its owner says so
(`finish`), when no one has pushed for `RefineSettings.idle_timeout_s`, or at any breach.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from kinteach_gui.backends.protocol import CartesianTarget, RobotState
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.ranges import check_ranges
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.events import RefinementSnapshot, RefineMode, RunKind, RunOutcome, RunResult
from kinteach_gui.engine.gate import MAX_CONTACT_SPEED, CompliantLimits
from kinteach_gui.engine.tracker import CompliantTracker
from kinteach_gui.motion.refinement import FORGETTING, RESET_COVARIANCE, PathGeometry, RecursiveRefiner, across, unit

#: The RLS runs at this rate [Hz] (SPEC: ~100 Hz; every cycle at 500 Hz would only weigh near samples more).
UPDATE_HZ = 100.0
#: The refined reference stays this far inside the tube [m], so a push at its edge does not end the run.
TUBE_MARGIN_M = 0.01
#: The reference's TCP speed while refining [m/s], below rule 7's limit on the measured speed.
REFERENCE_SPEED = 0.8 * MAX_CONTACT_SPEED
#: At a turn-back, the reference steps to the other leg where that passes within this distance [m] (`_through_turn`).
TURN_SNAP_M = 0.003
#: The refined path's tangent is a chord this long in space [m] (see `RefinementTracker.tangent`).
TANGENT_CHORD_M = 0.015
#: Inspection: a modification ends when the tool has been back within r/2 of the path this long [s].
RETURN_S = 0.5
#: A pass ends when the reference comes this close to the end it heads for [m] (a push along leads it by F/k).
PASS_END_M = 0.01
SNAPSHOT_EVERY = 10
#: Speed samples a run keeps (a minute at 100 Hz; a longer speed pass keeps every second one, then every fourth…).
SPEED_SAMPLES = 6000
#: Passes that can be undone (the weights before the run always can be gone back to).
UNDO_PASSES = 50
#: The bounds a refinement's path is certified with (rule 7): a 50 mm tube, 60 N, 10 N m, 0.25 m/s.
REFINE_LIMITS = CompliantLimits(tube_m=0.05, max_force_n=60.0, max_torque_nm=10.0)  # cycles (50 Hz at 500 Hz): what the screens see


@dataclass(frozen=True)
class RefineSettings:
    """The gains of a refinement run (SPEC §3, "Incremental refinement").

    Attributes
    ----------
    mode : RefineMode
    phase_gain : float [1/N]
        k₁: ν per newton pushed along the path beyond the dead band.
    dead_band_n : float [N]
    max_nu : float
        |ν| ≤ this.
    stiffness_along, stiffness_across : float [N/m]
    stiffness_rotation : float [N m/rad]
    n_bases : int
        Bases of the correction over the progress.
    forgetting : float
        λ of the RLS.
    learning_gain : float
        K_l: 1 copies the displacement into the path.
    idle_timeout_s : float [s]
        The run ends after this long without a push.
    fixture_stiffness : float [N/m]
        Inspection: k_vf of the virtual fixture F = −k_vf e exp(−‖e‖² / 2r²) toward the path.
    fixture_radius_m : float [m]
        r: the fixture pulls hardest at r (k_vf r e^-½) and counts as pushed through beyond 2r. SPEC's 30 mm
        would put that at 60 mm, outside the 50 mm tube a refinement is certified with; 20 mm keeps it inside.
    admittance_mass, admittance_damping : float [kg, N s/m]
        Inspection: the push along the path drives the arc speed as m v̇ + b v = F (10 N → 0.1 m/s).
    """

    mode: RefineMode = RefineMode.PATH
    phase_gain: float = 0.1
    dead_band_n: float = 2.0
    max_nu: float = 1.5
    stiffness_along: float = 3000.0
    stiffness_across: float = 500.0
    stiffness_rotation: float = 200.0
    n_bases: int = 50
    forgetting: float = FORGETTING
    learning_gain: float = 1.0
    idle_timeout_s: float = 120.0
    fixture_stiffness: float = 500.0
    fixture_radius_m: float = 0.02
    admittance_mass: float = 5.0
    admittance_damping: float = 100.0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", RefineMode(self.mode))
        except ValueError:
            raise InputError(f"unknown refinement mode {self.mode!r}; valid: {', '.join(m.value for m in RefineMode)}") from None
        ranges = (("phase_gain", 1e-3, 1.0), ("dead_band_n", 0.0, 20.0), ("max_nu", 0.05, 1.5),
                  ("stiffness_along", 100.0, 1e4), ("stiffness_across", 50.0, 1e4), ("stiffness_rotation", 5.0, 1e3),
                  ("forgetting", 0.9, 1.0), ("learning_gain", 0.0, 2.0), ("idle_timeout_s", 1.0, 3600.0),
                  ("fixture_stiffness", 10.0, 5000.0), ("fixture_radius_m", 0.005, 0.04), ("admittance_mass", 0.5, 50.0),
                  ("admittance_damping", 5.0, 1000.0))
        check_ranges(self, ranges, "the refinement's")
        if isinstance(self.n_bases, bool) or not isinstance(self.n_bases, int) or not 2 <= self.n_bases <= 200:
            raise InputError(f"the refinement needs 2 to 200 basis functions, got {self.n_bases!r}")


class RefinementTracker(CompliantTracker):
    """Streams a refinement run (`RunKind.REFINE`); see the module's description.

    Parameters
    ----------
    tcp_path : (N, 7) array
        The certified path's TCP poses at the plan's samples.
    settings : RefineSettings
    """

    def __init__(self, run_id: int, plan: JointPlan, tcp_path: np.ndarray, limits: CompliantLimits,
                 settings: RefineSettings, rate_hz: float, clearance_at, clearance_m: float) -> None:
        super().__init__(run_id, plan, tcp_path, limits, 1.0, rate_hz, clearance_at, clearance_m)
        self.kind = RunKind.REFINE
        self.settings = settings
        self.mode = settings.mode
        times = plan.times
        self.duration = float(times[-1] - times[0])
        if self.duration <= 0:
            raise InputError("a refinement needs a path that takes time")
        self.u_samples = (times - times[0]) / self.duration
        self.geometry = PathGeometry(self.u_samples, tcp_path[:, :3])
        self.chords = PathGeometry(self.u_samples, tcp_path[:, :3], TANGENT_CHORD_M) \
            if self.geometry.length >= 2 * TANGENT_CHORD_M else self.geometry
        self.refiner = RecursiveRefiner(3, settings.n_bases, settings.forgetting, RESET_COVARIANCE)
        self.u = 0.0
        self.nu = 0.0
        self._last_sign = 0
        self.passes = 0
        self._heading = 1  # the end the present pass goes to
        self.history: list[np.ndarray] = [_frozen(self.refiner.weights_)]
        self._speed = np.empty((SPEED_SAMPLES, 2))  # (u, ν) of the speed pass: bounded (see `_keep_speed`)
        self._speed_count = 0
        self._speed_stride = 1
        self._speed_seen = 0
        self._update_every = max(1, int(round(rate_hz / UPDATE_HZ)))
        self._idle_since: float | None = None
        self._limit = limits.tube_m - TUBE_MARGIN_M
        self.displacement = 0.0
        self._finish_reason: str | None = None
        self._arc_speed = 0.0  # [m/s] along the path, inspection's admittance
        self._modifying_from: float | None = None  # inspection: the progress where the fixture was pushed through
        self._penetrated_at: float | None = None
        self._back_since: float | None = None
        self.segments: list[tuple[float, float]] = []  # (from, to) progress of the segments modified in inspection

    # -------------------------------------------------------- commands
    def finish(self) -> None:
        """End the run after this cycle (the passes so far are the result)."""
        self._finish_reason = f"refinement finished after {self.passes} pass{'es' if self.passes != 1 else ''}"

    def undo(self) -> None:
        """Back to the weights before the last completed pass (before the run, if none)."""
        if len(self.history) > 1:
            self.history.pop()
            self.passes -= 1
        self.refiner.restore(self.history[-1])

    def set_mode(self, mode: RefineMode) -> None:
        self.mode = RefineMode(mode)
        self.refiner.reset_covariance()

    # ------------------------------------------------------ the path
    def correction(self, u: float) -> np.ndarray:
        """The refined path's offset from the certified one at ``u`` (3,) [m], clipped inside the tube."""
        c = self.refiner.correction(u)
        size = float(np.linalg.norm(c))
        return c if size <= self._limit else c * (self._limit / size)

    def _certified(self, u: float) -> np.ndarray:
        return self._pose(self.plan.times[0] + u * self.duration)

    def reference_at(self, u: float) -> np.ndarray:
        """The refined reference pose (7,) at progress ``u``."""
        pose = self._certified(u)
        pose[:3] += self.correction(u)
        return pose

    def tangent(self, u: float) -> np.ndarray:
        """The refined path's unit tangent (3,) at ``u`` (forward), from a look-ahead chord (defined at rest).

        Where the path turns back on itself (a pick), the way in up to the turn and the way out after it: a push
        on past the turn holds the reference there, as at a wall (`_through_turn` lets a push the other way
        carry on along the path rather than back the way it came).

        Elsewhere the chord of the refined path over `TANGENT_CHORD_M` in space, so that a bent stretch is
        pushed along its new way. Not over 5 mm: a tangent of the refined path turns with what is learned,
        and a push along it then leaves part of the impedance's lag (4 mm at 12 N) across it, which is learned
        in turn; over 5 mm that loop gains ~0.8 (seen on a pick-and-place resting at its start: in 0.7 s the
        tangent had turned round and the person's push ran the phase back), over 15 mm ~0.25. a tangent of the refined path turns with what is learned,
        """
        cusp = self.chords.cusp_at(u)
        if cusp is not None:  # where the path turns back: the way in before the turn, the way out after it
            return cusp.into if u < cusp.turn else cusp.out
        first, last = self.chords.chord(u)
        chord = unit(self.geometry.point_at(last) - self.geometry.point_at(first)
                     + self.correction(last) - self.correction(first))
        return chord if chord is not None else np.array([1.0, 0.0, 0.0])

    # ------------------------------------------------------- each cycle
    def step(self, measured: RobotState) -> CartesianTarget | None:
        position = measured.tcp_pose[:3]
        reference = self._last_pose if self.cycles else self.reference_at(0.0)
        self._account(reference[:3] - position, measured)
        breach = self.breach(measured)
        if breach is not None:
            self.end(RunOutcome.TUBE, f"{breach} at {self.u * 100:.0f} % of the path", measured)
            return None
        if self._finish_reason is not None:
            self.end(RunOutcome.COMPLETED, self._finish_reason, measured)
            return None
        settings = self.settings
        self._through_turn(measured.wrench[:3])
        t = self.tangent(self.u)
        along = float(measured.wrench[:3] @ t)
        beyond = max(0.0, abs(along) - settings.dead_band_n)
        nu = min(settings.max_nu, settings.phase_gain * beyond) * math.copysign(1.0, along)
        if self.mode is RefineMode.INSPECT:
            nu = self._admittance(along)
        if beyond == 0.0:
            nu = 0.0 if self.mode is not RefineMode.INSPECT else nu
            self._idle_since = measured.t if self._idle_since is None else self._idle_since
            if measured.t - self._idle_since >= settings.idle_timeout_s:
                self.end(RunOutcome.COMPLETED, f"no push for {settings.idle_timeout_s:g} s: refinement ended after "
                         f"{self.passes} pass{'es' if self.passes != 1 else ''}", measured)
                return None
        else:
            self._idle_since = None
        sign = int(np.sign(nu))
        if sign and sign != self._last_sign:
            if self._last_sign:
                self.refiner.reset_covariance()  # a new direction learns as fast as the first
            self._last_sign = sign
        du = nu * self.dt / self.duration
        path_speed = self.geometry.speed_along(self.u) * abs(du) / self.dt
        if path_speed > REFERENCE_SPEED:
            du *= REFERENCE_SPEED / path_speed
        self.nu = du * self.duration / self.dt
        u = min(1.0, max(0.0, self.u + du))
        # A pass ends near the end it was heading for: a path that ends at rest covers its last
        # millimetres in a long stretch of progress, and a person turns round where the path ends, not where time does.
        arc = self.geometry.arc_at(u)
        if (self._heading > 0 and arc >= self.geometry.length - PASS_END_M) or \
                (self._heading < 0 and arc <= PASS_END_M):
            self._heading = -self._heading
            self.passes += 1
            self.history.append(_frozen(self.refiner.weights_))
            if len(self.history) > UNDO_PASSES + 1:  # the weights before the run stay, the oldest passes go
                del self.history[1]
        before = self.reference_at(self.u)  # the refined path where the reference is (no fixture)
        off = across(position - before[:3], t)
        if self.mode is RefineMode.INSPECT:
            self._watch_fixture(off, measured.t)
        if self.cycles % self._update_every == 0:
            self._learn(off)
            before = self.reference_at(self.u)
        # The feed-forward velocity is the path's own, at the weights of now: a learning step moves the reference
        # but is no motion to damp toward, or the arm's damping across the path would vanish while it learns
        # (the reference chasing the tool), and the person's push alone would set it swinging.
        self.u = u
        self.t_plan = self.plan.times[0] + u * self.duration
        pose = self.reference_at(u)
        twist = np.zeros(6)
        twist[:3] = (pose[:3] - before[:3]) / self.dt
        if self.mode is RefineMode.INSPECT and self._modifying_from is None:
            pose[:3] += self._fixture_offset(off)
        self._last_pose = pose
        return CartesianTarget(pose, twist, self._stiffness_of(settings), self._frame(t))

    def _through_turn(self, force: np.ndarray) -> None:
        """At a turn-back (a pick: down, then up the same way) the two legs lie on each other: a push up on the
        way in would run the reference back up the way in (backward), where the person means to go on up the
        way out. So when the reference travels forward on the way in, and the push is along the way out (and
        against the way in), it steps across to the point of the way out where it stands (within
        `TURN_SNAP_M`: no jump in space); backward, the other way round."""
        cusp = self.chords.cusp_at(self.u)
        if cusp is None or self._last_sign == 0:
            return
        push = self.settings.dead_band_n
        forward = self._last_sign > 0 and self.u < cusp.turn and force @ cusp.out > push and force @ cusp.into < 0
        backward = self._last_sign < 0 and self.u > cusp.turn and force @ cusp.into < -push and force @ cusp.out > 0
        if not (forward or backward):
            return
        u = self.u_samples
        other = (u > cusp.turn) & (u <= cusp.end) if forward else (u >= cusp.start) & (u < cusp.turn)
        if not np.any(other):
            return
        here = self.geometry.point_at(self.u)
        candidates = np.flatnonzero(other)
        gaps = np.linalg.norm(self.geometry.positions[candidates] - here, axis=1)
        nearest = int(np.argmin(gaps))
        if gaps[nearest] <= TURN_SNAP_M:
            self.u = float(u[candidates[nearest]])

    def _learn(self, off: np.ndarray) -> None:
        self.displacement = float(np.linalg.norm(off))
        if self.mode is RefineMode.PATH or self._modifying_from is not None:
            self.refiner.update(self.u, off, self.settings.learning_gain)
        elif self.mode is RefineMode.SPEED and self.nu != 0.0:
            self._keep_speed(self.u, self.nu)

    def _keep_speed(self, u: float, nu: float) -> None:
        """Keep a speed sample, within `SPEED_SAMPLES`: when the buffer is full, every other sample goes and from
        then on every other one is kept (a long speed pass keeps its whole length, more sparsely)."""
        self._speed_seen += 1
        if self._speed_seen % self._speed_stride:
            return
        if self._speed_count == SPEED_SAMPLES:
            self._speed[:SPEED_SAMPLES // 2] = self._speed[1::2]
            self._speed_count = SPEED_SAMPLES // 2
            self._speed_stride *= 2
        self._speed[self._speed_count] = (u, nu)
        self._speed_count += 1

    # ----------------------------------------------------- inspection
    def _fixture_offset(self, off: np.ndarray) -> np.ndarray:
        """Where to put the reference, across the path, so that the impedance pushes with the fixture's force
        F = −k_vf e exp(−‖e‖² / 2r²) at the tool's offset ``off`` = e (3,) [m]."""
        settings = self.settings
        pull = settings.fixture_stiffness * math.exp(-float(off @ off) / (2.0 * settings.fixture_radius_m**2))
        return off * (1.0 - pull / settings.stiffness_across)

    def _admittance(self, along: float) -> float:
        """Inspection's phase: the push along the path ``along`` [N] drives an arc-length admittance m v̇ + b v = F;
        returns ν (the factor on the plan's speed that gives that arc speed here)."""
        settings = self.settings
        self._arc_speed += (along - settings.admittance_damping * self._arc_speed) / settings.admittance_mass * self.dt
        self._arc_speed = float(np.clip(self._arc_speed, -REFERENCE_SPEED, REFERENCE_SPEED))
        per_u = max(self.geometry.speed_along(self.u), 1e-6)  # m per unit progress
        return float(np.clip(self._arc_speed / per_u * self.duration, -settings.max_nu, settings.max_nu))

    def _watch_fixture(self, off: np.ndarray, t: float) -> None:
        """Beyond 2r the fixture counts as pushed through: the segment from here is modified (learned) until the
        tool is back within r/2 for `RETURN_S`."""
        size, radius = float(np.linalg.norm(off)), self.settings.fixture_radius_m
        if self._modifying_from is None:
            if size > 2.0 * radius:
                self._modifying_from = self.u
                self._penetrated_at = t
                self.refiner.reset_covariance()
            return
        if size < 0.5 * radius:
            self._back_since = t if self._back_since is None else self._back_since
            if t - self._back_since >= RETURN_S:
                low, high = sorted((self._modifying_from, self.u))
                self.segments.append((low, high))
                self._modifying_from = self._back_since = None
        else:
            self._back_since = None

    @staticmethod
    def _stiffness_of(settings: RefineSettings) -> np.ndarray:
        rotation = settings.stiffness_rotation
        return np.array([settings.stiffness_along, settings.stiffness_across, settings.stiffness_across,
                         rotation, rotation, rotation])

    @staticmethod
    def _frame(t: np.ndarray) -> np.ndarray:
        """(t, n, b) as columns: t the tangent, n and b any two unit vectors across it."""
        helper = np.array([0.0, 0.0, 1.0]) if abs(t[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        n = np.cross(t, helper)
        n /= np.linalg.norm(n)
        return np.column_stack([t, n, np.cross(t, n)])

    @property
    def commanded(self) -> None:
        return None

    @property
    def progress(self) -> float:
        return self.u

    def result(self, faults: tuple[str, ...] = ()) -> RunResult:
        return dataclasses.replace(super().result(faults), refinement=self.snapshot())

    def snapshot(self) -> RefinementSnapshot:
        open_segment = () if self._modifying_from is None else ((self._modifying_from, self.u),)
        return RefinementSnapshot(self.run_id, self.mode, self.u, self.nu, self.passes, self.refiner.weights_.copy(),
                                  tuple(self.history),  # read-only arrays, never changed once kept
                                  self._speed[:self._speed_count].copy(), self.displacement,
                                  tuple(self.segments) + open_segment,
                                  self._modifying_from is not None, self._penetrated_at)


def _frozen(weights: np.ndarray) -> np.ndarray:
    """A read-only copy of ``weights``: kept in the history and handed out in snapshots without copying again."""
    kept = weights.copy()
    kept.setflags(write=False)
    return kept
