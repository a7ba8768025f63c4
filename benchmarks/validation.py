"""Validation of the shipped surrogate: held-out and k-fold scores against two baselines.

The same numbers as ``rockbounce validate --json`` (shipped model on the shipped held-out
campaigns, pooled), with the issue's targets checked, each held-out campaign's own scores,
a 95 % Clopper-Pearson interval on every coverage (the model's own 68, 95 and 99 % intervals;
how far a held-out set of this size pins it down), a closed-form leave-one-out check of each GP's variance, the held-out runs outside
the 95 % bands, the noise each GP fitted (physical, and on the unbounded scale), the distinct
impacts each GP is conditioned on, and the held-out RMSE of the GP and of the
1-NN lookup per quarter of each input range (does any region of the domain carry the error?).

Run: ``.venv/bin/python benchmarks/validation.py [--model m.nc] [--holdout runs.nc ...] [--output NAME.json]``
Writes ``benchmarks/results/validation.json`` (or ``--output``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import scipy.linalg
import xarray as xr
from common import DATA, machine, write_json
from scipy.stats import binomtest

from rockbounce.api.query import resolve_model
from rockbounce.cli import SHIPPED_HOLDOUTS
from rockbounce.space import domain_of
from rockbounce.surrogate import NearestNeighbourBaseline, validate
from rockbounce.surrogate.process import GaussianProcess
from rockbounce.surrogate.validation import COVERAGE_LEVELS, COVERAGE_Z, holdout, with_derived
from rockbounce.surrogate.training import read_campaigns

HOLDOUTS = tuple(DATA.parent / path for path in SHIPPED_HOLDOUTS)  # what ``rockbounce validate`` pools
TARGET_OUTPUTS = ("Rn", "RTE", "vt_out_ratio")


def targets(report: dict) -> dict:
    """The targets on the held-out runs: Q2/RMSE, 95 % coverage (the model's own interval), within
    0.03 of nominal at 68, 95 and 99 %, and 2x better than both baselines."""
    checks = {}
    for name, q2_min, rmse_max in zip(TARGET_OUTPUTS, (0.9, 0.9, 0.85), (0.03, 0.03, None)):
        scores = report["holdout"][name]
        checks[name] = {
            "q2_ok": scores["q2"] >= q2_min,
            "rmse_ok": None if rmse_max is None else scores["rmse"] <= rmse_max,
            "coverage95_ok": 0.90 <= scores["coverage95"] <= 0.99,
            "all_coverages_within_0.03": all(
                abs(scores[f"coverage{round(100 * level)}"] - level) <= 0.03 for level in COVERAGE_LEVELS
            ),
            "twice_better_than_constant": 2 * scores["rmse"] <= report["baselines"]["constant"][name]["rmse"],
            "twice_better_than_nearest": 2 * scores["rmse"] <= report["baselines"]["nearest"][name]["rmse"],
        }
    return checks


def leave_one_out(model) -> dict:
    """Closed-form leave-one-out check of each GP's variance on its own training runs (standardised
    scale): ``variance_scale`` = sqrt(mean of the squared standardised LOO residuals) — 1 when the
    fitted amplitude and noise are right on average (Bachoc 2013's CV estimate of the variance is
    its square) — and the fraction of runs within 1.96 LOO stds (``coverage95``).  Exact GPs only
    (a sparse GP has no such closed form: left out)."""
    scores = {}
    for name, process in model.processes.items():
        if not isinstance(process, GaussianProcess):
            continue
        precision = scipy.linalg.cho_solve((process.cholesky, True), np.eye(len(process.x)))
        standardised = process.alpha / np.sqrt(np.diag(precision))  # LOO residual / LOO std
        scores[name] = {
            "variance_scale": float(np.sqrt(np.mean(standardised**2))),
            "coverage95": float(np.mean(np.abs(standardised) <= COVERAGE_Z)),
        }
    return scores


def misses(gp: dict, bands: dict, x, y, input_names) -> dict:
    """The held-out runs outside the GP's own 95 % interval (``gp``: its predictions at ``x``,
    ``bands``: its 95 % intervals there), per target output: inputs, value, median, interval."""
    table = {}
    for name in TARGET_OUTPUTS:
        low, high = bands[name][0.95]
        outside = np.flatnonzero((y[name] < low) | (y[name] > high))
        table[name] = [
            {
                **dict(zip(input_names, map(float, x[i]))),
                "value": float(y[name][i]),
                "mean": float(gp[name][0][i]),
                "low": float(low[i]),
                "high": float(high[i]),
            }
            for i in outside
        ]
    return table


def coverage_intervals(holdout_scores: dict, n_holdout: int) -> dict:
    """95 % Clopper-Pearson interval of each output's held-out coverage at each level (a fraction of
    n_holdout runs): ``{name: {"coverage68": [low, high], ...}}``."""
    intervals = {}
    for name, scores in holdout_scores.items():
        intervals[name] = {}
        for key in (f"coverage{round(100 * level)}" for level in COVERAGE_LEVELS):
            if np.isfinite(scores[key]):
                inside = int(round(scores[key] * n_holdout))
                interval = binomtest(inside, n_holdout).proportion_ci(0.95, method="exact")
                intervals[name][key] = [float(interval.low), float(interval.high)]
    return intervals


def scores_by_quarter(gp: dict, bands: dict, nearest: dict, x, y, input_names) -> dict:
    """Held-out RMSE of the GP and of the 1-NN lookup, and the coverage of the GP's own 95 %
    interval, in each quarter of each input's range (``gp``, ``nearest``: their predictions at
    ``x``; ``bands``: the GP's intervals there)."""
    names = TARGET_OUTPUTS
    domain = domain_of(input_names)
    table = {}
    for column, parameter in enumerate(input_names):
        edges = np.linspace(domain[parameter].low, domain[parameter].high, 5)
        quarters = np.clip(np.searchsorted(edges, x[:, column], side="right") - 1, 0, 3)
        table[parameter] = []
        for q in range(4):
            rows = quarters == q
            entry = {"range": [float(edges[q]), float(edges[q + 1])], "n": int(rows.sum())}
            for name in names:
                for label, mean in (("gp", gp[name][0]), ("nearest", nearest[name][0])):
                    error = y[name][rows] - mean[rows]
                    entry[f"{name}_{label}_rmse"] = float(np.sqrt(np.nanmean(error**2))) if rows.any() else None
                low, high = (bound[rows] for bound in bands[name][0.95])
                inside = (low <= y[name][rows]) & (y[name][rows] <= high)
                entry[f"{name}_gp_coverage95"] = float(np.mean(inside)) if rows.any() else None
            table[parameter].append(entry)
    return table


def training_batches(model) -> list[dict] | None:
    """The design batches of the model's training campaign (``data/<campaign>``): how each was chosen,
    the ranges it narrowed (against the first batch's space) and its ok runs the model trained on."""
    path = DATA / model.provenance.get("campaign", "")
    if not path.is_file():
        return None
    with xr.open_dataset(path) as campaign:
        spaces, methods = json.loads(campaign.attrs["design_spaces"]), json.loads(campaign.attrs["design_methods"])
        index = campaign["design_index"].values
        runs = np.stack([campaign[name].values for name in model.input_names], axis=1)
    trained = {tuple(row) for row in model.inputs}  # the campaign may have grown since the fit
    used = np.array([tuple(row) in trained for row in runs])
    batches = []
    for batch, (space, method) in enumerate(zip(spaces, methods)):
        narrowed = {name: bounds for name, bounds in space.items() if bounds != spaces[0].get(name)}
        batches.append({"method": method, "narrowed": narrowed, "runs_ok": int(np.sum(used & (index == batch)))})
    return batches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, help="a model file (default: the shipped model)")
    parser.add_argument(
        "--holdout",
        type=Path,
        nargs="+",
        default=HOLDOUTS,
        help="held-out campaigns (stores or NetCDF), scored pooled and one by one",
    )
    parser.add_argument("--output", default="validation.json", help="results file under benchmarks/results")
    parser.add_argument("--folds", type=int, default=5, help="k-fold refits (0: none; they are long for a large model)")
    args = parser.parse_args()
    model = resolve_model(args.model)
    x, y, provenance = read_campaigns(args.holdout, normal=model.normal_output, spin=model.spin_output)
    y = with_derived(model, x, y)  # Rn and omega_out, where the model derives them
    training_outputs = with_derived(model, model.inputs, model.training_outputs)
    report = validate(model, model.inputs, model.training_outputs, x, y, k=args.folds)
    report["targets"] = targets(report)
    report["coverage_interval"] = coverage_intervals(report["holdout"], len(x))
    report["leave_one_out"] = leave_one_out(model)
    gp = model.predict(x, TARGET_OUTPUTS)
    bands = model.predict_intervals(x, (0.95,), TARGET_OUTPUTS)
    nearest = NearestNeighbourBaseline(
        model.inputs, {name: training_outputs[name] for name in TARGET_OUTPUTS}, input_names=model.input_names
    )
    report["holdout_misses"] = misses(gp, bands, x, y, model.input_names)
    report["holdout_by_campaign"] = {}
    ends = np.cumsum([campaign["runs_ok"] for campaign in provenance])
    for path, rows in zip(args.holdout, np.split(np.arange(len(x)), ends[:-1])):
        yc = {name: y[name][rows] for name in TARGET_OUTPUTS}
        scores = holdout(model, x[rows], yc)
        report["holdout_by_campaign"][path.name] = {
            "n_holdout": len(rows),
            "holdout": scores,
            "coverage_interval": coverage_intervals(scores, len(rows)),
            "nearest": holdout(nearest, x[rows], yc),
        }
    report["physical_noise"] = {
        name: process.hyperparameters.physical_noise * model.transforms[name].spread
        for name, process in model.processes.items()
    }
    report["unbounded_noise"] = {
        name: process.hyperparameters.noise * model.transforms[name].scale for name, process in model.processes.items()
    }
    report["distinct_impacts"] = {name: int(len(process.x)) for name, process in model.processes.items()}
    report["inducing_points"] = model.fit_settings.get("inducing_points")
    report["auxiliary_inducing_points"] = model.fit_settings.get("auxiliary_inducing_points")
    report["hyperparameter_runs"] = model.fit_settings.get("hyperparameter_runs")
    report["holdout_by_quarter"] = scores_by_quarter(gp, bands, nearest.predict(x), x, y, model.input_names)
    report["holdout_provenance"] = provenance
    report["model_provenance"] = model.provenance
    report["calibrated_intervals"] = sorted(model.residual_quantiles)  # outputs whose intervals are not Gaussian
    report["calibrated_along"] = model.band_inputs
    report["training_batches"] = training_batches(model)
    report["machine"] = machine()
    for name, checks in report["targets"].items():
        print(name, report["holdout"][name], checks)
    write_json(args.output, report)


if __name__ == "__main__":
    main()
