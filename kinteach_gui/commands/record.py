"""``kinteach-cli record --robot R --demo NAME --out FILE``: a scripted demonstration in simulation."""

from __future__ import annotations

import argparse
from pathlib import Path

from kinteach_gui.backends.operator import DEMOS
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.resources import resource_path
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.model import load_robot
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("--robot", required=True, choices=ROBOT_IDS)
    parser.add_argument("--demo", required=True, choices=DEMOS, help="scripted demonstration")
    parser.add_argument("--out", required=True, type=Path, metavar="FOLDER", help="new recording (ROS 2 bag folder)")
    parser.add_argument("--seconds", type=float, default=8.0, metavar="S", help="length of the demonstration (default 8)")
    parser.add_argument("--seed", type=int, default=0, metavar="N", help="tremor and speed variation (default 0)")
    parser.add_argument("--scene", type=Path, help="scene (default: the built-in cell; the pen scene for 'write')")
    return run


def run(args: argparse.Namespace) -> int:
    if not (0.5 <= args.seconds <= 600):
        raise InputError(f"--seconds must be between 0.5 and 600, got {args.seconds}")
    scene = args.scene or (resource_path("scenes", "pen.yaml") if args.demo == "write" else None)
    writer = RecordingWriter(args.out, RecordingInfo(args.robot, load_robot(args.robot).joint_names, 500.0,
                                                     scene=str(scene or "default"), notes=f"scripted demo {args.demo}, seed {args.seed}"))
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    engine.connect(ConnectionSettings(args.robot, "sim", workspace=args.out.parent, scene=scene))
    try:
        engine.run_demo(args.demo, args.seconds, args.seed, writer)
        status = engine.wait_until(lambda s: s.message == "demonstration finished", 60 + 10 * args.seconds, heartbeat=False)
    finally:
        engine.shutdown()
    print(f"recorded {status.recorded} samples ({status.recorded / 500:.3f} s at 500 Hz) of '{args.demo}' -> {args.out}")
    return 0
