"""The simulated robot: MuJoCo, headless, built from the robot model and scene of `kinteach_gui.robot`.

2 ms physics step, one control cycle per step (500 Hz). Tracking: joint impedance
τ = Kp (q_ref − q) + Kd (q̇_ref − q̇) + bias (gravity and Coriolis compensation). Freedrive:
τ = bias − D_light q̇, so a push moves the arm. Hold: impedance about the position where it
stopped. The F/T sensor reports what acts on the tool at the flange: the simulated hand's
force and the contact forces on the tool's geoms, in the world frame. Optional real-time
pacing (the app); unpaced it runs as fast as it can (tests, the command line).
"""

from __future__ import annotations

import collections
import time

import mujoco
import numpy as np

from kinteach_gui.backends.operator import Hand
from kinteach_gui.backends.protocol import BackendInfo, Mode, RobotState, states_after
from kinteach_gui.core.errors import RobotConnectionError
from kinteach_gui.robot.mjcf import build_mjcf
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import Scene, default_scene

TIMESTEP = 0.002
BUFFER_SECONDS = 120.0
#: Light joint damping in freedrive, so a push moves the arm but it does not drift on.
FREEDRIVE_DAMPING = 0.8  # N m s/rad


_ZERO3 = np.zeros(3)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~20 µs of argument handling per call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class SimulationBackend:
    """A `RobotBackend` backed by MuJoCo.

    Parameters
    ----------
    robot : str
        Robot id.
    scene : Scene, optional
        Default: the built-in cell.
    realtime : bool
        Pace `sync` to the wall clock.
    q0 : (n_joints,) array, optional
        Starting configuration (default: the robot's home).
    """

    def __init__(self, robot: str, scene: Scene | None = None, realtime: bool = False, q0: np.ndarray | None = None) -> None:
        self.model = load_robot(robot)
        self.scene = scene or default_scene()
        self.realtime = realtime
        self._q0 = self.model.home.copy() if q0 is None else np.asarray(q0, dtype=float)
        self.hand = Hand()
        self._mj = None
        self._info: BackendInfo | None = None

    # ------------------------------------------------------------ connect
    def connect(self, timeout_s: float = 10.0) -> BackendInfo:
        try:
            self._mj = mujoco.MjModel.from_xml_string(build_mjcf(self.model, self.scene, TIMESTEP))
        except Exception as exc:  # MuJoCo raises ValueError for a model it cannot compile
            raise RobotConnectionError(f"the simulation could not be built: {exc}") from None
        self._data = mujoco.MjData(self._mj)
        self._data.qpos[:] = self._q0
        mujoco.mj_forward(self._mj, self._data)
        self._flange_body = self._mj.body(next(b.link for b in self.model.bodies if b.joint == self.model.flange_joint)).id
        self._tcp_site = self._mj.site("tcp").id
        self._tool_geoms = {self._mj.geom(f"tool:{s.name}").id for s in self.scene.tool_shapes}
        self._kp, self._kd = self._gains()
        self._last_tcp = self._data.site_xpos[self._tcp_site].copy()
        self._mode = Mode.HOLD
        self._hold = self._q0.copy()
        self._q_ref, self._qd_ref = self._q0.copy(), np.zeros(self.model.dof)
        self._faults: tuple[str, ...] = ()
        self._buffer: collections.deque[RobotState] = collections.deque(maxlen=int(BUFFER_SECONDS / TIMESTEP))
        self._wall_start = time.monotonic()
        self._info = BackendInfo(self.model.id, self.model.joint_names, self.model.lower.copy(), self.model.upper.copy(),
                                 self.model.velocity_limits.copy(), 1.0 / TIMESTEP,
                                 frozenset({"freedrive", "ft_sensor", "impedance"}))
        self._latest = self._measure(np.zeros(3))
        self._buffer.append(self._latest)
        return self._info

    def _gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Kp, Kd per joint from the inertia each joint moves (critically damped, ~25 Hz)."""
        mass = np.zeros((self._mj.nv, self._mj.nv))
        mujoco.mj_fullM(self._mj, self._data, mass)
        inertia = np.maximum(np.diag(mass), 0.02)
        omega = 2 * np.pi * 12.0
        return inertia * omega**2, 2.0 * inertia * omega

    def disconnect(self) -> None:
        self._mj = None

    @property
    def info(self) -> BackendInfo:
        if self._info is None:
            raise RobotConnectionError("the simulation is not connected")
        return self._info

    # --------------------------------------------------------- cycle
    def sync(self) -> RobotState:
        if self._mj is None:
            raise RobotConnectionError("the simulation is not connected")
        data = self._data
        q, qd = data.qpos, data.qvel
        if self._mode is Mode.TRACKING:
            tau = self._kp * (self._q_ref - q) + self._kd * (self._qd_ref - qd)
        elif self._mode is Mode.FREEDRIVE:
            tau = -FREEDRIVE_DAMPING * qd
        else:  # HOLD and FAULT hold still
            tau = self._kp * (self._hold - q) - self._kd * qd
        data.qfrc_applied[:] = tau + data.qfrc_bias
        hand = self._apply_hand()
        self._last_tcp = data.site_xpos[self._tcp_site].copy()
        mujoco.mj_step(self._mj, data)
        self._latest = self._measure(hand)
        self._buffer.append(self._latest)
        if self.realtime:
            delay = self._wall_start + data.time - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        return self._latest

    def _apply_hand(self) -> np.ndarray:
        data = self._data
        if not self.hand.active:
            data.xfrc_applied[self._flange_body] = 0.0
            return _ZERO3
        position = data.site_xpos[self._tcp_site].copy()
        velocity = (position - self._last_tcp) / TIMESTEP  # one step old: plenty for a hand's damping
        force = self.hand.force(position, velocity)
        # xfrc_applied acts at the body's centre of mass: add the moment of acting at the TCP.
        data.xfrc_applied[self._flange_body, :3] = force
        data.xfrc_applied[self._flange_body, 3:] = _cross(position - data.xipos[self._flange_body], force)
        return force

    def _measure(self, hand_force: np.ndarray) -> RobotState:
        data = self._data
        flange = data.xpos[self._flange_body]
        tcp = data.site_xpos[self._tcp_site]
        pose = np.empty(7)
        pose[:3] = tcp
        mujoco.mju_mat2Quat(pose[3:], data.site_xmat[self._tcp_site])
        if pose[3] < 0:
            pose[3:] *= -1.0
        wrench = np.zeros(6)
        if self.hand.on_tool and self.hand.active:
            wrench[:3] = hand_force
            wrench[3:] = _cross(tcp - flange, hand_force)
        contact_force = np.zeros(6)
        for i in range(data.ncon):
            contact = data.contact[i]
            if contact.geom1 in self._tool_geoms or contact.geom2 in self._tool_geoms:
                mujoco.mj_contactForce(self._mj, data, i, contact_force)
                frame = contact.frame.reshape(3, 3)
                world = frame.T @ contact_force[:3]  # force on geom2 from geom1, in the world
                if contact.geom2 not in self._tool_geoms:
                    world = -world
                wrench[:3] += world
                wrench[3:] += _cross(contact.pos - flange, world)
        return RobotState(float(data.time), data.qpos.copy(), data.qvel.copy(), pose, wrench, self._mode, self._faults)

    def latest_state(self) -> RobotState:
        return self._latest

    def samples_since(self, t: float) -> list[RobotState]:
        return states_after(self._buffer, t)

    # ------------------------------------------------------ commands
    def set_freedrive(self, enabled: bool) -> None:
        if self._mode is Mode.FAULT:
            return
        self._mode = Mode.FREEDRIVE if enabled else Mode.HOLD
        self._hold = self._data.qpos.copy()

    def command(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        if self._mode is Mode.FAULT:
            return
        self._q_ref = np.asarray(q, dtype=float)
        self._qd_ref = np.zeros(self.model.dof) if qd is None else np.asarray(qd, dtype=float)
        self._mode = Mode.TRACKING

    def stop(self) -> None:
        self._hold = self._data.qpos.copy()
        if self._mode is not Mode.FAULT:
            self._mode = Mode.HOLD

    def fault(self, reason: str) -> None:
        """Enter a protective stop (tests and fault injection)."""
        self._hold = self._data.qpos.copy()
        self._mode = Mode.FAULT
        self._faults = (*self._faults, reason)

    def acknowledge_fault(self) -> None:
        if self._mode is Mode.FAULT:
            self._faults = ()
            self._hold = self._data.qpos.copy()
            self._mode = Mode.HOLD
