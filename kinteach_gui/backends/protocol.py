"""What every robot backend offers the engine (a `typing.Protocol`) and the data it hands out.

The engine owns one backend in its own thread and drives it cycle by cycle: `sync` waits for
(or, in simulation, computes) the next control cycle and returns the measured state; between
two `sync` calls the engine sends at most one command. Nothing here is thread-safe by itself:
only the engine thread touches a backend.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


class Mode(str, enum.Enum):
    """What the robot's controller is doing."""

    HOLD = "hold"  # holding its position (after connect, after stop)
    FREEDRIVE = "freedrive"  # gravity-compensated, the hand moves it
    TRACKING = "tracking"  # following streamed joint references
    FAULT = "fault"  # protective stop or an error: motion impossible until acknowledged


@dataclass(frozen=True, slots=True)
class BackendInfo:
    """A connected robot.

    Attributes
    ----------
    lower, upper, velocity_limits : (n_joints,) arrays [rad, rad/s]
    rate_hz : float
        Control rate: `sync` returns this often [Hz].
    capabilities : frozenset of str
        Any of ``"freedrive"``, ``"ft_sensor"``, ``"impedance"``.
    """

    robot: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limits: np.ndarray
    rate_hz: float
    capabilities: frozenset[str]

    @property
    def dof(self) -> int:
        return len(self.joint_names)


@dataclass(frozen=True, slots=True)
class RobotState:
    """One measured control cycle (arrays are copies: safe to keep).

    Attributes
    ----------
    t : float [s], backend time since connect
    q, qd : (n_joints,) arrays [rad, rad/s]
    tcp_pose : (7,) array: x, y, z [m], qw, qx, qy, qz (world frame)
    wrench : (6,) array: force [N], torque [N m] at the flange, in the world frame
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


@runtime_checkable
class RobotBackend(Protocol):
    """A robot, simulated or real. Every implementation passes ``tests/backends/test_contract.py``."""

    def connect(self, timeout_s: float) -> BackendInfo:
        """Open the connection; raises `RobotConnectionError` saying why it failed."""

    def disconnect(self) -> None:
        """Stop and close; safe to call twice."""

    @property
    def info(self) -> BackendInfo: ...

    def sync(self) -> RobotState:
        """Wait for the next control cycle and return its measured state."""

    def latest_state(self) -> RobotState:
        """The state of the last cycle, without waiting."""

    def samples_since(self, t: float) -> list[RobotState]:
        """States of every cycle after time ``t`` still in the ring buffer (oldest first)."""

    def set_freedrive(self, enabled: bool) -> None:
        """Hand-guiding on or off (off holds the current position)."""

    def command(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Joint reference for the next cycle [rad, rad/s]; switches to tracking."""

    def stop(self) -> None:
        """Stop all motion now: hold the current position from the next cycle on."""

    def acknowledge_fault(self) -> None:
        """The operator has seen the fault; return to holding (never automatic)."""
