"""One motion from several demonstrations: alignment, a probabilistic mean path, the uncertain parts (numpy only).

Seed 004 and CoLLaboratE D4.2 (SPEC §3, "Several demonstrations"):

1. Each demonstration is aligned by DTW on its TCP position to the medoid (the demonstration
   with the least total DTW cost to the others); one whose cost is more than 3× the median is
   an outlier and is left out. A partial demonstration is aligned to the part of the reference
   it matches best (subsequence DTW).
2. The aligned samples (time on the reference's clock, then every value) are modelled by a GMM
   (EM; K by BIC) or a variational Bayesian GMM; regression on time gives the mean path and its
   covariance.
3. The parts where the demonstrations disagree (2σ of the TCP position above a limit for long
   enough), where fewer than 2 demonstrations cover the motion (GMM), or where the Bayesian
   model is uncertain, are listed so the person can demonstrate them again.

The mean path is then learned by any DMP formulation, so planning and execution are unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from kinteach_gui.core.errors import InputError, UnknownChoiceError
from kinteach_gui.motion.bayesian_gmm import fit_bayesian_gmm
from kinteach_gui.motion.dtw import Warping, dtw
from kinteach_gui.motion.gmm import fit_gmm, select_by_bic

MODELS = ("gmr", "bgmm")
#: A demonstration whose DTW cost to the reference is more than this × the median is an outlier.
OUTLIER_RATIO = 3.0
#: A demonstration matched farther than this [m RMS] from the reference (a partial one: from the part it matches
#: best), and than `OUTLIER_RATIO` × the others' distance, is an outlier: it is not this motion.
PARTIAL_MATCH_M = 0.02
#: Ask again where 2σ of the TCP position exceeds this [m] for at least `MIN_PART_S`.
SPREAD_LIMIT_M = 0.010
MIN_PART_S = 0.2
#: Fewer demonstrations than this covering a part make it uncertain (the GMM cannot tell a spread).
MIN_COVERAGE = 2
#: Samples of each demonstration the model is fitted on, per second, and at most in all (longer or more
#: demonstrations are fitted on fewer samples per second; the regression is evaluated at the full rate).
MODEL_RATE_HZ = 100.0
MAX_MODEL_SAMPLES = 4000
#: Components tried by BIC: the SPEC's 4–20, extended to one per `SECONDS_PER_COMPONENT` of motion. With 20, a
#: curved 5 s path's 1 mm spread across it showed as 2σ = 3.2–3.4 mm (the components' straight lines miss the
#: curve); BIC then picks 50 and it shows as 2.3 mm.
COMPONENTS = (4, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60)
SECONDS_PER_COMPONENT = 0.1
N_INIT = 3
#: Regularisation of the time dimension, as a fraction of the duration. The SPEC's 0.5 % blurs a
#: 0.3 m/s motion by 0.3 × 0.025 = 7.5 mm on a 5 s motion: the conditional spread then shows the
#: regularisation, not the demonstrations (measured: 4.5 mm per axis for a 1 mm spread).
TIME_REGULARISATION = 1e-4
#: The nominal path is the demonstrations' pointwise mean smoothed over this (Gaussian σ) [s].
NOMINAL_SMOOTHING_S = 0.04
#: Regularisation of the TCP position [m²]: (0.1 mm)². The SPEC's (1 mm)² adds 1 mm² to every variance: a 1 mm
#: spread showed as 2σ = 2.8 mm instead of 2.0 (measured, GMR, five demonstrations).
POSITION_REGULARISATION = 1e-8


@dataclass(frozen=True, eq=False)
class AlignedSet:
    """Demonstrations aligned to one reference.

    Attributes
    ----------
    reference : int
        Index of the reference (medoid) among the full demonstrations.
    costs : (N,) array
        Each demonstration's DTW cost to the reference [m] (the reference's own: 0).
    outliers : tuple of int
        Demonstrations left out (see `align_to_medoid`).
    warpings : tuple of Warping
        Each demonstration's alignment to the reference (the reference's own is the identity).
    reasons : tuple of (str or None)
        Why each outlier was left out, in words (None for the others).
    """

    reference: int
    costs: np.ndarray
    outliers: tuple[int, ...]
    warpings: tuple[Warping, ...]
    reasons: tuple[str | None, ...] = ()


def partial_fits(warping: Warping, members: list[Warping]) -> bool:
    """Whether a partial demonstration's best match (``warping``, subsequence) is close enough to keep."""
    typical = float(np.median([w.rms for w in members])) if members else 0.0
    return warping.rms <= max(OUTLIER_RATIO * typical, PARTIAL_MATCH_M)


def align_to_medoid(paths: list[np.ndarray], window: int | None = None) -> AlignedSet:
    """Align TCP paths to their medoid, leaving out those that are not the same motion.

    A demonstration is an outlier when it lasts under half or over twice the median duration, or
    when it is matched farther (RMS distance along its warping path) from the medoid than
    `OUTLIER_RATIO` × the median distance between the other demonstrations and than
    `PARTIAL_MATCH_M`. (SPEC §3's "cost > 3× the median" misses an outlier among three — the median
    of two costs is their mean — and calls any local bump an outlier when the others agree to 1 mm.)

    Parameters
    ----------
    paths : list of (n_i, 3) arrays [m]
        The demonstrations' TCP positions on a common sampling period.
    window : int, optional
        DTW band; default max(10 % of the longer, the length difference) per pair.
    """
    count = len(paths)
    if count < 1:
        raise InputError("several demonstrations: no demonstration given")
    lengths = np.array([len(p) for p in paths], dtype=float)
    typical_length = float(np.median(lengths))
    reasons: dict[int, str] = {
        i: f"it lasts {lengths[i] / typical_length:.2f}× the median duration (from half to twice is the same motion)"
        for i in range(count) if not 0.5 <= lengths[i] / typical_length <= 2.0}
    kept = [i for i in range(count) if i not in reasons]
    rms = np.zeros((count, count))
    for a_index, i in enumerate(kept):
        for j in kept[a_index + 1:]:
            rms[i, j] = rms[j, i] = dtw(paths[i], paths[j], window).rms
    reference = kept[int(np.argmin(rms[np.ix_(kept, kept)].sum(axis=1)))]
    warpings = tuple(
        Warping(0.0, np.column_stack([np.arange(len(paths[i]))] * 2)) if i == reference
        else _proportional(paths[i], paths[reference]) if i in reasons  # not the same motion: shown, not aligned
        else dtw(paths[i], paths[reference], window)
        for i in range(count))
    for i in kept:
        if i == reference:
            continue
        others = [k for k in kept if k != i]
        between = [rms[a, b] for x, a in enumerate(others) for b in others[x + 1:]]
        limit = max(OUTLIER_RATIO * float(np.median(between)) if between else 0.0, PARTIAL_MATCH_M)
        if warpings[i].rms > limit:
            reasons[i] = (f"it is {warpings[i].rms * 1000:.1f} mm RMS from the reference, more than "
                          f"{limit * 1000:.1f} mm")
    costs = np.array([w.cost for w in warpings])
    return AlignedSet(reference, costs, tuple(sorted(reasons)), warpings, tuple(reasons.get(i) for i in range(count)))


def _proportional(query: np.ndarray, reference: np.ndarray) -> Warping:
    """Sample i of the query against the reference's sample at the same fraction of its duration."""
    i = np.arange(len(query))
    j = np.rint(i * (len(reference) - 1) / max(len(query) - 1, 1)).astype(int)
    return Warping(float(np.sqrt(np.sum((query - reference[j]) ** 2))), np.column_stack([i, j]))


@dataclass(frozen=True, eq=False)
class UncertainPart:
    """A part of the motion to demonstrate again.

    Attributes
    ----------
    start_s, end_s : float [s]
        On the mean path's clock.
    start_phase, end_phase : float
        The same as fractions of the duration (0–1).
    reason : str
        Why, in words.
    spread_m : float [m]
        The largest 2σ of the TCP position inside the part.
    coverage : int
        The fewest demonstrations covering any sample of the part.
    """

    start_s: float
    end_s: float
    start_phase: float
    end_phase: float
    reason: str
    spread_m: float
    coverage: int

    def to_dict(self) -> dict[str, object]:
        # Rounded down: a part that ends at τ must not end after it in the file.
        return {"start_s": math.floor(self.start_s * 1e4) / 1e4, "end_s": math.floor(self.end_s * 1e4) / 1e4,
                "start_phase": round(self.start_phase, 5), "end_phase": round(self.end_phase, 5),
                "reason": self.reason, "spread_mm": round(self.spread_m * 1000, 3), "coverage": self.coverage}


@dataclass(frozen=True, eq=False)
class MeanPath:
    """The models' regression on time: of the TCP position, and of the values a motion is learned on.

    Attributes
    ----------
    times : (M,) array [s]
        The reference's clock, from 0.
    mean : (M, D) array
        Mean of each value (joints [rad]; or TCP position [m] and rotation vector [rad]).
    covariance : (M, D, D) array
    position : (M, 3) array [m]
        Mean TCP position.
    position_covariance : (M, 3, 3) array [m²]
    coverage : (M,) int array
        Demonstrations covering each sample.
    n_components : int
        Of the values' model.
    model : {"gmr", "bgmm"}
    """

    times: np.ndarray
    mean: np.ndarray
    covariance: np.ndarray
    position: np.ndarray
    position_covariance: np.ndarray
    coverage: np.ndarray
    n_components: int
    model: str

    @property
    def position_spread(self) -> np.ndarray:
        """2σ of the TCP position (M,) [m]: 2 √trace of its covariance, twice the RMS distance of the
        demonstrations from the mean."""
        return 2.0 * np.sqrt(np.maximum(np.trace(self.position_covariance, axis1=1, axis2=2), 0.0))

    def band(self) -> np.ndarray:
        """2σ of every value: (M, D)."""
        return 2.0 * np.sqrt(np.maximum(np.diagonal(self.covariance, axis1=1, axis2=2), 0.0))

    def position_band(self) -> np.ndarray:
        """2σ of the TCP position along x, y, z: (M, 3) [m]."""
        return 2.0 * np.sqrt(np.maximum(np.diagonal(self.position_covariance, axis1=1, axis2=2), 0.0))


def fit_mean_path(times: np.ndarray, positions: list[np.ndarray], values: list[np.ndarray] | None = None,
                  regularisation: np.ndarray | None = None, model: str = "gmr", seed: int = 0) -> MeanPath:
    """Fit the models to aligned demonstrations and regress them on the reference's clock.

    The TCP position has a model of its own: with the joints or the rotation in the same mixture,
    BIC picks components that are short in time, whose straight lines part between them (measured:
    a 55 mm "spread" on a Cartesian UR3 motion whose demonstrations lie within 5.4 mm).

    Parameters
    ----------
    times : (M,) array [s]
        The reference's sample times, from 0, uniform.
    positions : list of (M, 3) arrays [m]
        Each demonstration's TCP position on the reference's samples; NaN rows where a partial
        demonstration does not cover the reference.
    values : list of (M, D) arrays, optional
        What the motion is learned on, likewise (joints; position and rotation); default the positions.
    regularisation : (D,) array, optional
        Added to the values' covariance diagonals [units²] (the positions': `POSITION_REGULARISATION`;
        the time's: `TIME_REGULARISATION` of the duration, squared).
    model : {"gmr", "bgmm"}
    """
    if model not in MODELS:
        raise UnknownChoiceError("model", model, MODELS)
    t = np.asarray(times, dtype=float)
    duration = float(t[-1] - t[0])
    if duration <= 0:
        raise InputError("several demonstrations: the reference does not last any time")
    coverage = np.sum([np.all(np.isfinite(a), axis=1) for a in positions], axis=0).astype(int)
    # One BLAS thread: EM's products are small, and a threaded BLAS on a busy 2-core machine spins for each one
    # (measured: 98 ms per EM iteration instead of 2.4 ms at K = 10, 1,075 samples × 7 dimensions, load 6).
    with threadpool_limits(limits=1, user_api="blas"):
        position_mean, position_cov, k = _regress_deviations(t, positions, np.full(3, POSITION_REGULARISATION), model, seed,
                                                             epistemic=True)
        if values is None:
            mean, covariance = position_mean, position_cov
        else:
            reg = np.full(values[0].shape[1], POSITION_REGULARISATION) if regularisation is None else regularisation
            mean, covariance, k = _regress_deviations(t, values, np.asarray(reg, dtype=float), model, seed)
    return MeanPath(t - t[0], mean, covariance, position_mean, position_cov, coverage, k, model)


def nominal_path(times: np.ndarray, aligned: list[np.ndarray], smoothing_s: float = NOMINAL_SMOOTHING_S) -> np.ndarray:
    """The demonstrations' pointwise mean, smoothed (Gaussian, σ = ``smoothing_s``): (M, D).

    Where no demonstration covers a sample the mean is interpolated in time between the covered ones.
    """
    stack = np.stack(aligned)  # (N, M, D)
    covered = np.all(np.isfinite(stack), axis=2)  # (N, M)
    count = covered.sum(axis=0)
    total = np.where(covered[:, :, None], stack, 0.0).sum(axis=0)
    mean = np.full(total.shape, np.nan)
    mean[count > 0] = total[count > 0] / count[count > 0, None]
    hit = count > 0
    for k in range(mean.shape[1]):
        mean[~hit, k] = np.interp(times[~hit], times[hit], mean[hit, k])
    sigma = smoothing_s / float(np.median(np.diff(times)))
    half = int(np.ceil(4 * sigma))
    if half < 1:
        return mean
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    # Point-symmetric padding: a trend runs on past the ends, so the smoothed path still ends where the mean does.
    padded = np.pad(mean, ((half, half), (0, 0)), mode="reflect", reflect_type="odd")
    return np.column_stack([np.convolve(padded[:, k], kernel, "valid") for k in range(mean.shape[1])])


def _regress_deviations(t: np.ndarray, aligned: list[np.ndarray], regularisation: np.ndarray, model: str,
                        seed: int, epistemic: bool = False) -> tuple[np.ndarray, np.ndarray, int]:
    """The model of each demonstration's deviation from the nominal path, and its regression added to the nominal.

    A mixture on the values themselves must follow the path's every bend with straight lines, and
    what it misses shows as spread: two copies of one 60 s recording had 2σ = 92 mm. The
    deviations are small and slow; their model's mean corrects the nominal, its covariance is the spread.
    ``epistemic`` (the TCP position's model, Bayesian GMM): the covariance is that of a model of the values
    themselves.
    """
    nominal = nominal_path(t, aligned)
    mean, covariance, k = _regress(t, [a - nominal for a in aligned], regularisation, model, seed)
    if model == "bgmm" and epistemic:
        # The uncertainty from the values themselves: where nobody demonstrated, the components on either side
        # extrapolate their own stretches of the path and part, and their Student-t predictives widen (measured:
        # 2σ 29–42× the covered parts' in a 1 s gap). The deviations' model sees flat data there and does not
        # (1.3–1.5×). On a long, winding motion this covariance also holds the mixture's misfit (see the README).
        _, covariance, k = _regress(t, aligned, regularisation, model, seed)
    return nominal + mean, covariance, k


def _regress(t: np.ndarray, aligned: list[np.ndarray], regularisation: np.ndarray, model: str,
             seed: int) -> tuple[np.ndarray, np.ndarray, int]:
    """One model of (time, values) and its regression on ``t``: mean (M, D), covariance (M, D, D), components."""
    duration = float(t[-1] - t[0])
    covered = int(np.sum([np.all(np.isfinite(a), axis=1) for a in aligned]))
    rate = min(MODEL_RATE_HZ, MAX_MODEL_SAMPLES / max(covered * float(np.median(np.diff(t))), 1e-9))
    step = max(1, int(np.ceil(1.0 / (rate * np.median(np.diff(t))))))
    rows = []
    for values in aligned:
        keep = np.all(np.isfinite(values), axis=1)
        keep[np.arange(len(t)) % step != 0] = False
        rows.append(np.column_stack([t[keep], values[keep]]))
    data = np.vstack(rows)
    reg = np.concatenate([[(TIME_REGULARISATION * duration) ** 2], regularisation])
    most = int(np.clip(np.ceil(duration / SECONDS_PER_COMPONENT), 20, COMPONENTS[-1]))
    candidates = [k for k in COMPONENTS if k <= min(most, len(data) // 4)] or [1]
    if model == "gmr":
        chosen = select_by_bic(data, candidates, reg, n_init=1, seed=seed, patience=3)
        rng = np.random.default_rng(seed + 1)
        for _ in range(N_INIT - 1):  # more starts at the chosen size: EM's local optima
            other = fit_gmm(data, chosen.n_components, reg, rng=rng)
            if other.log_likelihood > chosen.log_likelihood:
                chosen = other
        mean, covariance = chosen.regress(t)
        return mean, covariance, chosen.n_components
    posterior = fit_bayesian_gmm(data, candidates[-1], reg, rng=np.random.default_rng(seed))
    mean, covariance = posterior.regress(t)
    return mean, covariance, int(np.sum(posterior.counts >= 1.0))


def uncertain_parts(path: MeanPath, spread_limit_m: float = SPREAD_LIMIT_M, min_part_s: float = MIN_PART_S) -> list[UncertainPart]:
    """The parts to demonstrate again: 2σ above the limit for ≥ ``min_part_s``, or too few demonstrations (GMM)."""
    t = path.times
    duration = float(t[-1]) if t[-1] > 0 else 1.0
    wide = path.position_spread > spread_limit_m
    # GMR needs two demonstrations to tell a spread; the Bayesian model's own uncertainty says where one is too
    # few, but not where none is at all when the parts on either side agree.
    thin = path.coverage < (MIN_COVERAGE if path.model == "gmr" else 1)
    parts = []
    for flags, kind in ((thin, "coverage"), (wide & ~thin, "spread")):
        for first, last in _runs(flags):
            if kind == "spread" and t[last] - t[first] < min_part_s:
                continue
            inside = slice(first, last + 1)
            spread = float(np.max(path.position_spread[inside]))
            least = int(np.min(path.coverage[inside]))
            if kind == "coverage":
                reason = ("no demonstration covers it" if least == 0 else
                          f"only {least} demonstration covers it; at least {MIN_COVERAGE} are needed to know its spread")
            else:
                reason = (f"the demonstrations disagree: 2σ of the TCP position up to {spread * 1000:.1f} mm "
                          f"(limit {spread_limit_m * 1000:.1f} mm)")
            parts.append(UncertainPart(float(t[first]), float(t[last]), float(t[first] / duration),
                                       float(t[last] / duration), reason, spread, least))
    return sorted(parts, key=lambda p: p.start_s)


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True."""
    f = np.concatenate([[False], np.asarray(flags, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(f.astype(int)))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]
