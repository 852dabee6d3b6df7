"""The simulated robot: MuJoCo, headless, built from the robot model and scene of `kinteach_gui.robot`.

2 ms physics step, one control cycle per step (500 Hz). Each cycle uses kinematics, mass
matrix M(q) and bias forces of the present configuration (`mj_step1` … `mj_step2`), so the
controllers below see no stale state:

* **Joint position tracking** and **hold**: τ = M(q) (ω² e + 2ω ė) + bias, a critically damped
  12 Hz loop for every joint at every pose. Gains taken from the diagonal of M alone go
  unstable where the joints' inertias couple strongly (a straight UR elbow: the loop's
  spectral radius reaches 1.6), and the arm then flails about its reference.
* **Cartesian impedance**: τ = Jᵀ(K e + D (v_ref − v)) + bias, K set per axis in a frame of the
  caller's, D critically damped for the arm's apparent inertia; the joints' own damping damps
  a redundant arm's null space. The −D v part acts through six damper actuators at the TCP
  (`mjcf`), so MuJoCo integrates it implicitly, contacts included: a stiff setting near a
  singular pose stays stable, and no damping force appears where nothing moves.
* **Force axis**: the same, with one axis of the frame force-controlled: the tool pushes with
  the commanded force, damped so that unopposed it moves at most at the commanded speed.
* **Freedrive**: τ = bias − D_light q̇, so a push moves the arm.

Every torque the controllers apply is clamped to the model's effort limits, as a real drive
is (the dampers' implicit Cartesian damping excepted: it is what keeps a stiff setting stable). The wrench is what
the environment exerts on the tool (the simulated hand when it grips the tool, and every
contact on a tool geom), in the world frame, about the TCP. Optional real-time pacing (the
app); unpaced it runs as fast as it can (tests, the command line).
"""

from __future__ import annotations

import collections
import threading
import time

import mujoco
import numpy as np

from kinteach_gui.backends.operator import HandOperator
from kinteach_gui.backends.protocol import (
    BackendInfo,
    Capability,
    CartesianTarget,
    ControlMode,
    JointTarget,
    Mode,
    RobotState,
    Target,
    WrenchSource,
    states_after,
)
from kinteach_gui.core.errors import ConnectionCancelled, InputError, RobotConnectionError
from kinteach_gui.robot.mjcf import build_mjcf, sprung_joint_name
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import Scene, default_scene

TIMESTEP = 0.002
BUFFER_SECONDS = 120.0
#: Light joint damping in freedrive, so a push moves the arm but it does not drift on.
FREEDRIVE_DAMPING = 0.8  # N m s/rad
#: Bandwidth of joint tracking and hold [rad/s] (12 Hz).
JOINT_OMEGA = 2 * np.pi * 12.0

#: A hand holding a pen upright: its grip's rotational stiffness [N m/rad] and damping [N m s/rad].
UPRIGHT_STIFFNESS = 20.0
UPRIGHT_DAMPING = 3.0

_ZERO3 = np.zeros(3)
_DOWN = np.array([0.0, 0.0, -1.0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~20 µs of argument handling per call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _rotation_error(reference: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad, world frame] turning quaternion ``actual`` into ``reference`` (w first)."""
    w0, x0, y0, z0 = reference
    w1, x1, y1, z1 = actual[0], -actual[1], -actual[2], -actual[3]  # conjugate
    w = w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1
    v = np.array([w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1, w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
                  w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1])
    if w < 0:
        w, v = -w, -v
    norm = float(np.sqrt(v @ v))
    if norm < 1e-12:
        return 2.0 * v
    return v * (2.0 * np.arctan2(norm, w) / norm)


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
    tcp_force_bias : (3,) array, optional
        A force [N, world frame] on the tool that no controller knows of and the wrench sensor does
        not measure: a payload calibration error (0.2 kg too light: (0, 0, −2)).
    """

    CONTROL_MODES = frozenset(ControlMode)

    def __init__(self, robot: str, scene: Scene | None = None, realtime: bool = False, q0: np.ndarray | None = None,
                 tcp_force_bias: np.ndarray | None = None) -> None:
        self.model = load_robot(robot)
        self.scene = scene or default_scene()
        self.realtime = realtime
        self._q0 = self.model.home.copy() if q0 is None else np.array(q0, dtype=float)
        self._bias = None if tcp_force_bias is None else np.array(tcp_force_bias, dtype=float)
        if self._bias is not None and (self._bias.shape != (3,) or not np.all(np.isfinite(self._bias))):
            raise InputError(f"the tool's force bias must be 3 finite numbers [N], got {tcp_force_bias!r}")
        self._operator: HandOperator | None = None
        self._mj = None
        self._info: BackendInfo | None = None

    # ------------------------------------------------------------ connect
    def connect(self, timeout_s: float = 10.0, cancel: threading.Event | None = None) -> BackendInfo:
        if cancel is not None and cancel.is_set():
            raise ConnectionCancelled("connecting was cancelled; the simulation was not started")
        self._build(self.scene, self._q0, 0.0)
        self._effort = np.where(np.isfinite(self.model.pin_model.effortLimit) & (self.model.pin_model.effortLimit > 0),
                                self.model.pin_model.effortLimit, np.inf)
        self._mode = Mode.HOLD
        self._hold = self._q0.copy()
        self._target: Target = JointTarget.of(self._q0)
        self._faults: tuple[str, ...] = ()
        self._buffer: collections.deque[RobotState] = collections.deque(maxlen=int(BUFFER_SECONDS / TIMESTEP))
        self._wall_start = time.monotonic()
        self._info = BackendInfo(self.model.id, self.model.joint_names, self.model.lower.copy(), self.model.upper.copy(),
                                 self.model.velocity_limits.copy(), 1.0 / TIMESTEP, self.CONTROL_MODES,
                                 frozenset({Capability.FREEDRIVE, Capability.SIMULATED_OPERATOR, Capability.RESET_CELL}), WrenchSource.SENSOR,
                                 paced=self.realtime)
        self._latest = self._measure(_ZERO3)
        self._buffer.append(self._latest)
        return self._info

    def _build(self, scene: Scene, q: np.ndarray, t: float) -> None:
        """The MuJoCo world of ``scene`` with the arm at rest at ``q`` (n_joints,) [rad] at time ``t`` [s]."""
        try:
            mj = mujoco.MjModel.from_xml_string(build_mjcf(self.model, scene, TIMESTEP))
        except Exception as exc:  # MuJoCo raises ValueError for a model it cannot compile
            raise RobotConnectionError(f"the simulation could not be built: {exc}") from None
        data = mujoco.MjData(mj)
        self._n = n = self.model.dof  # the arm's joints come first; a sprung surface's slide joint after them (`mjcf`)
        data.qpos[:n] = q
        data.time = t
        mujoco.mj_forward(mj, data)
        self._mj, self._data, self.scene = mj, data, scene
        self._flange_body = mj.body(next(b.link for b in self.model.bodies if b.joint == self.model.flange_joint)).id
        self._tcp_site = mj.site("tcp").id
        self._tool_geoms = {mj.geom(f"tool:{s.name}").id for s in scene.tool_shapes}
        self._dampers = np.array([mj.actuator(f"tcp_damper_{k}").id for k in range(6)])
        self._damping_on = False
        self._jacp = np.zeros((3, mj.nv))
        self._jacr = np.zeros((3, mj.nv))
        self._mass = np.zeros((mj.nv, mj.nv))
        self._accel = np.zeros(mj.nv)
        self._wanted = np.zeros(mj.nv)
        self._last_tcp = data.site_xpos[self._tcp_site].copy()
        self._operator = HandOperator(scene, 1.0 / TIMESTEP)

    def set_scene(self, scene: Scene) -> None:
        if self._mj is None:
            raise RobotConnectionError("the simulation is not connected")
        q = self._data.qpos[:self._n].copy()
        self._build(scene, q, float(self._data.time))
        self._hold = q.copy()
        self._target = JointTarget.of(q)
        self._mode = Mode.FAULT if self._mode is Mode.FAULT else Mode.HOLD  # a fault still needs its acknowledge

    def disconnect(self) -> None:
        self._mj = None

    @property
    def info(self) -> BackendInfo:
        if self._info is None:
            raise RobotConnectionError("the simulation is not connected")
        return self._info

    @property
    def operator(self) -> HandOperator | None:
        return self._operator

    # --------------------------------------------------------- cycle
    def sync(self) -> RobotState:
        if self._mj is None:
            raise RobotConnectionError("the simulation is not connected")
        mj, data = self._mj, self._data
        # data holds kinematics, M and bias of the present configuration (mj_step1 of the last cycle).
        cartesian = self._mode is Mode.TRACKING and isinstance(self._target, CartesianTarget)
        if not cartesian and self._damping_on:
            mj.actuator_biasprm[self._dampers, 2] = 0.0  # the dampers rest
            self._damping_on = False
        if cartesian:
            tau = self._cartesian(self._target)
        elif self._mode is Mode.TRACKING:
            tau = self._joint(self._target.q, self._target.qd)
        elif self._mode is Mode.FREEDRIVE:
            tau = -FREEDRIVE_DAMPING * data.qvel[:self._n]
        else:  # HOLD and FAULT hold still
            tau = self._joint(self._hold, None)
        np.clip(tau + data.qfrc_bias[:self._n], -self._effort, self._effort, out=data.qfrc_applied[:self._n])
        tcp = data.site_xpos[self._tcp_site]
        self._operator.advance(float(data.time), tcp)
        hand = self._apply_hand(tcp)
        if self._bias is not None:
            data.xfrc_applied[self._flange_body, :3] += self._bias
            data.xfrc_applied[self._flange_body, 3:] += _cross(tcp - data.xipos[self._flange_body], self._bias)
        self._last_tcp = tcp.copy()
        mujoco.mj_step2(mj, data)
        contact = self._contact_wrench()
        mujoco.mj_step1(mj, data)  # kinematics of the new configuration: measured now, controlled next cycle
        self._latest = self._measure(hand, contact)
        self._buffer.append(self._latest)
        if self.realtime:
            delay = self._wall_start + data.time - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        return self._latest

    def _joint(self, q_ref: np.ndarray, qd_ref: np.ndarray | None) -> np.ndarray:
        data, n = self._data, self._n
        qvel = data.qvel[:n]
        velocity_error = -qvel if qd_ref is None else qd_ref - qvel
        self._wanted[:n] = JOINT_OMEGA**2 * (q_ref - data.qpos[:n]) + 2.0 * JOINT_OMEGA * velocity_error
        mujoco.mj_mulM(self._mj, data, self._accel, self._wanted)
        return self._accel[:n].copy()

    def _cartesian(self, target: CartesianTarget) -> np.ndarray:
        mj, data = self._mj, self._data
        mujoco.mj_jacSite(mj, data, self._jacp, self._jacr, self._tcp_site)
        n = self._n
        jacobian = np.vstack([self._jacp[:, :n], self._jacr[:, :n]])  # (6, n_joints), world frame, at the TCP
        mujoco.mj_fullM(mj, data, self._mass)
        mass = self._mass[:n, :n]  # the arm's block: a sprung surface is a tree of its own
        rotation = target.world_R_frame
        stiffness = target.stiffness.copy()
        if target.force_axis is not None:
            stiffness[target.force_axis] = 0.0
        k_p = rotation @ np.diag(stiffness[:3]) @ rotation.T
        k_r = rotation @ np.diag(stiffness[3:]) @ rotation.T
        measured = np.empty(4)
        mujoco.mju_mat2Quat(measured, data.site_xmat[self._tcp_site])
        error_p = target.pose[:3] - data.site_xpos[self._tcp_site]
        error_r = _rotation_error(target.pose[3:], measured)
        wrench = np.concatenate([k_p @ error_p, k_r @ error_r])
        # Critical damping for the apparent inertia Λ = (J M⁻¹ Jᵀ)⁻¹ on each stiff axis: D = 2ζ √(K Λ) (per block).
        mass_inv_jt = np.linalg.solve(mass, jacobian.T)
        apparent = np.linalg.pinv(jacobian @ mass_inv_jt, rcond=1e-6)
        damping = np.zeros((6, 6))
        for block, k in ((slice(0, 3), k_p), (slice(3, 6), k_r)):
            lam = apparent[block, block]
            root = _sqrt_psd(_sqrt_psd(k) @ lam @ _sqrt_psd(k))
            damping[block, block] = 2.0 * target.damping_ratio * root
        if target.force_axis is not None:
            axis = rotation[:, target.force_axis]
            wrench[:3] += target.force * axis
            # Unopposed, the tool moves at |F| / d ≤ max_speed; at small forces, at least the damping of a 2000 N/m axis.
            along = max(abs(target.force) / max(target.max_speed, 1e-3),
                        2.0 * float(np.sqrt(2000.0 * (axis @ apparent[:3, :3] @ axis))))
            damping[:3, :3] += along * np.outer(axis, axis)
        # −D v through the dampers: D = V diag(λ) Vᵀ, damper k pushes along V[:, k] with −λ_k times the velocity there.
        values, vectors = np.linalg.eigh(0.5 * (damping + damping.T))
        mj.actuator_gear[self._dampers] = vectors.T
        mj.actuator_biasprm[self._dampers, 2] = -np.maximum(values, 0.0)
        self._damping_on = True
        # mj_step1 computed the dampers' moments and velocities from the old directions: again, for the new ones.
        mujoco.mj_transmission(mj, data)
        mujoco.mj_fwdVelocity(mj, data)
        return jacobian.T @ (wrench + damping @ target.twist)

    def _apply_hand(self, tcp: np.ndarray) -> np.ndarray:
        data = self._data
        hand = self._operator.hand
        if not hand.active:
            data.xfrc_applied[self._flange_body] = 0.0
            return _ZERO3
        velocity = (tcp - self._last_tcp) / TIMESTEP  # one step old: plenty for a hand's damping
        force = hand.force(tcp, velocity)
        # xfrc_applied acts at the body's centre of mass: add the moment of acting at the TCP.
        data.xfrc_applied[self._flange_body, :3] = force
        torque = _cross(tcp - data.xipos[self._flange_body], force)
        if hand.upright:  # a rotational spring toward the tool pointing down, yaw left free, and its damper
            axis = data.site_xmat[self._tcp_site].reshape(3, 3)[:, 2]
            mujoco.mj_jacSite(self._mj, data, None, self._jacr, self._tcp_site)
            torque += UPRIGHT_STIFFNESS * _cross(axis, _DOWN) - UPRIGHT_DAMPING * (self._jacr @ data.qvel)
        data.xfrc_applied[self._flange_body, 3:] = torque
        return force

    def _contact_wrench(self) -> np.ndarray:
        """Force and torque [N, N m] the contacts of the last step exert on the tool: world frame, about the TCP."""
        data = self._data
        wrench = np.zeros(6)
        if not data.ncon:
            return wrench
        tcp = data.site_xpos[self._tcp_site]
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
                wrench[3:] += _cross(contact.pos - tcp, world)
        return wrench

    def _measure(self, hand_force: np.ndarray, contact: np.ndarray | None = None) -> RobotState:
        data = self._data
        pose = np.empty(7)
        pose[:3] = data.site_xpos[self._tcp_site]
        mujoco.mju_mat2Quat(pose[3:], data.site_xmat[self._tcp_site])
        if pose[3] < 0:
            pose[3:] *= -1.0
        wrench = np.zeros(6) if contact is None else contact
        hand = self._operator.hand
        if hand.on_tool and hand.active:
            wrench[:3] += hand_force  # the hand grips at the TCP: no torque about it
        return RobotState(float(data.time), data.qpos[:self._n].copy(), data.qvel[:self._n].copy(), pose, wrench,
                          self._mode, self._faults)

    def sprung(self) -> dict[str, float]:
        """How far [m] each sprung surface of the scene (`Spring`) is pushed down from where it stands, by name."""
        if self._mj is None:
            raise RobotConnectionError("the simulation is not connected")
        return {shape.name: -float(self._data.qpos[self._mj.joint(sprung_joint_name(shape)).qposadr[0]])
                for shape in self.scene.obstacles if shape.spring is not None}

    @property
    def behind(self) -> int:
        return 0  # each sync computes the next cycle: there is never one waiting

    def latest_state(self) -> RobotState:
        return self._latest

    def samples_since(self, t: float) -> list[RobotState]:
        return states_after(self._buffer, t)

    # ------------------------------------------------------ commands
    def set_freedrive(self, enabled: bool) -> None:
        if self._mode is Mode.FAULT:
            return
        self._mode = Mode.FREEDRIVE if enabled else Mode.HOLD
        self._hold = self._data.qpos[:self._n].copy()

    def command(self, target: Target) -> None:
        self.info.accepts(target)
        if self._mode is Mode.FAULT:
            return
        if isinstance(target, JointTarget) and target.q.shape != (self.model.dof,):
            raise RobotConnectionError(f"a joint target for {self.model.id} needs {self.model.dof} values, got {target.q.shape}")
        self._target = target
        self._mode = Mode.TRACKING

    def stop(self) -> None:
        self._hold = self._data.qpos[:self._n].copy()
        if self._mode is not Mode.FAULT:
            self._mode = Mode.HOLD

    def fault(self, reason: str) -> None:
        """Enter a protective stop (tests and fault injection)."""
        self._hold = self._data.qpos[:self._n].copy()
        self._mode = Mode.FAULT
        self._faults = (*self._faults, reason)

    def acknowledge_fault(self) -> None:
        if self._mode is Mode.FAULT:
            self._faults = ()
            self._hold = self._data.qpos[:self._n].copy()
            self._mode = Mode.HOLD

    def reset_cell(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.dof,) or not np.all(np.isfinite(q)):
            raise InputError(f"a reset of the {self.model.id} needs {self.model.dof} finite joint positions [rad]")
        data = self._data
        self._operator.stop()
        data.qpos[:self._n] = q
        data.qpos[self._n:] = 0.0  # a sprung surface back where it stands
        data.qvel[:] = 0.0
        data.qacc[:] = 0.0
        data.qfrc_applied[:] = 0.0
        data.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self._mj, data)
        self._last_tcp = data.site_xpos[self._tcp_site].copy()
        self._hold = q.copy()
        self._target = JointTarget.of(q)
        self._mode = Mode.FAULT if self._mode is Mode.FAULT else Mode.HOLD  # a fault still needs its acknowledge


def _sqrt_psd(matrix: np.ndarray) -> np.ndarray:
    """Square root of a symmetric positive semi-definite matrix."""
    values, vectors = np.linalg.eigh(matrix)
    return (vectors * np.sqrt(np.maximum(values, 0.0))) @ vectors.T
