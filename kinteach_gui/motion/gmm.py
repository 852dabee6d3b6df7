"""Gaussian mixture models by EM and Gaussian mixture regression (numpy only).

Seed 004: several demonstrations, aligned in time, are modelled as a GMM on (time, values); GMR
conditions it on time and gives the mean path and its covariance (the law of total covariance
over the components). The EM is the textbook one (Bishop, PRML §9.2) with k-means
initialisation and a diagonal regularisation, so it agrees with scikit-learn's
``GaussianMixture(covariance_type="full")`` started from the same parameters; GMR agrees with
the ``gmr`` package.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinteach_gui.core.errors import InputError

#: Mean log-likelihood change per sample that ends EM.
TOLERANCE = 1e-4
MAX_ITERATIONS = 300
#: A sample's log-density terms this far below its largest are left out of its sum (they are below its precision).
LOG_NEGLIGIBLE = 50.0
KMEANS_ITERATIONS = 30


@dataclass(frozen=True, eq=False)
class GaussianMixture:
    """A mixture of K Gaussians in D dimensions.

    Attributes
    ----------
    weights : (K,) array, summing to 1
    means : (K, D) array
    covariances : (K, D, D) array, symmetric positive definite
    log_likelihood : float
        Of the data it was fitted to (sum over samples); NaN when not fitted.
    n_iter : int
        EM iterations run.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    log_likelihood: float = float("nan")
    n_iter: int = 0

    @property
    def n_components(self) -> int:
        return len(self.weights)

    def n_parameters(self) -> int:
        d = self.means.shape[1]
        return (self.n_components - 1) + self.n_components * (d + d * (d + 1) // 2)

    def bic(self, n_samples: int) -> float:
        """Bayesian information criterion on the fitted data: −2 log L + p ln N (lower is better)."""
        return -2.0 * self.log_likelihood + self.n_parameters() * np.log(n_samples)

    def log_density(self, x: np.ndarray) -> np.ndarray:
        """log p(x) for x (N, D): (N,)."""
        return _logsumexp(_log_weighted_gaussians(np.asarray(x, dtype=float), self))

    def regress(self, t: np.ndarray, inputs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """GMR: the mean and covariance of the last D - ``inputs`` dimensions given the first ones.

        Parameters
        ----------
        t : (T,) or (T, inputs) array
            Values of the input dimensions (time [s]).

        Returns
        -------
        mean : (T, D - inputs) array
        covariance : (T, D - inputs, D - inputs) array
        """
        return condition(t, self.weights, self.means, self.covariances, inputs)


def condition(t: np.ndarray, weights: np.ndarray, means: np.ndarray, covariances: np.ndarray, inputs: int = 1,
              dof: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Condition a Gaussian (``dof`` None) or Student-t mixture on its first ``inputs`` dimensions.

    For a Student-t component (dof ν, scale Σ) the conditional is a Student-t with ν + d_in
    degrees of freedom whose scale grows with the input's Mahalanobis distance δ² from the
    component: (ν + δ²)/(ν + d_in) · Σ_y|t; its covariance is that × (ν + d_in)/(ν + d_in − 2).
    The mixture's covariance is the law of total covariance over the components.
    """
    x = np.asarray(t, dtype=float).reshape(len(t), -1)
    if x.shape[1] != inputs:
        raise InputError(f"GMR: expected inputs of {inputs} dimension(s), got shape {x.shape}")
    mu_in, mu_out = means[:, :inputs], means[:, inputs:]
    s_in = covariances[:, :inputs, :inputs]
    s_cross = covariances[:, inputs:, :inputs]
    s_out = covariances[:, inputs:, inputs:]
    gain = np.linalg.solve(s_in, np.transpose(s_cross, (0, 2, 1))).transpose(0, 2, 1)  # (K, out, in)
    s_cond = s_out - gain @ np.transpose(s_cross, (0, 2, 1))
    diff = x[None, :, :] - mu_in[:, None, :]  # (K, T, in)
    chol = np.linalg.cholesky(s_in)
    z = np.linalg.solve(chol[:, None], diff[..., None])[..., 0]  # (K, T, in)
    maha = np.sum(z**2, axis=2)  # (K, T)
    log_det = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)  # (K,)
    if dof is None:
        log_p = -0.5 * (maha + log_det[:, None] + inputs * np.log(2 * np.pi))
        scale = np.ones_like(maha)
    else:
        nu = dof[:, None]
        log_p = (_gammaln((nu + inputs) / 2) - _gammaln(nu / 2) - 0.5 * inputs * np.log(nu * np.pi)
                 - 0.5 * log_det[:, None] - 0.5 * (nu + inputs) * np.log1p(maha / nu))
        scale = (nu + maha) / (nu + inputs) * (nu + inputs) / (nu + inputs - 2)
    log_h = np.log(weights)[:, None] + log_p
    h = np.exp(log_h - _logsumexp(log_h.T)[None, :])  # (K, T)
    cond_means = mu_out[:, None, :] + np.einsum("koi,kti->kto", gain, diff)  # (K, T, out)
    mean = np.einsum("kt,kto->to", h, cond_means)
    second = np.einsum("kt,kop->top", h * scale, s_cond) + np.einsum("kt,kto,ktp->top", h, cond_means, cond_means)
    covariance = second - mean[:, :, None] * mean[:, None, :]
    return mean, 0.5 * (covariance + np.transpose(covariance, (0, 2, 1)))


def fit_gmm(x: np.ndarray, n_components: int, regularization: np.ndarray | float = 1e-6,
            initial: GaussianMixture | None = None, rng: np.random.Generator | None = None,
            max_iter: int = MAX_ITERATIONS, tol: float = TOLERANCE) -> GaussianMixture:
    """EM from ``initial`` (else from k-means) until the mean log-likelihood changes by < ``tol``.

    Parameters
    ----------
    x : (N, D) array
    regularization : float or (D,) array
        Added to each covariance's diagonal in every M-step (units² of each dimension).
    """
    data = _check_data(x, n_components)
    reg = np.broadcast_to(np.asarray(regularization, dtype=float), (data.shape[1],))
    centre = data.mean(axis=0)
    data = data - centre
    outer = _pair_products(data)
    if initial is not None:
        mixture = GaussianMixture(initial.weights, initial.means - centre, initial.covariances)
    else:
        mixture = kmeans_init(data, n_components, reg, rng or np.random.default_rng(0))
    previous = -np.inf
    log_likelihood = -np.inf
    iterations = 0
    for iterations in range(1, max_iter + 1):
        resp, log_totals = normalise(_log_weighted_gaussians(data, mixture, outer))
        log_likelihood = float(np.sum(log_totals))
        mixture = _m_step(data, resp, reg, outer)
        if abs(log_likelihood - previous) / len(data) < tol:
            break
        previous = log_likelihood
    # The log-likelihood of the parameters returned (the loop's is of those before the last M-step): BIC uses it.
    log_likelihood = float(np.sum(normalise(_log_weighted_gaussians(data, mixture, outer))[1]))
    return GaussianMixture(mixture.weights, mixture.means + centre, mixture.covariances, log_likelihood, iterations)


def select_by_bic(x: np.ndarray, components, regularization: np.ndarray | float, n_init: int = 3,
                  seed: int = 0, patience: int = 2) -> GaussianMixture:
    """The mixture with the lowest BIC over ``components`` (ascending), ``n_init`` k-means starts each.

    The search stops once ``patience`` sizes in a row have not lowered the BIC (it rises past its
    minimum: every size after costs more parameters than it explains).
    """
    data = _check_data(x, min(components))
    rng = np.random.default_rng(seed)
    best, best_bic, worse = None, np.inf, 0
    for k in components:
        if k > len(data):
            break
        improved = False
        for _ in range(n_init):
            mixture = fit_gmm(data, k, regularization, rng=rng)
            bic = mixture.bic(len(data))
            if bic < best_bic:
                best, best_bic, improved = mixture, bic, True
        worse = 0 if improved else worse + 1
        if worse >= patience:
            break
    return best


def kmeans_init(x: np.ndarray, n_components: int, regularization: np.ndarray, rng: np.random.Generator) -> GaussianMixture:
    """A mixture from k-means (k-means++ seeding, Lloyd's iterations on standardised data)."""
    scale = np.std(x, axis=0)
    z = x / np.where(scale > 0, scale, 1.0)
    centres = [z[rng.integers(len(z))]]
    nearest = np.sum((z - centres[0]) ** 2, axis=1)
    for _ in range(1, n_components):
        total = nearest.sum()
        pick = rng.choice(len(z), p=nearest / total) if total > 0 else rng.integers(len(z))
        centres.append(z[pick])
        nearest = np.minimum(nearest, np.sum((z - z[pick]) ** 2, axis=1))
    c = np.array(centres)
    labels = np.zeros(len(z), dtype=int)
    for iteration in range(KMEANS_ITERATIONS):
        distance = z @ (-2.0 * c.T) + np.sum(c**2, axis=1)[None, :]  # |z|² is the same for every centre
        new = np.argmin(distance, axis=1)
        if iteration and np.array_equal(new, labels):
            break
        labels = new
        counts = np.bincount(labels, minlength=n_components)
        sums = np.column_stack([np.bincount(labels, weights=z[:, j], minlength=n_components) for j in range(z.shape[1])])
        c = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], c)  # an empty cluster keeps its centre
    resp = np.zeros((len(x), n_components))
    resp[np.arange(len(x)), labels] = 1.0
    return _m_step(x, resp, regularization)


def _m_step(x: np.ndarray, resp: np.ndarray, reg: np.ndarray, outer: np.ndarray | None = None) -> GaussianMixture:
    """Weights, means and covariances from responsibilities (N, K); ``outer`` is `_pair_products` of x."""
    n, d = x.shape
    nk = resp.sum(axis=0) + 10 * np.finfo(float).eps
    means = resp.T @ x / nk[:, None]
    if outer is None:
        outer = _pair_products(x)
    # E[x xᵀ] − μ μᵀ in one product; EM runs on data centred on its mean, so the difference keeps its digits.
    rows, cols = np.triu_indices(d)
    second = np.empty((len(nk), d, d))
    second[:, rows, cols] = second[:, cols, rows] = resp.T @ outer
    covariances = second / nk[:, None, None] - means[:, :, None] * means[:, None, :]
    covariances[:, np.arange(d), np.arange(d)] += reg
    return GaussianMixture(nk / n, means, covariances)


def _log_weighted_gaussians(x: np.ndarray, mixture: GaussianMixture, outer: np.ndarray | None = None) -> np.ndarray:
    """log(π_k N(x_n | μ_k, Σ_k)): (N, K); ``outer`` is `_pair_products` of x when the caller has it."""
    d = x.shape[1]
    chol = np.linalg.cholesky(mixture.covariances)
    log_det = np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    out = squared_mahalanobis(x, mixture.means, chol, outer)
    out *= -0.5
    out += np.log(mixture.weights) - log_det - 0.5 * d * np.log(2 * np.pi)
    return out


def squared_mahalanobis(x: np.ndarray, means: np.ndarray, chol: np.ndarray, outer: np.ndarray | None = None) -> np.ndarray:
    """(x_n − μ_k)ᵀ Σ_k⁻¹ (x_n − μ_k) for every sample and component: (N, K).

    Parameters
    ----------
    x : (N, D) array, centred near its mean (the expansion below then keeps its digits)
    means : (K, D) array
    chol : (K, D, D) array
        Lower Cholesky factors of the Σ_k.
    outer : (N, D(D+1)/2) array, optional
        `_pair_products` of x, when the caller has it (EM does, for every iteration).

    Notes
    -----
    Two products, (x xᵀ)·P − 2 x·Pμ + μᵀPμ with P = Σ⁻¹ and x xᵀ's upper triangle: whitening each
    sample per component cost three times as much.
    """
    d = x.shape[1]
    inverse = np.linalg.inv(chol)
    precision = np.transpose(inverse, (0, 2, 1)) @ inverse  # (K, D, D)
    if outer is None:
        outer = _pair_products(x)
    p_mean = np.einsum("kde,ke->kd", precision, means)  # (K, D)
    rows, cols = np.triu_indices(d)
    out = outer @ (precision[:, rows, cols] * np.where(rows == cols, 1.0, 2.0)).T  # xᵀPx by symmetry
    out -= 2.0 * (x @ p_mean.T)
    out += np.einsum("kd,kd->k", means, p_mean)
    np.maximum(out, 0.0, out=out)  # a distance: rounding may leave -1e-12
    return out


def normalise(log_joint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Responsibilities from log joint densities (N, K), in place, and log Σ_k of each row: ((N, K), (N,)).

    Terms below e^-50 of a row's largest (K · 2e-22 against at least 1) do not change its sum in
    double precision: they are set to 0, and exp (10 ns a value without AVX-512) runs only on the
    few that count (about one in ten for a trajectory's mixture).
    """
    top = np.max(log_joint, axis=1)
    log_joint -= top[:, None]
    significant = log_joint > -LOG_NEGLIGIBLE
    log_joint[significant] = np.exp(log_joint[significant])
    log_joint[~significant] = 0.0
    total = log_joint.sum(axis=1)
    log_joint /= total[:, None]
    return log_joint, top + np.log(total)


def _pair_products(x: np.ndarray) -> np.ndarray:
    """x_a x_b per sample for a <= b (the upper triangle of x xᵀ, row by row): (N, D(D+1)/2)."""
    n, d = x.shape
    out = np.empty((n, d * (d + 1) // 2))
    start = 0
    for a in range(d):  # a row of the triangle at a time: a column gather costs three times as much
        np.multiply(x[:, a:a + 1], x[:, a:], out=out[:, start:start + d - a])
        start += d - a
    return out


def _logsumexp(a: np.ndarray) -> np.ndarray:
    """log Σ_k exp(a[n, k]): (N,)."""
    top = np.max(a, axis=1)
    return top + np.log(np.sum(np.exp(a - top[:, None]), axis=1))


def _check_data(x: np.ndarray, n_components: int) -> np.ndarray:
    data = np.asarray(x, dtype=float)
    if data.ndim != 2 or not np.all(np.isfinite(data)):
        raise InputError(f"GMM: the data must be a finite (N, D) array, got shape {data.shape}")
    if not 1 <= n_components <= len(data):
        raise InputError(f"GMM: {n_components} components need at least as many samples; got {len(data)}")
    return data


def _gammaln(x: np.ndarray) -> np.ndarray:
    """log Γ(x) for x > 0 (Lanczos, |error| < 1e-13), elementwise."""
    g = 7
    coef = (0.99999999999980993, 676.5203681218851, -1259.1392167224028, 771.32342877765313, -176.61502916214059,
            12.507343278686905, -0.13857109526572012, 9.9843695780195716e-6, 1.5056327351493116e-7)
    x = np.asarray(x, dtype=float)
    small = x < 0.5
    y = np.where(small, 1 - x, x) - 1
    a = np.full_like(y, coef[0])
    for i in range(1, g + 2):
        a = a + coef[i] / (y + i)
    tt = y + g + 0.5
    value = 0.5 * np.log(2 * np.pi) + (y + 0.5) * np.log(tt) - tt + np.log(a)
    return np.where(small, np.log(np.pi / np.abs(np.sin(np.pi * x))) - value, value)
