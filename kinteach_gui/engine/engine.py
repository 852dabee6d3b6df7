"""The engine: the one place that moves a robot. Its own thread owns the backend.

Every user action is a method. Methods that only ask (`status`, `validate`, `samples_since`)
answer at once; methods that act put a typed command into a bounded queue (`commands`) and
the engine thread carries it out at the next control cycle. The thread runs one cycle per
backend `sync` (500 Hz in simulation): it takes the measured state, feeds the recorder,
applies STOP and the queued commands through the state machine (`states`), streams the
running motion (`tracker`), and publishes a frozen `EngineStatus`. Listeners (the GUI's Qt
adapter, a test) get status changes and typed `EngineEvent`s from the engine thread.

The safety rules (docs/safety.md) this module keeps:

* Only a `CertifiedPlan` of this engine's gate (`gate`) runs, and what runs is the engine's
  private copy, verified bit for bit against the plan that was checked (rules 1, 5).
* STOP starts a new epoch: the robot holds from the next cycle on, every command and
  certificate issued before it is void, nothing moves until a new explicit action (rule 5).
* Following error, an arm held too long, a goal not reached, a compliant motion leaving its
  tube: each ends the motion as a fault (rules 6, 7). A missing heartbeat during motion, a
  lost backend or a backend fault stop it too; faults stay until `reset_fault` (rules 3, 4).
"""

from __future__ import annotations

import collections
import dataclasses
import itertools
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinteach_gui.backends.catalog import backend_choice
from kinteach_gui.backends.corrective_intent import ScriptedPerson
from kinteach_gui.backends.protocol import (
    BackendInfo,
    Capability,
    ControlMode,
    Mode,
    RobotBackend,
    RobotState,
    WrenchSource,
    states_after,
)
from kinteach_gui.core.errors import (
    ConnectionCancelled,
    EngineRefused,
    InputError,
    KinTeachError,
    RobotConnectionError,
    ValidationFailed,
)
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.core.resources import resource_path
from kinteach_gui.core.roles import GUEST, OPEN, AccessDenied, Identity, Permission
from kinteach_gui.core.transforms import matrices_to_poses
from kinteach_gui.engine.approach import APPROACH_SPEED, point_to_point
from kinteach_gui.engine.cell import cell_options, cell_scene
from kinteach_gui.engine.commands import CommandKind, CommandQueue
from kinteach_gui.engine.connection import ConnectionListener, ConnectionSettings
from kinteach_gui.engine.events import (
    EngineEvent,
    EngineListener,
    EngineStatus,
    EventKind,
    RefinementSnapshot,
    RefineMode,
    RunKind,
    RunOutcome,
    RunResult,
)
from kinteach_gui.engine.gate import ESCAPING_KINDS, CertifiedPlan, CompliantLimits, Gate, Verdict
from kinteach_gui.engine.jogging import (
    HOLD_REACH_JOINT_RAD,
    HOLD_REACH_TOOL_M,
    HOLD_REACH_TOOL_RAD,
    JogFrame,
    joint_jog_path,
    timed_path,
    tool_jog_path,
)
from kinteach_gui.engine.recorder import Recorder, Sink
from kinteach_gui.engine.refinement import SNAPSHOT_EVERY, RefinementTracker, RefineSettings
from kinteach_gui.engine.states import Action, EngineState, next_state
from kinteach_gui.engine.hybrid import HybridSettings, HybridTracker, PressingTracker, SoftAxisSettings, SoftAxisTracker
from kinteach_gui.engine.tracker import CompliantTracker, JointTracker, TrackingLimits, SpeedRamp
from kinteach_gui.motion.quaternions import continuous
from kinteach_gui.motion.refinement import PathGeometry
from kinteach_gui.robot.catalog import robot_choice
from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import Scene, load_scene
from kinteach_gui.robot.validation import PlanValidator, ValidationOptions
from kinteach_gui.storage.accounts import AccountBook
from kinteach_gui.storage.cell_settings import FILE_NAME as CELL_FILE
from kinteach_gui.storage.cell_settings import CellSettings, read_cell_settings

log = logging.getLogger(__name__)

START_TOLERANCE = 0.01  # rad, per joint
# s. A GUI pass with software OpenGL (Mesa llvmpipe) composing a full window takes up to 0.25 s
# on a 2-core machine, and at a load of 4 (busy loops beside the app) the GUI thread was seen
# stalled past 0.5 s; a frozen GUI still stops the robot within a second.
HEARTBEAT_TIMEOUT = 1.0
STOPPED_SPEED = 0.01  # rad/s: below this on every joint the robot counts as stopped
RECENT_SAMPLES = 5000  # 10 s at 500 Hz: what the screens' live plots can ask for
RECORDING_CLOSE_S = 5.0  # at disconnect, recordings get this long to finish their bags
MIN_MOVE_SPEED = 0.01  # the slowest jog or approach, as a fraction of the velocity limits
RESULTS_KEPT = 64  # finished runs whose results `wait_for_run` can still return
HELD_SHORTEN, HELD_TRIES = 0.8, 4  # a held jog the gate refuses ends at 80 % of the way to what it refused
EVENTS_KEPT = 1024



@dataclass(frozen=True, slots=True)
class _QueuedRun:
    """One admitted motion waiting to stream (the engine's private copy of a certified plan)."""

    run_id: int
    kind: RunKind
    plan: JointPlan
    speed: float
    limits: CompliantLimits | None = None
    tcp_path: np.ndarray | None = None  # (N, 7) of a compliant motion, computed before it is queued
    gate: Gate | None = None  # the gate (the cell's settings) it was checked by, taken before the check
    refine: RefineSettings | None = None  # a refinement run (`RunKind.REFINE`) of a compliant path
    hybrid: HybridSettings | SoftAxisSettings | None = None  # how a compliant path that presses (with a contact force) does


def _monitors(gate: Gate) -> tuple[PlanValidator, PlanValidator | None]:
    """The engine thread's own validators watching compliant motions in ``gate``'s cell: one for every pair, and one
    leaving out the tool against the declared contact's surface (`Gate.watch_options`: for motions that press; None
    when the scene declares no contact)."""
    options = gate.validator.options
    contact = PlanValidator(gate.model, gate.scene, gate.watch_options()) if gate.scene.contact is not None else None
    return PlanValidator(gate.model, gate.scene, options), contact


def _session_identity(settings: ConnectionSettings) -> Identity:
    """Who a session with ``settings`` runs as (`ConnectionSettings.identity`); `AccessDenied` when no one may."""
    accounts_open = AccountBook().is_open()  # a damaged accounts file is an error here, never "no accounts"
    identity = settings.identity
    if identity is not None and identity.kind == "account":
        if accounts_open:
            raise AccessDenied(f"this machine has no accounts; connect without signing in ({identity.name!r})")
        return identity
    if accounts_open:
        return OPEN
    if backend_choice(settings.backend).needs_host:  # a robot at an address is a real robot
        raise AccessDenied("this machine has accounts: sign in to drive a real robot (the simulation runs signed out)")
    return GUEST


def _check_scene_choice(settings: ConnectionSettings, cell: CellSettings, identity: Identity) -> None:
    """A scene chosen at connect replaces the cell's own (the one its safety settings name, else the built-in cell)
    only for someone who may change them: on a real robot always, on the simulation once the cell has settings."""
    stored = settings.workspace / CELL_FILE
    real = backend_choice(settings.backend).needs_host
    if identity.may(Permission.SAFETY) or not (stored.exists() or real):
        return
    named = resource_path("scenes", "default.yaml") if cell.scene is None else settings.workspace / "scenes" / cell.scene
    if Path(settings.scene).resolve() != named.resolve():
        raise AccessDenied(f"this cell's scene is set by its safety administrator ({cell.scene or 'the built-in cell'}"
                           f"{', in ' + stored.name if stored.exists() else ''}); leave the scene empty to use it")


def _run_id(run_id) -> int:
    if isinstance(run_id, bool) or not isinstance(run_id, (int, np.integer)):
        raise InputError(f"a run is named by the id its start returned (a whole number), got {run_id!r}")
    return int(run_id)


@dataclass(frozen=True, slots=True)
class Ticket:
    """What `move_to_start` (or `move_and_refine`) queued: the approach, then the plan (or the refinement)."""

    approach_id: int
    plan_id: int
    approach: JointPlan


class Engine:
    """Owns one backend in a worker thread.

    Parameters
    ----------
    backend_factory : callable
        ``ConnectionSettings -> RobotBackend``.
    require_heartbeat : bool
        Stop motion when `heartbeat` is not called for `HEARTBEAT_TIMEOUT` seconds (the GUI
        calls it from its event loop; `wait_for_run` calls it while it waits).
    limits : TrackingLimits
        Following-error, hold and settle bounds of every joint-space motion.
    availability : callable, optional
        ``backend_id -> str | None``: why a backend cannot be used in this installation (the
        connect screen asks); by default every backend is offered.

    The engine knows backends only through the `RobotBackend` protocol and what they declare
    (`BackendInfo`); which ones exist and how they are built is the factory's business.
    """

    def __init__(self, backend_factory: Callable[[ConnectionSettings], RobotBackend], listener: EngineListener | None = None,
                 require_heartbeat: bool = True, limits: TrackingLimits | None = None,
                 availability: Callable[[str], str | None] | None = None) -> None:
        self._factory = backend_factory
        self._availability = availability
        self._listener = listener
        self.require_heartbeat = require_heartbeat
        self.limits = limits or TrackingLimits()
        self._commands = CommandQueue()
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._cancel = threading.Event()
        self._lock = threading.Lock()
        self._status = EngineStatus(EngineState.DISCONNECTED)
        self._last_heartbeat = time.monotonic()
        self._backend: RobotBackend | None = None
        self._info: BackendInfo | None = None
        self._latest: RobotState | None = None
        self._refinement: RefinementSnapshot | None = None
        self._recent: collections.deque[RobotState] = collections.deque(maxlen=RECENT_SAMPLES)
        self._run_ids = itertools.count(1)
        self._results: collections.OrderedDict[int, RunResult] = collections.OrderedDict()
        self._events: collections.deque[tuple[int, EngineEvent]] = collections.deque(maxlen=EVENTS_KEPT)
        self._event_count = 0
        self._news = threading.Condition(self._lock)
        self.last_error: str | None = None
        self._model = None
        self._scene: Scene | None = None
        self._gate: Gate | None = None
        self._identity: Identity | None = None
        self._fault_count = 0

    # ================================================================ asking
    @property
    def status(self) -> EngineStatus:
        with self._lock:
            return self._status

    @property
    def last_result(self) -> RunResult | None:
        """The result of the run that ended last (`wait_for_run` gives a given run's)."""
        with self._lock:
            return next(reversed(self._results.values()), None)

    @property
    def _state(self) -> EngineState:
        return self._status.state

    @property
    def info(self) -> BackendInfo:
        """What the connected robot declares: joints, rate, control modes, capabilities, wrench source."""
        if self._info is None:
            raise RobotConnectionError("not connected")
        return self._info

    @property
    def model(self):
        """The connected robot's `RobotModel` (the one the gate validates with)."""
        if self._model is None:
            raise RobotConnectionError("not connected")
        return self._model

    @property
    def rate_hz(self) -> float:
        """The connected robot's control rate [Hz] (500 in simulation, 125 on a CB3 UR, 500 on an e-Series)."""
        return self.info.rate_hz

    @property
    def scene(self) -> Scene:
        """The scene the gate validates against."""
        if self._scene is None:
            raise RobotConnectionError("not connected")
        return self._scene

    @property
    def epoch(self) -> int:
        """The STOP epoch: a plan checked now is void after the next STOP."""
        return self._commands.epoch

    @property
    def event_count(self) -> int:
        """Events published so far (for `wait_for_event`)."""
        with self._lock:
            return self._event_count

    def validate(self, plan: JointPlan, limits: CompliantLimits | None = None) -> Verdict:
        """Check ``plan`` with the gate; a passing verdict's ``certified`` plan is what `execute` runs.

        With ``limits``, the plan is the path of a compliant motion (`execute_compliant`).
        """
        gate = self._require_gate()
        epoch = self._commands.epoch  # before the check: a STOP during it voids the result
        return gate.check(plan, epoch, RunKind.COMPLIANT if limits is not None else RunKind.PLAN, limits)

    def unavailable_reason(self, backend_id: str) -> str | None:
        return None if self._availability is None else self._availability(backend_id)

    def samples_since(self, t: float) -> list[RobotState]:
        """Recent measured states (copies), for plots; safe from any thread."""
        with self._lock:
            return states_after(self._recent, t)

    # ============================================================ connecting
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

            def connection_cancelled(self) -> None:
                outcome[0] = "connecting was cancelled"
                done.set()

        self.start_connect(settings, _Wait())
        if not done.wait(timeout_s):
            self.shutdown()
            raise RobotConnectionError(f"connecting did not finish within {timeout_s} s")
        if outcome[0] is not None:
            raise RobotConnectionError(outcome[0])
        return self.status

    def start_connect(self, settings: ConnectionSettings, listener: ConnectionListener) -> None:
        """Connect in the engine thread and report through ``listener``; returns at once.

        An attempt still winding down after `cancel_connect` is waited for in the new thread,
        never in the caller's.
        """
        previous = self._thread
        if previous is not None and previous.is_alive() and self._running.is_set():
            listener.connection_failed("already connected; disconnect first")
            return
        self._cancel = threading.Event()
        self._running = threading.Event()  # this session's own: an older thread still ending keeps its cleared one
        self._running.set()
        self._void_commands("a new connection began")  # nothing asked of an earlier session (or of none) carries over
        self._thread = threading.Thread(target=self._run, args=(settings, listener, previous, self._cancel, self._running),
                                        name="kinteach-engine", daemon=True)
        self._thread.start()

    def cancel_connect(self) -> None:
        """Abandon a connection attempt; returns at once. The listener then gets `connection_cancelled`.

        Only an attempt is cancelled: once connected, this does nothing (disconnect with `shutdown`).
        """
        if self.status.state is EngineState.CONNECTING:
            self._cancel.set()
            self._running.clear()  # should the attempt succeed in the meantime, its session ends at once

    def set_listener(self, listener: EngineListener | None) -> None:
        """Where status changes and events go from now on (one listener; None for none)."""
        self._listener = listener

    def shutdown(self, timeout_s: float = 10.0) -> None:
        """Stop the robot, disconnect, end the thread."""
        self._commands.stop()
        self._cancel.set()
        self._running.clear()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)
            if thread.is_alive():  # still finishing a recording: a new connect waits for it, never runs beside it
                log.warning("the engine thread is still ending after %.1f s", timeout_s)
                return
        self._thread = None

    # ================================================================ acting
    def heartbeat(self) -> None:
        """The client is alive. Call it often (the GUI: every 50 ms): after `HEARTBEAT_TIMEOUT` (1 s) without
        one during motion, the engine stops the robot."""
        self._last_heartbeat = time.monotonic()

    def stop(self) -> None:
        """STOP: no motion from the next control cycle on; everything issued before now is void."""
        self._commands.stop()

    def set_freedrive(self, enabled: bool) -> None:
        self._commands.put(CommandKind.FREEDRIVE, bool(enabled), moves=bool(enabled))

    def start_recording(self, sink: Sink) -> None:
        """Record every measured cycle into ``sink`` until `stop_recording` (event RECORDING_ENDED).
        Needs `Permission.RECORD` (`AccessDenied` otherwise)."""
        self.identity.require(Permission.RECORD)
        self._commands.put(CommandKind.RECORD, sink)

    def stop_recording(self) -> None:
        self._commands.put(CommandKind.STOP_RECORDING)

    def run_demo(self, demo_name: str, seconds: float, seed: int, sink: Sink | None = None) -> None:
        """A scripted demonstration by the simulated operator, in freedrive (recorded into ``sink``).

        Needs `Capability.SIMULATED_OPERATOR`, and `Permission.RECORD` to record it; event DEMO_FINISHED at its end.
        """
        if sink is not None:
            self.identity.require(Permission.RECORD)
        self._require_capability(Capability.SIMULATED_OPERATOR, "scripted demonstrations need the simulated operator")
        self._commands.put(CommandKind.DEMO, (demo_name, seconds, seed, sink), moves=True)

    def set_hand(self, target: np.ndarray | None, stiffness: float | None = None, on_tool: bool = False) -> None:
        """The simulated operator's hand: pull the TCP toward ``target`` (3,) [m] (None lets go)."""
        self._require_capability(Capability.SIMULATED_OPERATOR, "this robot has no simulated hand")
        arg = (None if target is None else np.array(target, dtype=float), stiffness, on_tool)
        self._commands.put(CommandKind.HAND, arg, moves=target is not None)

    def reset_fault(self) -> None:
        """The operator has seen the fault shown now: acknowledge it (the robot then holds, idle).

        The acknowledge names that fault: one that came after it, or a fault already cleared, is
        not cleared by it. Without a fault this does nothing.
        """
        status = self.status
        if status.state is EngineState.FAULT:
            self._commands.put(CommandKind.RESET_FAULT, status.fault_id)

    def execute(self, certified: CertifiedPlan, speed: float = 1.0) -> int:
        """Run a certified plan from where the robot stands; returns its run id.

        Refused (raised here, with the reason) unless ``certified`` came from this engine's
        `validate` since the last STOP, is unchanged, and the robot stands at its start.
        """
        return self._run_from_here(self._admit(certified, speed), certified.epoch)

    def _run_from_here(self, queued: _QueuedRun, epoch: int) -> int:
        """Queue an admitted motion that starts where the robot stands; its run id."""
        self._check_start(queued.plan)
        run_id = next(self._run_ids)
        self._queue_runs([dataclasses.replace(queued, run_id=run_id)], epoch)
        return run_id

    def move_to_start(self, certified: CertifiedPlan, speed: float = 1.0, approach_speed: float = APPROACH_SPEED,
                      hybrid: HybridSettings | SoftAxisSettings | None = None) -> Ticket:
        """A slow approach to ``certified``'s start, itself checked by the gate, then the plan (pressing as ``hybrid``
        says: `execute_compliant`)."""
        return self._after_approach(self._admit_pressing(certified, speed, hybrid), approach_speed, certified.epoch,
                                    "the start")

    def _after_approach(self, queued: _QueuedRun, approach_speed: float, epoch: int, what: str) -> Ticket:
        """Queue a slow approach to ``queued``'s start (checked by the gate it was checked by), then ``queued``."""
        approach = self._checked_move(queued.plan.positions[0], approach_speed, epoch, what, RunKind.APPROACH,
                                      queued.gate)
        ids = next(self._run_ids), next(self._run_ids)
        self._queue_runs([_QueuedRun(ids[0], RunKind.APPROACH, approach, 1.0, gate=queued.gate),
                          dataclasses.replace(queued, run_id=ids[1])], epoch)
        return Ticket(ids[0], ids[1], approach)

    def move_to(self, q: np.ndarray, speed: float = APPROACH_SPEED) -> int:
        """Jog or go home: a slow joint move to ``q`` (n_joints,) [rad], checked by the gate; returns its run id."""
        epoch, gate = self._commands.epoch, self._require_gate()
        move = self._checked_move(np.asarray(q, dtype=float), speed, epoch, "the target", RunKind.MOVE, gate)
        run_id = next(self._run_ids)
        self._queue_runs([_QueuedRun(run_id, RunKind.MOVE, move, 1.0, gate=gate)], epoch)
        return run_id

    def jog_joint(self, joint: int, delta: float, speed: float = APPROACH_SPEED) -> int:
        """Turn joint ``joint`` (its index in `info.joint_names`) by ``delta`` [rad], stopping short of its limit
        by the joint margin. A slow move, checked by the gate; returns its run id."""
        return self._jog_joint(joint, delta, speed, held=False)

    def _jog_joint(self, joint: int, delta: float, speed: float, held: bool) -> int:
        if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)):
            raise InputError(f"a joint is given by its index 0 to {self._model.dof - 1} "
                             f"({', '.join(self._model.joint_names)}), got {joint!r}")
        if isinstance(delta, bool) or not isinstance(delta, (int, float, np.floating)):
            raise InputError(f"a jog step is a number of radians, got {delta!r}")
        speed = self._jog_speed(speed)
        gate = self._require_gate()  # one gate (one set of the cell's settings) for the whole jog
        q = self._require_state().q
        path = joint_jog_path(self._model, q, int(joint), float(delta), gate.validator.options.joint_margin_rad)
        if held:  # a held button: in 1° samples, so that the path can end before what the gate refuses
            n = int(np.ceil(abs(path[1, joint] - path[0, joint]) / np.radians(1.0))) + 1
            path = path[0] + np.linspace(0.0, 1.0, max(n, 2))[:, None] * (path[1] - path[0])
        limit = gate.validator.options.speed_limit
        return self._run_jog(path, lambda p: timed_path(self._model, p, speed, limit=limit), held, gate)

    def jog_joint_held(self, joint: int, direction: int, speed: float = APPROACH_SPEED) -> int:
        """A held jog button: turn ``joint`` in ``direction`` (+1 or −1) until `release` (or 90°, or the
        limit less its margin, whichever is first). Checked by the gate; returns its run id."""
        if direction not in (-1, 1):
            raise InputError(f"a held jog turns a joint in direction +1 or -1, got {direction}")
        return self._jog_joint(joint, direction * HOLD_REACH_JOINT_RAD, speed, held=True)

    def jog_tool(self, axis: str, delta: float, frame: JogFrame = JogFrame.BASE, speed: float = APPROACH_SPEED,
                 held: bool = False) -> int:
        """Move the TCP by ``delta`` along (x, y, z [m]) or about (rx, ry, rz [rad]) ``axis`` of ``frame``, on a
        straight line (or a turn about the TCP). ``held``: a held button, which ends the path where the arm's
        reach ends and runs until `release`. A slow move, checked by the gate; returns its run id."""
        try:
            frame = JogFrame(frame)
        except ValueError:
            raise InputError(f"a tool jog's frame is one of {', '.join(f.value for f in JogFrame)}, got {frame!r}") from None
        if isinstance(delta, bool) or not isinstance(delta, (int, float, np.floating)):
            raise InputError(f"a tool jog's step is a number (metres, or radians for a turn), got {delta!r}")
        speed = self._jog_speed(speed)
        gate = self._require_gate()  # its scene's tool, its speed limit, its check
        q = self._require_state().q
        path, covered = tool_jog_path(self._model, gate.scene, q, str(axis), float(delta), frame, partial=held)
        turn = str(axis).startswith("r")
        limit = gate.validator.options.speed_limit

        def timed(p: np.ndarray) -> JointPlan:
            share = covered * (len(p) - 1) / (len(path) - 1)  # what this (maybe shortened) path covers
            return timed_path(self._model, p, speed, tool_distance=(0.0, share) if turn else (share, 0.0), limit=limit)

        return self._run_jog(path, timed, held, gate)

    def jog_tool_held(self, axis: str, direction: int, frame: JogFrame = JogFrame.BASE,
                      speed: float = APPROACH_SPEED) -> int:
        """`jog_tool` for a held button: ``direction`` +1 or −1 along or about ``axis`` until `release`."""
        if direction not in (-1, 1):
            raise InputError(f"a held jog moves in direction +1 or -1, got {direction}")
        reach = HOLD_REACH_TOOL_RAD if str(axis).startswith("r") else HOLD_REACH_TOOL_M
        return self.jog_tool(axis, direction * reach, frame, speed, held=True)

    def release(self, run_id: int) -> None:
        """The jog button of move ``run_id`` was let go: the jog slows to a halt on its path and ends as
        `RunOutcome.RELEASED` (not a fault). A jog that has ended already is left as it is."""
        self._commands.put(CommandKind.RELEASE, _run_id(run_id))

    def set_speed(self, run_id: int, speed: float) -> None:
        """A live speed override of run ``run_id``, running or queued: ``speed`` in [0.01, 1] of its certified
        timing. Reached as fast as the plan's acceleration headroom allows (`tracker.SpeedRamp`); the path stays the
        certified one, only its timing stretches."""
        if isinstance(speed, bool) or not (isinstance(speed, (int, float)) and np.isfinite(speed) and 0.01 <= speed <= 1.0):
            raise InputError(f"the speed scale must be in [0.01, 1], got {speed!r}")
        self._commands.put(CommandKind.SPEED, (_run_id(run_id), float(speed)))

    def reset_cell(self, q: np.ndarray | None = None) -> None:
        """Start the simulated cell over with the arm at rest at ``q`` (n_joints,) [rad] (default: home).
        Needs `Capability.RESET_CELL` and an idle robot; no motion is streamed (the simulation restarts)."""
        self._require_capability(Capability.RESET_CELL, "only a simulation can be reset")
        model = self._model
        try:
            q = model.home.copy() if q is None else np.array(q, dtype=float)
        except (TypeError, ValueError):
            q = np.zeros(0)
        if q.shape != (model.dof,) or not np.all(np.isfinite(q)):
            raise InputError(f"a reset of the {model.id} needs {model.dof} finite joint positions [rad]")
        outside = np.flatnonzero((q < model.lower) | (q > model.upper))
        if outside.size:
            j = int(outside[0])
            raise InputError(f"{model.joint_names[j]} at {q[j]:g} rad is outside its limits [{model.lower[j]:g}, "
                             f"{model.upper[j]:g}]")
        gap, pair = self._require_gate().clearance_at(q)
        if pair is not None and gap < 0:
            raise InputError(f"there {pair[0]} and {pair[1]} would be {-gap * 1000:.1f} mm inside each other; "
                             "choose a configuration clear of the cell")
        self._commands.put(CommandKind.RESET_CELL, q, moves=True)

    def apply_cell(self, scene: Scene, options: ValidationOptions) -> None:
        """Check every motion from now on in ``scene`` under ``options`` (clearance, joint margin, speed limit):
        new safety settings of the cell. Applied on the engine thread while the robot is idle and not recording
        (else a `EventKind.REFUSED` event with ``command`` "cell"), then `EventKind.CELL_CHANGED`; the
        simulation rebuilds its world around the arm. Every certificate issued before is void (a new gate)."""
        if type(scene) is not Scene or type(options) is not ValidationOptions:
            raise InputError("the cell's settings are a Scene and ValidationOptions")
        if options.find_all or options.escape_start or options.tool_clearance_m is not None:
            raise InputError("find_all, escape_start and tool_clearance_m are chosen per check, not for the cell")
        self.identity.require(Permission.SAFETY)
        self._require_state()
        model = self._model
        gate = Gate(model, scene, options)
        self._commands.put(CommandKind.CELL, (gate, *_monitors(gate)))

    @property
    def identity(self) -> Identity:
        """Who this session runs as (`core.roles`); the commands that need more than running motions check it."""
        if self._identity is None:
            raise RobotConnectionError("not connected")
        return self._identity

    @property
    def cell(self) -> tuple[Scene, ValidationOptions, str]:
        """The scene, the options and their checksum the gate checks under now, read together (one gate)."""
        gate = self._require_gate()
        return gate.scene, gate.validator.options, gate.safety_sha256

    @property
    def safety_checksum(self) -> str:
        """sha256 of the safety settings the gate checks under now (`validation.safety_digest`)."""
        return self._require_gate().safety_sha256

    def clearance_at(self, q: np.ndarray, wait_s: float | None = None) -> tuple[float, tuple[str, str] | None] | None:
        """The smallest gap [m] between any pair that must keep apart at ``q`` (n_joints,) [rad], and that pair;
        with ``wait_s`` [s], None when a check is using the gate longer than that (a GUI need not wait)."""
        return self._require_gate().clearance_at(np.asarray(q, dtype=float), wait_s)

    @property
    def gate_options(self):
        """The gate's `ValidationOptions` (clearance, joint margin) for plans."""
        return self._require_gate().validator.options

    def _jog_speed(self, speed: float) -> float:
        if not (isinstance(speed, (int, float)) and MIN_MOVE_SPEED <= speed <= APPROACH_SPEED):
            raise InputError(f"a jog runs at {MIN_MOVE_SPEED:g} to {APPROACH_SPEED:g} of the velocity limits "
                             f"(slow, as the safety rules require), got {speed}")
        return float(speed)

    def _run_jog(self, path: np.ndarray, timed: Callable[[np.ndarray], JointPlan], held: bool, gate: Gate) -> int:
        """Certify and queue the jog along ``path`` (N, n_joints) timed by ``timed``. A held jog whose reach the
        gate refuses is shortened to `HELD_SHORTEN` of the way to the first violation, up to `HELD_TRIES` times:
        it moves until close, as a pendant does, instead of not at all."""
        epoch = self._commands.epoch
        for _ in range(HELD_TRIES if held else 1):
            plan = timed(path)
            verdict = gate.check(plan, epoch, RunKind.MOVE)
            if verdict.ok:
                break
            violation = verdict.report.first_violation
            at = plan.positions[min(violation.sample, len(plan.positions) - 1)]
            reached = int(np.argmin(np.max(np.abs(path - at), axis=1)))  # the path sample nearest the violation
            keep = int(reached * HELD_SHORTEN)
            if keep < 1:
                break
            path = path[: keep + 1]
        if not verdict.ok:
            raise ValidationFailed(f"the jog is not safe: {verdict.report.first_violation.message}")
        jog = gate.admit(verdict.certified, epoch)[0]
        run_id = next(self._run_ids)
        self._queue_runs([_QueuedRun(run_id, RunKind.MOVE, jog, 1.0, gate=gate)], epoch)
        return run_id

    def refine(self, certified: CertifiedPlan, settings: RefineSettings | None = None) -> int:
        """Hold a certified compliant path for refinement by pushing (`RefinementTracker`); returns its run id.

        The robot must stand at the path's start. The run's corrections are in its `RunResult.refinement`
        and, while it runs, in `refinement`; it ends with `finish_refinement`, STOP or any breach of its limits.
        """
        queued = self._refinement_run(certified, settings)
        self._check_start(queued.plan)
        run_id = next(self._run_ids)
        self._queue_runs([dataclasses.replace(queued, run_id=run_id)], certified.epoch)
        return run_id

    def move_and_refine(self, certified: CertifiedPlan, settings: RefineSettings | None = None,
                        approach_speed: float = APPROACH_SPEED) -> Ticket:
        """`refine`, after a slow approach to the path's start (checked by the gate); ``plan_id`` is the refinement."""
        return self._after_approach(self._refinement_run(certified, settings), approach_speed, certified.epoch,
                                    "the path's start")

    def _refinement_run(self, certified: CertifiedPlan, settings: RefineSettings | None) -> _QueuedRun:
        self.identity.require(Permission.LEARN)
        if not isinstance(certified, CertifiedPlan) or certified.kind is not RunKind.COMPLIANT:
            raise ValidationFailed("a refinement holds the path compliantly: check it with compliance limits first")
        settings = RefineSettings() if settings is None else settings
        if not isinstance(settings, RefineSettings):
            raise InputError("refinement settings must be a RefineSettings")
        queued = self._admit(certified, 1.0)
        if queued.plan.force is not None:
            raise InputError("this motion presses on its surface (it has a contact force); refining it by pushing is "
                             "not possible yet: refine a motion learned without the force")
        PathGeometry(queued.plan.times / max(queued.plan.times[-1], 1e-9), queued.tcp_path[:, :3])  # a path to push along
        return dataclasses.replace(queued, refine=settings)

    def finish_refinement(self, run_id: int) -> None:
        """End refinement run ``run_id`` after the next cycle; what it learned is in its result."""
        self._commands.put(CommandKind.REFINEMENT, (run_id, "finish", None))

    def undo_refinement_pass(self, run_id: int) -> None:
        """Refinement run ``run_id`` goes back to its path before the last completed pass."""
        self._commands.put(CommandKind.REFINEMENT, (run_id, "undo", None))

    def set_refinement_mode(self, run_id: int, mode: RefineMode) -> None:
        """Refinement run ``run_id`` learns the path, the speed, or nothing (inspection) from now on."""
        self._commands.put(CommandKind.REFINEMENT, (run_id, "mode", RefineMode(mode)))

    @property
    def refinement(self) -> RefinementSnapshot | None:
        """The running refinement's state (updated at 50 Hz), or the last one's; None before any."""
        with self._lock:
            return self._refinement

    def guide(self, intent: ScriptedPerson) -> None:
        """The simulated person takes the tool and pushes it as ``intent`` wants (a scripted refinement)."""
        self._require_capability(Capability.SIMULATED_OPERATOR, "this robot has no simulated hand")
        if not isinstance(intent, ScriptedPerson):
            raise InputError("the simulated person needs a script (a ScriptedPerson: CorrectiveIntent, SteadyPush)")
        self._commands.put(CommandKind.GUIDE, intent, moves=True)

    def execute_compliant(self, certified: CertifiedPlan, speed: float = 1.0,
                          hybrid: HybridSettings | SoftAxisSettings | None = None) -> int:
        """`execute`, for a plan that must be held compliantly: refuses one that was checked as a stiff motion.

        A plan that presses (it has a contact force) runs with the hybrid force controller (``hybrid`` a
        `HybridSettings`, or None for its defaults), or on a soft tool axis without a force loop (a
        `SoftAxisSettings`).
        """
        if isinstance(certified, CertifiedPlan) and certified.kind is not RunKind.COMPLIANT:
            raise ValidationFailed("this plan was checked as a stiff motion; check it with compliance limits")
        return self._run_from_here(self._admit_pressing(certified, speed, hybrid), certified.epoch)

    def _admit_pressing(self, certified: CertifiedPlan, speed: float,
                        hybrid: HybridSettings | SoftAxisSettings | None) -> _QueuedRun:
        """`_admit`, with how the plan presses (``hybrid``; None: the default force control, or no pressing at all)."""
        if hybrid is not None and not isinstance(hybrid, (HybridSettings, SoftAxisSettings)):
            raise InputError("how a plan presses is set by a HybridSettings (force control) or a SoftAxisSettings "
                             f"(a soft axis), not a {type(hybrid).__name__}")
        queued = self._admit(certified, speed, force_axis=not isinstance(hybrid, SoftAxisSettings))
        if hybrid is not None and queued.plan.force is None:
            raise InputError("settings for pressing are for a plan that presses (with a contact force); this one has none")
        return dataclasses.replace(queued, hybrid=hybrid)

    # ================================================================ waiting
    def wait_for_run(self, run_id: int, timeout_s: float, heartbeat: bool = True) -> RunResult:
        """Block until run ``run_id`` has ended (beating the heart meanwhile); its result. Raises on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._news:
            while run_id not in self._results:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise RobotConnectionError(f"motion {run_id} did not end within {timeout_s:g} s "
                                               f"(the engine is {self._status.state.value})")
                if heartbeat:
                    self.heartbeat()
                self._news.wait(min(left, 0.05))
            return self._results[run_id]

    def wait_for_event(self, predicate: Callable[[EngineEvent], bool], timeout_s: float, since: int = 0,
                       heartbeat: bool = True) -> EngineEvent:
        """Block until an event numbered after ``since`` (an `event_count`) satisfies ``predicate``."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self._news:
                fresh = [(number, event) for number, event in self._events if number > since]
            for number, event in fresh:  # the caller's predicate runs outside the engine's lock
                since = number
                if predicate(event):
                    return event
            left = deadline - time.monotonic()
            if left <= 0:
                raise RobotConnectionError(f"the engine did not report the expected event within {timeout_s:g} s "
                                           f"(it is {self.status.state.value})")
            if heartbeat:
                self.heartbeat()
            with self._news:
                if self._event_count <= since:
                    self._news.wait(min(left, 0.05))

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

    # ============================================================ API helpers
    def _require_gate(self) -> Gate:
        if self._gate is None:
            raise RobotConnectionError("not connected: connect before checking a plan")
        return self._gate

    def _require_capability(self, capability: Capability, why: str) -> None:
        if capability not in self.info.capabilities:
            raise EngineRefused(f"{why}; {self.info.robot} here offers "
                                f"{', '.join(sorted(c.value for c in self.info.capabilities)) or 'none'}")

    def _require_mode(self, mode: ControlMode) -> None:
        if mode not in self.info.control_modes:
            why = self.info.reason_without(mode)
            raise EngineRefused(f"this robot does not accept {mode.value} motions{f' ({why})' if why else ''}; it "
                                f"accepts {', '.join(sorted(m.value for m in self.info.control_modes))}")

    def _require_state(self) -> RobotState:
        with self._lock:
            latest = self._latest
        if self._backend is None or latest is None:
            raise RobotConnectionError("not connected")
        return latest

    def _admit(self, certified: CertifiedPlan, speed: float, force_axis: bool = True) -> _QueuedRun:
        """The queued form of a certified plan (run id 0, to be set): the gate's verified private copies.

        A plan that presses needs a force on the tool to watch, and (``force_axis``: unless it runs on a soft axis) a
        force-controlled axis."""
        if not (isinstance(speed, (int, float)) and np.isfinite(speed) and 0.01 <= speed <= 1.0):
            raise InputError(f"the speed scale must be in [0.01, 1], got {speed}")
        status = self.status
        if status.state is EngineState.FAULT:
            raise ValidationFailed(f"the robot is in a fault ({'; '.join(status.faults) or status.message}); "
                                   "acknowledge it before running anything")
        gate = self._require_gate()
        plan, limits = gate.admit(certified, self._commands.epoch)
        if certified.kind in ESCAPING_KINDS:  # checked with the escape rule: only ever run as the move it was
            raise ValidationFailed("this certificate is for a jog or an approach, not a plan; check the plan itself")
        tcp_path = None
        if limits is not None:
            self._require_mode(ControlMode.CARTESIAN_IMPEDANCE)
            if plan.force is not None:  # a motion that presses needs a force to control (or watch) on its tool
                if force_axis:
                    self._require_mode(ControlMode.FORCE_AXIS)
                if self.info.wrench_source is WrenchSource.NONE:
                    raise EngineRefused(f"this motion presses on its surface, but the {self.info.robot} here measures "
                                        "no force on its tool (no force/torque sensor); run it on a robot that does")
            scene = self._scene
            # Once, here, not in the control loop; quaternions made continuous so that neighbours blend.
            tcp_path = matrices_to_poses(tcp_poses(self._model, plan.positions, scene.flange_T_tcp, scene.world_T_base))
            tcp_path[:, 3:] = continuous(tcp_path[:, 3:])
            tcp_path.setflags(write=False)
        return _QueuedRun(0, certified.kind, plan, float(speed), limits, tcp_path, gate)

    def _check_start(self, plan: JointPlan) -> None:
        away = self._away_from_start(plan, self._require_state().q)
        if away is not None:
            raise ValidationFailed(f"{away}; move to the start first")

    def _away_from_start(self, plan: JointPlan, q: np.ndarray) -> str | None:
        """Why the robot at ``q`` cannot start ``plan``, or None when it stands at the start."""
        offset = np.abs(plan.positions[0] - q)
        if np.max(offset) <= START_TOLERANCE:
            return None
        joint = self._model.joint_names[int(np.argmax(offset))]
        return (f"the robot is not at the plan's start ({joint} is {np.max(offset):.3f} rad away, "
                f"tolerance {START_TOLERANCE} rad)")

    def _checked_move(self, q_to: np.ndarray, speed: float, epoch: int, what: str, kind: RunKind, gate: Gate) -> JointPlan:
        if not (isinstance(speed, (int, float)) and MIN_MOVE_SPEED <= speed <= APPROACH_SPEED):
            raise InputError(f"a move to {what} runs at {MIN_MOVE_SPEED:g} to {APPROACH_SPEED:g} of the velocity limits "
                             f"(slow, as the safety rules require), got {speed}")
        move = point_to_point(self._model, self._require_state().q, q_to, speed, limit=gate.validator.options.speed_limit)
        return self._certified_move(move, epoch, f"the move to {what}", kind, gate)

    def _certified_move(self, move: JointPlan, epoch: int, what: str, kind: RunKind, gate: Gate) -> JointPlan:
        """The engine's copy of ``move`` once ``gate`` has certified it; raises `ValidationFailed` saying why not."""
        verdict = gate.check(move, epoch, kind)
        if not verdict.ok:
            raise ValidationFailed(f"{what} is not safe: {verdict.report.first_violation.message}")
        return gate.admit(verdict.certified, epoch)[0]

    def _queue_runs(self, runs: list[_QueuedRun], epoch: int) -> None:
        self.heartbeat()  # the client is alive now, however long the checks took
        self._commands.put(CommandKind.RUN, runs, moves=True, epoch=epoch)

    # ============================================================ publishing
    def _publish(self, **changes) -> None:
        with self._lock:
            previous = self._status
            self._status = EngineStatus(**{**{f: getattr(previous, f) for f in EngineStatus.__slots__}, **changes})
            status = self._status
        if self._listener is not None and (previous.state != status.state or "message" in changes
                                           or previous.recording != status.recording):
            self._listener.engine_status(status)

    def _event(self, kind: EventKind, detail: str = "", **extra) -> None:
        event = EngineEvent(kind, detail, **extra)
        with self._news:
            self._event_count += 1
            self._events.append((self._event_count, event))
            if event.result is not None:
                self._results[event.result.run_id] = event.result
                while len(self._results) > RESULTS_KEPT:
                    self._results.popitem(last=False)
            self._news.notify_all()
        if self._listener is not None:
            self._listener.engine_event(event)

    # ========================================================== the thread
    def _run(self, settings: ConnectionSettings, listener: ConnectionListener, previous: threading.Thread | None,
             cancel: threading.Event, running: threading.Event) -> None:
        if previous is not None:
            listener.connection_progress("Waiting for the cancelled attempt to end…")
            previous.join()
        self._go(Action.CONNECT, robot=settings.robot, message="connecting")
        backend = None
        try:
            listener.connection_progress(f"Starting {settings.backend} for {settings.robot}…")
            self._identity = _session_identity(settings)
            self._model = load_robot(settings.robot)
            cell = read_cell_settings(settings.workspace)
            if settings.scene is not None:  # chosen on the connect screen
                _check_scene_choice(settings, cell, self._identity)
                self._scene = load_scene(settings.scene)
            else:  # the workspace's cell, which the backend builds too
                self._scene = cell_scene(settings.workspace, cell)
                if cell.scene is not None:
                    settings = dataclasses.replace(settings, scene=settings.workspace / "scenes" / cell.scene)
            options = cell_options(cell)
            self._gate = Gate(self._model, self._scene, options)
            self._monitor, self._contact_monitor = _monitors(self._gate)
            if cancel.is_set():
                raise ConnectionCancelled("cancelled")
            backend = self._factory(settings)
            info = backend.connect(settings.timeout_s, cancel)
            if info.joint_names != self._model.joint_names:
                raise RobotConnectionError(f"the robot reports joints {', '.join(info.joint_names)}; the {settings.robot} "
                                           f"model has {', '.join(self._model.joint_names)}")
            first = backend.sync()
            if cancel.is_set() or not running.is_set():
                raise ConnectionCancelled("cancelled")
        except ConnectionCancelled:
            self._disconnect_quietly(backend)
            self._go(Action.CONNECT_FAILED, message="connecting cancelled")
            listener.connection_cancelled()
            return
        except Exception as exc:  # a KinTeachError says what to do; anything else is a defect, still reported
            if not isinstance(exc, KinTeachError):
                log.exception("connecting failed")
            reason = str(exc) if isinstance(exc, KinTeachError) else f"connecting failed: {type(exc).__name__}: {exc}"
            self._disconnect_quietly(backend)
            self._go(Action.CONNECT_FAILED, message=reason)
            listener.connection_failed(reason)
            return
        self._backend, self._info = backend, info
        with self._lock:
            self._latest = first
            self._recent.clear()
            self._recent.append(first)
        self._go(Action.CONNECTED, t=first.t, q=first.q, message="connected",
                 safety=self._gate.safety_sha256)
        label = f"{robot_choice(settings.robot).label} · {backend_choice(settings.backend).label}"
        listener.connection_succeeded(f"Connected to {label}; first robot state received.")
        try:
            self._loop(backend, running)
        except Exception as exc:  # an engine defect must still leave the robot stopped
            log.exception("engine loop failed")
            self.last_error = f"{type(exc).__name__}: {exc}"
            self._fault(f"engine error: {self.last_error}", RunOutcome.FAULT)
        finally:
            try:
                backend.stop()
                backend.disconnect()
            finally:
                self._backend = None
                self._end_run(RunOutcome.DISCONNECTED, "the connection ended while it ran")
                self._void_commands("the connection ended")
                self._close_recording()
                self._report_recordings(wait_s=RECORDING_CLOSE_S)
                self._go(Action.DISCONNECT, message="disconnected")

    @staticmethod
    def _disconnect_quietly(backend: RobotBackend | None) -> None:
        if backend is not None:
            try:
                backend.disconnect()
            except Exception:  # the connection failed already; say so in the log, not again to the user
                log.exception("disconnecting after a failed connect")

    def _go(self, action: Action, **changes) -> None:
        """Take a transition (raises `EngineRefused` if the table has none) and publish the new state."""
        self._publish(state=next_state(self._state, action), **changes)

    def _loop(self, backend: RobotBackend, running: threading.Event) -> None:
        info = backend.info
        self._operator = backend.operator if Capability.SIMULATED_OPERATOR in info.capabilities else None
        self._epoch_seen = self._commands.epoch
        self._tracker: JointTracker | CompliantTracker | None = None
        self._next_runs: collections.deque[_QueuedRun] = collections.deque()
        self._demo_recording = False
        self._demo = False
        self._guiding = False  # the simulated person holds the tool (`guide`)
        self._recorder: Recorder | None = None
        self._closing: list[Recorder] = []
        while running.is_set():
            measured = self._take_in(backend.sync())
            for _ in range(backend.behind):  # late: every cycle is recorded, the newest acted on (a bounded catch-up:
                measured = self._take_in(backend.sync())  # STOP and the rest below are never postponed further)
            if self._closing:
                self._report_recordings()
            epoch = self._commands.epoch
            if epoch != self._epoch_seen:
                self._epoch_seen = epoch
                self._on_stop(backend)
            if self._state is EngineState.STOPPING and float(np.max(np.abs(measured.qd))) < STOPPED_SPEED:
                self._go(Action.AT_REST, message="stopped")
                self._event(EventKind.AT_REST, "the robot is at rest")
            live, void = self._commands.take()
            for command in void:
                self._refuse(command.kind, command.arg, "it was issued before STOP")
            for command in live:
                try:
                    self._apply(backend, command.kind, command.arg, measured)
                except KinTeachError as exc:
                    self._refuse(command.kind, command.arg, str(exc))
            if self._demo and not self._operator.playing:
                self._demo = False
                if self._demo_recording:
                    self._close_recording()
                self._publish(message="demonstration finished")
                self._event(EventKind.DEMO_FINISHED, "the scripted demonstration ended")
            if self._guiding and not self._operator.playing:
                self._guiding = False
                self._event(EventKind.DEMO_FINISHED, "the simulated person let go of the tool")
            if self._tracker is None and self._next_runs and self._state is EngineState.EXECUTING:
                self._start_next(measured)
            if self._tracker is not None:
                self._stream(backend, measured)
            if measured.t - self._status.t > 0.02:
                self._publish(t=measured.t, q=measured.q, recorded=self._recorder.recorded if self._recorder else self._status.recorded)

    def _take_in(self, measured: RobotState) -> RobotState:
        """One measured cycle into the ring, the recording and the fault state."""
        with self._lock:
            self._latest = measured
            self._recent.append(measured)
        if self._recorder is not None:
            self._recorder.add(measured)
            if self._recorder.problem is not None:
                self._close_recording()
        if measured.mode is Mode.FAULT and self._state is not EngineState.FAULT:
            reason = "; ".join(measured.faults) or "the robot reported a fault"
            self._fault(reason, RunOutcome.FAULT, measured.faults)
        return measured

    # --------------------------------------------------------------- STOP
    def _on_stop(self, backend: RobotBackend) -> None:
        backend.stop()
        if self._operator is not None:
            self._operator.stop()
        self._demo = False
        if self._demo_recording:
            self._close_recording()
        self._end_run(RunOutcome.STOPPED, "stopped by STOP")
        if self._state is not EngineState.FAULT:
            self._go(Action.STOP, message="stopping")

    # ----------------------------------------------------------- commands
    def _void_commands(self, why: str) -> None:
        """A new STOP epoch, and every queued command refused: nothing issued before survives."""
        self._commands.stop()
        live, void = self._commands.take()
        for command in live + void:
            self._refuse(command.kind, command.arg, why)

    def _refuse(self, kind: CommandKind, arg, why: str) -> None:
        if kind is CommandKind.RUN:
            for queued in arg:
                self._record_result(queued, RunOutcome.CANCELLED, f"not run: {why}")
        if kind in (CommandKind.RECORD, CommandKind.DEMO):
            sink = arg if kind is CommandKind.RECORD else arg[3]
            if sink is not None:
                self._close_sink(sink)
        self._event(EventKind.REFUSED, f"{kind.value} refused: {why}", command=kind.value)

    def _apply(self, backend: RobotBackend, kind: CommandKind, arg, measured: RobotState) -> None:
        if kind is CommandKind.RESET_FAULT:
            if self._state is not EngineState.FAULT or arg != self._fault_count:
                raise EngineRefused("that fault is no longer the robot's fault (it was cleared, or a new one came); "
                                    "look at the robot and acknowledge what is shown now")
            backend.acknowledge_fault()  # raises while the cause is still there (a door open, a stop too recent)
            self._go(Action.ACKNOWLEDGE, message="fault acknowledged", faults=())
            self._event(EventKind.FAULT_CLEARED, "fault acknowledged")
        elif kind is CommandKind.FREEDRIVE:
            self._go(Action.FREEDRIVE_ON if arg else Action.FREEDRIVE_OFF, message="freedrive on" if arg else "freedrive off")
            backend.set_freedrive(bool(arg))
        elif kind is CommandKind.RECORD:
            if self._recorder is not None:
                raise EngineRefused("a recording is already running; stop it first")
            if self._state in (EngineState.FAULT, EngineState.STOPPING, EngineState.DISCONNECTED):
                raise EngineRefused(f"the robot is {self._state.value}")
            self._open_recording(arg)
        elif kind is CommandKind.STOP_RECORDING:
            self._demo_recording = False
            self._close_recording()
        elif kind is CommandKind.DEMO:
            name, seconds, seed, sink = arg
            if self._recorder is not None and sink is not None:
                raise EngineRefused("a recording is already running; stop it first")
            self._operator.play(name, seconds, seed)  # refuses a demonstration the scene cannot have, before anything moves
            try:
                self._go(Action.FREEDRIVE_ON, message=f"demonstration {name}")
            except Exception:
                self._operator.stop()
                raise
            backend.set_freedrive(True)
            self._demo = True
            if sink is not None:
                self._open_recording(sink)
                self._demo_recording = True
        elif kind is CommandKind.HAND:
            target, stiffness, on_tool = arg
            if target is not None and self._state in (EngineState.FAULT, EngineState.STOPPING):
                raise EngineRefused(f"the robot is {self._state.value}")
            if self._demo:
                raise EngineRefused("a scripted demonstration is moving the hand; wait for its end or press STOP")
            self._operator.hold(target, stiffness, on_tool)
        elif kind is CommandKind.SPEED:
            run_id, speed = arg
            if self._tracker is not None and self._tracker.run_id == run_id:
                self._tracker.set_speed(speed)
            self._next_runs = collections.deque(dataclasses.replace(r, speed=speed) if r.run_id == run_id else r
                                                for r in self._next_runs)
        elif kind is CommandKind.REFINEMENT:
            run_id, action, value = arg
            tracker = self._tracker
            if not isinstance(tracker, RefinementTracker) or tracker.run_id != run_id:
                raise EngineRefused(f"refinement run {run_id} is not running")
            if action == "finish":
                tracker.finish()
            elif action == "undo":
                tracker.undo()
            else:
                tracker.set_mode(value)
            with self._lock:
                self._refinement = tracker.snapshot()
        elif kind is CommandKind.GUIDE:
            if self._state in (EngineState.FAULT, EngineState.STOPPING):
                raise EngineRefused(f"the robot is {self._state.value}")
            if self._demo:
                raise EngineRefused("a scripted demonstration is moving the hand; wait for its end or press STOP")
            self._operator.guide(arg)
            self._guiding = True
        elif kind is CommandKind.RELEASE:
            if self._tracker is not None and self._tracker.run_id == arg:
                if self._tracker.kind is not RunKind.MOVE:
                    raise EngineRefused("only a jog can be released; a plan stops with STOP")
                self._tracker.release()
            for queued in [r for r in self._next_runs if r.run_id == arg]:  # let go before it started: it never does
                if queued.kind is not RunKind.MOVE:
                    raise EngineRefused("only a jog can be released; a plan stops with STOP")
                self._next_runs.remove(queued)
                self._record_result(queued, RunOutcome.RELEASED, "released before it started")
                if self._tracker is None and not self._next_runs:  # between two runs of a sequence: it ends here
                    self._go(Action.RUN_ENDED, message="jog released", run_id=None, run_kind=None)
        elif kind is CommandKind.RESET_CELL:
            if self._state is not EngineState.IDLE or self._recorder is not None:
                busy = "recording" if self._recorder is not None else self._state.value
                raise EngineRefused(f"the cell can be reset only while the robot is idle; it is {busy}")
            backend.reset_cell(arg)
            self._publish(message="the simulated cell was reset")
            self._event(EventKind.AT_REST, "the simulated cell was reset")
        elif kind is CommandKind.CELL:
            if self._state is not EngineState.IDLE or self._recorder is not None:
                busy = "recording" if self._recorder is not None else self._state.value
                raise EngineRefused(f"the cell's settings can change only while the robot is idle; it is {busy}")
            gate, monitor, contact_monitor = arg
            scene = gate.scene
            gap, pair = gate.clearance_at(measured.q)
            if pair is not None and gap < 0:  # the simulation would push the arm out of it, with no plan
                raise EngineRefused(f"the arm stands inside the new scene ({pair[0]} and {pair[1]} {-gap * 1000:.1f} mm "
                                    "inside each other); move or resize it, or move the arm away first")
            backend.set_scene(scene)
            self._scene, self._gate, self._monitor, self._contact_monitor = scene, gate, monitor, contact_monitor
            if self._operator is not None:  # the simulated hand of the rebuilt world
                self._operator = backend.operator
            self._publish(message="new safety settings", safety=gate.safety_sha256)
            self._event(EventKind.CELL_CHANGED, f"checks now run in {scene.name!r} under the new settings")
        elif kind is CommandKind.RUN:
            if any(queued.gate is not self._gate for queued in arg):  # a CELL came first in the same batch
                raise EngineRefused("the cell's safety settings changed after this motion was checked; check it again")
            self._go(Action.RUN, message="executing", progress=0.0, tracking_error=0.0)
            self._next_runs.extend(arg)
            self._start_next(measured)

    def _start_next(self, measured: RobotState) -> None:
        queued = self._next_runs.popleft()
        reason = self._away_from_start(queued.plan, measured.q)
        if reason is not None:
            self._record_result(queued, RunOutcome.NOT_AT_START, reason)
            self._fault(reason, None)
            return
        rate = self._info.rate_hz
        if queued.refine is not None:
            validator = self._monitor
            self._tracker = RefinementTracker(queued.run_id, queued.plan, queued.tcp_path, queued.limits, queued.refine,
                                              rate, validator.clearance_at, validator.options.clearance_m)
        elif queued.kind is RunKind.COMPLIANT and queued.plan.force is not None:
            validator = self._contact_monitor
            pressing = SoftAxisTracker if isinstance(queued.hybrid, SoftAxisSettings) else HybridTracker
            self._tracker = pressing(queued.run_id, queued.plan, queued.tcp_path, queued.limits,
                                     queued.speed, rate, validator.clearance_at, validator.options.clearance_m,
                                     self.limits.settle_timeout, self.limits.hold_timeout,
                                     self._ramp_rate(queued.plan), settings=queued.hybrid)
        elif queued.kind is RunKind.COMPLIANT:
            validator = self._monitor
            self._tracker = CompliantTracker(queued.run_id, queued.plan, queued.tcp_path, queued.limits,
                                             queued.speed, rate, validator.clearance_at, validator.options.clearance_m,
                                             self.limits.settle_timeout, self.limits.hold_timeout,
                                             self._ramp_rate(queued.plan))
        else:
            self._tracker = JointTracker(queued.run_id, queued.kind, queued.plan, queued.speed, rate, self.limits,
                                         self._ramp_rate(queued.plan))
        self._publish(run_id=queued.run_id, run_kind=self._tracker.kind, progress=0.0, tracking_error=0.0, contact=None,
                      message="moving to the start" if queued.kind is RunKind.APPROACH else "executing")
        self._event(EventKind.RUN_STARTED, queued.kind.value, run_id=queued.run_id)

    def _ramp_rate(self, plan: JointPlan) -> SpeedRamp:
        return SpeedRamp(plan, self._gate.validator.options.speed_limit * self._model.acceleration_limits)

    def _stream(self, backend: RobotBackend, measured: RobotState) -> None:
        tracker = self._tracker
        if self.require_heartbeat and time.monotonic() - self._last_heartbeat > HEARTBEAT_TIMEOUT:
            backend.stop()
            self._fault("heartbeat lost: the client stopped answering; motion stopped", RunOutcome.HEARTBEAT_LOST,
                        ("heartbeat lost",))
            return
        target = tracker.step(measured)
        if isinstance(tracker, RefinementTracker) and (target is None or tracker.cycles % SNAPSHOT_EVERY == 0):
            snapshot = tracker.snapshot()
            with self._lock:
                self._refinement = snapshot
        if target is not None:
            backend.command(target)
            if tracker.cycles % 10 == 0:
                contact = tracker.snapshot() if isinstance(tracker, PressingTracker) else None
                self._publish(progress=tracker.progress, tracking_error=tracker.tracking_error, commanded=tracker.commanded,
                              contact=contact)
            return
        backend.stop()
        outcome = tracker.outcome
        self._tracker = None
        ended = outcome in (RunOutcome.COMPLETED, RunOutcome.RELEASED)
        self._finish(tracker, () if ended else (tracker.reason,))
        if outcome is RunOutcome.COMPLETED and self._next_runs:
            return  # the next motion of the sequence starts in the next cycle, from this state
        if ended:
            while self._next_runs:
                self._record_result(self._next_runs.popleft(), RunOutcome.CANCELLED, "not run: the jog was released")
            self._go(Action.RUN_ENDED, progress=1.0 if outcome is RunOutcome.COMPLETED else tracker.progress,
                     message="execution finished" if outcome is RunOutcome.COMPLETED else "jog released",
                     run_id=None, run_kind=None)
        else:
            self._fault(tracker.reason, None)

    def _finish(self, tracker, faults: tuple[str, ...] = ()) -> None:
        result = tracker.result(faults)
        self._event(EventKind.RUN_ENDED, result.reason, run_id=result.run_id, result=result)

    def _end_run(self, outcome: RunOutcome, reason: str, faults: tuple[str, ...] = ()) -> None:
        """End the streaming motion (and cancel the rest of its sequence) with ``outcome``."""
        if getattr(self, "_tracker", None) is not None:
            tracker, self._tracker = self._tracker, None
            tracker.end(outcome, reason, self._latest)
            self._finish(tracker, faults)
        while getattr(self, "_next_runs", None):
            self._record_result(self._next_runs.popleft(), RunOutcome.CANCELLED, f"not run: {reason}")

    def _record_result(self, queued: _QueuedRun, outcome: RunOutcome, reason: str) -> None:
        q = self._latest.q if self._latest is not None else queued.plan.positions[0]
        result = RunResult(queued.run_id, queued.kind, outcome, reason, 0, len(queued.plan.times), 0, 0.0,
                           queued.plan.joint_names, np.array(q, copy=True), np.array(queued.plan.positions[-1], copy=True),
                           0.0, 0.0, 0, ())
        self._event(EventKind.RUN_ENDED, reason, run_id=queued.run_id, result=result)

    def _fault(self, reason: str, outcome: RunOutcome | None, faults: tuple[str, ...] | None = None) -> None:
        """Stop everything and enter FAULT with ``reason`` (the running motion ends with ``outcome``)."""
        faults = faults or (reason,)
        backend = self._backend
        if backend is not None:
            backend.stop()
        if self._operator is not None and (self._demo or self._guiding):
            self._operator.stop()  # a scripted person stops with the robot (a real one would, too)
            self._demo = False
        self._end_run(outcome or RunOutcome.FAULT, reason, faults)
        if self._state is not EngineState.FAULT:
            self._fault_count += 1
            self._go(Action.FAULT, message=reason, faults=faults, fault_id=self._fault_count, run_id=None, run_kind=None)
            self._event(EventKind.FAULT, reason)

    # ----------------------------------------------------------- recorder
    def _open_recording(self, sink: Sink) -> None:
        self._recorder = Recorder(sink, self._info.rate_hz, wait_for_writer=not self._info.paced)
        self._publish(recording=True, recorded=0, message="recording")
        self._event(EventKind.RECORDING_STARTED, "recording")

    def _close_recording(self) -> None:
        """End the recording: the writer finishes on its own thread; RECORDING_ENDED follows when it has."""
        recorder = getattr(self, "_recorder", None)
        if recorder is None:
            return
        self._recorder = None
        self._demo_recording = False
        recorder.finish()
        self._closing.append(recorder)
        self._publish(recording=False, recorded=recorder.recorded, message="finishing the recording")

    def _report_recordings(self, wait_s: float = 0.0) -> None:
        """RECORDING_ENDED for every recording whose writer has finished (waiting up to ``wait_s`` in all)."""
        deadline = time.monotonic() + wait_s
        for recorder in list(getattr(self, "_closing", ())):
            if not recorder.done and wait_s <= 0:
                continue
            self._closing.remove(recorder)
            result = recorder.result(max(0.0, deadline - time.monotonic()))
            if result.ok:
                text = f"recorded {result.samples_written} samples"
            else:
                text = f"recording failed: {result.error}; {result.samples_written} samples were written and kept"
            self._publish(recorded=result.samples_written, message=text)
            self._event(EventKind.RECORDING_ENDED, text, recording=result)

    @staticmethod
    def _close_sink(sink: Sink) -> None:
        try:
            sink.close()
        except Exception:  # a sink never opened may have nothing to close
            log.exception("closing a refused recording")
