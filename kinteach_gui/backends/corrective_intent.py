"""The simulated person of a refinement: a hand on the tool that wants the tool on another path.

Each cycle the person pulls the tool across, toward the nearest point of the path they want
(a spring and a damper, across that path only), and pushes it along that path in the
direction of the pass (a steady force: the robot's phase follows it). At either end of the
path the pass is over and the person turns round; after the last pass they let go. On a speed
pass the push is larger or smaller over a stretch of the path: the robot goes faster or slower
there, which is the speed profile it learns. The total force is capped at ``max_force``.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError

#: A pass ends this close to the end of the wanted path [m] ...
END_MARGIN_M = 0.004
#: ... or when the tool has stood still this long [s] in the last tenth of the path (its end is not where the person
#: wants it yet, and the robot's path ends there).
STALL_S = 1.5
STALL_SPEED = 0.002  # m/s
#: A person gives up after this long [s] (every wait is bounded).
GIVE_UP_S = 600.0
#: The person feels the path's direction over this length [m] around where the tool is.
CHORD_M = 0.01


class ScriptedPerson(abc.ABC):
    """A scripted person's hand on the tool: `force` each cycle, None once they let go."""

    @abc.abstractmethod
    def force(self, t: float, tcp: np.ndarray) -> np.ndarray | None:
        """The force [N, world] on the tool at time ``t`` [s] with the TCP at ``tcp`` (3,) [m]; None: let go."""


class SteadyPush(ScriptedPerson):
    """A person leaning on the tool with a constant ``force`` (3,) [N, world] for ``seconds`` [s] (inspection)."""

    def __init__(self, force, seconds: float) -> None:
        force = np.asarray(force, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)) or np.linalg.norm(force) > 150.0:
            raise InputError(f"a push is 3 finite numbers [N] of at most 150 N, got {force!r}")
        if not (np.isfinite(seconds) and 0.0 < seconds <= GIVE_UP_S):
            raise InputError(f"a push lasts up to {GIVE_UP_S:g} s, got {seconds}")
        self.push, self.seconds = force, float(seconds)
        self._started: float | None = None

    def force(self, t: float, tcp: np.ndarray) -> np.ndarray | None:
        self._started = t if self._started is None else self._started
        return self.push.copy() if t - self._started < self.seconds else None


@dataclass(frozen=True)
class SpeedRequest:
    """On a speed pass: between ``start`` and ``end`` (fractions of the path's length) go ``scale`` × as fast."""

    start: float
    end: float
    scale: float

    def __post_init__(self) -> None:
        if not (0.0 <= self.start < self.end <= 1.0):
            raise InputError(f"a speed segment runs from a fraction of the path to a larger one within [0, 1], "
                             f"got {self.start} to {self.end}")
        if not (0.2 <= self.scale <= 2.0):
            raise InputError(f"a speed segment's scale must be from 0.2 to 2, got {self.scale}")


class CorrectiveIntent(ScriptedPerson):
    """What a scripted person wants of a refinement, and the force with which they act on the tool.

    Parameters
    ----------
    target : (M, 3) array [m, world]
        The path the person wants, from its start to its end.
    stiffness : float [N/m]
        How hard the person pulls the tool toward that path per metre off it.
    max_force : float [N]
        The largest force the person exerts.
    passes : int
        Passes along the path (forward, back, forward, ...).
    push : float [N]
        The force along the path at the robot's own speed; ``dead_band`` [N] is what the robot ignores.
    speed : SpeedRequest or None
        The stretch the person wants faster or slower (a speed pass).
    direction : {1, -1}
        The first pass goes forward (1) or back (-1).
    """

    def __init__(self, target: np.ndarray, stiffness: float, max_force: float, passes: int, push: float = 12.0,
                 dead_band: float = 2.0, speed: SpeedRequest | None = None, direction: int = 1) -> None:
        target = np.asarray(target, dtype=float)
        if target.ndim != 2 or target.shape[1] != 3 or len(target) < 2 or not np.all(np.isfinite(target)):
            raise InputError(f"the wanted path needs at least 2 points of 3 finite coordinates [m], got shape {target.shape}")
        if not (np.isfinite(stiffness) and 10.0 <= stiffness <= 1e4):
            raise InputError(f"the person's stiffness must be from 10 to 10000 N/m, got {stiffness}")
        if not (np.isfinite(max_force) and 1.0 <= max_force <= 150.0):
            raise InputError(f"the person's largest force must be from 1 to 150 N, got {max_force}")
        if isinstance(passes, bool) or not isinstance(passes, int) or not 1 <= passes <= 50:
            raise InputError(f"the number of passes must be a whole number from 1 to 50, got {passes!r}")
        if direction not in (1, -1):
            raise InputError(f"a pass goes forward (1) or back (-1), got {direction!r}")
        steps = np.linalg.norm(np.diff(target, axis=0), axis=1)
        keep = np.concatenate([[True], steps > 1e-9])  # repeated points give no direction
        self.target = target[keep]
        if len(self.target) < 2:
            raise InputError("the wanted path has no length: all its points are the same")
        self.arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.target, axis=0), axis=1))])
        self.stiffness, self.max_force, self.passes = float(stiffness), float(max_force), passes
        self.push, self.dead_band, self.speed = float(push), float(dead_band), speed
        self.damping = 0.04 * self.stiffness  # N s/m across the path: the person steadies the tool
        self.direction = direction
        self.passes_done = 0
        self._started: float | None = None
        self._previous: tuple[float, np.ndarray] | None = None
        self._still_since: float | None = None

    @property
    def length(self) -> float:
        return float(self.arc[-1])

    def nearest(self, point: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The point of the wanted path nearest ``point`` (3,), the path's unit tangent there, its arc length [m]."""
        a, b = self.target[:-1], self.target[1:]
        ab = b - a
        f = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        closest = a + ab * f[:, None]
        i = int(np.argmin(np.einsum("ij,ij->i", point - closest, point - closest)))
        s = float(self.arc[i] + f[i] * np.linalg.norm(ab[i]))
        # Over a chord, as a hand feels a path: a path that starts at rest has segments too short to say its way.
        ahead, behind = min(s + CHORD_M, self.length), max(s - CHORD_M, 0.0)
        if ahead - behind < CHORD_M:
            behind, ahead = (max(ahead - CHORD_M, 0.0), ahead) if ahead >= self.length else (behind, min(behind + CHORD_M, self.length))
        chord = self._at(ahead) - self._at(behind)
        return closest[i], chord / np.linalg.norm(chord), s

    def _at(self, s: float) -> np.ndarray:
        return np.array([np.interp(s, self.arc, self.target[:, j]) for j in range(3)])

    def force(self, t: float, tcp: np.ndarray) -> np.ndarray | None:
        """The force [N, world] the person exerts on the tool at time ``t`` [s] with it at ``tcp`` (3,) [m];
        None once the last pass is done (the person lets go)."""
        if self._started is None:
            self._started = t
        velocity = np.zeros(3)
        if self._previous is not None and t > self._previous[0]:
            velocity = (tcp - self._previous[1]) / (t - self._previous[0])
        self._previous = (t, tcp.copy())
        point, tangent, s = self.nearest(tcp)
        if self._pass_over(t, s, velocity):
            self.passes_done += 1
            if self.passes_done >= self.passes:
                return None
            self.direction = -self.direction
        if t - self._started > GIVE_UP_S:
            return None
        off = point - tcp
        off -= (off @ tangent) * tangent
        moving_across = velocity - (velocity @ tangent) * tangent
        pull = self.stiffness * off - self.damping * moving_across
        force = pull + self.direction * self._push_at(s) * tangent
        size = float(np.linalg.norm(force))
        return force if size <= self.max_force else force * (self.max_force / size)

    def _push_at(self, s: float) -> float:
        if self.speed is not None and self.speed.start <= s / self.length <= self.speed.end:
            return self.dead_band + self.speed.scale * (self.push - self.dead_band)
        return self.push

    def _pass_over(self, t: float, s: float, velocity: np.ndarray) -> bool:
        end = s >= self.length - END_MARGIN_M if self.direction > 0 else s <= END_MARGIN_M
        near_end = s >= 0.9 * self.length if self.direction > 0 else s <= 0.1 * self.length
        if float(np.linalg.norm(velocity)) < STALL_SPEED and near_end:
            self._still_since = t if self._still_since is None else self._still_since
        else:
            self._still_since = None
        if end or (self._still_since is not None and t - self._still_since >= STALL_S):
            self._still_since = None
            return True
        return False
