"""``kinteach-cli execute PLAN.csv --robot R [--backend sim]``: check a plan, then run it.

The plan goes through the same gate as in the app: validated here, certified, re-validated by
the engine; when the robot is not at the plan's start, a slow approach is planned, validated
and run first. Exit 0 when the plan completed, 1 when it is not safe, 3 when the robot failed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from kinteach_gui.backends.catalog import BACKEND_IDS
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import InputError, RobotConnectionError
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import START_TOLERANCE, Engine
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, load_scene
from kinteach_gui.robot.validation import PlanValidator
from kinteach_gui.storage.joint_csv import read_plan_csv


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("plan", type=Path, metavar="PLAN.csv")
    parser.add_argument("--robot", required=True, choices=ROBOT_IDS)
    parser.add_argument("--backend", choices=BACKEND_IDS, default="sim", help="default: sim (unpaced simulation)")
    parser.add_argument("--host", default="", help="robot address for real-robot backends")
    parser.add_argument("--scene", type=Path, help="scene file (default: the built-in cell)")
    parser.add_argument("--speed", type=float, default=0.5, metavar="F",
                        help="speed scale in (0, 1] (default 0.5: a new motion runs slowly first)")
    return run


def run(args: argparse.Namespace) -> int:
    if not (0.0 < args.speed <= 1.0):
        raise InputError(f"--speed must be in (0, 1], got {args.speed}")
    plan = read_plan_csv(args.plan)
    model = load_robot(args.robot)
    scene = load_scene(args.scene) if args.scene else default_scene()
    report = PlanValidator(model, scene).validate(plan)
    if not report.ok:
        print(f"NOT EXECUTED: {report.first_violation.message}")
        return 1
    settings = ConnectionSettings(args.robot, args.backend, args.host, workspace=Path.cwd(), scene=args.scene)
    engine = Engine(lambda s: create_backend(s, realtime=False))
    engine.connect(settings)
    try:
        start = plan.in_order(model.joint_names).positions[0]
        if np.max(np.abs(engine.status.q - start)) > START_TOLERANCE:
            approach = engine.move_to_start(plan)
            print(f"moving to the start ({approach.duration:.1f} s, checked)")
            engine.wait_until(lambda s: s.message == "execution finished", 60 + 2 * approach.duration)
        engine.execute(plan, report.certificate, speed=args.speed)
        engine.wait_until(lambda s: s.message in ("execution finished", "stopped") or s.faults != (), 120 + 4 * plan.duration / args.speed)
        result = engine.last_result
    finally:
        engine.shutdown()
    if result is None or not result.completed:
        raise RobotConnectionError(f"the plan did not complete: {result.reason if result else 'no result'}")
    print(f"executed {len(plan.times)} samples ({plan.duration:.3f} s at speed {args.speed:g}): tracking error "
          f"max {result.max_tracking_error * 1000:.2f} mrad, RMS {result.rms_tracking_error * 1000:.2f} mrad")
    return 0
