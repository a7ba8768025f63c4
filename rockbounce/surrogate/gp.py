"""Training a Gaussian process: hyperparameters by maximum marginal likelihood, in JAX.

Hyperparameters (signal amplitude, one lengthscale per input, noise standard deviation,
all on the standardised scale; and a physical noise, see ``process``) maximise the log
marginal likelihood: L-BFGS-B over their logarithms within ``LOG_BOUNDS``, with exact JAX
gradients (jitted, float64), from a default start plus seeded random restarts.  The runs
and the distinct inputs are padded to multiples of 32 rows that do not change the
likelihood, so one compilation serves cross-validation folds and outputs with dropped runs.
The likelihood of replicated runs adds their scatter about their mean to that of the mean
(exact, see ``process``).

This is the only module of the package that imports JAX; training switches JAX to 64-bit
when it starts, not on import.  The trained model (``process.GaussianProcess``)
predicts with numpy.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from .kernels import check_kernel, kernel_matrix
from .process import (
    INDUCING_JITTER,
    JITTER_START,
    GaussianProcess,
    Hyperparameters,
    SparseGaussianProcess,
    TrainingReport,
    replicate_groups,
)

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
_FAILED_OBJECTIVE = 1e25  # returned to the optimiser where the likelihood is not finite
_MAX_ITERATIONS = 300
_PAD_MULTIPLE = 32  # the likelihood is compiled for n rounded up to this: one compilation serves many n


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
    scatter = 0.5 * (
        jnp.sum(row_mask * (residual**2 / row_variance + jnp.log(row_variance)))
        - jnp.sum(mask * jnp.log(mean_variance))
        + (jnp.sum(row_mask) - jnp.sum(mask)) * math.log(2.0 * math.pi)
    )
    covariance = kernel_matrix(x, x, amplitude, lengthscales, kernel, xp=jnp) * jnp.outer(mask, mask)
    covariance = covariance + jnp.diag((mean_variance + JITTER_START * amplitude**2) * mask + (1.0 - mask))
    factor = jnp.linalg.cholesky(covariance)
    w = jax.scipy.linalg.solve_triangular(factor, z_mean, lower=True)
    n = jnp.sum(mask)
    return 0.5 * jnp.dot(w, w) + jnp.sum(jnp.log(jnp.diag(factor))) + 0.5 * n * math.log(2.0 * math.pi) + scatter


_value_and_grad = jax.jit(jax.value_and_grad(_negative_log_likelihood), static_argnames="kernel")


def _negative_elbo(theta, inducing, x, z, noise_gradient, row_mask, kernel):
    """-(evidence lower bound) of the sparse GP (``process.SparseGaussianProcess``, Titsias 2009):
    -log N(z | 0, Q + Lambda) + tr(K - Q) / (2 lambda), Q the Nystrom approximation of the runs'
    covariance through ``inducing``; rows of ``z`` where ``row_mask`` is 0 are padding."""
    amplitude = jnp.exp(theta[0])
    lengthscales = jnp.exp(theta[1:-2])
    row_variance = jnp.exp(2.0 * theta[-2]) + jnp.exp(2.0 * theta[-1]) * noise_gradient**2
    row_variance = jnp.where(row_mask > 0, row_variance, 1.0)
    m = inducing.shape[0]
    inducing_covariance = kernel_matrix(inducing, inducing, amplitude, lengthscales, kernel, xp=jnp)
    factor = jnp.linalg.cholesky(inducing_covariance + INDUCING_JITTER * amplitude**2 * jnp.eye(m))
    scale = row_mask / jnp.sqrt(row_variance)
    v = jax.scipy.linalg.solve_triangular(
        factor, kernel_matrix(inducing, x, amplitude, lengthscales, kernel, xp=jnp), lower=True
    )
    v = v * scale[None, :]
    inner = jnp.linalg.cholesky(jnp.eye(m) + v @ v.T)
    weighted = z * scale
    c = jax.scipy.linalg.solve_triangular(inner, v @ weighted, lower=True)
    n = jnp.sum(row_mask)
    fit = 0.5 * (jnp.dot(weighted, weighted) - jnp.dot(c, c))
    log_determinant = jnp.sum(jnp.log(jnp.diag(inner))) + 0.5 * jnp.sum(row_mask * jnp.log(row_variance))
    trace = 0.5 * (jnp.sum(row_mask * amplitude**2 / row_variance) - jnp.sum(v * v))
    return fit + log_determinant + 0.5 * n * math.log(2.0 * math.pi) + trace


_elbo_value_and_grad = jax.jit(jax.value_and_grad(_negative_elbo), static_argnames="kernel")


def _padded(n: int) -> int:
    return -(-n // _PAD_MULTIPLE) * _PAD_MULTIPLE


def _likelihood_arguments(x: np.ndarray, z: np.ndarray, noise_gradient: np.ndarray) -> tuple:
    """The padded arrays ``_negative_log_likelihood`` takes after ``theta``, for runs ``x``, ``z``
    (float64: JAX is switched to 64-bit here, before the first of them exists)."""
    jax.config.update("jax_enable_x64", True)
    first, group = replicate_groups(x)
    distinct, rows = _padded(len(first)), _padded(len(x))
    return (
        jnp.asarray(np.concatenate([x[first], np.zeros((distinct - len(first), x.shape[1]))])),
        jnp.asarray(np.concatenate([z, np.zeros(rows - len(x))])),
        jnp.asarray(np.concatenate([noise_gradient, np.zeros(rows - len(x))])),
        jnp.asarray(np.concatenate([group, np.zeros(rows - len(x), dtype=np.int64)])),
        jnp.asarray(np.arange(rows) < len(x), dtype=jnp.float64),
        jnp.asarray(np.arange(distinct) < len(first), dtype=jnp.float64),
    )


def _elbo_arguments(inducing: np.ndarray, x: np.ndarray, z: np.ndarray, noise_gradient: np.ndarray) -> tuple:
    """The arrays ``_negative_elbo`` takes after ``theta``: the runs padded as for the exact
    likelihood (float64: JAX is switched to 64-bit here)."""
    jax.config.update("jax_enable_x64", True)
    rows = _padded(len(x))
    return (
        jnp.asarray(np.asarray(inducing, dtype=np.float64)),
        jnp.asarray(np.concatenate([x, np.repeat(x[:1], rows - len(x), axis=0)])),
        jnp.asarray(np.concatenate([z, np.zeros(rows - len(x))])),
        jnp.asarray(np.concatenate([noise_gradient, np.zeros(rows - len(x))])),
        jnp.asarray(np.arange(rows) < len(x), dtype=jnp.float64),
    )


def _bounds(dimensions: int) -> list[tuple[float, float]]:
    return (
        [LOG_BOUNDS["amplitude"]]
        + [LOG_BOUNDS["lengthscale"]] * dimensions
        + [LOG_BOUNDS["noise"], LOG_BOUNDS["physical_noise"]]
    )


def _starts(dimensions: int, restarts: int, rng: np.random.Generator) -> list[np.ndarray]:
    default = Hyperparameters(
        _DEFAULT_START["amplitude"],
        np.full(dimensions, _DEFAULT_START["lengthscale"]),
        _DEFAULT_START["noise"],
        _DEFAULT_START["physical_noise"],
    ).to_log()
    starts = [default]
    for _ in range(restarts - 1):
        starts.append(
            np.concatenate(
                [
                    [rng.uniform(*_RESTART_RANGE["amplitude"])],
                    rng.uniform(*_RESTART_RANGE["lengthscale"], size=dimensions),
                    [rng.uniform(*_RESTART_RANGE["noise"]), rng.uniform(*_RESTART_RANGE["physical_noise"])],
                ]
            )
        )
    return starts


def train(
    x: np.ndarray,
    z: np.ndarray,
    kernel: str,
    restarts: int,
    rng: np.random.Generator,
    noise_gradient: np.ndarray | None = None,
    inducing: np.ndarray | None = None,
    hyperparameter_rows: np.ndarray | None = None,
) -> tuple[GaussianProcess | SparseGaussianProcess, TrainingReport]:
    """Maximum-marginal-likelihood GP on runs ``x`` (n, d) in [0, 1] and standardised ``z`` (n,),
    with ``noise_gradient`` (n,) per run (default 0: the physical noise has no effect); runs at
    identical inputs are replicates.  ``inducing`` (m, d): a sparse GP through these inputs,
    its hyperparameters maximising the evidence lower bound instead; None: the exact GP.
    ``hyperparameter_rows`` (indices into the runs), with ``inducing``: the sparse GP's
    hyperparameters are instead those of the exact GP on these runs alone (its likelihood, its
    report), and its posterior conditions on every run through the inducing inputs.

    ``restarts`` optimiser starts: the default one (for a sparse GP: the exact GP's optimum on
    the runs at the inducing inputs), then ``restarts - 1`` random ones.
    A start fails when its final likelihood is not finite; if all fail the
    default hyperparameters are kept.
    """
    check_kernel(kernel)
    if restarts < 1:
        raise ValueError(f"restarts={restarts!r} is invalid: allowed an integer >= 1")
    x = np.asarray(x, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    noise_gradient = np.zeros(len(x)) if noise_gradient is None else np.asarray(noise_gradient, dtype=np.float64)
    if hyperparameter_rows is not None:
        if inducing is None:
            raise ValueError("hyperparameter_rows: allowed with inducing inputs only (a sparse GP)")
        rows = np.asarray(hyperparameter_rows)
        exact, report = train(x[rows], z[rows], kernel, restarts, rng, noise_gradient[rows])
        return SparseGaussianProcess(x, z, kernel, exact.hyperparameters, inducing, noise_gradient), report
    if inducing is None:
        arguments, value_and_grad = _likelihood_arguments(x, z, noise_gradient), _value_and_grad
    else:
        arguments, value_and_grad = _elbo_arguments(inducing, x, z, noise_gradient), _elbo_value_and_grad

    def objective(theta):
        value, gradient = value_and_grad(jnp.asarray(theta), *arguments, kernel=kernel)
        value, gradient = float(value), np.asarray(gradient, dtype=np.float64)
        if not (math.isfinite(value) and np.all(np.isfinite(gradient))):
            return _FAILED_OBJECTIVE, np.zeros_like(theta)
        return value, gradient

    starts = _starts(x.shape[1], restarts, rng)
    if inducing is not None:
        # The bound's default start is poor: a short-lengthscale GP the inducing inputs cannot
        # carry, so the trace term pushes the optimiser to "all noise" (a flat model). The exact
        # GP on the inducing inputs' own runs gives a start at the right scales instead.
        own = (x[:, None, :] == np.asarray(inducing)[None, :, :]).all(axis=2).any(axis=1)
        starts[0] = train(x[own], z[own], kernel, restarts, rng, noise_gradient[own])[0].hyperparameters.to_log()
    finals, values = [], []
    for start in starts:
        result = scipy.optimize.minimize(
            objective,
            start,
            jac=True,
            method="L-BFGS-B",
            bounds=_bounds(x.shape[1]),
            options={"maxiter": _MAX_ITERATIONS},
        )
        value = float(value_and_grad(jnp.asarray(result.x), *arguments, kernel=kernel)[0])
        finals.append(result.x)
        values.append(value if math.isfinite(value) else math.inf)
    values = np.asarray(values)
    failed = ~np.isfinite(values)
    best = starts[0] if failed.all() else finals[int(np.argmin(values))]
    hyperparameters = Hyperparameters.from_log(best)
    if inducing is None:
        process = GaussianProcess(x, z, kernel, hyperparameters, noise_gradient)
    else:
        process = SparseGaussianProcess(x, z, kernel, hyperparameters, inducing, noise_gradient)
    return process, TrainingReport(values, failed)
