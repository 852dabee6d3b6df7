"""``kinteach-cli check PLAN.csv --robot R [--scene SCENE.yaml] [--json]``: validate a plan.

Exit 0 when the plan is safe, 1 when it is not (the first violation is printed), 2 when the
input is bad.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from kinteach_gui.core.errors import InputError
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, load_scene
from kinteach_gui.robot.validation import PlanValidator, ValidationOptions, ValidationReport
from kinteach_gui.storage.joint_csv import read_plan_csv


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("plan", type=Path, metavar="PLAN.csv", help="plan file: header t,<joint names>; s and rad")
    parser.add_argument("--robot", required=True, choices=ROBOT_IDS, help="robot model")
    parser.add_argument("--scene", type=Path, metavar="SCENE.yaml", help="scene file (default: the built-in cell)")
    parser.add_argument("--json", action="store_true", help="print the full report as JSON")
    parser.add_argument("--all", action="store_true", help="report the first violation of every joint and pair, not just the first")
    defaults = ValidationOptions()
    parser.add_argument("--clearance", type=float, default=defaults.clearance_m, metavar="M",
                        help=f"required gap between objects [m] (default {defaults.clearance_m})")
    parser.add_argument("--joint-margin", type=float, default=defaults.joint_margin_rad, metavar="RAD",
                        help=f"keep this far inside the joint limits [rad] (default {defaults.joint_margin_rad})")
    return run


def run(args: argparse.Namespace) -> int:
    for name, value in (("--clearance", args.clearance), ("--joint-margin", args.joint_margin)):
        if not (value >= 0 and value < 1):
            raise InputError(f"{name} {value} is out of range; expected a number in [0, 1)")
    plan = read_plan_csv(args.plan)
    model = load_robot(args.robot)
    scene = load_scene(args.scene) if args.scene else default_scene()
    options = ValidationOptions(clearance_m=args.clearance, joint_margin_rad=args.joint_margin, find_all=args.all)
    try:
        report = PlanValidator(model, scene, options).validate(plan)
    except InputError as exc:  # joints that do not match the robot
        raise InputError(f"{args.plan}: {exc}") from None
    print(json.dumps(report.to_dict(), indent=2) if args.json else describe(report, plan.duration))
    return 0 if report.ok else 1


def describe(report: ValidationReport, duration: float) -> str:
    """The report in a few lines for a person."""
    stats = report.stats
    lines = []
    if report.ok:
        lines.append(f"OK: {stats['samples']} samples over {duration:.3f} s are within limits and collision-free, "
                     "between samples included.")
    else:
        lines.append(f"FAILED: {report.first_violation.message}")
        for violation in report.violations[1:]:
            lines.append(f"  also: {violation.message}")
    if report.min_clearance_pair is not None:
        a, b = report.min_clearance_pair
        measured = stats.get("min_clearance_measured_m")
        seen = f"; the smallest measured {measured * 1000:.1f} mm" if measured is not None else ""
        where = f"({a} – {b}, near t = {report.min_clearance_time:.3f} s)"
        if report.ok:
            lines.append(f"Smallest clearance: at least {report.min_clearance_m * 1000:.1f} mm, proven between samples "
                         f"too {where}{seen}.")
        else:  # each pair was followed only to its first violation: no bound over the whole plan
            lines.append(f"Smallest clearance found: {report.min_clearance_m * 1000:.1f} mm {where}, up to each pair's "
                         "first violation; the plan was not followed further.")
    if report.time_scale > 1:
        lines.append(f"Velocity/acceleration: slow the plan down by {report.time_scale:.2f}× to meet the limits.")
    if report.certificate is not None:
        lines.append(f"Certificate: {report.certificate.digest}")
    lines.append(f"Checked {stats['pairs']} pairs with {stats['distance_queries']} distance queries in {stats['seconds']:.3f} s.")
    return "\n".join(lines)
