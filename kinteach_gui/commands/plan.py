"""``kinteach-cli plan MOTION --out PLAN.csv``: a joint plan from a motion, for a start, goal and τ."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from kinteach_gui.commands.motion_io import primitive_from_motion
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.core.transforms import poses_to_matrices
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.kinematics import IKSolver
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, load_scene
from kinteach_gui.storage.joint_csv import write_plan_csv
from kinteach_gui.storage.motion_file import load_motion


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
    parser.add_argument("--reverse", action="store_true", help="run the motion backwards along the same path (to retract)")
    parser.add_argument("--robot", choices=ROBOT_IDS, help="robot for the Cartesian formulation's IK (default: the motion's)")
    parser.add_argument("--scene", type=Path, help="scene with the tool centre point (Cartesian formulation)")
    return run


def run(args: argparse.Namespace) -> int:
    if args.out.exists():
        raise InputError(f"{args.out} exists; choose a new file name")
    motion = load_motion(args.motion)
    primitive = primitive_from_motion(motion)
    if args.dt is not None and not (args.dt > 0):
        raise InputError(f"--dt must be a positive number of seconds, got {args.dt}")
    if motion.formulation == "cartesian":
        plan = _cartesian(args, motion, primitive)
    else:
        dmp = primitive.forward if motion.formulation == "reversible" else primitive
        dmp.configure(start=args.start, goal=args.goal, tau=args.tau)
        times, values = dmp.open_loop(args.dt if args.dt is not None else dmp.period_)
        plan = JointPlan(times - times[0], values, motion.joint_names)
    if args.reverse:
        plan = JointPlan(plan.times, plan.positions[::-1], plan.joint_names)
    write_plan_csv(plan, args.out)
    print(f"planned {len(plan.times)} samples over {plan.duration:.3f} s{' (reversed)' if args.reverse else ''} -> {args.out}")
    return 0


def _cartesian(args: argparse.Namespace, motion, primitive) -> JointPlan:
    robot_id = args.robot or motion.robot
    if robot_id not in ROBOT_IDS:
        raise InputError(f"a Cartesian motion is planned to joints by IK: give --robot (one of {', '.join(ROBOT_IDS)})")
    primitive.configure(start=args.start, goal=args.goal, tau=args.tau)
    times, poses, _ = primitive.open_loop(args.dt)
    model = load_robot(robot_id)
    scene = load_scene(args.scene) if args.scene else default_scene()
    ik = IKSolver(model, scene.flange_T_tcp, scene.world_T_base)
    first = ik.solve(poses_to_matrices(poses[:1])[0], model.home)
    if not first.success:
        raise InputError(f"the start pose {np.round(poses[0], 4).tolist()} is out of the {robot_id}'s reach")
    q = ik.cartesian_to_joint_path(poses_to_matrices(poses), first.q)
    return JointPlan(times - times[0], q, model.joint_names)
