"""Validation of the shipped surrogate: held-out and k-fold scores against two baselines.

The same numbers as ``rockbounce validate --json`` (shipped model on the shipped
held-out campaign), with the issue's targets checked, the physical noise each GP
fitted, and the held-out RMSE of the GP and of the 1-NN lookup per quarter of each
input range (does any region of the domain carry the error?).

Run: ``.venv/bin/python benchmarks/validation.py [--model m.nc --holdout runs.nc --output NAME.json]``
Writes ``benchmarks/results/validation.json`` (or ``--output``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import DATA, machine, write_json

from rockbounce.api.query import resolve_model
from rockbounce.space import DOMAIN, INPUT_NAMES
from rockbounce.surrogate import NearestNeighbourBaseline, validate
from rockbounce.surrogate.training import read_campaign

HOLDOUT = DATA / "campaign_holdout.nc"


def targets(report: dict) -> dict:
    """The targets on the held-out runs: Q2/RMSE, 95 % coverage, and 2x better than both baselines."""
    checks = {}
    for name, q2_min, rmse_max in (("Rn", 0.9, 0.03), ("RTE", 0.9, 0.03), ("vt_out_ratio", 0.85, None)):
        scores = report["holdout"][name]
        checks[name] = {
            "q2_ok": scores["q2"] >= q2_min,
            "rmse_ok": None if rmse_max is None else scores["rmse"] <= rmse_max,
            "coverage95_ok": 0.90 <= scores["coverage95"] <= 0.99,
            "twice_better_than_constant": 2 * scores["rmse"] <= report["baselines"]["constant"][name]["rmse"],
            "twice_better_than_nearest": 2 * scores["rmse"] <= report["baselines"]["nearest"][name]["rmse"],
        }
    return checks


def rmse_by_quarter(model, x, y, names=("Rn", "RTE", "vt_out_ratio")) -> dict:
    """Held-out RMSE of the GP and of the 1-NN lookup in each quarter of each input's range."""
    gp = model.predict(x, names)
    nearest = NearestNeighbourBaseline(model.inputs, {n: model.training_outputs[n] for n in names}).predict(x)
    table = {}
    for column, parameter in enumerate(INPUT_NAMES):
        edges = np.linspace(DOMAIN[parameter].low, DOMAIN[parameter].high, 5)
        quarters = np.clip(np.searchsorted(edges, x[:, column], side="right") - 1, 0, 3)
        table[parameter] = []
        for q in range(4):
            rows = quarters == q
            entry = {"range": [float(edges[q]), float(edges[q + 1])], "n": int(rows.sum())}
            for name in names:
                for label, mean in (("gp", gp[name][0]), ("nearest", nearest[name][0])):
                    error = y[name][rows] - mean[rows]
                    entry[f"{name}_{label}_rmse"] = float(np.sqrt(np.nanmean(error**2))) if rows.any() else None
            table[parameter].append(entry)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, help="a model file (default: the shipped model)")
    parser.add_argument("--holdout", type=Path, default=HOLDOUT, help="held-out campaign (store or NetCDF)")
    parser.add_argument("--output", default="validation.json", help="results file under benchmarks/results")
    args = parser.parse_args()
    model = resolve_model(args.model)
    x, y, provenance = read_campaign(args.holdout)
    report = validate(model, model.inputs, model.training_outputs, x, y, k=5)
    report["targets"] = targets(report)
    report["physical_noise"] = {name: process.hyperparameters.physical_noise * model.transforms[name].spread
                                for name, process in model.processes.items()}
    report["holdout_rmse_by_quarter"] = rmse_by_quarter(model, x, y)
    report["holdout_provenance"] = provenance
    report["model_provenance"] = model.provenance
    report["machine"] = machine()
    for name, checks in report["targets"].items():
        print(name, report["holdout"][name], checks)
    write_json(args.output, report)


if __name__ == "__main__":
    main()
