"""``kinteach-cli execute PLAN.csv --robot R [--backend sim] [--json] [--record OUT] [--pressing force|soft-axis]``:
check a plan, then run it.

The plan goes through the engine's gate as in the app: brought into the robot's joint order,
validated and certified; what runs is exactly what was certified. When the robot is not at
the plan's start, a slow approach is planned, certified and run first. The command waits on
the runs' typed results, never on status text. Exit 0 when the plan completed, 1 when it is
not safe, 3 when the robot did not complete it (stopped, faulted, could not follow). A plan that presses (with a
``force_z`` column) runs compliantly, its force controlled (``--pressing force``) or left to a soft tool axis
(``--pressing soft-axis``, ``--soft-stiffness``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from kinteach_gui.backends.catalog import BACKEND_IDS, backend_choice
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.commands.sign_in import add_user_argument, signed_in
from kinteach_gui.core.errors import InputError, RobotConnectionError
from kinteach_gui.core.files import check_output_path
from kinteach_gui.core.roles import AccessDenied, Permission
from kinteach_gui.engine.cell import cell_scene
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import START_TOLERANCE, Engine
from kinteach_gui.engine.events import RunResult
from kinteach_gui.engine.gate import PRESSING_LIMITS
from kinteach_gui.engine.hybrid import MIN_SOFT_STIFFNESS, SoftAxisSettings
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.scene import load_scene
from kinteach_gui.storage.approvals import unapproved_plan
from kinteach_gui.storage.cell_settings import read_cell_settings
from kinteach_gui.storage.joint_csv import read_plan_csv
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter


PRESSING_CHOICES = ("force", "soft-axis")
#: [s] A run whose progress stands still this long is given up (a held arm ends its run sooner by itself).
IDLE_LIMIT_S = 120.0


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("plan", type=Path, metavar="PLAN.csv")
    parser.add_argument("--robot", required=True, choices=ROBOT_IDS)
    parser.add_argument("--backend", choices=BACKEND_IDS, default="sim", help="default: sim (unpaced simulation)")
    parser.add_argument("--host", default="", help="robot address for real-robot backends")
    parser.add_argument("--scene", type=Path, help="scene file (default: the workspace's cell, else the built-in one)")
    parser.add_argument("--workspace", type=Path, default=None, metavar="DIR",
                        help="the workspace whose cell settings (safety.yaml: scene, clearance, joint margin, speed "
                             "limit) the plan is checked under; default: the current folder")
    parser.add_argument("--speed", type=float, default=0.5, metavar="F",
                        help="speed scale in [0.01, 1] (default 0.5: a new motion runs slowly first)")
    parser.add_argument("--record", type=Path, metavar="OUT", help="record the run (approach included) into a new bag folder")
    parser.add_argument("--pressing", choices=PRESSING_CHOICES, default="force",
                        help="how a plan that presses (a force_z column) holds its contact: force (a force loop on the "
                             "tool axis, default) or soft-axis (a soft spring along the tool axis, no force loop: a "
                             "surface higher or lower than taught changes the force by the spring's stiffness)")
    parser.add_argument("--soft-stiffness", type=float, default=SoftAxisSettings().stiffness[2], metavar="N/M",
                        help=f"with --pressing soft-axis: the tool axis's stiffness [N/m] (default "
                             f"{SoftAxisSettings().stiffness[2]:g}; {MIN_SOFT_STIFFNESS:g} to 10000)")
    add_user_argument(parser)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object: completed, reason, samples executed, duration_s, "
                             "final_joint_positions, tracking errors, faults")
    return run


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.speed) and 0.01 <= args.speed <= 1.0):
        raise InputError(f"--speed must be in [0.01, 1], got {args.speed}")
    pressing = None
    if args.pressing == "soft-axis":
        if not (math.isfinite(args.soft_stiffness) and MIN_SOFT_STIFFNESS <= args.soft_stiffness <= 1e4):
            raise InputError(f"--soft-stiffness must be in [{MIN_SOFT_STIFFNESS:g}, 10000] N/m, got {args.soft_stiffness}")
        stiffness = list(SoftAxisSettings().stiffness)
        stiffness[2] = args.soft_stiffness
        pressing = SoftAxisSettings(stiffness=tuple(stiffness))
    if backend_choice(args.backend).needs_host and not args.host.strip():
        raise InputError(f"--host is required with --backend {args.backend}: the robot's address, e.g. 192.168.1.10")
    identity = signed_in(args, Permission.RUN, simulation=not backend_choice(args.backend).needs_host)
    if not identity.may(Permission.RUN_UNAPPROVED) and (why := unapproved_plan(args.plan)) is not None:
        raise AccessDenied(f"an operator runs plans of approved motion versions only: {why}; {identity.describe()}")
    plan = read_plan_csv(args.plan)
    if pressing is not None and plan.force is None:
        raise InputError(f"--pressing soft-axis is for a plan that presses (with a force_z column); {args.plan} has none")
    workspace = Path.cwd() if args.workspace is None else args.workspace
    if not workspace.is_dir():
        raise InputError(f"--workspace {workspace} is not a folder; expected a KinTeach workspace")
    settings = ConnectionSettings(args.robot, args.backend, args.host, workspace=workspace, scene=args.scene,
                                  identity=identity).validated()
    # Bad input is said before anything connects: a bad scene, damaged cell settings.
    cell = read_cell_settings(settings.workspace)
    if settings.scene is not None:
        load_scene(settings.scene)
    else:
        cell_scene(settings.workspace, cell)
    writer = recording = None
    engine = Engine(lambda s: create_backend(s, realtime=False))
    try:
        engine.connect(settings)
    except RobotConnectionError as exc:
        if args.json:
            _report(args, _failure("connection_failed", str(exc)), "")
            return 3
        raise
    try:
        presses = plan.force is not None  # run by the hybrid force controller, checked as a compliant motion
        verdict = engine.validate(plan, limits=PRESSING_LIMITS if presses else None)
        if not verdict.ok:
            message = verdict.report.first_violation.message
            _report(args, {**_failure("not_safe", message, len(plan.times)), "check": verdict.report.to_dict()},
                    f"NOT EXECUTED: {message}")
            return 1
        since = engine.event_count
        if args.record is not None:
            check_output_path(args.record, "recording")
            writer = RecordingWriter(args.record, RecordingInfo(args.robot, engine.model.joint_names, engine.rate_hz,
                                                                scene=str(args.scene or "default"),
                                                                notes=f"execution of {args.plan.name}"))
            engine.start_recording(writer)
        certified = verdict.certified
        approach = None
        if np.max(np.abs(engine.status.q - certified.start)) > START_TOLERANCE:
            ticket = engine.move_to_start(certified, speed=args.speed, hybrid=pressing if presses else None)
            if not args.json:
                print(f"moving to the start ({ticket.approach.duration:.1f} s, checked)", flush=True)
            approach = engine.wait_for_run(ticket.approach_id, 60 + 2 * ticket.approach.duration)
            result = _wait_while_moving(engine, ticket.plan_id)
        else:
            run = (engine.execute_compliant(certified, speed=args.speed, hybrid=pressing) if presses
                   else engine.execute(certified, speed=args.speed))
            result = _wait_while_moving(engine, run)
        if writer is not None:  # the recording may have ended already (a failed disk): wait for its end since it began
            engine.stop_recording()
            recording = engine.wait_for_event(lambda e: e.recording is not None, 60, since=since).recording
    finally:
        engine.shutdown()
    document = {**result.to_dict(), "approach": approach.to_dict() if approach is not None else None,
                "recording": None if writer is None else {"path": str(args.record), "samples": recording.samples_written if recording else 0,
                                                         "error": recording.error if recording else "no result"}}
    _report(args, document, _describe(result, plan.duration, args.speed, approach))
    if writer is not None and (recording is None or not recording.ok) and not args.json:
        print(f"recording: {recording.error if recording else 'no result'}")
    if not result.completed:
        if args.json:
            return 3
        raise RobotConnectionError(f"the plan did not complete: {result.reason}")
    return 0


def _failure(outcome: str, reason: str, samples_total: int | None = None) -> dict:
    """The ``--json`` object of a plan that never ran: every key, empty where there is nothing to say."""
    return {"completed": False, "outcome": outcome, "reason": reason, "kind": "plan", "samples_executed": 0,
            "samples_total": samples_total, "cycles": 0, "duration_s": 0.0, "final_joint_positions": None,
            "goal_joint_positions": None, "max_tracking_error_rad": None, "rms_tracking_error_rad": None,
            "stalled_cycles": 0, "faults": [], "approach": None, "recording": None}


def _report(args: argparse.Namespace, document: dict, text: str) -> None:
    print(json.dumps(document, indent=2) if args.json else text, flush=True)


def _wait_while_moving(engine: Engine, run_id: int) -> RunResult:
    """The run's result. A run that goes on making progress is waited for however long it takes (on a loaded
    machine the engine may step on a fraction of a real robot's cycles, and the plan's time with it); one whose
    progress stands still for `IDLE_LIMIT_S` is given up: the engine is then shut down, which stops the robot."""
    seen, since = -1.0, time.monotonic()
    while True:
        try:
            return engine.wait_for_run(run_id, 1.0)
        except RobotConnectionError:
            progress = engine.status.progress
            if progress != seen:
                seen, since = progress, time.monotonic()
            elif time.monotonic() - since > IDLE_LIMIT_S:
                raise RobotConnectionError(f"motion {run_id} made no progress for {IDLE_LIMIT_S:g} s (at "
                                           f"{progress * 100:.0f} %, the engine {engine.status.state.value}); "
                                           "it was stopped") from None


def _describe(result: RunResult, duration: float, speed: float, approach: RunResult | None) -> str:
    lines = []
    if approach is not None:
        lines.append(f"approach: {approach.outcome.value}, {approach.duration_s:.2f} s")
    lines.append(f"{result.outcome.value}: {result.samples_executed} of {result.samples_total} samples "
                 f"({duration:.3f} s at speed {speed:g}) in {result.duration_s:.3f} s; tracking error "
                 f"{result.describe_tracking()}")
    offsets = np.abs(result.final_q - result.goal_q)
    lines.append(f"final joints: largest offset from the goal {offsets.max() * 1000:.2f} mrad "
                 f"({result.joint_names[int(np.argmax(offsets))]})")
    if not result.completed:
        lines.append(f"reason: {result.reason}")
    return "\n".join(lines)
