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
#: Within this distance of a turn [m] the person turns their push (see `CorrectiveIntent._turns`).
TURN_REACH_M = 0.004
#: From one cycle to the next the person looks for the path within this distance along it [m] (plus twice the
#: distance the tool moved): where a path comes back the same way (a pick: down, then up), the other leg is
#: further along it than that, and a person stays on the leg they are on.
FOLLOW_M = 0.003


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
        self._s: float | None = None  # where along the wanted path the person is [m]
        self.turns = self._turns()

    @property
    def length(self) -> float:
        return float(self.arc[-1])

    def _turns(self) -> np.ndarray:
        """Arc lengths [m] where the wanted path turns back on itself (more than 90° within `CHORD_M`: a pick's
        bottom). A person pushing down there turns their push up once they are there."""
        marks = np.arange(CHORD_M, self.length - CHORD_M, 0.25 * CHORD_M)
        points = np.array([self._at(s) for s in marks]).reshape(-1, 3)
        into = points - np.array([self._at(s - CHORD_M) for s in marks]).reshape(-1, 3)
        out = np.array([self._at(s + CHORD_M) for s in marks]).reshape(-1, 3) - points
        turning = np.einsum("ij,ij->i", into, out) < 0.0
        turns = []
        for group in np.split(np.flatnonzero(turning), np.flatnonzero(np.diff(np.flatnonzero(turning)) > 1) + 1):
            if len(group):  # the turn itself: the point of the group farthest from where the group began
                start = self._at(marks[group[0]] - CHORD_M)
                far = max(group, key=lambda g: float(np.linalg.norm(points[g] - start)))
                turns.append(marks[far])
        return np.array(turns)

    def _at(self, s: float) -> np.ndarray:
        return np.array([np.interp(s, self.arc, self.target[:, j]) for j in range(3)])

    def nearest(self, point: np.ndarray, around: float | None = None,
                reach: float = FOLLOW_M) -> tuple[np.ndarray, np.ndarray, float]:
        """The point of the wanted path nearest ``point`` (3,), the path's unit tangent there, its arc length [m].

        With ``around`` [m], only within ``reach`` [m] of that arc length: a person follows a path, so where it
        crosses itself or comes back the same way they stay on the part they are on.
        """
        first, last = 0, len(self.target) - 1
        if around is not None:
            first = max(0, int(np.searchsorted(self.arc, around - reach)) - 1)
            last = min(len(self.target) - 1, int(np.searchsorted(self.arc, around + reach)) + 1)
        a, b = self.target[first:last], self.target[first + 1:last + 1]
        ab = b - a
        f = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        closest = a + ab * f[:, None]
        i = int(np.argmin(np.einsum("ij,ij->i", point - closest, point - closest)))
        s = float(self.arc[first + i] + f[i] * np.linalg.norm(ab[i]))
        i_closest = closest[i]
        return i_closest, self._direction(first + i, i_closest), s

    def _direction(self, segment: int, point: np.ndarray) -> np.ndarray:
        """The way the path goes at ``point`` on ``segment``, as a hand feels it: toward the first point ahead
        `CHORD_M` away (behind, near the end or a turn ahead). A path that rests has tremor-sized segments
        pointing any way, and a chord across a turn-back (a pick's bottom) points back up before the turn."""
        ahead = self.target[segment + 1:]
        s = float(self.arc[segment])
        turn_ahead = np.any((self.turns > s) & (self.turns <= s + 2.0 * CHORD_M)) if len(self.turns) else False
        far = np.flatnonzero(np.linalg.norm(ahead - point, axis=1) >= CHORD_M) if not turn_ahead else []
        if len(far):
            chord = ahead[far[0]] - point
        else:
            behind = self.target[:segment + 1][::-1]
            far = np.flatnonzero(np.linalg.norm(behind - point, axis=1) >= CHORD_M)
            chord = point - behind[far[0]] if len(far) else self.target[-1] - self.target[0]
        return chord / max(float(np.linalg.norm(chord)), 1e-12)

    def force(self, t: float, tcp: np.ndarray) -> np.ndarray | None:
        """The force [N, world] the person exerts on the tool at time ``t`` [s] with it at ``tcp`` (3,) [m];
        None once the last pass is done (the person lets go)."""
        if self._started is None:
            self._started = t
        velocity, moved = np.zeros(3), 0.0
        if self._previous is not None and t > self._previous[0]:
            velocity = (tcp - self._previous[1]) / (t - self._previous[0])
            moved = float(np.linalg.norm(tcp - self._previous[1]))
        self._previous = (t, tcp.copy())
        point, tangent, s = self.nearest(tcp, self._s, FOLLOW_M + 2.0 * moved)
        ahead = self.turns - s if self.direction > 0 else s - self.turns
        if np.any((ahead >= 0.0) & (ahead < TURN_REACH_M)):  # at a turn: push the way the path goes on from it
            turn = float(self.turns[np.argmin(np.where(ahead >= 0.0, ahead, np.inf))])
            s = min(max(turn + self.direction * TURN_REACH_M, 0.0), self.length)
            point, tangent, s = self.nearest(self._at(s), s, 1e-4)
        self._s = s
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


def raised_stretch(path: np.ndarray, lift_m: float, start: float, end: float) -> np.ndarray:
    """A wanted path: ``path`` (N, 3) [m] raised by up to ``lift_m`` [m] (along world z) between the fractions
    ``start`` and ``end`` of its length, smoothly (a sin² bump), and unchanged elsewhere."""
    path = np.asarray(path, dtype=float)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if not (0.0 <= start < end <= 1.0) or steps.sum() <= 0:
        raise InputError(f"a raised stretch needs a path with length and 0 <= start < end <= 1, got {start}, {end}")
    f = np.concatenate([[0.0], np.cumsum(steps)]) / steps.sum()
    inside = (f > start) & (f < end)
    lift = np.where(inside, np.sin((f - start) / (end - start) * np.pi) ** 2, 0.0)
    return path + float(lift_m) * lift[:, None] * np.array([0.0, 0.0, 1.0])
