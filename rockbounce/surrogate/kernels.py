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


# Relative excess added to |a|^2 + |b|^2 on the fast path: it exceeds the rounding error of
# the 6-term dot product (<= 6 eps (|a|^2 + |b|^2 + 2 |a||b|) <= 2.7e-15 (|a|^2 + |b|^2)), so the
# squared distance never comes out negative, and changes a correlation by < 1e-13 (|a|^2 + |b|^2) / 6.
ROUNDING_GUARD = 1e-13


def fast_path_rows(b: np.ndarray, kernel: str) -> tuple[np.ndarray, ...]:
    """Training-side rows of the fast path, for points ``b`` (n, d) in kernel units.

    With a query ``a`` augmented as ``[-2a, |a|^2, 1]`` (``augment_queries``), a matmul with
    each returned (d + 2, n) array gives, for every training point:

    * the squared distance ``q = (1 + ROUNDING_GUARD)(|a|^2 + |b|^2) - 2 a.b >= 0``,
      negated for ``"se"`` (its correlation is ``exp(-q)``);
    * for ``"matern52"`` also ``q / 3 + 1``, the polynomial part of ``(1 + s + q / 3) exp(-s)``.
    """
    squared_norm = np.einsum("ij,ij->i", b, b)
    distance = np.vstack([b.T, np.full(len(b), 1.0 + ROUNDING_GUARD), (1.0 + ROUNDING_GUARD) * squared_norm])
    if kernel == "se":
        return (-distance,)
    polynomial = np.vstack([b.T / 3.0, np.full(len(b), 1.0 / 3.0), squared_norm / 3.0 + 1.0])
    return distance, polynomial


def augment_queries(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Write ``[-2a, |a|^2, 1]`` for queries ``a`` (..., d) in kernel units into ``out`` (..., d + 2)."""
    d = a.shape[-1]
    np.multiply(a, -2.0, out=out[..., :d])
    np.einsum("...j,...j->...", a, a, out=out[..., d])
    out[..., d + 1] = 1.0
    return out


def fast_correlation(queries: np.ndarray, rows: tuple[np.ndarray, ...], first: np.ndarray,
                     second: np.ndarray) -> np.ndarray:
    """Correlations between augmented ``queries`` (p, m, d + 2) and the training points of
    ``rows`` (``fast_path_rows``, each stacked to (p, d + 2, n)), written into and returned as
    ``second`` (p, m, n); ``first`` is scratch of the same shape.  Matern: seven passes over the
    (m, n) arrays, two of them matmuls; squared exponential: a matmul and an exp.
    """
    if len(rows) == 1:
        return np.exp(np.matmul(queries, rows[0], out=second), out=second)
    distance, polynomial = rows
    s = np.sqrt(np.matmul(queries, distance, out=first), out=first)
    correlation = np.matmul(queries, polynomial, out=second)
    correlation += s  # 1 + s + q / 3
    np.negative(s, out=s)
    correlation *= np.exp(s, out=s)
    return correlation
