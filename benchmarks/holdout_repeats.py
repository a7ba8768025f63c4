"""The held-out impacts run again: how much of the surrogate's held-out error is the simulator's.

A single DEM impact on the PFacet membrane is one draw: the same impact with its
angle shifted by 1e-6 degrees gives another Rn (``simulator_scatter.py``), and so
does the same impact landing elsewhere in a membrane cell (R / 5.2 wide: where it
lands is a discretisation choice, not an input). Every held-out impact of the
shipped campaign is run ``--repeats`` more times, perturbed one of two ways
(``--perturb``), into resumable campaign stores:

* ``angle``: the angle shifted by k x 1e-6 degrees (away from the domain's bound);
  the grid stays where it was, so this samples the contact sequence's chaos only;
* ``grid``: the membrane grid shifted by a fraction of a cell along t and across it
  (``grid_shift_t``, ``grid_shift_b``; repeat k takes the k-th point of a seeded
  2-D Latin hypercube in [0, 1)^2, one store per shift); this samples where in a
  cell the block lands, and the chaos with it.

From the original run and its repeats this script measures

* the simulator's scatter at each held-out point (std over the runs) and pooled
  (``pooled_std`` = sqrt(mean std^2)): the error floor it sets, since a predictor that
  knew the simulator's mean response exactly would still score RMSE = pooled_std
  against single runs (and ``rmse_floor_point_means`` against the means of the runs);
* the shipped surrogate and the two practice baselines (constant, 1-NN) scored
  against the single runs (as ``rockbounce validate``) and against the mean of
  the runs at each point (the simulator's response with its scatter averaged
  out); the 95 % interval for a mean of m runs is mean +- 1.96 sqrt(var_f + var_noise / m);
* the same scatter and errors against the means, and the share of the repeats inside the model's
  own 95 % interval, by band of impact angle (``by_angle``) and of speed (``by_velocity``).

Run: ``.venv/bin/python benchmarks/holdout_repeats.py [--perturb angle|grid] [--model M] [--holdout
data/campaign_X.h5] [--run-only]`` (resumes interrupted stores: ``data/campaign_X_repeats.h5`` for
``angle``, ``data/campaign_X_grid_<k>.h5`` for ``grid``; X = holdout by default). Writes
``benchmarks/results/X_repeats.json`` (``angle``) or ``X_grid_repeats.json`` (``grid``) and a
PNG of the same name. Given the training campaign (``--holdout data/campaign_train.h5``) it
measures the scatter where the model learns; its scores there are then in-sample.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import DATA, GRID_SEED, RESULTS, create_grid_shifted_store, grid_shifts, machine, write_json

from rockbounce.api.query import resolve_model
from rockbounce.campaign import run_campaign
from rockbounce.dataset import Store
from rockbounce.space import domain_of
from rockbounce.surrogate import ConstantBaseline, NearestNeighbourBaseline, metrics
from rockbounce.surrogate.calibration import NORMAL_SPEED, band_input_values
from rockbounce.surrogate.fitting import calibrated
from rockbounce.surrogate.validation import COVERAGE_LEVELS, COVERAGE_Z

SHIFT = 1e-6  # degrees
OUTPUTS = ("Rn", "vt_out_ratio", "RTE")


def repeat_design(design: np.ndarray, parameters: tuple[str, ...], repeats: int) -> np.ndarray:
    """``repeats`` copies of every point (columns ``parameters``), copy k with its angle moved by
    k x SHIFT away from the domain's nearer bound."""
    angle = parameters.index("angle")
    low, high = domain_of(parameters)["angle"].low, domain_of(parameters)["angle"].high
    sign = np.where(design[:, angle] - low > high - design[:, angle], -1.0, 1.0)
    copies = []
    for k in range(1, repeats + 1):
        copy = design.copy()
        copy[:, angle] += sign * k * SHIFT
        copies.append(copy)
    return np.concatenate(copies)


def run_repeats(holdout_path: Path, perturb: str, repeats: int, workers: int) -> list[Path]:
    """Create (or resume) the stores of the repeats, run what is pending, return their paths."""
    holdout = Store.open(holdout_path)
    if perturb == "angle":
        path = DATA / f"{holdout_path.stem}_repeats.h5"
        if not path.exists():
            Store.create(
                path,
                repeat_design(holdout.design, holdout.parameters, repeats),
                settings=holdout.settings,
                seed=None,
                parameters=holdout.parameters,
            )
        paths = [path]
    else:
        paths = []
        for k, shift in enumerate(grid_shifts(repeats), start=1):
            path = DATA / f"{holdout_path.stem}_grid_{k}.h5"
            if not path.exists():
                create_grid_shifted_store(path, holdout.design, holdout.settings, shift, holdout.parameters)
            paths.append(path)
    for path in paths:
        run_campaign(path, workers=workers)
    return paths


def runs_per_point(holdout_path: Path, store_paths: list[Path]) -> tuple[np.ndarray, dict]:
    """Held-out inputs (N, d) (columns: the campaign's parameters) and, per output, (N, 1 + repeats) values: column 0 the shipped
    held-out run, then the repeats (a store of k x N runs holds k repeats, repeat-major);
    NaN where a run is not ok. N is at most the smallest store's size: runs added to the
    campaign after its repeats were made have none."""
    holdout = Store.open(holdout_path)
    original = holdout.dataset()
    stores = [Store.open(path).dataset() for path in store_paths]
    n = min([original.sizes["run"]] + [ds.sizes["run"] for ds in stores])
    original = original.isel(run=slice(0, n))
    for path, ds in zip(store_paths, stores):
        if ds.sizes["run"] % n:
            raise ValueError(f"{path} has {ds.sizes['run']} runs, not a multiple of the {n} held-out runs")
    X = np.column_stack([original[name].values for name in holdout.parameters])
    values = {}
    for name in OUTPUTS:
        columns = [
            np.where(ds["status"].values.astype(str) == "ok", ds[name].values, np.nan) for ds in [original] + stores
        ]
        values[name] = np.column_stack([columns[0]] + [c.reshape(-1, n).T for c in columns[1:]])
    return X, values


def interval_for_means(model, X: np.ndarray, name: str, runs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """95 % interval of the mean of ``runs`` (per point) new runs: latent variance
    var_f + var_noise / runs (the model's std is that of one run: var_f + var_noise)."""
    transform = model.transforms[name]
    u_mean, u_std = model.predict_latent(X, [name])[name]
    gradient = transform.noise_gradient(transform.from_unbounded(u_mean))
    noise_variance = model.processes[name].hyperparameters.noise_variance(gradient)
    z_std = np.sqrt(np.maximum((u_std / transform.scale) ** 2 - noise_variance, 0.0) + noise_variance / runs)
    return tuple(transform.from_unbounded(u_mean + k * COVERAGE_Z * transform.scale * z_std) for k in (-1, 1))


def analyse(model, X: np.ndarray, values: dict, own_bands: dict[str, str] | None = None) -> dict:
    """The model and the two baselines, fitted on the model's own training runs, against the runs
    ``values`` (name -> (points, runs)) at ``X`` (columns: the model's inputs); ``own_bands``
    ({output: input}): also the model calibrated anew (its training runs alone) with these outputs
    banded along these inputs, the others as the model's bands ("surrogate_own_bands")."""
    X_train, Y_train = model.inputs, model.training_outputs
    predictors = {
        "surrogate": model,
        "constant": ConstantBaseline(X_train, Y_train),
        "nearest": NearestNeighbourBaseline(X_train, Y_train, input_names=model.input_names),
    }
    if model.residual_quantiles:  # the same GPs with Gaussian intervals, for their coverage of the new runs
        predictors["surrogate_gaussian_intervals"] = model.with_residual_quantiles({})
    if model.residual_bands is not None:  # and calibrated without bands (the same folds), for the bands' worth
        predictors["surrogate_unbanded_calibration"] = calibrated(model.with_residual_quantiles({}))
    if own_bands:
        along = model.band_inputs | own_bands
        predictors["surrogate_own_bands"] = calibrated(model, along=along)
    predictions = {key: predictor.predict(X) for key, predictor in predictors.items()}
    intervals = {
        key: predictor.predict_intervals(X, COVERAGE_LEVELS, names=OUTPUTS)
        for key, predictor in predictors.items()
        if hasattr(predictor, "predict_intervals")
    }
    result = {
        "scatter": {},
        "first_run": {},
        "single_runs": {},
        "repeat_runs": {},
        "point_means": {},
        "coverage95_of_means": {},
    }
    for name in OUTPUTS:
        runs = values[name]
        ok = np.isfinite(runs)
        count = ok.sum(axis=1)
        means = np.where(count >= 2, np.nanmean(runs, axis=1), np.nan)
        std = np.where(count >= 2, np.nanstd(runs, axis=1, ddof=1), np.nan)
        variance = np.nanmean(std**2)
        result["scatter"][name] = {
            "pooled_std": float(np.sqrt(variance)),
            "median_std": float(np.nanmedian(std)),
            "max_std": float(np.nanmax(std)),
            "rmse_floor_point_means": float(np.sqrt(np.nanmean(std**2 / np.maximum(count, 1)))),
            "q2_ceiling_single_runs": float(1.0 - variance / np.nanvar(runs)),
            "per_point_std": std.tolist(),
            "per_point_runs": count.tolist(),
        }
        for key, predicted in predictions.items():
            mean, sd = predicted[name]
            bounds = intervals.get(key, {}).get(name)

            def scores(columns, bounds=bounds, mean=mean, sd=sd):
                """Metrics against the runs in ``columns`` of each point, with the model's own intervals."""
                shape = runs[:, columns].shape
                spread = {
                    level: tuple(np.broadcast_to(bound[:, None], shape) for bound in pair)
                    for level, pair in (bounds or {}).items()
                }
                return metrics(
                    runs[:, columns],
                    np.broadcast_to(mean[:, None], shape),
                    np.broadcast_to(sd[:, None], shape),
                    intervals=spread or None,
                )

            result["first_run"].setdefault(key, {})[name] = scores(slice(0, 1))
            result["single_runs"].setdefault(key, {})[name] = scores(slice(None))
            # the repeats alone: runs nothing had read when the model was committed
            result["repeat_runs"].setdefault(key, {})[name] = scores(slice(1, None))
            result["point_means"].setdefault(key, {})[name] = metrics(means, mean, np.full_like(mean, np.nan))
        low, high = interval_for_means(model, X, name, np.maximum(count, 1))
        inside = (means >= low) & (means <= high)
        result["coverage95_of_means"][name] = float(np.mean(inside[np.isfinite(means)]))
        result["point_means"]["surrogate"][name]["abs_error"] = np.abs(
            means - predictions["surrogate"][name][0]
        ).tolist()
    for target in ("first_run", "single_runs", "repeat_runs", "point_means"):
        result[target]["rmse_ratio_nearest_to_surrogate"] = {
            name: result[target]["nearest"][name]["rmse"] / result[target]["surrogate"][name]["rmse"]
            for name in OUTPUTS
        }
    for key, parameter in (("by_angle", "angle"), ("by_velocity", "velocity"), ("by_normal_speed", NORMAL_SPEED)):
        result[key] = by_band(X, model.input_names, parameter, values, predictions, intervals)
    return result


def by_band(
    X: np.ndarray,
    names: tuple[str, ...],
    parameter: str,
    values: dict,
    predictions: dict,
    intervals: dict,
    bands: int = 4,
) -> list[dict]:
    """Per band of ``parameter`` (equal widths over the domain; equal counts for a band quantity such as
    the normal speed, which has no domain of its own): the simulator's pooled scatter,
    the RMSE of the surrogate and the 1-NN lookup against the means of the runs (where the model
    misses, told from where the simulator scatters), and the share of the repeats (runs nothing had
    read) inside each predictor's own 95 % interval (``intervals``: key -> its intervals; does the
    coverage hold across the inputs?)."""
    column = band_input_values(parameter, names, X)
    if parameter in names:
        edges = np.linspace(domain_of(names)[parameter].low, domain_of(names)[parameter].high, bands + 1)
    else:
        edges = np.quantile(column, np.linspace(0.0, 1.0, bands + 1))
    rows = []
    for low, high in zip(edges[:-1], edges[1:]):
        inside = (column >= low) & ((column < high) if high < edges[-1] else (column <= high))
        row = {"range": [float(low), float(high)], "n": int(inside.sum())}
        for name in OUTPUTS:
            runs = values[name][inside]
            count = np.isfinite(runs).sum(axis=1)
            means = np.where(count >= 2, np.nanmean(runs, axis=1), np.nan)
            std = np.where(count >= 2, np.nanstd(runs, axis=1, ddof=1), np.nan)
            repeats = runs[:, 1:]
            finite = np.isfinite(repeats)
            row[name] = {
                "pooled_std": float(np.sqrt(np.nanmean(std**2))),
                **{
                    f"{key}_rmse_vs_means": float(np.sqrt(np.nanmean((predictions[key][name][0][inside] - means) ** 2)))
                    for key in ("surrogate", "nearest")
                },
                "repeat_runs": int(finite.sum()),
            }
            for key, bounds in intervals.items():
                low95, high95 = (bound[inside][:, None] for bound in bounds[name][0.95])
                covered = (repeats >= low95) & (repeats <= high95)
                row[name][f"{key}_coverage95_repeat_runs"] = float(covered[finite].mean()) if finite.any() else None
        rows.append(row)
    return rows


def plot(X: np.ndarray, names: tuple[str, ...], result: dict, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    angle = X[:, names.index("angle")]
    fig, axes = plt.subplots(1, len(OUTPUTS), figsize=(13, 4), sharex=True)
    for ax, name in zip(axes, OUTPUTS):
        ax.plot(angle, result["scatter"][name]["per_point_std"], "o", label="simulator scatter (std of the runs)")
        ax.plot(
            angle, result["point_means"]["surrogate"][name]["abs_error"], "x", label="|surrogate - mean of the runs|"
        )
        ax.set_xlabel("impact angle [deg]")
        ax.set_title(name)
    axes[0].set_ylabel("per held-out impact")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Held-out impacts run again ({title}): scatter and surrogate error")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--holdout", type=Path, default=DATA / "campaign_holdout.h5")
    parser.add_argument("--perturb", choices=("angle", "grid"), default="angle")
    parser.add_argument("--repeats", type=int, default=4, help="extra runs per held-out impact")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--model", help="a model file or a shipped model's name (default: the default model)")
    parser.add_argument(
        "--stores",
        type=int,
        nargs="+",
        metavar="K",
        help="read only these repeats' stores (1 .. --repeats; default all): e.g. the ones run after a model",
    )
    parser.add_argument("--output", help="result file stem under benchmarks/results (default from the held-out's name)")
    parser.add_argument(
        "--band-along",
        metavar="OUTPUT=INPUT[,...]",
        help="also score the model calibrated anew with these outputs banded along these inputs (its "
        "training runs alone), the others as the model's (e.g. Rn=angle)",
    )
    parser.add_argument(
        "--run-only",
        action="store_true",
        help="create and run the repeats' stores, read nothing: runs kept unread for a model fitted later",
    )
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    parameters = Store.open(args.holdout).parameters
    if parameters != model.input_names:
        raise SystemExit(f"{args.holdout} has the inputs {parameters}, the model {model.input_names}")
    paths = run_repeats(args.holdout, args.perturb, args.repeats, args.workers)
    if args.run_only:
        print("ran", [path.name for path in paths])
        return
    if args.stores:
        if not set(args.stores) <= set(range(1, len(paths) + 1)):
            raise SystemExit(f"--stores: allowed among 1 .. {len(paths)}, got {args.stores}")
        paths = [paths[k - 1] for k in args.stores]
    own_bands = dict(item.split("=", 1) for item in args.band_along.split(",")) if args.band_along else None
    if own_bands and model.residual_bands is None:
        raise SystemExit("--band-along: the model's calibration is not banded")
    X, values = runs_per_point(args.holdout, paths)
    result = analyse(model, X, values, own_bands)
    summary = {
        name: {
            "scatter": round(result["scatter"][name]["pooled_std"], 4),
            "rmse_vs_means": round(result["point_means"]["surrogate"][name]["rmse"], 4),
            "1nn_ratio_vs_means": round(result["point_means"]["rmse_ratio_nearest_to_surrogate"][name], 2),
        }
        for name in OUTPUTS
    }
    print(summary)
    for key in ("by_angle", "by_velocity", "by_normal_speed"):
        for row in result[key]:
            print(key, row["range"], {name: {k: v and round(v, 4) for k, v in row[name].items()} for name in OUTPUTS})
    prefix = args.holdout.stem.removeprefix("campaign_")
    if args.perturb == "angle":
        name, title = f"{prefix}_repeats", f"angle + k x {SHIFT:g} deg"
        perturbation = {"angle_shift_deg": SHIFT}
    else:
        name, title = f"{prefix}_grid_repeats", "grid shifted within a cell"
        # each store's own shift, as recorded (a store made for more repeats keeps the shift it was made with)
        recorded = [Store.open(path).settings["fidelity_overrides"] for path in paths]
        shifts = [[overrides["grid_shift_t"], overrides["grid_shift_b"]] for overrides in recorded]
        perturbation = {"grid_shifts": shifts, "grid_seed": GRID_SEED}
    name = args.output or name
    write_json(
        f"{name}.json",
        {
            "machine": started,
            "model": args.model or "thesis",
            "model_provenance": model.provenance,
            "perturbation": args.perturb,
            **perturbation,
            "calibrated_along": model.band_inputs,
            "own_bands": own_bands,
            "repeats": len(paths),  # the repeats read
            "stores": [path.name for path in paths],
            "n_points": len(X),
            **result,
        },
    )
    plot(X, model.input_names, result, title, RESULTS / f"{name}.png")


if __name__ == "__main__":
    main()
