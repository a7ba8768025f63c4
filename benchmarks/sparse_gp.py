"""Sparse against exact GP as the campaign grows: accuracy, intervals, fit time, query cost.

* **Accuracy** on the embankment domain's training campaign (``--campaign``): the first n ok runs
  are the training set, for n in ``--sizes``, and the test set is the last ``--test`` ok runs in run
  order or, with ``--test-campaign``, the ok runs of another campaign (a held-out campaign already
  spent: never the shipped model's untouched one); exact GPs up to ``--exact-max`` runs, sparse GPs
  (``fit(inducing_points=M)``) for each M of ``--inducing`` below n, their hyperparameters maximising
  the evidence bound on all n runs, and with each H of ``--hyperparameter-runs`` up to n (n: the exact GP's own) the same
  sparse GPs with the exact GP's hyperparameters on H space-filling runs
  (``fit(hyperparameter_runs=H)``).  Scores
  (``validation.metrics``) of Rn, vt_out_ratio and RTE: RMSE, Q2 and the coverage of the model's own
  68/95/99 % intervals.
* **Fit time** of the same fits (wall, ``--restarts`` starts per output), and of sparse GPs on a
  synthetic 7-D campaign (analytic outputs over the embankment domain) at ``--synthetic-sizes``,
  so that sizes beyond the real campaign are timed too; fit time depends on n and M, not on the
  values.
* **Query cost** of each fitted model: one ``rockbounce.predict`` of Rn, Rt and RTE (with std,
  means only, with std and the 95 % interval) and one ``rockbounce.rebound`` (microseconds), and batched rates (impacts per second): predict's
  means (``std=False``; ``consistent=False`` and ``True``) and rebound on 10^5 impacts, predict
  with std on 10^4.

Run: ``.venv/bin/python benchmarks/sparse_gp.py`` (a shared machine: the load average is recorded).
Writes ``benchmarks/results/sparse_gp.json`` and ``sparse_gp.png`` (``--output NAME``: ``NAME.json``, ``NAME.png``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import DATA, RESULTS, best_of, machine, write_json

import rockbounce
from rockbounce.space import EMBANKMENT_DOMAIN, domain_of
from rockbounce.surrogate import fit
from rockbounce.surrogate.training import read_campaign
from rockbounce.surrogate.validation import COVERAGE_LEVELS, metrics

SCORED = ("Rn", "vt_out_ratio", "RTE")
# the outputs a consistent Rn, Rt, RTE query needs: the state's components and RTE, the spin
# learnt relative to rolling as the shipped model does (omega_out's sparse GP collapses to its mean)
SPIN = "spin_out_ratio"
TRAINED = ("Rn", "vt_out_ratio", SPIN, "RTE")
QUERY_OUTPUTS = ("Rn", "Rt", "RTE")


def parse_arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", default=str(DATA / "embankment_train.h5"))
    parser.add_argument("--test", type=int, default=300, help="the last ok runs, in run order, scored")
    parser.add_argument("--test-campaign", help="a spent held-out campaign scored instead of the last --test runs")
    parser.add_argument("--sizes", type=int, nargs="+", default=[250, 500, 1000, 2000])
    parser.add_argument("--exact-max", type=int, default=1000, help="largest training set of an exact GP")
    parser.add_argument("--inducing", type=int, nargs="+", default=[100, 200, 400])
    parser.add_argument(
        "--hyperparameter-runs",
        type=int,
        nargs="*",
        default=[],
        help="each sparse GP again with the hyperparameters of the exact GP on this many space-filling runs",
    )
    parser.add_argument(
        "--synthetic-sizes", type=int, nargs="*", default=[500, 1000, 2000, 4000], help="none: no synthetic fits"
    )
    parser.add_argument("--synthetic-inducing", type=int, default=200)
    parser.add_argument("--restarts", type=int, default=1)
    parser.add_argument("--output", default="sparse_gp", help="the results' name: NAME.json and NAME.png")
    return parser.parse_args()


def query_cost(model, input_names) -> dict:
    """Single-call latency [us] (best of 3 loops of 200 calls) and batched rates [1/s] of
    ``rockbounce.predict`` and ``rockbounce.rebound`` on ``model``, in this process' CPU time
    (``time.process_time``: a shared machine's other work slows it less than the wall clock)."""
    domain = domain_of(input_names)
    rng = np.random.default_rng(0)
    n = 100_000
    queries = {name: domain[name].low + (domain[name].high - domain[name].low) * rng.random(n) for name in domain}
    omega = queries["spin_ratio"] * queries["velocity"] / queries["radius"]
    properties = {
        name: queries[name] for name in input_names if name not in ("radius", "velocity", "angle", "spin_ratio")
    }
    one = {name: float(values[0]) for name, values in properties.items()}
    angle = np.radians(queries["angle"])
    v_in = queries["velocity"][:, None] * np.column_stack([np.cos(angle), np.zeros(n), -np.sin(angle)])
    spin = np.column_stack([np.zeros(n), omega, np.zeros(n)])
    up = np.array([0.0, 0.0, 1.0])
    calls = {
        "predict every output with std": lambda: rockbounce.predict(1.0, 12.0, 45.0, 5.0, model=model, **one),
        "predict Rn Rt RTE with std": lambda: rockbounce.predict(
            1.0, 12.0, 45.0, 5.0, model=model, outputs=QUERY_OUTPUTS, **one
        ),
        "predict Rn Rt RTE means": lambda: rockbounce.predict(
            1.0, 12.0, 45.0, 5.0, model=model, outputs=QUERY_OUTPUTS, std=False, **one
        ),
        "predict Rn Rt RTE with std and 95 % interval": lambda: rockbounce.predict(
            1.0, 12.0, 45.0, 5.0, model=model, outputs=QUERY_OUTPUTS, interval=0.95, **one
        ),
        "rebound": lambda: rockbounce.rebound(v_in[0], spin[0], up, 1.0, model=model, **one),
    }
    single_us = {}
    for label, call in calls.items():
        call()
        single_us[label] = best_of(lambda: [call() for _ in range(200)], timer=time.process_time) / 200 * 1e6

    def batched_predict(count, with_std, consistent):
        return lambda: rockbounce.predict(
            queries["radius"][:count],
            queries["velocity"][:count],
            queries["angle"][:count],
            omega[:count],
            model=model,
            outputs=QUERY_OUTPUTS,
            std=with_std,
            consistent=consistent,
            **{name: values[:count] for name, values in properties.items()},
        )

    batches = {
        "predict means, consistent=False": (n, batched_predict(n, False, False)),
        "predict means, consistent": (n, batched_predict(n, False, True)),
        "predict with std": (10_000, batched_predict(10_000, True, True)),
        "rebound": (n, lambda: rockbounce.rebound(v_in, spin, up, queries["radius"], model=model, **properties)),
    }
    rates = {label: count / best_of(call, 2, time.process_time) for label, (count, call) in batches.items()}
    return {"timer": "process_time", "single_call_us": single_us, "batched_per_second": rates}


def fitted(x, y, restarts, inducing, input_names, hyperparameter_runs=None) -> tuple:
    start = time.perf_counter()
    model = fit(
        x,
        y,
        restarts=restarts,
        seed=0,
        inducing_points=inducing,
        hyperparameter_runs=hyperparameter_runs,
        input_names=input_names,
    )
    return model, time.perf_counter() - start


def sparse_variants(n: int, inducing: list[int], hyperparameter_runs: list[int]) -> list[tuple[int, int | None]]:
    """(M, H) of the sparse GPs fitted on n runs: each M below n with its evidence bound's
    hyperparameters (H None), then with those of the exact GP on each H up to n runs (H = n: the exact
    GP's own, so that the sparse GP differs from it by its inducing impacts alone)."""
    return [(m, h) for m in inducing if m < n for h in [None] + [h for h in hyperparameter_runs if h <= n]]


def label(inducing: int | None, hyperparameter_runs: int | None) -> str:
    if inducing is None:
        return "exact"
    return f"M={inducing}" + ("" if hyperparameter_runs is None else f", H={hyperparameter_runs}")


def scores(model, x, y) -> dict:
    prediction = model.predict(x, SCORED)
    intervals = model.predict_intervals(x, COVERAGE_LEVELS, SCORED)
    return {name: metrics(y[name], *prediction[name], intervals[name]) for name in SCORED}


def real_campaign(args) -> tuple[list[dict], int, int, tuple[str, ...]]:
    x, y, provenance = read_campaign(args.campaign, spin=SPIN)
    input_names = tuple(provenance["input_names"])
    if args.test_campaign:
        x_test, y_test, test_provenance = read_campaign(args.test_campaign, spin=SPIN)
        if tuple(test_provenance["input_names"]) != input_names:
            raise SystemExit(f"--test-campaign: its inputs {test_provenance['input_names']} are not {input_names}")
        training_runs = len(x)
    else:
        test = slice(len(x) - args.test, len(x))
        x_test, y_test = x[test], {name: y[name][test] for name in SCORED}
        training_runs = len(x) - args.test
    rows = []
    for n in [size for size in args.sizes if size <= training_runs]:
        y_train = {name: y[name][:n] for name in TRAINED}
        variants = ([(None, None)] if n <= args.exact_max else []) + sparse_variants(
            n, args.inducing, args.hyperparameter_runs
        )
        for inducing, hyperparameter_runs in variants:
            model, seconds = fitted(x[:n], y_train, args.restarts, inducing, input_names, hyperparameter_runs)
            row = {
                "n_train": n,
                "inducing_points": inducing,
                "hyperparameter_runs": hyperparameter_runs,
                "fit_seconds": seconds,
                "scores": scores(model, x_test, y_test),
                "query": query_cost(model, input_names),
            }
            rows.append(row)
            print(
                f"n={n:5d} {label(inducing, hyperparameter_runs):>13}: fit {seconds:6.1f} s, "
                + ", ".join(f"{name} RMSE {row['scores'][name]['rmse']:.4f}" for name in SCORED)
                + f", Rn 95% {row['scores']['Rn']['coverage95']:.3f}, "
                + f"one predict {row['query']['single_call_us']['predict Rn Rt RTE with std']:.0f} us",
                flush=True,
            )
    return rows, len(x), len(x_test), input_names


def synthetic_campaign(n: int, seed: int = 0) -> tuple[np.ndarray, dict, tuple[str, ...]]:
    """``n`` uniform impacts over the embankment domain with smooth analytic outputs in their ranges."""
    names = tuple(EMBANKMENT_DOMAIN)
    low = np.array([EMBANKMENT_DOMAIN[name].low for name in names])
    high = np.array([EMBANKMENT_DOMAIN[name].high for name in names])
    rng = np.random.default_rng(seed)
    x = low + (high - low) * rng.random((n, len(names)))
    u = (x - low) / (high - low)
    rn = 1.0 / (1.0 + np.exp(1.0 + u[:, 1] - 1.5 * u[:, 0] * u[:, 2] + 0.3 * u[:, 4]))
    vt = 0.7 * np.cos(np.radians(x[:, names.index("angle")])) * (1.0 - 0.3 * u[:, 4]) + 0.1 * u[:, 3]
    noise = 0.01 * rng.standard_normal((3, n))
    return (
        x,
        {
            "Rn": np.clip(rn + noise[0], 0.01, 0.99),
            "vt_out_ratio": vt + noise[1],
            SPIN: 0.5 * vt + 0.2 * u[:, 3] + noise[2],
            "RTE": np.clip((rn * np.sin(np.radians(x[:, 2]))) ** 2 + vt**2, 0.01, 0.99),
        },
        names,
    )


def synthetic_fit_times(args) -> list[dict]:
    rows = []
    for n in args.synthetic_sizes:
        x, y, names = synthetic_campaign(n)
        for inducing, hyperparameter_runs in sparse_variants(n, [args.synthetic_inducing], args.hyperparameter_runs):
            model, seconds = fitted(x, y, args.restarts, inducing, names, hyperparameter_runs)
            rows.append(
                {
                    "n_train": n,
                    "inducing_points": inducing,
                    "hyperparameter_runs": hyperparameter_runs,
                    "fit_seconds": seconds,
                    "query": query_cost(model, names),
                }
            )
            print(f"synthetic n={n:5d} {label(inducing, hyperparameter_runs)}: fit {seconds:6.1f} s", flush=True)
    return rows


def chart(payload: dict, name: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = payload["real_campaign"]
    labels = list(dict.fromkeys(label(row["inducing_points"], row.get("hyperparameter_runs")) for row in rows))
    figure, axes = plt.subplots(1, 3, figsize=(13, 4))
    for variant in labels:
        chosen = [row for row in rows if label(row["inducing_points"], row.get("hyperparameter_runs")) == variant]
        n = [row["n_train"] for row in chosen]
        axes[0].plot(n, [row["scores"]["RTE"]["rmse"] for row in chosen], "o-", label=variant)
        axes[1].plot(n, [row["fit_seconds"] for row in chosen], "o-", label=variant)
        axes[2].plot(
            n, [row["query"]["single_call_us"]["predict Rn Rt RTE with std"] for row in chosen], "o-", label=variant
        )
    synthetic = payload["synthetic_fit_time"]
    for variant in dict.fromkeys(label(row["inducing_points"], row.get("hyperparameter_runs")) for row in synthetic):
        chosen = [row for row in synthetic if label(row["inducing_points"], row.get("hyperparameter_runs")) == variant]
        axes[1].plot(
            [row["n_train"] for row in chosen],
            [row["fit_seconds"] for row in chosen],
            "--",
            label=f"{variant} (synthetic)",
        )
    for axis, title in zip(axes, ("RTE RMSE on the test runs", "fit time [s]", "one predict, Rn Rt RTE + std [us]")):
        axis.set_xlabel("training runs")
        axis.set_title(title)
        axis.set_xscale("log")
        axis.legend(fontsize=7)
    axes[1].set_yscale("log")
    figure.tight_layout()
    figure.savefig(RESULTS / f"{name}.png", dpi=110)


def main() -> None:
    args = parse_arguments()
    started = machine()
    rows, available, tested, input_names = real_campaign(args)
    payload = {
        "machine": started,
        "settings": {**vars(args), "scored_outputs": SCORED, "trained_outputs": TRAINED},
        "campaign_ok_runs": available,
        "test_runs": tested,
        "input_names": input_names,
        "real_campaign": rows,
        "synthetic_fit_time": synthetic_fit_times(args),
        "load_average_at_end": list(np.round(np.array(__import__("os").getloadavg()), 2)),
    }
    write_json(f"{args.output}.json", payload)
    chart(payload, args.output)


if __name__ == "__main__":
    main()
