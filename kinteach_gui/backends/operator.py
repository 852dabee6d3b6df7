"""The simulated operator: a hand that pulls the tool toward a target with a spring and damper.

Interactive use moves `target` (the GUI drags or nudges it); scripted demonstrations move it
along a path with human-like tremor (band-limited noise, ~1.5 mm) and speed variation (a
smooth random time warp). All randomness comes from the seed: the same seed gives the same
demonstration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kinteach_gui.backends.corrective_intent import ScriptedPerson
from kinteach_gui.core.errors import InputError, UnknownChoiceError

DEMOS = ("pick_place", "curve", "write", "wipe")
#: The demonstrations that press on a surface: the hand holds the tool upright, and its height is the surface's.
PRESSING_DEMOS = ("write", "wipe")
#: The built-in scene (``resources/scenes``) each pressing demonstration is made for.
DEMO_SCENES = {"write": "pen.yaml", "wipe": "wipe.yaml"}


@dataclass
class Hand:
    """Spring-damper hand on the TCP: F = K (target − p) − D v [N], only while ``active``.

    ``on_tool`` says where it grips: on the tool (the flange F/T sensor then measures the hand
    too, as when pushing the tool during refinement) or on the arm above the sensor (as when
    guiding the robot by a handle: the sensor then measures only what the tool touches).
    """

    stiffness: float = 400.0  # N/m
    damping: float = 60.0  # N s/m
    target: np.ndarray | None = None
    active: bool = False
    on_tool: bool = False
    push: np.ndarray | None = None  # (3,) [N]: a scripted person's force, applied as it is (no spring)
    upright: bool = False  # the hand also keeps the tool pointing straight down (a pen held to write)

    def force(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        if not self.active:
            return np.zeros(3)
        if self.push is not None:
            return self.push.copy()
        if self.target is None:
            return np.zeros(3)
        return self.stiffness * (self.target - position) - self.damping * velocity


#: The writing demonstration's strokes on the table [m, from its origin] (an "H"), how deep the hand presses the
#: pen below the surface in each (at the hand's 400 N/m: 4, 6 and 5 N), and how high it lifts the pen between them.
WRITE_STROKES = (((0.0, 0.0), (0.0, 0.08)), ((0.06, 0.0), (0.06, 0.08)), ((0.0, 0.04), (0.06, 0.04)))
WRITE_PRESS_M = (0.010, 0.015, 0.0125)
WRITE_LIFT_M = 0.02
WRITE_TOUCH_M = 0.003
#: The touch-down's and lift-off's share of the demonstration, as a leg's length [m] would be.
WRITE_TOUCH_WEIGHT = 0.04
#: [N s/m] a hand holding a pen to write grips more firmly than one guiding the arm: at 60 the pen rang at 6–11 Hz
#: on the table after each touch-down (3.4–5.2 N around 4 N).
WRITE_HAND_DAMPING = 120.0

#: The wiping demonstration on the scene's declared contact surface [m, from the middle of its top]: three strokes
#: along x, the tool kept on the surface between them, each pressed as deep as WIPE_PRESS_M says (with the hand's
#: 400 N/m in series with a 2000 N/m sprung plate: 6.7, 8.3 and 10 N).
WIPE_HALF_LENGTH_M = 0.09
WIPE_ROWS_M = (-0.05, 0.0, 0.05)
WIPE_PRESS_M = (0.020, 0.025, 0.030)

#: [s] from where the hand picks the tool up to the path's beginning.
APPROACH_S = 1.5
#: [s] the same for writing, from higher up: a pressing motion moves at most 0.25 m/s (rule 7), and 1.5 s from the
#: home pose down to the table is 0.35 m/s at its fastest.
WRITE_APPROACH_S = 3.0
#: [s] the hand holds the end still before letting go, as a person ends a demonstration: the arm,
#: pulled by a spring, lags its target, and let go at once it was still moving at 0.25 rad/s.
SETTLE_S = 0.8


@dataclass
class ScriptedDemo:
    """A TCP target path p(t) [m] for a demonstration of ``duration`` [s], relative to ``origin``."""

    name: str
    origin: np.ndarray
    duration: float
    seed: int = 0
    start: np.ndarray | None = None  # where the hand picks the tool up
    approach: float = APPROACH_S
    settle: float = SETTLE_S
    waypoints: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if self.name not in DEMOS:
            raise UnknownChoiceError("demonstration", self.name, DEMOS)
        rng = np.random.default_rng(self.seed)
        self._tremor_gain = rng.normal(size=(8, 3)) * 0.0015 / np.sqrt(8)  # ~1.5 mm of 6–11 Hz tremor
        self._tremor_freq = 2 * np.pi * rng.uniform(6.0, 11.0, size=8)
        self._tremor_phase = rng.uniform(0, 2 * np.pi, size=8)
        warp = rng.normal(size=4) * 0.04  # speed variation, a few percent
        grid = np.linspace(0.0, 1.0, 4001)
        warped = np.clip(grid + sum(w * np.sin((k + 1) * np.pi * grid) / (k + 1) for k, w in enumerate(warp)), 0.0, 1.0)
        self._grid = grid
        self.waypoints = self._path(warped)  # the path sampled on a fine grid of normalised time

    def _path(self, u: np.ndarray) -> np.ndarray:
        """Path shape (N, 3) [m] relative to the origin, u ∈ [0, 1]."""
        if self.name == "pick_place":
            # over, down, up, across, down, up: a pick at +y, a place at −y
            keys = np.array([[0, 0, 0], [0.05, 0.15, 0], [0.05, 0.15, -0.12], [0.05, 0.15, 0],
                             [0.05, -0.15, 0], [0.05, -0.15, -0.12], [0.05, -0.15, 0]])
            return _legs(keys, np.ones(len(keys) - 1), u)
        if self.name == "curve":
            # a line with three loops, like the thesis's curve_line_with_circles
            x = 0.3 * u
            loops = 0.035 * np.sin(2 * np.pi * 3 * u)
            return np.column_stack([x + loops * 0, 0.04 * (1 - np.cos(2 * np.pi * 3 * u)) * 0.5 + loops, 0.03 * np.sin(np.pi * u)])
        if self.name == "wipe":
            return _legs(*_wipe_keys(), u)
        # write: the three strokes of an "H" on the table, each pressed as deep as WRITE_PRESS_M says (the hand's spring
        # then presses the pen with that depth × its stiffness), the pen lifted WRITE_LIFT_M between them.
        # A person slows down before the pen touches: each touch-down stops WRITE_TOUCH_M above the table, then presses
        # down slowly (and lifts the same way).
        keys, weights = [np.array([*WRITE_STROKES[0][0], WRITE_LIFT_M])], []
        for (a, b), depth in zip(WRITE_STROKES, WRITE_PRESS_M, strict=True):
            legs = [([*a, WRITE_LIFT_M], None), ([*a, WRITE_TOUCH_M], None), ([*a, -depth], WRITE_TOUCH_WEIGHT),
                    ([*b, -depth], None), ([*b, WRITE_TOUCH_M], WRITE_TOUCH_WEIGHT), ([*b, WRITE_LIFT_M], None)]
            for key, weight in legs:
                key = np.array(key)
                weights.append(max(float(np.linalg.norm(key - keys[-1])), 0.03) if weight is None else weight)
                keys.append(key)
        keys, weights = np.array(keys[1:]), np.array(weights[1:])
        return _legs(keys, weights, u)

    @property
    def total_duration(self) -> float:
        """Approach, the demonstration itself and the hold at its end [s]."""
        return self.duration + self.settle + (self.approach if self.start is not None else 0.0)

    def targets(self, times: np.ndarray) -> np.ndarray:
        """Where the hand pulls at each of ``times`` (N,) [s]; (N, 3) [m]."""
        times = np.asarray(times, dtype=float)
        out = np.empty((len(times), 3))
        t = times.copy()
        if self.start is not None:
            early = t < self.approach
            f = t[early] / self.approach
            f = 10 * f**3 - 15 * f**4 + 6 * f**5
            out[early] = self.start + (self.origin + self.waypoints[0] - self.start) * f[:, None]
            t = t - self.approach
        else:
            early = np.zeros(len(t), dtype=bool)
        late = ~early
        u = np.clip(t[late] / self.duration, 0.0, 1.0) * (len(self._grid) - 1)
        i = np.minimum(u.astype(int), len(self._grid) - 2)
        f = (u - i)[:, None]
        tremor = np.sin(np.outer(t[late], self._tremor_freq) + self._tremor_phase) @ self._tremor_gain
        if self.name in PRESSING_DEMOS:
            tremor[:, 2] = 0.0  # the surface, not the hand, decides the tool's height
        out[late] = self.origin + self.waypoints[i] * (1.0 - f) + self.waypoints[i + 1] * f + tremor
        return out

    def target(self, t: float) -> np.ndarray:
        """Where the hand pulls at time t [s]."""
        return self.targets(np.array([t]))[0]


def _wipe_keys() -> tuple[np.ndarray, np.ndarray]:
    """The wipe's key points (K, 3) [m] and its legs' weights (K − 1,): down onto the surface, three strokes pressed
    WIPE_PRESS_M deep, up again. Touch-downs and lift-offs are slow, as in writing."""
    x, lift = WIPE_HALF_LENGTH_M, WRITE_LIFT_M
    keys = [[-x, WIPE_ROWS_M[0], lift], [-x, WIPE_ROWS_M[0], WRITE_TOUCH_M]]
    weights = [0.03]
    for k, (y, depth) in enumerate(zip(WIPE_ROWS_M, WIPE_PRESS_M, strict=True)):
        start = -x if k % 2 == 0 else x
        if k == 0:
            keys.append([start, y, -depth])
            weights.append(WRITE_TOUCH_WEIGHT)
        else:
            keys.append([start, y, -depth])  # across to the next row, still pressing
            weights.append(abs(y - WIPE_ROWS_M[k - 1]))
        keys.append([-start, y, -depth])
        weights.append(2 * x)
    keys += [[keys[-1][0], WIPE_ROWS_M[-1], WRITE_TOUCH_M], [keys[-1][0], WIPE_ROWS_M[-1], lift]]
    weights += [WRITE_TOUCH_WEIGHT, 0.03]
    return np.array(keys), np.array(weights)


def surface_top(scene, name: str) -> np.ndarray:
    """The middle of the top of the scene's shape ``name`` (the table or an obstacle), at rest: (3,) [m, world]."""
    shape = scene.table if name == "table" else next(s for s in scene.obstacles if s.name == name)
    half = {"box": lambda: shape.size[2] / 2, "cylinder": lambda: shape.length / 2, "sphere": lambda: shape.radius}
    if shape.type not in half:
        raise InputError(f"the wiping demonstration needs a box, cylinder or sphere to wipe; {name!r} is a {shape.type}")
    return shape.parent_T_shape[:3, 3] + shape.parent_T_shape[:3, 2] * half[shape.type]()


def _legs(keys: np.ndarray, weights: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Straight legs between ``keys`` (K, 3), each from rest to rest (minimum jerk), leg k taking a share of
    u ∈ [0, 1] in proportion to ``weights[k]``: (N, 3)."""
    bounds = np.concatenate([[0.0], np.cumsum(weights) / np.sum(weights)])
    i = np.clip(np.searchsorted(bounds, u, side="right") - 1, 0, len(keys) - 2)
    f = np.clip((u - bounds[i]) / (bounds[i + 1] - bounds[i]), 0.0, 1.0)
    f = 10 * f**3 - 15 * f**4 + 6 * f**5
    return keys[i] + (keys[i + 1] - keys[i]) * f[:, None]


class HandOperator:
    """The simulated person of the simulation backend (`SimulatedOperator`): one hand, moved by
    the GUI (`hold`) or along a scripted demonstration (`play`).

    The backend calls `advance` once per control cycle with the simulation time and the TCP
    position; a script's hand path is computed a second at a time (a 600 s script at once would
    hold the engine thread for a fifth of a second), so a cycle mostly only looks it up.
    """

    def __init__(self, scene, rate_hz: float) -> None:
        self.scene = scene
        self.rate_hz = float(rate_hz)
        self.hand = Hand()
        self._script: ScriptedDemo | None = None
        self._block: np.ndarray | None = None  # (rate_hz, 3) [m]: the hand path from sample _block_start
        self._block_start = 0
        self._samples = 0
        self._started: float | None = None
        self._t = 0.0
        self._tcp = np.zeros(3)
        self._intent: ScriptedPerson | None = None

    def hold(self, target: np.ndarray | None, stiffness: float | None = None, on_tool: bool = False) -> None:
        if target is not None:
            target = np.array(target, dtype=float)
            if target.shape != (3,) or not np.all(np.isfinite(target)):
                raise InputError(f"the hand's target must be 3 finite numbers [m], got {target!r}")
        self._end_script()
        self.hand.active = target is not None
        self.hand.target = target
        self.hand.on_tool = on_tool
        self.hand.push = None
        if stiffness is not None:
            if not (np.isfinite(stiffness) and 0 < stiffness <= 1e5):
                raise InputError(f"the hand's stiffness must be in (0, 1e5] N/m, got {stiffness}")
            self.hand.stiffness = float(stiffness)

    def play(self, demo: str, seconds: float, seed: int) -> float:
        if not (np.isfinite(seconds) and 0.5 <= seconds <= 600):
            raise InputError(f"a demonstration lasts 0.5 to 600 s, got {seconds}")
        if not (0 <= int(seed) < 2**32):
            raise InputError(f"the demonstration seed must be in [0, 2^32), got {seed}")
        origin = self._tcp.copy()
        if demo == "write":
            origin[:2] *= 0.75  # over the table
            origin[2] = self.scene.table.parent_T_shape[2, 3] + self.scene.table.size[2] / 2
        elif demo == "wipe":
            if self.scene.contact is None:
                raise InputError(f"the wiping demonstration wipes the scene's declared contact surface, and the scene "
                                 f"{self.scene.name!r} declares none: connect with a scene that does (the built-in "
                                 f"wipe.yaml: a wiper and a sprung plate)")
            origin = surface_top(self.scene, self.scene.contact[1])
        script = ScriptedDemo(demo, origin, seconds, int(seed), start=self._tcp.copy(),
                              approach=WRITE_APPROACH_S if demo in PRESSING_DEMOS else APPROACH_S)
        self._script, self._block = script, None
        self._samples = int(script.total_duration * self.rate_hz) + 2
        self._started = self._t
        self.hand.active, self.hand.on_tool, self.hand.target = True, False, self._target(0)
        self.hand.upright = demo in PRESSING_DEMOS
        self.hand.damping = WRITE_HAND_DAMPING if demo in PRESSING_DEMOS else Hand.damping
        return script.total_duration

    def _target(self, k: int) -> np.ndarray:
        """The script's hand target at sample ``k`` (3,) [m], computing its block when needed."""
        k = min(k, self._samples - 1)
        size = max(1, int(self.rate_hz))
        if self._block is None or not self._block_start <= k < self._block_start + len(self._block):
            self._block_start = k - k % size
            stop = min(self._block_start + size, self._samples)
            self._block = self._script.targets(np.arange(self._block_start, stop) / self.rate_hz)
        return self._block[k - self._block_start]

    def guide(self, intent: ScriptedPerson) -> None:
        """Hold the tool and push it as ``intent`` wants (refinement): the wrench sensor feels the hand."""
        self._end_script()
        self._intent = intent
        self.hand.active, self.hand.on_tool, self.hand.target = True, True, None
        self.hand.push = np.zeros(3)

    @property
    def playing(self) -> bool:
        return self._script is not None or self._intent is not None

    def stop(self) -> None:
        """Let go, and end a script."""
        self._end_script()
        self.hand.active = False
        self.hand.target = None

    def advance(self, t: float, tcp: np.ndarray) -> None:
        self._t = t
        self._tcp[:] = tcp
        if self._intent is not None:
            push = self._intent.force(t, tcp)
            if push is None:
                self.stop()
            else:
                self.hand.push = push
            return
        if self._script is None:
            return
        elapsed = t - self._started
        self.hand.target = self._target(int(round(elapsed * self.rate_hz)))
        if elapsed >= self._script.total_duration:
            self.stop()

    def _end_script(self) -> None:
        self._script = None
        self._block = None
        self._intent = None
        self.hand.push = None
        self.hand.upright = False
