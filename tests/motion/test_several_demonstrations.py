"""Several demonstrations: DTW, EM, GMR and the Bayesian GMM against oracles and known answers."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from dtaidistance import dtw_ndim
from gmr import GMM as OracleGMM
from sklearn.mixture import GaussianMixture as OracleEM

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion import dtw as dtw_module
from kinteach_gui.motion.bayesian_gmm import digamma, fit_bayesian_gmm
from kinteach_gui.motion.dtw import default_window, dtw
from kinteach_gui.motion.gmm import _gammaln, fit_gmm, kmeans_init, select_by_bic
from kinteach_gui.motion.several_demonstrations import align_to_medoid, fit_mean_path, uncertain_parts
from tests.motion.several_helpers import (DURATION, PERIOD, demonstrations, exact_spread, jerk_rms, nearest_distance,
                                          taper, true_path, tremor, warped_times)

DENSE = true_path(np.linspace(0, DURATION, 20001))
REG = np.full(3, 1e-8)


def mean_path_of(demos, model="gmr"):
    aligned = align_to_medoid([p for _, p, _ in demos])
    reference = demos[aligned.reference]
    m = len(reference[0])
    values = [aligned.warpings[i].query_mean_on_reference(p, m) if i not in aligned.outliers else None
              for i, (_, p, _) in enumerate(demos)]
    path = fit_mean_path(reference[0], [v for v in values if v is not None], model=model)
    return aligned, reference, path


# --- DTW ---------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(40))
def test_dtw_cost_equals_dtaidistance(seed):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(2, 120, 2)
    d = int(rng.integers(1, 4))
    a, b = rng.random((n, d)), rng.random((m, d))
    window = int(rng.integers(1, 130))
    ours = dtw(a, b, window=window)
    assert ours.cost == pytest.approx(dtw_ndim.distance(a, b, window=window, use_c=True), abs=1e-9)
    # The path is a warping path and its cost is the one reported.
    steps = np.diff(ours.path, axis=0)
    assert tuple(ours.path[0]) == (0, 0) and tuple(ours.path[-1]) == (n - 1, m - 1)
    assert np.all((steps >= 0) & (steps <= 1)) and np.all(steps.sum(axis=1) >= 1)
    assert np.sqrt(np.sum((a[ours.path[:, 0]] - b[ours.path[:, 1]]) ** 2)) == pytest.approx(ours.cost, abs=1e-9)
    assert np.all(np.abs(ours.path[:, 1] - ours.path[:, 0]) <= max(0, abs(int(n) - int(m))) + window - 1)


def test_dtw_default_band_is_ten_percent_or_the_length_difference():
    assert default_window(1000, 1000) == 100
    assert default_window(1000, 700) == 300
    a = true_path(np.linspace(0, DURATION, 400))
    b = true_path(np.linspace(0, DURATION, 460))
    assert dtw(a, b).cost == pytest.approx(dtw_ndim.distance(a, b, window=60, use_c=True), abs=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_dtw_recovers_a_known_warp_within_one_sample(seed):
    rng = np.random.default_rng(seed)
    reference = true_path(np.arange(0, DURATION, PERIOD))
    times, truth_t = warped_times(rng, 0.08)
    query = true_path(truth_t)
    recovered = dtw(query, reference).reference_index(len(query))
    rms = np.sqrt(np.mean((recovered - truth_t / PERIOD) ** 2))
    assert rms <= 1.0, f"warp recovered to {rms:.2f} samples RMS"


def test_subsequence_dtw_finds_the_part_a_partial_demonstration_shows():
    reference = true_path(np.arange(0, DURATION, PERIOD))
    part = true_path(np.arange(1.8, 3.2, PERIOD)) + tremor(np.random.default_rng(3), 140, 0.0005)
    path = dtw(part, reference, subsequence=True).path
    assert abs(path[0, 1] - 180) <= 2 and abs(path[-1, 1] - 319) <= 2
    assert path[0, 0] == 0 and path[-1, 0] == len(part) - 1


def test_dtw_refuses_what_it_cannot_do_with_a_message(monkeypatch):
    with pytest.raises(InputError, match="dimensions"):
        dtw(np.zeros((5, 3)), np.zeros((5, 2)))
    with pytest.raises(InputError, match="finite"):
        dtw(np.array([[0.0], [np.nan]]), np.zeros((3, 1)))
    with pytest.raises(InputError, match="at least 2 samples"):
        dtw(np.zeros((1, 3)), np.zeros((5, 3)))
    monkeypatch.setattr(dtw_module, "MAX_CELLS", 10_000)
    with pytest.raises(InputError, match="cells, more than"):
        dtw(np.zeros((1000, 3)), np.zeros((1000, 3)))


# --- EM, BIC, GMR --------------------------------------------------------------------------------------------------

def _time_data(seed=1):
    rng = np.random.default_rng(seed)
    t = np.tile(np.linspace(0, 5, 1000), 5)
    return np.column_stack([t] + [np.sin(t * (k + 1)) + 0.01 * rng.standard_normal(len(t)) for k in range(6)])


def test_em_matches_scikit_learn_from_the_same_start():
    x = _time_data()
    start = kmeans_init(x, 8, np.full(7, 1e-6), np.random.default_rng(0))
    ours = fit_gmm(x, 8, 1e-6, initial=start, max_iter=25, tol=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # it did not converge in 25 iterations: the same 25 as ours
        oracle = OracleEM(8, covariance_type="full", reg_covar=1e-6, max_iter=25, tol=0.0, weights_init=start.weights,
                          means_init=start.means, precisions_init=np.linalg.inv(start.covariances)).fit(x)
    assert ours.n_iter == 25
    np.testing.assert_allclose(ours.weights, oracle.weights_, atol=1e-6)
    np.testing.assert_allclose(ours.means, oracle.means_, atol=1e-6)
    np.testing.assert_allclose(ours.covariances, oracle.covariances_, atol=1e-6)
    assert ours.log_density(x).mean() == pytest.approx(oracle.score(x), abs=1e-6)


def test_gmr_matches_the_gmr_package():
    x = _time_data()
    mixture = fit_gmm(x, 10, 1e-6)
    oracle = OracleGMM(10, priors=mixture.weights, means=mixture.means, covariances=mixture.covariances)
    t = np.linspace(-0.5, 5.5, 61)  # outside the data too
    mean, covariance = mixture.regress(t)
    np.testing.assert_allclose(mean, oracle.predict(np.array([0]), t[:, None]), atol=1e-6)
    expected = np.array([oracle.condition([0], np.array([v])).to_mvn().covariance for v in t])
    np.testing.assert_allclose(covariance, expected, atol=1e-6)


def test_bic_finds_the_number_of_clusters():
    rng = np.random.default_rng(4)
    centres = np.array([[0, 0], [5, 0], [0, 5], [5, 5], [10, 10]])
    x = np.vstack([c + 0.4 * rng.standard_normal((150, 2)) for c in centres])
    assert select_by_bic(x, range(1, 10), 1e-6, n_init=3, patience=9).n_components == 5


def test_special_functions_agree_with_known_values():
    import math
    for v in (0.1, 0.5, 1.0, 2.5, 10.0, 1e4):
        assert _gammaln(np.array([v]))[0] == pytest.approx(math.lgamma(v), abs=1e-12)
    assert digamma(np.array([1.0]))[0] == pytest.approx(-0.5772156649015329, abs=1e-12)
    assert digamma(np.array([0.5]))[0] == pytest.approx(-1.9635100260214235, abs=1e-12)
    assert digamma(np.array([10.0]))[0] == pytest.approx(2.251752589066721, abs=1e-12)


def test_gmm_refuses_too_few_samples():
    with pytest.raises(InputError, match="components need at least"):
        fit_gmm(np.zeros((3, 2)), 5)


# --- Several demonstrations of one path ----------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(3))
def test_the_mean_of_five_is_closer_to_the_path_and_smoother_than_each(seed):
    demos = demonstrations(seed, tremor_m=0.0015, speed_variation=0.04)
    aligned, _, path = mean_path_of(demos)
    assert aligned.outliers == ()
    demo_rms = [np.sqrt(np.mean(nearest_distance(p, DENSE) ** 2)) for _, p, _ in demos]
    mean_rms = np.sqrt(np.mean(nearest_distance(path.mean, DENSE) ** 2))
    assert mean_rms < np.mean(demo_rms), (mean_rms, demo_rms)
    assert jerk_rms(path.mean) < min(jerk_rms(p) for _, p, _ in demos)
    assert uncertain_parts(path) == []  # 1.5 mm of tremor is no disagreement
    # The mean ends where the demonstrations end, on average (each end has its tremor: 1.2–4.7 mm from the path's).
    ends = np.mean([p[-1] for _, p, _ in demos], axis=0)
    assert np.linalg.norm(path.mean[-1] - ends) < 0.003
    assert np.linalg.norm(path.mean[-1] - DENSE[-1]) < np.mean([np.linalg.norm(p[-1] - DENSE[-1]) for _, p, _ in demos])


def _across(t_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors across the true path at the true times: in its plane's normal, and z."""
    tangent = np.gradient(true_path(t_true), axis=0)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0], np.zeros(len(t_true))])
    return normal / np.linalg.norm(normal, axis=1)[:, None], np.tile([0.0, 0.0, 1.0], (len(t_true), 1))


@pytest.mark.parametrize("seed", (7, 8))
def test_a_segment_with_a_wider_spread_shows_in_the_band_and_only_it_is_flagged(seed):
    rng = np.random.default_rng(seed)
    segment = (2.0, 3.0)
    wide, narrow = exact_spread(5, 0.005, rng), exact_spread(5, 0.001, rng)
    demos = []
    for d, (times, positions, truth_t) in enumerate(demonstrations(seed + 4, tremor_m=0.0, speed_variation=0.04)):
        weight = taper(truth_t, segment)[:, None]
        normal, up = _across(truth_t)
        offset = lambda o: o[1] * normal + o[2] * up  # noqa: E731 - across the path: along it, DTW takes it as timing
        demos.append((times, positions + offset(narrow[d]) * (1 - weight) + offset(wide[d]) * weight, truth_t))
    _, reference, path = mean_path_of(demos)
    truth_t = reference[2]
    normal, up = _across(truth_t)
    inside = (truth_t > segment[0] + 0.3) & (truth_t < segment[1] - 0.3)
    outside = (truth_t < segment[0] - 0.3) | (truth_t > segment[1] + 0.3)
    for axis in (normal, up):
        band = 2 * np.sqrt(np.einsum("ti,tij,tj->t", axis, path.covariance, axis))
        assert np.median(band[inside]) == pytest.approx(0.010, rel=0.3)
        assert np.median(band[outside]) == pytest.approx(0.002, rel=0.3)
    parts = uncertain_parts(path)
    assert len(parts) == 1, [p.to_dict() for p in parts]
    start, end = np.interp([parts[0].start_s, parts[0].end_s], reference[0], truth_t)
    assert segment[0] <= start and end <= segment[1]
    assert end - start >= 0.5
    assert "disagree" in parts[0].reason and parts[0].spread_m > 0.010


def test_an_outlier_demonstration_is_left_out():
    demos = demonstrations(5, count=5)
    times, positions, truth_t = demos[2]
    demos[2] = (times, positions + np.array([0.0, 0.0, 0.08]) * taper(truth_t, (1.0, 4.0))[:, None], truth_t)
    aligned, _, _ = mean_path_of(demos)
    assert aligned.outliers == (2,)


def test_too_few_demonstrations_are_flagged_everywhere():
    demos = demonstrations(6, count=1)
    _, _, path = mean_path_of(demos)
    parts = uncertain_parts(path)
    assert len(parts) == 1 and parts[0].start_phase == 0 and parts[0].end_phase == 1
    assert "only 1 demonstration" in parts[0].reason


# --- The Bayesian GMM and partial demonstrations ----------------------------------------------------------------------

def _gapped(seed: int, gap=(2.0, 3.0)):
    """Five demonstrations on the reference's clock with nothing in ``gap`` (true-time seconds)."""
    demos = demonstrations(seed, tremor_m=0.001)
    aligned = align_to_medoid([p for _, p, _ in demos])
    reference = demos[aligned.reference]
    m = len(reference[0])
    values = []
    for i, (_, p, _) in enumerate(demos):
        v = aligned.warpings[i].query_mean_on_reference(p, m)
        v[(reference[2] > gap[0]) & (reference[2] < gap[1])] = np.nan
        values.append(v)
    return reference, values


@pytest.mark.parametrize("seed", (21, 22))
def test_the_bayesian_model_is_uncertain_where_nobody_demonstrated_and_one_partial_demonstration_clears_it(seed):
    reference, values = _gapped(seed)
    times, truth_t = reference[0], reference[2]
    gap = (truth_t > 2.1) & (truth_t < 2.9)
    covered = (truth_t < 1.8) | (truth_t > 3.2)
    before = fit_mean_path(times, values, model="bgmm")
    assert np.max(before.position_spread[gap]) >= 3 * np.median(before.position_spread[covered])
    flagged = uncertain_parts(before)
    assert any(p.coverage == 0 and "no demonstration covers it" in p.reason for p in flagged)
    # One partial demonstration of 1.8–3.2 s, aligned where it matches the reference.
    rng = np.random.default_rng(seed + 100)
    part_truth = np.arange(1.8, 3.2, PERIOD)
    part = true_path(part_truth) + tremor(rng, len(part_truth), 0.001)
    warping = dtw(part, reference[1], subsequence=True)
    after = fit_mean_path(times, [*values, warping.query_mean_on_reference(part, len(times))], model="bgmm")
    assert np.max(after.position_spread[gap]) < np.max(before.position_spread[gap]) / 3
    assert not any(p.end_s > times[np.argmax(gap)] and p.start_s < times[len(gap) - 1 - np.argmax(gap[::-1])]
                   for p in uncertain_parts(after)), [p.to_dict() for p in uncertain_parts(after)]
    assert np.linalg.norm(after.mean[-1] - DENSE[-1]) < 0.005  # still reaches its goal
    assert np.sqrt(np.mean(nearest_distance(after.mean[gap], DENSE) ** 2)) < 0.005


def test_the_bayesian_model_leaves_out_components_it_did_not_use():
    rng = np.random.default_rng(23)
    centres = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, -0.5]])  # three clusters of (time, value)
    data = np.vstack([c + 0.05 * rng.standard_normal((200, 2)) for c in centres])
    posterior = fit_bayesian_gmm(data, 12, np.array([1e-6, 1e-6]))
    unused = posterior.counts < 1
    assert np.sort(posterior.counts)[-3:].sum() > 0.85 * len(data), posterior.counts  # three clusters, three components
    t = np.linspace(-0.5, 2.5, 31)
    mean, covariance = posterior.regress(t)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(covariance))
    # What the regression uses: the same as conditioning on the kept components alone.
    from kinteach_gui.motion.gmm import condition
    nu, locations, scales = posterior.predictive()
    kept = posterior.weights[~unused] / posterior.weights[~unused].sum()
    expected = condition(t, kept, locations[~unused], scales[~unused], dof=nu[~unused])
    np.testing.assert_allclose(mean, expected[0])
    np.testing.assert_allclose(covariance, expected[1])


def test_the_student_t_conditional_matches_sampling():
    rng = np.random.default_rng(12)
    nu, mean = 6.0, np.array([1.0, 2.0, -1.0])
    scale = np.array([[0.5, 0.2, 0.1], [0.2, 0.4, 0.05], [0.1, 0.05, 0.3]])
    from kinteach_gui.motion.gmm import condition
    t0 = 1.8
    got_mean, got_cov = condition(np.array([t0]), np.array([1.0]), mean[None], scale[None], dof=np.array([nu]))
    # Sample the joint Student-t, keep the samples whose first value is near t0.
    z = rng.multivariate_normal(np.zeros(3), scale, size=4_000_000)
    w = rng.chisquare(nu, size=len(z)) / nu
    x = mean + z / np.sqrt(w)[:, None]
    near = np.abs(x[:, 0] - t0) < 0.01
    np.testing.assert_allclose(got_mean[0], x[near, 1:].mean(axis=0), atol=0.02)
    np.testing.assert_allclose(got_cov[0], np.cov(x[near, 1:].T), atol=0.03)
