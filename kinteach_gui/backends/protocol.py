"""What every robot backend offers the engine (a `typing.Protocol`) and the data it hands out.

The engine owns one backend in its own thread and drives it cycle by cycle: `sync` waits for
(or, in simulation, computes) the next control cycle and returns the measured state; between
two `sync` calls the engine sends at most one command. Nothing here is thread-safe by itself:
only the engine thread touches a backend.

What a backend can do is declared, not guessed: `BackendInfo.control_modes` lists the kinds
of reference it accepts (`command` refuses any other with `UnsupportedControlMode`),
`BackendInfo.capabilities` the rest (freedrive, a simulated operator), and
`BackendInfo.wrench_source` how the wrench in `RobotState` is obtained. The engine and the
screens read these; nobody asks which backend it is.

The wrench contract (docs/architecture.md, "Wrench"): ``RobotState.wrench`` is the force [N]
and torque [N m] that the environment exerts on the tool (contact, a hand on the tool),
expressed in the world frame, the torque taken about the TCP.
"""

from __future__ import annotations

import enum
import threading
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from kinteach_gui.core.errors import InputError

if TYPE_CHECKING:
    from kinteach_gui.robot.scene import Scene


class Mode(str, enum.Enum):
    """What the robot's controller is doing."""

    HOLD = "hold"  # holding its position (after connect, after stop)
    FREEDRIVE = "freedrive"  # gravity-compensated, the hand moves it
    TRACKING = "tracking"  # following streamed references (joint or Cartesian)
    FAULT = "fault"  # protective stop or an error: motion impossible until acknowledged


class ControlMode(str, enum.Enum):
    """The kinds of streamed reference a backend accepts in `RobotBackend.command`."""

    JOINT_POSITION = "joint_position"  # `JointTarget`: stiff joint position tracking
    CARTESIAN_IMPEDANCE = "cartesian_impedance"  # `CartesianTarget`: a spring-damper around a TCP pose
    FORCE_AXIS = "force_axis"  # `CartesianTarget` with ``force_axis``: one axis force-controlled


class Capability(str, enum.Enum):
    """What else a backend offers."""

    FREEDRIVE = "freedrive"  # hand-guiding (gravity-compensated, compliant)
    SIMULATED_OPERATOR = "simulated_operator"  # `RobotBackend.operator`: a scripted hand moves the arm
    RESET_CELL = "reset_cell"  # `RobotBackend.reset_cell`: the simulated cell starts over (no motion: a restart)


class WrenchSource(str, enum.Enum):
    """Where ``RobotState.wrench`` comes from."""

    SENSOR = "sensor"  # a force/torque sensor between flange and tool
    ESTIMATED = "estimated"  # estimated from joint currents (a few N of error, payload-dependent)
    NONE = "none"  # not available: always zero


@dataclass(frozen=True, slots=True)
class JointTarget:
    """A joint reference for the next cycle.

    Attributes
    ----------
    q : (n_joints,) array [rad]
    qd : (n_joints,) array [rad/s]
        Feed-forward velocity (zeros when not given).
    """

    q: np.ndarray
    qd: np.ndarray

    @staticmethod
    def of(q, qd=None) -> JointTarget:
        q = np.array(q, dtype=float)
        return JointTarget(q, np.zeros_like(q) if qd is None else np.array(qd, dtype=float))


@dataclass(frozen=True, slots=True)
class CartesianTarget:
    """A Cartesian impedance reference for the next cycle: the TCP is pulled toward ``pose`` by
    a spring-damper whose stiffness is set per axis in a frame of the user's choosing.

    Attributes
    ----------
    pose : (7,) array
        World TCP pose: x, y, z [m], qw, qx, qy, qz.
    twist : (6,) array
        Feed-forward TCP velocity in the world frame [m/s, rad/s].
    stiffness : (6,) array
        Translational [N/m] and rotational [N m/rad] stiffness along the axes of ``world_R_frame``.
    world_R_frame : (3, 3) array
        The frame the stiffness (and ``force_axis``) is expressed in; identity = world axes.
    damping_ratio : float
        Critical damping is 1 (the damping follows the arm's apparent inertia).
    force_axis : int or None
        0, 1 or 2: that axis of ``world_R_frame`` is force-controlled instead of stiff
        (`ControlMode.FORCE_AXIS`); its stiffness is ignored.
    force : float [N]
        The force the tool exerts on the environment along ``+force_axis``.
    max_speed : float [m/s]
        Speed limit along the force axis (the approach speed when nothing resists).
    """

    pose: np.ndarray
    twist: np.ndarray = field(default_factory=lambda: np.zeros(6))
    stiffness: np.ndarray = field(default_factory=lambda: np.array([2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0]))
    world_R_frame: np.ndarray = field(default_factory=lambda: np.eye(3))
    damping_ratio: float = 1.0
    force_axis: int | None = None
    force: float = 0.0
    max_speed: float = 0.05

    def __post_init__(self) -> None:
        for name, shape in (("pose", (7,)), ("twist", (6,)), ("stiffness", (6,)), ("world_R_frame", (3, 3))):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise InputError(f"a Cartesian target's {name} must be {shape} finite numbers, got {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if np.any(self.stiffness < 0):
            raise InputError("a Cartesian target's stiffness must be ≥ 0 on every axis")
        if self.force_axis not in (None, 0, 1, 2):
            raise InputError(f"force_axis must be 0, 1, 2 or None, got {self.force_axis!r}")

    @property
    def mode(self) -> ControlMode:
        return ControlMode.CARTESIAN_IMPEDANCE if self.force_axis is None else ControlMode.FORCE_AXIS


Target = JointTarget | CartesianTarget


class UnsupportedControlMode(InputError):
    """A backend was sent a kind of reference it does not implement."""

    def __init__(self, backend: str, mode: ControlMode, supported: Iterable[ControlMode], why: str = "") -> None:
        super().__init__(f"{backend} does not accept {mode.value} references{f' ({why})' if why else ''}; it accepts "
                         f"{', '.join(m.value for m in supported)}")


@dataclass(frozen=True, slots=True)
class BackendInfo:
    """A connected robot.

    Attributes
    ----------
    robot : str
        Robot id.
    joint_names : tuple of str
        In the robot model's (kinematic) order: every array in `RobotState` and every
        `JointTarget` uses this order.
    lower, upper, velocity_limits : (n_joints,) arrays [rad, rad/s]
    rate_hz : float
        Control rate: `sync` returns this often [Hz].
    control_modes : frozenset of ControlMode
    capabilities : frozenset of Capability
    wrench_source : WrenchSource
    paced : bool
        Cycles follow the wall clock (a robot, the app's simulation). An unpaced simulation
        (tests, the command line) runs as fast as it can, and the engine may wait for its
        recorder instead of dropping samples.
    why_not : tuple of (ControlMode, str)
        For a mode this robot's kind offers elsewhere but not here, why (a CB3 has no force/torque sensor).
    """

    robot: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limits: np.ndarray
    rate_hz: float
    control_modes: frozenset[ControlMode]
    capabilities: frozenset[Capability]
    wrench_source: WrenchSource
    paced: bool = True
    why_not: tuple[tuple[ControlMode, str], ...] = ()

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def accepts(self, target: Target) -> ControlMode:
        """The control mode of ``target``; raises `UnsupportedControlMode` if this robot lacks it."""
        mode = ControlMode.JOINT_POSITION if isinstance(target, JointTarget) else target.mode
        if mode not in self.control_modes:
            raise UnsupportedControlMode(self.robot, mode, sorted(self.control_modes, key=lambda m: m.value),
                                         self.reason_without(mode))
        return mode

    def reason_without(self, mode: ControlMode) -> str:
        """Why ``mode`` is missing here, or "" when nothing more is known."""
        return dict(self.why_not).get(mode, "")


@dataclass(frozen=True, slots=True)
class RobotState:
    """One measured control cycle (arrays are copies: safe to keep).

    Attributes
    ----------
    t : float [s], backend time since connect
    q, qd : (n_joints,) arrays [rad, rad/s]
    tcp_pose : (7,) array: x, y, z [m], qw, qx, qy, qz (world frame)
    wrench : (6,) array
        Force [N] and torque [N m] the environment exerts on the tool, world frame, torque about
        the TCP (the wrench contract above).
    mode : Mode
    faults : tuple of str
    speed_scaling : float
        The controller's own speed scaling in [0, 1] (speed slider × safety reductions): a plan's
        time advances by dt × this, so a slowdown never makes the reference jump ahead.
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    tcp_pose: np.ndarray
    wrench: np.ndarray
    mode: Mode
    faults: tuple[str, ...] = ()
    speed_scaling: float = 1.0


def states_after(buffer: Iterable[RobotState], t: float) -> list[RobotState]:
    """The states of a time-ordered ``buffer`` (a deque) newer than ``t``, oldest first.

    Walks back from the newest, so the cost is the number of new states, not the buffer's size.
    """
    newer = []
    for state in reversed(buffer):
        if state.t <= t:
            break
        newer.append(state)
    newer.reverse()
    return newer


class SimulatedOperator(Protocol):
    """The simulated person of a backend with `Capability.SIMULATED_OPERATOR`: a hand on the arm."""

    def hold(self, target: np.ndarray | None, stiffness: float | None = None, on_tool: bool = False) -> None:
        """Pull the TCP toward ``target`` (3,) [m, world] with a spring [N/m]; None lets go.

        ``on_tool``: the hand grips the tool (the wrench sensor sees it) rather than the arm above it.
        """

    def play(self, demo: str, seconds: float, seed: int) -> float:
        """Start a scripted demonstration (the arm must be in freedrive); returns its length [s]."""

    @property
    def playing(self) -> bool:
        """Whether a scripted demonstration is still running."""

    def stop(self) -> None:
        """Let go of the arm, and end a scripted demonstration."""


@runtime_checkable
class RobotBackend(Protocol):
    """A robot, simulated or real. Every implementation passes ``tests/backends/test_contract.py``."""

    def connect(self, timeout_s: float, cancel: threading.Event | None = None) -> BackendInfo:
        """Open the connection; raises `RobotConnectionError` saying why it failed, or
        `ConnectionCancelled` soon after ``cancel`` is set."""

    def disconnect(self) -> None:
        """Stop and close; safe to call twice."""

    @property
    def info(self) -> BackendInfo: ...

    @property
    def operator(self) -> SimulatedOperator | None:
        """The simulated operator (`Capability.SIMULATED_OPERATOR`), None for a real robot."""

    def sync(self) -> RobotState:
        """Wait for the next control cycle and return its measured state."""

    @property
    def behind(self) -> int:
        """Cycles already received after the one `sync` last returned (0 while the client keeps up).

        A client that fell behind takes them in with `sync` (a recording keeps every one) but acts
        on the newest only: a reference computed for each missed cycle in a burst would reach the
        robot as one jump.
        """

    def latest_state(self) -> RobotState:
        """The state of the last cycle, without waiting."""

    def samples_since(self, t: float) -> list[RobotState]:
        """States of every cycle after time ``t`` still in the ring buffer (oldest first)."""

    def set_freedrive(self, enabled: bool) -> None:
        """Hand-guiding on or off (off holds the current position)."""

    def command(self, target: Target) -> None:
        """The reference for the next cycle; switches to tracking. Raises `UnsupportedControlMode`
        for a kind of reference not in ``info.control_modes``."""

    def stop(self) -> None:
        """Stop all motion now: hold the current position from the next cycle on."""

    def acknowledge_fault(self) -> None:
        """The operator has seen the fault; return to holding (never automatic)."""

    def set_scene(self, scene: Scene) -> None:
        """The cell changed (its safety administrator saved new settings); called only while the arm is idle.
        The simulation rebuilds its world around the arm, which stays at rest where it stands (same
        time, same mode); a real robot computes the TCP poses it reports with the new tool."""

    def reset_cell(self, q: np.ndarray) -> None:
        """Start the simulated cell over with the arm at rest at ``q`` (n_joints,) [rad], holding, the hand
        let go. Only with `Capability.RESET_CELL`; a real robot raises `EngineRefused` (it cannot jump)."""
