"""The trained surrogate: one GP per learnt output, its transforms, and its file.

``fit`` trains a ``Surrogate`` from impact inputs and outputs; ``Surrogate.save``
and ``load`` write and read it as one NetCDF-4/HDF5 file (xarray, h5netcdf)
that holds everything needed to predict: training inputs and outputs (and which
runs train each output), hyperparameters, transforms, domain bounds and the inputs
seen on a log scale, the jitter used, the optimiser restarts, the provenance and
the rockbounce version.  Loading refactorises the covariance with the stored
jitter, so predictions after a save/load round trip are bit-identical.

Outputs (physical units, see ``rockbounce.space.OUTPUTS``):

* learnt: the names of ``transforms.OUTPUT_TRANSFORMS`` present in the training data;
* derived at prediction time:
  ``Rt = vt_out_ratio / cos(angle)`` (|vt_in| = |v_in| cos(angle); the cosine is
  clipped to ``>= RT_MIN_COS`` where it is smaller, i.e. only near normal
  incidence, so Rt is never NaN there but meaningless: callers mask it), and
  ``R_omega = omega_out / omega_in`` (NaN where ``omega_in == 0``).  Their std
  follows linearly from the std of the learnt output (exact for this ratio).

Means are medians on the physical scale and stds are 68.3 % half-widths (see
``transforms``).  The std is that of a new run's output: GP noise included, its
physical part (see ``gp``) evaluated at the predicted median.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Iterable, Mapping

import numpy as np
import scipy.linalg
import xarray as xr
from scipy.linalg.blas import dtrmm

import rockbounce

from ..space import DOMAIN, INPUT_NAMES, OUTPUTS
from .gp import GaussianProcess, Hyperparameters, TrainingReport, replicate_groups, train
from .kernels import (DISTANCE_FACTOR, ONE_QUERY_COLUMNS, check_kernel, fast_correlations, fast_means,
                      fast_one_query, packed_upper)
from .transforms import OUTPUT_TRANSFORMS, Transform, TransformStack, fit_transform

FILE_FORMAT = "rockbounce-surrogate"
FILE_FORMAT_VERSION = 5  # 2: vt_out_ratio bounded by TANGENTIAL_BOUND = 2, not 1; 3: physical noise;
# 4: trained runs per output; 5: log-scaled inputs
RT_MIN_COS = 1e-6
DERIVED_OUTPUTS: dict[str, str] = {"Rt": "vt_out_ratio", "R_omega": "omega_out"}
# Outputs beside the restitution coefficients (the outgoing spin and the contact's diagnostics):
# ``fit(auxiliary_runs=N)`` trains them on a space-filling subset of at most N impacts, so that a
# query of every output reads fewer covariance entries (benchmarks/auxiliary_runs.py: with all 336
# impacts for omega_out the covariance triangles of one query no longer fit a core's L2 cache).
AUXILIARY_OUTPUTS = ("omega_out", "force_max", "penetration_max", "contact_duration")
# Inputs the GPs see on a log scale (then scaled to [0, 1] between the log bounds): the marginal
# likelihood and the k-fold error on the training runs prefer it for six of the seven outputs
# (benchmarks/input_scaling.py). Radius and speed span factors of 6.7 and 5.
LOG_SCALED_INPUTS = ("radius", "velocity")
ANGLE, OMEGA = INPUT_NAMES.index("angle"), INPUT_NAMES.index("omega")
_CHUNK_ELEMENTS = 1 << 16  # bound on the (outputs x queries x training runs) correlations: they stay in L2


@dataclass(frozen=True)
class _Stack:
    """Per-output prediction arrays, stacked along a leading output axis (see ``Surrogate._stack``)."""

    query_scale: np.ndarray  # (p, 1, 4): kernel units per physical input unit
    query_offset: np.ndarray  # (p, 1, 4): so that a = x * query_scale - query_offset, centred on the box
    train: np.ndarray  # (p, 4, n): the training points in kernel units, centred on the box, one row per input
    weights: np.ndarray  # (p, n): transform scale * amplitude^2 * alpha (unbounded-scale mean - loc)
    whitening: tuple[np.ndarray, ...]  # per output (n_k, n_k), Fortran order: amplitude^2 * L^-T (upper triangular)
    packed_whitening: np.ndarray  # the same triangles packed by columns, one after the other (one query's path)
    packed_offsets: np.ndarray  # (p,) int64: where each output's triangle starts in packed_whitening
    packed_sizes: np.ndarray  # (p,) int64: n_k
    prior_variance: np.ndarray  # (p, 1): amplitude^2 + noise^2, C-contiguous
    physical_variance: np.ndarray  # (p, 1): physical_noise^2
    transforms: TransformStack
    one_query_parameters: np.ndarray  # (p, len(ONE_QUERY_COLUMNS)): the scalars above, for fast_one_query


def domain_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of ``DOMAIN`` in ``INPUT_NAMES`` order."""
    return (np.array([DOMAIN[name].low for name in INPUT_NAMES]),
            np.array([DOMAIN[name].high for name in INPUT_NAMES]))


class InputScaling:
    """Physical inputs -> the GPs' coordinates: the log of ``log_inputs``, then linear, the
    domain's bounds (on the same scale) at 0 and 1."""

    def __init__(self, low: np.ndarray, high: np.ndarray, log_inputs: Iterable[str]):
        self.log_inputs = tuple(log_inputs)
        unknown = sorted(set(self.log_inputs) - set(INPUT_NAMES))
        if unknown:
            raise ValueError(f"log_inputs: {unknown[0]!r} is not an input: allowed names among {INPUT_NAMES}")
        self._columns = [INPUT_NAMES.index(name) for name in self.log_inputs]
        columns = self._columns
        adjacent = bool(columns) and columns == list(range(columns[0], columns[-1] + 1))
        self._span = slice(columns[0], columns[-1] + 1) if adjacent else columns  # a view for radius, speed
        self.low, self.high = self.warp(low), self.warp(high)  # on the warped scale
        self.inverse_range = 1.0 / (self.high - self.low)

    def warp(self, x: np.ndarray) -> np.ndarray:
        """``x`` (..., 4) with the log-scaled inputs replaced by their logarithm (a new array)."""
        x = np.array(x, dtype=np.float64)
        if x.shape == (1, len(INPUT_NAMES)):  # one query: fewer numpy calls, the same log
            return self.warp_one(x[0])[None]
        for column in self._columns:
            values = x[..., column]
            if not np.all(values > 0.0):
                self._refuse(column, values[~(values > 0.0)].flat[0])
            x[..., column] = np.log(values)
        return x

    def warp_one(self, row: np.ndarray) -> np.ndarray:
        """``warp`` of one query (4,) (a trajectory code's single call), with numpy's ``log`` as
        ``warp``: ``math.log`` differs from it in the last bit now and then."""
        for column in self._columns:
            if not row[column] > 0.0:
                self._refuse(column, row[column])
        values = np.array(row, dtype=np.float64)
        if self._columns:
            values[self._span] = np.log(values[self._span])
        return values

    @staticmethod
    def _refuse(column: int, value: float):
        raise ValueError(f"{INPUT_NAMES[column]} must be > 0 (the surrogate sees it on a log scale), got {value!r}")

    def unit(self, x: np.ndarray) -> np.ndarray:
        """Physical inputs (n, 4) -> [0, 1] coordinates (outside for out-of-domain inputs)."""
        return (self.warp(x) - self.low) * self.inverse_range


class Surrogate:
    """Independent GPs, one per learnt output, predicting in physical units.

    Build it with ``fit`` or ``load``.  Attributes: ``kernel``, ``inputs`` (n, 4),
    ``training_outputs`` (name -> (n,), NaN where a run lacks the output), ``trained``
    (name -> (n,) bool: the runs that output's GP is trained on), ``transforms``,
    ``processes`` (name -> ``GaussianProcess``), ``reports``
    (name -> ``TrainingReport``), ``domain_low``/``domain_high``, ``scaling`` (``InputScaling``:
    the log-scaled inputs and the map to [0, 1]), ``provenance``,
    ``version``, ``fit_settings``.
    """

    def __init__(self, *, kernel: str, inputs: np.ndarray, training_outputs: Mapping[str, np.ndarray],
                 trained: Mapping[str, np.ndarray], transforms: Mapping[str, Transform],
                 processes: Mapping[str, GaussianProcess], reports: Mapping[str, TrainingReport],
                 domain_low: np.ndarray, domain_high: np.ndarray, log_inputs: Iterable[str],
                 provenance: Mapping, version: str, fit_settings: Mapping):
        self.kernel = check_kernel(kernel)
        self.inputs = np.asarray(inputs, dtype=np.float64)
        self.training_outputs = {name: np.asarray(y, dtype=np.float64) for name, y in training_outputs.items()}
        self.trained = {name: np.asarray(mask, dtype=bool) for name, mask in trained.items()}
        self.transforms = dict(transforms)
        self.processes = dict(processes)
        self.reports = dict(reports)
        self.domain_low = np.asarray(domain_low, dtype=np.float64)
        self.domain_high = np.asarray(domain_high, dtype=np.float64)
        self.provenance = dict(provenance)
        self.version = version
        self.fit_settings = dict(fit_settings)
        self.learnt_outputs = tuple(self.processes)
        self.derived_outputs = tuple(name for name, base in DERIVED_OUTPUTS.items() if base in self.processes)
        self.scaling = InputScaling(self.domain_low, self.domain_high, log_inputs)
        self._stacks: dict[tuple[str, ...], _Stack] = {}
        self._learnt_for: dict[tuple[str, ...], tuple[str, ...]] = {}
        self._stack(self.learnt_outputs)

    @property
    def outputs(self) -> tuple[str, ...]:
        """Every output ``predict`` returns: learnt then derived."""
        return self.learnt_outputs + self.derived_outputs

    # -- prediction -----------------------------------------------------------------

    def scale_inputs(self, x: np.ndarray) -> np.ndarray:
        """Physical inputs (n, 4) -> the GP's [0, 1] scale (outside for out-of-domain inputs)."""
        return self.scaling.unit(x)

    def predict(self, x, names: Iterable[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Mean (median) and std at inputs ``x`` (n, 4) or (4,), physical units, of the
        outputs ``names`` (default: every output; only the learnt ones they need are computed)."""
        x = self._as_queries(x)
        names = self.outputs if names is None else tuple(names)
        learnt = self._learnt_needed(names)
        if len(x) == 1:
            _, _, median, half_width = self._one_query(x, learnt)[:, :, None]
        else:
            u_mean, u_std, median = self._latent(x, learnt, with_std=True)
            half_width = self._stack(learnt).transforms.half_width(u_mean, u_std)
        result = {name: (median[k], half_width[k]) for k, name in enumerate(learnt)}
        for name in names:
            if name in DERIVED_OUTPUTS:
                mean, std = result[DERIVED_OUTPUTS[name]]
                divisor = self._derived_divisor(name, x)
                result[name] = (mean / divisor, std / abs(divisor))
        return {name: result[name] for name in names}

    def predict_mean(self, x, names: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Mean (median) only: the fast path.  ``names`` defaults to every output."""
        x = self._as_queries(x)
        names = self.outputs if names is None else tuple(names)
        learnt = self._learnt_needed(names)
        u_mean, _, _ = self._latent(x, learnt, with_std=False)
        medians = self._stack(learnt).transforms.from_unbounded(u_mean)
        means = {name: medians[k] for k, name in enumerate(learnt)}
        return {name: (means[DERIVED_OUTPUTS[name]] / self._derived_divisor(name, x)
                       if name in DERIVED_OUTPUTS else means[name]) for name in names}

    def _learnt_needed(self, names: tuple[str, ...]) -> tuple[str, ...]:
        """The learnt outputs that ``names`` (learnt or derived) are computed from, memoised."""
        if names not in self._learnt_for:
            unknown = sorted(set(names) - set(self.outputs))
            if unknown:
                raise KeyError(f"unknown output {unknown[0]!r}: this surrogate predicts {self.outputs}")
            self._learnt_for[names] = tuple(dict.fromkeys(DERIVED_OUTPUTS.get(name, name) for name in names))
        return self._learnt_for[names]

    def predict_latent(self, x, names: Iterable[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Gaussian predictive (mean, std) of learnt outputs on the unbounded scale ``u``.

        Map samples back with ``self.transforms[name].from_unbounded``.
        """
        names = self._check_learnt(self.learnt_outputs if names is None else tuple(names))
        u_mean, u_std, _ = self._latent(self._as_queries(x), names, with_std=True)
        return {name: (u_mean[k], u_std[k]) for k, name in enumerate(names)}

    def sample(self, x, names: Iterable[str], rng: np.random.Generator) -> dict[str, np.ndarray]:
        """One draw per query from the predictive distribution of each learnt output ``names``, physical
        units: drawn on the unbounded scale (so bounds hold), output by output in ``names`` order."""
        names = self._check_learnt(tuple(names))
        u_mean, u_std, _ = self._latent(self._as_queries(x), names, with_std=True)
        draws = self._stack(names).transforms.from_unbounded(u_mean + u_std * rng.standard_normal(u_mean.shape))
        return {name: draws[k] for k, name in enumerate(names)}

    def _check_learnt(self, names: tuple[str, ...]) -> tuple[str, ...]:
        unknown = sorted(set(names) - set(self.learnt_outputs))
        if unknown:
            raise KeyError(f"unknown learnt output {unknown[0]!r}: this surrogate learns {self.learnt_outputs}")
        return names

    def _as_queries(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != len(INPUT_NAMES):
            raise ValueError(f"inputs must have shape (n, {len(INPUT_NAMES)}) in order {INPUT_NAMES}, got {x.shape}")
        return x

    def _derived_divisor(self, name: str, x: np.ndarray) -> np.ndarray | float:
        """What the learnt output is divided by: (m,), or a float for one query (no numpy calls)."""
        if len(x) == 1:
            if name == "Rt":
                return max(math.cos(math.radians(x[0, ANGLE])), RT_MIN_COS)
            omega_in = float(x[0, OMEGA])
            return omega_in if omega_in != 0.0 else math.nan
        if name == "Rt":
            return np.maximum(np.cos(np.radians(x[:, ANGLE])), RT_MIN_COS)
        omega_in = x[:, OMEGA]
        return np.where(omega_in != 0.0, omega_in, np.nan)

    def _stack(self, names: tuple[str, ...]) -> _Stack:
        """Padded arrays for learnt outputs ``names``, built once per tuple of names.

        All outputs share one batched, compiled kernel evaluation
        (``kernels.fast_means``, ``fast_correlations``) on each output's training
        inputs, centred on the [0, 1] box and scaled to kernel units.  Padding rows
        repeat a training point with zero weight.
        """
        if names in self._stacks:
            return self._stacks[names]
        n_max = max(len(self.processes[name].x) for name in names)
        dims = len(INPUT_NAMES)
        scales = np.empty((len(names), 1, dims))  # kernel units per [0, 1] input
        train = np.empty((len(names), dims, n_max))
        weights = np.zeros((len(names), n_max))
        whitening = []
        prior_variance = np.empty((len(names), 1))
        physical_variance = np.empty((len(names), 1))
        for i, name in enumerate(names):
            process = self.processes[name]
            h, n = process.hyperparameters, len(process.x)
            scales[i, 0] = DISTANCE_FACTOR[self.kernel] / h.lengthscales
            points = np.concatenate([process.x, np.repeat(process.x[:1], n_max - n, axis=0)])
            train[i] = ((points - 0.5) * scales[i, 0]).T
            weights[i, :n] = self.transforms[name].scale * h.amplitude**2 * process.alpha
            inverse_factor = scipy.linalg.solve_triangular(process.cholesky, np.eye(n), lower=True)
            whitening.append(np.asfortranarray(h.amplitude**2 * inverse_factor.T))
            prior_variance[i] = h.amplitude**2 + h.noise**2
            physical_variance[i] = h.physical_noise**2
        inverse_range = self.scaling.inverse_range
        query_scale, query_offset = inverse_range * scales, (self.scaling.low * inverse_range + 0.5) * scales
        transforms = TransformStack([self.transforms[name] for name in names])
        columns = {**{f"query_scale_{d}": query_scale[:, 0, d] for d in range(dims)},
                   **{f"query_offset_{d}": query_offset[:, 0, d] for d in range(dims)},
                   "prior_variance": prior_variance[:, 0], "physical_variance": physical_variance[:, 0],
                   **transforms.compiled_parameters()}
        stack = _Stack(query_scale, query_offset, train, weights, tuple(whitening),
                       np.concatenate([packed_upper(w) for w in whitening]),
                       np.cumsum([0] + [len(w) * (len(w) + 1) // 2 for w in whitening[:-1]]).astype(np.int64),
                       np.array([len(w) for w in whitening], dtype=np.int64), prior_variance, physical_variance,
                       transforms, np.column_stack([columns[name] for name in ONE_QUERY_COLUMNS]))
        self._stacks[names] = stack
        return stack

    def _latent(self, x: np.ndarray, names: tuple[str, ...],
                with_std: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Unbounded-scale mean, std and the physical median, each (len(names), n), at physical ``x``
        (std and median None unless ``with_std``).  ``stack.query_scale``/``query_offset`` map the
        warped inputs (``InputScaling.warp``) to kernel units.

        The std comes from ``v = k* L^-T`` (a triangular matmul with the precomputed
        inverse Cholesky factor, BLAS ``dtrmm``: half the work of a dense one):
        variance = amplitude^2 + noise^2 - |v|^2, plus the physical noise variance at
        the predicted median.  One query takes ``_one_query`` (the same in one compiled call).
        """
        if with_std and len(x) == 1:
            u_mean, u_std, median, _ = self._one_query(x, names)[:, :, None]
            return u_mean, u_std, median
        stack = self._stack(names)
        # (p, m, 4) in kernel units; C order whatever the layout of x (the compiled kernels need it)
        queries = np.ascontiguousarray(self.scaling.warp(x)[None] * stack.query_scale - stack.query_offset)
        u_mean = fast_means(self.kernel, queries, stack.train, stack.weights) + stack.transforms.loc
        if not with_std:
            return u_mean, None, None
        chunk = max(1, _CHUNK_ELEMENTS // stack.weights.size)
        if len(x) <= chunk:
            variance = self._latent_variance(stack, queries)
        else:  # a slice along queries is not C-contiguous when p > 1
            variance = np.concatenate([self._latent_variance(stack, np.ascontiguousarray(queries[:, i:i + chunk]))
                                       for i in range(0, len(x), chunk)], axis=1)
        median, gradient = stack.transforms.median_and_noise_gradient(u_mean)
        np.maximum(variance, 0.0, out=variance)
        variance += stack.physical_variance * np.square(gradient)
        return u_mean, stack.transforms.scale * np.sqrt(variance, out=variance), median

    def _latent_variance(self, stack: _Stack, queries: np.ndarray) -> np.ndarray:
        """Standardised-scale variance without the physical noise, (p, m), of one chunk of
        queries (p, m, 4) in kernel units."""
        correlation = fast_correlations(self.kernel, queries, stack.train)
        variance = np.empty(queries.shape[:2])
        for k, whitening in enumerate(stack.whitening):  # v^T = W^T k*^T, W upper triangular (BLAS-3)
            v = dtrmm(1.0, whitening, correlation[k, :, :len(whitening)].T, trans_a=1)
            variance[k] = stack.prior_variance[k] - np.einsum("ij,ij->j", v, v)
        return variance

    def _one_query(self, x: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
        """Unbounded mean, unbounded std, median and half-width (4, len(names)) of the one
        physical query ``x`` (1, 4): ``_latent`` and the half-width in one compiled call
        (``kernels.fast_one_query``: a trajectory code's single call costs the triangles' reads)."""
        stack = self._stack(names)
        return fast_one_query(self.kernel, self.scaling.warp_one(x[0]), stack.one_query_parameters, stack.train,
                              stack.weights, stack.packed_whitening, stack.packed_offsets, stack.packed_sizes)

    # -- persistence ----------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> None:
        """Write the surrogate to one NetCDF-4/HDF5 file (h5netcdf engine)."""
        to_dataset(self).to_netcdf(path, engine="h5netcdf")

    @classmethod
    def load(cls, path: str | os.PathLike) -> Surrogate:
        """Read a surrogate written by ``save``."""
        return load(path)

    def __repr__(self) -> str:
        return (f"Surrogate(kernel={self.kernel!r}, n_train={len(self.inputs)}, "
                f"outputs={self.learnt_outputs}, version={self.version!r})")


def space_filling_subset(x: np.ndarray, size: int) -> np.ndarray:
    """Indices of ``size`` rows of ``x`` (n, d), in the order chosen: the row nearest the centre of
    the [0, 1] box, then each time the row farthest from those already chosen (greedy maximin)."""
    chosen = [int(np.argmin(np.linalg.norm(x - 0.5, axis=1)))]
    distance = np.linalg.norm(x - x[chosen[0]], axis=1)
    while len(chosen) < size:
        chosen.append(int(np.argmax(distance)))
        np.minimum(distance, np.linalg.norm(x - x[chosen[-1]], axis=1), out=distance)
    return np.array(chosen)


def fit(X, Y: Mapping[str, np.ndarray], *, kernel: str = "matern52", restarts: int = 3, seed: int = 0,
        auxiliary_runs: int | None = None, log_inputs: Iterable[str] = LOG_SCALED_INPUTS,
        provenance: Mapping | None = None) -> Surrogate:
    """Train one GP per output of ``Y`` on inputs ``X``.

    X: (n, 4) physical inputs in ``INPUT_NAMES`` order.  Y: output name -> (n,) values
    for names in ``transforms.OUTPUT_TRANSFORMS``; NaN entries drop that run for that
    output only.  ``restarts`` optimiser starts per output (seeded by ``seed``).
    Runs at identical inputs are replicates (see ``gp``): each GP keeps one row per distinct input.
    ``auxiliary_runs``: the outputs of ``AUXILIARY_OUTPUTS`` train on a space-filling
    subset of at most this many of their distinct inputs, with all their replicates
    (``space_filling_subset`` on the [0, 1] inputs); None: on all.  ``log_inputs``: the
    inputs the GPs see on a log scale (they must be > 0).  ``provenance``: a
    JSON-serialisable dict stored with the model.
    """
    check_kernel(kernel)
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != len(INPUT_NAMES) or len(X) == 0:
        raise ValueError(f"X must have shape (n >= 1, {len(INPUT_NAMES)}) in order {INPUT_NAMES}, got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X must be finite")
    if not Y:
        raise ValueError(f"Y is empty: give at least one of {sorted(OUTPUT_TRANSFORMS)}")
    if auxiliary_runs is not None and (isinstance(auxiliary_runs, bool) or not isinstance(auxiliary_runs, int)
                                       or auxiliary_runs < 1):
        raise ValueError(f"auxiliary_runs={auxiliary_runs!r} is invalid: allowed None or an integer >= 1")
    provenance = dict(provenance or {})
    try:
        json.dumps(provenance)
    except TypeError as error:
        raise ValueError(f"provenance must be JSON-serialisable (it is saved as JSON): {error}") from None
    low, high = domain_bounds()
    log_inputs = tuple(log_inputs)
    x01 = InputScaling(low, high, log_inputs).unit(X)
    rng = np.random.default_rng(seed)
    training_outputs, trained, transforms, processes, reports = {}, {}, {}, {}, {}
    for name, values in Y.items():
        y = np.asarray(values, dtype=np.float64)
        if y.shape != (len(X),):
            raise ValueError(f"Y[{name!r}] must have shape ({len(X)},), got {y.shape}")
        keep = np.isfinite(y)
        if not keep.any():
            raise ValueError(f"Y[{name!r}] has no finite value")
        if name in AUXILIARY_OUTPUTS and auxiliary_runs is not None:
            rows = np.flatnonzero(keep)
            first, group = replicate_groups(x01[rows])
            if len(first) > auxiliary_runs:  # chosen among the distinct inputs, with all their replicates
                keep = np.zeros(len(X), dtype=bool)
                keep[rows[np.isin(group, space_filling_subset(x01[rows[first]], auxiliary_runs))]] = True
        transform = fit_transform(name, y[keep])
        z = transform.standardise(transform.to_unbounded(y[keep]))
        processes[name], reports[name] = train(x01[keep], z, kernel, restarts, rng,
                                               noise_gradient=transform.noise_gradient(y[keep]))
        training_outputs[name], trained[name], transforms[name] = y, keep, transform
    return Surrogate(kernel=kernel, inputs=X, training_outputs=training_outputs, trained=trained,
                     transforms=transforms, processes=processes, reports=reports, domain_low=low,
                     domain_high=high, log_inputs=log_inputs, provenance=provenance,
                     version=rockbounce.__version__,
                     fit_settings={"restarts": restarts, "seed": seed, "auxiliary_runs": auxiliary_runs})


def to_dataset(model: Surrogate) -> xr.Dataset:
    """The surrogate as an xarray Dataset (the content of its file)."""
    names = list(model.learnt_outputs)
    processes = [model.processes[name] for name in names]
    transforms = [model.transforms[name] for name in names]
    reports = [model.reports[name] for name in names]
    output_units = [OUTPUTS[name].units for name in names]
    return xr.Dataset(
        {
            "inputs": (("run", "input"), model.inputs, {"long_name": "training impact inputs, physical units"}),
            "training_outputs": (("output", "run"), np.stack([model.training_outputs[n] for n in names]),
                                 {"long_name": "training outputs, physical units (NaN: run dropped)",
                                  "units_by_output": output_units}),
            "trained": (("output", "run"), np.stack([model.trained[n] for n in names]).astype(np.int8),
                        {"long_name": "1 where the run trains this output's GP"}),
            "domain_low": (("input",), model.domain_low,
                           {"long_name": "lower bound of the [0, 1] input scaling, physical units"}),
            "domain_high": (("input",), model.domain_high,
                            {"long_name": "upper bound of the [0, 1] input scaling, physical units"}),
            "transform_kind": (("output",), np.array([t.kind for t in transforms], dtype=object)),
            "transform_loc": (("output",), np.array([t.loc for t in transforms])),
            "transform_scale": (("output",), np.array([t.scale for t in transforms])),
            "transform_eps": (("output",), np.array([t.eps for t in transforms])),
            "transform_spread": (("output",), np.array([t.spread for t in transforms]),
                                 {"long_name": "std of the physical training outputs: unit of physical_noise"}),
            "amplitude": (("output",), np.array([p.hyperparameters.amplitude for p in processes]),
                          {"long_name": "GP signal std, standardised scale"}),
            "lengthscale": (("output", "input"), np.stack([p.hyperparameters.lengthscales for p in processes]),
                            {"long_name": "GP lengthscales on the [0, 1] input scale"}),
            "noise": (("output",), np.array([p.hyperparameters.noise for p in processes]),
                      {"long_name": "GP noise std, standardised scale"}),
            "physical_noise": (("output",), np.array([p.hyperparameters.physical_noise for p in processes]),
                               {"long_name": "GP noise std constant on the physical scale, in transform_spread"}),
            "jitter": (("output",), np.array([p.jitter for p in processes]),
                       {"long_name": "diagonal jitter variance used in the Cholesky factorisation"}),
            "restart_nll": (("output", "restart"), np.stack([r.negative_log_likelihood for r in reports]),
                            {"long_name": "final negative log marginal likelihood per optimiser start"}),
            "restart_failed": (("output", "restart"), np.stack([r.failed for r in reports]).astype(np.int8),
                               {"long_name": "1 where the optimiser start ended at a non-finite likelihood"}),
        },
        coords={"input": list(INPUT_NAMES), "output": names},
        attrs={
            "format": FILE_FORMAT,
            "format_version": FILE_FORMAT_VERSION,
            "kernel": model.kernel,
            "log_inputs": json.dumps(list(model.scaling.log_inputs)),
            "rockbounce_version": model.version,
            "provenance": json.dumps(model.provenance, sort_keys=True),
            "fit_restarts": model.fit_settings["restarts"],
            "fit_seed": model.fit_settings["seed"],
            "fit_auxiliary_runs": json.dumps(model.fit_settings["auxiliary_runs"]),
        },
    )


def load(path: str | os.PathLike) -> Surrogate:
    """Read a surrogate file written by ``Surrogate.save``."""
    with xr.open_dataset(path, engine="h5netcdf") as opened:
        ds = opened.load()
    if ds.attrs.get("format") != FILE_FORMAT or int(ds.attrs.get("format_version", -1)) != FILE_FORMAT_VERSION:
        raise ValueError(f"{os.fspath(path)!r} is not a {FILE_FORMAT} file of version {FILE_FORMAT_VERSION}")
    kernel = str(ds.attrs["kernel"])
    inputs = ds["inputs"].values
    low, high = ds["domain_low"].values, ds["domain_high"].values
    log_inputs = json.loads(ds.attrs["log_inputs"])
    x01 = InputScaling(low, high, log_inputs).unit(inputs)
    training_outputs, trained, transforms, processes, reports = {}, {}, {}, {}, {}
    for i, name in enumerate(str(n) for n in ds["output"].values):
        y = ds["training_outputs"].values[i]
        transform = Transform(str(ds["transform_kind"].values[i]), float(ds["transform_loc"].values[i]),
                              float(ds["transform_scale"].values[i]), float(ds["transform_eps"].values[i]),
                              float(ds["transform_spread"].values[i]))
        keep = ds["trained"].values[i].astype(bool)
        hyperparameters = Hyperparameters(float(ds["amplitude"].values[i]), ds["lengthscale"].values[i].copy(),
                                          float(ds["noise"].values[i]), float(ds["physical_noise"].values[i]))
        z = transform.standardise(transform.to_unbounded(y[keep]))
        processes[name] = GaussianProcess(x01[keep], z, kernel, hyperparameters, transform.noise_gradient(y[keep]),
                                          jitter=float(ds["jitter"].values[i]))
        reports[name] = TrainingReport(ds["restart_nll"].values[i].copy(), ds["restart_failed"].values[i].astype(bool))
        training_outputs[name], trained[name], transforms[name] = y, keep, transform
    return Surrogate(kernel=kernel, inputs=inputs, training_outputs=training_outputs, trained=trained,
                     transforms=transforms, processes=processes, reports=reports, domain_low=low,
                     domain_high=high, log_inputs=log_inputs, provenance=json.loads(ds.attrs["provenance"]),
                     version=str(ds.attrs["rockbounce_version"]),
                     fit_settings={"restarts": int(ds.attrs["fit_restarts"]), "seed": int(ds.attrs["fit_seed"]),
                                   "auxiliary_runs": json.loads(ds.attrs["fit_auxiliary_runs"])})
