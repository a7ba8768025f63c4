"""Query speed on one core: rockbounce.predict against scikit-learn's GPR and a 1-NN lookup.

Single-call latency in a Python loop (the best of three loops of 2000 calls) and
batched throughput for 1, 1e3, 1e5, 1e6 queries (mean predictions, and mean + std;
the best of 3-5 calls), for the shipped surrogate, for scikit-learn's
GaussianProcessRegressor.predict with the same kernel, the same hyperparameters and
the same training data, and for a scipy cKDTree 1-NN lookup, the methods taking
turns so that a slow spell of the shared machine does not fall on one of them;
the ratio to one YADE impact at the default fidelity (the mean wall time of the
shipped campaign's ok runs); and the query cost against the number of training runs
(every query sums over all of them: the price of a larger campaign).

Run (one core): ``taskset -c 0 .venv/bin/python benchmarks/query_speed.py``
Writes ``benchmarks/results/query_speed.json``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from common import DATA, best_of, domain_queries, learning_curve_sizes, machine, wall_times_and_batch_ends, write_json
from scipy.spatial import cKDTree

import rockbounce
from rockbounce.api.query import resolve_model
from rockbounce.surrogate import fit

SIZES = (1, 1_000, 100_000, 1_000_000)
TRAINING_CAMPAIGN = DATA / "campaign_train.nc"
OUTPUT = "Rn"


def sklearn_model(model):
    """scikit-learn GPR with our kernel and hyperparameters, fitted on our transformed targets."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern

    process = model.processes[OUTPUT]
    hyper = process.hyperparameters
    kernel = ConstantKernel(hyper.amplitude**2, "fixed") * Matern(hyper.lengthscales, "fixed", nu=2.5)
    gpr = GaussianProcessRegressor(kernel, alpha=hyper.noise**2 + process.jitter, optimizer=None)
    gpr.fit(process.x, process.z)
    return gpr


def per_call_us(call, calls: int = 2000) -> float:
    """Mean wall time [us] of ``call(i)`` for i = 0 .. calls - 1 in a Python loop."""
    start = time.perf_counter()
    for i in range(calls):
        call(i)
    return 1e6 * (time.perf_counter() - start) / calls


def by_training_size(model, x, one, impact) -> list[dict]:
    """Query cost against the number of training impacts, at the learning curve's sizes
    (``surrogate_fit.py``): the shipped model's first n runs refitted (one optimiser start;
    the cost depends on n, not on the hyperparameters), the shipped model itself at its number
    of distinct impacts (its replicates cost a query nothing)."""
    rows = []
    names = ("Rn", "vt_out_ratio", "omega_out", "RTE")
    _, batch_ends = wall_times_and_batch_ends(TRAINING_CAMPAIGN)
    distinct = len(model.processes[OUTPUT].x)
    for n in learning_curve_sizes(batch_ends, distinct):
        refit = (
            model
            if n == distinct
            else fit(model.inputs[:n], {k: model.training_outputs[k][:n] for k in names}, restarts=1, seed=0)
        )

        rows.append(
            {
                "n_train": n,
                "predict_mean_Rn_per_second": len(x) / best_of(lambda: refit.predict_mean(x, names=[OUTPUT]), 3),
                "rebound_single_us": min(
                    per_call_us(lambda _: rockbounce.rebound(*impact, one[0], model=refit)) for _ in range(3)
                ),
                "predict_Rn_Rt_RTE_single_us": min(
                    per_call_us(lambda _: rockbounce.predict(*one, model=refit, outputs=("Rn", "Rt", "RTE")))
                    for _ in range(3)
                ),
            }
        )
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    model = resolve_model(None)
    x_all = domain_queries(max(SIZES))
    results = {
        "machine": machine(),
        "model_training_runs": int(len(model.inputs)),
        "model_distinct_impacts": int(len(model.processes[OUTPUT].x)),
    }

    single = x_all[:2000]
    normal = np.array([0.0, 1.0, 0.0])
    rng = np.random.default_rng(0)
    angles = np.radians(single[:, 2])
    v_in = single[:, 1:2] * np.stack([np.cos(angles), -np.sin(angles), np.zeros_like(angles)], axis=1)
    spin = np.stack([np.zeros_like(angles), np.zeros_like(angles), -single[:, 3]], axis=1)
    calls = {
        "rockbounce.predict (all outputs, with std)": lambda i: rockbounce.predict(*single[i], model=model),
        "rockbounce.predict (Rn, Rt, RTE with std)": lambda i: rockbounce.predict(
            *single[i], model=model, outputs=("Rn", "Rt", "RTE")
        ),
        "rockbounce.predict (all outputs, with std, consistent=False)": lambda i: rockbounce.predict(
            *single[i], model=model, consistent=False
        ),
        "rockbounce.predict (Rn, Rt, RTE with std, consistent=False)": lambda i: rockbounce.predict(
            *single[i], model=model, outputs=("Rn", "Rt", "RTE"), consistent=False
        ),
        "rockbounce.rebound (mean)": lambda i: rockbounce.rebound(v_in[i], spin[i], normal, single[i, 0], model=model),
        "rockbounce.rebound (mean, default model=None)": lambda i: rockbounce.rebound(
            v_in[i], spin[i], normal, single[i, 0]
        ),
        "rockbounce.rebound (seeded draw, rng=...)": lambda i: rockbounce.rebound(
            v_in[i], spin[i], normal, single[i, 0], model=model, rng=rng
        ),
        "Surrogate.predict_mean (Rn)": lambda i: model.predict_mean(single[i], names=[OUTPUT]),
    }
    results["single_call_us"] = dict.fromkeys(calls, math.inf)
    for _ in range(3):  # round robin, as for the batches below
        for name, call in calls.items():
            results["single_call_us"][name] = min(results["single_call_us"][name], per_call_us(call, len(single)))
    print(results["single_call_us"], flush=True)

    batched = {
        "rockbounce.predict (mean + std, all outputs)": {},
        "rockbounce.predict (mean + std, all outputs, consistent=False)": {},
        "Surrogate.predict_mean (Rn)": {},
        "sklearn GPR predict (Rn, mean)": {},
        "cKDTree 1-NN (Rn)": {},
    }
    gpr = sklearn_model(model)
    tree = cKDTree(model.processes[OUTPUT].x)  # the distinct impacts, on the GP's [0, 1] scale
    for n in SIZES:
        x = x_all[:n]
        repeats = 5 if n <= 1000 else 3
        x01 = model.scale_inputs(x)
        methods = {
            "rockbounce.predict (mean + std, all outputs)": (
                lambda: rockbounce.predict(x[:, 0], x[:, 1], x[:, 2], x[:, 3], model=model)
            )
            if n <= 100_000
            else None,
            "rockbounce.predict (mean + std, all outputs, consistent=False)": (
                lambda: rockbounce.predict(x[:, 0], x[:, 1], x[:, 2], x[:, 3], model=model, consistent=False)
            )
            if n <= 100_000
            else None,
            "Surrogate.predict_mean (Rn)": lambda: model.predict_mean(x, names=[OUTPUT]),
            "sklearn GPR predict (Rn, mean)": lambda: gpr.predict(x01),
            "cKDTree 1-NN (Rn)": lambda: tree.query(x01, k=1),
        }
        timings = dict.fromkeys(methods)
        for _ in range(repeats):  # round robin: a slow spell of the shared machine hits every method
            for name, method in methods.items():
                if method is not None:
                    timings[name] = min(best_of(method, 1), timings[name] or math.inf)
        for name, seconds in timings.items():
            if seconds is not None:
                batched[name][str(n)] = {"seconds": seconds, "per_second": n / seconds}
        print(n, {k: (round(n / v) if v else None) for k, v in timings.items()}, flush=True)
    results["batched"] = batched
    results["by_training_size"] = by_training_size(model, x_all[:100_000], single[0], (v_in[0], spin[0], normal))
    ours = batched["Surrogate.predict_mean (Rn)"][str(max(SIZES))]["per_second"]
    peer = batched["sklearn GPR predict (Rn, mean)"][str(max(SIZES))]["per_second"]
    results["speedup_vs_sklearn_1e6"] = ours / peer
    walls = model.provenance.get("mean_wall_time_ok_s")
    if walls:
        results["yade_impact_s"] = walls
        results["predictions_per_yade_impact"] = walls * ours
    write_json("query_speed.json", results)


if __name__ == "__main__":
    main()
