"""The factorised Gaussian process that predicts: numpy and scipy only (no JAX).

One zero-mean GP on [0, 1]^d inputs and standardised targets, given its hyperparameters
(``gp.train`` finds them).  Noise has two parts.  ``noise`` is constant on the standardised
scale.  ``physical_noise`` is constant on the physical scale of the output (relative to the
output's spread over the training runs): the simulator's scatter, which a logit or log
transform stretches where the output is near its bounds.  Row i gets the variance
``noise**2 + physical_noise**2 * g_i**2`` with ``g_i`` its ``noise_gradient``
(d z / d (y / spread), see ``transforms.Transform.noise_gradient``).

Runs at identical inputs are replicates (the same impact run again, e.g. with the
membrane grid shifted): the GP conditions on their precision-weighted mean, whose
noise variance is ``1 / sum(1 / v_j)``.  This is exact (the mean is sufficient for the
shared latent value), so the factorised model keeps one row per distinct input, and a
query costs no more than without them.

A diagonal jitter is added to the noise variance so that the Cholesky factor
always exists (duplicated inputs, constant outputs, a single run): it starts at
``JITTER_START * amplitude**2`` and grows tenfold until the factorisation
succeeds; the value actually used is kept.  It is small enough (1e-12 relative)
for noise-free data to be interpolated to ~1e-9 at the training points.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .kernels import check_kernel, kernel_matrix

JITTER_START = 1e-12
JITTER_MAX = 1e-2
# Where the sparse GP's jitter on the inducing covariance starts (relative to amplitude^2): that
# matrix has no noise on its diagonal, so it needs more than the exact GP's; training uses it too.
INDUCING_JITTER = 1e-8


@dataclass(frozen=True)
class Hyperparameters:
    """Amplitude, per-input lengthscales, noise std (standardised scale), physical noise (relative)."""

    amplitude: float
    lengthscales: np.ndarray
    noise: float
    physical_noise: float

    @classmethod
    def from_log(cls, theta: np.ndarray) -> Hyperparameters:
        theta = np.asarray(theta, dtype=np.float64)
        return cls(float(np.exp(theta[0])), np.exp(theta[1:-2]), float(np.exp(theta[-2])), float(np.exp(theta[-1])))

    def to_log(self) -> np.ndarray:
        return np.concatenate(
            [
                [math.log(self.amplitude)],
                np.log(self.lengthscales),
                [math.log(self.noise), math.log(self.physical_noise)],
            ]
        )

    def noise_variance(self, noise_gradient: np.ndarray) -> np.ndarray:
        """Noise variance (standardised scale) of observations with these ``noise_gradient`` values."""
        return self.noise**2 + self.physical_noise**2 * np.square(noise_gradient)


@dataclass(frozen=True)
class TrainingReport:
    """Outcome of each optimiser start: final negative log likelihood, and whether it failed."""

    negative_log_likelihood: np.ndarray
    failed: np.ndarray


def replicate_groups(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index of the first row of each distinct row of ``x``, in order of first appearance;
    each row's position among those distinct rows)."""
    _, first, inverse = np.unique(x, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    position = np.empty(len(order), dtype=np.int64)
    position[order] = np.arange(len(order))
    return first[order], position[inverse.ravel()]


def replicate_folds(x: np.ndarray, k: int, seed: int) -> list[np.ndarray]:
    """A seeded random partition of the distinct rows of ``x`` into ``k`` folds, as row indices:
    replicates stay in one fold, so no fold is scored on an impact it trained on.  The one partition
    of cross-validation and of the calibration's out-of-fold residuals."""
    first, group = replicate_groups(x)
    if not 2 <= k <= len(first):
        raise ValueError(f"k={k!r} is invalid: allowed an integer in [2, {len(first)}] (the number of distinct inputs)")
    folds = np.array_split(np.random.default_rng(seed).permutation(len(first)), k)
    return [np.flatnonzero(np.isin(group, fold)) for fold in folds]


def replicate_means(
    z: np.ndarray, row_variance: np.ndarray, group: np.ndarray, groups: int
) -> tuple[np.ndarray, np.ndarray]:
    """Precision-weighted mean of ``z`` per group and the noise variance of that mean."""
    precision = np.bincount(group, 1.0 / row_variance, minlength=groups)
    return np.bincount(group, z / row_variance, minlength=groups) / precision, 1.0 / precision


class GaussianProcess:
    """A factorised GP: Cholesky factor of the training covariance and ``alpha = K^-1 z``.

    ``x`` and ``z`` hold one row per distinct training input (replicates averaged, see the
    module), ``replicates`` the number of runs behind each.
    """

    def __init__(
        self,
        x: np.ndarray,
        z: np.ndarray,
        kernel: str,
        hyperparameters: Hyperparameters,
        noise_gradient: np.ndarray | None = None,
        jitter: float | None = None,
    ):
        """Factorise on runs ``x`` (n, d), ``z`` (n,), rows at identical inputs being replicates;
        ``noise_gradient`` per run (default 0: no physical noise); ``jitter`` (absolute
        variance) is where the jitter search starts."""
        x = np.asarray(x, dtype=np.float64)
        z = np.asarray(z, dtype=np.float64)
        noise_gradient = np.zeros(len(x)) if noise_gradient is None else np.asarray(noise_gradient, dtype=np.float64)
        self.kernel = check_kernel(kernel)
        self.hyperparameters = hyperparameters
        first, group = replicate_groups(x)
        self.x = x[first]
        self.replicates = np.bincount(group, minlength=len(first))
        row_variance = hyperparameters.noise_variance(noise_gradient)
        if len(first) == len(x):
            self.z, mean_variance = z, row_variance
        elif np.all(row_variance > 0.0):
            self.z, mean_variance = replicate_means(z, row_variance, group, len(first))
        else:
            raise ValueError("replicated inputs need a noise variance > 0 (noise or physical_noise)")
        amplitude2 = hyperparameters.amplitude**2
        covariance = kernel_matrix(self.x, self.x, hyperparameters.amplitude, hyperparameters.lengthscales, kernel)
        covariance[np.diag_indices_from(covariance)] += mean_variance
        jitter = JITTER_START * amplitude2 if jitter is None else jitter
        while True:
            try:
                factor = scipy.linalg.cholesky(covariance + jitter * np.eye(len(self.x)), lower=True)
                alpha = scipy.linalg.cho_solve((factor, True), self.z)
                if np.all(np.isfinite(alpha)):
                    break
            except np.linalg.LinAlgError:
                pass
            if jitter > JITTER_MAX * amplitude2:
                raise np.linalg.LinAlgError(f"covariance not positive definite even with jitter {jitter:g}")
            jitter *= 10.0
        self.jitter = float(jitter)
        self.cholesky = factor
        self.alpha = alpha

    @functools.cached_property
    def explained_factor(self) -> np.ndarray:
        """Upper-triangular U (n, n) with k*^T U U^T k* the variance the runs explain at a query
        (k* its covariances with ``x``): here L^-T, the inverse Cholesky factor transposed."""
        return scipy.linalg.solve_triangular(self.cholesky, np.eye(len(self.x)), lower=True).T

    def predict(self, x: np.ndarray, noise_gradient=0.0) -> tuple[np.ndarray, np.ndarray]:
        """Standardised mean and std of a new observation at rows of ``x`` in [0, 1], noise included
        (``noise_gradient`` of the new observations: a scalar or one per row).

        The exact reference (explicit differences, triangular solve); ``Surrogate`` has the fast path.
        """
        return _predict(self, x, noise_gradient)

    def posterior_covariance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Posterior covariance of the latent function between rows of ``a`` and ``b`` in [0, 1]
        (standardised scale, noise excluded): k(a, b) - k(a, X) K^-1 k(X, b)."""
        return _posterior_covariance(self, a, b)


def _cross(process, x: np.ndarray) -> np.ndarray:
    """k(x, X): the kernel between rows of ``x`` in [0, 1] and the process's own inputs."""
    h = process.hyperparameters
    return kernel_matrix(np.asarray(x, dtype=np.float64), process.x, h.amplitude, h.lengthscales, process.kernel)


def posterior_mean(process, x: np.ndarray) -> np.ndarray:
    """Standardised posterior mean at rows of ``x`` in [0, 1] (no std: no triangle solve)."""
    return _cross(process, x) @ process.alpha


def _predict(process, x: np.ndarray, noise_gradient) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of a new observation for a process with ``x``, ``alpha``, ``explained_factor``."""
    h = process.hyperparameters
    cross = _cross(process, x)
    v = process.explained_factor.T @ cross.T
    variance = h.amplitude**2 + h.noise_variance(noise_gradient) - np.einsum("ij,ij->j", v, v)
    return cross @ process.alpha, np.sqrt(np.maximum(variance, 0.0))


def _posterior_covariance(process, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    h = process.hyperparameters
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    factor = process.explained_factor.T
    v_a = factor @ kernel_matrix(process.x, a, h.amplitude, h.lengthscales, process.kernel)
    v_b = v_a if b is a else factor @ kernel_matrix(process.x, b, h.amplitude, h.lengthscales, process.kernel)
    return kernel_matrix(a, b, h.amplitude, h.lengthscales, process.kernel) - v_a.T @ v_b


def _jittered_cholesky(matrix: np.ndarray, jitter: float, limit: float, what: str) -> tuple[np.ndarray, float]:
    """(Lower Cholesky factor of ``matrix + jitter I``, the jitter used): the jitter grows tenfold
    until the factor exists, up to ``limit``; beyond it LinAlgError names ``what``."""
    while True:
        try:
            return scipy.linalg.cholesky(matrix + jitter * np.eye(len(matrix)), lower=True), jitter
        except np.linalg.LinAlgError:
            if jitter > limit:
                raise np.linalg.LinAlgError(f"{what} not positive definite even with jitter {jitter:g}") from None
            jitter *= 10.0


def _reversed_cholesky(matrix: np.ndarray, jitter: float) -> np.ndarray:
    """Upper-triangular U with U U^T = matrix + a jitter (from ``jitter``, see ``_jittered_cholesky``):
    the Cholesky factor of the matrix with rows and columns reversed, reversed back."""
    lower, _ = _jittered_cholesky(matrix[::-1, ::-1], jitter, JITTER_MAX, "matrix")
    return np.ascontiguousarray(lower[::-1, ::-1])


class SparseGaussianProcess:
    """A variational sparse GP (Titsias 2009, "VFE"): the runs seen through ``m`` inducing inputs.

    Its predictive mean and variance are the exact GP's with the training covariance replaced by
    its Nystrom approximation through the inducing inputs; a query costs m kernel evaluations
    (and an m x m triangle for its std), however many runs it was trained on.  With every distinct
    run as an inducing input it is the exact GP.  Each run keeps its own noise variance (replicates
    need no averaging).  Attributes as ``GaussianProcess``: ``x`` (the inducing inputs), ``alpha``,
    ``explained_factor``, ``jitter`` (on the inducing covariance, absolute variance), ``replicates``
    (the runs behind each distinct training input).
    """

    def __init__(
        self,
        x: np.ndarray,
        z: np.ndarray,
        kernel: str,
        hyperparameters: Hyperparameters,
        inducing: np.ndarray,
        noise_gradient: np.ndarray | None = None,
        jitter: float | None = None,
    ):
        """Condition on runs ``x`` (n, d), ``z`` (n,) through ``inducing`` (m, d) inputs in [0, 1];
        ``noise_gradient`` per run as for ``GaussianProcess``; ``jitter`` (absolute variance on the
        inducing covariance) is where the jitter search starts (default ``INDUCING_JITTER`` amplitude^2)."""
        x = np.asarray(x, dtype=np.float64)
        z = np.asarray(z, dtype=np.float64)
        noise_gradient = np.zeros(len(x)) if noise_gradient is None else np.asarray(noise_gradient, dtype=np.float64)
        self.kernel = check_kernel(kernel)
        self.hyperparameters = h = hyperparameters
        self.x = np.asarray(inducing, dtype=np.float64)
        self.replicates = np.bincount(replicate_groups(x)[1])
        row_variance = h.noise_variance(noise_gradient)
        if not np.all(row_variance > 0.0):
            raise ValueError("a sparse GP needs a noise variance > 0 (noise or physical_noise)")
        m = len(self.x)
        inducing_covariance = kernel_matrix(self.x, self.x, h.amplitude, h.lengthscales, kernel)
        factor, jitter = _jittered_cholesky(
            inducing_covariance,
            INDUCING_JITTER * h.amplitude**2 if jitter is None else jitter,
            JITTER_MAX * h.amplitude**2,
            "inducing covariance",
        )
        self.jitter = float(jitter)
        scale = 1.0 / np.sqrt(row_variance)
        v = scipy.linalg.solve_triangular(
            factor, kernel_matrix(self.x, x, h.amplitude, h.lengthscales, kernel), lower=True
        )
        v *= scale
        inner = scipy.linalg.cholesky(np.eye(m) + v @ v.T, lower=True)
        c = scipy.linalg.solve_triangular(inner, v @ (z * scale), lower=True)
        self.alpha = scipy.linalg.solve_triangular(
            factor.T, scipy.linalg.solve_triangular(inner.T, c, lower=False), lower=False
        )
        # explained variance k*^T (Kmm^-1 - Sigma) k* with Kmm^-1 - Sigma = Lm^-T (I - B^-1) Lm^-1
        remainder = np.eye(m) - scipy.linalg.cho_solve((inner, True), np.eye(m))
        upper = _reversed_cholesky(0.5 * (remainder + remainder.T), JITTER_START)
        self.explained_factor = scipy.linalg.solve_triangular(factor.T, upper, lower=False)

    def predict(self, x: np.ndarray, noise_gradient=0.0) -> tuple[np.ndarray, np.ndarray]:
        """Standardised mean and std of a new observation, as ``GaussianProcess.predict``."""
        return _predict(self, x, noise_gradient)

    def posterior_covariance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Posterior covariance of the latent function, as ``GaussianProcess.posterior_covariance``."""
        return _posterior_covariance(self, a, b)
