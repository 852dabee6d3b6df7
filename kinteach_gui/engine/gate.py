"""The validation gate: the only way a plan becomes something the engine will stream.

`Gate.check` brings a plan into the robot model's joint order once, validates that, and on a
pass issues a `CertifiedPlan`: an immutable object owning read-only copies of the checked
samples, sealed (HMAC with a secret of this gate) over the samples, the robot model, the scene,
the validation options, the kind of motion, its compliance limits and the STOP epoch of the
check. `Gate.admit` takes a copy of the samples for the engine's private use and verifies the
seal on that copy: what runs is bit for bit what was checked, by this gate, since the last
STOP. A forged object, a plan changed after the check (even through ``setflags``), a
certificate of another gate or an older epoch are refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import os
import threading
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import EngineRefused, InputError, ValidationFailed
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.engine.events import RunKind
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene
from kinteach_gui.robot.validation import Certificate, PlanValidator, ValidationOptions, ValidationReport, safety_digest

#: Rule 7: the largest tube a compliant motion may be certified with [m].
MAX_TUBE_M = 0.1
#: Rule 7: TCP speed limit while a person may be in contact [m/s].
MAX_CONTACT_SPEED = 0.25
#: Moves that start where the arm stands and may lead it out of a tight spot (`ValidationOptions.escape_start`):
#: a pair closer than the clearance, or a joint inside its margin, there may move only away. A plan may not.
ESCAPING_KINDS = frozenset({RunKind.APPROACH, RunKind.MOVE})


@dataclass(frozen=True, slots=True)
class CompliantLimits:
    """What bounds a compliant motion (rule 7 of docs/safety.md).

    Attributes
    ----------
    tube_m : float [m]
        The TCP stays within this distance of the certified path (≤ `MAX_TUBE_M`).
    max_force_n, max_torque_nm : float [N, N m]
        Limits of the measured wrench on the tool.
    max_speed_mps : float [m/s]
        TCP speed limit (≤ `MAX_CONTACT_SPEED`).
    stiffness : (6,) tuple
        Cartesian stiffness [N/m ×3, N m/rad ×3] in the world frame.
    """

    tube_m: float = 0.05
    max_force_n: float = 60.0
    max_torque_nm: float = 10.0
    max_speed_mps: float = MAX_CONTACT_SPEED
    stiffness: tuple[float, ...] = (1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0)

    def __post_init__(self) -> None:
        checks = (("tube_m", self.tube_m, MAX_TUBE_M), ("max_speed_mps", self.max_speed_mps, MAX_CONTACT_SPEED),
                  ("max_force_n", self.max_force_n, 200.0), ("max_torque_nm", self.max_torque_nm, 15.0))
        for name, value, top in checks:
            if not (np.isfinite(value) and 0 < value <= top):
                raise InputError(f"{name} must be in (0, {top}], got {value}")
        stiffness = tuple(float(v) for v in self.stiffness)
        if len(stiffness) != 6 or not all(np.isfinite(v) and 0 < v <= 1e4 for v in stiffness):
            raise InputError(f"the stiffness needs 6 values in (0, 1e4] (N/m ×3, N m/rad ×3), got {self.stiffness}")
        object.__setattr__(self, "stiffness", stiffness)


#: The bounds a plan that presses is checked and run with when its caller names none (rule 7): a 50 mm tube (room for
#: the approach's 30 mm beyond the path), 60 N, 10 N m, 0.25 m/s.
PRESSING_LIMITS = CompliantLimits(tube_m=0.05, max_force_n=60.0, max_torque_nm=10.0)


def compliant_options(options: ValidationOptions, scene: Scene, limits: CompliantLimits | None,
                      presses: bool) -> ValidationOptions:
    """What ``options`` become for a compliant motion with ``limits`` (its tool keeps its tube's radius more from
    the scene) that presses (``presses``: the scene's declared contact, the one pair it does not keep apart)."""
    if presses:
        options = dataclasses.replace(options, contact=scene.contact)
    if limits is None:
        return options
    return dataclasses.replace(options, tool_clearance_m=options.clearance_m + limits.tube_m)


def check_pressing(plan: JointPlan, scene: Scene, limits: CompliantLimits | None) -> None:
    """Refuse a plan that presses (it has a contact force) where it cannot be checked: without compliance limits,
    in a scene that declares no contact, or asking for more force than its limits allow."""
    if plan.force is None:
        return
    if limits is None:
        raise InputError("this plan presses on a surface (it has a contact force): check it as a compliant motion, "
                         "with compliance limits")
    if scene.contact is None:
        raise ValidationFailed(f"this plan presses on a surface, but the scene {scene.name!r} declares no contact; "
                               "add contact: {tool: <a tool shape>, surface: <table or an obstacle>} to it")
    peak = float(np.max(plan.force))
    if peak > limits.max_force_n:
        raise ValidationFailed(f"this plan presses with up to {peak:.1f} N, more than its limit of {limits.max_force_n:g} N")


@dataclass(frozen=True, eq=False, slots=True)
class CertifiedPlan:
    """A plan that passed the gate. Only `Gate.check` makes one that `Gate.admit` accepts.

    Attributes
    ----------
    plan : JointPlan
        In the robot model's joint order: exactly what the engine streams.
    certificate : Certificate
    kind : RunKind
    epoch : int
        The STOP epoch of the check; a later STOP voids it.
    limits : CompliantLimits or None
        Set for a compliant motion (`RunKind.COMPLIANT`).
    seal : str
    """

    plan: JointPlan
    certificate: Certificate
    kind: RunKind
    epoch: int
    limits: CompliantLimits | None
    seal: str

    @property
    def start(self) -> np.ndarray:
        return self.plan.positions[0]


@dataclass(frozen=True, slots=True)
class Verdict:
    """The gate's answer: the validator's report, and the certified plan when it passed."""

    report: ValidationReport
    certified: CertifiedPlan | None

    @property
    def ok(self) -> bool:
        return self.certified is not None


class Gate:
    """Certifies plans for one robot model in one scene; safe to call from any thread (one check at a time:
    a validator's kinematics and collision solvers keep state)."""

    def __init__(self, model: RobotModel, scene: Scene, options: ValidationOptions | None = None) -> None:
        self.model = model
        self.scene = scene
        self.validator = PlanValidator(model, scene, options)
        self._escaping = PlanValidator(model, scene, dataclasses.replace(self.validator.options, escape_start=True))
        self._secret = os.urandom(32)
        self._lock = threading.Lock()

    def check(self, plan: JointPlan, epoch: int, kind: RunKind = RunKind.PLAN,
              limits: CompliantLimits | None = None) -> Verdict:
        """Validate ``plan`` (joints in any order, matched by name); certify it on a pass.

        A compliant motion (``limits`` given) keeps its tool clear of the scene by its tube radius
        on top of the usual clearance, so an excursion within the tube cannot reach the scene;
        its links are watched while it runs (`CompliantTracker`).
        """
        if (kind is RunKind.COMPLIANT) != (limits is not None):
            raise InputError("a compliant motion needs its limits, and only a compliant motion has them")
        check_pressing(plan, self.scene, limits)
        ordered = plan.in_order(self.model.joint_names)
        options = self._options(limits, kind, plan.force is not None)
        if limits is not None:
            report = PlanValidator(self.model, self.scene, options).validate(ordered)
        else:
            with self._lock:
                validator = self.validator if options == self.validator.options else self._escaping
                report = validator.validate(ordered)
        if not report.ok:
            return Verdict(report, None)
        seal = self._seal(report.certificate, kind, epoch, limits)
        return Verdict(report, CertifiedPlan(ordered, report.certificate, kind, epoch, limits, seal))

    @property
    def safety_sha256(self) -> str:
        """The checksum of the safety settings this gate checks under (`validation.safety_digest`)."""
        return safety_digest(self.scene.digest, self.validator.options)

    def clearance_at(self, q: np.ndarray, wait_s: float | None = None) -> tuple[float, tuple[str, str] | None] | None:
        """`PlanValidator.clearance_at` of the gate's validator (one query at a time); with ``wait_s``, None
        when a check holds the validator longer than that [s]."""
        if not self._lock.acquire(timeout=-1 if wait_s is None else wait_s):
            return None
        try:
            return self.validator.clearance_at(q)
        finally:
            self._lock.release()

    def admit(self, certified: CertifiedPlan, epoch: int) -> tuple[JointPlan, CompliantLimits | None]:
        """The engine's private copies of ``certified``'s samples and limits, verified against its seal.

        Everything that is sealed is rebuilt here from plain numbers and checked: the samples
        (converted to float64 once; that very copy is digested and streamed), the limits, and
        the certificate itself (recomputed from this gate's robot model, scene and options). An
        object that only looks like a certified plan cannot pass.
        """
        if type(certified) is not CertifiedPlan or type(certified.plan) is not JointPlan:
            raise ValidationFailed("this plan was not checked; run Check and execute the plan it certified")
        if type(certified.kind) is not RunKind or type(certified.epoch) is not int or certified.epoch != epoch:
            raise EngineRefused("STOP was pressed after this plan was checked; check it again before running it")
        plan = certified.plan
        names = tuple(str(n) for n in plan.joint_names)
        if names != self.model.joint_names:
            raise ValidationFailed("the plan's joints are not in the robot's order; check it again")
        times = np.array(plan.times, dtype=np.float64, copy=True)
        positions = np.array(plan.positions, dtype=np.float64, copy=True)
        force = None if plan.force is None else np.array(plan.force, dtype=np.float64, copy=True)
        try:
            limits = None if certified.limits is None else _rebuilt(certified.limits)
        except (InputError, TypeError, ValueError, AttributeError) as exc:
            raise ValidationFailed(f"the compliance limits changed after the check ({exc}); check it again") from None
        if certified.certificate.robot_sha256 != self.model.digest or certified.certificate.scene_sha256 != self.scene.digest:
            raise ValidationFailed("the certificate is for another robot model, scene or set of limits; check the plan again")
        digest = JointPlan.digest_of(names, times, positions, force)
        if digest != certified.certificate.plan_sha256:
            raise ValidationFailed("the plan changed after it was checked; check it again")
        expected = Certificate(digest, self.model.id, self.model.digest, self.scene.digest,
                               self._options(limits, certified.kind, force is not None))
        if not hmac.compare_digest(self._seal(expected, certified.kind, epoch, limits), str(certified.seal)):
            raise ValidationFailed("this plan was not certified by this robot's gate; check it again")
        return JointPlan(times, positions, names, force), limits

    def _options(self, limits: CompliantLimits | None, kind: RunKind, presses: bool = False) -> ValidationOptions:
        options = self.validator.options
        if kind in ESCAPING_KINDS:
            options = dataclasses.replace(options, escape_start=True)
        return compliant_options(options, self.scene, limits, presses)

    def watch_options(self) -> ValidationOptions:
        """The options a pressing motion is watched under while it runs: no tool shape against its declared surface
        (`ValidationOptions.contact_whole_tool`)."""
        return dataclasses.replace(self.validator.options, contact=self.scene.contact, contact_whole_tool=True)

    def _seal(self, certificate: Certificate, kind: RunKind, epoch: int, limits: CompliantLimits | None) -> str:
        text = f"{certificate.digest}|{kind.value}|{epoch}|{limits!r}"
        return hmac.new(self._secret, text.encode(), hashlib.sha256).hexdigest()


def _rebuilt(limits: CompliantLimits) -> CompliantLimits:
    """A private `CompliantLimits` from the plain numbers of ``limits`` (read once each)."""
    return CompliantLimits(float(limits.tube_m), float(limits.max_force_n), float(limits.max_torque_nm),
                           float(limits.max_speed_mps), tuple(float(v) for v in limits.stiffness))
