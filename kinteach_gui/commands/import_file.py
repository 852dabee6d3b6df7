"""``kinteach-cli import FILE [--workspace DIR | --out PATH]``: bring a bag, CSV or thesis motion in.

Bags and CSV files become KinTeach recordings (a ROS 2 bag with ``/joint_states``, and
``/tcp_pose``/``/tcp_wrench`` when the source has them); thesis motion YAML becomes a motion
file. Without ``--out`` the result goes into the workspace; nothing existing is overwritten.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kinteach_gui.commands.sign_in import add_user_argument, signed_in
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import check_name, check_output_path
from kinteach_gui.core.roles import Permission
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.model import load_robot
from kinteach_gui.storage.demonstration import check_resample_period, load_demonstration, write_demonstration_csv
from kinteach_gui.storage.motion_file import MotionFile, save_motion
from kinteach_gui.storage.recording import write_recording
from kinteach_gui.storage.thesis_motion import load_thesis_motion
from kinteach_gui.storage.workspace import Workspace


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("file", type=Path, metavar="FILE", help="ROS 1 .bag, ROS 2 bag (.mcap/.db3/folder), CSV, or thesis motion YAML")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workspace", type=Path, metavar="DIR", help="workspace to import into (default: the user's)")
    where.add_argument("--out", type=Path, metavar="PATH", help="write here instead: a new bag folder, a .csv, or a motion .yaml")
    parser.add_argument("--robot", choices=ROBOT_IDS, help="robot the data belongs to; joints are mapped to its order by name")
    parser.add_argument("--name", help="name in the workspace (default: the file's name)")
    parser.add_argument("--joint-topic", default="/joint_states", help="topic with sensor_msgs/JointState (default /joint_states)")
    parser.add_argument("--resample", type=float, metavar="S", help="resample to this uniform period [s]")
    parser.add_argument("--trim", type=float, metavar="RAD", help="trim the motionless start and end (threshold in rad)")
    add_user_argument(parser)
    return run


def run(args: argparse.Namespace) -> int:
    signed_in(args, Permission.LEARN)
    source: Path = args.file
    if not source.exists():
        raise InputError(f"{source} does not exist")
    if args.name is not None:
        check_name(args.name, "--name")
    name = args.name or source.name.removesuffix(".yaml").removesuffix(".bag").removesuffix(source.suffix) or source.stem
    if args.name is None and args.out is None:
        check_name(name, f"the name taken from the file name {source.name!r} (give another with --name)")
    if args.out is not None:
        check_output_path(args.out, "import")
    if args.resample is not None:
        check_resample_period(args.resample)  # before the bag is read, however long that takes
    if source.suffix.lower() in (".yaml", ".yml"):
        motion = load_thesis_motion(source)
        if args.robot:
            motion = MotionFile(**{**motion.__dict__, "robot": args.robot, "name": name})
        target = _motion_target(args, motion, name)
        print(f"imported motion {motion.name!r} ({motion.formulation}, {motion.weights.shape[1]} weights per joint) -> {target}")
        return 0
    joints = load_robot(args.robot).joint_names if args.robot else None
    demo = load_demonstration(source, joints, joint_topic=args.joint_topic, resample_period=args.resample, trim_threshold=args.trim)
    if args.out is not None and args.out.suffix.lower() == ".csv":
        write_demonstration_csv(demo, args.out)
        target = args.out
    else:
        target = args.out if args.out is not None else Workspace(args.workspace).new_recording_path(name)
        write_recording(demo, target, args.robot or demo.robot or "unknown", notes=f"imported from {source}")
    for note in demo.notes:
        print(f"note: {note}")
    print(f"imported {len(demo.times)} samples ({demo.duration:.3f} s, joints {', '.join(demo.joint_names)}) -> {target}")
    return 0


def _motion_target(args: argparse.Namespace, motion: MotionFile, name: str) -> Path:
    if args.out is not None:
        return save_motion(motion, args.out, exclusive=True)
    return Workspace(args.workspace).save_motion_version(MotionFile(**{**motion.__dict__, "name": name}))

