"""How many runs the auxiliary outputs need: single-call latency against their held-out accuracy.

``predict()`` of every output with std reads one packed covariance triangle per learnt output:
n (n + 1) / 2 float64 entries for n distinct training impacts (333 kB at 288, 453 kB at
336; seven of them are more than the 2 MiB L2 cache of a core here). ``omega_out``,
``force_max``, ``penetration_max`` and ``contact_duration`` (``AUXILIARY_OUTPUTS``: all but the
restitution coefficients) can train on a space-filling subset of N impacts
(``fit(auxiliary_runs=N)``). For each N this script fits the shipped model's training runs
(``cli.SHIPPED_TRAINING``) with the shipped settings (3 restarts, seed 0: the other outputs'
GPs are the same for every N) and measures, the models taking turns (best of three loops of
2000 calls, ``query_speed.per_call_us``), the single-call latency of ``rockbounce.predict`` of
every output with std, and the held-out scores of the auxiliary outputs on the held-out
campaigns ``rockbounce validate`` pools.

Run (one core): ``taskset -c 0 .venv/bin/python benchmarks/auxiliary_runs.py``
Writes ``benchmarks/results/auxiliary_runs.json`` and ``auxiliary_runs.png``.
"""

from __future__ import annotations

import math
import time

from common import DATA, RESULTS, domain_queries, machine, write_json
from query_speed import per_call_us

import rockbounce
from rockbounce.cli import SHIPPED_HOLDOUTS, SHIPPED_TRAINING
from rockbounce.surrogate import fit, holdout
from rockbounce.surrogate.artifact import AUXILIARY_OUTPUTS
from rockbounce.surrogate.training import merged_provenance, read_campaigns

SUBSET_SIZES = (48, 96, 144, 192, 240, 288, None)  # None: every impact
ROUNDS = 3


def main() -> None:
    x, y, provenances = read_campaigns([DATA.parent / path for path in SHIPPED_TRAINING])
    provenance = merged_provenance(provenances)
    x_holdout, y_holdout, _ = read_campaigns([DATA.parent / path for path in SHIPPED_HOLDOUTS])
    single = domain_queries(2000)
    models, rows = {}, []
    for size in SUBSET_SIZES:
        start = time.perf_counter()
        models[size] = fit(x, y, restarts=3, seed=0, auxiliary_runs=size, provenance=provenance)
        fit_seconds = time.perf_counter() - start
        scores = holdout(models[size], x_holdout, {name: y_holdout[name] for name in AUXILIARY_OUTPUTS})
        distinct = len(models[size].processes[AUXILIARY_OUTPUTS[0]].x)
        rows.append(
            {
                "auxiliary_runs": distinct,
                "all_runs": size is None,
                "fit_seconds": fit_seconds,
                "holdout": scores,
                "triangle_bytes": int(
                    sum(8 * n * (n + 1) // 2 for n in (len(p.x) for p in models[size].processes.values()))
                ),
            }
        )
        print(rows[-1], flush=True)
    latency = dict.fromkeys(SUBSET_SIZES, math.inf)
    for _ in range(ROUNDS):  # round robin: a slow spell of the shared machine hits every model
        for size, model in models.items():
            latency[size] = min(
                latency[size], per_call_us(lambda i: rockbounce.predict(*single[i], model=model), len(single))
            )
    for row, size in zip(rows, SUBSET_SIZES):
        row["predict_all_outputs_single_us"] = latency[size]
        print(row["auxiliary_runs"], "runs:", round(latency[size], 1), "us", flush=True)
    write_json(
        "auxiliary_runs.json",
        {
            "machine": machine(),
            "training_runs": int(len(x)),
            "distinct_impacts": int(len(models[None].processes["Rn"].x)),
            "n_holdout": int(len(x_holdout)),
            "auxiliary_outputs": list(AUXILIARY_OUTPUTS),
            "rows": rows,
        },
    )
    chart(rows)


def chart(rows) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6.4, 4.2))
    latency = [row["predict_all_outputs_single_us"] for row in rows]
    for name, marker in zip(AUXILIARY_OUTPUTS, "osd"):
        axis.plot(latency, [row["holdout"][name]["q2"] for row in rows], marker=marker, label=name)
    for row, x in zip(rows, latency):
        axis.annotate(
            str(row["auxiliary_runs"]),
            (x, row["holdout"][AUXILIARY_OUTPUTS[-1]]["q2"]),
            textcoords="offset points",
            xytext=(0, -12),
            ha="center",
            fontsize=8,
        )
    axis.axvline(100.0, color="grey", linestyle=":", label="100 µs target")
    axis.set_xlabel("rockbounce.predict, every output with std, one call [µs]")
    axis.set_ylabel("held-out Q²")
    axis.set_title(
        f"auxiliary outputs trained on N of the {rows[-1]['auxiliary_runs']} impacts (N under the points)", fontsize=9
    )
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(RESULTS / "auxiliary_runs.png", dpi=120)


if __name__ == "__main__":
    main()
