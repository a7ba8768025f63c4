"""The trained surrogate: one GP per learnt output, its transforms, and its file.

``fitting.fit`` trains a ``Surrogate`` from impact inputs and outputs; ``Surrogate.save``
and ``load`` write and read it as one NetCDF-4/HDF5 file (``modelfile``).  Predicting
needs numpy, scipy and the compiled kernels only: no JAX, no xarray.

Outputs (physical units, see ``rockbounce.space.OUTPUTS``):

* learnt: the names of ``transforms.OUTPUT_TRANSFORMS`` present in the training data;
* derived at prediction time:
  ``Rn = vn_out_ratio / sin(angle)`` where the model learns vn_out / |v_in| instead of Rn
  (|vn_in| = |v_in| sin(angle); the sine is clipped to ``>= RT_MIN_COS``, which only an
  out-of-domain angle reaches),
  ``Rt = vt_out_ratio / cos(angle)`` (|vt_in| = |v_in| cos(angle); the cosine is
  clipped to ``>= RT_MIN_COS`` where it is smaller, i.e. only near normal
  incidence, so Rt is never NaN there but meaningless: callers mask it), and
  ``omega_out = spin_out_ratio |v_in| / R`` where the model learns the rebound spin relative
  to rolling instead of omega_out, and
  ``R_omega = omega_out / omega_in`` (NaN where ``omega_in == 0``; from spin_out_ratio, its ratio to
  the incident omega_in R / |v_in|).  Their std follows linearly from the std of the learnt
  output (exact for these ratios).

Means are medians on the physical scale and stds are 68.3 % half-widths (see
``transforms``).  The std is that of a new run's output: GP noise included, its
physical part (see ``gp``) evaluated at the predicted median.
"""

from __future__ import annotations

import bisect
import functools
import math
import os
from dataclasses import dataclass
from typing import Iterable, Mapping

import numpy as np
from scipy.linalg.blas import dtrmm
from scipy.special import ndtri

from ..space import INPUT_NAMES, PHYSICAL_LIMITS
from . import modelfile
from .calibration import (
    NORMAL_SPEED,
    BAND_QUANTITIES,
    PROBABILITIES,
    band_input_value_one,
    band_input_values,
    band_weights,
    score_map,
)
from .consistency import COMPONENTS, ENERGY_BOUND_LEVEL
from .process import GaussianProcess, TrainingReport
from .kernels import (
    BAND_NORMAL_SPEED,
    DIVISORS,
    FIELD_ENERGY,
    FIELD_NORMAL_NAN,
    FIELD_RESCALED,
    NO_BAND,
    QUANTITIES,
    PredictionPlan,
    ReboundPlan,
    DISTANCE_FACTOR,
    NO_SPREADS,
    check_kernel,
    fast_correlations,
    fast_means,
    fast_one_query,
    one_query_columns,
    packed_upper,
    plan_arguments,
)
from .scaling import InputScaling, domain_bounds  # noqa: F401  (domain_bounds: re-exported)
from .transforms import Transform, TransformStack

RT_MIN_COS = 1e-6
# derived output -> the learnt outputs it may be computed from, the first one a model learns (only where
# the derived one is not learnt itself)
DERIVED_OUTPUTS: dict[str, tuple[str, ...]] = {
    "Rn": ("vn_out_ratio",),
    "Rt": ("vt_out_ratio",),
    "omega_out": ("spin_out_ratio",),
    "R_omega": ("omega_out", "spin_out_ratio"),
}
# Outputs beside the restitution coefficients (the outgoing spin and the contact's diagnostics):
# ``fit(auxiliary_runs=N)`` trains them on a space-filling subset of at most N impacts, so that a
# query of every output reads fewer covariance entries (benchmarks/auxiliary_runs.py: with all 336
# impacts for omega_out the covariance triangles of one query no longer fit a core's L2 cache).
AUXILIARY_OUTPUTS = ("omega_out", "spin_out_ratio", "force_max", "penetration_max", "contact_duration")
# Inputs the GPs see on a log scale (then scaled to [0, 1] between the log bounds): the marginal
# likelihood and the k-fold error on the training runs prefer it for six of the seven outputs
# (benchmarks/input_scaling.py). Radius and speed span factors of 6.7 and 5.
LOG_SCALED_INPUTS = ("radius", "velocity")
_CHUNK_ELEMENTS = 1 << 16  # bound on the (outputs x queries x training runs) correlations: they stay in L2


@dataclass(frozen=True)
class _Stack:
    """Per-output prediction arrays, stacked along a leading output axis (see ``Surrogate._stack``)."""

    query_scale: np.ndarray  # (p, 1, 4): kernel units per physical input unit
    query_offset: np.ndarray  # (p, 1, 4): so that a = x * query_scale - query_offset, centred on the box
    train: np.ndarray  # (p, 4, n): the training points in kernel units, centred on the box, one row per input
    weights: np.ndarray  # (p, n): transform scale * amplitude^2 * alpha (unbounded-scale mean - loc)
    whitening: tuple[np.ndarray, ...]  # per output (n_k, n_k), Fortran, upper: amplitude^2 * explained_factor
    packed_whitening: np.ndarray  # the same triangles packed by columns, one after the other (one query's path)
    packed_offsets: np.ndarray  # (p,) int64: where each output's triangle starts in packed_whitening
    packed_sizes: np.ndarray  # (p,) int64: n_k, each output's training points (the rest of its row in train: padding)
    prior_variance: np.ndarray  # (p, 1): amplitude^2 + noise^2, C-contiguous
    physical_variance: np.ndarray  # (p, 1): physical_noise^2
    transforms: TransformStack
    one_query_parameters: np.ndarray  # (p, len(one_query_columns(d))): the scalars above, for fast_one_query


@functools.lru_cache(maxsize=16)
def _normal_quantile(level: float) -> float:
    """z such that N(0, 1) has probability ``level`` within +-z."""
    return float(ndtri(0.5 + 0.5 * level))


# nested_intervals: the share of the prior variance its std's floor leaves out beyond the noise's, so
# that rounding in amplitude^2 - |k* W|^2 (>= 0 exactly) cannot make the nested interval stick out
NESTED_MARGIN = 1e-9
_MAX_PLANS = 256  # predict_one's memo of its argument handling, per surrogate


def _checked_levels(levels: Iterable[float]) -> tuple[float, ...]:
    """``levels`` as floats, each a probability in (0, 1), else ValueError."""
    levels = tuple(float(level) for level in levels)
    for level in levels:
        if not 0.0 < level < 1.0:
            raise ValueError(f"levels: {level!r} is invalid: allowed a probability in (0, 1)")
    return levels


def _checked_quantiles(name: str, values, learnt: tuple[str, ...], bands: int) -> np.ndarray:
    """``values`` as the residual quantiles of learnt output ``name``: (len(PROBABILITIES),), or one
    such row per band (``bands`` > 1), finite and non-decreasing, else ValueError."""
    if name not in learnt:
        raise ValueError(f"residual_quantiles: {name!r} is not a learnt output: allowed among {learnt}")
    values = np.asarray(values, dtype=np.float64)
    shape = (len(PROBABILITIES),) if bands == 1 else (bands, len(PROBABILITIES))
    if values.shape != shape or not np.all(np.isfinite(values)) or np.any(np.diff(values, axis=-1) < 0):
        raise ValueError(
            f"residual_quantiles[{name!r}]: allowed {shape} finite values non-decreasing along the "
            f"probabilities, got {values}"
        )
    return values


def _checked_bands(
    bands, input_names: tuple[str, ...], learnt: tuple[str, ...]
) -> dict[str, tuple[str, np.ndarray]] | None:
    """``bands`` as {learnt output: (the band input its calibration is banded along: an input or a
    ``calibration.BAND_QUANTITIES`` quantity, its bands' centres (B,) increasing, B >= 2)}, one B for
    every output: from a mapping that names every learnt output, or one (band input, centres) for all
    alike; None, else ValueError."""
    if bands is None:
        return None
    if not isinstance(bands, Mapping):
        bands = {output: bands for output in learnt}
    for output in bands:
        if output not in learnt:
            raise ValueError(f"residual_bands: {output!r} is not a learnt output: allowed among {learnt}")
    checked = {}
    for output in learnt:
        if output not in bands:
            raise ValueError(
                f"residual_bands: {output!r} has no bands: allowed a mapping naming every learnt output "
                f"{learnt}, or one (input, centres) for all"
            )
        name, centres = bands[output]
        centres = np.asarray(centres, dtype=np.float64)
        if name not in input_names + BAND_QUANTITIES:
            raise ValueError(
                f"residual_bands[{output!r}]: {name!r} is not a band input: allowed among {input_names + BAND_QUANTITIES}"
            )
        if centres.ndim != 1 or len(centres) < 2 or not np.all(np.isfinite(centres)) or np.any(np.diff(centres) <= 0):
            raise ValueError(
                f"residual_bands[{output!r}]: allowed at least 2 finite increasing band centres, got {centres}"
            )
        checked[output] = (name, centres)
    counts = sorted({len(centres) for _, centres in checked.values()})
    if len(counts) > 1:
        raise ValueError(f"residual_bands: allowed one number of bands for every output, got {counts}")
    return checked


class BandedSpreads:
    """A banded calibration's spreads of one query plan's learnt outputs (the last axis of the bands'
    (B, ...) values), each output's interpolated at its own band input as
    ``calibration.band_weights`` does, in Python floats where numpy's per-call cost would dominate
    one query's: the bands' values and their differences are kept with the plan, so one band input
    costs one multiply and one add in numpy, several a loop over the few spreads in Python floats."""

    def __init__(self, band_spreads: np.ndarray, groups, input_names: tuple[str, ...]):
        self.shape = band_spreads.shape[1:]
        self.input_names = input_names
        self.bands = [(name, list(centres)) for name, centres, _ in groups]
        self.values = band_spreads
        # the differences to the next band; the last band's are zero (a query beyond it takes its values)
        self.slopes = np.concatenate([np.diff(band_spreads, axis=0), np.zeros((1,) + self.shape)])
        if len(groups) > 1:
            group_of = {k: g for g, (_, _, members) in enumerate(groups) for k in members}
            self.flat_values = band_spreads.reshape(len(band_spreads), -1).tolist()
            self.flat_slopes = self.slopes.reshape(len(band_spreads), -1).tolist()
            self.element_groups = [group_of[j % self.shape[-1]] for j in range(len(self.flat_values[0]))]

    def at(self, row: np.ndarray) -> np.ndarray:
        """The spreads at the query whose inputs are ``row`` (d,)."""
        if len(self.bands) == 1:
            name, centres = self.bands[0]
            b, weight = self._band(centres, band_input_value_one(name, self.input_names, row))
            return self.values[b] if weight == 0.0 else self.values[b] + weight * self.slopes[b]
        bands = [self._band(centres, band_input_value_one(name, self.input_names, row)) for name, centres in self.bands]
        spreads = []
        for j, g in enumerate(self.element_groups):
            b, weight = bands[g]
            spreads.append(self.flat_values[b][j] + weight * self.flat_slopes[b][j])
        return np.array(spreads).reshape(self.shape)

    @staticmethod
    def _band(centres: list[float], value: float) -> tuple[int, float]:
        """The band below ``value`` and the weight of the next one (0 beyond the outer centres)."""
        if value <= centres[0]:
            return 0, 0.0
        if value >= centres[-1]:
            return len(centres) - 1, 0.0
        b = bisect.bisect_right(centres, value) - 1
        return b, (value - centres[b]) / (centres[b + 1] - centres[b])


def _latent_bounds(u_mean: np.ndarray, u_std: np.ndarray, multipliers: np.ndarray) -> np.ndarray:
    """The central interval u_mean + (low, high) multipliers x u_std of each output's latent
    predictive, (2,) + the shape (p, m) of ``u_mean``; ``multipliers`` (2, p), or (2, p, m) where they
    change with the query (a banded calibration) (``np.stack``'s per-call cost would dominate one query's)."""
    bounds = np.empty((2,) + np.shape(u_mean))
    low, high = (
        (multipliers[0], multipliers[1])
        if multipliers.ndim == 3
        else (multipliers[0][:, None], multipliers[1][:, None])
    )
    np.multiply(low, u_std, out=bounds[0])
    np.multiply(high, u_std, out=bounds[1])
    bounds += u_mean
    return bounds


class Surrogate:
    """Independent GPs, one per learnt output, predicting in physical units.

    Build it with ``fit`` or ``load``.  Attributes: ``kernel``, ``inputs`` (n, 4),
    ``training_outputs`` (name -> (n,), NaN where a run lacks the output), ``trained``
    (name -> (n,) bool: the runs that output's GP is trained on), ``transforms``,
    ``processes`` (name -> ``GaussianProcess``), ``reports``
    (name -> ``TrainingReport``), ``domain_low``/``domain_high``, ``scaling`` (``InputScaling``:
    the log-scaled inputs and the map to [0, 1]), ``provenance``,
    ``version``, ``fit_settings``, ``input_names`` (the columns of ``inputs`` and of every query:
    the thesis' four, or the embankment domain's with the spin relative to rolling),
    ``residual_quantiles`` (learnt name -> the quantiles of its standardised out-of-fold residuals at
    ``calibration.PROBABILITIES``: its intervals and draws follow them, see ``calibration``; the
    others' are Gaussian; one row per band where ``residual_bands`` = {learnt output: (band input,
    band centres)} bands each output's calibration along an input or a quantity of the impact
    (``calibration.BAND_QUANTITIES``), the same number of bands for all).
    """

    def __init__(
        self,
        *,
        kernel: str,
        inputs: np.ndarray,
        training_outputs: Mapping[str, np.ndarray],
        trained: Mapping[str, np.ndarray],
        transforms: Mapping[str, Transform],
        processes: Mapping[str, GaussianProcess],
        reports: Mapping[str, TrainingReport],
        domain_low: np.ndarray,
        domain_high: np.ndarray,
        log_inputs: Iterable[str],
        provenance: Mapping,
        version: str,
        fit_settings: Mapping,
        input_names=INPUT_NAMES,
        residual_quantiles: Mapping[str, np.ndarray] | None = None,
        residual_bands: Mapping[str, tuple[str, np.ndarray]] | tuple[str, np.ndarray] | None = None,
    ):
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
        self.input_names = tuple(input_names)
        self.residual_bands = _checked_bands(residual_bands, self.input_names, self.learnt_outputs)
        self._band_count = 1 if self.residual_bands is None else len(next(iter(self.residual_bands.values()))[1])
        self._band_group_memo: dict[tuple[str, ...], tuple] = {}
        self.residual_quantiles = {
            name: _checked_quantiles(name, values, self.learnt_outputs, self._band_count)
            for name, values in (residual_quantiles or {}).items()
        }
        # per calibrated output, one score map per band
        self._score_maps = {
            name: [score_map(row) for row in np.atleast_2d(values)] for name, values in self.residual_quantiles.items()
        }
        self._multiplier_memo: dict[tuple, np.ndarray] = {}
        # derived output -> the learnt output it is computed from
        self._derived_from = {
            name: next(base for base in bases if base in self.processes)
            for name, bases in DERIVED_OUTPUTS.items()
            if name not in self.processes and any(base in self.processes for base in bases)
        }
        self.derived_outputs = tuple(self._derived_from)
        self._angle = self.input_names.index("angle")
        self._spin = self.input_names.index("omega" if "omega" in self.input_names else "spin_ratio")
        self._velocity, self._radius = self.input_names.index("velocity"), self.input_names.index("radius")
        self.scaling = InputScaling(self.domain_low, self.domain_high, log_inputs, self.input_names)
        self._stacks: dict[tuple[str, ...], _Stack] = {}
        self._learnt_for: dict[tuple[str, ...], tuple[str, ...]] = {}
        self._std_sizes: dict[tuple, np.ndarray] = {}  # _one_query's triangle orders, by (names, std_of)
        self._one_query_plans: dict[tuple, object] = {}  # one query's plans (predict_one, rebound, predict)
        self._stack(self.learnt_outputs)

    @property
    def normal_output(self) -> str:
        """What the normal GP learnt (one of ``space.NORMAL_OUTPUTS``): Rn, or vn_out_ratio with Rn derived."""
        return "vn_out_ratio" if "vn_out_ratio" in self.processes else "Rn"

    @property
    def spin_output(self) -> str:
        """What the spin GP learnt (one of ``space.SPIN_OUTPUTS``): omega_out, or spin_out_ratio with
        omega_out derived."""
        return "spin_out_ratio" if "spin_out_ratio" in self.processes else "omega_out"

    @property
    def band_inputs(self) -> dict[str, str] | None:
        """{learnt output: the band input its calibration is banded along}, or None (unbanded)."""
        return None if self.residual_bands is None else {name: band[0] for name, band in self.residual_bands.items()}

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
        return {name: (median, std) for name, (median, std, _) in self.predict_with_intervals(x, names).items()}

    def predict_with_intervals(
        self,
        x,
        names: Iterable[str] | None = None,
        levels: Iterable[float] = (),
        interval_names: Iterable[str] | None = None,
    ) -> dict[str, tuple[np.ndarray, np.ndarray, dict[float, tuple[np.ndarray, np.ndarray]]]]:
        """``{name: (median, std, {level: (low, high)})}`` from one evaluation of the latent
        predictive: ``predict``'s answer and ``predict_intervals``' intervals at ``levels``, for
        the names of ``interval_names`` (default: all; the others get ``{}``)."""
        x = self._as_queries(x)
        if len(x) == 1:
            return {
                name: (
                    np.array([median]),
                    np.array([std]),
                    {k: (np.array([lo]), np.array([hi])) for k, (lo, hi) in i.items()},
                )
                for name, (median, std, i) in self.predict_one(x, names, levels, interval_names).items()
            }
        names = self.outputs if names is None else tuple(names)
        levels = _checked_levels(levels)
        learnt = self.learnt_needed(names)
        stack = self._stack(learnt)
        u_mean, u_std, median = self._latent(x, learnt, with_std=True)
        half_width = stack.transforms.half_width(u_mean, u_std)
        # every learnt output's bounds at a level in one pass: (2, outputs, queries)
        bounds = {
            level: stack.transforms.from_unbounded(
                _latent_bounds(u_mean, u_std, self._multipliers_at(level, learnt, x))
            )
            for level in levels
        }
        wanted = set(names if interval_names is None else interval_names)
        wanted = {self._base(name) for name in wanted}
        result = {}
        for k, name in enumerate(learnt):
            intervals = (
                {level: (low_high[0, k], low_high[1, k]) for level, low_high in bounds.items()}
                if name in wanted
                else {}
            )
            result[name] = (median[k], half_width[k], intervals)
        return self._with_derived(result, names, x, np.minimum, np.maximum)

    def predict_one(
        self,
        x,
        names: Iterable[str] | None = None,
        levels: Iterable[float] = (),
        interval_names: Iterable[str] | None = None,
        std_names: Iterable[str] | None = None,
    ) -> dict[str, tuple[float, float, dict[float, tuple[float, float]]]]:
        """``predict_with_intervals`` of one query (d,) or (1, d) in Python floats, from one compiled
        call that gives every learnt output's median, std and bounds at ``levels`` (a trajectory
        code's single call, where numpy's per-call cost would dominate).  ``std_names``: the
        outputs whose std and intervals are wanted (default: all); the others' covariance triangles
        are not read (their std NaN, no intervals): a query's cost is the triangles it reads."""
        x = self._as_queries(x)
        if len(x) != 1:
            raise ValueError(f"predict_one takes one query, got {len(x)}")
        key = (
            None if names is None else tuple(names),
            tuple(levels),
            None if interval_names is None else tuple(interval_names),
            None if std_names is None else tuple(std_names),
        )
        plan = self._one_query_plans.get(key)
        if plan is None:
            if len(self._one_query_plans) >= _MAX_PLANS:  # a caller sweeping levels: keep the memo bounded
                self._one_query_plans.clear()
            plan = self._one_query_plans[key] = self._one_query_plan(*key)
        names, levels, learnt, spreads, std_of, wanted = plan
        if isinstance(spreads, BandedSpreads):  # a banded calibration's: those at this query
            spreads = spreads.at(x[0])
        rows = self._one_query(x, learnt, spreads, std_of).tolist()
        if std_of is not None:
            rows[3] = [std if name in std_of else math.nan for name, std in zip(learnt, rows[3])]
        result = {
            name: (
                rows[2][k],
                rows[3][k],
                {level: (rows[4 + 2 * i][k], rows[5 + 2 * i][k]) for i, level in enumerate(levels)}
                if name in wanted
                else {},
            )
            for k, name in enumerate(learnt)
        }
        return self._with_derived(result, names, x, min, max)

    def rebound_plan(
        self, facing_names: tuple[str, ...], unit_tolerance: float, normal_tolerance: float
    ) -> ReboundPlan:
        """The compiled plan of one rebound on this surrogate (``kernels.ReboundPlan``; ``api.query.rebound``
        of one impact): its components' GPs (``consistency.COMPONENTS``), calibrated and banded as
        they are, and RTE's (where learnt) for its ``ENERGY_BOUND_LEVEL`` interval; ``facing_names``:
        the embankment properties among its inputs, in the order ``ReboundPlan.one`` takes them;
        the face frame's tolerances of a unit normal and of normal incidence.  Memoised."""
        key = ("rebound", facing_names, unit_tolerance, normal_tolerance)
        plan = self._one_query_plans.get(key)
        if plan is not None:
            return plan
        missing = sorted(set(COMPONENTS) - set(self.outputs))
        if missing:
            raise ValueError(f"rebound needs a surrogate that predicts {COMPONENTS}; this one lacks {missing}")
        learnt = self.learnt_needed(COMPONENTS + (("RTE",) if "RTE" in self.learnt_outputs else ()))
        density = PHYSICAL_LIMITS["density"]
        limits = (density.low, density.high, density.low_inclusive, density.high_inclusive)
        arguments = self._plan_arguments(
            learnt, facing_names, (self.domain_low, self.domain_high), limits + (unit_tolerance, normal_tolerance)
        )
        plan = self._one_query_plans[key] = ReboundPlan(len(self.input_names), arguments)
        return plan

    def prediction_plan(
        self,
        names: tuple[str, ...],
        std: bool,
        interval: float | None,
        consistent: bool,
        rescaled: tuple[str, ...],
        normal_incidence_angle: float,
        facing_names: tuple[str, ...],
        domain: tuple[np.ndarray, np.ndarray],
    ) -> tuple[PredictionPlan, tuple[str, ...]]:
        """The compiled plan of one impact's ``api.query.predict`` on this surrogate
        (``kernels.PredictionPlan``) and the names of the values it returns, in order: for each of
        ``names`` (learnt or derived) its median, then with ``std`` its half-width (``<name>_std``),
        with ``interval`` (a level in (0, 1)) its central interval (``<name>_lo``, ``<name>_hi``); the
        triangles of ``names`` read where either is asked (RTE's otherwise only where the consistent state
        needs its own interval); ``consistent``: the components'
        (``COMPONENTS``) state kept in RTE's ``ENERGY_BOUND_LEVEL`` interval (0 to 1 without RTE),
        ``rescaled`` scaled with them, RTE their energy; the outputs named Rt NaN above
        ``normal_incidence_angle``; ``facing_names``: the embankment properties among the inputs, in
        the order ``PredictionPlan.one`` takes them; ``domain``: the trained domain's (low, high) per
        input, closed.  Memoised."""
        key = ("prediction", names, std, interval, consistent, rescaled, normal_incidence_angle, facing_names)
        plan = self._one_query_plans.get(key)
        if plan is not None:
            return plan
        components = COMPONENTS + (("RTE",) if "RTE" in self.learnt_outputs else ()) if consistent else ()
        learnt = self.learnt_needed(tuple(dict.fromkeys(names + components)))
        quantities = ("median",) + (("half_width",) if std else ()) + (("low", "high") if interval is not None else ())
        suffixes = {"median": "", "half_width": "_std", "low": "_lo", "high": "_hi"}
        fields, labels = [], []
        for name in names:
            row, divisor = learnt.index(self._base(name)), DIVISORS[self._divisor_kind(name)]
            flags = (FIELD_RESCALED if consistent and name in rescaled else 0) | (
                FIELD_NORMAL_NAN if name == "Rt" else 0
            )
            for quantity in quantities:
                energy = FIELD_ENERGY if consistent and name == "RTE" and quantity == "median" else 0
                fields.append((row, QUANTITIES[quantity], divisor, flags | energy))
                labels.append(name + suffixes[quantity])
        # RTE's triangle, where its std is not asked, only where its nested interval does not decide the
        # consistent state (the compiled call's choice, as the batch's _energy_bounds)
        read = {self._base(name) for name in names} if std or interval is not None else set()
        physical = PHYSICAL_LIMITS["angle"]
        unread = (0.0, 0.0, False, False, 0.0, 0.0)  # a prediction has no density nor face frame: a rebound's limits
        plan = PredictionPlan(
            self._plan_arguments(learnt, facing_names, domain, unread),
            np.array(fields, dtype=np.int64).reshape(-1, 4),
            np.array([name in read for name in learnt], dtype=np.int64),
            (
                0.0 if interval is None else _normal_quantile(interval),
                consistent,
                normal_incidence_angle,
                physical.low,
                physical.high,
                physical.low_inclusive,
                physical.high_inclusive,
            ),
        )
        if len(self._one_query_plans) >= _MAX_PLANS:
            self._one_query_plans.clear()
        self._one_query_plans[key] = plan, tuple(labels)
        return plan, tuple(labels)

    def _divisor_kind(self, name: str) -> str | None:
        """What derived output ``name`` divides its learnt output by, as ``kernels.DIVISORS`` names it
        (the one choice ``_derived_divisor`` and the compiled prediction both follow); None for a
        learnt output."""
        if name not in self.derived_outputs:
            return None
        if name in ("Rn", "Rt"):
            return "sine" if name == "Rn" else "cosine"
        if name == "omega_out":
            return "rolling"
        return "rolling_spin" if self._derived_from[name] == "spin_out_ratio" else "spin"

    def _plan_arguments(
        self, learnt: tuple[str, ...], facing_names: tuple[str, ...], domain: tuple, limits: tuple
    ) -> tuple[tuple, tuple, tuple]:
        """``kernels.plan_arguments`` of the stack of ``learnt``, calibrated and banded as they are,
        on ``domain``; ``limits``: the density's (low, high, low inclusive, high inclusive) and the
        face frame's tolerances of a unit normal and of normal incidence (a rebound's)."""
        stack = self._stack(learnt)
        knots = len(PROBABILITIES) + 2  # score_map's: one far knot at each end
        band_inputs = np.full(len(learnt), NO_BAND)
        centres = np.zeros((len(learnt), self._band_count))
        maps = np.zeros((len(learnt), self._band_count, 2, knots))
        for k, name in enumerate(learnt):
            if name in self._score_maps:
                maps[k] = np.array(self._score_maps[name])
            if self.residual_bands is not None and name in self.residual_bands:
                band_input, centres[k] = self.residual_bands[name]
                band_inputs[k] = BAND_NORMAL_SPEED if band_input == NORMAL_SPEED else self.input_names.index(band_input)
        rows = tuple(learnt.index(self._base(name)) if self._base(name) in learnt else -1 for name in COMPONENTS)
        return plan_arguments(
            self.kernel,
            self.input_names,
            facing_names,
            np.array([name in self.scaling.log_inputs for name in self.input_names]),
            domain,
            (
                stack.one_query_parameters,
                stack.train,
                stack.weights,
                stack.packed_sizes,
                stack.packed_whitening,
                stack.packed_offsets,
            ),
            rows + (learnt.index("RTE") if "RTE" in learnt else -1,),
            (self._base("Rn") != "Rn", self._base("omega_out") != "omega_out"),
            (band_inputs, centres, np.array([name in self._score_maps for name in learnt]), maps),
            (
                self._variance_floor("RTE") if "RTE" in learnt else 0.0,
                _normal_quantile(ENERGY_BOUND_LEVEL),
                *limits,
                RT_MIN_COS,
            ),
        )

    def _variance_floor(self, name: str) -> float:
        """The floor of learnt output ``name``'s standardised predictive variance before its physical
        noise: its noise variance less ``NESTED_MARGIN`` of its prior variance (``nested_intervals``)."""
        h = self.processes[name].hyperparameters
        return max(h.noise**2 - NESTED_MARGIN * (h.amplitude**2 + h.noise**2), 0.0)

    def _one_query_plan(self, names, levels, interval_names, std_names) -> tuple:
        """What ``predict_one`` works out from its arguments (tuples or None) before the compiled call:
        (names, levels, the learnt outputs needed, their intervals' spreads about the latent mean in
        latent stds (an array, or ``BandedSpreads`` for a banded calibration), the learnt outputs whose
        triangles are read (None: all), those whose intervals are returned)."""
        names = self.outputs if names is None else names
        levels = _checked_levels(levels)
        learnt = self.learnt_needed(names)
        std_of = None if std_names is None else frozenset(self._base(name) for name in std_names)
        wanted = {self._base(name) for name in (names if interval_names is None else interval_names)}
        if std_of is not None:
            wanted &= std_of
        if not levels:
            spreads = NO_SPREADS
        else:  # (levels, 2, p), or for a banded calibration each band's (B, levels, 2, p)
            spreads = np.stack([self._band_multipliers(level, learnt) for level in levels], axis=-3)
            if spreads.shape[0] == 1:
                spreads = spreads[0]
            else:
                spreads = BandedSpreads(spreads, self._band_groups(learnt), self.input_names)
        return names, levels, learnt, spreads, std_of, frozenset(wanted)

    def _band_multipliers(self, level: float, learnt: tuple[str, ...]) -> np.ndarray:
        """(B, 2, len(learnt)): the central ``level`` interval of each learnt output in units of its
        latent std about its latent mean, (T(-q), T(q)) in each band of a banded calibration (B = 1
        without) (``calibration``; -q, q for a Gaussian output)."""
        key = (level, learnt)
        multipliers = self._multiplier_memo.get(key)
        if multipliers is None:
            q = _normal_quantile(level)
            multipliers = np.empty((self._band_count, 2, len(learnt)))
            for k, name in enumerate(learnt):
                maps = self._score_maps.get(name)
                for b in range(self._band_count):
                    multipliers[b, :, k] = (-q, q) if maps is None else np.interp([-q, q], *maps[b])
            if len(self._multiplier_memo) >= _MAX_PLANS:
                self._multiplier_memo.clear()
            self._multiplier_memo[key] = multipliers
        return multipliers

    def _multipliers_at(self, level: float, learnt: tuple[str, ...], x: np.ndarray) -> np.ndarray:
        """``_band_multipliers`` at the queries ``x`` (m, d): (2, len(learnt)), or (2, len(learnt), m)
        interpolated between the bands' centres for a banded calibration."""
        multipliers = self._band_multipliers(level, learnt)
        if self.residual_bands is None:
            return multipliers[0]
        return np.einsum("mpb,bkp->kpm", self._band_weights(x, learnt), multipliers)

    def _band_groups(self, learnt: tuple[str, ...]) -> tuple[tuple[str, list[float], list[int]], ...]:
        """The outputs ``learnt`` of a banded calibration grouped by their bands: (the band input,
        the centres, their positions in ``learnt``) per group, memoised."""
        groups = self._band_group_memo.get(learnt)
        if groups is None:
            positions: dict[tuple, list[int]] = {}
            for k, name in enumerate(learnt):
                input_name, centres = self.residual_bands[name]
                positions.setdefault((input_name, tuple(centres.tolist())), []).append(k)
            groups = tuple((input_name, list(centres), members) for (input_name, centres), members in positions.items())
            if len(self._band_group_memo) >= _MAX_PLANS:
                self._band_group_memo.clear()
            self._band_group_memo[learnt] = groups
        return groups

    def _band_weights(self, x: np.ndarray, learnt: tuple[str, ...]) -> np.ndarray:
        """(m, len(learnt), B): each query's weights of each output's bands (``calibration.band_weights``)."""
        weights = np.empty((len(x), len(learnt), self._band_count))
        for name, centres, members in self._band_groups(learnt):
            values = band_input_values(name, self.input_names, x)
            weights[:, members, :] = band_weights(values, np.asarray(centres))[:, None, :]
        return weights

    def with_residual_quantiles(
        self,
        residual_quantiles: Mapping[str, np.ndarray],
        residual_bands: Mapping[str, tuple[str, np.ndarray]] | tuple[str, np.ndarray] | None = None,
    ) -> "Surrogate":
        """This surrogate (its GPs shared) with calibrated intervals (``calibration``; {}: Gaussian),
        each output's banded where ``residual_bands`` = {learnt output: (band input, band centres)}
        (or one (band input, band centres) for all; ``_checked_bands``)."""
        return self.replaced(residual_quantiles=residual_quantiles, residual_bands=residual_bands)

    def replaced(self, **changes) -> "Surrogate":
        """A surrogate of this one's constructor arguments, ``changes`` replacing some of them."""
        arguments = dict(
            kernel=self.kernel,
            inputs=self.inputs,
            training_outputs=self.training_outputs,
            trained=self.trained,
            transforms=self.transforms,
            processes=self.processes,
            reports=self.reports,
            domain_low=self.domain_low,
            domain_high=self.domain_high,
            log_inputs=self.scaling.log_inputs,
            provenance=self.provenance,
            version=self.version,
            fit_settings=self.fit_settings,
            input_names=self.input_names,
            residual_quantiles=self.residual_quantiles,
            residual_bands=self.residual_bands,
        )
        return Surrogate(**{**arguments, **changes})

    def _with_derived(self, result: dict, names: tuple[str, ...], x: np.ndarray, smaller, larger) -> dict:
        """``result`` (learnt name -> (median, std, {level: (low, high)})) for ``names``, the derived
        ones divided from their learnt output (``_derived_divisor``; a negative divisor swaps the
        bounds: ``smaller``/``larger`` are numpy's for arrays, Python's for one query's floats)."""
        for name in names:
            if name in self.derived_outputs:
                median, std, intervals = result[self._derived_from[name]]
                divisor = self._derived_divisor(name, x)
                result[name] = (
                    median / divisor,
                    std / abs(divisor),
                    {
                        level: (smaller(low / divisor, high / divisor), larger(low / divisor, high / divisor))
                        for level, (low, high) in intervals.items()
                    },
                )
        return {name: result[name] for name in names}

    def predict_mean(self, x, names: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Mean (median) only: the fast path.  ``names`` defaults to every output."""
        x = self._as_queries(x)
        if len(x) == 1:
            return {
                name: np.array([median]) for name, (median, _, _) in self.predict_one(x, names, std_names=()).items()
            }
        names = self.outputs if names is None else tuple(names)
        learnt = self.learnt_needed(names)
        u_mean, _, _ = self._latent(x, learnt, with_std=False)
        medians = self._stack(learnt).transforms.from_unbounded(u_mean)
        means = {name: medians[k] for k, name in enumerate(learnt)}
        return {
            name: (
                means[self._derived_from[name]] / self._derived_divisor(name, x)
                if name in self.derived_outputs
                else means[name]
            )
            for name in names
        }

    def predict_intervals(
        self, x, levels: Iterable[float] = (0.95,), names: Iterable[str] | None = None
    ) -> dict[str, dict[float, tuple[np.ndarray, np.ndarray]]]:
        """The model's own central intervals of a new run's output: for each ``level`` in (0, 1),
        the quantiles (1 -+ level) / 2 of the latent Gaussian (noise included) mapped back through
        the output's monotone transform, so they are exact for this predictive distribution and
        asymmetric where the transform is.  ``{name: {level: (low, high)}}``, physical units."""
        return {name: intervals for name, (_, _, intervals) in self.predict_with_intervals(x, names, levels).items()}

    def nested_intervals(self, x, level: float, name: str) -> tuple[np.ndarray, np.ndarray]:
        """An interval inside the model's own central ``level`` interval of learnt output ``name``
        (``predict_intervals``) at each query ``x`` (m, d), from its mean alone: its std at the floor
        the noise sets (the GP's own variance amplitude^2 - |k* W|^2, never negative, left out, less
        ``NESTED_MARGIN`` of the prior variance for rounding), so that no covariance triangle is
        read.  (low, high), physical units, each (m,); empty (+inf, -inf) where the calibration's
        multipliers do not straddle 0 (a narrower std would not give a narrower interval there)."""
        x = self._as_queries(x)
        (name,) = self._check_learnt((name,))
        stack = self._stack((name,))
        u_mean, _, _ = self._latent(x, (name,), with_std=False)
        _, gradient = stack.transforms.median_and_noise_gradient(u_mean)
        u_std = stack.transforms.scale * np.sqrt(
            self._variance_floor(name) + stack.physical_variance * np.square(gradient)
        )
        multipliers = self._multipliers_at(level, (name,), x)
        low, high = stack.transforms.from_unbounded(_latent_bounds(u_mean, u_std, multipliers))[:, 0]
        nested = (multipliers[0, 0] <= 0.0) & (multipliers[1, 0] >= 0.0)
        return np.where(nested, low, np.inf), np.where(nested, high, -np.inf)

    def learnt_needed(self, names: tuple[str, ...]) -> tuple[str, ...]:
        """The learnt outputs that ``names`` (learnt or derived) are computed from, memoised."""
        if names not in self._learnt_for:
            unknown = sorted(set(names) - set(self.outputs))
            if unknown:
                raise KeyError(f"unknown output {unknown[0]!r}: this surrogate predicts {self.outputs}")
            self._learnt_for[names] = tuple(dict.fromkeys(self._base(name) for name in names))
        return self._learnt_for[names]

    def _base(self, name: str) -> str:
        """The learnt output that output ``name`` is (itself) or is derived from."""
        return self._derived_from.get(name, name)

    def predict_latent(self, x, names: Iterable[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Gaussian predictive (mean, std) of learnt outputs on the unbounded scale ``u``.

        Map samples back with ``self.transforms[name].from_unbounded``.
        """
        names = self._check_learnt(self.learnt_outputs if names is None else tuple(names))
        u_mean, u_std, _ = self._latent(self._as_queries(x), names, with_std=True)
        return {name: (u_mean[k], u_std[k]) for k, name in enumerate(names)}

    def sample(self, x, names: Iterable[str], rng: np.random.Generator) -> dict[str, np.ndarray]:
        """One draw per query from the predictive distribution of each output ``names`` (learnt, or
        derived from one learnt output), physical units: drawn on the unbounded scale (so bounds
        hold), output by output in the order of the learnt outputs they come from."""
        x = self._as_queries(x)
        names = tuple(names)
        derived = {name for name in names if name in self.derived_outputs}
        learnt = self._check_learnt(tuple(self._base(name) for name in names))
        u_mean, u_std, _ = self._latent(x, learnt, with_std=True)
        scores = rng.standard_normal(u_mean.shape)
        weights = None if self.residual_bands is None else self._band_weights(x, learnt)
        for k, name in enumerate(learnt):  # a calibrated output's draw: its residuals' shape (``calibration``)
            maps = self._score_maps.get(name)
            if maps is not None and weights is None:
                scores[k] = np.interp(scores[k], *maps[0])
            elif maps is not None:  # each band's map, blended at the query
                scores[k] = np.sum(weights[:, k, :].T * np.stack([np.interp(scores[k], *m) for m in maps]), axis=0)
        draws = self._stack(learnt).transforms.from_unbounded(u_mean + u_std * scores)
        return {
            name: draws[k] / self._derived_divisor(name, x) if name in derived else draws[k]
            for k, name in enumerate(names)
        }

    def _check_learnt(self, names: tuple[str, ...]) -> tuple[str, ...]:
        unknown = sorted(set(names) - set(self.learnt_outputs))
        if unknown:
            raise KeyError(f"unknown learnt output {unknown[0]!r}: this surrogate learns {self.learnt_outputs}")
        return names

    def _as_queries(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != len(self.input_names):
            raise ValueError(
                f"inputs must have shape (n, {len(self.input_names)}) in order {self.input_names}, got {x.shape}"
            )
        return x

    def _derived_divisor(self, name: str, x: np.ndarray) -> np.ndarray | float:
        """What the learnt output is divided by (``_divisor_kind``): (m,), or a float for one query (no
        numpy calls).  R_omega's is omega_in, or omega_in R / |v_in| where it comes from spin_out_ratio."""
        kind = self._divisor_kind(name)
        if len(x) == 1:
            row = x[0].tolist()
            if kind == "sine":
                return max(math.sin(math.radians(row[self._angle])), RT_MIN_COS)
            if kind == "cosine":
                return max(math.cos(math.radians(row[self._angle])), RT_MIN_COS)
            rolling = row[self._radius] / row[self._velocity]  # [s]: omega R / |v_in| per rad/s
            if kind == "rolling":
                return rolling
            omega_in = self._spin_from(row[self._spin], row[self._velocity], row[self._radius])
            if kind == "rolling_spin":
                omega_in *= rolling
            return omega_in if omega_in != 0.0 else math.nan
        if kind == "sine":
            return np.maximum(np.sin(np.radians(x[:, self._angle])), RT_MIN_COS)
        if kind == "cosine":
            return np.maximum(np.cos(np.radians(x[:, self._angle])), RT_MIN_COS)
        rolling = x[:, self._radius] / x[:, self._velocity]
        if kind == "rolling":
            return rolling
        omega_in = self.incident_spin(x)
        if kind == "rolling_spin":
            omega_in = omega_in * rolling
        return np.where(omega_in != 0.0, omega_in, np.nan)

    def incident_spin(self, x: np.ndarray) -> np.ndarray:
        """omega_in [rad/s] of queries (m, d): a column, or the spin ratio times |v_in| / R."""
        return self._spin_from(x[:, self._spin], x[:, self._velocity], x[:, self._radius])

    def _spin_from(self, spin, velocity, radius):
        """omega_in [rad/s] from the spin input, |v_in| and R (floats or arrays of them)."""
        return spin if self.input_names[self._spin] == "omega" else spin * velocity / radius

    def _stack(self, names: tuple[str, ...]) -> _Stack:
        """Padded arrays for learnt outputs ``names``, built once per tuple of names.

        All outputs share one batched, compiled kernel evaluation
        (``kernels.fast_means``, ``fast_correlations``) on each output's training
        inputs, centred on the [0, 1] box and scaled to kernel units.  Padding rows
        repeat a training point with zero weight; the compiled sums stop at each output's own
        points (``packed_sizes``), so that an output with fewer costs less than the largest.
        """
        if names in self._stacks:
            return self._stacks[names]
        n_max = max(len(self.processes[name].x) for name in names)
        dims = len(self.input_names)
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
            whitening.append(np.asfortranarray(h.amplitude**2 * process.explained_factor))
            prior_variance[i] = h.amplitude**2 + h.noise**2
            physical_variance[i] = h.physical_noise**2
        inverse_range = self.scaling.inverse_range
        query_scale, query_offset = inverse_range * scales, (self.scaling.low * inverse_range + 0.5) * scales
        transforms = TransformStack([self.transforms[name] for name in names])
        columns = {
            **{f"query_scale_{d}": query_scale[:, 0, d] for d in range(dims)},
            **{f"query_offset_{d}": query_offset[:, 0, d] for d in range(dims)},
            "prior_variance": prior_variance[:, 0],
            "physical_variance": physical_variance[:, 0],
            **transforms.compiled_parameters(),
        }
        stack = _Stack(
            query_scale,
            query_offset,
            train,
            weights,
            tuple(whitening),
            np.concatenate([packed_upper(w) for w in whitening]),
            np.cumsum([0] + [len(w) * (len(w) + 1) // 2 for w in whitening[:-1]]).astype(np.int64),
            np.array([len(w) for w in whitening], dtype=np.int64),
            prior_variance,
            physical_variance,
            transforms,
            np.column_stack([columns[name] for name in one_query_columns(dims)]),
        )
        self._stacks[names] = stack
        return stack

    def _latent(
        self, x: np.ndarray, names: tuple[str, ...], with_std: bool
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Unbounded-scale mean, std and the physical median, each (len(names), n), at physical ``x``
        (std and median None unless ``with_std``).  ``stack.query_scale``/``query_offset`` map the
        warped inputs (``InputScaling.warp``) to kernel units.

        The std comes from ``v = k* U`` (a triangular matmul with the process's precomputed
        ``explained_factor``, e.g. the inverse Cholesky factor, BLAS ``dtrmm``: half the work of a dense one):
        variance = amplitude^2 + noise^2 - |v|^2, plus the physical noise variance at
        the predicted median.  One query takes ``_one_query`` (the same in one compiled call).
        """
        if len(x) == 1:  # one compiled call; means only: no triangle read
            u_mean, u_std, median, _ = self._one_query(x, names, std_of=None if with_std else frozenset())[:, :, None]
            return (u_mean, u_std, median) if with_std else (u_mean, None, None)
        stack = self._stack(names)
        # (p, m, 4) in kernel units; C order whatever the layout of x (the compiled kernels need it)
        queries = np.ascontiguousarray(self.scaling.warp(x)[None] * stack.query_scale - stack.query_offset)
        u_mean = fast_means(self.kernel, queries, stack.train, stack.weights, stack.packed_sizes) + stack.transforms.loc
        if not with_std:
            return u_mean, None, None
        chunk = max(1, _CHUNK_ELEMENTS // stack.weights.size)
        if len(x) <= chunk:
            variance = self._latent_variance(stack, queries)
        else:  # a slice along queries is not C-contiguous when p > 1
            variance = np.concatenate(
                [
                    self._latent_variance(stack, np.ascontiguousarray(queries[:, i : i + chunk]))
                    for i in range(0, len(x), chunk)
                ],
                axis=1,
            )
        median, gradient = stack.transforms.median_and_noise_gradient(u_mean)
        np.maximum(variance, 0.0, out=variance)
        variance += stack.physical_variance * np.square(gradient)
        return u_mean, stack.transforms.scale * np.sqrt(variance, out=variance), median

    def _latent_variance(self, stack: _Stack, queries: np.ndarray) -> np.ndarray:
        """Standardised-scale variance without the physical noise, (p, m), of one chunk of
        queries (p, m, 4) in kernel units."""
        correlation = fast_correlations(self.kernel, queries, stack.train, stack.packed_sizes)
        variance = np.empty(queries.shape[:2])
        for k, whitening in enumerate(stack.whitening):  # v^T = W^T k*^T, W upper triangular (BLAS-3)
            v = dtrmm(1.0, whitening, correlation[k, :, : len(whitening)].T, trans_a=1)
            variance[k] = stack.prior_variance[k] - np.einsum("ij,ij->j", v, v)
        return variance

    def _one_query(
        self,
        x: np.ndarray,
        names: tuple[str, ...],
        spreads: np.ndarray = NO_SPREADS,
        std_of: frozenset | None = None,
        parameters: np.ndarray | None = None,
    ) -> np.ndarray:
        """Unbounded mean, unbounded std, median and half-width, then the physical bounds at each
        normal quantile of ``spreads`` (4 + 2 L, len(names)) of the one physical query ``x`` (1, d):
        ``_latent``, the half-width and the intervals in one compiled call
        (``kernels.fast_one_query``: a trajectory code's single call costs the triangles' reads).
        ``std_of``: the learnt outputs whose triangles are read (None: all); the others' rows but
        the mean and the median are not the model's.  ``parameters``: the compiled call's per-output
        scalars (default: the stack's own)."""
        stack = self._stack(names)
        if std_of is None:
            sizes = stack.packed_sizes
        else:
            key = (names, std_of)
            if key not in self._std_sizes:
                self._std_sizes[key] = np.where([name in std_of for name in names], stack.packed_sizes, 0)
            sizes = self._std_sizes[key]
        return fast_one_query(
            self.kernel,
            self.scaling.warp_one(x[0]),
            stack.one_query_parameters if parameters is None else parameters,
            stack.train,
            stack.weights,
            stack.packed_sizes,
            stack.packed_whitening,
            stack.packed_offsets,
            sizes,
            spreads,
        )

    # -- persistence ----------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> None:
        """Write the surrogate to one NetCDF-4/HDF5 file (see ``modelfile``; needs xarray and h5netcdf,
        the ``train`` extra)."""
        modelfile.write(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Surrogate:
        """Read a surrogate written by ``save``."""
        return load(path)

    def __repr__(self) -> str:
        return (
            f"Surrogate(kernel={self.kernel!r}, n_train={len(self.inputs)}, "
            f"outputs={self.learnt_outputs}, version={self.version!r})"
        )


def load(path: str | os.PathLike) -> Surrogate:
    """Read a surrogate file written by ``Surrogate.save`` (see ``modelfile``)."""
    return Surrogate(**modelfile.read(path))
