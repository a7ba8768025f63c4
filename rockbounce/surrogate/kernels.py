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


def fast_correlations(
    kernel: str, queries: np.ndarray, train: np.ndarray, lengths: np.ndarray | None = None
) -> np.ndarray:
    """Correlations (p, m, n) between queries (p, m, d) and training points given as (p, d, n),
    both in kernel units (the compiled, fused pass of ``_kernels.c``).  Arrays must be
    C-contiguous float64 (the prediction path's are; anything else is refused, not misread).
    ``lengths`` (p,) int64: each output's first ``lengths[k]`` points alone (a stack's own; the
    entries beyond, its padding, are left unset)."""
    (p, m, d), n = queries.shape, train.shape[2]
    out = np.empty((p, m, n))
    extra = () if lengths is None else (lengths,)
    _kernels.correlations(KERNEL_CODES[kernel], queries, train, out, p, m, n, d, *extra)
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


# What each model input is, from one impact in the face frame (``_kernels.c``'s input codes); an
# input not named here is the next of the facing's properties, in the order the plan is given them.
REBOUND_INPUT_CODES: dict[str, int] = {"radius": 0, "velocity": 1, "angle": 2, "omega": 3, "spin_ratio": 4}
FACING_CODE = 5
NO_BAND, BAND_NORMAL_SPEED = -1, -2


def plan_arguments(
    kernel: str,
    input_names: tuple[str, ...],
    facing_names: tuple[str, ...],
    log_inputs: np.ndarray,
    domain: tuple[np.ndarray, np.ndarray],
    stack: tuple[np.ndarray, ...],
    rows: tuple[int, int, int, int],
    derived: tuple[bool, bool],
    calibration: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    constants: tuple[float, ...],
) -> tuple[tuple, tuple, tuple]:
    """The arrays, integers and doubles of a compiled plan (``_kernels.c``'s rebound and prediction
    plans): ``stack``: (parameters, train, weights, lengths, packed, offsets) as ``fast_one_query``
    takes them, p outputs, each output's whole triangle (of order its length) read; ``rows``: the
    stack's rows of the normal GP, vt_out_ratio, the spin out and RTE (-1: none); ``derived``:
    whether the normal GP is vn_out_ratio and the spin out the spin ratio; ``calibration``: each
    output's band input (p,) (an input column, ``BAND_NORMAL_SPEED`` or ``NO_BAND``), its bands'
    centres (p, B), whether it is calibrated (p,) and its bands' score maps (p, B, 2, K)
    (``calibration.score_map``'s knots, then values); ``constants``: RTE's variance floor, the
    normal score of the top of the consistent state's interval, the density's (low, high, low
    inclusive, high inclusive), the unit normal's tolerance, the normal incidence's, ``RT_MIN_COS``."""
    codes = [
        REBOUND_INPUT_CODES[name] if name in REBOUND_INPUT_CODES else FACING_CODE + facing_names.index(name)
        for name in input_names
    ]
    band_inputs, centres, mapped, maps = calibration
    arrays = (
        *stack,
        np.array(codes, dtype=np.int64),
        np.ascontiguousarray(log_inputs, dtype=np.int64),
        *(np.ascontiguousarray(edge, dtype=np.float64) for edge in domain),
        np.ascontiguousarray(band_inputs, dtype=np.int64),
        np.ascontiguousarray(centres, dtype=np.float64),
        np.ascontiguousarray(mapped, dtype=np.int64),
        np.ascontiguousarray(maps, dtype=np.float64),
    )
    p, n = stack[2].shape
    integers = (KERNEL_CODES[kernel], p, n, len(input_names), maps.shape[1], maps.shape[3], *rows, *map(int, derived))
    return arrays, integers, tuple(map(float, constants))


class ReboundPlan:
    """What the compiled rebound (``_kernels.rebound_one``, ``rebound_many``) reads for one surrogate,
    held by the compiled side (a capsule): built once (``Surrogate.rebound_plan``), then ``one``
    answers one impact and ``many`` n, each in one compiled call."""

    def __init__(self, dimensions: int, arguments: tuple[tuple, tuple, tuple]):
        """``arguments``: ``plan_arguments``' of a surrogate of ``dimensions`` inputs."""
        self.dimensions = dimensions
        self._capsule = _kernels.rebound_plan(*arguments)

    def one(self, v_in, omega_in, normal, radius, density, facing: tuple[float, ...], clamp: bool, rng=None):
        """(v_out's 3 components, omega_out's 3, the inputs inside the trained domain as bits (input
        k: bit k)) of one impact, or None where the arguments are not one valid impact (3-vectors as
        lists, tuples or float64 arrays, a positive radius and a density within its limits, a unit
        normal, v_in toward the face; then ``rng`` is left as it was); ``facing``: the values of
        ``facing_names``; ``clamp``: answer an impact outside the domain with its nearest similar
        impact inside it; ``rng``: None for the components' medians, or a generator whose
        ``standard_normal(3)`` gives the scores of one draw of each (Rn, vt_out_ratio, the spin out)
        from its calibrated predictive."""
        return _kernels.rebound_one(self._capsule, v_in, omega_in, normal, radius, density, facing, clamp, rng)

    def many(self, v_in, omega_in, normal, radius, density, facing: np.ndarray, clamp: bool, scores=None):
        """(v_out and omega_out (n, 6), the model's inputs of each impact before any clamping (n, d))
        of n impacts the caller has validated (``one``'s conditions): v_in, omega_in, normal (n, 3),
        radius, density (n,), ``facing`` (n, len(facing_names)); ``scores``: None for the medians, or
        (3, n) standard normal scores of one draw of each component (the rows of ``one``'s)."""
        n = len(radius)
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (v_in, omega_in, normal, radius, density, facing)]
        scores = np.empty(0) if scores is None else np.ascontiguousarray(scores, dtype=np.float64)
        outgoing, queries = np.empty((n, 6)), np.empty((n, self.dimensions))
        _kernels.rebound_many(self._capsule, *arrays, clamp, scores, outgoing, queries, n)
        return outgoing, queries


# What each value of a compiled prediction is (``_kernels.c``'s field columns): the quantity of its
# learnt output's row and what a derived output divides it by.
QUANTITIES: dict[str, int] = {"median": 0, "half_width": 1, "low": 2, "high": 3}
DIVISORS: dict[str | None, int] = {None: 0, "sine": 1, "cosine": 2, "rolling": 3, "spin": 4, "rolling_spin": 5}
FIELD_RESCALED, FIELD_NORMAL_NAN, FIELD_ENERGY = 1, 2, 4


class PredictionPlan:
    """What one compiled prediction (``_kernels.predict_one``) reads: a surrogate's stack of the
    learnt outputs an answer needs and the values it returns (``Surrogate.prediction_plan``)."""

    def __init__(
        self,
        arguments: tuple[tuple, tuple, tuple],
        fields: np.ndarray,
        reads: np.ndarray,
        extras: tuple[float, ...],
    ):
        """``arguments``: ``plan_arguments``'; ``fields`` (F, 4) int64: each value's stack row, its
        ``QUANTITIES`` code, its ``DIVISORS`` code and its flags (``FIELD_RESCALED``: scaled by the
        consistent state's factor, ``FIELD_NORMAL_NAN``: NaN above the normal incidence angle,
        ``FIELD_ENERGY``: the consistent state's energy); ``reads`` (p,): the rows whose triangles are
        read; ``extras``: the interval's normal score (0: none), whether the state is consistent, the
        normal incidence angle [degree], the angle's physical limits (low, high, low inclusive, high
        inclusive)."""
        self._capsule = _kernels.prediction_plan(
            *arguments,
            np.ascontiguousarray(fields, dtype=np.int64),
            np.ascontiguousarray(reads, dtype=np.int64),
            tuple(map(float, extras)),
        )

    def one(self, radius, velocity, angle, omega, facing: tuple[float, ...], strict: bool):
        """(the F values, whether every model input lies in the trained domain) of one impact, or
        None where the arguments are not one valid impact (real scalars: radius and velocity finite
        and > 0, the angle within its physical limits, omega finite) or, with ``strict``, one outside
        the domain; ``facing``: the values of the plan's facing properties (floats)."""
        return _kernels.predict_one(self._capsule, radius, velocity, angle, omega, facing, strict)
