"""A motion that presses: the certified path held by Cartesian impedance, with its contact force along the tool axis
either controlled (seed 003, `HybridTracker`) or left to a soft axis (seed 004, `SoftAxisTracker`).

`HybridTracker` is a `CompliantTracker` (rule 7's tube, force, torque, speed and clearance bounds,
checked every cycle) whose plan carries a contact force f_d(t) [N] along the tool's z axis. Along
that axis, each cycle, it is in one of three modes (`ContactMode`):

* **air** (no force wanted): impedance around the path on every axis. When the tool lifts off, the
  offset it had along its axis from the path (a surface lower than taught) is carried and faded
  out over `HybridSettings.liftoff_fade_s`, so the reference does not jump.
* **contact** (force wanted and measured): the axis is force-controlled (stiffness 0 there); the
  force commanded is f_d + k_p e + k_i ∫e with e = f_d − f_measured, clamped to [0, the limit].
  The integrator is reset at every switch. A surface higher than taught, touched where no force
  is wanted yet and keeping the tool more than ``stall_start_m`` (and at most ``approach_travel_m``)
  short of its path, is contact too: the tool rests on it with `RESTING_N` (pressed by the path's
  stiffness it would stall the plan, or strike it) until the path comes up off it or the plan wants
  more. Held back further, the tool stalls the plan as before.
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

`SoftAxisTracker` has no force loop: the tool axis is a soft spring (`SoftAxisSettings`, 100 N/m) whose
reference lies f_d(t)/k deeper than the taught path, so on the taught surface it presses with the taught force, and
a surface higher or lower by Δh changes the force by only about k·Δh (1.5 N for 15 mm, where the 2000 N/m of a stiff
axis would give 30). The force is measured only to be shown and bounded.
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
#: [N] Where a surface higher than taught stops the tool before the plan wants force, the tool rests on it with this
#: force (at least twice `HybridSettings.contact_on_n`: held in contact, not pressed into it by the path's impedance)
#: until the plan wants more.
RESTING_N = 1.0
#: [N/m] The softest soft axis: its reference lies f/k beyond the path (10 N at 50 N/m: 0.2 m).
MIN_SOFT_STIFFNESS = 50.0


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
        ranges = (("force_gain", 0.0, 5.0), ("force_integral", 0.0, 100.0), ("wanted_n", 0.05, 20.0),
                  ("approach_speed", 0.001, 0.1), ("approach_travel_m", 0.001, 0.1), ("approach_force_n", 0.1, 50.0),
                  ("liftoff_fade_s", 0.0, 5.0))
        _check_settings(self, ranges, "the hybrid controller's")
        if not isinstance(self.force_loop, bool):
            raise InputError(f"force_loop is true or false, got {self.force_loop!r}")


@dataclass(frozen=True)
class SoftAxisSettings:
    """The soft-axis variant's parameters (SPEC §3, "Hybrid execution on a soft surface"; seed 004).

    Attributes
    ----------
    stiffness : (6,) tuple [N/m ×3, N m/rad ×3]
        Along the tool's axes (x, y, z, then rotations); z, toward the surface, is the soft one.
    contact_on_n, contact_off_n : float [N]
        The mode shown is contact above the first, air below the second (it changes nothing in the control).
    force_filter_s : float [s]
        Time constant of the measured force's low-pass filter (0: none).
    stall_start_m, stall_full_m : float [m]
        The plan's time slows from a position error across the tool axis of the first and stops at the second.
    approach_speed : float [m/s]
        In the air, the reference's offset toward the surface grows at most this fast (a surface lower than taught
        is approached as slowly as the force loop approaches it).
    search_travel_m, search_time_s : float [m, s]
        Where force is wanted and none is measured, the tool may go this far beyond the path along its axis, for
        this long, before the run ends (the surface is missing or much lower than taught).
    """

    stiffness: tuple[float, ...] = (1000.0, 1000.0, 100.0, 300.0, 300.0, 300.0)
    contact_on_n: float = 0.5
    contact_off_n: float = 0.2
    force_filter_s: float = 0.01
    stall_start_m: float = 0.0015
    stall_full_m: float = 0.005
    approach_speed: float = 0.02
    search_travel_m: float = 0.03
    search_time_s: float = 1.5

    def __post_init__(self) -> None:
        _check_settings(self, (("approach_speed", 0.001, 0.1), ("search_travel_m", 0.001, 0.1),
                               ("search_time_s", 0.1, 10.0)), "the soft axis's")
        soft = self.stiffness[2]
        if soft < MIN_SOFT_STIFFNESS:
            raise InputError(f"the soft axis needs at least {MIN_SOFT_STIFFNESS:g} N/m (its reference lies f/k deeper than "
                             f"the path: at {soft:g} N/m, 1 N is {1000 / soft:.3g} mm), got {soft:g}")


def _check_settings(settings, ranges: tuple, what: str) -> None:
    """What `HybridSettings` and `SoftAxisSettings` share: 6 stiffnesses (stored as floats), the contact hysteresis,
    the filter and the stall's bounds, checked with their own ``ranges`` ((name, low, high), ...)."""
    stiffness = tuple(float(v) for v in settings.stiffness)
    if len(stiffness) != 6 or not all(math.isfinite(v) and 0 < v <= 1e4 for v in stiffness):
        raise InputError(f"{what} stiffness needs 6 values in (0, 1e4] (N/m ×3, N m/rad ×3), got {settings.stiffness}")
    object.__setattr__(settings, "stiffness", stiffness)
    shared = (("contact_on_n", 0.05, 20.0), ("contact_off_n", 0.0, 20.0), ("force_filter_s", 0.0, 0.5),
              ("stall_start_m", 0.0, 0.05), ("stall_full_m", 0.001, 0.1))
    check_ranges(settings, shared + tuple(ranges), what)
    if settings.contact_off_n >= settings.contact_on_n:
        raise InputError(f"contact must end below the force it begins at: contact_off_n {settings.contact_off_n:g} N "
                         f"is not below contact_on_n {settings.contact_on_n:g} N")
    if settings.stall_full_m <= settings.stall_start_m:
        raise InputError("the plan's time must stop (stall_full_m) at a larger error than it starts slowing (stall_start_m)")


class PressingTracker(CompliantTracker):
    """What both ways of pressing share: the plan's force f_d(t), the measured force low-passed (a sensor that
    reports no number ends the run), and the mode shown (`snapshot`).

    Parameters are `CompliantTracker`'s; the plan's ``force`` (N,) [N] is the contact force wanted at each sample.
    """

    def __init__(self, *args, force_filter_s: float, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.plan.force is None:
            raise InputError("a motion that presses needs a plan with a contact force")
        self.mode = ContactMode.AIR
        self.force_wanted = 0.0  # f_d this cycle [N]
        self.force_measured = 0.0  # [N], pressing positive, low-passed
        self.force_commanded = 0.0  # [N]
        self._force_filter_s = force_filter_s

    def snapshot(self) -> ContactSnapshot:
        return ContactSnapshot(self.mode, self.force_wanted, self.force_commanded, self.force_measured)

    def _wanted(self, t: float) -> float:
        return float(np.interp(t, self.plan.times, self.plan.force))

    def _measure_force(self, measured: RobotState) -> bool:
        """Take this cycle's force into `force_measured`; False (the run ended) if the sensor reported no number."""
        raw = float(pressing_force(measured.tcp_pose[None], measured.wrench[None])[0])
        if not math.isfinite(raw):
            self.end(RunOutcome.TUBE, f"the force sensor reported {measured.wrench.tolist()}, not a number, at plan time "
                     f"{self.t_plan - self.plan.times[0]:.2f} s: the force cannot be controlled", measured)
            return False
        tau = self._force_filter_s
        share = 1.0 if tau <= 0 or self.cycles == 0 else self.dt / (tau + self.dt)
        self.force_measured += share * (raw - self.force_measured)
        return True

    def _stall_rate(self, counted: np.ndarray, start_m: float, full_m: float) -> float:
        """The share [0, 1] of its rate the plan's time advances at, for the position error ``counted`` (3,) [m]."""
        e = float(np.linalg.norm(counted))
        return 1.0 - min(1.0, max(0.0, (e - start_m) / (full_m - start_m)))


class HybridTracker(PressingTracker):
    """Streams a certified path with its contact force under force control; see the module's description.

    Parameters are `CompliantTracker`'s, and ``settings`` (`HybridSettings`).
    """

    def __init__(self, *args, settings: HybridSettings | None = None, **kwargs) -> None:
        settings = settings or HybridSettings()
        super().__init__(*args, force_filter_s=settings.force_filter_s, **kwargs)
        self.settings = settings
        self._integral = 0.0
        self._in_contact = False
        self._approach_from: np.ndarray | None = None  # where the approach began, (3,) [m]
        self._offset = np.zeros(3)  # along the tool axis at lift-off [m]
        self._lifted_at: float | None = None
        self._hybrid_stiffness = np.array(self.settings.stiffness)
        self._resting = False  # resting on a surface higher than taught
        self._resting_n = max(RESTING_N, 2.0 * settings.contact_on_n)  # well inside the contact's hysteresis

    def step(self, measured: RobotState) -> CartesianTarget | None:
        s = self.settings
        position = measured.tcp_pose[:3]
        reference = self._last_pose
        axis = tool_axes(reference[None])[0]
        error = reference[:3] - position
        if not self._measure_force(measured):
            return None
        self._in_contact = self.force_measured > (s.contact_off_n if self._in_contact else s.contact_on_n)
        self.force_wanted = self._wanted(self.t_plan)
        # A surface higher than taught stops the tool short of its path before force is wanted: it rests on it, from the
        # air, while it keeps the tool short of the path by no more than the approach may travel.
        short = float(error @ axis)  # how far the path lies beyond the tool along its axis [m]
        if self._resting and self._in_contact and short > s.approach_travel_m and self.force_wanted < self._resting_n:
            # Resting further would leave the tool that far from a path it could only regain by pressing into the
            # surface (the path's impedance, or a lift-off offset fading into it): the cell is not what was taught.
            self.end(RunOutcome.TUBE, f"the surface is higher than taught: the tool rests on it {short * 1000:.0f} mm "
                     f"short of its path along its axis (at most {s.approach_travel_m * 1000:.0f} mm) at plan time "
                     f"{self.t_plan - self.plan.times[0]:.2f} s", measured)
            return None
        resting = self._in_contact and short <= s.approach_travel_m and self.force_wanted < self._resting_n and (
            short > 0.0 if self._resting else (self.mode is ContactMode.AIR and short > s.stall_start_m))
        self._resting = resting
        if resting:
            mode = ContactMode.CONTACT
        elif self.force_wanted <= s.wanted_n:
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
            rate = self._stall_rate(counted, s.stall_start_m, s.stall_full_m)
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
        wanted = self._resting_n if resting else self.force_wanted
        twist = target.twist
        if resting:  # the path goes on into the surface: its velocity there is not fed forward (D v, 12 N at 6 cm/s)
            twist = np.array(twist)
            twist[:3] -= (twist[:3] @ axis) * axis
        difference = wanted - self.force_measured
        command = wanted
        if s.force_loop:
            self._integral += difference * self.dt
            command += s.force_gain * difference + s.force_integral * self._integral
        self.force_commanded = float(np.clip(command, 0.0, self.limits.max_force_n))
        if self.force_commanded != command and s.force_loop:  # clamped: the integrator stops winding up
            self._integral -= difference * self.dt
        return CartesianTarget(pose, twist, self._hybrid_stiffness, frame, force_axis=2,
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


class SoftAxisTracker(PressingTracker):
    """Streams a certified path with its contact force on a soft tool axis, without a force loop (seed 004).

    Parameters are `CompliantTracker`'s, and ``settings`` (`SoftAxisSettings`). Each cycle the reference is the path
    moved f_d(t)/k_z along the tool axis (toward the surface), held with ``settings.stiffness`` in the tool's frame.
    Along that axis the tool is where the surface lets it be, so only the error across it stalls the plan.
    """

    def __init__(self, *args, settings: SoftAxisSettings | None = None, **kwargs) -> None:
        settings = settings or SoftAxisSettings()
        super().__init__(*args, force_filter_s=settings.force_filter_s, **kwargs)
        self.settings = settings
        self._soft_stiffness = np.array(settings.stiffness)
        self._offset = 0.0  # the reference's offset beyond the path along the tool axis [m]
        self._searching_since: float | None = None  # force wanted, none measured, since this plan time [s]

    def step(self, measured: RobotState) -> CartesianTarget | None:
        s = self.settings
        reference = self._last_pose
        axis = tool_axes(reference[None])[0]
        if not self._measure_force(measured):
            return None
        was = self.mode
        on = was is ContactMode.CONTACT
        self.mode = ContactMode.CONTACT if self.force_measured > (s.contact_off_n if on else s.contact_on_n) else ContactMode.AIR
        error = reference[:3] - measured.tcp_pose[:3]
        counted = error - (error @ axis) * axis
        beyond = -float(error @ axis)  # how far past the path along the tool axis [m]
        if was is ContactMode.CONTACT and self.mode is ContactMode.AIR:  # contact lost: look again from where it was
            self._offset = min(self._offset, max(beyond, 0.0))
        wanted = self._wanted(self.t_plan)
        searching = self.mode is ContactMode.AIR and wanted > s.contact_on_n
        if not searching:
            self._searching_since = None
        elif self._searching_since is None:
            self._searching_since = self.t_plan
        # In the plan's time, not the robot's: at a low speed (or the slider low) the path takes longer to reach the
        # surface, and a held arm is the stall's to end.
        searched = self.t_plan - self._searching_since if searching else 0.0
        if searching and (beyond > s.search_travel_m or searched > s.search_time_s):
            self.end(RunOutcome.TUBE, f"no surface found: {wanted:.1f} N wanted for {searched:.1f} s of the plan and no "
                     f"contact measured, the tool {beyond * 1000:.0f} mm past its path along its axis (at most "
                     f"{s.search_travel_m * 1000:.0f} mm and {s.search_time_s:g} s) at plan time "
                     f"{self.t_plan - self.plan.times[0]:.2f} s", measured)
            return None
        if self.mode is ContactMode.CONTACT and wanted > s.contact_on_n and beyond > s.search_travel_m:
            # Contact measured, yet the tool far past its path: the surface gave way, or the sensor reads a force that
            # is not there (then the offset, f/k, is not bounded by any surface).
            self.end(RunOutcome.TUBE, f"the tool went {beyond * 1000:.0f} mm past its path along its axis while "
                     f"measuring {self.force_measured:.1f} N of contact (at most {s.search_travel_m * 1000:.0f} mm): the "
                     f"surface is lower or softer than taught, or the force sensor is off by that much; check it at rest "
                     f"(plan time {self.t_plan - self.plan.times[0]:.2f} s)", measured)
            return None
        self._account(counted, measured)
        breach = self.breach(measured)
        if breach is not None:
            self.end(RunOutcome.TUBE, f"{breach} at plan time {self.t_plan - self.plan.times[0]:.2f} s", measured)
            return None
        target = self._advance(measured, reference, self._stall_rate(counted, s.stall_start_m, s.stall_full_m))
        if target is None:
            return None
        pose = np.array(target.pose)
        self.force_wanted = self.force_commanded = self._wanted(self.t_plan)
        # Below contact_on_n the offset fades out smoothly: a few tenths of a newton learned in the air leave the tool
        # on its path (at 100 N/m, 0.3 N would be 3 mm).
        x = min(1.0, self.force_wanted / s.contact_on_n)
        goal = self.force_wanted * x * x * (3.0 - 2.0 * x) / self._soft_stiffness[2]
        if self.mode is ContactMode.AIR and goal > self._offset:  # toward a surface not yet touched: at approach speed
            self._offset = min(goal, self._offset + s.approach_speed * self.dt)
        else:
            self._offset = goal
        pose[:3] += tool_axes(pose[None])[0] * self._offset
        return CartesianTarget(pose, target.twist, self._soft_stiffness, quaternion_to_matrix(pose[3:]))
