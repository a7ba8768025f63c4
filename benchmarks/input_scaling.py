"""Which inputs should the GPs see on a log scale? Chosen on the training runs only.

Radius (0.3-2 m) and speed (5-25 m/s) span factors of 6.7 and 5. For each candidate set of
log-scaled inputs this script fits every output of the shipped campaign with the shipped
settings (Matern-5/2, 3 restarts, seed 0, auxiliary outputs on 192 runs) and reports, per
output, the fitted negative log marginal likelihood and the 5-fold cross-validated RMSE on
the training runs (the two criteria the choice is made on), and for information the RMSE on
the shipped held-out runs. RMSEs are divided by the output's standard deviation over the
runs scored, so that outputs of every unit compare.

Run: ``.venv/bin/python benchmarks/input_scaling.py``; writes ``benchmarks/results/input_scaling.json``.
"""

from __future__ import annotations


import numpy as np
from common import DATA, machine, write_json

from rockbounce.surrogate import fit, holdout, kfold
from rockbounce.surrogate.artifact import LOG_SCALED_INPUTS
from rockbounce.surrogate.training import read_campaign

CANDIDATES = ((), ("radius",), ("radius", "velocity"))
AUXILIARY_RUNS = 192


def main() -> None:
    x, y, _ = read_campaign(DATA / "campaign_train.nc")
    x_holdout, y_holdout, _ = read_campaign(DATA / "campaign_holdout.nc")
    rows = []
    for log_inputs in CANDIDATES:
        settings = {"restarts": 3, "seed": 0, "auxiliary_runs": AUXILIARY_RUNS, "log_inputs": log_inputs}
        model = fit(x, y, **settings)
        folds = kfold(x, y, k=5, **settings)
        held_out = holdout(model, x_holdout, {name: y_holdout[name] for name in model.learnt_outputs})
        outputs = {
            name: {
                "negative_log_likelihood": float(np.min(model.reports[name].negative_log_likelihood)),
                "kfold_relative_rmse": folds[name]["rmse"] / float(np.std(y[name])),
                "holdout_relative_rmse": held_out[name]["rmse"] / float(np.std(y_holdout[name])),
                "holdout_rmse": held_out[name]["rmse"],
            }
            for name in model.learnt_outputs
        }
        rows.append(
            {
                "log_inputs": list(log_inputs),
                "outputs": outputs,
                "total_negative_log_likelihood": sum(o["negative_log_likelihood"] for o in outputs.values()),
            }
        )
        print(
            list(log_inputs), {name: {k: round(v, 4) for k, v in o.items()} for name, o in outputs.items()}, flush=True
        )
    best = min(rows, key=lambda row: row["total_negative_log_likelihood"])
    write_json(
        "input_scaling.json",
        {
            "machine": machine(),
            "n_train": int(len(x)),
            "n_holdout": int(len(x_holdout)),
            "candidates": rows,
            "best_by_likelihood": best["log_inputs"],
            "shipped": list(LOG_SCALED_INPUTS),
        },
    )


if __name__ == "__main__":
    main()
