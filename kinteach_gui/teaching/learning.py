"""Learn a movement primitive from a demonstration and measure how well it reproduces it.

The Learn tab and ``kinteach-cli learn`` both call `learn`; nothing here knows about screens.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields

import numpy as np

from kinteach_gui.core.errors import InputError, UnknownChoiceError
from kinteach_gui.core.plan import FORCE_COLUMN, check_sample_count
from kinteach_gui.core.transforms import matrices_to_poses
from kinteach_gui.motion import FORMULATIONS, CartesianDMP, JointDMP, ReversibleDMP, RosDMP
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.motion.contact_force import demonstrated_force
from kinteach_gui.motion.joint_dmp import ALPHA_X
from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene
from kinteach_gui.storage.demonstration import Demonstration, resample
from kinteach_gui.storage.motion_file import PARAMETER_RANGES, MotionFile
from kinteach_gui.teaching.primitives import motion_from_primitive, primitive_from_motion

CARTESIAN_NAMES = ("x", "y", "z", "ex", "ey", "ez")
STAMPS = ("recorded", "index")
#: Parameters each formulation uses (the others do not apply and are ignored).
PARAMETERS_BY_FORMULATION = {
    "joint": ("n_bases", "k", "d", "width", "alpha_x", "dt", "regularization", "end_at_rest", "force"),
    "reversible": ("n_bases", "k", "d", "width", "alpha_x", "dt", "regularization", "end_at_rest"),
    "cartesian": ("n_bases", "k", "d", "width", "alpha_x", "dt", "regularization", "end_at_rest"),
    "rosdmp": ("n_bases", "k", "d", "dt", "stamps"),
}
FORMULATION_LABELS = {
    "joint": "Joint-space DMP",
    "cartesian": "Cartesian DMP (position + orientation)",
    "rosdmp": "ROS-DMP compatible (Fourier)",
    "reversible": "Reversible joint DMP (runs backwards too)",
}


@dataclass(frozen=True)
class LearnParameters:
    """Hyperparameters (docs/screens.md defaults).

    Attributes
    ----------
    n_bases : int
        Basis functions per dimension (ROS-DMP: Fourier order).
    k : float
        Stiffness K [1/s²].
    d : float or None
        Damping D [1/s]; None links it to K as 2√K (critically damped).
    width : float
        Basis width as a multiple of the spacing between basis centres.
    alpha_x : float
        Phase decay: the phase reaches e^-α_x at t = τ.
    dt : float or None
        Resample the demonstration to this period [s]; None keeps the recording's.
    regularization : float
        Ridge term of the weights' least squares.
    stamps : {"recorded", "index"}
        ROS-DMP: learn on the recorded time stamps, or on t = period × sample index as the ROS DMP
        package's tutorial and the thesis did (its weights are then reproduced to 1e-10).
    end_at_rest : bool
        Fit so that the motion is at its goal and at rest at τ wherever the demonstration ends at
        rest (`JointDMP`'s ``end_at_rest``); False: the plain least-squares fit, still moving at τ
        with the recording's end noise. Not the ROS-DMP's (it keeps the original's fit).
    force : bool
        Learn the contact force along the tool axis as one more dimension (``force_z`` [N], pressing
        positive), with the joints and on their phase; it keeps its own start and goal (0 in the air)
        whatever start and goal the joints are given. The joint formulation only.
    """

    formulation: str = "joint"
    n_bases: int = 50
    k: float = 100.0
    d: float | None = None
    width: float = 1.0
    alpha_x: float = ALPHA_X
    dt: float | None = None
    regularization: float = 1e-8
    stamps: str = "recorded"
    end_at_rest: bool = True
    force: bool = False

    @property
    def damping(self) -> float:
        return 2.0 * math.sqrt(self.k) if self.d is None else self.d

    def check(self) -> LearnParameters:
        """Raise `InputError` naming the first unusable value; returns self."""
        if self.formulation not in FORMULATIONS:
            raise UnknownChoiceError("formulation", self.formulation, FORMULATIONS)
        if isinstance(self.n_bases, bool) or not isinstance(self.n_bases, int) or not 1 <= self.n_bases <= 1000:
            raise InputError(f"the number of basis functions must be a whole number from 1 to 1000, got {self.n_bases!r}")
        # The ranges of a motion file, so that whatever is learned can be saved and read back.
        for name, key, label in (("k", "K", "K (stiffness)"), ("width", "width", "the basis width"),
                                 ("alpha_x", "alpha_x", "α_x (phase decay)"),
                                 ("regularization", "regularization", "the regularisation")):
            value, (low, top, _) = getattr(self, name), PARAMETER_RANGES[key]
            if not (isinstance(value, (int, float)) and math.isfinite(value) and low <= value <= top):
                raise InputError(f"{label} must be a number from {low:g} to {top:g}, got {value!r}")
        if self.d is not None and not (math.isfinite(self.d) and 0 < self.d <= PARAMETER_RANGES["D"][1]):
            raise InputError(f"D (damping) must be a positive number up to 10000 (or linked to K as 2√K), got {self.d!r}")
        if not isinstance(self.end_at_rest, bool):
            raise InputError(f"end at rest must be true or false, got {self.end_at_rest!r}")
        if self.stamps not in STAMPS:
            raise UnknownChoiceError("time stamps", self.stamps, STAMPS)
        if not self.end_at_rest and self.formulation == "rosdmp":
            raise InputError("the ROS-DMP formulation keeps the original's fit, which is free at its end; "
                             "--free-end (end at rest off) applies to the joint, Cartesian and reversible ones")
        if self.stamps == "index" and self.formulation != "rosdmp":
            raise InputError("learning on sample indices (stamps 'index') is the ROS-DMP formulation's; the others "
                             "learn on the recorded time stamps")
        if not isinstance(self.force, bool):
            raise InputError(f"the force channel is on or off (true or false), got {self.force!r}")
        if self.force and self.formulation != "joint":
            raise InputError(f"the contact-force channel is learned with the joint formulation, not {self.formulation!r}; "
                             "choose 'joint', or learn without the force channel")
        if self.dt is not None and not (math.isfinite(self.dt) and 1e-4 <= self.dt <= 0.1):
            raise InputError(f"dt must be a period from 0.0001 to 0.1 s (or the recording's own), got {self.dt!r}")
        return self

    def used(self) -> dict[str, object]:
        """The parameters this formulation uses, by name."""
        names = PARAMETERS_BY_FORMULATION[self.formulation]
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name in names}


@dataclass(frozen=True, eq=False)
class LearnResult:
    """A learned motion and how it replays its demonstration.

    Attributes
    ----------
    times : (N,) array [s]
        The demonstration's sample times (from 0).
    demonstrated, reproduced : (N, n) arrays
        Joint positions [rad] (TCP x, y, z [m] for the Cartesian formulation) of the demonstration
        and of the motion's open-loop replay at the same times.
    demonstrated_tcp, reproduced_tcp : (N, 3) arrays or None [m]
        TCP paths in the world (None when no robot model was given for a joint formulation).
    unit : "rad" or "m"
    rms_error, max_error : float [rad or m]
        Joint formulations: over every joint and sample. Cartesian: of the TCP's distance from
        the demonstrated position (Euclidean).
    orientation_rms_error, orientation_max_error : float or None [rad]
        Cartesian: of the angle between the demonstrated and reproduced tool orientations.
    demonstrated_force, reproduced_force : (N,) arrays or None [N]
        With the force channel: the contact force along the tool axis, pressing positive (the
        joints' errors above leave it out).
    force_rms_error : float or None [N]
    notes : tuple of str
        What the user should know about the learned motion (resampling, scaling).
    """

    motion: MotionFile
    demonstration: Demonstration
    value_names: tuple[str, ...]
    times: np.ndarray
    demonstrated: np.ndarray
    reproduced: np.ndarray
    demonstrated_tcp: np.ndarray | None
    reproduced_tcp: np.ndarray | None
    unit: str
    rms_error: float
    max_error: float
    learn_ms: float
    orientation_rms_error: float | None = None
    orientation_max_error: float | None = None
    notes: tuple[str, ...] = ()
    demonstrated_force: np.ndarray | None = None
    reproduced_force: np.ndarray | None = None
    force_rms_error: float | None = None

    def summary(self) -> str:
        """The reproduction error in words, with units."""
        if self.unit == "m":
            text = f"position RMS {self.rms_error * 1000:.2f} mm, max {self.max_error * 1000:.2f} mm"
            if self.orientation_rms_error is not None:
                text += (f"; orientation RMS {self.orientation_rms_error * 1000:.2f} mrad "
                         f"({np.degrees(self.orientation_rms_error):.3f}°), max {self.orientation_max_error * 1000:.2f} mrad "
                         f"({np.degrees(self.orientation_max_error):.3f}°)")
            return text
        text = f"RMS {self.rms_error * 1000:.2f} mrad, max {self.max_error * 1000:.2f} mrad (over every joint)"
        if self.force_rms_error is not None:
            text += f"; contact force RMS {self.force_rms_error:.2f} N"
        return text


def learn(demo: Demonstration, parameters: LearnParameters, model: RobotModel | None = None, scene: Scene | None = None,
          name: str | None = None) -> LearnResult:
    """Fit ``parameters.formulation`` to ``demo`` and replay it over the demonstration.

    ``model`` and ``scene`` give the TCP path by FK (needed for the Cartesian formulation when
    the recording has no /tcp_pose, and for the 3D preview of joint formulations).
    """
    p = parameters.check()
    if len(demo.times) < 3:
        raise InputError(f"the demonstration has {len(demo.times)} samples; learning needs at least 3")
    if p.dt is not None:
        demo = resample(demo, p.dt)
    demo_tcp = _tcp_path(demo, model, scene)
    started = time.perf_counter()
    if p.formulation == "cartesian":
        poses = demo_tcp
        if poses is None:
            raise InputError("this recording has no /tcp_pose; name the robot (command line: --robot) so the TCP path can be computed by FK")
        primitive = CartesianDMP(n_bases=p.n_bases, k=p.k, d=p.damping, alpha_x=p.alpha_x, width=p.width,
                                 regularization=p.regularization, end_at_rest=p.end_at_rest).imitate(demo.times, poses)
        names, values = CARTESIAN_NAMES, poses
    elif p.formulation == "rosdmp":
        times = demo.times
        if p.stamps == "index":
            period = p.dt if p.dt is not None else round(float(np.median(np.diff(demo.times))), 4)
            times = period * np.arange(len(demo.times))
            index_note = (f"learned on t = {period * 1000:.3f} ms × sample index (as the ROS DMP package's tutorial), "
                          "not on the recorded stamps")
        primitive = RosDMP(len(demo.joint_names), n_bases=p.n_bases, k=p.k, d=p.damping).imitate(times, demo.positions)
        if p.stamps == "index":
            primitive.notes_ = [index_note]
        names, values = demo.joint_names, demo.positions
    else:
        cls = ReversibleDMP if p.formulation == "reversible" else JointDMP

        def fitted(n: int, names: tuple[str, ...], values: np.ndarray):
            return cls(n, n_bases=p.n_bases, k=p.k, d=p.damping, alpha_x=p.alpha_x, width=p.width,
                       regularization=p.regularization, end_at_rest=p.end_at_rest, names=names).imitate(demo.times, values)

        names, values = demo.joint_names, demo.positions
        primitive = fitted(len(names), names, values)
        if p.force:
            # Fitted apart, on the same phase, then joined: its newtons must not weigh in the joints' end conditions
            # (judged against the fastest dimension's speed and the largest range): joined before, the joints of a
            # writing demonstration were reproduced to 3.05 mrad RMS instead of 0.16.
            force = demonstrated_force(demo.times, demo_tcp, demo.wrench)
            primitive = _joined(primitive, fitted(1, (FORCE_COLUMN,), force[:, None]))
            names, values = (*names, FORCE_COLUMN), np.column_stack([values, force])
    learn_ms = (time.perf_counter() - started) * 1000
    scaling_note = getattr(primitive, "scaling_note", None) if p.formulation == "cartesian" else None
    notes = (*demo.notes, *getattr(primitive, "notes_", []), *([scaling_note] if scaling_note else []))
    start_joints = None
    if p.formulation == "cartesian" and model is not None and tuple(demo.joint_names) == tuple(model.joint_names):
        start_joints = demo.positions[0]  # the IK branch the person taught in
    motion = motion_from_primitive(primitive, name or demo.source.stem, names, model.id if model else demo.robot,
                                   source_path=str(demo.source), source_sha256=demo.sha256, notes="; ".join(notes),
                                   start_joints=start_joints)
    times = demo.times - demo.times[0]
    replay_t, replay = replay_motion(motion)
    orientation_rms = orientation_max = None
    force_demo = force_replay = force_rms = None
    if p.force:
        force_demo, values = values[:, -1], values[:, :-1]
        force_replay, replay = _at(times, replay_t, replay[:, -1:])[:, 0], replay[:, :-1]
        force_rms = float(np.sqrt(np.mean((force_replay - force_demo) ** 2)))
    if p.formulation == "cartesian":
        demonstrated = values[:, :3]
        reproduced = _at(times, replay_t, replay[:, :3])
        reproduced_tcp = reproduced
        distance = np.linalg.norm(reproduced - demonstrated, axis=1)
        rms, worst = float(np.sqrt(np.mean(distance**2))), float(np.max(distance))
        index = np.rint(np.interp(times, replay_t, np.arange(len(replay_t)))).astype(int)  # the nearest replay sample
        angles = quat.angle_between(replay[index, 3:], values[:, 3:])
        orientation_rms, orientation_max = float(np.sqrt(np.mean(angles**2))), float(np.max(angles))
    else:
        demonstrated = values
        reproduced = _at(times, replay_t, replay)
        reproduced_tcp = None if demo_tcp is None or model is None or scene is None else matrices_to_poses(
            tcp_poses(model, reproduced, scene.flange_T_tcp, scene.world_T_base))[:, :3]
        error = reproduced - demonstrated
        rms, worst = float(np.sqrt(np.mean(error**2))), float(np.max(np.abs(error)))
    return LearnResult(motion, demo, tuple(names[:-1] if p.force else names), times, demonstrated, reproduced,
                       None if demo_tcp is None else demo_tcp[:, :3], reproduced_tcp,
                       "m" if p.formulation == "cartesian" else "rad", rms, worst, learn_ms,
                       orientation_rms, orientation_max, notes, force_demo, force_replay, force_rms)


def _joined(joints: JointDMP, force: JointDMP) -> JointDMP:
    """One DMP of ``joints``'s dimensions then ``force``'s (both fitted on the same demonstration's phase)."""
    both = JointDMP(joints.n_dims + force.n_dims, n_bases=joints.n_bases, k=joints.k, d=joints.d, alpha_x=joints.alpha_x,
                    width=joints.width, regularization=joints.regularization, end_at_rest=joints.end_at_rest,
                    names=(*joints.names, *force.names))
    both.weights_ = np.vstack([joints.weights_, force.weights_])
    both.start_, both.goal_ = np.concatenate([joints.start_, force.start_]), np.concatenate([joints.goal_, force.goal_])
    both.tau_, both.period_ = joints.tau_, joints.period_
    both.notes_ = [*joints.notes_, *force.notes_]
    return both.configure()


def replay_motion(motion: MotionFile) -> tuple[np.ndarray, np.ndarray]:
    """The motion's open-loop run to its own start and goal: times (M,) [s] and values (M, n).

    Values are joint positions [rad], or poses (M, 7) for the Cartesian formulation. A motion whose
    duration and step would make more than `core.plan.MAX_PLAN_SAMPLES` samples is refused before anything is
    allocated (a file may say 86,400 s at 0.1 ms).
    """
    primitive = primitive_from_motion(motion)
    period = getattr(getattr(primitive, "forward", primitive), "period_", None)
    if period is not None:
        check_sample_count(motion.duration, float(period), f"motion {motion.name!r} v{motion.version:03d}")
    if motion.formulation == "cartesian":
        t, poses, _ = primitive.open_loop()
        return t, poses
    if motion.formulation == "reversible":
        return primitive.forward.open_loop()
    if motion.formulation == "rosdmp":
        return primitive.open_loop(primitive.period_)
    return primitive.open_loop()


def _at(times: np.ndarray, source_t: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(times, source_t, values[:, j]) for j in range(values.shape[1])])


def _tcp_path(demo: Demonstration, model: RobotModel | None, scene: Scene | None) -> np.ndarray | None:
    """The demonstration's TCP poses (N, 7): recorded, else by FK, else None."""
    if demo.tcp_pose is not None and np.all(np.isfinite(demo.tcp_pose)) and np.any(demo.tcp_pose):
        return demo.tcp_pose
    if model is None or scene is None:
        return None
    if tuple(demo.joint_names) != tuple(model.joint_names):
        raise InputError(f"the recording's joints ({', '.join(demo.joint_names)}) are not the {model.id}'s "
                         f"({', '.join(model.joint_names)}); choose the robot it was recorded with")
    return matrices_to_poses(tcp_poses(model, demo.positions, scene.flange_T_tcp, scene.world_T_base))
