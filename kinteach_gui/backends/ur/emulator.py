"""A loopback Universal Robots controller for tests and for users without a robot.

It serves, on 127.0.0.1 only, what ur-rtde talks to:

* the dashboard server (29999): the text commands ur-rtde and KinTeach send;
* the script port (30003): it takes the program ur-rtde uploads and "runs" it by executing
  the command-register protocol that program speaks (input_int_register_0 = command,
  input_double_registers = arguments, output_int_register_0 = 1 ready / 2 done);
* RTDE (30004), protocol version 2: V, v, O, I, S, P, U and M packages.

The arm is our MuJoCo simulation of the same robot (`SimulationBackend`) in a scene of the
caller's choice (its tool, obstacles and declared contact surface), stepped at the controller's
rate: 125 Hz for CB3, 500 Hz for e-Series. servoJ follows joints; servoL follows the TCP the
client set (set_tcp) through a stiff Cartesian impedance (`SERVO_L_STIFFNESS`: a real
controller's servoL is stiffer still); force_mode makes one translational axis of its task
frame compliant, pushing with the force asked at no more than its speed limit (the simulation's
force axis), and zero_ftsensor tares the wrench. Poses and the wrench go out as a controller
sends them: in the base frame, about the client's TCP. Faults can be injected
(`inject`): a dropped connection, protective stop, safeguard stop, emergency stop, speed
scaling 0, stale time stamps, a delayed handshake, remote control off.

Run it in its own process (`kinteach-cli ur-emulator` or `emulator_process`): ur-rtde holds
the GIL while it connects, so an emulator in the same process would deadlock.

A real controller's clock never waits for its client. This one shares the machine's CPUs with
the client, so under load its cycles would come late or be missed for reasons a real robot
never has. With ``lockstep`` (what the tests use) each cycle waits until the driver has
answered the previous one (its command register written), so what the driver sees does not
depend on the machine's load; a driver silent for `LOCKSTEP_SILENCE_S` (killed, in a fault, or
reading frozen time stamps) no longer holds the clock, so the watchdog and stale-data faults
still happen as on a robot.
"""

from __future__ import annotations

import enum
import logging
import re
import socket
import struct
import threading
import time
from dataclasses import dataclass

import numpy as np

from kinteach_gui.backends.corrective_intent import SteadyPush
from kinteach_gui.backends.protocol import CartesianTarget, JointTarget
from kinteach_gui.backends.simulation import TIMESTEP, SimulationBackend
from kinteach_gui.backends.ur import rtde_wire as wire
from kinteach_gui.backends.ur.frames import world_T_controller_base
from kinteach_gui.core.errors import RobotConnectionError, UnknownChoiceError
from kinteach_gui.core.transforms import (
    from_ur_pose,
    matrix_to_quaternion,
    pose,
    poses_to_matrices,
    rotation_exp,
    rotation_log,
    to_ur_pose,
)

log = logging.getLogger(__name__)

HOST = "127.0.0.1"
DASHBOARD_PORT, SCRIPT_PORT, RTDE_PORT = 29999, 30003, 30004
#: A real controller refuses to unlock a protective stop sooner than this after it happened.
UNLOCK_DELAY_S = 5.0
#: With lockstep, a driver that has written no command for this long [s] no longer holds the clock.
LOCKSTEP_SILENCE_S = 0.5

# ur-rtde's command numbers (RTDE::RobotCommand::Type) that the emulator carries out.
CMD_NONE, CMD_MOVEJ, CMD_SERVOJ, CMD_SERVO_STOP, CMD_SERVOL = 0, 1, 11, 16, 24
CMD_FORCE_MODE, CMD_FORCE_MODE_STOP, CMD_ZERO_FT_SENSOR, CMD_SET_TCP = 6, 7, 8, 29
CMD_TEACH, CMD_END_TEACH, CMD_PROTECTIVE_STOP, CMD_STOPL, CMD_STOPJ = 18, 19, 31, 33, 34
CMD_SET_WATCHDOG, CMD_FREEDRIVE, CMD_END_FREEDRIVE, CMD_WATCHDOG, CMD_STOP_SCRIPT = 35, 52, 53, 99, 255
#: Commands the uploaded script processes every cycle and answers "ready" (its realtime list).
REALTIME = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})

# RTDE enumerations (UR's RTDE guide).
ROBOT_MODE_POWER_OFF, ROBOT_MODE_RUNNING = 3, 7
SAFETY_NORMAL, SAFETY_PROTECTIVE_STOP, SAFETY_SAFEGUARD_STOP, SAFETY_ROBOT_EMERGENCY_STOP = 1, 3, 5, 7
SAFETY_NAMES = {1: "NORMAL", 2: "REDUCED", 3: "PROTECTIVE_STOP", 4: "RECOVERY", 5: "SAFEGUARD_STOP",
                6: "SYSTEM_EMERGENCY_STOP", 7: "ROBOT_EMERGENCY_STOP", 8: "VIOLATION", 9: "FAULT"}
ROBOT_MODE_NAMES = {3: "POWER_OFF", 4: "POWER_ON", 5: "IDLE", 7: "RUNNING"}
_SAFETY_BITS = {SAFETY_NORMAL: 1 << 0, SAFETY_PROTECTIVE_STOP: 1 << 2, SAFETY_SAFEGUARD_STOP: 1 << 4,
                SAFETY_ROBOT_EMERGENCY_STOP: (1 << 6) | (1 << 7)}
RUNTIME_STOPPED, RUNTIME_PLAYING, RUNTIME_PAUSED = 1, 2, 4
#: [N/m ×3, N m/rad ×3] How stiffly servoL holds the TCP on its target (the simulation's Cartesian impedance).
SERVO_L_STIFFNESS = np.array([20000.0, 20000.0, 20000.0, 1000.0, 1000.0, 1000.0])
#: [s] servoL's target velocity (fed forward) is low-passed over this.
SERVO_L_VELOCITY_FILTER_S = 0.02


class Fault(str, enum.Enum):
    """What `URControllerEmulator.inject` can do to the controller."""

    DROP = "drop"  # close every RTDE connection mid-stream
    PROTECTIVE_STOP = "protective-stop"
    SAFEGUARD_STOP = "safeguard-stop"
    EMERGENCY_STOP = "emergency-stop"
    SPEED_ZERO = "speed-zero"  # speed scaling 0 (slider or a safety reduction)
    STALE = "stale-timestamps"  # RTDE keeps sending, with a frozen time stamp
    DELAYED_HANDSHAKE = "delayed-handshake"  # answer RTDE handshakes only after ``seconds``
    REMOTE_OFF = "remote-control-off"
    CLEAR = "clear"  # the door closes, the button is released, the slider returns: what can clear by itself does


@dataclass(frozen=True, slots=True)
class ControllerProfile:
    """What the emulated controller says about itself."""

    model: str  # "UR5"
    series: str  # "CB3" or "e-Series"
    version: tuple[int, int, int, int]
    rate_hz: float

    @property
    def polyscope(self) -> str:
        return ".".join(str(v) for v in self.version)


_CB3 = (3, 15, 7, 106331)
_ESERIES = (5, 11, 6, 108249)


def profile_for(robot: str) -> ControllerProfile:
    """The controller of a UR robot id (``ur3``, ``ur5``, ``ur10``: CB3 at 125 Hz; ``ur5e``: e-Series at 500 Hz)."""
    profiles = {
        "ur3": ControllerProfile("UR3", "CB3", _CB3, 125.0),
        "ur5": ControllerProfile("UR5", "CB3", _CB3, 125.0),
        "ur10": ControllerProfile("UR10", "CB3", _CB3, 125.0),
        "ur5e": ControllerProfile("UR5", "e-Series", _ESERIES, 500.0),
    }
    if robot not in profiles:
        raise UnknownChoiceError("Universal Robots robot", robot, sorted(profiles))
    return profiles[robot]


class _Script:
    """The program ur-rtde uploads, as the emulator runs it: its command-register state machine."""

    def __init__(self, name: str, int_offset: int, float_offset: int) -> None:
        self.name = name
        self.int_offset = int_offset
        self.float_offset = float_offset
        self.executing = False  # a regular command was processed; wait for the client's NO_CMD
        self.servoing = False
        self.move: tuple[np.ndarray, np.ndarray, float, float] | None = None  # start, goal, t0, duration


def _along(vector: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The part (3,) of ``vector`` (3,) along the unit ``axis`` (3,)."""
    return (vector @ axis) * axis


class URControllerEmulator:
    """The loopback controller. ``start`` binds the three ports; ``stop`` closes everything.

    Parameters
    ----------
    robot : str
        UR robot id; the controller reports this model and rate.
    ports : (int, int, int)
        Dashboard, script and RTDE ports (the real ones by default).
    unlock_delay_s : float
        How soon after a protective stop it may be unlocked [s] (5 s on a real controller).
    lockstep : bool
        Hold each cycle until the driver has answered the last one (the module's docstring).
    scene : Scene, optional
        The cell the simulated arm works in (default: the table and no tool).
    """

    def __init__(self, robot: str, ports: tuple[int, int, int] = (DASHBOARD_PORT, SCRIPT_PORT, RTDE_PORT),
                 unlock_delay_s: float = UNLOCK_DELAY_S, lockstep: bool = False, scene=None) -> None:
        self.profile = profile_for(robot)
        self.robot = robot
        self.ports = ports
        self.unlock_delay_s = unlock_delay_s
        self.lockstep = bool(lockstep)
        self.sim = SimulationBackend(robot, scene=scene, realtime=False)
        self._lock = threading.RLock()
        self._answered = threading.Condition(self._lock)  # the driver wrote its command register
        self._answers = 0
        self._answered_at = -float("inf")  # time.monotonic() of the last answer
        self._running = threading.Event()
        self._threads: list[threading.Thread] = []
        self._listeners: list[socket.socket] = []
        self._sessions: list[_RtdeSession] = []
        self._clients: list[socket.socket] = []
        self.cycle = 0
        self.time = 0.0
        self.frozen_time: float | None = None
        self.robot_mode = ROBOT_MODE_RUNNING
        self.safety_mode = SAFETY_NORMAL
        self.safety_since = 0.0
        self.remote_control = True
        self.speed_zero = False
        self.handshake_delay_s = 0.0
        self.script: _Script | None = None
        self.paused = False
        self.teach = False
        self.watchdog_hz = 0.0
        self.watchdog_last = 0.0
        self.inputs_int = [0] * wire.REGISTER_COUNT
        self.inputs_double = [0.0] * wire.REGISTER_COUNT
        self.outputs_int = [0] * wire.REGISTER_COUNT
        self.outputs_double = [0.0] * wire.REGISTER_COUNT
        self.servo_target: np.ndarray | None = None
        self.servo_time = 0.002
        self.reference = np.zeros(6)
        self.flange_T_tcp = np.eye(4)  # the client's TCP (set_tcp); the controller's default is the flange
        self.servo_pose: np.ndarray | None = None  # servoL's target, base_T_tcp (4, 4)
        self.pose_reference: np.ndarray | None = None  # where servoL's smoothing has got to (4, 4)
        self.servo_velocity = np.zeros(6)  # fed forward: the target's velocity, filtered [m/s, rad/s], base frame
        self._target_velocity = np.zeros(6)  # between the last two servoL targets
        self._target_at = 0.0  # the controller's time of the last servoL command [s]
        # base_R_task, the compliant axis (None: force mode on no axis), force [N], speed [m/s]
        self.force_mode: tuple[np.ndarray, int | None, float, float] | None = None
        self.ft_zero = np.zeros(6)
        self.last_servo_cycle = -1  # the last cycle whose servoJ moved the target (fault tests)
        self.fault_cycle = -1
        self.log: list[str] = []

    # ----------------------------------------------------------------- life
    def start(self) -> None:
        """Bind the ports and start serving; raises `RobotConnectionError` naming a busy port."""
        self.sim.connect()
        self.reference = self.sim.latest_state().q.copy()
        servers = (self._serve_dashboard, self._serve_script, self._serve_rtde)
        for port in self.ports:
            listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                listener.bind((HOST, port))
            except OSError as exc:
                listener.close()
                self.stop()
                raise RobotConnectionError(
                    f"port {port} on {HOST} is busy ({exc.strerror}): another UR emulator or robot driver is "
                    "running on this machine; stop it first"
                ) from None
            listener.listen(8)
            self._listeners.append(listener)
        self._running.set()
        for listener, serve in zip(self._listeners, servers, strict=True):
            self._spawn(self._accept_loop, listener, serve)
        self._spawn(self._control_loop)

    def stop(self) -> None:
        self._running.clear()
        with self._answered:
            self._answered.notify_all()  # a lockstep wait ends now
        for sock in [*self._listeners, *self._clients]:
            _close(sock)
        for session in list(self._sessions):
            session.close()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(2.0)
        self._threads.clear()
        self._listeners.clear()

    def _spawn(self, target, *args) -> None:
        thread = threading.Thread(target=target, args=args, daemon=True, name=f"ur-emulator-{target.__name__}")
        thread.start()
        self._threads.append(thread)

    # ------------------------------------------------------------- faults
    def inject(self, fault: str, seconds: float = 3.0) -> None:
        """Inject a `Fault` (by value); ``seconds`` is the handshake delay."""
        try:
            kind = Fault(fault)
        except ValueError:
            raise UnknownChoiceError("fault", fault, [f.value for f in Fault]) from None
        with self._lock:
            self.fault_cycle = self.cycle
            self._note(f"fault injected: {kind.value}")
            if kind is Fault.DROP:
                for session in list(self._sessions):
                    session.close()
            elif kind is Fault.PROTECTIVE_STOP:
                self._safety_stop(SAFETY_PROTECTIVE_STOP)
            elif kind is Fault.SAFEGUARD_STOP:
                self._safety_stop(SAFETY_SAFEGUARD_STOP)
            elif kind is Fault.EMERGENCY_STOP:
                self._safety_stop(SAFETY_ROBOT_EMERGENCY_STOP)
                self.robot_mode = ROBOT_MODE_POWER_OFF
            elif kind is Fault.SPEED_ZERO:
                self.speed_zero = True
            elif kind is Fault.STALE:
                self.frozen_time = self.time
            elif kind is Fault.DELAYED_HANDSHAKE:
                self.handshake_delay_s = float(seconds)
            elif kind is Fault.REMOTE_OFF:
                self.remote_control = False
            elif kind is Fault.CLEAR:
                self.speed_zero = False
                self.frozen_time = None
                self.handshake_delay_s = 0.0
                self.remote_control = True
                if self.safety_mode in (SAFETY_SAFEGUARD_STOP, SAFETY_ROBOT_EMERGENCY_STOP):
                    self.safety_mode = SAFETY_NORMAL  # door closed / button released; the program stays stopped
                    self.robot_mode = ROBOT_MODE_RUNNING

    def _safety_stop(self, mode: int) -> None:
        """The controller stops the arm at once and the program with it."""
        self.safety_mode = mode
        self.safety_since = self.time
        self._end_program("safety stop: " + SAFETY_NAMES[mode])

    def _end_program(self, why: str) -> None:
        if self.script is not None:
            self._note(f"program {self.script.name} stopped ({why})")
        self.script = None
        self.paused = False
        self.teach = False
        self._answered.notify_all()  # no program, no lockstep: the clock goes on at once (the caller holds the lock)
        self.servo_target = None
        self.servo_pose = self.pose_reference = self.force_mode = None
        self.watchdog_hz = 0.0
        self.outputs_int[0] = 0
        self.sim.stop()
        self.reference = self.sim.latest_state().q.copy()

    def start_demo(self, name: str, seconds: float, seed: int = 0) -> None:
        """Move the simulated hand along a scripted demonstration (the arm follows only in teach mode)."""
        with self._lock:
            self.sim.operator.play(name, seconds, seed)

    def push(self, force, seconds: float) -> None:
        """The simulated hand leans on the tool with ``force`` (3,) [N, world frame] for ``seconds`` [s]; the
        force/torque sensor feels it (an inspection or a refinement by pushing)."""
        push = SteadyPush(force, seconds)  # raises InputError naming what is wrong
        with self._lock:
            self.sim.operator.guide(push)

    def status(self) -> dict:
        """What tests and the command line want to know (plain values: it crosses a process pipe)."""
        with self._lock:
            state = self.sim.latest_state()
            return {"cycle": self.cycle, "time": self.time, "program_running": self.script is not None,
                    "teach": self.teach, "safety_mode": SAFETY_NAMES.get(self.safety_mode, str(self.safety_mode)),
                    "q": state.q.tolist(), "qd": state.qd.tolist(), "last_servo_cycle": self.last_servo_cycle,
                    "fault_cycle": self.fault_cycle, "sessions": len(self._sessions), "watchdog_hz": self.watchdog_hz,
                    "demo_running": self.sim.operator.playing, "servo_l": self.servo_pose is not None,
                    "force_mode": None if self.force_mode is None else {
                        "axis": self.force_mode[1], "force": self.force_mode[2], "speed": self.force_mode[3]},
                    "tcp": to_ur_pose(self.flange_T_tcp).tolist(),
                    "rate_hz": self.profile.rate_hz, "lockstep": self.lockstep, "log": list(self.log[-50:])}

    def _note(self, text: str) -> None:
        log.info("UR emulator: %s", text)
        self.log.append(f"{self.time:.3f} {text}")

    # ------------------------------------------------------ control loop
    def _control_loop(self) -> None:
        period = 1.0 / self.profile.rate_hz
        steps = max(1, int(round(period / TIMESTEP)))
        next_tick = time.monotonic()
        while self._running.is_set():
            with self._lock:
                self._cycle(steps, period)
                packages = [(session, session.output_package(self)) for session in self._sessions if session.streaming]
                answers = self._answers
            for session, data in packages:
                if data is not None:
                    session.send(data)
            if self.lockstep:
                self._await_answer(answers)
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.1:  # fell far behind (a paused process): do not try to catch up
                next_tick = time.monotonic()

    def _await_answer(self, answers: int) -> None:
        """Wait until the driver has answered more than ``answers`` times, unless it has gone silent."""
        with self._answered:
            while self._running.is_set() and self.script is not None and self._answers == answers:
                left = self._answered_at + LOCKSTEP_SILENCE_S - time.monotonic()
                if left <= 0:
                    return
                self._answered.wait(left)

    def _cycle(self, steps: int, period: float) -> None:
        self.cycle += 1
        self.time += period
        if self.script is not None and not self.paused:
            self._watchdog()
            if self.script is not None:
                self._run_script(period)
        moving = self.script is not None and self.safety_mode == SAFETY_NORMAL and not self.teach
        if moving and self.servo_pose is not None:
            self._servo_l(steps, period)
        elif moving and self.servo_target is not None:
            scale = 0.0 if self.speed_zero else 1.0
            # servoj(q, t): the target is reached in t, slowed by the speed scaling (0 halts it).
            share = min(1.0, scale * period / max(self.servo_time, period))
            previous = self.reference.copy()
            self.reference = self.reference + (self.servo_target - self.reference) * share
            velocity = (self.reference - previous) / period
            for _ in range(steps):
                self.sim.command(JointTarget(self.reference, velocity))
                self.sim.sync()
        else:
            for _ in range(steps):
                self.sim.sync()

    def _servo_l(self, steps: int, period: float) -> None:
        """servoL (and force mode): the simulation's Cartesian impedance toward the target, reached in servo time.

        The velocity fed forward is the target's own, measured between servoL commands and low-passed over
        `SERVO_L_VELOCITY_FILTER_S` (a controller's servo smooths its target; a per-cycle difference of a target that
        comes every second cycle, late or early, would shake the arm through the impedance's damping)."""
        scale = 0.0 if self.speed_zero else 1.0
        share = min(1.0, scale * period / max(self.servo_time, period))
        previous = self.pose_reference
        turn = rotation_log(self.servo_pose[:3, :3] @ previous[:3, :3].T)
        self.pose_reference = pose(rotation_exp(share * turn) @ previous[:3, :3],
                                   previous[:3, 3] + share * (self.servo_pose[:3, 3] - previous[:3, 3]))
        direction = self._compliant_direction()
        if direction is not None:
            # Along the compliant axis the controller's target is where the force has put the tool: when the axis
            # leaves force mode the arm holds there and servoL takes it on, rather than springing back to a target
            # the force kept it from (below a surface: a blow of tens of newtons).
            self.pose_reference[:3, 3] += _along(self._measured()[0][:3, 3] - self.pose_reference[:3, 3], direction)
        self.servo_velocity += min(1.0, period / SERVO_L_VELOCITY_FILTER_S) * (scale * self._target_velocity
                                                                              - self.servo_velocity)
        world_T_base = world_T_controller_base(self.sim.scene.world_T_base)  # a controller's base (`frames`)
        world_R_base = world_T_base[:3, :3]
        # The client's TCP → the flange → the simulation's TCP (its scene's tool).
        world_T_tcp = (world_T_base @ self.pose_reference @ np.linalg.inv(self.flange_T_tcp)
                       @ self.sim.scene.flange_T_tcp)
        twist = np.concatenate([world_R_base @ self.servo_velocity[:3], world_R_base @ self.servo_velocity[3:]])
        target_pose = np.concatenate([world_T_tcp[:3, 3], matrix_to_quaternion(world_T_tcp[:3, :3])])
        if direction is None:
            target = CartesianTarget(target_pose, twist, SERVO_L_STIFFNESS)
        else:
            # Nothing fed forward in force mode: through the damping of the contact, a target that comes every
            # second cycle shook the force by several newtons while the tool slid (0.11 N without).
            base_R_task, axis, force, speed = self.force_mode
            target = CartesianTarget(target_pose, np.zeros(6), SERVO_L_STIFFNESS, world_R_base @ base_R_task,
                                     force_axis=axis, force=force, max_speed=speed)
        for _ in range(steps):
            self.sim.command(target)
            self.sim.sync()

    def _measured(self) -> tuple[np.ndarray, np.ndarray]:
        """base_T_tcp (4, 4) of the client's TCP and the wrench (6,) on the tool about it, in the controller's base
        frame, tared."""
        state = self.sim.latest_state()
        base_T_world = np.linalg.inv(world_T_controller_base(self.sim.scene.world_T_base))
        base_T_sim = base_T_world @ poses_to_matrices(state.tcp_pose[None])[0]
        base_T_tcp = base_T_sim @ np.linalg.inv(self.sim.scene.flange_T_tcp) @ self.flange_T_tcp
        force = base_T_world[:3, :3] @ state.wrench[:3]
        torque = base_T_world[:3, :3] @ state.wrench[3:] + np.cross(base_T_sim[:3, 3] - base_T_tcp[:3, 3], force)
        return base_T_tcp, np.concatenate([force, torque]) - self.ft_zero

    def _watchdog(self) -> None:
        if self.watchdog_hz > 0 and self.time - self.watchdog_last > 1.0 / self.watchdog_hz:
            self._end_program(f"RTDE watchdog: input_int_register_{self.script.int_offset} not updated for "
                              f"{1.0 / self.watchdog_hz:.3f} s")

    def _run_script(self, period: float) -> None:
        script = self.script
        regs = self.inputs_int
        cmd = regs[script.int_offset]
        if script.move is not None:
            self._continue_move(script)
            return
        if cmd in REALTIME:
            self._process(script, cmd)
            self.outputs_int[script.int_offset] = 1
        elif cmd == CMD_NONE:
            script.executing = False
            self.outputs_int[script.int_offset] = 1
        elif not script.executing:
            script.executing = True
            self._process(script, cmd)
            if self.script is not None and script.move is None:
                self.outputs_int[script.int_offset] = 2

    def _floats(self, script: _Script, first: int, count: int) -> np.ndarray:
        start = script.float_offset + first
        return np.array(self.inputs_double[start:start + count])

    def _process(self, script: _Script, cmd: int) -> None:
        if cmd == CMD_SERVOJ:
            target = self._floats(script, 0, 6)
            self.servo_time = float(self.inputs_double[script.float_offset + 8]) or 0.002
            if self.servo_target is None or np.any(target != self.servo_target):
                self.last_servo_cycle = self.cycle
            if self.servo_target is None:
                self.reference = self.sim.latest_state().q.copy()
            self.servo_target = target
            self.servo_pose = self.pose_reference = None
            script.servoing = True
        elif cmd == CMD_SERVOL:
            target = from_ur_pose(self._floats(script, 0, 6))
            self.servo_time = float(self.inputs_double[script.float_offset + 8]) or 0.002
            if self.servo_pose is None or np.any(target != self.servo_pose):
                self.last_servo_cycle = self.cycle
            if self.pose_reference is None:
                self.pose_reference = self._measured()[0]
                self.servo_velocity = np.zeros(6)
                self._target_velocity = np.zeros(6)
            else:  # since the last servoL (zero for a target held: a stale velocity would push the arm off it)
                elapsed = max(self.time - self._target_at, 1.0 / self.profile.rate_hz)
                self._target_velocity = np.concatenate([
                    target[:3, 3] - self.servo_pose[:3, 3],
                    rotation_log(target[:3, :3] @ self.servo_pose[:3, :3].T)]) / elapsed
                axis = self._compliant_direction()
                if axis is not None:  # the force decides where the tool goes along it, not servoL's target
                    self._target_velocity[:3] -= _along(self._target_velocity[:3], axis)
            self._target_at = self.time
            self.servo_pose = target
            self.servo_target = None
            script.servoing = True
        elif cmd == CMD_FORCE_MODE:
            self._set_force_mode(script)
        elif cmd == CMD_FORCE_MODE_STOP:  # ur-rtde's script ends force mode with stopl(10)
            self.force_mode = self.servo_pose = self.pose_reference = self.servo_target = None
            self.sim.stop()
            self.reference = self.sim.latest_state().q.copy()
        elif cmd == CMD_ZERO_FT_SENSOR:
            self.ft_zero = self.ft_zero + self._measured()[1]
        elif cmd == CMD_SET_TCP:
            self.flange_T_tcp = from_ur_pose(self._floats(script, 0, 6))
            self._note(f"TCP set to {np.round(self._floats(script, 0, 6), 4).tolist()}")
        elif cmd in (CMD_SERVO_STOP, CMD_STOPJ, CMD_STOPL):
            self.servo_target = None
            self.servo_pose = self.pose_reference = None
            script.servoing = False
            self.sim.stop()
            self.reference = self.sim.latest_state().q.copy()
        elif cmd in (CMD_TEACH, CMD_FREEDRIVE):
            if cmd == CMD_FREEDRIVE and self.profile.version < (5, 10, 0, 0):
                self._end_program("freedrive_mode() needs PolyScope 5.10 or newer")
                return
            self.servo_target = None
            self.teach = True
            self.sim.set_freedrive(True)
        elif cmd in (CMD_END_TEACH, CMD_END_FREEDRIVE):
            self.teach = False
            self.sim.set_freedrive(False)
            self.reference = self.sim.latest_state().q.copy()
        elif cmd == CMD_SET_WATCHDOG:
            self.watchdog_hz = float(self.inputs_double[script.float_offset])
            self.watchdog_last = self.time
        elif cmd == CMD_PROTECTIVE_STOP:
            self._safety_stop(SAFETY_PROTECTIVE_STOP)
        elif cmd == CMD_MOVEJ:
            goal = self._floats(script, 0, 6)
            start = self.sim.latest_state().q.copy()
            speed = max(float(self.inputs_double[script.float_offset + 6]), 0.05)
            self.servo_target = None
            script.move = (start, goal, self.time, max(float(np.max(np.abs(goal - start))) / speed * 1.875, 0.1))
        elif cmd == CMD_STOP_SCRIPT:
            self._end_program("stop script received")
        # every other command of the script: accepted and done, without effect on the emulated arm

    def _set_force_mode(self, script: _Script) -> None:
        """force_mode(task_frame, selection, wrench, type, limits): registers float 0–17, int 1 (type), int 2–7."""
        task = from_ur_pose(self._floats(script, 0, 6))
        wrench, limits = self._floats(script, 6, 6), self._floats(script, 12, 6)
        offset = script.int_offset
        kind = self.inputs_int[offset + 1]
        selection = [self.inputs_int[offset + 2 + k] for k in range(6)]
        compliant = [k for k in range(6) if selection[k]]
        if kind != 2 or any(k >= 3 for k in compliant) or len(compliant) > 1:
            self._end_program(f"force_mode(type {kind}, selection {selection}): the emulator models type 2 with at most "
                              "one compliant translational axis")
            return
        leaving = self._compliant_direction()
        if leaving is not None and not compliant and self.servo_pose is not None:
            # servoL takes the axis on from where the tool is: its target there, and the velocity measured toward
            # it, start from the tool (a target the force kept the tool from is no velocity to feed forward).
            self.servo_pose = self.servo_pose.copy()
            self.servo_pose[:3, 3] += _along(self._measured()[0][:3, 3] - self.servo_pose[:3, 3], leaving)
            self.servo_velocity[:3] -= _along(self.servo_velocity[:3], leaving)
        # On no axis it is still force mode (every axis follows servoL) until force_mode_stop.
        self.force_mode = (task[:3, :3], compliant[0], float(wrench[compliant[0]]),
                           float(limits[compliant[0]])) if compliant else (task[:3, :3], None, 0.0, 0.0)

    def _compliant_direction(self) -> np.ndarray | None:
        """The force-controlled axis (3,) in the controller's base frame, or None (no force mode, or on no axis)."""
        if self.force_mode is None or self.force_mode[1] is None:
            return None
        return self.force_mode[0][:, self.force_mode[1]]

    def _continue_move(self, script: _Script) -> None:
        start, goal, t0, duration = script.move
        f = min(1.0, (self.time - t0) / duration)
        s = 10 * f**3 - 15 * f**4 + 6 * f**5
        self.servo_target = start + (goal - start) * s
        self.servo_time = 1.0 / self.profile.rate_hz
        if f >= 1.0:
            script.move = None
            self.outputs_int[script.int_offset] = 2

    # --------------------------------------------------------- servers
    def _accept_loop(self, listener: socket.socket, serve) -> None:
        while self._running.is_set():
            try:
                conn, _ = listener.accept()
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._clients.append(conn)
            self._spawn(serve, conn)

    def _serve_dashboard(self, conn: socket.socket) -> None:
        try:
            conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
            reader = conn.makefile("rb")
            for raw in reader:
                line = raw.decode(errors="replace").strip()
                reply = self._dashboard(line)
                conn.sendall(reply.encode() + b"\n")
                if line == "quit":
                    break
        except OSError:
            pass
        finally:
            _close(conn)

    def _dashboard(self, line: str) -> str:
        command = line.lower()
        with self._lock:
            running = self.script is not None
            if command == "polyscopeversion":
                return f"URSoftware {self.profile.polyscope} (Nov 29 2022)"
            if command == "is in remote control":
                if self.profile.series == "CB3":
                    return "could not understand: 'is in remote control'"
                return "true" if self.remote_control else "false"
            if command == "get robot model":
                return self.profile.model
            if command == "get serial number":
                return "20235500001" if self.profile.series == "e-Series" else "2018300001"
            if command == "running":
                return f"Program running: {'true' if running else 'false'}"
            if command == "robotmode":
                return f"Robotmode: {ROBOT_MODE_NAMES.get(self.robot_mode, 'RUNNING')}"
            if command in ("safetystatus", "safetymode"):
                return f"{'Safetystatus' if command == 'safetystatus' else 'Safetymode'}: {SAFETY_NAMES[self.safety_mode]}"
            if command == "programstate":
                return f"PLAYING {self.script.name}.urp" if running else "STOPPED <unnamed>"
            if command == "stop":  # idempotent, as ur-rtde expects: it stops the script, then asks again
                if not self.remote_control:
                    return "Failed to execute: stop"
                if running:
                    self._end_program("dashboard stop")
                return "Stopped"
            if command == "pause":
                self.paused = running
                return "Pausing program" if running else "Failed to execute: pause"
            if command == "unlock protective stop":
                if self.safety_mode != SAFETY_PROTECTIVE_STOP:
                    return "Cannot unlock protective stop, robot is not protective stopped"
                if self.time - self.safety_since < self.unlock_delay_s:
                    return ("Cannot unlock protective stop until 5s after occurrence. "
                            "Always inspect cause of protective stop before unlocking")
                self.safety_mode = SAFETY_NORMAL
                self._note("protective stop unlocked")
                return "Protective stop releasing"
            if command == "close safety popup":
                return "closing safety popup"
            if command == "close popup":
                return "closing popup"
            if command == "power on":
                if self.safety_mode == SAFETY_ROBOT_EMERGENCY_STOP:
                    return "Failed to execute: power on (emergency stop is active)"
                self.robot_mode = ROBOT_MODE_RUNNING
                return "Powering on"
            if command == "brake release":
                return "Brake releasing"
            if command == "quit":
                return "Disconnected"
        return f"could not understand: '{line}'"

    def _serve_script(self, conn: socket.socket) -> None:
        text = ""
        try:
            while self._running.is_set():
                data = conn.recv(65536)
                if not data:
                    return
                text += data.decode(errors="replace")
                text = self._take_program(text)
        except OSError:
            pass
        finally:
            _close(conn)

    def _take_program(self, text: str) -> str:
        """Start the first complete ``def name(): … end`` program in ``text``; return what is left."""
        header = re.search(r"^def (\w+)\(\):", text, re.MULTILINE)
        if header is None:
            return text
        end = re.search(r"^end\b.*$", text[header.end():], re.MULTILINE)
        if end is None:
            return text
        body = text[header.start():header.end() + end.end()]
        rest = text[header.end() + end.end():]
        with self._lock:
            if not self.remote_control:
                self._note("program ignored: the robot is not in remote control")
                return rest
            if self.safety_mode != SAFETY_NORMAL or self.robot_mode != ROBOT_MODE_RUNNING:
                self._note("program ignored: the robot is not ready (safety or power)")
                return rest
            int_offset = re.search(r"reg_offset_int\s*=\s*(\d+)", body)
            float_offset = re.search(r"reg_offset_float\s*=\s*(\d+)", body)
            self._end_program("a new program was sent")
            self.script = _Script(header.group(1), int(int_offset.group(1)) if int_offset else 0,
                                  int(float_offset.group(1)) if float_offset else 0)
            self.outputs_int[self.script.int_offset] = 1
            self.watchdog_last = self.time
            self._note(f"program {self.script.name} started")
        return rest

    def _serve_rtde(self, conn: socket.socket) -> None:
        session = _RtdeSession(conn)
        with self._lock:
            self._sessions.append(session)
        try:
            session.serve(self)
        finally:
            with self._lock:
                if session in self._sessions:
                    self._sessions.remove(session)
                session.release(self)
            session.close()

    # ------------------------------------------------------- RTDE values
    def output_value(self, name: str):
        """The current value of an RTDE output variable."""
        reg = wire.register(name)
        if reg is not None:
            _, kind, index = reg
            if kind == "int":
                return (self.inputs_int if reg[0] == "input" else self.outputs_int)[index]
            if kind == "double":
                return (self.inputs_double if reg[0] == "input" else self.outputs_double)[index]
            return False
        state = self.sim.latest_state()
        if name == "timestamp":
            return self.time if self.frozen_time is None else self.frozen_time
        if name == "actual_q":
            return tuple(state.q)
        if name == "actual_qd":
            return tuple(state.qd)
        if name == "target_q":
            return tuple(self.reference)
        if name == "actual_TCP_pose":  # UR writes poses as x, y, z [m] and a rotation vector [rad]
            return tuple(to_ur_pose(self._measured()[0]))
        if name == "actual_TCP_force":
            return tuple(self._measured()[1])
        if name == "robot_mode":
            return self.robot_mode
        if name == "safety_mode":
            return self.safety_mode
        if name == "safety_status_bits":
            return _SAFETY_BITS[self.safety_mode]
        if name == "robot_status_bits":
            return (1 if self.robot_mode == ROBOT_MODE_RUNNING else 0) | (2 if self.script is not None else 0)
        if name == "runtime_state":
            if self.script is None:
                return RUNTIME_STOPPED
            return RUNTIME_PAUSED if self.paused else RUNTIME_PLAYING
        if name in ("speed_scaling", "target_speed_fraction"):
            return 0.0 if self.speed_zero and name == "speed_scaling" else 1.0
        if name == "joint_mode":
            return (253,) * 6
        kind = wire.output_type(name)
        size = struct.calcsize(">" + wire.FORMATS[kind])
        zero = struct.unpack(">" + wire.FORMATS[kind], b"\0" * size)
        return zero if len(zero) > 1 else zero[0]

    def set_input(self, name: str, value) -> None:
        reg = wire.register(name)
        if reg is None:
            return
        _, kind, index = reg
        if kind == "int":
            self.inputs_int[index] = int(value)
            if self.script is not None and index == self.script.int_offset:
                self.watchdog_last = self.time
                self._answers += 1
                self._answered_at = time.monotonic()
                self._answered.notify_all()
        elif kind == "double":
            self.inputs_double[index] = float(value)


class _RtdeSession:
    """One RTDE client connection: handshake, recipes, streaming."""

    def __init__(self, conn: socket.socket) -> None:
        self.conn = conn
        self.reader = wire.PackageReader()
        self.output_names: list[str] = []
        self.output_struct: struct.Struct | None = None
        self.output_every = 1
        self.inputs: dict[int, tuple[list[str], struct.Struct]] = {}
        self.owned: set[str] = set()
        self.streaming = False
        self._counter = 0
        self._send_lock = threading.Lock()
        self._closed = False

    def serve(self, emulator: URControllerEmulator) -> None:
        while not self._closed:
            try:
                data = self.conn.recv(65536)
            except OSError:
                return
            if not data:
                return
            try:
                packages = self.reader.feed(data)
            except ValueError as exc:
                self.send(wire.text_message(str(exc), level=0))
                return
            for kind, payload in packages:
                self._handle(emulator, kind, payload)

    def _handle(self, emulator: URControllerEmulator, kind: int, payload: bytes) -> None:
        if kind == wire.REQUEST_PROTOCOL_VERSION:
            delay = emulator.handshake_delay_s
            if delay > 0:
                time.sleep(delay)
            version = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else 0
            self.send(wire.package(kind, bytes([1 if version in (1, wire.PROTOCOL_VERSION) else 0])))
        elif kind == wire.GET_URCONTROL_VERSION:
            self.send(wire.package(kind, struct.pack(">IIII", *emulator.profile.version)))
        elif kind == wire.SETUP_OUTPUTS:
            frequency = struct.unpack(">d", payload[:8])[0]
            names = [n for n in payload[8:].decode().split(",") if n]
            types = [wire.output_type(n) for n in names]
            self.output_names = names
            ok = "NOT_FOUND" not in types
            self.output_struct = wire.recipe_struct(types) if ok else None
            rate = emulator.profile.rate_hz
            self.output_every = max(1, int(round(rate / frequency))) if 0 < frequency < rate else 1
            self.send(wire.package(kind, bytes([1 if ok else 0]) + ",".join(types).encode()))
        elif kind == wire.SETUP_INPUTS:
            names = [n for n in payload.decode().split(",") if n]
            types = [wire.input_type(n) for n in names]
            with emulator._lock:
                taken = {s_name for s in emulator._sessions if s is not self for s_name in s.owned}
                types = ["IN_USE" if n in taken and t != "NOT_FOUND" else t for n, t in zip(names, types, strict=True)]
                ok = all(t in wire.FORMATS for t in types)
                if "IN_USE" in types:
                    emulator._note(f"input setup refused: {', '.join(n for n, t in zip(names, types, strict=True) if t == 'IN_USE')} "
                                   "already written by another RTDE client")
                recipe = len(self.inputs) + 1 if ok else 0
                if ok:
                    self.inputs[recipe] = (names, wire.recipe_struct(types))
                    self.owned.update(names)
            self.send(wire.package(kind, bytes([recipe]) + ",".join(types).encode()))
        elif kind == wire.START:
            self.streaming = self.output_struct is not None or bool(self.inputs)
            self.send(wire.package(kind, b"\x01"))
        elif kind == wire.PAUSE:
            self.streaming = False
            self.send(wire.package(kind, b"\x01"))
        elif kind == wire.DATA_PACKAGE and payload:
            recipe = self.inputs.get(payload[0])
            if recipe is None:
                self.send(wire.text_message(f"data package for unknown input recipe {payload[0]}", level=1))
                return
            names, layout = recipe
            body = payload[1:1 + layout.size].ljust(layout.size, b"\0")
            values = layout.unpack(body)
            with emulator._lock:
                for name, value in zip(names, values, strict=True):
                    emulator.set_input(name, value)
        elif kind == wire.TEXT_MESSAGE:
            pass

    def output_package(self, emulator: URControllerEmulator) -> bytes | None:
        if self.output_struct is None:
            return None
        self._counter += 1
        if self._counter % self.output_every:
            return None
        values = []
        for name in self.output_names:
            value = emulator.output_value(name)
            values.extend(value if isinstance(value, tuple) else (value,))
        return wire.package(wire.DATA_PACKAGE, b"\x01" + self.output_struct.pack(*values))

    def send(self, data: bytes) -> None:
        with self._send_lock:
            if self._closed:
                return
            try:
                self.conn.sendall(data)
            except OSError:
                self.close()

    def release(self, emulator: URControllerEmulator) -> None:
        self.owned.clear()

    def close(self) -> None:
        self._closed = True
        _close(self.conn)


def _close(sock: socket.socket) -> None:
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    sock.close()
