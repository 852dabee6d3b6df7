"""``kinteach-cli learn RECORDING --out MOTION``: learn a movement primitive from a demonstration."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from kinteach_gui.commands.motion_io import motion_from_primitive, primitive_from_motion
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.transforms import matrices_to_poses
from kinteach_gui.motion import FORMULATIONS, CartesianDMP, JointDMP, ReversibleDMP, RosDMP
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, load_scene
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.motion_file import save_motion

CARTESIAN_NAMES = ("x", "y", "z", "ex", "ey", "ez")


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("recording", type=Path, metavar="RECORDING", help="a bag, bag folder or CSV demonstration")
    parser.add_argument("--out", type=Path, required=True, metavar="MOTION.yaml", help="motion file to write (must not exist)")
    parser.add_argument("--formulation", choices=tuple(FORMULATIONS), default="joint", help="default: joint")
    parser.add_argument("--bases", type=int, default=50, metavar="N", help="basis functions (ROS-DMP: Fourier order), default 50")
    parser.add_argument("--k", type=float, default=100.0, metavar="K", help="stiffness K, default 100")
    parser.add_argument("--d", type=float, default=None, metavar="D", help="damping D, default 2√K (ROS-DMP: 20)")
    parser.add_argument("--robot", choices=ROBOT_IDS, help="robot (default: the recording's); joints are taken in its order")
    parser.add_argument("--scene", type=Path, help="scene whose tool centre point the Cartesian formulation follows")
    parser.add_argument("--trim", type=float, metavar="RAD", help="trim the motionless start and end first")
    parser.add_argument("--name", help="motion name (default: the recording's)")
    return run


def run(args: argparse.Namespace) -> int:
    if args.out.exists():
        raise InputError(f"{args.out} exists; choose a new file name (motions are never overwritten)")
    probe = load_demonstration(args.recording)
    robot_id = args.robot or probe.robot
    joints = load_robot(robot_id).joint_names if robot_id and robot_id in ROBOT_IDS else None
    demo = load_demonstration(args.recording, joints, trim_threshold=args.trim)
    started = time.perf_counter()
    primitive, names, reference = _learn(args, demo, robot_id)
    learn_ms = (time.perf_counter() - started) * 1000
    motion = motion_from_primitive(primitive, args.name or demo.source.stem, names, robot_id,
                                   source_path=str(demo.source), source_sha256=demo.sha256,
                                   notes="; ".join([*demo.notes, *getattr(primitive, "notes_", [])]))
    save_motion(motion, args.out)
    rms, worst = _reproduction_error(motion, reference)
    print(f"learned a {motion.formulation} motion from {len(demo.times)} samples ({demo.duration:.3f} s) in {learn_ms:.1f} ms")
    print(f"reproduction error: RMS {rms * 1000:.2f} m{'m' if motion.formulation == 'cartesian' else 'rad'}, "
          f"max {worst * 1000:.2f}")
    print(f"saved {args.out}")
    return 0


def _learn(args: argparse.Namespace, demo, robot_id):
    if args.bases < 1:
        raise InputError(f"--bases must be at least 1, got {args.bases}")
    if args.formulation == "rosdmp":
        dmp = RosDMP(len(demo.joint_names), n_bases=args.bases, k=args.k, d=20.0 if args.d is None else args.d)
        return dmp.imitate(demo.times, demo.positions), demo.joint_names, (demo.times, demo.positions)
    if args.formulation == "cartesian":
        poses = demo.tcp_pose
        if poses is None:
            if robot_id not in ROBOT_IDS:
                raise InputError("this recording has no /tcp_pose; give --robot so the TCP path can be computed by FK")
            scene = load_scene(args.scene) if args.scene else default_scene()
            poses = matrices_to_poses(tcp_poses(load_robot(robot_id), demo.positions, scene.flange_T_tcp, scene.world_T_base))
        dmp = CartesianDMP(n_bases=args.bases, k=args.k, d=args.d)
        return dmp.imitate(demo.times, poses), CARTESIAN_NAMES, (demo.times, poses)
    cls = ReversibleDMP if args.formulation == "reversible" else JointDMP
    dmp = cls(len(demo.joint_names), n_bases=args.bases, k=args.k, d=args.d)
    return dmp.imitate(demo.times, demo.positions), demo.joint_names, (demo.times, demo.positions)


def _reproduction_error(motion, reference) -> tuple[float, float]:
    """RMS and max error of the motion replayed over its demonstration (positions; metres for Cartesian)."""
    times, values = reference
    primitive = primitive_from_motion(motion)
    if motion.formulation == "cartesian":
        t, poses, _ = primitive.open_loop()
        plan, values = poses[:, :3], values[:, :3]
    elif motion.formulation == "reversible":
        t, plan = primitive.forward.open_loop()
    else:
        t, plan = primitive.open_loop(primitive.period_) if motion.formulation == "rosdmp" else primitive.open_loop()
    relative = np.asarray(times) - times[0]
    expected = np.column_stack([np.interp(t, relative, values[:, j]) for j in range(plan.shape[1])])
    error = plan - expected
    return float(np.sqrt(np.mean(error**2))), float(np.max(np.abs(error)))
