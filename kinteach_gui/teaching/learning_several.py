"""Learn one motion from several demonstrations (and partial ones) — `motion.several_demonstrations` applied.

The Learn tab and ``kinteach-cli learn REC REC ...`` both call `learn_several`. Each demonstration
is resampled to 100 Hz, aligned on its TCP path to the medoid, modelled with the chosen model,
and the mean path is handed to `learning.learn` as one demonstration, so every formulation and
everything downstream (plan, check, execute, refine) works on it unchanged.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError, UnknownChoiceError
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.motion.dtw import dtw
from kinteach_gui.motion.several_demonstrations import (MODELS, MeanPath, UncertainPart, align_to_medoid, fit_mean_path,
                                                        partial_fits, uncertain_parts)
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene
from kinteach_gui.storage.demonstration import Demonstration, resample
from kinteach_gui.teaching.learning import LearnParameters, LearnResult, _tcp_path, learn

#: The alignment's sampling period [s] (SPEC §3: 100 Hz).
ALIGN_PERIOD_S = 0.01
#: Longest demonstration learned with others [s]: two of 90 s at 100 Hz need 1.6·10⁷ DTW cells (the limit is 2·10⁷).
MAX_DURATION_S = 90.0
#: Most demonstrations one motion is learned from (the medoid costs a DTW per pair: 190 for 20).
MAX_DEMONSTRATIONS = 20
#: Regularisation of each kind of value [units²]: (0.1 mrad)², (0.1 mm)², (0.1 mrad)² (see
#: `several_demonstrations.POSITION_REGULARISATION` for why not the SPEC's (1 mm)²).
REGULARISATION = {"joint": 1e-8, "position": 1e-8, "rotation": 1e-8}


@dataclass(frozen=True, eq=False)
class SeveralResult:
    """A motion learned from several demonstrations, with what the Learn tab shows.

    Attributes
    ----------
    learned : LearnResult
        The DMP fitted to the mean path (its ``demonstration`` is the mean path).
    mean_path : MeanPath
        Its values: the joints [rad], or for the Cartesian formulation the rotation vector [rad]
        from the reference's orientation; its position: the TCP's [m].
    aligned_tcp : tuple of (M, 3) arrays [m]
        Each demonstration's TCP position on the mean path's clock (NaN where a partial one does
        not cover it), in the order given (full ones, then partial ones).
    roles : tuple of str
        "reference", "member", "outlier" or "partial", per demonstration.
    costs : (N,) array [m]
        DTW cost of each to the reference.
    parts : tuple of UncertainPart
    """

    learned: LearnResult
    mean_path: MeanPath
    aligned_tcp: tuple[np.ndarray, ...]
    roles: tuple[str, ...]
    costs: np.ndarray
    parts: tuple[UncertainPart, ...]
    alignment_ms: float
    model_ms: float

    def summary(self) -> str:
        used = sum(r in ("reference", "member", "partial") for r in self.roles)
        text = (f"{used} of {len(self.roles)} demonstrations, {self.mean_path.model.upper()} with "
                f"{self.mean_path.n_components} components; median 2σ of the TCP {np.median(self.mean_path.position_spread) * 1000:.1f} mm")
        return text + (f"; {len(self.parts)} part(s) to demonstrate again" if self.parts else "")


def learn_several(demos: list[Demonstration], parameters: LearnParameters, model: RobotModel | None = None,
                  scene: Scene | None = None, name: str | None = None, method: str = "gmr",
                  partial: list[Demonstration] = ()) -> SeveralResult:
    """Align ``demos`` (and ``partial`` ones), model them with ``method``, and learn the mean path.

    Parameters
    ----------
    demos : list of Demonstration
        Whole demonstrations of one motion, in one joint order.
    partial : list of Demonstration
        Demonstrations of a part of it (each aligned to where it matches the reference best).
    method : {"gmr", "bgmm"}
    """
    if method not in MODELS:
        raise UnknownChoiceError("model", method, MODELS)
    if parameters.force:
        raise InputError("the contact force is learned from one recording; several demonstrations are learned without "
                         "it (leave the force out, or learn from one recording)")
    everything = [*demos, *partial]
    if not demos:
        raise InputError("learning from several demonstrations needs at least one whole demonstration")
    if len(everything) > MAX_DEMONSTRATIONS:
        raise InputError(f"{len(everything)} demonstrations given; at most {MAX_DEMONSTRATIONS} are learned together")
    seen: dict[str, Demonstration] = {}
    for demo in everything:
        if demo.sha256 and demo.sha256 in seen:
            raise InputError(f"{demo.source} and {seen[demo.sha256].source} are the same recording twice (sha256 "
                             f"{demo.sha256[:12]}…); give each demonstration once")
        seen[demo.sha256] = demo
        if demo.duration > MAX_DURATION_S:
            raise InputError(f"{demo.source} lasts {demo.duration:.1f} s; demonstrations learned together may last at most "
                             f"{MAX_DURATION_S:g} s each (their alignment grows with the square of it): trim or split it")
    names = demos[0].joint_names
    for demo in everything[1:]:
        if tuple(demo.joint_names) != tuple(names):
            raise InputError(f"{demo.source}: its joints ({', '.join(demo.joint_names)}) are not those of "
                             f"{demos[0].source} ({', '.join(names)}); demonstrations learned together must be of one robot")
    parameters.check()
    if parameters.formulation == "rosdmp":
        raise InputError("several demonstrations are learned with the joint, Cartesian or reversible formulation; the "
                         "ROS-DMP one reproduces a single recording as the ROS DMP package does")
    cartesian = parameters.formulation == "cartesian"
    started = time.perf_counter()
    full = [_prepared(d, model, scene) for d in demos]
    parts_in = [_prepared(d, model, scene) for d in partial]
    aligned_set = align_to_medoid([p.xyz for p in full])
    reference = full[aligned_set.reference]
    m = len(reference.times)
    rows, roles, costs, tcp = [], [], [], []
    warpings = list(aligned_set.warpings)
    for i in range(len(full)):
        roles.append("reference" if i == aligned_set.reference else "outlier" if i in aligned_set.outliers else "member")
        costs.append(float(aligned_set.costs[i]))
    reasons = list(aligned_set.reasons)
    members = [aligned_set.warpings[i] for i, role in enumerate(roles) if role == "member"]
    for prepared in parts_in:
        warping = dtw(prepared.xyz, reference.xyz, subsequence=True)
        warpings.append(warping)
        fits = partial_fits(warping, members)
        roles.append("partial" if fits else "outlier")
        reasons.append(None if fits else f"the part it matches best is {warping.rms * 1000:.1f} mm RMS away")
        costs.append(warping.cost)
    for prepared, warping in zip([*full, *parts_in], warpings, strict=True):
        on_reference = warping.query_mean_on_reference(prepared.values, m)
        tcp.append(on_reference[:, prepared.n_joints:prepared.n_joints + 3])
        rows.append(_model_values(on_reference, reference, prepared.n_joints, cartesian))
    used = [r for r, role in zip(rows, roles, strict=True) if role != "outlier"]
    alignment_ms = (time.perf_counter() - started) * 1000
    started = time.perf_counter()
    n_joints = len(names)
    kinds = ("rotation",) * 3 if cartesian else ("joint",) * n_joints
    regularisation = np.array([REGULARISATION[k] for k in kinds])
    positions = [p for p, role in zip(tcp, roles, strict=True) if role != "outlier"]
    mean_path = fit_mean_path(reference.times, positions, used, regularisation, method)
    model_ms = (time.perf_counter() - started) * 1000
    parts = tuple(uncertain_parts(mean_path))
    mean_demo = _mean_demonstration(mean_path, reference, cartesian, roles, reasons, everything)
    learned = learn(mean_demo, parameters, model, scene, name=name or demos[aligned_set.reference].source.stem)
    sources = tuple({"path": str(d.source), "sha256": d.sha256, "role": role, "cost_mm": round(cost * 1000, 3)}
                    for d, role, cost in zip(everything, roles, costs, strict=True))
    # A dt of its own resamples the mean path, and τ becomes the last whole period: the parts on that clock.
    scale = learned.motion.duration / float(mean_path.times[-1])
    parts = tuple(dataclasses.replace(p, start_s=p.start_s * scale, end_s=p.end_s * scale) for p in parts)
    motion = dataclasses.replace(
        learned.motion, demonstrations=sources, uncertain_parts=tuple(p.to_dict() for p in parts),
        parameters={**learned.motion.parameters, "model": method, "n_components": mean_path.n_components})
    learned = dataclasses.replace(learned, motion=motion)
    return SeveralResult(learned, mean_path, tuple(tcp), tuple(roles), np.array(costs), parts, alignment_ms, model_ms)


@dataclass(frozen=True, eq=False)
class _Prepared:
    times: np.ndarray
    values: np.ndarray  # (n, n_joints + 7): joints, TCP x y z, qw qx qy qz
    n_joints: int

    @property
    def xyz(self) -> np.ndarray:
        return self.values[:, self.n_joints:self.n_joints + 3]

    @property
    def orientation(self) -> np.ndarray:
        return self.values[:, self.n_joints + 3:]


def _prepared(demo: Demonstration, model: RobotModel | None, scene: Scene | None) -> _Prepared:
    """The demonstration at 100 Hz with its TCP poses."""
    if demo.duration < 2 * ALIGN_PERIOD_S:
        raise InputError(f"{demo.source}: {demo.duration:.3f} s is too short to align; a demonstration needs at least "
                         f"{2 * ALIGN_PERIOD_S:.2f} s")
    regular = resample(demo, ALIGN_PERIOD_S)
    poses = _tcp_path(regular, model, scene)
    if poses is None:
        raise InputError(f"{demo.source} has no /tcp_pose; name the robot (command line: --robot) so the TCP path can be "
                         "computed by FK: demonstrations are aligned on their TCP paths")
    return _Prepared(regular.times, np.column_stack([regular.positions, poses[:, :3], quat.continuous(poses[:, 3:])]),
                     len(demo.joint_names))


def _model_values(values: np.ndarray, reference: _Prepared, n_joints: int, cartesian: bool) -> np.ndarray:
    """What the values' model is fitted to, on the reference's samples: the joints (M, n_joints) [rad], or for
    the Cartesian formulation the rotation vector from the reference's orientation (M, 3) [rad] (the position
    has its own model)."""
    if not cartesian:
        return values[:, :n_joints]
    q = values[:, n_joints + 3:]
    q_ref = reference.orientation
    hit = np.all(np.isfinite(q), axis=1)
    rotation = np.full((len(q), 3), np.nan)
    if np.any(hit):
        q_hit = np.where((np.sum(q[hit] * q_ref[hit], axis=1) < 0)[:, None], -q[hit], q[hit])  # one hemisphere
        rotation[hit] = quat.log(quat.multiply(quat.conjugate(q_ref[hit]), quat.normalise(q_hit)))
    return rotation


def _mean_demonstration(path: MeanPath, reference: _Prepared, cartesian: bool, roles: list[str],
                        reasons: list[str | None], demos: list[Demonstration]) -> Demonstration:
    """The mean path as one demonstration for `learning.learn` (joints; Cartesian: the TCP pose, and the
    reference's joints for the IK branch)."""
    source = demos[roles.index("reference")]
    kept = sum(r != "outlier" for r in roles)
    notes = [f"the mean of {kept} aligned demonstrations ({path.model.upper()}, {path.n_components} components)"]
    for demo, role, reason in zip(demos, roles, reasons, strict=True):
        if role == "outlier":
            notes.append(f"{demo.source.name} left out: {reason}; it is not the same motion, or was demonstrated very "
                         "differently")
    if cartesian:
        orientation = quat.normalise(quat.multiply(reference.orientation, quat.exp(path.mean)))
        positions, pose = reference.values[:, :reference.n_joints], np.column_stack([path.position, orientation])
    else:
        positions, pose = path.mean, None
    return Demonstration(path.times.copy(), np.array(positions), source.joint_names, source.source, source.sha256,
                         pose, None, source.robot, tuple(notes))
