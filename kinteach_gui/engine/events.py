"""What the engine tells its listeners: typed events, run and recording results, the status snapshot.

Control flow waits on these types (an `EventKind`, a `RunOutcome`, a state), never on the
human-readable ``message`` or ``detail`` text, which is for people only.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from kinteach_gui.engine.states import EngineState


class EventKind(str, enum.Enum):
    RUN_STARTED = "run_started"  # a motion began streaming (``run_id``, ``result`` None)
    RUN_ENDED = "run_ended"  # a motion ended, completed or not (``result``)
    RECORDING_STARTED = "recording_started"
    RECORDING_ENDED = "recording_ended"  # ``recording``: saved, or failed with what was kept
    DEMO_FINISHED = "demo_finished"  # a scripted demonstration reached its end, or the scripted person let go
    FAULT = "fault"
    FAULT_CLEARED = "fault_cleared"
    AT_REST = "at_rest"  # after STOP, the arm has come to rest
    REFUSED = "refused"  # a command was not carried out (``detail`` says why)
    CELL_CHANGED = "cell_changed"  # the gate checks under new safety settings (`EngineStatus.safety`)


class RunKind(str, enum.Enum):
    PLAN = "plan"  # a certified plan
    APPROACH = "approach"  # the checked slow move to a plan's start
    MOVE = "move"  # a checked slow move to a joint target (jog, home)
    COMPLIANT = "compliant"  # a certified path held by Cartesian impedance within its tube
    REFINE = "refine"  # a certified path held compliantly while a person pushes it along and corrects it


class RefineMode(str, enum.Enum):
    INSPECT = "inspect"  # feel the path; nothing is learned
    PATH = "path"  # pushes across the path change it
    SPEED = "speed"  # the speed along the path is taught; the path stays


class RunOutcome(str, enum.Enum):
    COMPLETED = "completed"
    RELEASED = "released"  # a jog whose button was let go: halted on its path (not a fault)
    STOPPED = "stopped"  # STOP
    FOLLOWING_ERROR = "following_error"  # the arm could not follow its reference
    HELD_TOO_LONG = "held_too_long"  # the arm was held longer than allowed
    NOT_SETTLED = "not_settled"  # the arm did not reach the goal after the plan's end
    TUBE = "tube"  # a compliant motion left its tube, or exceeded its force or speed limit
    FAULT = "fault"  # the robot faulted
    HEARTBEAT_LOST = "heartbeat_lost"
    NOT_AT_START = "not_at_start"  # the plan after an approach found the arm elsewhere
    DISCONNECTED = "disconnected"  # the connection ended while it ran
    CANCELLED = "cancelled"  # never started (a STOP came first, or the session ended)


@dataclass(frozen=True, eq=False)
class RefinementSnapshot:
    """What a refinement run has done so far (copies: safe to keep and to read from any thread).

    Attributes
    ----------
    run_id : int
    mode : RefineMode
    progress : float
        u in [0, 1] along the path.
    nu : float
        The speed factor the push gives now.
    passes : int
        Passes completed (each end reached counts one).
    weights : (3, n_bases) array [m]
        The path correction's weights (`RecursiveRefiner.weights_`).
    history : tuple of arrays
        The weights at the start and after each completed pass (for undo; the last `UNDO_PASSES`), read-only.
    speed_samples : (M, 2) array
        (u, ν) of the speed pass.
    displacement : float [m]
        The last measured displacement across the path.
    segments : tuple of (from, to)
        Inspection: the progress intervals where the fixture was pushed through and the path modified.
    modifying : bool
        Inspection: a modification is under way (the last segment is still open).
    penetrated_at : float or None [s]
        Robot time of the last push through the fixture.
    """

    run_id: int
    mode: RefineMode
    progress: float
    nu: float
    passes: int
    weights: np.ndarray
    history: tuple[np.ndarray, ...]
    speed_samples: np.ndarray
    displacement: float
    segments: tuple[tuple[float, float], ...] = ()
    modifying: bool = False
    penetrated_at: float | None = None


@dataclass(frozen=True, slots=True)
class RunResult:
    """How one motion went.

    Attributes
    ----------
    run_id : int
    kind : RunKind
    outcome : RunOutcome
    reason : str
        In words, for people.
    samples_executed : int
        Plan samples whose time the run has passed (all of them when completed).
    samples_total : int
    cycles : int
        Control cycles streamed.
    duration_s : float
        From the first streamed cycle to the end [s].
    joint_names : tuple of str
    final_q : (n_joints,) array [rad]
    goal_q : (n_joints,) array [rad], the plan's last sample
    max_tracking_error, rms_tracking_error : float [rad; m for a compliant motion]
        Over every joint (every axis of the TCP position) and cycle.
    stalled_cycles : int
        Cycles in which the plan's time (nearly) stood still: the arm was held.
    faults : tuple of str
    """

    run_id: int
    kind: RunKind
    outcome: RunOutcome
    reason: str
    samples_executed: int
    samples_total: int
    cycles: int
    duration_s: float
    joint_names: tuple[str, ...]
    final_q: np.ndarray
    goal_q: np.ndarray
    max_tracking_error: float
    rms_tracking_error: float
    stalled_cycles: int
    faults: tuple[str, ...] = ()
    refinement: RefinementSnapshot | None = None  # what a refinement run learned (`RunKind.REFINE`)

    @property
    def completed(self) -> bool:
        return self.outcome is RunOutcome.COMPLETED

    @property
    def tracking_unit(self) -> str:
        """The tracking error's unit: "m" (the TCP's position) for a motion held compliantly, else "rad" (the joints)."""
        return "m" if self.kind in (RunKind.COMPLIANT, RunKind.REFINE) else "rad"

    def describe_tracking(self) -> str:
        """The tracking error in words: ``max 0.24 mrad, RMS 0.06 mrad`` (or mm for a motion held compliantly)."""
        unit = "mm" if self.tracking_unit == "m" else "mrad"
        return (f"max {self.max_tracking_error * 1000:.2f} {unit}, RMS {self.rms_tracking_error * 1000:.2f} {unit}"
                + (" (the TCP's distance from its path)" if unit == "mm" else ""))

    def to_dict(self) -> dict:
        """The ``kinteach-cli execute --json`` object (its tracking errors named by their unit, `tracking_unit`)."""
        unit = self.tracking_unit
        return {
            "completed": self.completed, "outcome": self.outcome.value, "reason": self.reason, "kind": self.kind.value,
            "samples_executed": self.samples_executed, "samples_total": self.samples_total, "cycles": self.cycles,
            "duration_s": round(self.duration_s, 6),
            "final_joint_positions": {n: round(float(v), 6) for n, v in zip(self.joint_names, self.final_q, strict=True)},
            "goal_joint_positions": {n: round(float(v), 6) for n, v in zip(self.joint_names, self.goal_q, strict=True)},
            f"max_tracking_error_{unit}": round(self.max_tracking_error, 6),
            f"rms_tracking_error_{unit}": round(self.rms_tracking_error, 6),
            "stalled_cycles": self.stalled_cycles, "faults": list(self.faults),
        }


@dataclass(frozen=True, slots=True)
class RecordingResult:
    """How a recording ended: ``error`` is None when everything was written."""

    samples_recorded: int  # cycles handed to the recorder
    samples_written: int  # cycles the sink took without error
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True, slots=True)
class EngineEvent:
    """``command`` names the command a REFUSED event is about (a `CommandKind` value)."""

    kind: EventKind
    detail: str = ""
    run_id: int | None = None
    result: RunResult | None = None
    recording: RecordingResult | None = None
    command: str | None = None


class ContactMode(str, enum.Enum):
    """What a motion that presses does along its tool axis (`engine.hybrid`)."""

    AIR = "air"  # impedance around the path: no force wanted
    APPROACH = "approach"  # force wanted, no contact: moving along the tool axis to find the surface
    CONTACT = "contact"  # pressing with the force wanted (force control)


@dataclass(frozen=True, slots=True)
class ContactSnapshot:
    """A pressing motion's force along its tool axis this cycle [N, pressing positive]."""

    mode: ContactMode
    wanted: float  # the plan's
    commanded: float  # what the controller asks of the robot
    measured: float  # low-passed


@dataclass(frozen=True, slots=True)
class EngineStatus:
    """A snapshot for screens: never changes after it is published."""

    state: EngineState
    robot: str | None = None
    t: float = 0.0
    q: np.ndarray | None = None
    progress: float = 0.0  # plan time done / plan duration, while executing
    tracking_error: float = 0.0  # max |q_ref - q| [rad] (TCP position error [m] of a compliant motion), while executing
    commanded: np.ndarray | None = None  # (n_joints,) [rad] the reference sent last, while executing
    run_id: int | None = None  # the motion running, while executing
    run_kind: RunKind | None = None
    recording: bool = False
    recorded: int = 0  # samples recorded so far
    message: str = ""  # for people
    faults: tuple[str, ...] = ()
    fault_id: int = 0  # which fault `faults` describe (counts up); an acknowledge names the one it saw
    safety: str = ""  # sha256 of the safety settings the gate checks under (`validation.safety_digest`)
    contact: ContactSnapshot | None = None  # a motion that presses, while it runs


class EngineListener(Protocol):
    """Receives the engine's news, from the engine thread; must not block."""

    def engine_status(self, status: EngineStatus) -> None: ...

    def engine_event(self, event: EngineEvent) -> None: ...
