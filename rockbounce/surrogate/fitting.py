"""``fit``: train a ``Surrogate`` (one JAX-trained GP per output, see ``gp``) on impact runs."""

from __future__ import annotations

import json
import warnings
from typing import Iterable, Mapping

import numpy as np

import rockbounce

from ..sampler.subset import space_filling_subset
from ..space import INPUT_NAMES, domain_of
from .artifact import AUXILIARY_OUTPUTS, LOG_SCALED_INPUTS, Surrogate
from .scaling import InputScaling, domain_bounds
from .gp import train
from .kernels import check_kernel
from .calibration import (
    BAND_QUANTITIES,
    CALIBRATION_FOLDS,
    CALIBRATION_SEED,
    band_input_values,
    banded_residual_quantiles,
    residual_bands,
    residual_quantiles,
)
from .process import GaussianProcess, SparseGaussianProcess, posterior_mean, replicate_folds, replicate_groups
from .transforms import OUTPUT_TRANSFORMS, fit_transform

# A GP whose posterior mean explains less than this fraction of its training runs' variance
# predicts little but their mean (a sparse fit through too few inducing impacts can collapse so).
EXPLAINED_VARIANCE_WARNING = 0.2


def explained_variance(process, x: np.ndarray, z: np.ndarray) -> float:
    """The fraction of the variance of the standardised training outputs ``z`` (n,), at ``x``
    (n, d) in [0, 1], that the GP's posterior mean explains there: 1 - var(z - mean) / var(z)
    (1 for outputs without variance: their mean is all there is)."""
    variance = np.var(z)
    if variance == 0.0:
        return 1.0
    return float(1.0 - np.var(z - posterior_mean(process, x)) / variance)


def model_explained_variance(model: Surrogate, name: str) -> float:
    """``explained_variance`` of a fitted model's output ``name`` on the runs its GP was trained on."""
    keep, transform = model.trained[name], model.transforms[name]
    z = transform.standardise(transform.to_unbounded(model.training_outputs[name][keep]))
    return explained_variance(model.processes[name], model.scale_inputs(model.inputs[keep]), z)


def fit(
    X,
    Y: Mapping[str, np.ndarray],
    *,
    kernel: str = "matern52",
    restarts: int = 3,
    seed: int = 0,
    auxiliary_runs: int | None = None,
    log_inputs: Iterable[str] = LOG_SCALED_INPUTS,
    provenance: Mapping | None = None,
    input_names=INPUT_NAMES,
    inducing_points: int | Mapping[str, int] | None = None,
    auxiliary_inducing_points: int | None = None,
    hyperparameter_runs: int | None = None,
    calibrate_intervals: bool = False,
    calibrate_along: str | Mapping[str, str] | None = None,
) -> Surrogate:
    """Train one GP per output of ``Y`` on inputs ``X``.

    X: (n, d) physical inputs, columns ``input_names`` (the parameters of one of
    ``space.CAMPAIGN_DOMAINS``: the thesis' four by default), scaled to [0, 1] over that domain.  Y: output name -> (n,) values
    for names in ``transforms.OUTPUT_TRANSFORMS``; NaN entries drop that run for that
    output only.  ``restarts`` optimiser starts per output (seeded by ``seed``).
    Runs at identical inputs are replicates (see ``gp``): each GP keeps one row per distinct input.
    ``auxiliary_runs``: the outputs of ``AUXILIARY_OUTPUTS`` train on a space-filling
    subset of at most this many of their distinct inputs, with all their replicates
    (``space_filling_subset`` on the [0, 1] inputs); None: on all.  ``log_inputs``: the
    inputs the GPs see on a log scale (they must be > 0).  ``provenance``: a
    JSON-serialisable dict stored with the model.  ``inducing_points``: an output trained on
    more distinct inputs than this gets a sparse GP (``process.SparseGaussianProcess``) through a
    space-filling subset of that many of them, so that a query costs the same however many runs
    it was trained on; None: exact GPs; {output: M}: each output its own M (naming every output of ``Y``
    but the auxiliary ones that ``auxiliary_inducing_points`` covers), so that the inducing impacts go
    where an output needs them (``sparse_gp_m800.json``).  ``auxiliary_inducing_points``: the same for the outputs of
    ``AUXILIARY_OUTPUTS`` (None: ``inducing_points``), so that a query of every output with its std
    reads smaller triangles for the outputs a trajectory code does not step with.
    ``hyperparameter_runs``: a sparse GP's hyperparameters are those of the exact GP on a
    space-filling subset of at most this many of its distinct inputs (with their replicates), its
    posterior conditioned on all its runs through the inducing impacts; None: they maximise the
    sparse GP's evidence lower bound on all its runs (which smooths RTE: ``sparse_gp.json``).  An output whose
    GP explains less than ``EXPLAINED_VARIANCE_WARNING`` of its training runs' variance is warned
    of (RuntimeWarning).  ``calibrate_intervals``: every output's intervals and draws follow its
    out-of-fold residuals (``calibrated``), not a Gaussian; ``calibrate_along``: in bands of this input,
    or of each output's own ({output: input} naming every output of ``Y``).
    """
    if hyperparameter_runs is not None and inducing_points is None and auxiliary_inducing_points is None:
        raise ValueError(
            f"hyperparameter_runs={hyperparameter_runs!r} is invalid: allowed with inducing_points or "
            "auxiliary_inducing_points only (the hyperparameters of a sparse GP)"
        )
    if calibrate_along is not None and not calibrate_intervals:
        raise ValueError(f"calibrate_along: {calibrate_along!r} is invalid: allowed with calibrate_intervals only")
    check_kernel(kernel)
    X = np.asarray(X, dtype=np.float64)
    input_names = tuple(input_names)
    domain_of(input_names)
    if X.ndim != 2 or X.shape[1] != len(input_names) or len(X) == 0:
        raise ValueError(f"X must have shape (n >= 1, {len(input_names)}) in order {input_names}, got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X must be finite")
    if not Y:
        raise ValueError(f"Y is empty: give at least one of {sorted(OUTPUT_TRANSFORMS)}")
    inducing_of = inducing_points_of(Y, inducing_points, auxiliary_inducing_points)
    for key, value in (
        ("auxiliary_runs", auxiliary_runs),
        *(
            ((f"inducing_points[{name!r}]", m) for name, m in inducing_points.items())
            if isinstance(inducing_points, Mapping)
            else (("inducing_points", inducing_points),)
        ),
        ("auxiliary_inducing_points", auxiliary_inducing_points),
        ("hyperparameter_runs", hyperparameter_runs),
    ):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"{key}={value!r} is invalid: allowed None or an integer >= 1")
    provenance = dict(provenance or {})
    try:
        json.dumps(provenance)
    except TypeError as error:
        raise ValueError(f"provenance must be JSON-serialisable (it is saved as JSON): {error}") from None
    low, high = domain_bounds(input_names)
    log_inputs = tuple(log_inputs)
    x01 = InputScaling(low, high, log_inputs, input_names).unit(X)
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
            keep = np.zeros(len(X), dtype=bool)
            keep[rows[space_filling_rows(x01[rows], auxiliary_runs)]] = True
        transform = fit_transform(name, y[keep])
        z = transform.standardise(transform.to_unbounded(y[keep]))
        inducing = inducing_subset(x01[keep], inducing_of[name])
        processes[name], reports[name] = train(
            x01[keep],
            z,
            kernel,
            restarts,
            rng,
            noise_gradient=transform.noise_gradient(y[keep]),
            inducing=inducing,
            hyperparameter_rows=(
                None
                if inducing is None or hyperparameter_runs is None
                else space_filling_rows(x01[keep], hyperparameter_runs)
            ),
        )
        explained = explained_variance(processes[name], x01[keep], z)
        if explained < EXPLAINED_VARIANCE_WARNING:
            sparse = isinstance(processes[name], SparseGaussianProcess)
            warnings.warn(
                f"the GP of {name} explains {explained:.2f} of its {int(keep.sum())} training runs' variance: "
                "it predicts little but their mean"
                + (f" (a sparse GP through {len(processes[name].x)} inducing impacts: try more)" if sparse else "")
                + (
                    "; learn the spin relative to rolling instead (spin_out_ratio = omega_out R / |v_in|; "
                    "rockbounce train --spin spin_out_ratio)"
                    if name == "omega_out"
                    else ""
                ),
                RuntimeWarning,
                stacklevel=2,
            )
        training_outputs[name], trained[name], transforms[name] = y, keep, transform
    model = Surrogate(
        kernel=kernel,
        inputs=X,
        training_outputs=training_outputs,
        trained=trained,
        transforms=transforms,
        processes=processes,
        reports=reports,
        domain_low=low,
        domain_high=high,
        log_inputs=log_inputs,
        input_names=input_names,
        provenance=provenance,
        version=rockbounce.__version__,
        fit_settings={
            "restarts": restarts,
            "seed": seed,
            "auxiliary_runs": auxiliary_runs,
            "inducing_points": dict(inducing_points) if isinstance(inducing_points, Mapping) else inducing_points,
            "auxiliary_inducing_points": auxiliary_inducing_points,
            "hyperparameter_runs": hyperparameter_runs,
        },
    )
    return calibrated(model, along=calibrate_along) if calibrate_intervals else model


def calibrated(
    model: Surrogate,
    folds: int = CALIBRATION_FOLDS,
    seed: int = CALIBRATION_SEED,
    along: str | Mapping[str, str] | None = None,
) -> Surrogate:
    """``model`` with calibrated intervals (``calibration``): for each learnt output, the
    standardised residual z = (u - mean) / std of every training run predicted by the output's GP
    conditioned on the other ``folds`` - 1 folds of its runs (its hyperparameters and inducing inputs
    kept: no refit; an impact's replicates in one fold), and their quantiles.  Needs at least
    ``1 / min(PROBABILITIES)`` runs per output (ValueError naming it).  ``along``: a band input (an
    input or a ``calibration.BAND_QUANTITIES`` quantity), or {learnt output: band input} naming every
    learnt output; each output's quantiles taken in equal-count bands of its band input (``calibration.residual_bands`` of the training runs:
    ``2 * MIN_BAND_RESIDUALS`` runs per output at least)."""
    inputs_of = banded_inputs(model, along)
    bands, edges = {}, {}
    for name, input_name in (inputs_of or {}).items():
        edges[name], centres = residual_bands(band_input_values(input_name, model.input_names, model.inputs))
        bands[name] = (input_name, centres)
    quantiles = {}
    for name in model.learnt_outputs:
        rows, residuals = out_of_fold_residuals(model, name, folds, seed)
        try:
            if inputs_of is None:
                quantiles[name] = residual_quantiles(residuals)
            else:
                band_input = band_input_values(inputs_of[name], model.input_names, model.inputs[rows])
                quantiles[name] = banded_residual_quantiles(residuals, band_input, edges[name])
        except ValueError as error:
            raise ValueError(f"{name}: {error}") from None
    return model.with_residual_quantiles(quantiles, bands or None)


def banded_inputs(model: Surrogate, along: str | Mapping[str, str] | None) -> dict[str, str] | None:
    """``calibrated``'s ``along`` as {learnt output: the band input its calibration is banded along},
    or None (unbanded); ValueError naming what is not a band input or not a learnt output, or the
    output a mapping leaves out."""
    if along is None:
        return None
    inputs_of = {name: along for name in model.learnt_outputs} if isinstance(along, str) else dict(along)
    for name, input_name in inputs_of.items():
        if name not in model.learnt_outputs:
            raise ValueError(f"along: {name!r} is not a learnt output: allowed among {model.learnt_outputs}")
        if input_name not in model.input_names + BAND_QUANTITIES:
            raise ValueError(
                f"along: {input_name!r} is not a band input: allowed among {model.input_names + BAND_QUANTITIES}"
            )
    missing = [name for name in model.learnt_outputs if name not in inputs_of]
    if missing:
        raise ValueError(f"along: {missing[0]!r} has no band input: allowed a mapping naming every learnt output")
    return inputs_of


def training_targets(model: Surrogate, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(the training rows of learnt output ``name``, their values u on the unbounded scale, u
    standardised (what the output's GP is fitted to), and each run's noise gradient
    d z / d (y / spread) (``Transform.noise_gradient``))."""
    rows = np.flatnonzero(model.trained[name])
    transform = model.transforms[name]
    y = model.training_outputs[name][rows]
    u = transform.to_unbounded(y)
    return rows, u, transform.standardise(u), transform.noise_gradient(y)


def out_of_fold_residuals(
    model: Surrogate, name: str, folds: int = CALIBRATION_FOLDS, seed: int = CALIBRATION_SEED
) -> tuple[np.ndarray, np.ndarray]:
    """(the training rows of learnt output ``name``, the standardised residual z = (u - mean) / std of
    each on the unbounded scale, predicted by the output's GP conditioned on the other ``folds`` - 1
    folds (``replicate_folds``) of its runs, its hyperparameters and inducing inputs kept): what
    ``calibrated`` takes the quantiles of.  ValueError naming the output where it has fewer distinct
    inputs than folds."""
    x01 = model.scale_inputs(model.inputs)
    rows, u, z, gradient = training_targets(model, name)
    process = model.processes[name]
    try:
        folds_of_rows = replicate_folds(x01[rows], folds, seed)
    except ValueError as error:
        raise ValueError(f"{name}: {error}") from None
    residuals = np.full(len(rows), np.nan)
    for fold_rows in folds_of_rows:
        test = np.zeros(len(rows), dtype=bool)
        test[fold_rows] = True
        if isinstance(process, SparseGaussianProcess):
            part = SparseGaussianProcess(
                x01[rows[~test]],
                z[~test],
                model.kernel,
                process.hyperparameters,
                process.x,
                gradient[~test],
                jitter=process.jitter,
            )
        else:
            part = GaussianProcess(
                x01[rows[~test]],
                z[~test],
                model.kernel,
                process.hyperparameters,
                gradient[~test],
                jitter=process.jitter,
            )
        mean, std = _fold_model(model, name, part).predict_latent(model.inputs[rows[test]], [name])[name]
        residuals[test] = (u[test] - mean) / std
    return rows, residuals


def _fold_model(model: Surrogate, name: str, process) -> Surrogate:
    """A surrogate of output ``name`` alone with ``process`` as its GP (the rest ``model``'s)."""
    return model.replaced(
        training_outputs={name: model.training_outputs[name]},
        trained={name: model.trained[name]},
        transforms={name: model.transforms[name]},
        processes={name: process},
        reports={name: model.reports[name]},
        residual_quantiles={},
        residual_bands=None,
    )


def space_filling_rows(x: np.ndarray, count: int) -> np.ndarray:
    """The rows of runs ``x`` (n, d) in [0, 1] at a space-filling subset of ``count`` of their
    distinct inputs (``space_filling_subset``), with all their replicates; every row where there
    are no more distinct inputs than that."""
    first, group = replicate_groups(x)
    if len(first) <= count:
        return np.arange(len(x))
    return np.flatnonzero(np.isin(group, space_filling_subset(x[first], count)))


def inducing_points_of(
    Y: Mapping[str, np.ndarray], inducing_points: int | Mapping[str, int] | None, auxiliary_inducing_points: int | None
) -> dict[str, int | None]:
    """Each output of ``Y``'s number of inducing impacts (None: an exact GP) under ``fit``'s
    ``inducing_points`` and ``auxiliary_inducing_points``; ValueError naming an output a mapping
    leaves without one, or one it names that ``Y`` lacks."""
    auxiliary = auxiliary_inducing_points is not None
    if not isinstance(inducing_points, Mapping):
        return {
            name: auxiliary_inducing_points if auxiliary and name in AUXILIARY_OUTPUTS else inducing_points
            for name in Y
        }
    unknown = sorted(set(inducing_points) - set(Y))
    if unknown:
        raise ValueError(f"inducing_points names {unknown}, not outputs being trained (allowed: {sorted(Y)})")
    missing = [name for name in Y if name not in inducing_points and not (auxiliary and name in AUXILIARY_OUTPUTS)]
    if missing:
        raise ValueError(
            f"inducing_points names no M for {missing}: name every output or give auxiliary_inducing_points"
        )
    return {name: inducing_points[name] if name in inducing_points else auxiliary_inducing_points for name in Y}


def inducing_subset(x: np.ndarray, inducing_points: int | None) -> np.ndarray | None:
    """The inducing inputs of a GP on runs ``x`` in [0, 1]: ``inducing_points`` of its distinct
    inputs, space-filling (``space_filling_subset``), or None (the exact GP) where it has no more."""
    distinct = x[replicate_groups(x)[0]]
    if inducing_points is None or len(distinct) <= inducing_points:
        return None
    return distinct[space_filling_subset(distinct, inducing_points)]
