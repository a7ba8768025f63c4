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


# The fast path gets FAST_PATH_SCALE[kernel] * q from one matmul (see ``Surrogate._stack``):
# q / 3 for the Matern kernel, -q for the squared exponential.
FAST_PATH_SCALE: dict[str, float] = {"matern52": 1.0 / 3.0, "se": -1.0}
_MINUS_SQRT3 = -math.sqrt(3.0)


def correlation_inplace(scaled: np.ndarray, work: np.ndarray, kernel: str) -> np.ndarray:
    """Overwrite ``scaled`` = FAST_PATH_SCALE[kernel] x squared distances with the correlation.

    ``work`` is a scratch array of the same shape.  Rounding of the |a|^2 + |b|^2 - 2ab
    expansion can make q slightly negative; it is taken as 0.  Seven passes over the
    array for the Matern kernel: with q3 = q / 3 and s = sqrt(q) = sqrt(3 q3),
    (1 + s + q3) exp(-s).
    """
    if kernel == "se":
        np.minimum(scaled, 0.0, out=scaled)
        return np.exp(scaled, out=scaled)
    np.maximum(scaled, 0.0, out=scaled)
    np.sqrt(scaled, out=work)
    work *= _MINUS_SQRT3  # -s
    scaled -= work  # q3 + s
    np.exp(work, out=work)
    scaled += 1.0
    scaled *= work
    return scaled
