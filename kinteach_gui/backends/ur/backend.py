"""`URBackend`: a Universal Robots arm as a `RobotBackend`, through the driver process.

The engine thread calls this object as it calls the simulation; nothing here calls ur-rtde.
`connect` starts `driver.run_driver` in a spawned process and waits for its answer; `sync`
returns the driver's next measured cycle from shared memory (every cycle, in order, so a
recording loses none); `command` publishes the reference (joint, or Cartesian in the robot's base
frame); `stop`, `set_freedrive` and `acknowledge_fault` go to the driver at once.
"""

from __future__ import annotations

import collections
import dataclasses
import ipaddress
import multiprocessing
import threading
import time

import numpy as np

from kinteach_gui.backends.protocol import (
    BackendInfo,
    Capability,
    CartesianTarget,
    ControlMode,
    Mode,
    RobotState,
    Target,
    WrenchSource,
    states_after,
)
from kinteach_gui.backends.ur.dashboard import check_resolves
from kinteach_gui.backends.ur.driver import DriverConfig, run_driver
from kinteach_gui.backends.ur.frames import world_T_controller_base
from kinteach_gui.backends.ur.shared_state import CartesianReference, Cycle, DriverMode, SharedState
from kinteach_gui.core.errors import ConnectionCancelled, EngineRefused, RobotConnectionError
from kinteach_gui.core.logs import log_folder
from kinteach_gui.core.transforms import (
    from_ur_pose,
    matrices_to_poses,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_log,
    to_ur_pose,
)
from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import Scene, default_scene

#: What the controller of each robot id must say it is.
MODELS = {"ur3": ("UR3", "CB3"), "ur5": ("UR5", "CB3"), "ur10": ("UR10", "CB3"), "ur5e": ("UR5", "e-Series")}
BUFFER_SECONDS = 60.0
#: No cycle from the driver for this long is a fault of its own (a hung or dead driver process).
DRIVER_SILENCE_S = 0.25
#: A controller on this very machine (the loopback emulator) shares its CPUs with KinTeach: under load its
#: cycles come tens of milliseconds late, which a real controller's never do. For it, silence and stale
#: data count as faults only after these [s] (a real controller: `DRIVER_SILENCE_S` and the driver's 50 ms).
LOOPBACK_SILENCE_S = 1.0
LOOPBACK_STALE_S = 0.5
LOOPBACK_REFERENCE_TIMEOUT_S = 5.0
#: The controller's TCP pose and KinTeach's model of it (at the same joints) may differ by this much at connect.
FRAME_TOLERANCE_M = 0.01
FRAME_TOLERANCE_DEG = 3.0
#: Why a CB3 is driven by joint positions only.
CB3_NO_SENSOR = ("a CB3 has no force/torque sensor: it estimates the wrench from its joint currents, a few newtons off "
                 "and payload-dependent, too coarse to hold a compliant path or control a contact force; an e-Series "
                 "(ur5e) measures it at the flange")


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine (127.0.0.0/8, ::1, localhost)."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip()).is_loopback
    except ValueError:
        return False
_MODES = {DriverMode.HOLD: Mode.HOLD, DriverMode.FREEDRIVE: Mode.FREEDRIVE, DriverMode.TRACKING: Mode.TRACKING,
          DriverMode.FAULT: Mode.FAULT}


#: The connect step before the driver process has reported anything.
STARTING = "starting the driver process"

class URBackend:
    """Parameters
    ----------
    robot : str
        Robot id; must be a UR (`MODELS`).
    host : str
        The controller's address.
    scene : Scene, optional
        For the TCP: poses are computed from the measured joints with KinTeach's own model and
        tool, in the world frame, as for the simulation.

    What it declares: joint position tracking (servoJ) and freedrive (teach mode) on every UR;
    on an e-Series also Cartesian impedance (an admittance on the measured wrench, through
    servoL: `admittance`) and a force-controlled axis (the robot's force mode). The
    controller's ``actual_TCP_force`` is the wrench: measured by the flange's force/torque
    sensor on an e-Series (`WrenchSource.SENSOR`), estimated from joint currents on a CB3
    (`WrenchSource.ESTIMATED`); it is rotated from the robot's base into the world frame. The
    scene's tool centre point is set on the controller for KinTeach's script (setTcp), so
    servoL, force mode and the wrench are about the same point as the poses reported here.
    """

    CONTROL_MODES = frozenset({ControlMode.JOINT_POSITION})
    SENSOR_MODES = frozenset({ControlMode.CARTESIAN_IMPEDANCE, ControlMode.FORCE_AXIS})

    def __init__(self, robot: str, host: str, scene: Scene | None = None, **driver_options) -> None:
        if robot not in MODELS:
            raise RobotConnectionError(f"{robot} is not a Universal Robots arm; the UR backend drives "
                                       f"{', '.join(sorted(MODELS))}")
        self.model = load_robot(robot)
        self._use_scene(scene or default_scene())
        model, series = MODELS[robot]
        self._silence_s = LOOPBACK_SILENCE_S if is_loopback(host) else DRIVER_SILENCE_S
        if is_loopback(host):
            driver_options.setdefault("stale_after_s", LOOPBACK_STALE_S)
            driver_options.setdefault("reference_timeout_s", LOOPBACK_REFERENCE_TIMEOUT_S)
        folder = log_folder()
        if folder is not None and "log_path" not in driver_options:
            driver_options["log_path"] = str(folder / "ur-driver.log")
        self._requested = DriverConfig(host, model, series, tcp=tuple(to_ur_pose(self.scene.flange_T_tcp).tolist()),
                                       **driver_options)
        self.config = self._requested
        self._process = None
        self._shared: SharedState | None = None
        self._info: BackendInfo | None = None
        self._latest: RobotState | None = None
        self._pending: collections.deque[RobotState] = collections.deque()  # read, not yet returned by sync
        self._buffer: collections.deque[RobotState] = collections.deque()
        self._fault_text = ""
        self._driver_lost: str | None = None
        self._last_cycle_at = 0.0
        self._frame_mismatch: str | None = None  # set from the first cycle: see `_check_frames`
        self._frames_checked = False
        self.lost_cycles = 0
        self.polyscope = ""

    # ------------------------------------------------------------ connect
    @property
    def operator(self) -> None:
        return None  # a real robot is moved by a real person

    def connect(self, timeout_s: float = 10.0, cancel: threading.Event | None = None) -> BackendInfo:
        deadline = time.monotonic() + timeout_s
        check_resolves(self._requested.host, 0.5 * timeout_s, cancel)
        if cancel is not None and cancel.is_set():
            raise ConnectionCancelled(f"connecting to {self._requested.host} was cancelled before anything was started")
        context = multiprocessing.get_context("spawn")  # no fork: the app has threads (and maybe Qt)
        # Each network step gives up well before the whole connect does, so the driver names the step that failed.
        self.config = dataclasses.replace(self._requested, timeout_s=min(self._requested.timeout_s, 0.6 * timeout_s))
        self._shared = SharedState(create=True, n_joints=self.model.dof)
        self._commands = context.Queue()
        # Replies on a pipe, not a queue: a queue's feeder thread cannot send while ur-rtde's constructor holds
        # the driver's GIL, and "which step hangs" is exactly what a timeout must report.
        self._replies, sender = context.Pipe(duplex=False)
        self._process = context.Process(target=run_driver, name="kinteach-ur-driver", daemon=True,
                                        args=(self.config, self._shared.name, self._commands, sender))
        self._process.start()
        sender.close()
        step = STARTING
        while True:
            reply = self._reply(max(0.01, min(0.2, deadline - time.monotonic())))
            if cancel is not None and cancel.is_set():
                self._teardown()
                raise ConnectionCancelled(f"connecting to {self.config.host} was cancelled while {step}; "
                                          "nothing was started on the robot") from None
            if reply is None:
                if not self._process.is_alive():
                    self._teardown()
                    raise RobotConnectionError(f"the UR driver process ended while {step}") from None
                if time.monotonic() > deadline:
                    self._teardown()
                    if step == STARTING:  # nothing was sent yet: not the robot's fault
                        raise RobotConnectionError(f"the UR driver process did not start within {timeout_s:g} s (is this "
                                                   "computer overloaded?); nothing was sent to the robot") from None
                    raise RobotConnectionError(f"no answer from the robot at {self.config.host} within {timeout_s:g} s "
                                               f"while {step}") from None
                continue
            kind = reply[0]
            if kind == "progress":
                step = reply[1]
            elif kind == "failed":
                self._teardown()
                raise RobotConnectionError(reply[1])
            elif kind == "connected":
                details = reply[1]
                break
        self.polyscope = details["polyscope"]
        rate = float(details["rate_hz"])
        self._buffer = collections.deque(maxlen=int(BUFFER_SECONDS * rate))
        e_series = self.config.series == "e-Series"
        sensor = WrenchSource.SENSOR if e_series else WrenchSource.ESTIMATED
        modes = self.CONTROL_MODES | self.SENSOR_MODES if e_series else self.CONTROL_MODES
        why_not = () if e_series else tuple((mode, CB3_NO_SENSOR) for mode in sorted(self.SENSOR_MODES))
        self._info = BackendInfo(self.model.id, self.model.joint_names, self.model.lower.copy(),
                                 self.model.upper.copy(), self.model.velocity_limits.copy(), rate,
                                 modes, frozenset({Capability.FREEDRIVE}), sensor, why_not=why_not)
        self._last_cycle_at = time.monotonic()
        self._frames_checked, self._frame_mismatch = False, None  # on every connect: a reconnect is checked too
        first = self._next_state(timeout_s=max(1.0, 20.0 / rate))
        if first is None:
            self._teardown()
            raise RobotConnectionError(f"the robot at {self.config.host} connected but sent no state")
        if self._frame_mismatch:
            self._teardown()
            raise RobotConnectionError(self._frame_mismatch)
        self._latest = first
        self._buffer.append(self._latest)
        return self._info

    def disconnect(self) -> None:
        if self._process is None:
            return
        try:
            self._commands.put(("disconnect",))
            self._process.join(5.0)
        finally:
            self._teardown()

    def _teardown(self) -> None:
        if self._process is not None:
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(2.0)
            self._process = None
            self._commands.close()
            self._commands.join_thread()
            self._replies.close()
        if self._shared is not None:
            self._shared.close()
            self._shared = None
        self._info = None

    @property
    def info(self) -> BackendInfo:
        if self._info is None:
            raise RobotConnectionError("the robot is not connected")
        return self._info

    # -------------------------------------------------------------- cycle
    def sync(self) -> RobotState:
        if self._info is None:
            raise RobotConnectionError("the robot is not connected")
        state = self._next_state(self._silence_s)
        self._latest = self._silent_state() if state is None else state
        self._buffer.append(self._latest)
        return self._latest

    @property
    def behind(self) -> int:
        return len(self._pending) + (self._shared.unread if self._shared is not None else 0)

    def _next_state(self, timeout_s: float) -> RobotState | None:
        deadline = time.monotonic() + timeout_s
        while not self._pending:
            cycles, lost = self._shared.read_cycles()
            self.lost_cycles += lost
            if cycles:
                self._pending.extend(self._states(cycles))
                break
            if time.monotonic() > deadline or not self._process.is_alive():
                return None
            time.sleep(0.0002)
        self._last_cycle_at = time.monotonic()
        self._driver_lost = None
        return self._pending.popleft()

    def _silent_state(self) -> RobotState:
        """A FAULT state when the driver process went quiet: the engine stops on it like on any fault."""
        if self._driver_lost is None:
            if self._process.is_alive():
                self._driver_lost = (f"the UR driver sent nothing for {self._silence_s * 1000:.0f} ms "
                                     "(a blocked connection?): motion stopped")
            elif self._process.exitcode == 0 and self._fault_text:
                self._driver_lost = self._fault_text  # the driver ended itself after a lost link, and said why
            else:
                code = self._process.exitcode
                how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
                self._driver_lost = (f"the UR driver process ended ({how}); the robot's watchdog stops its program; "
                                     "acknowledge to connect again")
            self._shared.request_stop()
        last = self._latest
        return RobotState(last.t, last.q, np.zeros_like(last.qd), last.tcp_pose, last.wrench, Mode.FAULT,
                          (self._driver_lost,), 0.0)

    def _states(self, cycles: list[Cycle]) -> list[RobotState]:
        """The states of ``cycles``, their TCP poses computed in one batch: one at a time, forward kinematics
        cost ~0.5 ms a cycle (1.8 ms on a loaded machine), which at 500 Hz is most of a core, and a client
        that cannot keep up falls ever further behind the robot."""
        q = np.array([c.q for c in cycles])
        poses = matrices_to_poses(tcp_poses(self.model, q, self.scene.flange_T_tcp, self.scene.world_T_base))
        world_R_base = self._world_T_controller[:3, :3]  # the controller's base
        if any(_MODES[c.mode] is Mode.FAULT for c in cycles):  # the driver's text of its fault, once a batch
            self._fault_text = self._shared.read_text() or self._fault_text or "the robot reported a fault"
        if not self._frames_checked:
            self._frames_checked = True
            self._frame_mismatch = self._check_frames(cycles[0], poses[0])
        states = []
        for cycle, pose, joints in zip(cycles, poses, q, strict=True):
            mode = _MODES[cycle.mode]
            faults = (self._fault_text,) if mode is Mode.FAULT else ()
            wrench = np.concatenate([world_R_base @ cycle.force[:3], world_R_base @ cycle.force[3:]])
            states.append(RobotState(cycle.t, joints, cycle.qd.copy(), pose, wrench, mode, faults, cycle.speed_scaling))
        return states

    def _use_scene(self, scene: Scene) -> None:
        """The scene, and the controller's base in its world (both ways: every Cartesian command needs it)."""
        self.scene = scene
        self._world_T_controller = world_T_controller_base(scene.world_T_base)
        self._controller_T_world = np.linalg.inv(self._world_T_controller)

    def _check_frames(self, cycle: Cycle, pose: np.ndarray) -> str | None:
        """Why the controller's own TCP pose disagrees with KinTeach's model at the same joints, or None.

        Compliant motions send poses: a base frame, a tool or a model that differ from the robot's would send the
        arm elsewhere. A robot's calibration moves its TCP by a few millimetres from the nominal model; a wrong
        frame or tool moves it by centimetres.
        """
        world_T_tcp = self._world_T_controller @ from_ur_pose(cycle.tcp)
        offset = float(np.linalg.norm(world_T_tcp[:3, 3] - pose[:3]))
        turn = float(np.degrees(np.linalg.norm(rotation_log(quaternion_to_matrix(pose[3:]).T @ world_T_tcp[:3, :3]))))
        if offset <= FRAME_TOLERANCE_M and turn <= FRAME_TOLERANCE_DEG:
            return None
        return (f"the robot reports its tool centre point {offset * 1000:.0f} mm and {turn:.1f}° away from where "
                f"KinTeach's {self.model.id} model puts it at the same joint angles (at most "
                f"{FRAME_TOLERANCE_M * 1000:.0f} mm and {FRAME_TOLERANCE_DEG:g}°): the robot model chosen, the tool's "
                "TCP in the scene or the robot's base in the scene is not this robot's; nothing was moved")

    def latest_state(self) -> RobotState:
        if self._latest is None:
            raise RobotConnectionError("the robot is not connected")
        return self._latest

    def samples_since(self, t: float) -> list[RobotState]:
        return states_after(self._buffer, t)

    # ----------------------------------------------------------- commands
    def set_freedrive(self, enabled: bool) -> None:
        # Through the shared memory like STOP, not the command queue: the driver sees it at its next cycle whatever the
        # machine's load (the queue's feeder thread may lag by many cycles), and a later STOP still wins.
        if self._process is None:
            raise RobotConnectionError("the robot is not connected")
        self._shared.request_freedrive(bool(enabled))

    def command(self, target: Target) -> None:
        self.info.accepts(target)
        if isinstance(target, CartesianTarget):
            self._shared.write_cartesian(self._in_base(target))
        else:
            self._shared.write_reference(target.q, target.qd)

    def _in_base(self, target: CartesianTarget) -> CartesianReference:
        """``target`` (world frame) as the driver takes it: in the controller's base frame (`frames`). Its feed-forward twist is not
        used: servoL's look-ahead smooths the path instead."""
        base_T_world = self._controller_T_world
        base_R_world = base_T_world[:3, :3]
        position = base_R_world @ target.pose[:3] + base_T_world[:3, 3]
        quaternion = matrix_to_quaternion(base_R_world @ quaternion_to_matrix(target.pose[3:]))
        return CartesianReference(np.concatenate([position, quaternion]), target.stiffness.copy(),
                                  base_R_world @ target.world_R_frame, float(target.damping_ratio),
                                  -1 if target.force_axis is None else int(target.force_axis), float(target.force),
                                  float(target.max_speed))

    def stop(self) -> None:
        if self._shared is not None:
            self._shared.request_stop()

    def set_scene(self, scene: Scene) -> None:
        # The tool centre point goes to the controller for KinTeach's own script only (setTcp); the one set in
        # PolyScope is the integrator's, and other programs keep it.
        self._use_scene(scene)
        self._requested = dataclasses.replace(self._requested, tcp=tuple(to_ur_pose(scene.flange_T_tcp).tolist()))
        self.config = dataclasses.replace(self.config, tcp=self._requested.tcp)
        if self._process is not None:
            self._send(("tcp", self._requested.tcp))

    def reset_cell(self, q: np.ndarray) -> None:
        raise EngineRefused("a real UR cannot be reset to a configuration; jog it there (Move tab) or guide it by hand")

    def acknowledge_fault(self, timeout_s: float = 15.0) -> None:
        """Ask the driver to recover; waits for its answer and raises `RobotConnectionError` saying what still blocks."""
        deadline = time.monotonic() + timeout_s
        if self._process is not None and not self._process.is_alive():  # the driver died: start a new one
            self._reconnect(timeout_s)
            return
        self._drain_replies()
        self._send(("acknowledge",))
        while time.monotonic() < deadline:
            reply = self._reply(0.1)
            if reply is None:
                if not self._process.is_alive():
                    raise RobotConnectionError("the UR driver process ended during recovery") from None
                continue
            if reply[0] == "ack":
                if reply[1] is None:  # recovered on the robot: a new driver, with every check of connecting
                    self._reconnect(max(1.0, deadline - time.monotonic()))
                    return
                if not reply[1]:
                    raise RobotConnectionError(f"the fault is not cleared: {reply[2]}")
                return
        raise RobotConnectionError(f"the robot did not finish recovering within {timeout_s:g} s")

    def _reconnect(self, timeout_s: float) -> None:
        self._teardown()  # SIGTERM: no ur-rtde teardown runs; the OS closes its sockets
        self._pending.clear()
        try:
            self.connect(timeout_s)
        except RobotConnectionError as exc:
            raise RobotConnectionError(f"the fault is not cleared: reconnecting failed: {exc}") from None
        self._fault_text = ""

    def _reply(self, timeout_s: float) -> tuple | None:
        try:
            return self._replies.recv() if self._replies.poll(timeout_s) else None
        except EOFError:  # the driver process is gone
            return None

    def _drain_replies(self) -> None:
        while self._reply(0.0) is not None:
            pass

    def _send(self, message: tuple) -> None:
        if self._process is None:
            raise RobotConnectionError("the robot is not connected")
        self._commands.put(message)

