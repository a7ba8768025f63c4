"""Along which input do a model's residuals spread most? Out-of-fold residuals by quarter of each input.

A calibration banded along one input (``rockbounce train --calibrate-along INPUT``) widens the
intervals where the runs scatter most along that input only. This looks at every learnt output's
standardised out-of-fold residuals on its own training runs (``fitting.out_of_fold_residuals``, the
residuals the calibration takes its quantiles of) in equal-count quarters of each input and of each
quantity a calibration may be banded along (``calibration.BAND_QUANTITIES``: the normal speed): the width
of their central 95 % (97.5 % minus 2.5 % quantile) and their std, and for each input the ratio of
its widest quarter to its narrowest. Training runs only: no held-out campaign is read.

Run: ``.venv/bin/python benchmarks/residual_spread.py [--model embankment]``; writes
``benchmarks/results/residual_spread.json``.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import machine, write_json

from rockbounce.api.query import resolve_model
from rockbounce.surrogate.calibration import BAND_QUANTITIES, band_input_values
from rockbounce.surrogate.fitting import out_of_fold_residuals

OUTPUTS = ("Rn", "vt_out_ratio", "RTE", "spin_out_ratio", "omega_out")


def by_quarter(residuals: np.ndarray, values: np.ndarray) -> list[dict]:
    """The residuals' central-95 % width and std in each equal-count quarter of ``values``."""
    edges = np.quantile(values, [0.0, 0.25, 0.5, 0.75, 1.0])
    quarter = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, 3)
    result = []
    for q in range(4):
        inside = residuals[quarter == q]
        low, high = np.quantile(inside, [0.025, 0.975])
        result.append(
            {
                "range": [float(edges[q]), float(edges[q + 1])],
                "n": int(len(inside)),
                "width95": float(high - low),
                "std": float(np.std(inside)),
            }
        )
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="embankment", help="a model file or a shipped model's name")
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    outputs = {}
    for name in (name for name in OUTPUTS if name in model.learnt_outputs):
        rows, residuals = out_of_fold_residuals(model, name)
        quarters = {
            input_name: by_quarter(residuals, band_input_values(input_name, model.input_names, model.inputs[rows]))
            for input_name in model.input_names + BAND_QUANTITIES
        }
        ratios = {
            input_name: max(q["width95"] for q in entries) / min(q["width95"] for q in entries)
            for input_name, entries in quarters.items()
        }
        outputs[name] = {
            "n": int(len(rows)),
            "width95": float(np.subtract(*np.quantile(residuals, [0.975, 0.025]))),
            "by_quarter": quarters,
            "widest_over_narrowest": ratios,
            "most_spread_along": max(ratios, key=ratios.get),
        }
        print(name, outputs[name]["most_spread_along"], {k: round(v, 2) for k, v in ratios.items()})
    write_json(
        "residual_spread.json",
        {
            "machine": started,
            "model": args.model,
            "training_runs": int(len(model.inputs)),
            "calibrated_along": model.band_inputs,
            "outputs": outputs,
        },
    )


if __name__ == "__main__":
    main()
