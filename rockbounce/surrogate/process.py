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

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .kernels import check_kernel, kernel_matrix

JITTER_START = 1e-12
JITTER_MAX = 1e-2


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

    def predict(self, x: np.ndarray, noise_gradient=0.0) -> tuple[np.ndarray, np.ndarray]:
        """Standardised mean and std of a new observation at rows of ``x`` in [0, 1], noise included
        (``noise_gradient`` of the new observations: a scalar or one per row).

        The exact reference (explicit differences, triangular solve); ``Surrogate`` has the fast path.
        """
        h = self.hyperparameters
        cross = kernel_matrix(np.asarray(x, dtype=np.float64), self.x, h.amplitude, h.lengthscales, self.kernel)
        v = scipy.linalg.solve_triangular(self.cholesky, cross.T, lower=True)
        variance = h.amplitude**2 + h.noise_variance(noise_gradient) - np.einsum("ij,ij->j", v, v)
        return cross @ self.alpha, np.sqrt(np.maximum(variance, 0.0))

    def posterior_covariance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Posterior covariance of the latent function between rows of ``a`` and ``b`` in [0, 1]
        (standardised scale, noise excluded): k(a, b) - k(a, X) K^-1 k(X, b)."""
        h = self.hyperparameters
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        v_a = scipy.linalg.solve_triangular(
            self.cholesky, kernel_matrix(self.x, a, h.amplitude, h.lengthscales, self.kernel), lower=True
        )
        v_b = (
            v_a
            if b is a
            else scipy.linalg.solve_triangular(
                self.cholesky, kernel_matrix(self.x, b, h.amplitude, h.lengthscales, self.kernel), lower=True
            )
        )
        return kernel_matrix(a, b, h.amplitude, h.lengthscales, self.kernel) - v_a.T @ v_b
