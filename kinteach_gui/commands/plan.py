"""``kinteach-cli plan MOTION --out PLAN.csv``: a joint plan from a motion, for a start, goal and τ."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from kinteach_gui.commands.sign_in import add_user_argument, signed_in
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import check_output_path
from kinteach_gui.core.roles import AccessDenied, Permission
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, load_scene
from kinteach_gui.storage.approvals import approval, record_plan_origin
from kinteach_gui.storage.joint_csv import write_plan_csv
from kinteach_gui.storage.motion_file import load_motion
from kinteach_gui.teaching.planning import PlanRequest, plan_timed


def _numbers(text: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return values


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("motion", type=Path, metavar="MOTION.yaml")
    parser.add_argument("--out", type=Path, required=True, metavar="PLAN.csv", help="plan file to write (must not exist)")
    parser.add_argument("--start", type=_numbers, metavar="Q,..",
                        help="start joints [rad] (Cartesian: x,y,z,qw,qx,qy,qz); write --start=-1.5,... when the first is negative")
    parser.add_argument("--goal", type=_numbers, metavar="Q,..", help="goal joints [rad] (Cartesian: x,y,z,qw,qx,qy,qz)")
    parser.add_argument("--tau", type=float, metavar="S", help="duration [s] (default: the demonstration's)")
    parser.add_argument("--dt", type=float, metavar="S", help="sample period [s] (default: the demonstration's)")
    parser.add_argument("--reverse", action="store_true",
                        help="run the motion backwards along the same path, from --goal to --start (to retract); "
                             "the reversible formulation uses its backward DMP")
    parser.add_argument("--retrace-from", type=_numbers, metavar="Q,..",
                        help="reversible, with --reverse: where the robot stopped on the path [rad] (default: its end)")
    parser.add_argument("--retrace-progress", type=float, metavar="SHARE",
                        help="with --retrace-from: how far along the forward plan the robot stopped, 0 to 1 (picks the "
                             "right pass where the path passes the same joints twice)")
    parser.add_argument("--robot", choices=ROBOT_IDS, help="robot for the Cartesian formulation's IK (default: the motion's)")
    parser.add_argument("--scene", type=Path, help="scene with the tool centre point (Cartesian formulation)")
    parser.add_argument("--ik-seed", type=_numbers, metavar="Q,..",
                        help="Cartesian: joints [rad] IK starts from (default: the demonstration's first joints)")
    add_user_argument(parser)
    return run


def run(args: argparse.Namespace) -> int:
    identity = signed_in(args)
    check_output_path(args.out, "plan file")
    motion = load_motion(args.motion)
    if not identity.may(Permission.RUN_UNAPPROVED) and approval(args.motion) is None:
        raise AccessDenied(f"{args.motion} is not approved for operators (or changed since); a programmer approves a "
                           f"version on the Motions tab; {identity.describe()}")
    model = scene = None
    if motion.formulation == "cartesian":
        robot_id = args.robot or motion.robot
        if robot_id not in ROBOT_IDS:
            raise InputError(f"{args.motion} is a Cartesian motion without a robot: it is planned to joints by IK; "
                             f"give --robot (one of {', '.join(ROBOT_IDS)})")
        model = load_robot(robot_id)
        scene = load_scene(args.scene) if args.scene else default_scene()
    if args.ik_seed is not None and motion.formulation != "cartesian":
        raise InputError(f"{args.motion} is a {motion.formulation} motion: --ik-seed applies to Cartesian motions only")
    if args.retrace_from is not None and not (motion.formulation == "reversible" and args.reverse):
        raise InputError(f"--retrace-from applies to reversible motions with --reverse; {args.motion} is a "
                         f"{motion.formulation} motion" + ("" if args.reverse else " and --reverse is not given"))
    if args.retrace_progress is not None and args.retrace_from is None:
        raise InputError("--retrace-progress says where along the path the robot at --retrace-from stopped; give both")
    request = PlanRequest(args.start, args.goal, args.tau, args.dt, args.reverse, args.ik_seed, args.retrace_from,
                          retrace_progress=args.retrace_progress)
    try:
        planned = plan_timed(motion, request, model, scene)
    except InputError as exc:
        raise InputError(f"{args.motion}: {exc} (options --start, --goal, --tau, --dt"
                         f"{', --ik-seed' if motion.formulation == 'cartesian' else ''})") from None
    plan = planned.plan
    write_plan_csv(plan, args.out)
    record_plan_origin(args.out, args.motion)  # what it was planned from: an operator's `execute` runs approved ones
    for note in planned.notes:
        print(f"note: {note}")
    print(f"planned {len(plan.times)} samples over {plan.duration:.3f} s{' (reversed)' if args.reverse else ''} -> {args.out}")
    return 0
