"""One zero-mean Gaussian process on [0, 1]^d inputs and standardised targets.

Hyperparameters (signal amplitude, one lengthscale per input, noise standard
deviation, all on the standardised scale; and a physical noise) maximise the log
marginal likelihood:
L-BFGS-B over their logarithms within ``LOG_BOUNDS``, with exact JAX gradients
(jitted), from a default start plus seeded random restarts.  The runs and the
distinct inputs are padded to multiples of 32 rows that do not change the likelihood,
so one compilation serves cross-validation folds and outputs with dropped runs.

A diagonal jitter is added to the noise variance so that the Cholesky factor
always exists (duplicated inputs, constant outputs, a single run): it starts at
``JITTER_START * amplitude**2`` and grows tenfold until the factorisation
succeeds; the value actually used is kept.  It is small enough (1e-12 relative)
for noise-free data to be interpolated to ~1e-9 at the training points.

Noise has two parts.  ``noise`` is constant on the standardised scale.
``physical_noise`` is constant on the physical scale of the output (relative to
the output's spread over the training runs): the simulator's scatter, which a
logit or log transform stretches where the output is near its bounds.  Row i
gets the variance ``noise**2 + physical_noise**2 * g_i**2`` with ``g_i`` its
``noise_gradient`` (d z / d (y / spread), see ``transforms.Transform.noise_gradient``).

Runs at identical inputs are replicates (the same impact run again, e.g. with the
membrane grid shifted): the GP conditions on their precision-weighted mean, whose
noise variance is ``1 / sum(1 / v_j)``, and the likelihood adds the replicates'
scatter about that mean.  This is exact (the mean is sufficient for the shared latent
value), so the replicates pin the noise down while the factorised model keeps one row
per distinct input, and a query costs no more than without them.

The factorised model predicts in float64 with numpy, BLAS and one compiled kernel pass
(``_kernels.c``); JAX is only used to train.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.optimize

from .kernels import check_kernel, kernel_matrix

LOG_BOUNDS = {
    "amplitude": (math.log(1e-3), math.log(1e1)),
    "lengthscale": (math.log(1e-2), math.log(1e1)),
    "noise": (math.log(1e-6), math.log(1e0)),
    "physical_noise": (math.log(1e-6), math.log(1e0)),
}
# Where random restarts start: a narrower, plausible part of the bounds.
_RESTART_RANGE = {
    "amplitude": (math.log(0.3), math.log(3.0)),
    "lengthscale": (math.log(0.05), math.log(3.0)),
    "noise": (math.log(1e-5), math.log(0.3)),
    "physical_noise": (math.log(1e-4), math.log(0.1)),
}
_DEFAULT_START = {"amplitude": 1.0, "lengthscale": 0.5, "noise": 1e-2, "physical_noise": 1e-3}
JITTER_START = 1e-12
JITTER_MAX = 1e-2
_FAILED_OBJECTIVE = 1e25  # returned to the optimiser where the likelihood is not finite
_MAX_ITERATIONS = 300
_PAD_MULTIPLE = 32  # the likelihood is compiled for n rounded up to this: one compilation serves many n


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
        return np.concatenate([[math.log(self.amplitude)], np.log(self.lengthscales),
                               [math.log(self.noise), math.log(self.physical_noise)]])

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


def replicate_means(z: np.ndarray, row_variance: np.ndarray, group: np.ndarray,
                    groups: int) -> tuple[np.ndarray, np.ndarray]:
    """Precision-weighted mean of ``z`` per group and the noise variance of that mean."""
    precision = np.bincount(group, 1.0 / row_variance, minlength=groups)
    return np.bincount(group, z / row_variance, minlength=groups) / precision, 1.0 / precision


class GaussianProcess:
    """A factorised GP: Cholesky factor of the training covariance and ``alpha = K^-1 z``.

    ``x`` and ``z`` hold one row per distinct training input (replicates averaged, see the
    module), ``replicates`` the number of runs behind each.
    """

    def __init__(self, x: np.ndarray, z: np.ndarray, kernel: str, hyperparameters: Hyperparameters,
                 noise_gradient: np.ndarray | None = None, jitter: float | None = None):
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


def _negative_log_likelihood(theta, x, z, noise_gradient, group, row_mask, mask, kernel):
    """-log p(runs z | theta), GP on the distinct inputs ``x``, run i at ``x[group[i]]``.

    Rows of ``z`` where ``row_mask`` is 0 and rows of ``x`` where ``mask`` is 0 are padding:
    padded inputs are decoupled with unit variance and a zero mean.
    """
    amplitude = jnp.exp(theta[0])
    lengthscales = jnp.exp(theta[1:-2])
    row_variance = jnp.exp(2.0 * theta[-2]) + jnp.exp(2.0 * theta[-1]) * noise_gradient**2
    precision = jax.ops.segment_sum(row_mask / row_variance, group, num_segments=x.shape[0])
    mean_variance = 1.0 / jnp.where(mask > 0, precision, 1.0)
    z_mean = jax.ops.segment_sum(row_mask * z / row_variance, group, num_segments=x.shape[0]) * mean_variance
    # the replicates' scatter about their mean: 0 when every input is distinct
    residual = z - z_mean[group]
    scatter = 0.5 * (jnp.sum(row_mask * (residual**2 / row_variance + jnp.log(row_variance)))
                     - jnp.sum(mask * jnp.log(mean_variance))
                     + (jnp.sum(row_mask) - jnp.sum(mask)) * math.log(2.0 * math.pi))
    covariance = kernel_matrix(x, x, amplitude, lengthscales, kernel, xp=jnp) * jnp.outer(mask, mask)
    covariance = covariance + jnp.diag((mean_variance + JITTER_START * amplitude**2) * mask + (1.0 - mask))
    factor = jnp.linalg.cholesky(covariance)
    w = jax.scipy.linalg.solve_triangular(factor, z_mean, lower=True)
    n = jnp.sum(mask)
    return (0.5 * jnp.dot(w, w) + jnp.sum(jnp.log(jnp.diag(factor))) + 0.5 * n * math.log(2.0 * math.pi)
            + scatter)


_value_and_grad = jax.jit(jax.value_and_grad(_negative_log_likelihood), static_argnames="kernel")


def _padded(n: int) -> int:
    return -(-n // _PAD_MULTIPLE) * _PAD_MULTIPLE


def _likelihood_arguments(x: np.ndarray, z: np.ndarray, noise_gradient: np.ndarray) -> tuple:
    """The padded arrays ``_negative_log_likelihood`` takes after ``theta``, for runs ``x``, ``z``."""
    first, group = replicate_groups(x)
    distinct, rows = _padded(len(first)), _padded(len(x))
    return (jnp.asarray(np.concatenate([x[first], np.zeros((distinct - len(first), x.shape[1]))])),
            jnp.asarray(np.concatenate([z, np.zeros(rows - len(x))])),
            jnp.asarray(np.concatenate([noise_gradient, np.zeros(rows - len(x))])),
            jnp.asarray(np.concatenate([group, np.zeros(rows - len(x), dtype=np.int64)])),
            jnp.asarray(np.arange(rows) < len(x), dtype=jnp.float64),
            jnp.asarray(np.arange(distinct) < len(first), dtype=jnp.float64))


def _bounds(dimensions: int) -> list[tuple[float, float]]:
    return ([LOG_BOUNDS["amplitude"]] + [LOG_BOUNDS["lengthscale"]] * dimensions
            + [LOG_BOUNDS["noise"], LOG_BOUNDS["physical_noise"]])


def _starts(dimensions: int, restarts: int, rng: np.random.Generator) -> list[np.ndarray]:
    default = Hyperparameters(_DEFAULT_START["amplitude"], np.full(dimensions, _DEFAULT_START["lengthscale"]),
                              _DEFAULT_START["noise"], _DEFAULT_START["physical_noise"]).to_log()
    starts = [default]
    for _ in range(restarts - 1):
        starts.append(np.concatenate([
            [rng.uniform(*_RESTART_RANGE["amplitude"])],
            rng.uniform(*_RESTART_RANGE["lengthscale"], size=dimensions),
            [rng.uniform(*_RESTART_RANGE["noise"]), rng.uniform(*_RESTART_RANGE["physical_noise"])],
        ]))
    return starts


def train(x: np.ndarray, z: np.ndarray, kernel: str, restarts: int, rng: np.random.Generator,
          noise_gradient: np.ndarray | None = None) -> tuple[GaussianProcess, TrainingReport]:
    """Maximum-marginal-likelihood GP on runs ``x`` (n, d) in [0, 1] and standardised ``z`` (n,),
    with ``noise_gradient`` (n,) per run (default 0: the physical noise has no effect); runs at
    identical inputs are replicates.

    ``restarts`` optimiser starts: the default one, then ``restarts - 1`` random ones.
    A start fails when its final likelihood is not finite; if all fail the
    default hyperparameters are kept.
    """
    check_kernel(kernel)
    if restarts < 1:
        raise ValueError(f"restarts={restarts!r} is invalid: allowed an integer >= 1")
    x = np.asarray(x, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    noise_gradient = np.zeros(len(x)) if noise_gradient is None else np.asarray(noise_gradient, dtype=np.float64)
    arguments = _likelihood_arguments(x, z, noise_gradient)

    def objective(theta):
        value, gradient = _value_and_grad(jnp.asarray(theta), *arguments, kernel=kernel)
        value, gradient = float(value), np.asarray(gradient, dtype=np.float64)
        if not (math.isfinite(value) and np.all(np.isfinite(gradient))):
            return _FAILED_OBJECTIVE, np.zeros_like(theta)
        return value, gradient

    starts = _starts(x.shape[1], restarts, rng)
    finals, values = [], []
    for start in starts:
        result = scipy.optimize.minimize(objective, start, jac=True, method="L-BFGS-B", bounds=_bounds(x.shape[1]),
                                         options={"maxiter": _MAX_ITERATIONS})
        value = float(_value_and_grad(jnp.asarray(result.x), *arguments, kernel=kernel)[0])
        finals.append(result.x)
        values.append(value if math.isfinite(value) else math.inf)
    values = np.asarray(values)
    failed = ~np.isfinite(values)
    best = starts[0] if failed.all() else finals[int(np.argmin(values))]
    process = GaussianProcess(x, z, kernel, Hyperparameters.from_log(best), noise_gradient)
    return process, TrainingReport(values, failed)
