"""A variational Bayesian GMM with a Dirichlet-process prior, and its predictive regression (numpy only).

CoLLaboratE D4.2 (partial demonstrations; Pignat & Calinon, "Bayesian Gaussian mixture model for
robotic policy imitation", RA-L 2019): the posterior predictive of each component is a Student-t,
so conditioning on time gives a covariance that grows where the data are few or absent — the
epistemic uncertainty that says where to demonstrate again. The updates are Bishop's (PRML
§10.2) with a truncated stick-breaking prior on the weights, as in scikit-learn's
``BayesianGaussianMixture(weight_concentration_prior_type="dirichlet_process")``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinteach_gui.motion.gmm import (_check_data, _log_weighted_gaussians, _m_step, _pair_products, condition, kmeans_init,
                                     normalise, squared_mahalanobis)

MAX_ITERATIONS = 300
#: Mean change of the responsibilities per iteration that ends the updates.
TOLERANCE = 1e-5


@dataclass(frozen=True, eq=False)
class BayesianMixture:
    """The variational posterior of a Gaussian mixture (K components, D dimensions).

    Attributes
    ----------
    concentration : (K, 2) array
        Beta(a_k, b_k) of each stick-breaking fraction.
    mean_precision : (K,) array
        β_k.
    means : (K, D) array
        m_k.
    dof : (K,) array
        ν_k of the Wishart.
    scale_inverse : (K, D, D) array
        W_k⁻¹ of the Wishart.
    n_iter : int
    """

    concentration: np.ndarray
    mean_precision: np.ndarray
    means: np.ndarray
    dof: np.ndarray
    scale_inverse: np.ndarray
    n_iter: int = 0

    @property
    def weights(self) -> np.ndarray:
        """E[π_k] under the stick-breaking posterior: (K,)."""
        a, b = self.concentration[:, 0], self.concentration[:, 1]
        stick = a / (a + b)
        rest = np.concatenate([[1.0], np.cumprod(b / (a + b))[:-1]])
        w = stick * rest
        return w / w.sum()

    def predictive(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each component's posterior predictive Student-t (Bishop eq. 10.81).

        Returns
        -------
        dof : (K,) array, ν_k + 1 − D
        locations : (K, D) array
        scales : (K, D, D) array, (1 + β_k) / (β_k (ν_k + 1 − D)) · W_k⁻¹
        """
        d = self.means.shape[1]
        nu = self.dof + 1 - d
        scales = ((1 + self.mean_precision) / (self.mean_precision * nu))[:, None, None] * self.scale_inverse
        return nu, self.means, scales

    def regress(self, t: np.ndarray, inputs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The predictive mean (T, D − inputs) and covariance (T, D − inputs, D − inputs) given the inputs.

        Components the data left empty (under one sample's worth: the truncated process's unused
        sticks, whose predictive is the prior's, not the data's) are left out.
        """
        nu, locations, scales = self.predictive()
        used = self.counts >= 1.0
        weights = self.weights[used]
        return condition(t, weights / weights.sum(), locations[used], scales[used], inputs, dof=nu[used])

    @property
    def counts(self) -> np.ndarray:
        """The data each component explains (Σ_n r_nk): (K,)."""
        return self.concentration[:, 0] - 1.0


def fit_bayesian_gmm(x: np.ndarray, n_components: int, regularization: np.ndarray | float = 1e-6,
                     concentration_prior: float | None = None, mean_precision_prior: float = 1e-6,
                     covariance_prior: np.ndarray | None = None,
                     rng: np.random.Generator | None = None, max_iter: int = MAX_ITERATIONS,
                     tol: float = TOLERANCE) -> BayesianMixture:
    """Variational updates from a k-means start.

    Parameters
    ----------
    x : (N, D) array
    n_components : int
        Truncation of the Dirichlet process: the most components the posterior may use.
    regularization : float or (D,) array
        Added to each component's scatter's diagonal (units² of each dimension).
    concentration_prior : float, optional
        γ of the stick-breaking prior (default 1/K: few components).
    mean_precision_prior : float
        β₀ of the means' Gaussian prior, in units of the components' own precision: the means'
        prior covariance is Σ_k / β₀. Nearly uninformative by default — with the prior
        covariance as small as the regularisation, β₀ = 1 (scikit-learn's default) would hold
        every mean within a few millimetres of the data's centre (measured: 21 mm RMS off a
        5 s path).
    covariance_prior : (D, D) array, optional
        The components' covariance expected a priori (the Wishart's W₀⁻¹ / ν₀); default the
        regularisation (the data, not the prior, then set the spread wherever there are data).
    """
    data = _check_data(x, n_components)
    d = data.shape[1]
    reg = np.broadcast_to(np.asarray(regularization, dtype=float), (d,))
    prior = _Prior(1.0 / n_components if concentration_prior is None else float(concentration_prior),
                   float(mean_precision_prior), data.mean(axis=0), float(d),
                   d * (np.diag(reg) if covariance_prior is None else np.asarray(covariance_prior, dtype=float)))
    # The updates run on data centred on the prior's mean, the data's own: the moments' E[x xᵀ] − μ μᵀ and the
    # Mahalanobis expansion keep their digits.
    centred = data - prior.mean
    outer = _pair_products(centred)
    start = kmeans_init(centred, n_components, reg, rng or np.random.default_rng(0))
    resp = normalise(_log_weighted_gaussians(centred, start, outer))[0]
    posterior = _update(centred, resp, reg, prior, outer)
    iterations = 0
    for iterations in range(1, max_iter + 1):
        new = normalise(_expected_log_joint(centred, posterior, outer))[0]
        posterior = _update(centred, new, reg, prior, outer)
        change = float(np.mean(np.abs(new - resp)))
        resp = new
        if change < tol:
            break
    return BayesianMixture(posterior.concentration, posterior.mean_precision, posterior.means + prior.mean, posterior.dof,
                           posterior.scale_inverse, iterations)


@dataclass(frozen=True)
class _Prior:
    concentration: float
    mean_precision: float
    mean: np.ndarray
    dof: float
    scale_inverse: np.ndarray


def _update(centred: np.ndarray, resp: np.ndarray, reg: np.ndarray, prior: _Prior, outer: np.ndarray) -> BayesianMixture:
    """The posterior from responsibilities (N, K) on data centred on the prior's mean (its means centred too).

    The weighted counts, means and regularised scatters are EM's M-step.
    """
    n = len(centred)
    moments = _m_step(centred, resp, reg, outer)
    nk = moments.weights * n
    offsets = moments.means  # x̄_k − m₀
    later = np.cumsum(nk[::-1])[::-1] - nk  # data in the components after k
    concentration = np.column_stack([1.0 + nk, prior.concentration + later])
    beta = prior.mean_precision + nk
    means = (nk / beta)[:, None] * offsets  # (β₀ m₀ + N_k x̄_k) / β_k − m₀
    dof = prior.dof + nk
    scale_inverse = (prior.scale_inverse + nk[:, None, None] * moments.covariances
                     + (nk * prior.mean_precision / beta)[:, None, None] * offsets[:, :, None] * offsets[:, None, :])
    return BayesianMixture(concentration, beta, means, dof, scale_inverse)


def _expected_log_joint(centred: np.ndarray, q: BayesianMixture, outer: np.ndarray) -> np.ndarray:
    """E[log π_k] + E[log N(x_n | μ_k, Λ_k⁻¹)] under the posterior (means centred like the data): (N, K)."""
    d = centred.shape[1]
    a, b = q.concentration[:, 0], q.concentration[:, 1]
    total = digamma(a + b)
    log_w = digamma(a) - total + np.concatenate([[0.0], np.cumsum(digamma(b) - total)[:-1]])
    chol = np.linalg.cholesky(q.scale_inverse)  # W_k⁻¹ = L Lᵀ: (x − m)ᵀ W_k (x − m) is a Mahalanobis distance under W_k⁻¹
    log_det_w = -2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    log_lambda = np.sum(digamma(0.5 * (q.dof[:, None] - np.arange(d))), axis=1) + d * np.log(2.0) + log_det_w
    out = squared_mahalanobis(centred, q.means, chol, outer)
    out *= -0.5 * q.dof
    out += log_w + 0.5 * log_lambda - 0.5 * d / q.mean_precision - 0.5 * d * np.log(2 * np.pi)
    return out


def digamma(x: np.ndarray) -> np.ndarray:
    """ψ(x) for x > 0, elementwise (recurrence to x + 10, then the asymptotic series; relative error < 1e-14)."""
    x = np.asarray(x, dtype=float)
    shifted = x + 10.0
    inv2 = 1.0 / (shifted * shifted)
    series = (np.log(shifted) - 0.5 / shifted
              - inv2 * (1 / 12 - inv2 * (1 / 120 - inv2 * (1 / 252 - inv2 * (1 / 240 - inv2 / 132)))))
    return series - np.sum(1.0 / (x[..., None] + np.arange(10.0)), axis=-1)
