"""A motion that presses: the certified path held by Cartesian impedance, the contact force along the tool axis controlled (seed 003).

`HybridTracker` is a `CompliantTracker` (rule 7's tube, force, torque, speed and clearance bounds,
checked every cycle) whose plan carries a contact force f_d(t) [N] along the tool's z axis. Along
that axis, each cycle, it is in one of three modes (`ContactMode`):

* **air** (no force wanted): impedance around the path on every axis. When the tool lifts off, the
  offset it had along its axis from the path (a surface lower than taught) is carried and faded
  out over `HybridSettings.liftoff_fade_s`, so the reference does not jump.
* **contact** (force wanted and measured): the axis is force-controlled (stiffness 0 there); the
  force commanded is f_d + k_p e + k_i ∫e with e = f_d − f_measured, clamped to [0, the limit].
  The integrator is reset at every switch.
* **approach** (force wanted and rising, no contact measured, and the path going no further
  toward the surface within `LOOK_AHEAD_S`): the tool moves along its axis at
  `HybridSettings.approach_speed` and the plan's time waits; if it has travelled
  `HybridSettings.approach_travel_m` beyond the path without finding the surface, the run ends.
  While the path still leads the tool toward the surface, the tool follows it in the air (the
  learned force rises a little before the touch-down it belongs to), and a force that falls
  without contact is a lift-off, not a surface to look for.

Contact is measured on the force low-passed over `HybridSettings.force_filter_s` (a contact at
2 ms steps comes and goes), with hysteresis: it begins above ``contact_on_n`` and ends below
``contact_off_n``. The plan's time advances at 1 − min(1, (e − e₀)/(e₁ − e₀)) of its rate, e the
position error (across the tool axis while pressing): an arm held by a person waits, and a steady
impedance offset below e₀ (the dead zone) does not slow every run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinteach_gui.backends.protocol import CartesianTarget, RobotState
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.ranges import check_ranges
from kinteach_gui.core.transforms import quaternion_to_matrix
from kinteach_gui.engine.events import ContactMode, ContactSnapshot, RunOutcome
from kinteach_gui.engine.tracker import CompliantTracker
from kinteach_gui.motion.contact_force import pressing_force, tool_axes


#: Force is wanted before the path reaches the surface (a learned force rises a little early): while the path goes on
#: toward the surface by more than `DESCENT_M` within `LOOK_AHEAD_S`, the surface is still ahead, not missing.
LOOK_AHEAD_S = 0.3
DESCENT_M = 0.002


@dataclass(frozen=True)
class HybridSettings:
    """The hybrid controller's parameters (SPEC §3, "Force teaching").

    Attributes
    ----------
    stiffness : (6,) tuple [N/m ×3, N m/rad ×3]
        Along the tool's axes (x, y, z, then rotations); z is ignored while force-controlled.
    force_gain : float [N/N]
        k_p of the force loop.
    force_integral : float [1/s]
        k_i of the force loop.
    force_loop : bool
        False: the force is commanded as planned, without measuring it (for comparison).
    wanted_n : float [N]
        A planned force above this asks for contact.
    contact_on_n, contact_off_n : float [N]
        Contact begins above the first, ends below the second (hysteresis).
    approach_speed : float [m/s]
        Along the tool axis while looking for the surface.
    approach_travel_m : float [m]
        How far beyond the path the tool may look for it.
    approach_force_n : float [N]
        What the approach pushes with (at least the planned force): the controller moves the tool at
        ``approach_speed`` when nothing resists, if the force is large enough to overcome its
        damping; touching, the tool presses with it until the force loop takes over.
    liftoff_fade_s : float [s]
        The offset along the axis at lift-off fades out over this time.
    force_filter_s : float [s]
        Time constant of the measured force's low-pass filter (0: none).
    stall_start_m, stall_full_m : float [m]
        The plan's time slows from a position error of the first and stops at the second.
    """

    stiffness: tuple[float, ...] = (2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0)
    force_gain: float = 0.5
    force_integral: float = 8.0
    force_loop: bool = True
    wanted_n: float = 0.5
    contact_on_n: float = 0.5
    contact_off_n: float = 0.2
    approach_speed: float = 0.02
    approach_travel_m: float = 0.03
    approach_force_n: float = 5.0
    liftoff_fade_s: float = 0.3
    force_filter_s: float = 0.01
    stall_start_m: float = 0.0015
    stall_full_m: float = 0.005

    def __post_init__(self) -> None:
        stiffness = tuple(float(v) for v in self.stiffness)
        if len(stiffness) != 6 or not all(math.isfinite(v) and 0 < v <= 1e4 for v in stiffness):
            raise InputError(f"the hybrid stiffness needs 6 values in (0, 1e4] (N/m ×3, N m/rad ×3), got {self.stiffness}")
        object.__setattr__(self, "stiffness", stiffness)
        ranges = (("force_gain", 0.0, 5.0), ("force_integral", 0.0, 100.0), ("wanted_n", 0.05, 20.0),
                  ("contact_on_n", 0.05, 20.0), ("contact_off_n", 0.0, 20.0), ("approach_speed", 0.001, 0.1),
                  ("approach_travel_m", 0.001, 0.1), ("approach_force_n", 0.1, 50.0), ("liftoff_fade_s", 0.0, 5.0),
                  ("force_filter_s", 0.0, 0.5), ("stall_start_m", 0.0, 0.05), ("stall_full_m", 0.001, 0.1))
        check_ranges(self, ranges, "the hybrid controller's")
        if self.contact_off_n >= self.contact_on_n:
            raise InputError(f"contact must end below the force it begins at: contact_off_n {self.contact_off_n:g} N "
                             f"is not below contact_on_n {self.contact_on_n:g} N")
        if self.stall_full_m <= self.stall_start_m:
            raise InputError("the plan's time must stop (stall_full_m) at a larger error than it starts slowing (stall_start_m)")
        if not isinstance(self.force_loop, bool):
            raise InputError(f"force_loop is true or false, got {self.force_loop!r}")


class HybridTracker(CompliantTracker):
    """Streams a certified path with its contact force; see the module's description.

    Parameters are `CompliantTracker`'s, and ``settings`` (`HybridSettings`). The plan's
    ``force`` (N,) [N] is the contact force wanted at each sample.
    """

    def __init__(self, *args, settings: HybridSettings | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.plan.force is None:
            raise InputError("a hybrid run needs a plan with a contact force")
        self.settings = settings or HybridSettings()
        self.mode = ContactMode.AIR
        self.force_wanted = 0.0  # f_d this cycle [N]
        self.force_measured = 0.0  # [N], pressing positive
        self.force_commanded = 0.0  # [N]
        self._integral = 0.0
        self._in_contact = False
        self._approach_from: np.ndarray | None = None  # where the approach began, (3,) [m]
        self._offset = np.zeros(3)  # along the tool axis at lift-off [m]
        self._lifted_at: float | None = None
        self._hybrid_stiffness = np.array(self.settings.stiffness)

    def snapshot(self) -> ContactSnapshot:
        return ContactSnapshot(self.mode, self.force_wanted, self.force_commanded, self.force_measured)

    def _wanted(self, t: float) -> float:
        return float(np.interp(t, self.plan.times, self.plan.force))

    def step(self, measured: RobotState) -> CartesianTarget | None:
        s = self.settings
        position = measured.tcp_pose[:3]
        reference = self._last_pose
        axis = tool_axes(reference[None])[0]
        error = reference[:3] - position
        raw = float(pressing_force(measured.tcp_pose[None], measured.wrench[None])[0])
        if not math.isfinite(raw):
            self.end(RunOutcome.TUBE, f"the force sensor reported {measured.wrench.tolist()}, not a number, at plan time "
                     f"{self.t_plan - self.plan.times[0]:.2f} s: the force cannot be controlled", measured)
            return None
        share = 1.0 if s.force_filter_s <= 0 or self.cycles == 0 else self.dt / (s.force_filter_s + self.dt)
        self.force_measured += share * (raw - self.force_measured)
        self._in_contact = self.force_measured > (s.contact_off_n if self._in_contact else s.contact_on_n)
        self.force_wanted = self._wanted(self.t_plan)
        if self.force_wanted <= s.wanted_n:
            mode = ContactMode.AIR
        elif self._in_contact:
            mode = ContactMode.CONTACT
        elif self.mode is ContactMode.APPROACH:
            mode = ContactMode.APPROACH
        else:
            rising = self._wanted(self.t_plan + self.dt) >= self.force_wanted
            mode = ContactMode.APPROACH if rising and self._descent_ahead(reference, axis) <= DESCENT_M else ContactMode.AIR
        if mode is not self.mode:
            self._switch(mode, measured, reference, axis)
        offset = self._faded_offset(measured.t)  # the lift-off offset still carried (0 once faded)
        # Along the tool axis the force decides where the tool is: while pressing, only the error across it counts.
        counted = error - (error @ axis) * axis if mode is not ContactMode.AIR else error + offset
        self._account(counted, measured)
        breach = self.breach(measured)
        if breach is not None:
            self.end(RunOutcome.TUBE, f"{breach} at plan time {self.t_plan - self.plan.times[0]:.2f} s", measured)
            return None
        if mode is ContactMode.APPROACH:
            travelled = float((position - self._approach_from) @ axis)
            if travelled > s.approach_travel_m:
                self.end(RunOutcome.TUBE, f"no contact found: the tool moved {travelled * 1000:.0f} mm along its axis "
                         f"looking for the surface (at most {s.approach_travel_m * 1000:.0f} mm) at plan time "
                         f"{self.t_plan - self.plan.times[0]:.2f} s", measured)
                return None
            rate = 0.0  # the plan waits for the surface
        else:
            e = float(np.linalg.norm(counted))
            rate = 1.0 - min(1.0, max(0.0, (e - s.stall_start_m) / (s.stall_full_m - s.stall_start_m)))
        target = self._advance(measured, reference, rate)
        if target is None:
            return None
        pose = np.array(target.pose)
        frame = quaternion_to_matrix(pose[3:])
        if mode is ContactMode.AIR:
            pose[:3] += offset
            self.force_commanded = 0.0
            return CartesianTarget(pose, target.twist, self._hybrid_stiffness, frame)
        if mode is ContactMode.APPROACH:
            self.force_commanded = min(max(self.force_wanted, s.approach_force_n), self.limits.max_force_n)
            return CartesianTarget(pose, target.twist, self._hybrid_stiffness, frame, force_axis=2,
                                   force=self.force_commanded, max_speed=s.approach_speed)
        difference = self.force_wanted - self.force_measured
        command = self.force_wanted
        if s.force_loop:
            self._integral += difference * self.dt
            command += s.force_gain * difference + s.force_integral * self._integral
        self.force_commanded = float(np.clip(command, 0.0, self.limits.max_force_n))
        if self.force_commanded != command and s.force_loop:  # clamped: the integrator stops winding up
            self._integral -= difference * self.dt
        return CartesianTarget(pose, target.twist, self._hybrid_stiffness, frame, force_axis=2,
                               force=self.force_commanded, max_speed=s.approach_speed)

    def _descent_ahead(self, reference: np.ndarray, axis: np.ndarray) -> float:
        """How much further [m] the path goes along the tool axis (toward the surface) within `LOOK_AHEAD_S`."""
        times = self.plan.times
        i = int(np.searchsorted(times, self.t_plan))
        j = int(np.searchsorted(times, self.t_plan + LOOK_AHEAD_S)) + 1
        return float(np.max((self.tcp_path[i:j, :3] - reference[:3]) @ axis, initial=0.0))

    def _switch(self, mode: ContactMode, measured: RobotState, reference: np.ndarray, axis: np.ndarray) -> None:
        self._integral = 0.0
        position = measured.tcp_pose[:3]
        if mode is ContactMode.APPROACH:
            self._approach_from = position.copy()
        if mode is ContactMode.AIR and self.mode is not ContactMode.AIR:
            self._offset = ((position - reference[:3]) @ axis) * axis  # lift off from where the surface was
            self._lifted_at = measured.t
        self.mode = mode

    def _faded_offset(self, t: float) -> np.ndarray:
        if self._lifted_at is None:
            return np.zeros(3)
        fade = self.settings.liftoff_fade_s
        f = 1.0 if fade <= 0 else min(1.0, (t - self._lifted_at) / fade)
        if f >= 1.0:
            self._lifted_at = None
            return np.zeros(3)
        return self._offset * (1.0 - (3 * f * f - 2 * f**3))

