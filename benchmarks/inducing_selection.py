"""Where a sparse GP's inducing impacts go: space-filling in the unit box, or in the metric of the GP's lengthscales.

The shipped embankment model's sparse GPs condition on inducing impacts chosen space-filling
(greedy maximin) in the [0, 1] box of all seven inputs, before the lengthscales are known. Rn's
fitted lengthscales differ by more than 20x between inputs (``validation_embankment.json``'s model:
the facing's friction and the spin barely move it), so most of that spread goes along inputs Rn
does not resolve. The variant here fits once as shipped, then picks the same number of inducing
impacts space-filling in the metric x / lengthscale and fits again from them; a third variant
doubles the inducing impacts in the unit box (what the single query's cost buys instead).

Rn alone, on the embankment training campaign's own split (its last ``--test`` ok runs of the
first design batch, in run order, are scored; the ones before them train); no held-out campaign
is read. Scores with the GP's own Gaussian intervals (the calibration is a later, separate step).

Run: ``.venv/bin/python benchmarks/inducing_selection.py``; writes
``benchmarks/results/inducing_selection.json``.
"""

from __future__ import annotations

import time

import numpy as np
import xarray as xr
from common import DATA, machine, write_json
from rn_parametrisation import angle_quarters, split_parser

from rockbounce.sampler.subset import space_filling_subset
from rockbounce.space import EMBANKMENT_DOMAIN
from rockbounce.surrogate import fit
from rockbounce.surrogate.fitting import training_targets
from rockbounce.surrogate.gp import train
from rockbounce.surrogate.process import replicate_groups
from rockbounce.surrogate.validation import COVERAGE_LEVELS, metrics

INPUT_NAMES = tuple(EMBANKMENT_DOMAIN)


def first_batch_split(path: str, test: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(X_train, Rn_train, X_test, Rn_test): the ok runs of the campaign's first design batch, the last
    ``test`` of them scored."""
    with xr.open_dataset(path) as campaign:
        ok = (campaign["status"].values == "ok") & (campaign["design_index"].values == 0)
        x = np.stack([campaign[name].values[ok] for name in INPUT_NAMES], axis=1)
        rn = campaign["Rn"].values[ok]
    return x[:-test], rn[:-test], x[-test:], rn[-test:]


def metric_inducing(model, name: str, count: int) -> np.ndarray:
    """``count`` distinct training inputs of output ``name`` in [0, 1], space-filling in the metric
    of its GP's lengthscales (x / lengthscale, shifted so the box's centre stays the first pick's)."""
    process = model.processes[name]
    x01 = model.scale_inputs(model.inputs[model.trained[name]])
    distinct = x01[replicate_groups(x01)[0]]
    lengthscales = process.hyperparameters.lengthscales
    metric = (distinct - 0.5) * (lengthscales.min() / lengthscales) + 0.5
    return distinct[space_filling_subset(metric, count)]


def refit_through(model, name: str, inducing: np.ndarray, restarts: int, seed: int):
    """``model`` with output ``name``'s sparse GP fitted again through ``inducing`` (its transform kept)."""
    rows, _, z, gradient = training_targets(model, name)
    process, report = train(
        model.scale_inputs(model.inputs[rows]),
        z,
        model.kernel,
        restarts,
        np.random.default_rng(seed),
        noise_gradient=gradient,
        inducing=inducing,
    )
    return model.replaced(processes={**model.processes, name: process}, reports={**model.reports, name: report})


def scores(model, x: np.ndarray, rn: np.ndarray) -> dict:
    """Rn's held-out metrics with the model's own intervals, and its RMSE per quarter of the angle."""
    mean, std = model.predict(x, ("Rn",))["Rn"]
    intervals = model.predict_intervals(x, COVERAGE_LEVELS, ("Rn",))["Rn"]
    result = metrics(rn, mean, std, intervals)
    edges, quarter = angle_quarters(x[:, INPUT_NAMES.index("angle")])
    result["rmse_by_angle_quarter"] = [
        {
            "range": edges[q],
            "n": int(np.sum(quarter == q)),
            "rmse": float(np.sqrt(np.mean((rn - mean)[quarter == q] ** 2))),
        }
        for q in range(4)
    ]
    result["lengthscales"] = model.processes["Rn"].hyperparameters.lengthscales.tolist()
    return result


def main() -> None:
    parser = split_parser(__doc__.splitlines()[0])
    parser.set_defaults(campaign=str(DATA / "embankment_train_2.nc"))
    args = parser.parse_args()
    started = machine()
    x_train, rn_train, x_test, rn_test = first_batch_split(args.campaign, args.test)
    variants = {}

    def fitted(label: str, build):
        start = time.process_time()
        model = build()
        variants[label] = {"fit_cpu_s": time.process_time() - start, **scores(model, x_test, rn_test)}
        print(label, {key: value for key, value in variants[label].items() if not isinstance(value, list)})
        return model

    box = fitted(
        f"unit box, M = {args.inducing}",
        lambda: fit(
            x_train, {"Rn": rn_train}, restarts=args.restarts, inducing_points=args.inducing, input_names=INPUT_NAMES
        ),
    )
    fitted(
        f"lengthscales' metric, M = {args.inducing} (refit after the unit box's fit)",
        lambda: refit_through(box, "Rn", metric_inducing(box, "Rn", args.inducing), args.restarts, seed=0),
    )
    fitted(
        f"unit box, M = {2 * args.inducing}",
        lambda: fit(
            x_train,
            {"Rn": rn_train},
            restarts=args.restarts,
            inducing_points=2 * args.inducing,
            input_names=INPUT_NAMES,
        ),
    )
    write_json(
        "inducing_selection.json",
        {
            "machine": started,
            "settings": {**vars(args), "n_train": len(x_train), "n_test": len(x_test), "output": "Rn"},
            "input_names": list(INPUT_NAMES),
            "variants": variants,
        },
    )


if __name__ == "__main__":
    main()
