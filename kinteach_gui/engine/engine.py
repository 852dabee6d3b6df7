"""The engine: the one place that moves a robot. Its own thread owns the backend.

Every user action is a method that queues a command; the engine thread runs one control cycle
per backend `sync` (500 Hz in simulation), applies the commands, streams references, feeds
the recorder, and publishes a frozen `EngineStatus`. Listeners (the GUI's Qt adapter, a test)
get status changes and events from the engine thread and must not block.

Safety (SPEC §5): `execute` re-validates the plan and accepts it only when the certificate
it was given is exactly the validator's certificate for this plan, robot model, scene and
options, and the robot stands within `START_TOLERANCE` of the plan's start. The approach to
the start is itself planned slowly, validated and executed through the same gate. STOP
holds the robot from the next cycle on; a missing heartbeat during motion, a lost backend or
a backend fault stops it; faults stay until `reset_fault`.
"""

from __future__ import annotations

import collections
import enum
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from kinteach_gui.backends.catalog import backend_choice
from kinteach_gui.backends.operator import ScriptedDemo
from kinteach_gui.backends.protocol import Mode, RobotBackend, RobotState, states_after
from kinteach_gui.backends.registry import unavailable_reason as backend_unavailable_reason
from kinteach_gui.core.errors import InputError, KinTeachError, RobotConnectionError, ValidationFailed
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.connection import ConnectionListener, ConnectionSettings
from kinteach_gui.robot.catalog import robot_choice
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import Scene, default_scene, load_scene
from kinteach_gui.robot.validation import Certificate, PlanValidator, ValidationReport

log = logging.getLogger(__name__)

START_TOLERANCE = 0.01  # rad, per joint
# s. A GUI pass with software OpenGL (Mesa llvmpipe) composing a full window takes up to 0.25 s
# on a 2-core machine; a frozen GUI still stops the robot within half a second.
HEARTBEAT_TIMEOUT = 0.5
APPROACH_SPEED = 0.2  # fraction of the velocity limits for the move to the start
DEFAULT_ERROR_LIMIT = 0.05  # rad: at this tracking error the plan's time stops
STOPPED_SPEED = 0.01  # rad/s: below this on every joint the robot counts as stopped
RECORD_BATCH = 25  # samples handed to the recorder thread at once (50 ms at 500 Hz)
RECENT_SAMPLES = 5000  # 10 s at 500 Hz: what the screens' live plots can ask for


class EngineState(str, enum.Enum):
    DISCONNECTED = "disconnected"
    CONNECTING = "connecting"
    IDLE = "idle"
    FREEDRIVE = "freedrive"
    RECORDING = "recording"
    EXECUTING = "executing"
    STOPPING = "stopping"
    FAULT = "fault"


@dataclass(frozen=True, slots=True)
class EngineStatus:
    """A snapshot for screens: never changes after it is published."""

    state: EngineState
    robot: str | None = None
    t: float = 0.0
    q: np.ndarray | None = None
    progress: float = 0.0  # plan time done / plan duration, while executing
    tracking_error: float = 0.0  # max |q_ref - q| [rad], while executing
    commanded: np.ndarray | None = None  # (n_joints,) [rad] the reference sent last, while executing
    recorded: int = 0  # samples recorded so far
    message: str = ""
    faults: tuple[str, ...] = ()


class EngineListener(Protocol):
    """Receives the engine's news, from the engine thread."""

    def engine_status(self, status: EngineStatus) -> None: ...

    def engine_event(self, kind: str, detail: str) -> None:
        """``kind``: "recording_finished", "approach_finished", "execution_finished", "execution_stopped",
        "fault", "refused", "demo_finished"."""


class Sink(Protocol):
    """Where recorded samples go (a `RecordingWriter` fits)."""

    def write_sample(self, stamp_ns: int, q, qd=None, effort=None, tcp_pose=None, wrench=None) -> None: ...

    def close(self): ...


@dataclass
class ExecutionResult:
    """How an execution went."""

    completed: bool
    reason: str
    samples: int
    max_tracking_error: float
    rms_tracking_error: float
    stalled_cycles: int  # cycles in which the plan's time (nearly) stood still: the arm was held


@dataclass
class _Execution:
    plan: JointPlan
    speed: float
    error_limit: float = DEFAULT_ERROR_LIMIT  # rad, every joint
    t_plan: float = 0.0
    errors: list[float] = field(default_factory=list)
    stalled: int = 0
    then: Callable[[], None] | None = None
    approach: bool = False  # the checked slow move to a plan's start

    def reference(self) -> np.ndarray:
        """The plan's joint positions at ``t_plan`` (linear between samples), (n_joints,)."""
        times, positions = self.plan.times, self.plan.positions
        i = int(np.clip(np.searchsorted(times, self.t_plan, side="right") - 1, 0, len(times) - 2))
        f = min(max((self.t_plan - times[i]) / (times[i + 1] - times[i]), 0.0), 1.0)
        return positions[i] + (positions[i + 1] - positions[i]) * f


class Engine:
    """Owns one backend in a worker thread.

    Parameters
    ----------
    backend_factory : callable
        ``ConnectionSettings -> RobotBackend``.
    require_heartbeat : bool
        Stop motion when `heartbeat` is not called for `HEARTBEAT_TIMEOUT` seconds (the GUI
        calls it from its event loop; a script that cannot may turn this off).
    """

    def __init__(self, backend_factory: Callable[[ConnectionSettings], RobotBackend], listener: EngineListener | None = None,
                 require_heartbeat: bool = True) -> None:
        self._factory = backend_factory
        self._listener = listener
        self.require_heartbeat = require_heartbeat
        self._commands: collections.deque = collections.deque()  # appends and pops are atomic
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._stop_flag = threading.Event()
        self._lock = threading.Lock()
        self._status = EngineStatus(EngineState.DISCONNECTED)
        self._idle = threading.Event()
        self._last_heartbeat = time.monotonic()
        self._backend: RobotBackend | None = None
        self._recent: collections.deque[RobotState] = collections.deque(maxlen=RECENT_SAMPLES)
        self.last_result: ExecutionResult | None = None
        self.last_error: str | None = None
        self._model = None
        self._scene: Scene | None = None
        self._validator: PlanValidator | None = None

    # ================================================================ API
    @property
    def status(self) -> EngineStatus:
        with self._lock:
            return self._status

    def connect(self, settings: ConnectionSettings, timeout_s: float = 30.0) -> EngineStatus:
        """Connect and start the engine thread; returns once the first state has arrived."""
        done = threading.Event()
        outcome: list[str | None] = [None]

        class _Wait:
            def connection_progress(self, text: str) -> None:
                pass

            def connection_succeeded(self, summary: str) -> None:
                done.set()

            def connection_failed(self, reason: str) -> None:
                outcome[0] = reason
                done.set()

        self.start_connect(settings, _Wait())
        if not done.wait(timeout_s):
            self.shutdown()
            raise RobotConnectionError(f"connecting did not finish within {timeout_s} s")
        if outcome[0] is not None:
            raise RobotConnectionError(outcome[0])
        return self.status

    def start_connect(self, settings: ConnectionSettings, listener: ConnectionListener) -> None:
        """EngineLink: connect in the engine thread, report through ``listener``."""
        if self._thread is not None and self._thread.is_alive():
            listener.connection_failed("already connected; disconnect first")
            return
        self._stop_flag.clear()
        self._running.set()
        self._thread = threading.Thread(target=self._run, args=(settings, listener), name="kinteach-engine", daemon=True)
        self._thread.start()

    def set_listener(self, listener: EngineListener | None) -> None:
        """Where status changes and events go from now on (one listener; None for none)."""
        self._listener = listener

    @property
    def model(self):
        """The connected robot's `RobotModel` (the one the gate validates with)."""
        if self._model is None:
            raise RobotConnectionError("not connected")
        return self._model

    @property
    def rate_hz(self) -> float:
        """The connected robot's control rate [Hz] (500 in simulation, 125 on a CB3 UR, 500 on an e-Series)."""
        backend = self._backend
        if backend is None:
            raise RobotConnectionError("not connected")
        return backend.info.rate_hz

    @property
    def scene(self) -> Scene:
        """The scene the gate validates against."""
        if self._scene is None:
            raise RobotConnectionError("not connected")
        return self._scene

    def validate(self, plan: JointPlan) -> ValidationReport:
        """Check ``plan`` with the gate's own validator; a passing report's certificate lets `execute` run it."""
        if self._validator is None:
            raise RobotConnectionError("not connected: connect before checking a plan")
        return self._validator.validate(plan)

    def unavailable_reason(self, backend_id: str) -> str | None:
        return backend_unavailable_reason(backend_id)

    def cancel_connect(self) -> None:
        self.shutdown()

    def shutdown(self, timeout_s: float = 5.0) -> None:
        """Stop the robot, disconnect, end the thread."""
        self._stop_flag.set()
        self._running.clear()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        self._thread = None

    def heartbeat(self) -> None:
        """The client is alive (call at least every 0.1 s while the robot moves)."""
        self._last_heartbeat = time.monotonic()

    def stop(self) -> None:
        """STOP: no more motion from the next control cycle on."""
        self._stop_flag.set()

    def set_freedrive(self, enabled: bool) -> None:
        self._commands.append(("freedrive", enabled))

    def start_recording(self, sink: Sink) -> None:
        self._commands.append(("record", sink))

    def stop_recording(self) -> None:
        self._commands.append(("stop_recording", None))

    def run_demo(self, demo_name: str, seconds: float, seed: int, sink: Sink | None = None) -> None:
        """Scripted demonstration by the simulated hand in freedrive (recorded into ``sink``)."""
        self._commands.append(("demo", (demo_name, seconds, seed, sink)))

    def execute(self, plan: JointPlan, certificate: Certificate | None, speed: float = 1.0,
                error_limit: float = DEFAULT_ERROR_LIMIT) -> None:
        """Run a certified plan; refused (with the reason, raised here) unless the gate holds."""
        if not (0.0 < speed <= 1.0):
            raise InputError(f"the speed scale must be in (0, 1], got {speed}")
        self._gate(plan, certificate)
        self.heartbeat()  # the client is alive now, however long the gate took
        self._commands.append(("execute", _Execution(plan, speed, error_limit)))

    def move_to_start(self, plan: JointPlan, then_execute: Certificate | None = None, speed: float = 1.0) -> JointPlan:
        """Plan, validate and run a slow approach to ``plan``'s start (then the plan itself, if certified)."""
        state = self._require_state()
        approach = self.approach_plan(state.q, plan.in_order(self._model.joint_names).positions[0])
        report = self._validator.validate(approach)
        if not report.ok:
            raise ValidationFailed(f"the approach to the start is not safe: {report.first_violation.message}")
        follow_up = None
        if then_execute is not None:
            self._gate(plan, then_execute, check_start=False)

            def follow_up() -> None:
                self._commands.append(("execute", _Execution(plan, speed)))

        self.heartbeat()  # the client is alive now, however long the checks took
        self._commands.append(("execute", _Execution(approach, 1.0, then=follow_up, approach=True)))
        return approach

    def set_hand(self, target: np.ndarray | None, stiffness: float | None = None, on_tool: bool = False) -> None:
        """The simulated operator's hand: pull the TCP toward ``target`` [m] (None lets go)."""
        self._commands.append(("hand", (None if target is None else np.asarray(target, dtype=float), stiffness, on_tool)))

    def reset_fault(self) -> None:
        """The operator has seen the fault: back to idle."""
        self._commands.append(("reset_fault", None))

    def wait_until(self, predicate: Callable[[EngineStatus], bool], timeout_s: float, heartbeat: bool = True) -> EngineStatus:
        """Block until ``predicate(status)`` (beating the heart meanwhile); raises on timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if heartbeat:
                self.heartbeat()
            status = self.status
            if predicate(status):
                return status
            time.sleep(0.005)
        raise RobotConnectionError(f"the engine did not reach the expected state within {timeout_s} s (now {self.status.state.value})")

    def samples_since(self, t: float) -> list[RobotState]:
        """Recent measured states (copies), for plots; safe from any thread."""
        with self._lock:
            return states_after(self._recent, t)

    # ============================================================ helpers
    def _require_state(self) -> RobotState:
        if self._backend is None:
            raise RobotConnectionError("not connected")
        with self._lock:
            return self._latest

    def approach_plan(self, q_from: np.ndarray, q_to: np.ndarray, dt: float = 0.01) -> JointPlan:
        """A quintic joint-space move at `APPROACH_SPEED` of the velocity limits."""
        delta = np.abs(q_to - q_from)
        duration = max(1.0, float(np.max(1.875 * delta / (APPROACH_SPEED * self._model.velocity_limits))))
        t = np.arange(0.0, duration + dt / 2, dt)
        s = t / t[-1]
        blend = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
        return JointPlan(t, q_from + (q_to - q_from) * blend, self._model.joint_names)

    def _gate(self, plan: JointPlan, certificate: Certificate | None, check_start: bool = True) -> ValidationReport:
        if self._backend is None:
            raise RobotConnectionError("not connected: connect before executing")
        status = self.status
        if status.state is EngineState.FAULT:
            raise ValidationFailed(f"the robot is in a fault ({'; '.join(status.faults) or status.message}); "
                                   "acknowledge it before running anything")
        if certificate is None:
            raise ValidationFailed("this plan was not checked; run Check and execute the plan it certified")
        report = self._validator.validate(plan)
        if not report.ok:
            raise ValidationFailed(f"the plan is not safe: {report.first_violation.message}")
        if report.certificate.digest != certificate.digest:
            if certificate.plan_sha256 != report.certificate.plan_sha256:
                raise ValidationFailed("the plan changed after it was checked; check it again")
            raise ValidationFailed("the certificate is for another robot model, scene or set of limits; check the plan again")
        if check_start:
            q = self._require_state().q
            offset = np.abs(plan.in_order(self._model.joint_names).positions[0] - q)
            if np.max(offset) > START_TOLERANCE:
                joint = self._model.joint_names[int(np.argmax(offset))]
                raise ValidationFailed(f"the robot is not at the plan's start ({joint} is {np.max(offset):.3f} rad away, "
                                       f"tolerance {START_TOLERANCE} rad); move to the start first")
        return report

    def _publish(self, **changes) -> None:
        with self._lock:
            previous = self._status
            self._status = EngineStatus(**{**{f: getattr(previous, f) for f in EngineStatus.__slots__}, **changes})
            status = self._status
        if self._listener is not None and (previous.state != status.state or changes.get("message")):
            self._listener.engine_status(status)

    def _event(self, kind: str, detail: str) -> None:
        if self._listener is not None:
            self._listener.engine_event(kind, detail)

    # ========================================================== the thread
    def _run(self, settings: ConnectionSettings, listener: ConnectionListener) -> None:
        self._publish(state=EngineState.CONNECTING, robot=settings.robot, message="connecting")
        try:
            listener.connection_progress(f"Starting {settings.backend} for {settings.robot}…")
            self._model = load_robot(settings.robot)
            self._scene = load_scene(settings.scene) if settings.scene else default_scene()
            self._validator = PlanValidator(self._model, self._scene)
            backend = self._factory(settings)
            backend.connect(settings.timeout_s)
            first = backend.sync()
        except KinTeachError as exc:
            self._publish(state=EngineState.DISCONNECTED, message=str(exc))
            listener.connection_failed(str(exc))
            return
        self._backend = backend
        self._latest = first
        self._recent.clear()
        self._recent.append(first)
        self._publish(state=EngineState.IDLE, t=first.t, q=first.q, message="connected")
        label = f"{robot_choice(settings.robot).label} · {backend_choice(settings.backend).label}"
        listener.connection_succeeded(f"Connected to {label}; first robot state received.")
        try:
            self._loop(backend)
        except Exception as exc:  # an engine defect must still leave the robot stopped
            log.exception("engine loop failed")
            self.last_error = f"{type(exc).__name__}: {exc}"
            backend.stop()
            self._publish(state=EngineState.FAULT, message=self.last_error, faults=(self.last_error,))
            self._event("fault", self.last_error)
        finally:
            try:
                backend.stop()
                backend.disconnect()
            finally:
                self._backend = None
                self._close_recording()
                self._publish(state=EngineState.DISCONNECTED, message="disconnected")

    def _loop(self, backend: RobotBackend) -> None:
        self._sink_queue: queue.Queue | None = None
        self._sink_thread: threading.Thread | None = None
        self._recorded = 0
        execution: _Execution | None = None
        demo: tuple[ScriptedDemo, float, np.ndarray] | None = None
        state = EngineState.IDLE
        while self._running.is_set():
            measured = backend.sync()
            with self._lock:
                self._latest = measured
                self._recent.append(measured)
            if self._sink_queue is not None:
                self._pending.append(measured)
                self._recorded += 1
                if len(self._pending) >= RECORD_BATCH:  # hand over in batches: one thread switch per batch
                    self._sink_queue.put(self._pending)
                    self._pending = []
            if measured.mode is Mode.FAULT and state is not EngineState.FAULT:
                reason = "; ".join(measured.faults) or "the robot reported a fault"
                if execution is not None:
                    self._finish(execution, False, f"robot fault: {reason}")
                execution, demo = None, None
                state = EngineState.FAULT
                self._publish(state=state, message=reason, faults=measured.faults)
                self._event("fault", reason)
            if self._stop_flag.is_set():
                self._stop_flag.clear()
                backend.stop()
                if execution is not None:
                    self._finish(execution, False, "stopped by STOP")
                    execution = None
                if demo is not None:
                    backend.hand.active = False
                    demo = None
                if state is not EngineState.FAULT:
                    state = EngineState.STOPPING
                    self._publish(state=state, message="stopping")
            if state is EngineState.STOPPING and float(np.max(np.abs(measured.qd))) < STOPPED_SPEED:
                state = EngineState.RECORDING if self._sink_queue is not None else EngineState.IDLE
                self._publish(state=state, message="stopped")
            while self._commands:
                command, arg = self._commands.popleft()
                state, execution, demo = self._apply(backend, command, arg, state, execution, demo, measured)
            if demo is not None:
                script, started, table = demo
                elapsed = measured.t - started
                backend.hand.target = table[min(int(round(elapsed * backend.info.rate_hz)), len(table) - 1)]
                if elapsed >= script.total_duration:
                    backend.hand.active = False
                    demo = None
                    if self._sink_queue is not None:
                        self._close_recording()
                    state = EngineState.FREEDRIVE
                    self._publish(state=state, message="demonstration finished", recorded=self._recorded)
                    self._event("demo_finished", script.name)
            if execution is not None:
                if self.require_heartbeat and time.monotonic() - self._last_heartbeat > HEARTBEAT_TIMEOUT:
                    backend.stop()
                    self._finish(execution, False, "heartbeat lost: the client stopped answering")
                    execution = None
                    state = EngineState.FAULT
                    self._publish(state=state, message="heartbeat lost; motion stopped", faults=("heartbeat lost",))
                    self._event("fault", "heartbeat lost")
                else:
                    execution, state = self._track(backend, execution, measured, state)
            if measured.t - self._status.t > 0.02:
                self._publish(t=measured.t, q=measured.q, recorded=self._recorded)

    def _apply(self, backend, command, arg, state, execution, demo, measured):
        if state is EngineState.FAULT and command != "reset_fault":
            self._event("refused", f"{command} refused: the robot is in a fault; acknowledge it first")
            return state, execution, demo
        if command == "reset_fault":
            try:
                backend.acknowledge_fault()
            except KinTeachError as exc:  # the cause is still there (a door open, a stop too recent to unlock)
                self._publish(message=str(exc))
                self._event("refused", str(exc))
                return state, execution, demo
            state = EngineState.IDLE
            self._publish(state=state, message="fault acknowledged", faults=())
        elif command == "freedrive":
            backend.set_freedrive(bool(arg))
            state = EngineState.FREEDRIVE if arg else EngineState.IDLE
            self._publish(state=state, message="freedrive on" if arg else "freedrive off")
        elif command == "record":
            self._open_recording(arg)
            state = EngineState.RECORDING
            self._publish(state=state, message="recording")
        elif command == "stop_recording":
            count = self._close_recording()
            state = EngineState.FREEDRIVE if measured.mode is Mode.FREEDRIVE else EngineState.IDLE
            self._publish(state=state, message=f"recorded {count} samples", recorded=count)
        elif command == "demo" and getattr(backend, "hand", None) is None:
            self._event("refused", "scripted demonstrations need the simulation: this robot is moved by a real hand")
        elif command == "demo":
            name, seconds, seed, sink = arg
            origin = measured.tcp_pose[:3].copy()
            if name == "write":
                origin[:2] *= 0.75  # over the table
                origin[2] = self._scene.table.parent_T_shape[2, 3] + self._scene.table.size[2] / 2
            script = ScriptedDemo(name, origin, seconds, seed, start=measured.tcp_pose[:3].copy())
            backend.set_freedrive(True)
            backend.hand.active = True
            # The hand's path for every control cycle, computed once: the loop only looks it up.
            table = script.targets(np.arange(int(script.total_duration * backend.info.rate_hz) + 2) / backend.info.rate_hz)
            backend.hand.target = table[0]
            if sink is not None:
                self._open_recording(sink)
            demo = (script, measured.t, table)
            state = EngineState.RECORDING if sink is not None else EngineState.FREEDRIVE
            self._publish(state=state, message=f"demonstration {name}")
        elif command == "hand":
            target, stiffness, on_tool = arg
            hand = getattr(backend, "hand", None)
            if hand is None:
                self._event("refused", "this robot has no simulated hand")
            else:
                hand.active = target is not None
                hand.target = target
                hand.on_tool = on_tool
                if stiffness is not None:
                    hand.stiffness = float(stiffness)
        elif command == "execute":
            if execution is not None:
                self._event("refused", "a plan is already running")
            else:
                execution = arg
                state = EngineState.EXECUTING
                self._publish(state=state, message="executing", progress=0.0, tracking_error=0.0)
        return state, execution, demo

    def _track(self, backend, execution: _Execution, measured: RobotState, state):
        times, positions = execution.plan.times, execution.plan.positions
        reference = execution.reference()
        error = reference - measured.q
        rate = 1.0 - min(1.0, float(np.max(np.abs(error))) / execution.error_limit)  # seed 003: a held arm waits
        execution.errors.append(float(np.max(np.abs(error))))
        if rate < 0.05:
            execution.stalled += 1
        dt = 1.0 / backend.info.rate_hz
        execution.t_plan = min(times[-1], execution.t_plan + dt * execution.speed * rate * measured.speed_scaling)
        target = execution.reference()
        velocity = (target - reference) / dt
        backend.command(target, velocity)
        duration = times[-1] - times[0]
        progress = (execution.t_plan - times[0]) / duration if duration > 0 else 1.0
        if len(execution.errors) % 10 == 0:
            self._publish(progress=progress, tracking_error=execution.errors[-1], commanded=target)
        if execution.t_plan >= times[-1] and np.max(np.abs(positions[-1] - measured.q)) < 0.01:
            backend.stop()
            self._finish(execution, True, "completed")
            then = execution.then
            state = EngineState.IDLE
            self._publish(state=state, progress=1.0, message="execution finished")
            if then is not None:
                then()
            return None, state
        return execution, state

    def _finish(self, execution: _Execution, completed: bool, reason: str) -> None:
        errors = np.array(execution.errors) if execution.errors else np.zeros(1)
        self.last_result = ExecutionResult(completed, reason, len(execution.errors), float(errors.max()),
                                           float(np.sqrt(np.mean(errors**2))), execution.stalled)
        if not completed:
            self._event("execution_stopped", reason)
        else:
            self._event("approach_finished" if execution.approach else "execution_finished", reason)

    # ----------------------------------------------------------- recorder
    def _open_recording(self, sink: Sink) -> None:
        self._close_recording()
        self._recorded = 0
        self._pending: list[RobotState] = []
        self._sink_queue = queue.Queue()
        self._sink_thread = threading.Thread(target=_drain, args=(self._sink_queue, sink), name="kinteach-recorder", daemon=True)
        self._sink_thread.start()

    def _close_recording(self) -> int:
        if getattr(self, "_sink_queue", None) is None:
            return 0
        self._sink_queue.put(self._pending)
        self._pending = []
        self._sink_queue.put(None)
        self._sink_thread.join(30)
        self._sink_queue = None
        self._sink_thread = None
        self._event("recording_finished", f"{self._recorded} samples")
        return self._recorded


def _drain(samples: queue.Queue, sink: Sink) -> None:
    """The recorder thread: writes samples as they come, so the control loop never waits for the disk."""
    try:
        while True:
            batch = samples.get()
            if batch is None:
                break
            for state in batch:
                sink.write_sample(int(round(state.t * 1e9)), state.q, state.qd, None, state.tcp_pose, state.wrench)
    finally:
        sink.close()
