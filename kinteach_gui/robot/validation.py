"""Prove a joint plan safe: limits, workspace, self- and scene collision, at and between samples.

Between two samples the robot moves along the straight joint-space segment (the controllers
interpolate linearly). For each pair of objects that must keep apart, with distance ``d`` at
a checked configuration, the pair's motion bound (`CollisionPair.weights` · |Δq|, summed
along the path) says how far along the plan they provably cannot close the gap ``d −
clearance``: the checker jumps there and measures again (conservative advancement). A gap
smaller than one segment's bound is searched inside the segment the same way. Nothing
between samples is assumed; a pair is certified over the whole plan or reported at the first
configuration where it comes closer than the required clearance.
"""

from __future__ import annotations

import enum
import hashlib
import time
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.robot.collision import CollisionPair, CollisionWorld
from kinteach_gui.robot.kinematics import joint_frames
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene


class ViolationKind(str, enum.Enum):
    JOINT_LIMIT = "joint_limit"
    VELOCITY = "velocity"
    ACCELERATION = "acceleration"
    WORKSPACE = "workspace"
    SELF_COLLISION = "self_collision"
    SCENE_COLLISION = "scene_collision"


@dataclass(frozen=True)
class ValidationOptions:
    """What counts as safe.

    Attributes
    ----------
    joint_margin_rad : float
        Keep this far inside the position limits [rad].
    clearance_m : float
        Objects that must not touch keep at least this gap [m] (robot model error, tracking error).
    tool_clearance_m : float or None
        The gap between the tool and the scene, when it must be larger than ``clearance_m``
        (a compliant motion's tube around the TCP path) [m]; None: ``clearance_m``.
    resolution_m : float
        Gaps within this much of ``clearance_m`` count as a violation rather than being refined
        forever [m].
    find_all : bool
        Report the first violation of every joint/pair and kind, not only the first overall.
    escape_start : bool
        The plan starts where the arm stands (a jog, the approach to a plan): a pair already closer
        than its clearance at the first sample, or a joint already inside its margin, passes if it
        never comes any closer (to within `ESCAPE_SLACK_M`) than it starts. The way out of a tight
        spot; every other pair and joint keeps its full clearance and margin.
    speed_limit : float
        The share (0, 1] of each joint's rated velocity and acceleration limits a plan may use (the
        cell's speed limit, set by its safety administrator).
    contact : (str, str) or None
        The scene's declared contact (a tool shape's name, the surface's), for a motion that
        presses on it (rule 7): that pair is not checked, and the tool's other shapes keep
        ``clearance_m`` from that surface (not ``tool_clearance_m``: the motion's tube reaches
        into the surface along the tool axis, where the force controller bounds it). None: every
        pair keeps its clearance.
    contact_whole_tool : bool
        With ``contact``: no tool shape is checked against the surface. A pressing motion's watch
        while it runs: the surface may lie lower than the cell's model says, by as much as the
        controller's approach may travel to find it (its force limit and travel bound it there).
    """

    joint_margin_rad: float = 0.01
    clearance_m: float = 0.005
    resolution_m: float = 1e-4
    find_all: bool = False
    tool_clearance_m: float | None = None
    escape_start: bool = False
    speed_limit: float = 1.0
    contact: tuple[str, str] | None = None
    contact_whole_tool: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.speed_limit, (int, float)) and 0.0 < self.speed_limit <= 1.0):
            raise InputError(f"the speed limit is a share in (0, 1] of the rated joint limits, got {self.speed_limit!r}")
        for name in ("joint_margin_rad", "clearance_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0.0):
                raise InputError(f"{name} must be a finite number ≥ 0, got {value!r}")

    def clearance_for(self, pair: CollisionPair) -> float:
        """The gap ``pair`` must keep [m]."""
        tool_to_scene = pair.a.kind == "tool" and pair.b.kind == "scene"
        if tool_to_scene and self.contact is not None and pair.b.name == self.contact[1]:
            return self.clearance_m
        return self.tool_clearance_m if tool_to_scene and self.tool_clearance_m is not None else self.clearance_m

    def in_contact(self, pair: CollisionPair) -> bool:
        """Whether ``pair`` is the declared contact, the one pair a pressing motion does not keep apart."""
        if self.contact is None or pair.b.name != self.contact[1]:
            return False
        return pair.a.kind == "tool" if self.contact_whole_tool else pair.a.name == f"tool:{self.contact[0]}"


#: How much closer than it started a pair may come on an escaping move [m] (rounding of the distance solver).
ESCAPE_SLACK_M = 1e-6


@dataclass(frozen=True)
class Violation:
    """One reason the plan is unsafe. ``sample`` is the index before the event when ``between_samples``."""

    kind: ViolationKind
    sample: int
    time: float
    message: str
    joint: str | None = None
    pair: tuple[str, str] | None = None
    distance_m: float | None = None  # negative: penetration depth
    point: tuple[float, float, float] | None = None  # world [m]
    between_samples: bool = False
    deepest_m: float | None = None  # a collision: the smallest gap after its first contact, in that segment

    def to_dict(self) -> dict:
        return {
            "kind": self.kind.value, "sample": self.sample, "time": round(self.time, 6), "message": self.message,
            "joint": self.joint, "pair": list(self.pair) if self.pair else None,
            "distance_m": None if self.distance_m is None else round(self.distance_m, 6),
            "point": None if self.point is None else [round(v, 6) for v in self.point],
            "between_samples": self.between_samples,
            "deepest_m": None if self.deepest_m is None else round(self.deepest_m, 6),
        }


@dataclass(frozen=True)
class Certificate:
    """Proof of a passing check: exactly this plan, this robot model, this scene, these options."""

    plan_sha256: str
    robot: str
    robot_sha256: str
    scene_sha256: str
    options: ValidationOptions

    @property
    def digest(self) -> str:
        text = f"{self.plan_sha256}|{self.robot}|{self.robot_sha256}|{self.scene_sha256}|{self.options}"
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def safety_sha256(self) -> str:
        """The checksum of the safety settings it was checked under (`safety_digest`)."""
        return safety_digest(self.scene_sha256, self.options)


def safety_digest(scene_sha256: str, options: ValidationOptions) -> str:
    """sha256 of a cell's safety settings: its scene and what counts as safe there (clearance, joint
    margin, speed limit). Shown in the status bar and carried by every certificate, so that a
    person can see which settings a plan was checked under. Per-check switches (``find_all``,
    ``escape_start``, a compliant motion's tube) are not settings of the cell and are left out."""
    text = (f"{scene_sha256}|clearance_m={options.clearance_m!r}|joint_margin_rad={options.joint_margin_rad!r}"
            f"|speed_limit={options.speed_limit!r}|resolution_m={options.resolution_m!r}")
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class ValidationReport:
    """The verdict. ``violations`` are sorted by time; ``time_scale`` ≥ 1 is the factor by which the
    plan must be slowed down to meet the velocity and acceleration limits. For a plan that passes,
    ``min_clearance_m`` is a proven lower bound of the smallest gap between any pair over the whole
    plan (between samples too); for one that fails, each pair is followed only to its first
    violation, so it is the smallest gap found, not a bound. The smallest gap actually measured is
    ``stats["min_clearance_measured_m"]``."""

    violations: tuple[Violation, ...]
    min_clearance_m: float
    min_clearance_pair: tuple[str, str] | None
    min_clearance_time: float | None
    time_scale: float
    certificate: Certificate | None
    stats: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.violations

    @property
    def first_violation(self) -> Violation | None:
        return self.violations[0] if self.violations else None

    def to_dict(self) -> dict:
        return {
            "ok": self.ok,
            "first_violation": self.first_violation.to_dict() if self.first_violation else None,
            "violations": [v.to_dict() for v in self.violations],
            "min_clearance_m": None if not np.isfinite(self.min_clearance_m) else round(self.min_clearance_m, 6),
            "min_clearance_pair": list(self.min_clearance_pair) if self.min_clearance_pair else None,
            "min_clearance_time": self.min_clearance_time,
            "time_scale": round(self.time_scale, 4),
            "certificate": self.certificate.digest if self.certificate else None,
            "stats": self.stats,
        }


class _PairDistance:
    """Signed distance of one pair at given object poses, with coal's cached solver."""

    def __init__(self, pair: CollisionPair) -> None:
        self.pair = pair
        self._solve = coal.ComputeDistance(pair.a.shape, pair.b.shape)
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()

    def __call__(self, pose_a, pose_b) -> tuple[float, np.ndarray]:
        self._result.clear()
        d = self._solve(coal.Transform3s(*pose_a), coal.Transform3s(*pose_b), self._request, self._result)
        return float(d), self._result.getNearestPoint1()


class PlanValidator:
    """Validates plans for one robot in one scene (build once, reuse for every edit of a goal)."""

    def __init__(self, model: RobotModel, scene: Scene, options: ValidationOptions | None = None) -> None:
        self.model = model
        self.scene = scene
        self.options = options or ValidationOptions()
        self.world = CollisionWorld(model, scene, clearance_m=self.options.clearance_m)
        self._distances = [_PairDistance(p) for p in self.world.pairs if not self.options.in_contact(p)]
        self._pin_data = model.pin_model.createData()
        flange = model.joint_T_flange @ scene.flange_T_tcp
        self._joint_T_tcp = flange
        self._tcp_reach = self.world._chain_length[:, model.flange_joint] + np.linalg.norm(flange[:3, 3])
        self._tcp_reach[[k for k in range(model.dof) if k not in self.world._ancestors(model.flange_joint)]] = 0.0

    # ------------------------------------------------------------------ entry
    def validate(self, plan: JointPlan) -> ValidationReport:
        """Check ``plan`` (joints in any order, matched by name) and return the verdict."""
        started = time.perf_counter()
        plan = plan.in_order(self.model.joint_names)
        t, q = plan.times, plan.positions
        violations: list[Violation] = []
        violations += self._limits(t, q)
        time_scale, rate_violations = self._rates(t, q)
        violations += rate_violations
        rotation, position = joint_frames(self.model, q, self.world.world_T_base)
        abs_dq = np.abs(np.diff(q, axis=0))
        if self.scene.workspace is not None:
            violations += self._workspace(t, q, rotation, position, abs_dq)
        stats = {"pairs": len(self._distances), "distance_queries": 0, "refined_segments": 0}
        clearance = [np.inf, None, None]
        lower = [np.inf, None, None]
        for pair_distance in self._distances:
            found = self._pair(pair_distance, t, q, rotation, position, abs_dq, stats, clearance, lower)
            if found is not None:
                violations.append(found)
        # Earliest first; at the same instant, the kind listed first, then the deepest penetration.
        violations.sort(key=lambda v: (v.time, list(ViolationKind).index(v.kind), v.distance_m if v.distance_m is not None else 0.0))
        if not self.options.find_all:
            violations = violations[:1]
        else:  # a link of several convex pieces: one violation per link pair and kind, the first
            first: dict[tuple, Violation] = {}
            for v in violations:
                first.setdefault((v.kind, v.joint, v.pair), v)
            violations = list(first.values())
        certificate = None
        if not violations:
            certificate = Certificate(plan.digest(), self.model.id, self.model.digest, self.scene.digest, self.options)
        stats["samples"] = len(t)
        stats["seconds"] = round(time.perf_counter() - started, 6)
        stats["min_clearance_measured_m"] = None if not np.isfinite(clearance[0]) else round(float(clearance[0]), 6)
        stats["min_clearance_measured_pair"] = list(clearance[1]) if clearance[1] else None
        # The gap reported is the proven one: never above the true smallest gap (the measured one can be).
        return ValidationReport(tuple(violations), min(lower[0], clearance[0]), lower[1] or clearance[1],
                                lower[2] if lower[1] else clearance[2], time_scale, certificate, stats)

    # ----------------------------------------------------------- limits
    def _limits(self, t: np.ndarray, q: np.ndarray) -> list[Violation]:
        margin = self.options.joint_margin_rad
        low, high = self.model.lower + margin, self.model.upper - margin
        if self.options.escape_start:  # a joint inside its margin may move only away from its limit
            low, high = np.minimum(low, q[0]), np.maximum(high, q[0])
        out = []
        for j, name in enumerate(self.model.joint_names):
            outside = (q[:, j] < low[j]) | (q[:, j] > high[j])
            if np.any(outside):
                i = int(np.argmax(outside))
                out.append(Violation(
                    ViolationKind.JOINT_LIMIT, i, float(t[i]),
                    f"{name} reaches {q[i, j]:.4f} rad at t = {t[i]:.3f} s; allowed "
                    f"[{low[j]:.4f}, {high[j]:.4f}] rad (limits less a {margin} rad margin)",
                    joint=name, distance_m=None,
                ))
                if not self.options.find_all:
                    break
        return out

    def _rates(self, t: np.ndarray, q: np.ndarray) -> tuple[float, list[Violation]]:
        share = self.options.speed_limit
        velocity_limits, acceleration_limits = share * self.model.velocity_limits, share * self.model.acceleration_limits
        dt = np.diff(t)
        velocity = np.diff(q, axis=0) / dt[:, None]
        v_ratio = np.abs(velocity) / velocity_limits
        scale = float(np.max(v_ratio)) if len(v_ratio) else 0.0
        out = []
        if len(t) >= 3:
            acceleration = np.diff(velocity, axis=0) / ((t[2:] - t[:-2]) / 2)[:, None]
            a_ratio = np.abs(acceleration) / acceleration_limits
            scale = max(scale, float(np.sqrt(np.max(a_ratio))))
        else:
            a_ratio = np.zeros((0, self.model.dof))
        cell_limit = f" (the cell's speed limit, {share:.0%} of rated)" if share < 1.0 else ""
        for kind, ratio, offset, limits, unit in (
            (ViolationKind.VELOCITY, v_ratio, 0, velocity_limits, "rad/s"),
            (ViolationKind.ACCELERATION, a_ratio, 1, acceleration_limits, "rad/s²"),
        ):
            over = ratio > 1.0 + 1e-9
            if np.any(over):
                i, j = (int(v) for v in np.argwhere(over)[0])
                value = ratio[i, j] * limits[j]
                out.append(Violation(
                    kind, i + offset, float(t[i + offset]),
                    f"{self.model.joint_names[j]} {kind.value} {value:.3f} {unit} at t = {t[i + offset]:.3f} s exceeds "
                    f"{limits[j]:.3f} {unit}{cell_limit}; slowing the plan down by {scale:.2f}× (τ × {scale:.2f}) satisfies all limits",
                    joint=self.model.joint_names[j],
                ))
        return max(1.0, scale), out

    def _frames_at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`joint_frames` layout for one configuration, through Pinocchio (cheaper for a single q)."""
        pin.forwardKinematics(self.model.pin_model, self._pin_data, q)
        base = self.world.world_T_base
        n = self.model.dof
        rotation, position = np.empty((n, 3, 3, 1)), np.empty((n, 3, 1))
        for j in range(n):
            pose = base @ self._pin_data.oMi[j + 1].homogeneous
            rotation[j, :, :, 0] = pose[:3, :3]
            position[j, :, 0] = pose[:3, 3]
        return rotation, position

    def clearance_at(self, q: np.ndarray) -> tuple[float, tuple[str, str] | None]:
        """The smallest gap [m] (negative: penetration) between any pair that must keep apart, at one
        configuration ``q`` (n_joints,) in the model's order, and that pair."""
        rotation, position = self._frames_at(np.asarray(q, dtype=float))
        best, best_pair = np.inf, None
        world = self.world
        for pair_distance in self._distances:
            pair = pair_distance.pair
            d, _ = pair_distance(world.object_pose(pair.a, rotation, position, 0), world.object_pose(pair.b, rotation, position, 0))
            if d < best:
                best, best_pair = d, pair.names
        return best, best_pair

    # -------------------------------------------------------- workspace
    def _tcp_points(self, rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
        j = self.model.flange_joint
        offset = self._joint_T_tcp[:3, 3]
        return (position[j] + np.einsum("abn,b->an", rotation[j], offset)).T

    def _workspace(self, t, q, rotation, position, abs_dq) -> list[Violation]:
        workspace = self.scene.workspace
        points = self._tcp_points(rotation, position)
        margin = workspace.margin(points)
        outside = margin < 0
        if np.any(outside):
            i = int(np.argmax(outside))
            return [Violation(ViolationKind.WORKSPACE, i, float(t[i]),
                              f"the tool centre point leaves the {workspace.type} workspace at t = {t[i]:.3f} s "
                              f"by {-margin[i] * 1000:.1f} mm", distance_m=float(margin[i]), point=tuple(points[i]))]
        bound = abs_dq @ self._tcp_reach
        for i in np.nonzero(margin[:-1] + margin[1:] < bound)[0]:
            def margin_at(s: float, i: int = int(i)) -> tuple[float, np.ndarray]:
                r, p = self._frames_at(q[i] + s * (q[i + 1] - q[i]))
                point = self._tcp_points(r, p)
                return float(workspace.margin(point)[0]), point[0]

            failed = _advance_in_segment(margin_at, float(margin[i]), float(bound[i]), 0.0, self.options.resolution_m)[0]
            if failed is not None:
                s, value, point = failed
                when = float(t[i] + s * (t[i + 1] - t[i]))
                return [Violation(ViolationKind.WORKSPACE, int(i), when,
                                  f"the tool centre point leaves the {workspace.type} workspace between samples {i} "
                                  f"and {i + 1} (t = {when:.3f} s)", distance_m=value, point=tuple(point), between_samples=True)]
        return []

    # ---------------------------------------------------------- collision
    def _pair(self, pair_distance: _PairDistance, t, q, rotation, position, abs_dq, stats, clearance,
              lower) -> Violation | None:
        """The pair's first violation along the plan, or None.

        ``clearance`` [gap, pair, t] keeps the smallest gap measured; ``lower`` [gap, pair, t] the
        smallest gap proven: the gap changes by at most the pair's motion bound, so between two
        points measured d₁ and d₂ apart by a bound Δ it is at least (d₁ + d₂ − Δ) / 2.
        """
        pair = pair_distance.pair
        world = self.world
        need = self.options.clearance_for(pair)
        bound = abs_dq @ pair.weights
        travelled = np.concatenate([[0.0], np.cumsum(bound)])
        last = len(t) - 1

        def prove(gap: float, when: float) -> None:
            if gap < lower[0]:
                lower[:] = [gap, pair.names, when]

        i, previous = 0, None
        while True:
            d, point = pair_distance(world.object_pose(pair.a, rotation, position, i), world.object_pose(pair.b, rotation, position, i))
            stats["distance_queries"] += 1
            if d < clearance[0]:
                clearance[:] = [d, pair.names, float(t[i])]
            if previous is None:
                prove(d, float(t[i]))
                if self.options.escape_start and d <= need + self.options.resolution_m:
                    need = d - self.options.resolution_m - ESCAPE_SLACK_M  # no closer than it starts
            else:
                j, d_j, lead = previous  # from sample j (or a point `lead` before i) to here
                prove(min(d, d_j, (d + d_j - (travelled[i] - travelled[j] - lead)) / 2), float(t[i]))
            if d <= need + self.options.resolution_m:
                return self._collision(pair, i, float(t[i]), d, point, False, need=need)
            if i == last:
                return None
            reach = int(np.searchsorted(travelled, travelled[i] + (d - need), side="left")) - 1
            if reach >= last:
                prove(d - (travelled[last] - travelled[i]), float(t[last]))
                return None
            if reach > i:
                previous = (i, d, 0.0)
                i = reach
                continue
            stats["refined_segments"] += 1

            def distance_at(s: float, i: int = i) -> tuple[float, np.ndarray]:
                r, p = self._frames_at(q[i] + s * (q[i + 1] - q[i]))
                stats["distance_queries"] += 1
                return pair_distance(world.object_pose(pair.a, r, p, 0), world.object_pose(pair.b, r, p, 0))

            def prove_in(gap: float, s: float, i: int = i) -> None:
                prove(gap, float(t[i] + s * (t[i + 1] - t[i])))

            failed, last_s, last_value = _advance_in_segment(distance_at, d, float(bound[i]), need, self.options.resolution_m,
                                                              prove_in)
            if failed is not None:
                # The first point closer than required is the violation; how deep the pair gets after it in the
                # segment is said too (a 9-point scan of the rest).
                s0, value, where = failed
                scan = [(s, *distance_at(s)) for s in np.linspace(s0, 1.0, 9)[1:]]
                deepest = min([value, *(v for _, v, _ in scan)])
                when = float(t[i] + s0 * (t[i + 1] - t[i]))
                if deepest < clearance[0]:
                    clearance[:] = [deepest, pair.names, when]
                prove(deepest, when)
                return self._collision(pair, i, when, value, where, True, deepest, need=need)
            # The rest of the segment after the last point measured in it leads to sample i + 1.
            previous = (i, last_value, float(bound[i]) * last_s)
            i += 1

    def _collision(self, pair: CollisionPair, sample: int, when: float, d: float, point, between: bool,
                   deepest: float | None = None, need: float | None = None) -> Violation:
        kind = ViolationKind.SELF_COLLISION if pair.is_self else ViolationKind.SCENE_COLLISION
        need = self.options.clearance_for(pair) if need is None else need
        required = (need + self.options.resolution_m) * 1000
        # Enough digits that the distance and the requirement never print as the same number.
        digits = next((n for n in range(2, 7) if f"{d * 1000:.{n}f}" != f"{required:.{n}f}"), 6)
        escaping = need < self.options.clearance_for(pair)
        demand = (f"they start {required:.{digits}f} mm apart, closer than the "
                  f"{self.options.clearance_for(pair) * 1000:g} mm clearance: a move out of a tight spot may not bring "
                  f"them closer" if escaping else f"more than {required:.{digits}f} mm required")
        what = (f"penetrate by {-d * 1000:.1f} mm" if d < 0
                else f"come within {d * 1000:.{digits}f} mm of each other ({demand})")
        where = f"between samples {sample} and {sample + 1}" if between else f"at sample {sample}"
        after = ""
        if deepest is not None and deepest < d - 1e-4:
            after = f"; then {f'{-deepest * 1000:.1f} mm into each other' if deepest < 0 else f'{deepest * 1000:.2f} mm apart'}"
        return Violation(kind, sample, when, f"{pair.a.name} and {pair.b.name} {what} {where} (t = {when:.3f} s){after}",
                         pair=pair.names, distance_m=d, point=tuple(float(v) for v in point), between_samples=between,
                         deepest_m=d if deepest is None else deepest)


def _advance_in_segment(value_at, start_value: float, bound: float, need: float, resolution: float, prove=None):
    """Conservative advancement along one segment s ∈ [0, 1].

    ``value_at(s) -> (value, point)`` is a clearance-like quantity that changes by at most
    ``bound`` over the whole segment. Returns ``(failed, s, value)``: ``failed`` is None when
    the value provably stays above ``need``, else ``(s, value, point)`` at the first point
    found where it does not (or comes within ``resolution`` of it); ``s`` and ``value`` are
    the last point measured. ``prove(gap, s)`` (optional) is told a lower bound of the value
    between consecutive points measured.
    """
    s, value = 0.0, start_value
    point = None
    while True:
        gap = value - need
        if gap <= resolution:
            if point is None:
                value, point = value_at(s)
            return (s, value, point), s, value
        step = gap / bound if bound > 0 else 1.0
        if s + step >= 1.0:
            return None, s, value
        previous, s = value, s + step
        value, point = value_at(s)
        if prove is not None:
            prove(min(value, previous, (value + previous - bound * step) / 2), s)


def validate_plan(plan: JointPlan, model: RobotModel, scene: Scene, options: ValidationOptions | None = None) -> ValidationReport:
    """Convenience: build a `PlanValidator` and check one plan."""
    return PlanValidator(model, scene, options).validate(plan)

