"""``kinteach-cli record --robot R --demo NAME --out FILE``: a scripted demonstration in simulation.

The command waits for the engine's typed events (the demonstration's end, then the recording's
result) and exits 3, saying what was kept, when the recording could not be written.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from kinteach_gui.backends.operator import DEMO_SCENES, DEMOS
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.commands.sign_in import add_user_argument, signed_in
from kinteach_gui.core.errors import InputError, RobotConnectionError
from kinteach_gui.core.files import check_output_path
from kinteach_gui.core.resources import resource_path
from kinteach_gui.core.roles import Permission
from kinteach_gui.engine.connection import ConnectionSettings, check_scene
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.events import EventKind
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import load_scene
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("--robot", required=True, choices=ROBOT_IDS)
    parser.add_argument("--demo", required=True, choices=DEMOS, help="scripted demonstration")
    parser.add_argument("--out", required=True, type=Path, metavar="FOLDER", help="new recording (ROS 2 bag folder)")
    parser.add_argument("--seconds", type=float, default=8.0, metavar="S", help="length of the demonstration (default 8)")
    parser.add_argument("--seed", type=int, default=0, metavar="N", help="tremor and speed variation, 0 to 2^32-1 (default 0)")
    parser.add_argument("--scene", type=Path, help="scene (default: the built-in cell; the pen scene for 'write', the sprung plate for 'wipe')")
    add_user_argument(parser)
    return run


def run(args: argparse.Namespace) -> int:
    identity = signed_in(args, Permission.RECORD)
    if not (math.isfinite(args.seconds) and 0.5 <= args.seconds <= 600):
        raise InputError(f"--seconds must be between 0.5 and 600, got {args.seconds}")
    if not (0 <= args.seed < 2**32):
        raise InputError(f"--seed must be between 0 and 2^32-1, got {args.seed}")
    scene = args.scene or (resource_path("scenes", DEMO_SCENES[args.demo]) if args.demo in DEMO_SCENES else None)
    if scene is not None:
        loaded = load_scene(check_scene(scene))  # a bad scene is bad input, said before anything starts
        if args.demo == "wipe" and loaded.contact is None:
            raise InputError(f"--demo wipe wipes the scene's declared contact surface, and {scene} declares none; "
                             f"give --scene a scene that does (contact: {{tool: ..., surface: ...}}), e.g. "
                             f"{resource_path('scenes', 'wipe.yaml')}")
    model = load_robot(args.robot)
    check_output_path(args.out, "recording")
    writer = RecordingWriter(args.out, RecordingInfo(args.robot, model.joint_names, 500.0,
                                                     scene=str(scene or "default"), notes=f"scripted demo {args.demo}, seed {args.seed}"))
    engine = Engine(lambda s: create_backend(s, realtime=False), require_heartbeat=False)
    engine.connect(ConnectionSettings(args.robot, "sim", workspace=args.out.parent, scene=scene, identity=identity))
    try:
        since = engine.event_count
        engine.run_demo(args.demo, args.seconds, args.seed, writer)
        ended = engine.wait_for_event(lambda e: e.kind is EventKind.RECORDING_ENDED or e.kind is EventKind.REFUSED,
                                      60 + 10 * args.seconds, since=since, heartbeat=False)
    finally:
        engine.shutdown()
    if ended.kind is EventKind.REFUSED:
        raise RobotConnectionError(ended.detail)
    result = ended.recording
    if not result.ok:
        raise RobotConnectionError(f"the recording {args.out} failed: {result.error}; "
                                   f"{result.samples_written} of {result.samples_recorded} samples were written and kept")
    print(f"recorded {result.samples_written} samples ({result.samples_written / 500:.3f} s at 500 Hz) of '{args.demo}' -> {args.out}")
    return 0
