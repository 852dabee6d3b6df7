"""Bench group ``multidemo``: several demonstrations.

* ``dtw_1000x3_ms``: DTW with the default band (10 %) of two 1,000-sample 3-D paths, warping path
  included, against dtaidistance's C implementation (``dtw_ndim.distance``, the cost only) on the
  same pair. Budget 20 ms.
* ``gmm_gmr_5x1000x6_ms``: EM (20 components, from k-means) and GMR at 1,000 times on 5 demonstrations
  × 1,000 samples × 6 dimensions (+ time), against scikit-learn's ``GaussianMixture`` fitting the same
  data with the same size, tolerance and regularisation. Both with one BLAS thread, as the product
  runs EM. Budget 200 ms.
* ``mean_path_bic_5x1000x3_ms``: the product's whole TCP-position model (K by BIC, three starts at the
  chosen size, regression) on 5 × 1,000 samples, against one EM fit of the chosen size.

dtaidistance and scikit-learn are test dependencies (``pip install -e '.[test]'``).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from threadpoolctl import threadpool_limits

from kinteach_gui.bench.results import BenchResult, best_seconds
from kinteach_gui.core.errors import InputError
from kinteach_gui.motion.dtw import default_window, dtw
from kinteach_gui.motion.gmm import TOLERANCE, fit_gmm
from kinteach_gui.motion.several_demonstrations import fit_mean_path


def _path(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    s = t / t[-1]
    clean = np.column_stack([0.3 * np.cos(np.pi * s), 0.2 * np.sin(2 * np.pi * s), 0.12 * np.sin(np.pi * s) ** 2])
    return clean + 0.001 * rng.standard_normal(clean.shape)


def run(repeat: int, quick: bool) -> Iterator[BenchResult]:
    try:
        from dtaidistance import dtw_ndim
        from sklearn.mixture import GaussianMixture
    except ImportError as exc:
        raise InputError(f"bench group multidemo: its baselines need the test dependencies ({exc.name}); "
                         "install them with pip install -e '.[test]'") from None
    rng = np.random.default_rng(8)
    a = _path(np.linspace(0, 1, 1000), rng)
    b = _path(np.linspace(0, 1, 1000) ** 1.1, rng)
    window = default_window(1000, 1000)
    ours = best_seconds(lambda: dtw(a, b), repeat)
    theirs = best_seconds(lambda: dtw_ndim.distance(a, b, window=window, use_c=True), repeat)
    yield BenchResult("dtw_1000x3_ms", ours * 1e3, "ms", "dtaidistance_c_cost_only", theirs * 1e3,
                      {"window": window, "budget_ms": 20, "statistic": "best"})

    t = np.linspace(0, 10, 1000)
    data = np.vstack([np.column_stack([t] + [np.sin((k + 1) * 0.3 * t + d) + 0.01 * rng.standard_normal(1000)
                                            for k in range(6)]) for d in np.linspace(0, 0.05, 5)])
    reg = np.concatenate([[1e-6], np.full(6, 1e-8)])
    times = np.linspace(0, 10, 1000)

    def ours_fit() -> None:
        fit_gmm(data, 20, reg, rng=np.random.default_rng(0)).regress(times)

    def sklearn_fit() -> None:
        GaussianMixture(20, covariance_type="full", reg_covar=1e-8, tol=TOLERANCE, max_iter=300, random_state=0).fit(data)

    with threadpool_limits(limits=1, user_api="blas"):
        ours = best_seconds(ours_fit, repeat)
        theirs = best_seconds(sklearn_fit, repeat)
    iterations = fit_gmm(data, 20, reg, rng=np.random.default_rng(0)).n_iter
    yield BenchResult("gmm_gmr_5x1000x6_ms", ours * 1e3, "ms", "sklearn_gaussian_mixture_fit", theirs * 1e3,
                      {"components": 20, "samples": len(data), "em_iterations": iterations, "budget_ms": 200,
                       "statistic": "best"})
    if quick:
        return
    demos = [_path(np.linspace(0, 1, 1000), rng) for _ in range(5)]
    seconds = np.linspace(0, 10, 1000)
    whole = best_seconds(lambda: fit_mean_path(seconds, demos), repeat)
    chosen = fit_mean_path(seconds, demos).n_components
    points = np.vstack([np.column_stack([seconds, d]) for d in demos])
    with threadpool_limits(limits=1, user_api="blas"):
        one = best_seconds(lambda: fit_gmm(points, chosen, np.array([1e-6, 1e-8, 1e-8, 1e-8])), repeat)
    yield BenchResult("mean_path_bic_5x1000x3_ms", whole * 1e3, "ms", "one_em_fit_of_the_chosen_size", one * 1e3,
                      {"components": chosen, "statistic": "best"})
