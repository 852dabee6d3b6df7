"""``kinteach-cli learn RECORDING --out MOTION``: learn a movement primitive from a demonstration."""

from __future__ import annotations

import argparse
from pathlib import Path

from kinteach_gui.commands.sign_in import add_user_argument, signed_in
from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import check_name, check_output_path
from kinteach_gui.core.roles import Permission
from kinteach_gui.motion import FORMULATIONS
from kinteach_gui.motion.several_demonstrations import MODELS
from kinteach_gui.robot.catalog import ROBOT_IDS
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, load_scene
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.motion_file import save_motion
from kinteach_gui.teaching.learning import LearnParameters, learn
from kinteach_gui.teaching.learning_several import learn_several


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("recording", type=Path, nargs="+", metavar="RECORDING",
                        help="a bag, bag folder or CSV demonstration; several: one motion from their aligned mean")
    parser.add_argument("--model", choices=MODELS, default=None,
                        help="how several demonstrations are combined: gmr (a GMM, K by BIC; default) or bgmm (a variational "
                             "Bayesian GMM whose uncertainty grows where demonstrations are missing)")
    parser.add_argument("--partial", type=Path, action="append", default=[], metavar="RECORDING",
                        help="a demonstration of part of the motion, aligned to where it matches (repeatable)")
    parser.add_argument("--out", type=Path, required=True, metavar="MOTION.yaml", help="motion file to write (must not exist)")
    parser.add_argument("--formulation", choices=tuple(FORMULATIONS), default="joint", help="default: joint")
    parser.add_argument("--bases", type=int, default=50, metavar="N", help="basis functions (ROS-DMP: Fourier order), default 50")
    parser.add_argument("--k", type=float, default=100.0, metavar="K", help="stiffness K, default 100")
    parser.add_argument("--d", type=float, default=None, metavar="D", help="damping D, default 2√K")
    parser.add_argument("--robot", choices=ROBOT_IDS, help="robot (default: the recording's); joints are taken in its order")
    parser.add_argument("--scene", type=Path, help="scene whose tool centre point the Cartesian formulation follows")
    parser.add_argument("--trim", type=float, metavar="RAD", help="trim the motionless start and end first")
    parser.add_argument("--stamps", choices=("recorded", "index"), default="recorded",
                        help="ROS-DMP: learn on the recorded time stamps (default) or on period × sample index, "
                             "as the ROS DMP package's tutorial and the thesis did")
    parser.add_argument("--free-end", action="store_true",
                        help="fit the weights freely (plain least squares): the motion may still be moving at τ with the "
                             "recording's end noise; default: at its goal and at rest at τ where the demonstration ends at rest")
    parser.add_argument("--force", action="store_true",
                        help="learn the contact force along the tool axis too (force_z [N], pressing positive; joint "
                             "formulation; the recording needs a wrench)")
    parser.add_argument("--name", help="motion name (default: the recording's)")
    add_user_argument(parser)
    return run


def run(args: argparse.Namespace) -> int:
    signed_in(args, Permission.LEARN)
    check_output_path(args.out, "motion file")
    if args.name is not None:
        check_name(args.name, "--name")
    # Options first: a bad value is refused before the recording is read (seconds for a long bag on a busy machine).
    parameters = LearnParameters(args.formulation, n_bases=args.bases, k=args.k, d=args.d, stamps=args.stamps,
                                 end_at_rest=not args.free_end, force=args.force)
    try:
        parameters.check()
    except InputError as exc:
        raise InputError(f"{exc} (options --bases, --k, --d, --stamps, --formulation, --force)") from None
    several = len(args.recording) > 1 or args.model is not None or args.partial
    if several and args.force:
        raise InputError("--force learns the contact force of one recording; several demonstrations are learned "
                         "without it (leave out --force, or give one recording)")
    if several and args.formulation == "rosdmp":
        raise InputError("several demonstrations are learned with the joint, Cartesian or reversible formulation; the "
                         "ROS-DMP one reproduces a single recording as the ROS DMP package does")
    probe = load_demonstration(args.recording[0])
    robot_id = args.robot or probe.robot
    model = load_robot(robot_id) if robot_id and robot_id in ROBOT_IDS else None
    names = model.joint_names if model else None
    demos = [load_demonstration(path, names, trim_threshold=args.trim) for path in args.recording]
    scene = load_scene(args.scene) if args.scene else default_scene()
    if several:
        partial = [load_demonstration(path, names, trim_threshold=args.trim) for path in args.partial]
        outcome = learn_several(demos, parameters, model, scene if model else None, name=args.name,
                                method=args.model or "gmr", partial=partial)
        result = outcome.learned
        print(f"aligned {len(outcome.roles)} demonstrations in {outcome.alignment_ms:.0f} ms; modelled in "
              f"{outcome.model_ms:.0f} ms: {outcome.summary()}")
        for source, role, cost in zip([*args.recording, *args.partial], outcome.roles, outcome.costs, strict=True):
            print(f"  {source}: {role}, DTW cost {cost * 1000:.1f} mm")
        for part in outcome.parts:
            print(f"demonstrate again: {part.start_s:.2f}–{part.end_s:.2f} s (phase {part.start_phase:.2f}–"
                  f"{part.end_phase:.2f}): {part.reason}")
    else:
        demo = demos[0]
        result = learn(demo, parameters, model, scene if model else None, name=args.name or demo.source.stem)
    try:
        save_motion(result.motion, args.out, exclusive=True)  # motions are never overwritten
    except FileExistsError:
        raise InputError(f"{args.out} appeared while learning (another program wrote it); it is left as it is: "
                         "choose a new file name") from None
    print(f"learned a {result.motion.formulation} motion from {len(result.demonstration.times)} samples "
          f"({result.demonstration.duration:.3f} s) in {result.learn_ms:.1f} ms")
    print(f"reproduction error: {result.summary()}")
    for note in result.notes:
        print(f"note: {note}")
    print(f"saved {args.out}")
    return 0
