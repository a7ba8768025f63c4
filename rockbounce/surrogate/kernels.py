"""Stationary ARD kernels written once for numpy and jax.numpy.

Inputs are the impact parameters scaled to [0, 1] (see ``Surrogate``); each
kernel is a function of the squared Euclidean (L2) distance between inputs
divided per dimension by their lengthscales.  The L2 distance matters: the
Matérn family is positive definite in more than one dimension only with it
(tinygp's default L1 distance is not, and yields -inf likelihoods and NaN
predictions in 4-D).

To share one code path between training and the fast prediction path, the
inputs are multiplied by ``DISTANCE_FACTOR[kernel] / lengthscale`` so that the
correlation is a function of the squared distance ``q`` in those units alone
(``_kernels.c`` evaluates the same formulas in one compiled pass for prediction):

* ``"matern52"``: ``(1 + s + s**2 / 3) * exp(-s)`` with ``s = sqrt(q)`` (factor sqrt 5),
* ``"se"`` (squared exponential): ``exp(-q)`` (factor sqrt 1/2).
"""

from __future__ import annotations

import math

import numpy as np

from . import _kernels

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


KERNEL_CODES: dict[str, int] = {"matern52": 0, "se": 1}  # the kinds of ``_kernels.c``


def fast_correlations(kernel: str, queries: np.ndarray, train: np.ndarray) -> np.ndarray:
    """Correlations (p, m, n) between queries (p, m, d) and training points given as (p, d, n),
    both in kernel units (the compiled, fused pass of ``_kernels.c``).  Arrays must be
    C-contiguous float64 (the prediction path's are; anything else is refused, not misread)."""
    (p, m, d), n = queries.shape, train.shape[2]
    out = np.empty((p, m, n))
    _kernels.correlations(KERNEL_CODES[kernel], queries, train, out, p, m, n, d)
    return out


def fast_means(
    kernel: str, queries: np.ndarray, train: np.ndarray, weights: np.ndarray, lengths: np.ndarray
) -> np.ndarray:
    """``sum_{j < lengths[k]} weights[k, j] * correlation`` (p, m) for queries (p, m, d), training
    points (p, d, n) in kernel units and weights (p, n), C-contiguous float64, ``lengths`` (p,) int64:
    each output's own points (the rest of a row pads it to the stack's largest output, unread); no
    (m, n) array is formed."""
    p, m, d = queries.shape
    out = np.empty((p, m))
    _kernels.means(KERNEL_CODES[kernel], queries, train, weights, lengths, out, p, m, train.shape[2], d)
    return out


NO_SPREADS = np.empty(0)  # fast_one_query without intervals


def packed_upper(matrix: np.ndarray) -> np.ndarray:
    """The upper triangle of a square matrix by columns (column j: its j + 1 upper entries),
    the layout ``fast_one_query`` reads."""
    return np.ascontiguousarray(matrix.T[np.tril_indices(len(matrix))], dtype=np.float64)


# The per-output transform columns of ``fast_one_query``'s parameters, after the inputs' scales and
# offsets (``one_query_columns``), in the order ``_kernels.c`` reads them.
TRANSFORM_COLUMNS: tuple[str, ...] = (
    "loc",
    "scale",
    "prior_variance",
    "physical_variance",
    "kind",
    "gain",
    "offset",
    "low",
    "high",
    "noise_unit",
)


def one_query_columns(dimensions: int) -> tuple[str, ...]:
    """The per-output columns of ``fast_one_query``'s parameters for ``dimensions`` inputs."""
    return (
        *(f"query_scale_{i}" for i in range(dimensions)),
        *(f"query_offset_{i}" for i in range(dimensions)),
        *TRANSFORM_COLUMNS,
    )


def fast_one_query(
    kernel: str,
    query: np.ndarray,
    parameters: np.ndarray,
    train: np.ndarray,
    weights: np.ndarray,
    lengths: np.ndarray,
    packed: np.ndarray,
    offsets: np.ndarray,
    sizes: np.ndarray,
    spreads: np.ndarray = NO_SPREADS,
) -> np.ndarray:
    """Unbounded mean, unbounded std, median and 68.3 % half-width, then for each level of
    ``spreads`` (L, 2, p: each output's signed multipliers of its std, low then high) the physical
    bounds g^-1(u + low std), g^-1(u + high std): (4 + 2 L, p), of one physical
    query (d,) in one compiled call: ``Surrogate._latent``, ``TransformStack.half_width`` and the
    central intervals for a single query, without their numpy calls on (p, 1) arrays.

    parameters (p, len(one_query_columns(d))); train (p, d, n), weights (p, n) and lengths (p,) as
    for ``fast_means``; the std's triangles ``W_k`` (upper, order ``sizes[k]``) packed
    (``packed_upper``) from ``packed[offsets[k]]``.  offsets, sizes int64, the rest
    C-contiguous float64."""
    p, n = weights.shape
    out = np.empty((4 + 2 * len(spreads), p))
    _kernels.one_query(
        KERNEL_CODES[kernel],
        query,
        parameters,
        train,
        weights,
        lengths,
        packed,
        offsets,
        sizes,
        spreads,
        out,
        p,
        n,
        len(query),
    )
    return out
