"""Accuracy of a surrogate: metrics, k-fold cross-validation, hold-out, baselines.

Validated outputs are the learnt ones (``Surrogate.learnt_outputs``), Rn where a model
derives it from vn_out_ratio (its runs' Rn is vn_out_ratio / sin(angle)), and omega_out where
it derives it from spin_out_ratio (omega_out = spin_out_ratio |v_in| / R).  The
tangential coefficient is validated as ``vt_out_ratio`` = vt_out / |v_in| and
named so: Rt = vt_out / vt_in is undefined near normal incidence.

The baselines it scores against (``baselines``) are fitted on the same training runs.

k-fold folds partition the distinct inputs: replicates of an impact stay together.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
from scipy.special import ndtri

from .artifact import Surrogate
from ..space import ParameterError
from .baselines import ConstantBaseline, NearestNeighbourBaseline
from .fitting import fit
from .process import replicate_folds

COVERAGE_Z = 1.959963984540054  # two-sided 95 % normal quantile
COVERAGE_LEVELS = (0.68, 0.95, 0.99)  # nominal probabilities of the scored central intervals


def _coverage_key(level: float) -> str:
    return f"coverage{round(100 * level)}"


def metrics(y_true, mean, std, intervals: Mapping[float, tuple] | None = None) -> dict[str, float]:
    """RMSE, Q2 = 1 - SS_res / SS_tot, max |error|, and for each level of ``COVERAGE_LEVELS``
    the fraction of runs inside the model's central interval (``coverage68``, ``coverage95``,
    ``coverage99``).

    ``intervals``: the model's own intervals, ``{level: (low, high)}`` (``Surrogate.predict_intervals``);
    without them a model with a std is taken as Gaussian (mean +- z std), and one without (std
    NaN) has NaN coverage.  Rows where ``y_true`` is NaN are ignored; Q2 is NaN for a constant
    ``y_true``.
    """
    y_true, mean, std = (np.asarray(a, dtype=np.float64).ravel() for a in (y_true, mean, std))
    keep = np.isfinite(y_true)
    y_true, mean, std = y_true[keep], mean[keep], std[keep]
    coverage_keys = [_coverage_key(level) for level in COVERAGE_LEVELS]
    if len(y_true) == 0:
        return {
            "rmse": float("nan"),
            "q2": float("nan"),
            "max_abs": float("nan"),
            **dict.fromkeys(coverage_keys, float("nan")),
        }
    error = y_true - mean
    total = float(np.sum((y_true - y_true.mean()) ** 2))
    scores = {
        "rmse": float(np.sqrt(np.mean(error**2))),
        "q2": 1.0 - float(np.sum(error**2)) / total if total > 0.0 else float("nan"),
        "max_abs": float(np.max(np.abs(error))),
    }
    for level, key in zip(COVERAGE_LEVELS, coverage_keys):
        if intervals is not None:
            low, high = (np.asarray(bound, dtype=np.float64).ravel()[keep] for bound in intervals[level])
            scores[key] = float(np.mean((low <= y_true) & (y_true <= high)))
        elif np.all(np.isfinite(std)):
            scores[key] = float(np.mean(np.abs(error) <= float(ndtri(0.5 + 0.5 * level)) * std))
        else:
            scores[key] = float("nan")
    return scores


def _intervals(model, X, names) -> dict | None:
    """The model's own intervals at ``COVERAGE_LEVELS`` of the outputs ``names`` where it has them
    (``predict_intervals``)."""
    if not hasattr(model, "predict_intervals"):
        return None
    return model.predict_intervals(X, COVERAGE_LEVELS, names=names)


def _scores(
    predictions: Mapping[str, tuple], Y: Mapping[str, np.ndarray], names, intervals: Mapping[str, dict] | None = None
) -> dict[str, dict]:
    return {
        name: metrics(Y[name], *predictions[name], intervals=None if intervals is None else intervals[name])
        for name in names
        if name in Y
    }


def holdout(model, X_test, Y_test: Mapping[str, np.ndarray]) -> dict[str, dict]:
    """Metrics of ``model`` (anything with ``predict``) on test runs, per learnt output in ``Y_test``."""
    X_test = np.asarray(X_test, dtype=np.float64)
    predictions = model.predict(X_test)
    names = [name for name in Y_test if name in predictions]
    return _scores(predictions, Y_test, names, _intervals(model, X_test, names))


def cross_validate(X, Y, k: int, seed: int, make_model) -> dict[str, dict]:
    """Pooled out-of-fold metrics of any model (``baselines``' interface: ``predict(X)`` -> {name: (mean, std)},
    optionally ``predict_intervals``) built by ``make_model(X_train, Y_train)``; folds keep an impact's
    replicates together."""
    X = np.asarray(X, dtype=np.float64)
    Y = {name: np.asarray(y, dtype=np.float64) for name, y in Y.items()}
    folds = replicate_folds(X, k, seed)
    pooled = {name: (np.full(len(X), np.nan), np.full(len(X), np.nan)) for name in Y}
    bounds = {
        name: {level: (np.full(len(X), np.nan), np.full(len(X), np.nan)) for level in COVERAGE_LEVELS} for name in Y
    }
    with_intervals = True
    for test in folds:
        train = np.setdiff1d(np.arange(len(X)), test)
        model = make_model(X[train], {name: y[train] for name, y in Y.items()})
        for name, (mean, std) in model.predict(X[test]).items():
            if name in pooled:
                pooled[name][0][test], pooled[name][1][test] = mean, std
        intervals = _intervals(model, X[test], [name for name in Y if name in pooled])
        with_intervals = with_intervals and intervals is not None
        for name, by_level in (intervals or {}).items():
            for level, (low, high) in by_level.items():
                if name in bounds:
                    bounds[name][level][0][test], bounds[name][level][1][test] = low, high
    return _scores(pooled, Y, Y, bounds if with_intervals else None)


def kfold(X, Y: Mapping[str, np.ndarray], k: int = 5, seed: int = 0, learnt=None, **fit_kwargs) -> dict[str, dict]:
    """k-fold cross-validation of ``fit``: metrics over the pooled out-of-fold predictions.

    Folds are a random partition of the distinct inputs (replicates stay together); ``seed``
    seeds it and each fold's ``fit``.  ``learnt``: the outputs of ``Y`` each fold fits (default:
    all); the others are scored as the fitted model derives them (Rn from vn_out_ratio, omega_out
    from spin_out_ratio).
    """
    learnt = tuple(Y) if learnt is None else tuple(learnt)
    return cross_validate(
        X,
        Y,
        k,
        seed,
        lambda X_train, Y_train: fit(X_train, {name: Y_train[name] for name in learnt}, seed=seed, **fit_kwargs),
    )


# outputs scored where a model derives them, beside the learnt ones
SCORED_DERIVED_OUTPUTS = ("Rn", "omega_out")


def with_derived(model: Surrogate, X, Y: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``Y`` and, unless ``Y`` has them, the runs' own values of the outputs of
    ``SCORED_DERIVED_OUTPUTS`` that ``model`` derives: Rn = |vn_out_ratio| / sin(angle) (vn_in =
    |v_in| sin(angle)), omega_out = spin_out_ratio |v_in| / R [rad/s] (as the model derives it)."""
    Y = dict(Y)
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    if "Rn" in model.derived_outputs and "Rn" not in Y and "vn_out_ratio" in Y:
        angle = X[:, model.input_names.index("angle")]
        Y["Rn"] = np.abs(np.asarray(Y["vn_out_ratio"], dtype=np.float64)) / np.sin(np.radians(angle))
    if "omega_out" in model.derived_outputs and "omega_out" not in Y and "spin_out_ratio" in Y:
        Y["omega_out"] = np.asarray(Y["spin_out_ratio"], dtype=np.float64) / model._derived_divisor("omega_out", X)
    return Y


def validate(
    model: Surrogate, X_train, Y_train: Mapping[str, np.ndarray], X_holdout=None, Y_holdout=None, k: int = 5
) -> dict:
    """The validation report of ``model`` trained on ``(X_train, Y_train)``, JSON-serialisable.

    ``{"n_train", "n_holdout", "holdout": {output: metrics} ({} without hold-out runs), "kfold": {output: metrics},
    "baselines": {"constant": {output: metrics}, "nearest": {output: metrics}}}``.
    k-fold refits with the model's kernel, restarts, seed, auxiliary_runs, inducing points (its
    auxiliary outputs' too) and
    log-scaled inputs; ``k=0`` skips it (``"kfold": {}``; only with hold-out runs).  Baselines are
    fitted on the training runs and scored on the hold-out runs when given, otherwise by the same
    k-fold partition as the surrogate.
    """
    if k == 0 and X_holdout is None:
        raise ParameterError(
            "k", k, "an integer >= 1 without hold-out runs (k = 0 skips the k-fold: nothing would be scored)"
        )
    learnt = tuple(name for name in model.learnt_outputs if name in Y_train)
    scored = learnt + tuple(name for name in SCORED_DERIVED_OUTPUTS if name in model.derived_outputs)
    Y_train = with_derived(model, X_train, {name: np.asarray(Y_train[name], dtype=np.float64) for name in learnt})
    settings = {
        "kernel": model.kernel,
        "restarts": model.fit_settings["restarts"],
        "auxiliary_runs": model.fit_settings["auxiliary_runs"],
        "inducing_points": model.fit_settings.get("inducing_points"),
        "auxiliary_inducing_points": model.fit_settings.get("auxiliary_inducing_points"),
        "log_inputs": model.scaling.log_inputs,
        "input_names": model.input_names,
    }
    seed = model.fit_settings["seed"]
    baselines = {
        "constant": ConstantBaseline,
        "nearest": lambda X, Y: NearestNeighbourBaseline(X, Y, input_names=model.input_names),
    }
    if X_holdout is not None:
        Y_holdout = with_derived(model, X_holdout, Y_holdout)
        Y_holdout = {name: np.asarray(Y_holdout[name], dtype=np.float64) for name in scored if name in Y_holdout}
        holdout_scores = holdout(model, X_holdout, Y_holdout)
        baseline_scores = {key: holdout(cls(X_train, Y_train), X_holdout, Y_holdout) for key, cls in baselines.items()}
        n_holdout = len(np.atleast_2d(X_holdout))
    else:
        holdout_scores, n_holdout = {}, 0
        baseline_scores = {key: cross_validate(X_train, Y_train, k, seed, cls) for key, cls in baselines.items()}
    return {
        "n_train": len(np.atleast_2d(X_train)),
        "n_holdout": n_holdout,
        "holdout": holdout_scores,
        "kfold": kfold(X_train, Y_train, k=k, seed=seed, learnt=learnt, **settings) if k else {},
        "baselines": baseline_scores,
    }
