"""``kinteach-cli check PLAN.csv --robot R [--scene SCENE.yaml] [--workspace DIR] [--json]``: validate a plan.

Exit 0 when the plan is safe, 1 when it is not (the first violation is printed), 2 when the
input is bad.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from kinteach_gui.core.errors import InputError
from kinteach_gui.engine.cell import cell_options, cell_scene
from kinteach_gui.engine.gate import PRESSING_LIMITS, check_pressing, compliant_options
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, load_scene
from kinteach_gui.robot.validation import PlanValidator, ValidationOptions, ValidationReport, safety_digest
from kinteach_gui.storage.cell_settings import read_cell_settings
from kinteach_gui.storage.joint_csv import read_plan_csv


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("plan", type=Path, metavar="PLAN.csv", help="plan file: header t,<joint names>; s and rad")
    parser.add_argument("--robot", required=True, choices=ROBOT_IDS, help="robot model")
    parser.add_argument("--scene", type=Path, metavar="SCENE.yaml", help="scene file (default: the built-in cell)")
    parser.add_argument("--json", action="store_true", help="print the full report as JSON")
    parser.add_argument("--all", action="store_true", help="report the first violation of every joint and pair, not just the first")
    defaults = ValidationOptions()
    parser.add_argument("--workspace", type=Path, metavar="DIR",
                        help="check under this workspace's cell settings (safety.yaml: its scene, clearance, joint "
                             "margin and speed limit, as the GUI and `execute` do); not with the three options below")
    parser.add_argument("--clearance", type=float, metavar="M",
                        help=f"required gap between objects [m] (default {defaults.clearance_m})")
    parser.add_argument("--joint-margin", type=float, metavar="RAD",
                        help=f"keep this far inside the joint limits [rad] (default {defaults.joint_margin_rad})")
    parser.add_argument("--speed-limit", type=float, metavar="SHARE",
                        help="share (0, 1] of the rated joint velocity and acceleration limits the plan may use "
                             f"(default {defaults.speed_limit:g})")
    return run


def run(args: argparse.Namespace) -> int:
    given = {name: value for name, value in (("--clearance", args.clearance), ("--joint-margin", args.joint_margin),
                                             ("--speed-limit", args.speed_limit)) if value is not None}
    if args.workspace is not None and args.scene is not None:
        raise InputError("--workspace checks in the cell's own scene; leave out --scene (or leave out --workspace)")
    if args.workspace is not None and given:
        raise InputError(f"--workspace checks under the cell's own settings; leave out {', '.join(given)} "
                         "(or leave out --workspace and give them)")
    for name in ("--clearance", "--joint-margin"):
        if name in given and not (0 <= given[name] < 1):
            raise InputError(f"{name} {given[name]} is out of range; expected a number in [0, 1)")
    if "--speed-limit" in given and not (0 < given["--speed-limit"] <= 1):
        raise InputError(f"--speed-limit {given['--speed-limit']} is out of range; expected a share in (0, 1]")
    plan = read_plan_csv(args.plan)
    model = load_robot(args.robot)
    if args.workspace is not None:
        if not args.workspace.is_dir():
            raise InputError(f"--workspace {args.workspace} is not a folder; expected a KinTeach workspace")
        cell = read_cell_settings(args.workspace)
        scene = cell_scene(args.workspace, cell)
        options = dataclasses.replace(cell_options(cell), find_all=args.all)
    else:
        scene = load_scene(args.scene) if args.scene else default_scene()
        defaults = ValidationOptions()
        options = ValidationOptions(clearance_m=given.get("--clearance", defaults.clearance_m),
                                    joint_margin_rad=given.get("--joint-margin", defaults.joint_margin_rad),
                                    speed_limit=given.get("--speed-limit", defaults.speed_limit), find_all=args.all)
    if plan.force is not None:  # a plan that presses: checked as the engine checks it, with its declared contact
        check_pressing(plan, scene, PRESSING_LIMITS)
        options = compliant_options(options, scene, PRESSING_LIMITS, presses=True)
    try:
        report = PlanValidator(model, scene, options).validate(plan)
    except InputError as exc:  # joints that do not match the robot
        raise InputError(f"{args.plan}: {exc}") from None
    safety = safety_digest(scene.digest, options)
    if args.json:
        print(json.dumps({**report.to_dict(), "safety_sha256": safety}, indent=2))
    else:
        print(describe(report, plan.duration) + f"\nSafety settings: {safety[:8]} (sha256 {safety})")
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
