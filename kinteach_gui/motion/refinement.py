"""Incremental refinement of a learned path (seed 002, Nemec et al.; CoLLaboratE D4.2), numpy only.

While a person pushes the robot along its learned path, the path is corrected online:

* The refined path is the learned one plus a correction c(u) = W x(u) over the progress
  u ∈ [0, 1] (plan time over plan duration). x(u) are normalised Gaussian bases evenly spaced
  in u *without* the DMP's phase factor, so a correction near the end costs no more than one
  at the start (with the factor, the last bases would need ~100× the weights) and the end of
  the path, the goal, moves with it. The refined path is then fitted into the motion's own
  formulation (`kinteach_gui.teaching.refining`), which gives it DMP weights and a new goal:
  a DMP's weights alone cannot move its goal.
* `RecursiveRefiner` updates W by recursive least squares with a forgetting factor λ:
  k = P x / (λ + xᵀ P x); W ← W + K_l d kᵀ; P ← (P − k xᵀ P) / λ, with d the displacement
  across the path (`across`). The covariance is bounded (λ < 1 would make the P of bases the
  person never reaches grow like λ⁻ⁿ) and reset to γ I when the direction of travel changes.
  With λ = 1 and P₀ = γ I the result equals ridge regression with regularisation 1/γ.
* `PathGeometry` gives the path's tangent from its geometry, a look-ahead chord of ~5 mm: the
  reference velocity is zero at the start and whenever the person stops pushing, so it cannot
  say which way the path goes.
* `SpeedProfile` is the last pass: ν(u), the factor on the plan's own speed the person asked
  for along the path, regressed over the same bases; `SpeedProfile.retime` applies it to a plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion.base import positive

#: Defaults of SPEC §3, "Incremental refinement".
FORGETTING = 0.995
RESET_COVARIANCE = 1.0
LOOK_AHEAD_M = 0.005
#: Speed samples slower than this are the person pausing, not a speed they want; the profile stays in these bounds.
SPEED_DROP = 0.05
SPEED_BOUNDS = (0.2, 2.0)
#: A look-ahead chord is searched over at most this many samples (a path resting for long has many).
CHORD_WINDOW = 4000


def progress_features(u: np.ndarray | float, n_bases: int, width: float = 1.0) -> np.ndarray:
    """Normalised Gaussian bases at progress ``u`` (N,) in [0, 1]; (N, n_bases), each row sums to 1.

    Centres are evenly spaced over [0, 1]; each basis's width is ``width`` times the spacing.
    """
    u = np.clip(np.atleast_1d(np.asarray(u, dtype=float)), 0.0, 1.0)
    centres = np.linspace(0.0, 1.0, n_bases)
    spacing = 1.0 / max(n_bases - 1, 1)
    psi = np.exp(-0.5 * ((u[:, None] - centres) / (width * spacing)) ** 2)
    return psi / psi.sum(axis=1, keepdims=True)


def across(displacement: np.ndarray, tangent: np.ndarray) -> np.ndarray:
    """The part of ``displacement`` (3,) across the path: d − (d·t) t, ``tangent`` (3,) a unit vector.

    The along-path part is the impedance's lag behind its reference while it is pushed (3.3 mm
    for 10 N at 3000 N/m), not a change of the path.
    """
    return displacement - float(displacement @ tangent) * tangent


class RecursiveRefiner:
    """Recursive least squares on a path correction c(u) = W x(u).

    Parameters
    ----------
    n_dims : int
        Dimensions of the correction (3 for a TCP position).
    n_bases : int
        Basis functions over the progress u.
    forgetting : float
        λ in (0, 1]: the weight of an update falls by λ per later update (0.995 at 100 Hz: ~2 s).
    reset_covariance : float
        γ: P is reset to γ I at a direction change, and no diagonal element of P exceeds it.
    width : float
        Basis width as a multiple of the centres' spacing.

    Attributes
    ----------
    weights_ : (n_dims, n_bases) array
        W, in the units of the displacement (m for a TCP position).
    covariance_ : (n_bases, n_bases) array
        P.
    updates_ : int
    """

    def __init__(self, n_dims: int, n_bases: int = 50, forgetting: float = FORGETTING,
                 reset_covariance: float = RESET_COVARIANCE, width: float = 1.0) -> None:
        if isinstance(n_dims, bool) or not isinstance(n_dims, int) or n_dims < 1:
            raise InputError(f"a correction needs at least 1 dimension, got {n_dims!r}")
        if isinstance(n_bases, bool) or not isinstance(n_bases, int) or not 2 <= n_bases <= 1000:
            raise InputError(f"the refiner needs 2 to 1000 basis functions, got {n_bases!r}")
        if not (isinstance(forgetting, (int, float)) and 0.9 <= forgetting <= 1.0):
            raise InputError(f"the forgetting factor λ must be in [0.9, 1], got {forgetting!r}")
        self.n_dims, self.n_bases = n_dims, n_bases
        self.forgetting = float(forgetting)
        self.gamma = positive("the covariance reset γ", reset_covariance)
        self.width = positive("the basis width", width)
        self.weights_ = np.zeros((n_dims, n_bases))
        self.covariance_ = self.gamma * np.eye(n_bases)
        self.updates_ = 0
        self._centres = np.linspace(0.0, 1.0, n_bases)
        self._scale = (n_bases - 1) / self.width  # 1 / (width × spacing)

    def features(self, u: float) -> np.ndarray:
        """x(u), (n_bases,) (`progress_features` for one progress, without its array handling: it runs at 100 Hz)."""
        z = (min(max(u, 0.0), 1.0) - self._centres) * self._scale
        psi = np.exp(-0.5 * z * z)
        return psi / psi.sum()

    def correction(self, u: np.ndarray | float) -> np.ndarray:
        """c(u): (n_dims,) for a scalar ``u``, (N, n_dims) for an array (N,)."""
        x = progress_features(u, self.n_bases, self.width)
        c = x @ self.weights_.T
        return c[0] if np.ndim(u) == 0 else c

    def update(self, u: float, displacement: np.ndarray, gain: float = 1.0) -> None:
        """One RLS step at progress ``u`` with the residual ``displacement`` (n_dims,) between where the
        person holds the robot and the refined path there; ``gain`` is K_l (0 learns nothing)."""
        d = np.asarray(displacement, dtype=float)
        if d.shape != (self.n_dims,) or not np.all(np.isfinite(d)) or not math.isfinite(u):
            raise InputError(f"a refinement update needs a finite progress and {self.n_dims} finite displacements")
        x = self.features(u)
        p = self.covariance_
        px = p @ x
        k = px / (self.forgetting + x @ px)
        self.weights_ += np.outer(gain * d, k)
        p -= np.outer(k, px)
        if self.forgetting < 1.0:
            p *= 1.0 / self.forgetting
            diagonal = np.diagonal(p)
            if diagonal.max() > self.gamma:  # P ← D P D keeps it symmetric positive definite; only grown bases shrink
                scale = np.minimum(1.0, np.sqrt(self.gamma / np.maximum(diagonal, 1e-300)))
                p *= np.outer(scale, scale)
        self.updates_ += 1

    def reset_covariance(self) -> None:
        """P ← γ I (at a direction change: the new direction learns as fast as the first pass did)."""
        self.covariance_ = self.gamma * np.eye(self.n_bases)

    def restore(self, weights: np.ndarray) -> None:
        """Back to earlier weights (an undone pass); the covariance starts over."""
        weights = np.asarray(weights, dtype=float)
        if weights.shape != self.weights_.shape:
            raise InputError(f"weights of shape {weights.shape} do not fit this refiner {self.weights_.shape}")
        self.weights_ = weights.copy()
        self.reset_covariance()


def ridge_correction(u: np.ndarray, displacements: np.ndarray, n_bases: int, regularization: float,
                     width: float = 1.0) -> np.ndarray:
    """The batch solution RLS with λ = 1 and P₀ = I / ``regularization`` converges to: W (n_dims, n_bases)
    minimising Σₖ ‖dₖ − W x(uₖ)‖² + regularization ‖W‖² (the test oracle and the bench's baseline)."""
    x = progress_features(u, n_bases, width)
    gram = x.T @ x + regularization * np.eye(n_bases)
    return np.linalg.solve(gram, x.T @ np.asarray(displacements, dtype=float)).T


@dataclass(frozen=True, eq=False)
class Turn:
    """Where a path turns back on itself: progress from ``start`` to ``end``, the turn at ``turn``, and the unit
    directions (3,) of the path into it (``into``) and out of it (``out``)."""

    start: float
    end: float
    turn: float
    into: np.ndarray
    out: np.ndarray


class PathGeometry:
    """A path sampled over progress: arc length and the look-ahead tangent.

    Parameters
    ----------
    u : (N,) array
        Increasing progress of the samples, 0 to 1.
    positions : (N, 3) array [m]
    look_ahead : float [m]
        Chord length of the tangent.
    """

    def __init__(self, u: np.ndarray, positions: np.ndarray, look_ahead: float = LOOK_AHEAD_M) -> None:
        u = np.asarray(u, dtype=float)
        positions = np.asarray(positions, dtype=float)
        if u.ndim != 1 or positions.shape != (len(u), 3) or len(u) < 2 or np.any(np.diff(u) <= 0):
            raise InputError("a path needs at least 2 samples of increasing progress and 3-D positions")
        self.u = u
        self.positions = positions
        self.look_ahead = positive("the look-ahead", look_ahead)
        self.arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))])
        if self.arc[-1] < 2 * self.look_ahead:
            raise InputError(f"the path is {self.arc[-1] * 1000:.1f} mm long: it gives no direction to push along "
                             f"(at least {2 * self.look_ahead * 1000:.0f} mm are needed)")
        self.cusps = self._find_cusps()

    @property
    def length(self) -> float:
        """The path's length [m]."""
        return float(self.arc[-1])

    def arc_at(self, u: float) -> float:
        return float(np.interp(u, self.u, self.arc))

    def u_at(self, arc: float) -> float:
        """The progress at arc length ``arc`` [m] (clipped to the path)."""
        return float(np.interp(arc, self.arc, self.u))

    def chord(self, u: float) -> tuple[float, float]:
        """The progress interval (from, to) of the look-ahead chord at ``u``: to the first sample ahead that is
        ``look_ahead`` away in space (behind, near the path's end).

        In space, not along the arc: where a path rests, a demonstration's tremor (~1.5 mm) makes many
        millimetres of arc that go nowhere, and a chord over them points any way.
        """
        here = self.point_at(u)
        i = int(np.searchsorted(self.u, u, side="right"))
        ahead = self._first_away(here, self.positions[i:i + CHORD_WINDOW])
        if ahead is not None:
            return u, float(self.u[i + ahead])
        j = int(np.searchsorted(self.u, u, side="left"))
        behind = self._first_away(here, self.positions[max(0, j - CHORD_WINDOW):j][::-1])
        if behind is not None:
            return float(self.u[j - 1 - behind]), u
        return float(self.u[0]), float(self.u[-1])  # the whole path is within a look-ahead of here

    def _find_cusps(self) -> list[Turn]:
        """Where the path turns back on itself (a pick: down, then up the same way; any turn of more than 90°
        within a look-ahead): (from, to) progress of each such stretch and the unit directions into and out of it.

        There the look-ahead chord points back the way the path came before the path reaches the turn, so
        the direction to push in is ambiguous; `tangent_at` keeps the one of the side the reference came from.
        """
        p, n = self.positions, len(self.positions)
        # One test per half look-ahead of arc (a 4 m path has 1,600): turns of a look-ahead's size are not missed.
        marks = np.unique(np.searchsorted(self.arc, np.arange(0.0, self.arc[-1], 0.5 * self.look_ahead)))
        turning = []
        for k in marks:
            ahead, behind = self._first_away(p[k], p[k + 1:k + 1 + CHORD_WINDOW]), \
                self._first_away(p[k], p[max(0, k - CHORD_WINDOW):k][::-1])
            if ahead is None or behind is None:
                continue
            into, out = p[k] - p[k - 1 - behind], p[k + 1 + ahead] - p[k]
            if into @ out < 0.0:  # turned by more than 90° within a look-ahead: a push's way is ambiguous
                turning.append(k)
        cusps = []
        for group in np.split(np.array(turning, dtype=int), np.flatnonzero(np.diff(turning) > 1 + n // 1000) + 1):
            if len(group) == 0:
                continue
            first, last = max(0, int(group[0]) - 1), min(n - 1, int(group[-1]) + 1)
            # Widened by two look-aheads: the chord turns round up to a look-ahead before the turn itself.
            first = int(np.searchsorted(self.arc, self.arc[first] - 2.0 * self.look_ahead))
            last = min(n - 1, int(np.searchsorted(self.arc, self.arc[last] + 2.0 * self.look_ahead)))
            if cusps and first <= np.searchsorted(self.u, cusps[-1].end):  # overlaps the last: one turn
                first = int(np.searchsorted(self.u, cusps[-1].start))
                cusps.pop()
            u0, u1 = float(self.u[first]), float(self.u[last])
            into = self.point_at(u0) - self.point_at(float(self.u[max(0, first - 1)]))
            c0 = self._first_away(p[first], p[max(0, first - CHORD_WINDOW):first][::-1])
            into = p[first] - p[first - 1 - c0] if c0 is not None else into
            c1 = self._first_away(p[last], p[last + 1:last + 1 + CHORD_WINDOW])
            out = p[last + 1 + c1] - p[last] if c1 is not None else p[last] - p[first]
            into, out = into / max(np.linalg.norm(into), 1e-12), out / max(np.linalg.norm(out), 1e-12)
            # The turn itself: the sample of the stretch furthest along the way in.
            turn = first + int(np.argmax(p[first:last + 1] @ into))
            cusps.append(Turn(u0, u1, float(self.u[turn]), into, out))
        return cusps

    def cusp_at(self, u: float) -> Turn | None:
        """The turn-back stretch (`_find_cusps`) that ``u`` lies in, or None."""
        for cusp in self.cusps:
            if cusp.start <= u <= cusp.end:
                return cusp
        return None

    def _first_away(self, here: np.ndarray, points: np.ndarray) -> int | None:
        far = np.flatnonzero(np.einsum("ij,ij->i", points - here, points - here) >= self.look_ahead**2)
        return int(far[0]) if len(far) else None

    def point_at(self, u: float) -> np.ndarray:
        """The path's position (3,) [m] at progress ``u`` (linear between samples)."""
        return np.array([np.interp(u, self.u, self.positions[:, j]) for j in range(3)])

    def speed_along(self, u: float) -> float:
        """|dp/du| at ``u`` [m per unit progress], over the chord (0 where the path rests)."""
        first, last = self.chord(u)
        return (self.arc_at(last) - self.arc_at(first)) / max(last - first, 1e-12)


def distances_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """The distance [m] from each of ``points`` (M, 3) to the polyline ``path`` (N, 3); (M,)."""
    points, path = np.asarray(points, dtype=float), np.asarray(path, dtype=float)
    a, ab = path[:-1], np.diff(path, axis=0)
    length = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.empty(len(points))
    for start in range(0, len(points), 256):  # (256, N) at a time: bounded memory for long paths
        p = points[start:start + 256, None, :]
        f = np.clip(np.einsum("mij,ij->mi", p - a, ab) / length, 0.0, 1.0)
        gap = p - (a + ab * f[..., None])
        out[start:start + 256] = np.sqrt(np.min(np.einsum("mij,mij->mi", gap, gap), axis=1))
    return out


def unit(vector: np.ndarray) -> np.ndarray | None:
    """``vector`` / ‖vector‖, None for a (near) zero vector."""
    norm = float(np.linalg.norm(vector))
    return None if norm < 1e-12 else vector / norm


class SpeedProfile:
    """ν(u): the factor on a plan's own speed along its progress u, over normalised Gaussian bases.

    Attributes
    ----------
    weights_ : (n_bases,) array
        Dimensionless; all ones is the plan's own timing.
    """

    def __init__(self, n_bases: int = 100, weights: np.ndarray | None = None) -> None:
        self.n_bases = int(n_bases)
        self.weights_ = np.ones(self.n_bases) if weights is None else self._checked(weights)

    def _checked(self, weights) -> np.ndarray:
        weights = np.asarray(weights, dtype=float).reshape(-1)
        low, high = SPEED_BOUNDS
        if weights.shape != (self.n_bases,) or not np.all(np.isfinite(weights)) or np.any(weights < low - 1e-9) \
                or np.any(weights > high + 1e-9):
            raise InputError(f"a speed profile needs {self.n_bases} factors from {low:g} to {high:g}")
        return weights

    def __call__(self, u: np.ndarray | float) -> np.ndarray:
        """ν at progress ``u`` (N,) → (N,)."""
        return progress_features(u, self.n_bases) @ self.weights_

    def fit(self, u: np.ndarray, nu: np.ndarray, prior: float = 0.01) -> SpeedProfile:
        """Fit ν from samples (M,) of progress and speed factor.

        Each weight is the average of the samples under its basis, weighted by the basis
        (locally weighted regression of order 0), with ``prior`` times the mean basis weight of
        a sample at 1: where no sample lies the profile is the plan's own speed. Unlike a least-
        squares fit, an average never overshoots a step in the taught speed (a ridge fit swung
        between 0.2 and 2 from one basis to the next on a scripted speed pass), so every weight
        lies within the samples' range. Samples with |ν| < `SPEED_DROP` (the person paused) are
        dropped; the rest are clamped to `SPEED_BOUNDS`.
        """
        u, nu = np.asarray(u, dtype=float), np.abs(np.asarray(nu, dtype=float))
        if u.shape != nu.shape or u.ndim != 1 or not np.all(np.isfinite(u)) or not np.all(np.isfinite(nu)):
            raise InputError("speed samples must be two equally long lists of finite numbers")
        keep = nu >= SPEED_DROP
        if keep.sum() < 2:
            raise InputError("the speed pass has fewer than 2 samples of a moving robot: push the robot along the path")
        centres = np.linspace(0.0, 1.0, self.n_bases)
        psi = np.exp(-0.5 * ((np.clip(u[keep], 0.0, 1.0)[:, None] - centres) * (self.n_bases - 1)) ** 2)
        mass = psi.sum(axis=0)
        rho = prior * float(mass.mean())
        self.weights_ = (psi.T @ np.clip(nu[keep], *SPEED_BOUNDS) + rho) / (mass + rho)
        return self

    def stretch(self, times: np.ndarray, duration: float) -> np.ndarray:
        """When (N,) [s] a run at ν(t / duration) passes the samples a plan reaches at ``times`` (N,) [s], from 0.

        Past ``duration`` (a plan's settling tail) ν is 1.
        """
        times = np.asarray(times, dtype=float)
        middle = 0.5 * (times[:-1] + times[1:]) / positive("the duration", duration)
        nu = np.where(middle <= 1.0, self(np.minimum(middle, 1.0)), 1.0)
        return np.concatenate([[0.0], np.cumsum(np.diff(times) / nu)])

    def retime(self, times: np.ndarray, positions: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """A plan (times (N,) [s], uniform, from 0; positions (N, n)) run at ν(t / duration) along its own path.

        Past ``duration`` (a plan's settling tail) ν is 1. Returns the plan resampled on the same
        period: times (M,), positions (M, n).
        """
        times, positions = np.asarray(times, dtype=float), np.asarray(positions, dtype=float)
        dt = float(times[1] - times[0])
        stretched = self.stretch(times, duration)
        count = int(math.floor(stretched[-1] / dt + 1e-9)) + 1
        new_times = np.arange(count) * dt
        if new_times[-1] < stretched[-1] - 1e-9:
            new_times = np.append(new_times, new_times[-1] + dt)  # the last sample at rest at the end, one period on
        resampled = np.column_stack([np.interp(new_times, stretched, positions[:, j]) for j in range(positions.shape[1])])
        return new_times, resampled
