"""``kinteach-cli refine MOTION.yaml --robot R [--scene S] --operator OPERATOR.yaml --out NEW.yaml [--json]``.

Refines a motion on the simulation with a scripted person (`kinteach_gui.storage.operator_script`):
the motion's own path is checked as a compliant motion, the arm moves to its start (checked),
and the person pushes the tool along it for the passes asked, pulling it toward the path they
want; a speed pass follows when OPERATOR.yaml asks for one. The result is written to NEW.yaml
as the motion's next version (``parent_version`` names the one it came from; it needs its own
check before it runs). Exit 0 when saved, 1 when the path is not safe to hold, 3 when the run
ended early (a breach of the tube, force or speed limits).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from kinteach_gui.backends.corrective_intent import CorrectiveIntent, SpeedRequest
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.commands.sign_in import add_user_argument, signed_in
from kinteach_gui.core.errors import InputError, RobotConnectionError
from kinteach_gui.core.files import check_output_path
from kinteach_gui.core.roles import Permission
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import START_TOLERANCE, Engine
from kinteach_gui.engine.events import EventKind, RefineMode
from kinteach_gui.engine.refinement import REFINE_LIMITS, TUBE_MARGIN_M, RefineSettings
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.storage.motion_file import load_motion, save_motion
from kinteach_gui.storage.operator_script import read_operator_script
from kinteach_gui.motion.refinement import distances_to_path
from kinteach_gui.teaching.refining import held_tcp_path, path_for_refinement, refined_motion, refined_path
from kinteach_gui.teaching.planning import PlanRequest, plan_timed

#: How long a scripted person may take for one pass, at most [s] (a wait is always bounded).
PASS_TIMEOUT_S = 300.0


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("motion", type=Path, metavar="MOTION.yaml")
    parser.add_argument("--robot", required=True, choices=ROBOT_IDS)
    parser.add_argument("--scene", type=Path, help="scene file (default: the built-in cell)")
    parser.add_argument("--operator", required=True, type=Path, metavar="OPERATOR.yaml",
                        help="the scripted person: target_csv (x,y,z [m, world]), stiffness [N/m], max_force [N], "
                             "passes, optional speed {from, to, scale}")
    parser.add_argument("--out", required=True, type=Path, metavar="NEW.yaml", help="the refined motion (a new file)")
    add_user_argument(parser)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object: the passes and, after each, the distances from the wanted path")
    return run


def run(args: argparse.Namespace) -> int:
    identity = signed_in(args, Permission.LEARN)
    motion = load_motion(args.motion)
    script = read_operator_script(args.operator)
    check_output_path(args.out, "refined motion")
    if args.out.exists():
        raise InputError(f"{args.out} exists; the refined motion is written to a new file")
    if script.max_force >= REFINE_LIMITS.max_force_n:
        raise InputError(f"the person's max_force {script.max_force:g} N must stay below the refinement's force limit "
                         f"{REFINE_LIMITS.max_force_n:g} N (a larger push ends the run)")
    settings = ConnectionSettings(args.robot, "sim", workspace=Path.cwd(), scene=args.scene, identity=identity).validated()
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    engine.connect(settings)
    try:
        model, scene = engine.model, engine.scene
        plan = path_for_refinement(motion, model, scene)
        verdict = engine.validate(plan, limits=REFINE_LIMITS)
        if not verdict.ok:
            message = verdict.report.first_violation.message
            _report(args, {"refined": False, "reason": f"the path is not safe to hold compliantly: {message}"},
                    f"NOT REFINED: the path is not safe to hold compliantly: {message}")
            return 1
        certified = verdict.certified
        speed = None if script.speed is None else _on_the_path(script.speed, plan, model, scene)
        if np.max(np.abs(engine.status.q - certified.start)) > START_TOLERANCE:
            ticket = engine.move_and_refine(certified, RefineSettings())  # a checked approach, then the refinement
            approach = engine.wait_for_run(ticket.approach_id, 120, heartbeat=False)
            if not approach.completed:
                raise RobotConnectionError(f"the move to the path's start did not complete: {approach.reason}")
            run_id = ticket.plan_id
        else:
            run_id = engine.refine(certified, RefineSettings())
        _guide(engine, CorrectiveIntent(script.target, script.stiffness, script.max_force, script.passes),
               script.passes, run_id)
        if speed is not None:
            engine.set_refinement_mode(run_id, RefineMode.SPEED)
            direction = 1 if script.passes % 2 == 0 else -1
            _guide(engine, CorrectiveIntent(script.target, script.stiffness, script.max_force, 1, speed=speed,
                                            direction=direction), 1, run_id)
        engine.finish_refinement(run_id)
        result = engine.wait_for_run(run_id, 30, heartbeat=False)
    finally:
        engine.shutdown()
    snapshot = result.refinement
    limit = REFINE_LIMITS.tube_m - TUBE_MARGIN_M
    passes = []
    for index, weights in enumerate(snapshot.history):
        distance = distances_to_path(script.target, refined_path(plan, weights, model, scene, limit).poses[:, :3])
        passes.append({"pass": index, "rms_m": float(np.sqrt(np.mean(distance**2))), "max_m": float(distance.max())})
    if not result.completed:
        _report(args, {"refined": False, "reason": result.reason, "passes": passes}, f"NOT REFINED: {result.reason}")
        return 3
    path = refined_path(plan, snapshot.weights, model, scene, limit)
    speed_samples = snapshot.speed_samples if speed is not None else None
    new = refined_motion(motion, path, model, speed_samples, snapshot.passes)
    save_motion(new, args.out, exclusive=True)
    planned = held_tcp_path(plan_timed(new, PlanRequest(), model, scene).plan, model, scene)[:, :3]
    distance = distances_to_path(script.target, planned)
    document = {"refined": True, "out": str(args.out), "parent_version": motion.version, "passes": passes,
                "planned": {"rms_m": float(np.sqrt(np.mean(distance**2))), "max_m": float(distance.max())},
                "largest_change_m": float(path.change.max()), "notes": new.notes}
    text = [f"pass {p['pass']}: {p['rms_m'] * 1000:.2f} mm RMS, {p['max_m'] * 1000:.2f} mm max from the wanted path"
            for p in passes]
    text.append(f"saved {args.out}: its plan is {document['planned']['rms_m'] * 1000:.2f} mm RMS, "
                f"{document['planned']['max_m'] * 1000:.2f} mm max from the wanted path ({new.notes})")
    _report(args, document, "\n".join(text))
    return 0


def _on_the_path(speed: tuple[float, float, float], plan, model, scene) -> SpeedRequest:
    """The speed segment, given in phase fractions of the motion, as fractions of its path's length (what a
    person pushing along it can tell)."""
    tcp = held_tcp_path(plan, model, scene)[:, :3]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tcp, axis=0), axis=1))])
    u = (plan.times - plan.times[0]) / (plan.times[-1] - plan.times[0])
    start, end = (float(np.interp(f, u, arc)) / arc[-1] for f in speed[:2])
    return SpeedRequest(start, end, speed[2])


def _guide(engine: Engine, intent: CorrectiveIntent, passes: int, run_id: int) -> None:
    """The person's passes, until they let go or the run ends early (its result then says why)."""
    since = engine.event_count
    engine.guide(intent)
    engine.wait_for_event(lambda e: e.kind is EventKind.DEMO_FINISHED or
                          (e.kind is EventKind.RUN_ENDED and e.run_id == run_id),
                          PASS_TIMEOUT_S * passes, since=since, heartbeat=False)


def _report(args: argparse.Namespace, document: dict, text: str) -> None:
    print(json.dumps(document, indent=2) if args.json else text, flush=True)
