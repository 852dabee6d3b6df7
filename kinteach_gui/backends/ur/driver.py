"""The UR driver process: the only code that calls ur-rtde.

Why a process of its own: ur-rtde's constructors hold the GIL while they connect (seconds),
a dropped connection makes servoJ block for ~4 s while ur-rtde reconnects, and connecting the
control interface stops whatever program runs on the robot and uploads ur-rtde's script. So
the app never calls ur-rtde from its GUI or engine thread: it starts this process, sends
acknowledge and disconnect on a queue, streams joint references, STOP and freedrive requests and
reads measured cycles through `SharedState`.

One loop, locked to the controller: wait for the next RTDE time stamp, read the state, look
for faults, then send exactly one thing: servoJ toward the latest joint reference, servoL toward
a Cartesian one displaced by the admittance (`admittance`), or a watchdog kick (holding,
freedrive). A Cartesian reference with a force axis runs in the robot's force mode: that axis of
its frame is compliant and pushes with the force asked, the others follow servoL; forceMode and
servoL then take turns, each every second cycle (one command per cycle is what ur-rtde's script
reads), and the frame, the force and the speed limit follow the reference that way. Once a run has
asked for force it stays in force mode (on no axis in the air): forceModeStop ends with a stopl in
ur-rtde's script, so it comes only with STOP, the end of a run or a joint reference. Any False or
exception from ur-rtde is a fault; a fault stops the program on the robot (dashboard ``stop``) so
nothing can resume by itself.

Nothing restarts a robot program but an operator's acknowledge (docs/safety.md, rule 4):

* ur-rtde's control interface is opened without its own script upload (``FLAG_NO_WAIT``
  without ``FLAG_UPLOAD_SCRIPT``) and the driver uploads the script itself, once, on connect.
  ur-rtde reconnects by itself after a lost link, and with the upload flag set that reconnect
  started the script again, unasked.
* A lost link (no data, a refused socket, an exception from ur-rtde) ends this process at once,
  right after the cause is published: ur-rtde's reconnect runs on its own threads, replaces its
  state objects while it does, and crashed this process (SIGSEGV) within milliseconds when it
  reconnected quickly; a dead driver cannot be restarted by anyone but the backend.
* After any fault the script's command registers may still hold the last servoJ target; a
  re-uploaded script would run it (the arm moved 5.5 mrad with no new command). So every
  recovery ends this driver: the acknowledge here only clears the robot's own stop
  (`_unlock`), and the backend starts a new driver, whose ur-rtde clears the registers before
  its script starts and which runs every connect check again.
"""

from __future__ import annotations

import os
import queue
import socket
import time
from dataclasses import dataclass

import numpy as np

from kinteach_gui.backends.ur.admittance import Admittance
from kinteach_gui.backends.ur.dashboard import DashboardClient
from kinteach_gui.backends.ur.priority import raise_priority
from kinteach_gui.backends.ur.shared_state import CartesianReference, DriverMode, SharedState
from kinteach_gui.core.errors import KinTeachError, RobotConnectionError
from kinteach_gui.core.transforms import rotation_log

RTDE_PORT = 30004
OUTPUTS = ["timestamp", "actual_q", "actual_qd", "target_q", "actual_TCP_pose", "actual_TCP_force", "robot_mode",
           "safety_mode", "safety_status_bits", "robot_status_bits", "runtime_state", "speed_scaling"]
SAFETY_NORMAL, SAFETY_REDUCED = 1, 2
#: forceMode's type 2: the task frame is used as given (not turned toward the TCP or its motion).
FORCE_FRAME_AS_GIVEN = 2
#: [m ×3, rad ×3] forceMode's limits on the axes that are not compliant: how far the TCP may deviate from servoL's pose.
FORCE_MODE_DEVIATION = (0.05, 0.05, 0.05, 0.3, 0.3, 0.3)
SAFETY_TEXT = {
    3: "protective stop on the robot (a collision or a joint limit): find the cause on the teach pendant, then "
       "acknowledge",
    4: "the robot is in recovery mode (a joint is past its limit): move it back on the teach pendant, then acknowledge",
    5: "safeguard stop (a door, light curtain or safety input opened): close it, then acknowledge",
    6: "system emergency stop: release it and power the robot on at the teach pendant, then acknowledge",
    7: "emergency stop pressed on the robot: release it and power the robot on at the teach pendant, then "
       "acknowledge",
    8: "safety violation reported by the robot: see the teach pendant",
    9: "safety fault reported by the robot: see the teach pendant",
    12: "safeguard stop in automatic mode (a safety input opened): close it, then acknowledge",
}


@dataclass(frozen=True, slots=True)
class DriverConfig:
    """What the driver process needs (it crosses the process boundary: plain values only).

    Attributes
    ----------
    host : str
    model, series : str
        What the controller must say it is, e.g. ``"UR5"``, ``"e-Series"``.
    timeout_s : float
        For each network step of connecting [s].
    lookahead_s, gain : float
        servoJ smoothing [s] and proportional gain (UR ranges 0.03–0.2 s, 100–2000).
    watchdog_hz : float
        The controller stops the program if no command reaches it for 1 / this [s].
    stale_after_s : float
        No new time stamp for this long is a fault (stale data or a lost connection) [s]. Motion
        does not wait for it: servoJ goes out only after a new time stamp, so the reference
        stops at once; this only decides when the silence is called a fault.
    log_path : str
        Where ur-rtde's own printing goes (it writes to stdout and stderr); empty: stderr.
    reference_timeout_s : float
        A Cartesian reference not renewed for this long [s of controller time] is a fault: in force mode the
        robot would go on pushing, or moving along the force axis, with nothing watching its tube and forces.
    tcp : (6,) tuple
        flange_T_tcp as a UR pose (x, y, z [m], rx, ry, rz [rad]): set on the controller (setTcp, for the control
        script only) so that servoL, force mode and the measured wrench are about KinTeach's TCP.
    """

    host: str
    model: str
    series: str
    timeout_s: float = 5.0
    lookahead_s: float = 0.05
    gain: float = 500.0
    watchdog_hz: float = 10.0
    stale_after_s: float = 0.05
    log_path: str = ""
    reference_timeout_s: float = 0.5
    tcp: tuple[float, ...] = (0.0,) * 6


class _Fault(Exception):
    """A fault the loop found; its message is what the operator reads."""


def check_controller(config: DriverConfig, dashboard: DashboardClient) -> tuple[int, ...]:
    """The guards before connecting; returns the PolyScope version or raises `RobotConnectionError` with the cause."""
    dashboard.connect()
    version = dashboard.polyscope_version()
    series = "e-Series" if version[0] >= 5 else "CB3"
    model = dashboard.ask("get robot model").strip()
    if version[0] >= 5 and version[:2] >= (5, 6):
        remote = dashboard.remote_control()
        if remote is False:
            raise RobotConnectionError(
                "remote control is off: on the teach pendant switch from Local to Remote control (enable it under "
                "Settings → System → Remote Control first), then connect again")
    if model.upper() != config.model.upper() or series != config.series:
        raise RobotConnectionError(
            f"wrong robot model: the controller at {config.host} is a {model} ({series}, PolyScope "
            f"{'.'.join(map(str, version))}) but {config.model} ({config.series}) was chosen; choose the robot that "
            "is connected (the safety checks use its geometry and limits)")
    safety = dashboard.value("safetystatus" if version[:2] >= (5, 4) else "safetymode").upper()
    if "EMERGENCY" in safety:
        raise RobotConnectionError(f"emergency stop on the robot (safety status {safety}): release it, power on at "
                                   "the teach pendant, then connect again")
    if "PROTECTIVE" in safety:
        raise RobotConnectionError(f"the robot is in a protective stop (safety status {safety}): find the cause, "
                                   "unlock it on the teach pendant, then connect again")
    if safety not in ("NORMAL", "REDUCED"):
        raise RobotConnectionError(f"the robot's safety status is {safety}; it must be NORMAL to connect")
    robot_mode = dashboard.value("robotmode").upper()
    if robot_mode != "RUNNING":
        raise RobotConnectionError(f"the robot is not ready (robot mode {robot_mode}): power it on and release the "
                                   "brakes on the teach pendant, then connect again")
    _probe_port(config.host, RTDE_PORT, config.timeout_s)
    return version


def _probe_port(host: str, port: int, timeout_s: float) -> None:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        raise RobotConnectionError(f"the robot's RTDE interface ({host}:{port}) does not answer "
                                   f"({exc.strerror or exc}): the controller may still be starting") from None


def run_driver(config: DriverConfig, shm_name: str, commands, replies) -> None:
    """The process entry point. Replies: ``("progress", text)``, ``("connected", info)`` or ``("failed", text)``,
    later ``("ack", ok, text)`` for each acknowledge and ``("closed", text)`` at the end."""
    if config.log_path:  # ur-rtde prints to stdout and stderr: keep the command line's for results and messages
        try:
            log = os.open(config.log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            os.dup2(log, 1)
            os.dup2(log, 2)
        except OSError:
            os.dup2(2, 1)
    else:
        os.dup2(2, 1)
    raise_priority()
    shared = SharedState(shm_name)
    driver = None
    try:
        driver = _Driver(config, shared, commands, replies)
        driver.connect()
    except KinTeachError as exc:
        replies.send(("failed", str(exc)))
        shared.close()
        return
    except Exception as exc:  # ur-rtde raises RuntimeError and friends with its own text
        replies.send(("failed", f"connecting to {config.host} failed: {exc}"))
        shared.close()
        return
    try:
        link_lost = driver.loop()
        reason = driver.cause if link_lost else "disconnected"
    except Exception as exc:
        link_lost, reason = True, f"the driver stopped: {type(exc).__name__}: {exc}"
    if not link_lost:
        driver.close()
    shared.close()
    try:
        replies.send(("closed", reason))
    except OSError:  # the app has gone (the driver stopped the robot's program for that reason)
        pass
    # ur-rtde's disconnect and destructors sleep 0.5 s each (1.5 s in all) for sockets the OS closes at exit
    # anyway; the script is stopped already, so end the process now.
    os._exit(0)


class _Driver:
    def __init__(self, config: DriverConfig, shared: SharedState, commands, replies) -> None:
        self.config = config
        self.shared = shared
        self.commands = commands
        self.replies = replies
        self.dashboard = DashboardClient(config.host, timeout_s=config.timeout_s)
        self.receive = None
        self.control = None
        self.mode = DriverMode.HOLD
        self.last_t = -1.0
        self.last_seen = time.monotonic()
        self.stops_seen = 0
        self.freedrive_seen = 0  # the newest freedrive request acted on (`SharedState.request_freedrive`)
        self.cancelled_ref = 0
        self.reference: np.ndarray | CartesianReference | None = None
        self.admittance = Admittance()
        self.force_mode = False  # forceMode was sent since the last forceModeStop
        self.cycles = 0
        self.reference_seq = 0  # the newest reference acted on, and the controller's time it came [s]
        self.reference_t = 0.0
        self.parent = os.getppid()
        self.cause = ""
        #: The connection itself failed: recovery needs a new driver, not ur-rtde's own reconnect (which
        #: re-uploads its script on its own schedule).
        self.needs_reconnect = False

    # ------------------------------------------------------------ connect
    def connect(self) -> None:
        self.replies.send(("progress", f"checking the controller at {self.config.host}"))
        self.version = check_controller(self.config, self.dashboard)
        self.rate_hz = 500.0 if self.version[0] >= 5 else 125.0
        self.period = 1.0 / self.rate_hz
        self._open_interfaces()
        self._arm_watchdog()
        self.replies.send(("connected", {"rate_hz": self.rate_hz, "polyscope": ".".join(map(str, self.version)),
                                        "model": self.config.model, "series": self.config.series}))

    def _open_interfaces(self) -> None:
        import rtde_control
        import rtde_receive

        self.replies.send(("progress", "opening the RTDE data stream (port 30004)"))
        self.receive = rtde_receive.RTDEReceiveInterface(self.config.host, self.rate_hz, OUTPUTS)
        self.replies.send(("progress", "uploading the control script (this stops the robot's running program)"))
        interface = rtde_control.RTDEControlInterface
        # No FLAG_UPLOAD_SCRIPT: ur-rtde's own reconnect must never start a program (the module's docstring).
        self.control = interface(self.config.host, self.rate_hz, int(interface.FLAG_NO_WAIT))
        if not self.control.reuploadScript():
            raise RobotConnectionError("the robot did not accept KinTeach's control script (port 30003)")
        self._wait(self.control.isProgramRunning, 5.0, "the control script did not start within 5 s")
        self._set_tcp(self.config.tcp)
        self.last_t = self.receive.getTimestamp()
        self.last_seen = time.monotonic()

    def _set_tcp(self, tcp) -> None:
        if not self.control.setTcp([float(v) for v in tcp]):
            raise RobotConnectionError("the robot refused KinTeach's tool centre point (setTcp returned False)")

    def _arm_watchdog(self) -> None:
        """From here on the loop must reach the robot every 1 / ``watchdog_hz`` s, or the robot stops the program."""
        if not self.control.setWatchdog(self.config.watchdog_hz):
            raise RobotConnectionError("the robot refused the RTDE watchdog (setWatchdog returned False)")

    def close(self) -> None:
        """Leave the robot holding with no KinTeach program running (the sockets close with the process)."""
        if self.control is not None and self.mode is not DriverMode.FAULT:
            try:
                self.control.servoStop()
                self.control.stopScript()
            except Exception:  # closing is best effort: the connection may already be gone
                pass
        self.dashboard.close()

    # --------------------------------------------------------------- loop
    def loop(self) -> bool:
        """Run until asked to disconnect (returns False) or the link is lost (True, after publishing the cause)."""
        state = None
        while True:
            if self.needs_reconnect:
                return True  # the last cycle, published as FAULT with the cause, was the driver's last word
            if not self._wait_cycle():
                self._fault(self._stale_cause(), reconnect=True)
            if state is None or not self.needs_reconnect:
                state = self._read_state()
            if self.mode is not DriverMode.FAULT:
                try:
                    self._check(state)
                except _Fault as fault:
                    self._fault(str(fault))
            if not self._commands():
                return
            if os.getppid() != self.parent:  # the app is gone (killed): nothing may go on moving for it
                self._fault("KinTeach ended while connected: the driver stopped the robot's program")
                return True
            if self.mode is not DriverMode.FAULT:
                try:
                    self._act(state)
                except _Fault as fault:
                    self._fault(str(fault))
            self.shared.write_cycle(state["t"], state["q"], state["qd"], state["target"], state["tcp"],
                                    state["force"], self.mode, state["robot_mode"], state["safety_mode"],
                                    state["runtime"], state["speed"], state["program"])

    def _wait_cycle(self) -> bool:
        """Wait for a new RTDE time stamp; False if none came within ``stale_after_s`` or a link closed.

        Counted from when this wait begins, not from the last time stamp: a real controller has sent
        its next one while the driver was busy (so it is there at once), and a controller in lockstep
        with the driver (the loopback emulator in tests) computes it only now.
        """
        deadline = time.monotonic() + self.config.stale_after_s
        while True:
            if not (self.receive.isConnected() and self.control.isConnected()):
                return False  # a closed socket is seen at once, before ur-rtde's own reconnect gets far
            t = self.receive.getTimestamp()
            now = time.monotonic()
            if t != self.last_t:
                self.last_t = t
                self.last_seen = now
                return True
            if self.mode is DriverMode.FAULT and now > self.last_seen + self.period:
                self.last_seen = now  # in a fault, go on publishing (stale) states at the robot's rate
                return True
            if now > deadline:
                return False
            time.sleep(0.0002)

    def _stale_cause(self) -> str:
        waited = self.config.stale_after_s * 1000
        if not (self.receive.isConnected() and self.control.isConnected()):
            return "connection to the robot lost: the controller closed the link (cable, network or controller)"
        return (f"the robot's data stopped updating: its time stamp stayed at {self.last_t:.3f} s for "
                f"{waited:.0f} ms (the controller is overloaded or hung)")

    def _read_state(self) -> dict:
        r = self.receive
        status = r.getRobotStatus()
        return {"t": self.last_t, "q": r.getActualQ(), "qd": r.getActualQd(), "target": r.getTargetQ(),
                "tcp": r.getActualTCPPose(), "force": r.getActualTCPForce(), "robot_mode": r.getRobotMode(),
                "safety_mode": r.getSafetyMode(), "runtime": r.getRuntimeState(), "speed": r.getSpeedScaling(),
                "program": bool(int(status) & 2)}

    def _check(self, state: dict) -> None:
        safety = state["safety_mode"]
        if safety not in (SAFETY_NORMAL, SAFETY_REDUCED):
            raise _Fault(SAFETY_TEXT.get(safety, f"the robot's safety mode is {safety}; see the teach pendant"))
        if not state["program"]:
            raise _Fault("the KinTeach control script stopped running on the robot (stopped at the teach pendant, "
                         "or the RTDE watchdog fired); acknowledge to upload it again")
        if self.mode is DriverMode.TRACKING and state["speed"] <= 0.0:
            raise _Fault("the robot's speed scaling dropped to 0 (speed slider at 0 % or a safety reduction): motion "
                         "stopped; set the slider back, then acknowledge")

    def _commands(self) -> bool:
        """Apply queued commands; False when asked to disconnect."""
        # The freedrive request before the STOPs: one asked after a STOP then finds that STOP counted, and one asked
        # before it is dropped.
        request = self.shared.read_freedrive()  # None while the app writes it: read again next cycle
        count, cancelled = self.shared.read_stop()
        if count != self.stops_seen:
            self.stops_seen = count
            self.cancelled_ref = cancelled
            if self.mode is not DriverMode.FAULT:
                self._leave_mode()
                self.mode = DriverMode.HOLD
        if request is not None and request[0] != self.freedrive_seen:
            self.freedrive_seen, enabled, stops_before = request
            # Asked before a STOP that has reached us: STOP wins. In a fault, nothing changes mode.
            if stops_before >= self.stops_seen and self.mode is not DriverMode.FAULT:
                self._leave_mode()  # a failure here is a fault already
                if self.mode is not DriverMode.FAULT:
                    self.mode = DriverMode.HOLD
                    if enabled:
                        try:
                            self._call("teachMode" if self.version < (5, 10) else "freedriveMode")
                            self.mode = DriverMode.FREEDRIVE
                        except _Fault as fault:
                            self._fault(str(fault))
        while True:
            try:
                command, *args = self.commands.get_nowait()
            except queue.Empty:
                return True
            if command == "disconnect":
                return False
            if command == "acknowledge":
                self._acknowledge()
            elif command == "tcp" and self.mode is not DriverMode.FAULT:
                try:
                    self._call("setTcp", [float(v) for v in args[0]])
                except _Fault as fault:
                    self._fault(str(fault))

    def _leave_mode(self) -> None:
        try:
            if self.force_mode:
                self.force_mode = False
                self._call("forceModeStop")
            if self.mode is DriverMode.TRACKING:
                self._call("servoStop")
            elif self.mode is DriverMode.FREEDRIVE:
                self._call("endTeachMode" if self.version < (5, 10) else "endFreedriveMode")
        except _Fault as fault:
            self._fault(str(fault))
        self.reference = None

    def _act(self, state: dict) -> None:
        reference = self.shared.read_reference()
        if reference is not None and reference[0] > self.cancelled_ref and self.mode is not DriverMode.FREEDRIVE:
            if not isinstance(self.reference, CartesianReference) or self.mode is not DriverMode.TRACKING:
                self.admittance.reset()  # a Cartesian run starts from its reference, at rest
            if reference[0] != self.reference_seq:
                self.reference_seq, self.reference_t = reference[0], state["t"]
            self.reference = reference[1]
            self.mode = DriverMode.TRACKING
        self.cycles += 1
        silent = state["t"] - self.reference_t
        if (self.mode is DriverMode.TRACKING and isinstance(self.reference, CartesianReference)
                and silent > self.config.reference_timeout_s):
            raise _Fault(f"KinTeach sent no new reference for {silent:.2f} s during a compliant motion (limit "
                         f"{self.config.reference_timeout_s:g} s): stopped, since nothing watched the robot meanwhile")
        if self.mode is not DriverMode.TRACKING:
            self._call("kickWatchdog")
        elif isinstance(self.reference, CartesianReference):
            self._cartesian(self.reference, state["force"])
        else:
            if self.force_mode:
                self.force_mode = False
                self._call("forceModeStop")
                return
            self._call("servoJ", self.reference.tolist(), 0.0, 0.0, self.period, self.config.lookahead_s,
                       self.config.gain)

    def _cartesian(self, reference: CartesianReference, wrench) -> None:
        """servoL toward the reference displaced by the admittance; with a force axis, forceMode every second cycle."""
        try:
            pose = self.admittance.step(reference, np.asarray(wrench, dtype=float), self.period)
        except KinTeachError as exc:  # a failed sensor: no pose is sent on it
            raise _Fault(str(exc)) from None
        pressing = reference.force_axis >= 0
        if (pressing or self.force_mode) and self.cycles % 2 == 0:
            # Without a force axis but after one: force mode on no axis (all follow servoL) until the run ends, so
            # that a lift-off is not forceModeStop's stopl.
            selection = [0] * 6
            wrench_wanted = [0.0] * 6
            limits = list(FORCE_MODE_DEVIATION)
            if pressing:
                selection[reference.force_axis] = 1
                wrench_wanted[reference.force_axis] = reference.force
                limits[reference.force_axis] = reference.max_speed
            frame = [*reference.pose[:3], *rotation_log(reference.base_R_frame)]
            self._call("forceMode", frame, selection, wrench_wanted, FORCE_FRAME_AS_GIVEN, limits)
            self.force_mode = True
            return
        servo_time = 2 * self.period if self.force_mode else self.period
        self._call("servoL", pose.tolist(), 0.0, 0.0, servo_time, self.config.lookahead_s, self.config.gain)

    def _call(self, name: str, *args):
        try:
            if name == "freedriveMode":
                ok = self.control.freedriveMode([1] * 6, [0.0] * 6)
            else:
                ok = getattr(self.control, name)(*args)
        except Exception as exc:
            self.needs_reconnect = True
            raise _Fault(f"{name} failed on the robot: {exc}") from None
        if ok is False:
            raise _Fault(self._diagnose(f"the robot refused {name} (ur-rtde returned False: the control script is "
                                        "not ready or the robot is stopped)"))
        return ok

    def _diagnose(self, default: str) -> str:
        """Why a call failed: the control stream often shows a safety stop a cycle before the data stream does."""
        deadline = time.monotonic() + 3 * self.period
        while time.monotonic() < deadline:
            try:
                self._check({"safety_mode": self.receive.getSafetyMode(), "speed": self.receive.getSpeedScaling(),
                             "program": bool(int(self.receive.getRobotStatus()) & 2)})
            except _Fault as fault:
                return str(fault)
            time.sleep(0.0005)
        return default

    # ------------------------------------------------------------- faults
    def _fault(self, cause: str, reconnect: bool = False) -> None:
        self.needs_reconnect = self.needs_reconnect or reconnect
        if self.mode is DriverMode.FAULT:
            return
        self.cause = cause
        self.shared.write_text(cause)
        self.mode = DriverMode.FAULT
        self.reference = None
        if self.needs_reconnect:  # quickly, or not at all: the process must end before ur-rtde reconnects
            self.dashboard.timeout_s = min(self.dashboard.timeout_s, 0.2)
            self.dashboard.close()
        try:  # stop the program itself: nothing on the robot may resume when the cause clears
            self.dashboard.ask("stop")
        except KinTeachError:
            pass  # the dashboard is unreachable too; the RTDE watchdog stops the program

    def _acknowledge(self) -> None:
        """Clear the robot's own stop, then hand over to a new driver (the module's docstring says why)."""
        if self.mode is not DriverMode.FAULT:
            self.replies.send(("ack", True, "no fault to acknowledge"))
            return
        if self.needs_reconnect or not self._wait_fresh(0.5):
            # The link itself failed. ur-rtde reconnects on its own threads, and tearing its interfaces down
            # while they reconnect crashed this process (SIGSEGV): the new driver connects from scratch.
            self.replies.send(("ack", None, "the connection must be opened again"))
            return
        try:
            self._unlock()
        except KinTeachError as exc:
            self.shared.write_text(f"{self.cause} — not cleared: {exc}")
            self.replies.send(("ack", False, str(exc)))
            return
        except Exception as exc:
            self.replies.send(("ack", False, f"recovery failed: {exc}"))
            return
        self.replies.send(("ack", None, "the robot's stop is cleared; the control script starts afresh"))

    def _unlock(self) -> None:
        """The operator-acknowledged part on the robot: unlock a protective stop, and say what still blocks."""
        safety = self.receive.getSafetyMode()
        if safety == 3:
            self.dashboard.ask("close safety popup")
            answer = self.dashboard.ask("unlock protective stop")
            if "releasing" not in answer.lower():
                raise RobotConnectionError(f"the controller did not unlock the protective stop: {answer}")
            self._wait(lambda: self.receive.getSafetyMode() in (SAFETY_NORMAL, SAFETY_REDUCED), 3.0,
                       "the protective stop did not clear within 3 s")
        elif safety not in (SAFETY_NORMAL, SAFETY_REDUCED):
            raise RobotConnectionError(SAFETY_TEXT.get(safety, f"the robot's safety mode is {safety}"))
        if self.receive.getSpeedScaling() <= 0.0:
            raise RobotConnectionError("the speed scaling is still 0: set the speed slider on the teach pendant back")

    def _wait_fresh(self, seconds: float) -> bool:
        """Whether a new time stamp arrives within ``seconds``."""
        start = self.receive.getTimestamp()
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if self.receive.getTimestamp() != start:
                self.last_t = self.receive.getTimestamp()
                self.last_seen = time.monotonic()
                return True
            time.sleep(0.001)
        return False

    @staticmethod
    def _wait(predicate, seconds: float, failure: str) -> None:
        deadline = time.monotonic() + seconds
        while not predicate():
            if time.monotonic() > deadline:
                raise RobotConnectionError(failure)
            time.sleep(0.005)
