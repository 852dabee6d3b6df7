"""Cartesian DMP: position with classical or global spatial scaling, orientation as unit quaternions.

Position (3 dims, plus any extra channels) is a `JointDMP`. On a new start and goal the
forcing term is scaled

* ``"global"`` (default; Koutras & Doulgeri, RO-MAN 2020): by K_s = (‖g − y₀‖ / ‖g_d − y₀,d‖) R,
  R the minimum rotation taking the demonstrated direction onto the new one (``rotation_axis=
  "normal"``: the rotation whose axis is closest to the workbench normal z), so the whole path is
  moved by a similarity transform and axes with equal start and goal still generalise;
* ``"classical"`` (Ijspeert): per axis by (g − y₀)/(g_d − y₀,d), left at 1 where the demonstration
  did not move along an axis (where the classical formula divides by zero).

Both are continuous in the new start and goal: as ‖g − y₀‖ → 0 the scaled path shrinks to
nothing, and g = y₀ is that limit. A demonstration that ends (nearly) where it began gives no
direction: its start-to-goal distance is under `NO_DIRECTION_FRACTION` of its extent (per axis
for classical scaling), and its path is moved, not scaled (`scaling_note` says so).

Orientation models:

* ``"nonoscillating"`` (default; Koutras & Doulgeri): the orientation relative to the start,
  e = 2 log(q ∗ q̄₀) ∈ ℝ³, follows a linear DMP like a position, q = exp(e/2) ∗ q₀. Its error
  dynamics are linear, so a far goal is approached like a critically damped spring.
* ``"ude"`` (Ude et al. 2014): τη̇ = K·2 log(g ∗ q̄) − D η + K f(x), τq̇ = ½ η ∗ q, integrated
  on the sphere; nonlinear in the error, which shows for large rotations.

Poses are (x, y, z [m], qw, qx, qy, qz).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion import quaternions as quat
from kinteach_gui.motion import ude_orientation as ude
from kinteach_gui.motion.base import ridge_weights
from kinteach_gui.motion.demonstration import uniform_demo
from kinteach_gui.motion.joint_dmp import ALPHA_X, JointDMP, phase_rate

SCALINGS = ("global", "classical", "none")
#: A demonstration whose start-to-goal distance is less than this fraction of its path's extent
#: (its largest distance from the start) gives no direction to scale by: a new start and goal
#: move its path, unscaled. Global scaling divides by that distance: a closed loop with 1 mm net
#: travel would otherwise be blown up ×100 for a goal 10 cm away.
NO_DIRECTION_FRACTION = 0.1
ORIENTATIONS = ("nonoscillating", "ude")
ROTATION_AXES = ("minimal", "normal")


def poses_to_vectors(poses: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """(N, 7) poses → (N, 6): position and e = 2 log(q ∗ q̄₀), continuous past half a turn."""
    q = quat.continuous(poses[:, 3:7])
    return np.column_stack([poses[:, :3], quat.rotation_vectors(quat.multiply(q, quat.conjugate(q0)))])


def vectors_to_poses(vectors: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """(N, 6) → (N, 7) poses (inverse of `poses_to_vectors`)."""
    q = quat.multiply(quat.exp(vectors[:, 3:6] / 2.0), q0)
    return np.column_stack([vectors[:, :3], quat.continuous(q)])


def rotation_between(a: np.ndarray, b: np.ndarray, axis: str = "minimal", normal=(0.0, 0.0, 1.0)) -> np.ndarray:
    """A rotation (3, 3) taking direction a onto direction b.

    ``"minimal"``: the smallest such rotation (axis a × b). ``"normal"``: among all rotations
    taking a onto b, the one whose axis is closest to ``normal``.
    """
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    b = np.asarray(b, dtype=float) / np.linalg.norm(b)
    if axis == "minimal":
        k = np.cross(a, b)
    else:
        m = a - b  # valid axes are orthogonal to a − b; project the normal onto that plane
        n = np.asarray(normal, dtype=float)
        k = n - (n @ m) / (m @ m) * m if m @ m > 1e-18 else n
    if np.linalg.norm(k) < 1e-12:
        if a @ b > 0:
            return np.eye(3)
        k = np.cross(a, [1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.cross(a, [0.0, 1.0, 0.0])
    k = k / np.linalg.norm(k)
    pa, pb = a - (a @ k) * k, b - (b @ k) * k  # rotate about k: angle between the projections
    angle = math.atan2(np.cross(pa, pb) @ k, pa @ pb)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


#: A step of the start-relative rotation vector this many times longer than the rotation it stands for:
#: the demonstration passes close to a whole turn from its start while its axis changes. There the
#: vector is ill-defined (a small tilt swings it round), and reproductions go wrong: a 400° turn tilted
#: by 0.1 rad (step ratio 69) is reproduced 15° off; 350° tilted by 0.3 rad (ratio 15) within 0.07°.
WHOLE_TURN_RATIO = 30.0


def whole_turn_notes(times: np.ndarray, q: np.ndarray, e: np.ndarray) -> list[str]:
    """A note when orientations q (N, 4) pass near a whole turn from the start about a changing axis.

    times : (N,) [s]; e : (N, 3) [rad] their start-relative rotation vectors (`poses_to_vectors`).
    """
    steps = quat.angle_between(q[:-1], q[1:])
    moved = steps > 1e-7
    if not np.any(moved):
        return []
    ratio = np.zeros(len(steps))
    ratio[moved] = np.linalg.norm(np.diff(e, axis=0), axis=1)[moved] / steps[moved]
    worst = int(np.argmax(ratio))
    if ratio[worst] <= WHOLE_TURN_RATIO:
        return []
    return [f"the tool turns {np.degrees(np.linalg.norm(e[worst + 1])):.0f}° from its start at t = "
            f"{times[worst + 1] - times[0]:.2f} s about a changing axis, close to a whole turn: a rotation from the start "
            f"is ill-defined there (it swings {ratio[worst]:.0f}× faster than the tool turns), so the reproduction's "
            "orientation can be far off (see its orientation error); teach turns of less than a whole turn, or learn "
            "it as a joint motion"]


class CartesianDMP:
    """A DMP of TCP poses (N, 7) and optional extra channels (N, n_extra).

    Parameters
    ----------
    n_bases, k, d, alpha_x, width, regularization
        As `JointDMP`.
    scaling : {"global", "classical", "none"}
    rotation_axis : {"minimal", "normal"}
        Which rotation global scaling uses.
    orientation : {"nonoscillating", "ude"}
    n_extra : int
        Extra channels learned alongside (e.g. contact force).
    end_at_rest : bool
        As `JointDMP` (position, orientation vector and extra channels; Ude's orientation is fit freely).
    """

    formulation = "cartesian"

    def __init__(self, n_bases: int = 50, k: float = 100.0, d: float | None = None, alpha_x: float = ALPHA_X,
                 width: float = 1.0, regularization: float = 1e-8, scaling: str = "global", rotation_axis: str = "minimal",
                 orientation: str = "nonoscillating", n_extra: int = 0, end_at_rest: bool = True) -> None:
        for name, value, valid in (("scaling", scaling, SCALINGS), ("orientation", orientation, ORIENTATIONS),
                                   ("rotation_axis", rotation_axis, ROTATION_AXES)):
            if value not in valid:
                raise InputError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")
        self.scaling, self.rotation_axis, self.orientation, self.n_extra = scaling, rotation_axis, orientation, n_extra
        names = ("x", "y", "z", "orientation e_x", "orientation e_y", "orientation e_z",
                 *(f"extra channel {j}" for j in range(n_extra)))
        self.dmp = JointDMP(6 + n_extra, n_bases, k, d, alpha_x, width, regularization, end_at_rest, names)
        self.turn_notes_: list[str] = []

    # ----------------------------------------------------------- learning
    def imitate(self, times: np.ndarray, poses: np.ndarray, extra: np.ndarray | None = None) -> CartesianDMP:
        """Learn from times (N,) [s], poses (N, 7) and extra channels (N, n_extra)."""
        poses = np.asarray(poses, dtype=float)
        if poses.ndim != 2 or poses.shape[1] != 7:
            raise InputError(f"poses must be (N, 7): x, y, z, qw, qx, qy, qz; got shape {poses.shape}")
        if np.any(np.abs(np.linalg.norm(poses[:, 3:], axis=1) - 1.0) > 1e-3):
            raise InputError("orientations must be unit quaternions (w, x, y, z)")
        extra = np.zeros((len(poses), 0)) if extra is None else np.asarray(extra, dtype=float).reshape(len(poses), -1)
        if extra.shape[1] != self.n_extra:
            raise InputError(f"expected {self.n_extra} extra channels, got {extra.shape[1]}")
        self.q0_ = quat.continuous(poses[:, 3:7])[0]
        vectors = np.column_stack([poses_to_vectors(poses, self.q0_), extra])
        self.turn_notes_ = whole_turn_notes(np.asarray(times, dtype=float), poses[:, 3:7], vectors[:, 3:6])
        self.dmp.imitate(times, vectors)
        t, v, period, _ = uniform_demo(times, vectors)
        self.extent_ = float(np.max(np.linalg.norm(v[:, :3] - v[0, :3], axis=1)))
        self.start_pose_ = vectors_to_poses(v[:1, :6], self.q0_)[0]
        self.goal_pose_ = vectors_to_poses(v[-1:, :6], self.q0_)[0]
        if self.orientation == "ude":
            self._learn_ude(t, vectors_to_poses(v[:, :6], self.q0_)[:, 3:], period)
        self.configure()
        return self

    @property
    def notes_(self) -> list[str]:
        """What a user should know about the fit (resampling, an end still moving, a whole turn)."""
        return [*self.dmp.notes_, *self.turn_notes_]

    def _learn_ude(self, t: np.ndarray, q: np.ndarray, period: float) -> None:
        tau = float(t[-1])
        q = quat.continuous(q)
        dq = np.gradient(q, period, axis=0)
        omega = 2.0 * quat.multiply(dq, quat.conjugate(q))[:, 1:]  # world angular velocity [rad/s]
        eta = tau * omega
        eta_dot = np.gradient(eta, period, axis=0)
        # The rotation still to go, unwrapped from the end back (0 there), like the position's.
        error = quat.rotation_vectors(quat.multiply(q[-1], quat.conjugate(q))[::-1])[::-1]
        target = (tau * eta_dot + self.dmp.d * eta) / self.dmp.k - error
        phase = np.exp(-self.dmp.alpha_x * t / tau)
        phi = self.dmp.features(phase)
        self.ude_weights_ = ridge_weights(phi, target, self.dmp.regularization)  # (3, n_bases)

    # ----------------------------------------------------------- planning
    def configure(self, start: np.ndarray | None = None, goal: np.ndarray | None = None, tau: float | None = None,
                  extra_start=None, extra_goal=None) -> CartesianDMP:
        """New start and goal poses (7,) and duration τ [s]."""
        start = self.start_pose_ if start is None else self._pose("start", start)
        goal = self.goal_pose_ if goal is None else self._pose("goal", goal)
        self.start_pose, self.goal_pose = start, goal
        self.q_start = quat.normalise(start[3:])
        # The short way round, unless the demonstration itself turned further than half a turn:
        # then the way round (and the turns) it went, also for a goal it never saw.
        e_goal = 2.0 * quat.log(quat.multiply(quat.normalise(goal[3:]), quat.conjugate(self.q_start)))
        demonstrated = self.dmp.goal_[3:6] - self.dmp.start_[3:6]
        if np.linalg.norm(demonstrated) > np.pi:
            e_goal = quat.nearest_turn(e_goal, demonstrated)
        self.e_goal = e_goal
        extras_start = self.dmp.start_[6:] if extra_start is None else np.asarray(extra_start, dtype=float)
        extras_goal = self.dmp.goal_[6:] if extra_goal is None else np.asarray(extra_goal, dtype=float)
        self.dmp.configure(start=np.concatenate([start[:3], np.zeros(3), extras_start]),
                           goal=np.concatenate([goal[:3], e_goal, extras_goal]), tau=tau)
        scaling = np.eye(self.dmp.n_dims)
        scaling[:3, :3] = self._position_scaling(start[:3], goal[:3])
        self.dmp.scaling = scaling
        self.reset()
        return self

    def _pose(self, name: str, value) -> np.ndarray:
        pose = np.asarray(value, dtype=float).reshape(-1)
        if pose.shape != (7,) or not np.all(np.isfinite(pose)) or np.linalg.norm(pose[3:]) < 1e-9:
            raise InputError(f"{name} must be a pose x, y, z, qw, qx, qy, qz; got {np.asarray(value).tolist()}")
        return pose

    @property
    def gives_direction(self) -> bool:
        """Whether the demonstration's start-to-goal travel is long enough to scale by (global scaling)."""
        travel = float(np.linalg.norm(self.dmp.goal_[:3] - self.dmp.start_[:3]))
        return travel > NO_DIRECTION_FRACTION * self.extent_ and travel > 0.0

    @property
    def scaling_note(self) -> str | None:
        """What a user should know about how new starts and goals change this path; None if nothing."""
        if self.scaling == "none":
            return None
        travel = float(np.linalg.norm(self.dmp.goal_[:3] - self.dmp.start_[:3]))
        if self.scaling == "global" and not self.gives_direction:
            return (f"the demonstration ends {travel * 1000:.1f} mm from where it started (its path reaches "
                    f"{self.extent_ * 1000:.0f} mm from the start): it gives no direction to scale by, so a new start "
                    "and goal move the path without scaling or turning it")
        if self.scaling == "global":
            new = float(np.linalg.norm(self.goal_pose[:3] - self.start_pose[:3]))
            factor = new / travel
            if factor < 0.5 or factor > 2.0:
                return (f"global scaling makes the path {factor:.2g}× the demonstration's size (start to goal "
                        f"{new * 1000:.1f} mm instead of {travel * 1000:.1f} mm)")
        return None

    def _position_scaling(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        demo = self.dmp.goal_[:3] - self.dmp.start_[:3]
        new = goal - start
        if self.scaling == "none":
            return np.eye(3)
        if self.scaling == "classical":
            ratio = np.ones(3)
            moved = np.abs(demo) > NO_DIRECTION_FRACTION * self.extent_
            ratio[moved] = new[moved] / demo[moved]
            return np.diag(ratio)
        if not self.gives_direction:
            return np.eye(3)
        distance = np.linalg.norm(new)
        if distance == 0.0:
            return np.zeros((3, 3))  # the limit of the similarity below as the goal nears the start
        return distance / np.linalg.norm(demo) * rotation_between(demo, new, self.rotation_axis)

    def open_loop(self, dt: float | None = None, duration: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Plan: times (N,) [s], poses (N, 7), extra channels (N, n_extra)."""
        times, vectors = self.dmp.open_loop(dt, duration)
        poses = vectors_to_poses(vectors[:, :6], self.q_start)
        if self.orientation == "ude":
            poses[:, 3:] = self._ude_orientation(times)
        return times, poses, vectors[:, 6:]

    def reset(self) -> None:
        """Back to the configured start pose, at rest."""
        self.dmp.reset()
        self._ude_state = (self.q_start.copy(), np.zeros(3), self.e_goal.copy())

    def step(self, dt: float, tracking_error: np.ndarray | None = None,
             error_limit: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``dt`` [s] (closed loop, see `JointDMP.step`); returns the pose (7,) and extra channels."""
        before = self.dmp.phase
        vector, _ = self.dmp.step(dt, tracking_error, error_limit)
        pose = vectors_to_poses(vector[None, :6], self.q_start)[0]
        if self.orientation == "ude":
            # The time the phase advanced by: less than dt while the arm is held back (as JointDMP.step).
            h = dt * phase_rate(tracking_error, error_limit)
            if h > 0:
                self._ude_state = self._ude_run(*self._ude_state, before, h)[3:]
            pose[3:] = self._ude_state[0]
        return pose, vector[6:]

    def _ude_run(self, q: np.ndarray, eta: np.ndarray, error: np.ndarray, phase: float, duration: float):
        """Ude's system from ``phase`` on for ``duration`` [s].

        Returns node times (n+1,) [s], orientations (n+1, 4), η (n+1, 3), and the end state
        (q, η, rotation to go). The forcing stops at τ (`JointDMP.forced`): a node there keeps the
        integrator's order across the switch.
        """
        tau, alpha = self.dmp.tau, self.dmp.alpha_x
        per_tau = ude.nodes_per_tau(self.dmp.k, self.dmp.n_bases)
        # (The phase underflows to 0 some 160 τ on: long past the forcing.)
        forced_for = min(duration, max(0.0, tau * (math.log(phase) + alpha) / alpha)) if phase > 0.0 else 0.0
        goal = quat.normalise(self.goal_pose[3:])
        times, qs, etas = [np.zeros(1)], [np.asarray(q, dtype=float)[None]], [np.asarray(eta, dtype=float)[None]]
        for begin, end in ((0.0, forced_for), (forced_for, duration)):
            if end - begin <= 1e-12 * tau:
                continue
            n = max(1, math.ceil((end - begin) * per_tau / tau))
            h = (end - begin) / n
            half_steps = begin + np.arange(2 * n + 1) * (0.5 * h)
            forcing = (self._ude_forcing(phase * np.exp(-alpha * half_steps / tau)) if begin < forced_for
                       else np.zeros((2 * n + 1, 3)))
            nodes_q, nodes_eta, error = ude.integrate(q, eta, error, goal, forcing, h, tau, self.dmp.k, self.dmp.d)
            q, eta = nodes_q[-1], nodes_eta[-1]
            times.append(half_steps[2::2])
            qs.append(nodes_q[1:])
            etas.append(nodes_eta[1:])
        return np.concatenate(times), np.vstack(qs), np.vstack(etas), q, eta, error

    def _ude_forcing(self, phase: np.ndarray) -> np.ndarray:
        """Ude's orientation forcing term (N, 3) at phases (N,); off past τ, as the position's phase terms.

        Ude's system has no goal-shift term, so f alone is near zero at τ and stopping it is
        continuous.
        """
        forcing = self.dmp.features(phase) @ self.ude_weights_.T
        forcing[~self.dmp.forced(phase)] = 0.0
        return forcing

    def _ude_orientation(self, times: np.ndarray) -> np.ndarray:
        """Ude's orientation (N, 4) at ``times`` (N,) [s from the start], by `ude_orientation`."""
        if times[-1] <= 0.0:
            return np.repeat(self.q_start[None], len(times), axis=0)
        nodes, qs, etas, *_ = self._ude_run(self.q_start, np.zeros(3), self.e_goal, 1.0, float(times[-1]))
        return quat.continuous(ude.dense(times, nodes, qs, etas, self.dmp.tau))

    # ------------------------------------------------------ serialisation
    def get_params(self) -> dict[str, Any]:
        params = self.dmp.get_params()
        params["formulation"] = self.formulation
        params["parameters"] |= {"scaling": self.scaling, "rotation_axis": self.rotation_axis, "orientation": self.orientation,
                                 "n_extra": self.n_extra, "start_quaternion": self.q0_.tolist(),
                                 "path_extent": self.extent_}
        if self.orientation == "ude":
            params["parameters"]["ude_weights"] = self.ude_weights_.ravel().tolist()
        return params

    @classmethod
    def from_params(cls, weights, start, goal, duration: float, parameters: dict[str, Any]) -> CartesianDMP:
        p = dict(parameters)
        dmp = cls(n_bases=int(p.get("n_bases", np.asarray(weights).shape[1])), k=float(p["K"]), d=float(p["D"]),
                  alpha_x=float(p.get("alpha_x", ALPHA_X)), width=float(p.get("width", 1.0)),
                  regularization=float(p.get("regularization", 1e-8)), scaling=str(p.get("scaling", "global")),
                  rotation_axis=str(p.get("rotation_axis", "minimal")), orientation=str(p.get("orientation", "nonoscillating")),
                  n_extra=int(p.get("n_extra", 0)), end_at_rest=p.get("end_at_rest", True))
        dmp.dmp = JointDMP.from_params(weights, start, goal, duration, p)
        dmp.q0_ = quat.normalise(np.asarray(p["start_quaternion"], dtype=float))
        if dmp.orientation == "ude":
            dmp.ude_weights_ = np.asarray(p["ude_weights"], dtype=float).reshape(3, -1)
        vectors = np.vstack([dmp.dmp.start_[:6], dmp.dmp.goal_[:6]])
        dmp.start_pose_, dmp.goal_pose_ = vectors_to_poses(vectors, dmp.q0_)
        if "path_extent" in p:
            dmp.extent_ = float(p["path_extent"])
        else:  # a motion saved before the extent was kept: its own replay, unscaled, gives it
            dmp.extent_ = 0.0
            _, replay = dmp.dmp.configure().open_loop()
            dmp.extent_ = float(np.max(np.linalg.norm(replay[:, :3] - replay[0, :3], axis=1)))
        dmp.configure()
        return dmp

