"""The angle on a log scale for the embankment domain? Chosen on spent held-out runs only.

On the embankment domain the angle reaches down to 5 degrees, where Rn divides by a small normal
speed and its runs scatter and vary most (``validation_embankment.json``'s by-angle scores); a GP
that sees log(angle) spreads its inducing impacts and its lengthscale over that corner.  This fits
Rn, the tangential ratio and RTE on the shipped embankment model's campaign with its settings
(sparse GPs through 400 inducing impacts each, 800 for RTE, hyperparameters from the exact GP on
``--hyperparameter-runs`` space-filling runs, one optimiser start) with the inputs the shipped model
sees on a log scale, or those and the angle (``--variant``), and scores them on the spent held-out
campaigns (every one read before: they may choose; the untouched one is left alone): RMSE and Q²,
and Rn's RMSE in quarters of the angle.

Run both variants, one a process: ``.venv/bin/python benchmarks/angle_scaling.py --variant shipped``
and ``--variant log_angle``; each writes ``benchmarks/results/angle_scaling_<variant>.json``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import DATA, machine, write_json

from rockbounce.surrogate import fit, holdout
from rockbounce.surrogate.artifact import LOG_SCALED_INPUTS
from rockbounce.surrogate.training import read_campaign, read_campaigns

TRAINING = "embankment_train_2.nc"
SPENT = ("embankment_holdout_4.nc", "embankment_holdout_5.nc", "embankment_holdout_6.nc", "embankment_holdout_7.nc")
OUTPUTS = ("Rn", "vt_out_ratio", "RTE")
INDUCING = {"Rn": 400, "vt_out_ratio": 400, "RTE": 800}
VARIANTS = {"shipped": LOG_SCALED_INPUTS, "log_angle": LOG_SCALED_INPUTS + ("angle",)}
QUARTERS = 4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", choices=tuple(VARIANTS), required=True)
    parser.add_argument("--hyperparameter-runs", type=int, default=2000, help="the shipped model's: 2000")
    args = parser.parse_args()
    started = machine()
    x, y, provenance = read_campaign(DATA / TRAINING)
    names = tuple(provenance["input_names"])
    x_test, y_test, _ = read_campaigns([DATA / name for name in SPENT])
    clock = time.process_time()
    model = fit(
        x,
        {name: y[name] for name in OUTPUTS},
        input_names=names,
        log_inputs=VARIANTS[args.variant],
        inducing_points=INDUCING,
        hyperparameter_runs=args.hyperparameter_runs,
        restarts=1,
        seed=0,
    )
    fit_seconds = time.process_time() - clock
    scores = holdout(model, x_test, {name: y_test[name] for name in OUTPUTS})
    angle = x_test[:, names.index("angle")]
    edges = np.quantile(angle, np.linspace(0.0, 1.0, QUARTERS + 1))
    rn = model.predict_mean(x_test, ("Rn",))["Rn"]
    by_angle = []
    for low, high in zip(edges[:-1], edges[1:]):
        rows = (angle >= low) & (angle <= high) & np.isfinite(y_test["Rn"])
        by_angle.append(
            {
                "range": [float(low), float(high)],
                "n": int(rows.sum()),
                "Rn_rmse": float(np.sqrt(np.mean((rn[rows] - y_test["Rn"][rows]) ** 2))),
            }
        )
    result = {
        "machine": started,
        "variant": args.variant,
        "log_inputs": list(VARIANTS[args.variant]),
        "training": TRAINING,
        "n_train": int(len(x)),
        "spent_holdouts": list(SPENT),
        "n_holdout": int(len(x_test)),
        "inducing_points": INDUCING,
        "hyperparameter_runs": args.hyperparameter_runs,
        "fit_cpu_s": fit_seconds,
        "holdout": {name: scores[name] for name in OUTPUTS},
        "Rn_by_angle": by_angle,
    }
    print({name: {k: round(v, 4) for k, v in scores[name].items()} for name in OUTPUTS}, by_angle)
    write_json(f"angle_scaling_{args.variant}.json", result)


if __name__ == "__main__":
    main()
