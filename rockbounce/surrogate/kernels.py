"""Stationary ARD kernels written once for numpy and jax.numpy.

Inputs are the impact parameters scaled to [0, 1] (see ``Surrogate``); each
kernel is a function of the squared Euclidean (L2) distance between inputs
divided per dimension by their lengthscales.  The L2 distance matters: the
Matérn family is positive definite in more than one dimension only with it
(tinygp's default L1 distance is not, and yields -inf likelihoods and NaN
predictions in 4-D).

To share one code path between training and the fast prediction path, the
inputs are multiplied by ``DISTANCE_FACTOR[kernel] / lengthscale`` so that the
correlation is a function of the squared distance ``q`` in those units alone:

* ``"matern52"``: ``(1 + s + s**2 / 3) * exp(-s)`` with ``s = sqrt(q)`` (factor sqrt 5),
* ``"se"`` (squared exponential): ``exp(-q)`` (factor sqrt 1/2).
"""

from __future__ import annotations

import math

import numpy as np

KERNELS: tuple[str, ...] = ("matern52", "se")
DISTANCE_FACTOR: dict[str, float] = {"matern52": math.sqrt(5.0), "se": math.sqrt(0.5)}


def check_kernel(kernel: str) -> str:
    """Return ``kernel`` if it is a known kernel name, else raise ValueError."""
    if kernel not in KERNELS:
        raise ValueError(f"kernel={kernel!r} is unknown: allowed {KERNELS}")
    return kernel


def correlation(squared_distance, kernel: str, xp=np):
    """Correlation as a function of the squared distance in kernel units.

    The square root is guarded so that JAX gradients stay finite at zero
    distance (the diagonal, duplicated inputs).
    """
    if kernel == "se":
        return xp.exp(-squared_distance)
    positive = squared_distance > 0.0
    s = xp.where(positive, xp.sqrt(xp.where(positive, squared_distance, 1.0)), 0.0)
    return (1.0 + s + squared_distance / 3.0) * xp.exp(-s)


def kernel_matrix(x1, x2, amplitude, lengthscales, kernel: str, xp=np):
    """Covariance ``amplitude**2 * corr`` between the rows of ``x1`` (n, d) and ``x2`` (m, d).

    Differences are formed explicitly (no |a|^2 + |b|^2 - 2ab expansion), so the
    matrix is exact to rounding; this is the form used for the training matrix.
    """
    scale = DISTANCE_FACTOR[kernel] / lengthscales
    difference = (x1 * scale)[:, None, :] - (x2 * scale)[None, :, :]
    squared_distance = xp.sum(difference * difference, axis=-1)
    return amplitude**2 * correlation(squared_distance, kernel, xp)


def correlation_inplace(squared_distance: np.ndarray, kernel: str) -> np.ndarray:
    """Overwrite a numpy array of squared distances with the correlation; the fast path.

    Negative entries (rounding of an |a|^2 + |b|^2 - 2ab expansion) are taken as 0.
    """
    q = np.maximum(squared_distance, 0.0, out=squared_distance)
    if kernel == "se":
        np.negative(q, out=q)
        return np.exp(q, out=q)
    s = np.sqrt(q)
    decay = np.negative(s)
    np.exp(decay, out=decay)
    q *= 1.0 / 3.0
    q += s
    q += 1.0
    q *= decay
    return q
