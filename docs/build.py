"""Build the research pages of ``docs/`` and the README's generated blocks from ``benchmarks/results``.

Every number on these pages is read from a results file here, so none is typed twice: rerun a
benchmark, then ``make docs`` (``.venv/bin/python docs/build.py``).  ``--check`` builds in memory
and exits 1 if a committed page or README block differs (the test suite runs it).

Pages: ``validation.md`` (the shipped model's held-out accuracy, its intervals, the learning
curve), ``performance.md`` (queries, campaigns), ``fidelity.md`` (the levels, the ladder, thesis
Table 6, slow impacts), ``platrock.md`` (the embankment scenario), ``tried-and-dropped.md``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import re
import statistics
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
DOCS = ROOT / "docs"
README = ROOT / "README.md"
TARGETS = ("Rn", "RTE", "vt_out_ratio")
LABELS = {"Rn": "Rn", "RTE": "RTE", "vt_out_ratio": "vt_out/|v_in| (tangential)", "Rt": "Rt"}
LEVELS = (0.68, 0.95, 0.99)


def load(name: str) -> dict | None:
    path = RESULTS / name
    return json.loads(path.read_text()) if path.exists() else None


def number(value, digits: int = 3) -> str:
    """``value`` to ``digits`` significant figures ('–' for a missing one)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if value == 0:
        return "0"
    magnitude = math.floor(math.log10(abs(value)))
    decimals = max(0, digits - 1 - magnitude)
    return f"{value:.{decimals}f}"


def table(header: list[str], rows: list[list]) -> str:
    """A markdown table; a "|" inside a cell (|v_in|) is escaped, so it does not split the cell."""

    def line(cells) -> str:
        return "| " + " | ".join(str(cell).replace("|", "\\|") for cell in cells) + " |"

    return "\n".join([line(header), "|" + "---|" * len(header)] + [line(row) for row in rows])


def ran(result: dict) -> str:
    """Where and when a result was measured, as its machine record says."""
    machine = result.get("machine", {})
    load = machine.get("load_average_at_start") or [math.nan]
    yardstick = f", yardstick {number(machine['yardstick_s'])} s" if "yardstick_s" in machine else ""
    return f"{machine.get('date', '?')}, host {machine.get('host', '?')}, load {number(load[0], 2)} at the start{yardstick}"


def coverage_cells(scores: dict) -> str:
    return " / ".join(number(scores.get(f"coverage{round(100 * level)}")) for level in LEVELS)


# -- validation ------------------------------------------------------------------------------------


def accuracy_table(validation: dict) -> str:
    """The shipped model on the pooled held-out runs: the README's table and the page's first."""
    rows = []
    for name in TARGETS:
        scores = validation["holdout"][name]
        constant = validation["baselines"]["constant"][name]["rmse"]
        nearest = validation["baselines"]["nearest"][name]["rmse"]
        rows.append(
            [
                LABELS[name],
                number(scores["rmse"]),
                number(scores["q2"]),
                coverage_cells(scores),
                f"{constant / scores['rmse']:.1f}× / {nearest / scores['rmse']:.1f}×",
            ]
        )
    return table(
        [
            f"held-out, {validation['n_holdout']} runs pooled",
            "RMSE",
            "Q²",
            "coverage of its 68 / 95 / 99 % intervals",
            "RMSE of constant / 1-NN ÷ RMSE",
        ],
        rows,
    )


def consistency_section(
    consistency: dict | None,
    file_name: str = "consistency.json",
    heading: str = "## One physical rebound per query",
    domain: str = "the domain",
    closing: str = "These held-out runs chose the construction, so for it they are no longer untouched.",
) -> list[str]:
    """What ``predict`` returns: one physical state, against the GPs taken one by one (the results
    ``file_name`` of ``benchmarks/consistency.py`` on a model; ``domain``: where its grid lies)."""
    if not consistency:
        return []
    grid = consistency["grid"]
    scores = consistency["holdout"]["scores"]
    rows = [
        [
            method,
            f"{100 * grid[method]['energy_gain_fraction']:.2f} %",
            number(grid[method]["largest_energy_ratio"], 4),
            f"{100 * grid[method]['rte_mismatch_over_0.01_fraction']:.1f} %",
        ]
        + [
            f"{number(scores[method][name]['rmse'])} ({number(scores[method][name]['coverage95'])})"
            for name in ("Rn", "vt_out_ratio", "omega_out", "RTE")
        ]
        for method in grid
    ]
    any_method = next(iter(grid.values()))
    rte = {method: scores[method]["RTE"]["rmse"] for method in ("independent", "consistent")}
    change = rte["consistent"] / rte["independent"] - 1.0
    cost = (
        f"The consistent state's RTE is the energy of its components wherever that lies inside RTE's interval: on "
        f"these held-out runs its RMSE is {number(rte['consistent'])} against {number(rte['independent'])} for RTE's "
        f"own GP ({100 * change:+.0f} %); `predict(..., consistent=False)` returns the GP's."
    )
    return [
        heading,
        "",
        f"`benchmarks/consistency.py` (`{file_name}`, {ran(consistency)}): on a grid of {any_method['impacts']:,} "
        f"impacts over {domain}, how often the outgoing energy of Rn, vt_out and ω_out exceeds the incoming one, and "
        "how often it differs from the returned RTE by more than 0.01; on the "
        f"{consistency['holdout']['n_holdout']} held-out runs, RMSE (and 95 % coverage) of each way of building the "
        "outgoing state (`rockbounce.surrogate.consistency`; `consistent` is what `predict` and `rebound` return):",
        "",
        table(
            [
                "construction",
                "energy gained",
                "largest energy ratio",
                "RTE mismatch > 0.01",
                "Rn",
                "vt_out/|v_in|",
                "ω_out [rad/s]",
                "RTE",
            ],
            rows,
        ),
        "",
        cost + " " + closing,
        "",
    ]


def validation_page(validation: dict, fit: dict | None, auxiliary: dict | None, consistency: dict | None) -> str:
    parts = [
        "# Validation of the shipped surrogate",
        "",
        f"`benchmarks/validation.py` (`validation.json`, {ran(validation)}) scores `rockbounce/data/model.nc`, "
        f"trained on {validation['n_train']} runs, on {validation['n_holdout']} held-out runs of "
        f"{len(validation['holdout_by_campaign'])} campaigns, each its own Latin hypercube over the domain "
        "(`rockbounce validate --json` gives the same scores). Coverage is the fraction of held-out runs inside "
        "the model's own central interval (`Surrogate.predict_intervals`: the latent Gaussian's quantiles mapped "
        "back through the output's transform).",
        "",
        accuracy_table(validation),
        "",
    ]
    parts += ["95 % Clopper-Pearson intervals on the coverages (how far this many runs pin them down):", ""]
    rows = [
        [LABELS[name]]
        + [
            " – ".join(number(v) for v in validation["coverage_interval"][name][f"coverage{round(100 * level)}"])
            for level in LEVELS
        ]
        for name in TARGETS
    ]
    parts += [table(["output", "68 %", "95 %", "99 %"], rows), ""]
    parts += ["Each held-out campaign alone:", ""]
    rows = []
    for campaign, entry in validation["holdout_by_campaign"].items():
        rn = entry["holdout"]["Rn"]
        rows.append(
            [
                f"`{campaign}`, {entry['n_holdout']} runs",
                number(rn["rmse"]),
                f"{entry['nearest']['Rn']['rmse'] / rn['rmse']:.2f}×",
                coverage_cells(rn),
                coverage_cells(entry["holdout"]["RTE"]),
                coverage_cells(entry["holdout"]["vt_out_ratio"]),
            ]
        )
    parts += [
        table(["campaign", "Rn RMSE", "Rn 1-NN ÷ GP", "Rn coverage 68/95/99", "RTE coverage", "vt_out coverage"], rows),
        "",
    ]
    checks = validation["targets"]
    met = [
        f"{LABELS[name]}: "
        + ", ".join(f"{key} {'yes' if value else 'no'}" for key, value in checks[name].items() if value is not None)
        for name in TARGETS
    ]
    parts += ["Targets on the pooled runs (`targets`):", ""] + [f"- {line}" for line in met] + [""]
    parts += ["Five-fold cross-validation on the training runs (an impact's replicates stay in one fold):", ""]
    rows = [
        [
            LABELS[name],
            number(validation["kfold"][name]["rmse"]),
            number(validation["kfold"][name]["q2"]),
            coverage_cells(validation["kfold"][name]),
        ]
        for name in TARGETS
    ]
    parts += [table(["output", "RMSE", "Q²", "coverage 68/95/99"], rows), ""]
    loo = validation["leave_one_out"]
    parts += [
        "Closed-form leave-one-impact-out check of each GP's variance (standardised RMS of the residuals: 1 when "
        "the fitted amplitude and noise are right on average): "
        + ", ".join(f"{LABELS.get(name, name)} {number(loo[name]['variance_scale'])}" for name in TARGETS)
        + ".",
        "",
    ]
    parts += [
        "Held-out RMSE of the GP and the 1-NN lookup, and the GP's 95 % coverage, by quarter of the angle range "
        "(`holdout_by_quarter`):",
        "",
    ]
    rows = [
        [
            f"{number(q['range'][0])}–{number(q['range'][1])}°",
            q["n"],
            number(q["Rn_gp_rmse"]),
            number(q["Rn_nearest_rmse"]),
            number(q["Rn_gp_coverage95"]),
            number(q["RTE_gp_coverage95"]),
        ]
        for q in validation["holdout_by_quarter"]["angle"]
    ]
    parts += [table(["angle", "runs", "Rn GP", "Rn 1-NN", "Rn coverage 95", "RTE coverage 95"], rows), ""]
    noise = validation["physical_noise"]
    parts += [
        "Each GP's fitted noise on the physical scale (the simulator's scatter it learnt from the replicates): "
        + ", ".join(f"{LABELS.get(name, name)} {number(noise[name])}" for name in TARGETS)
        + ".",
        "",
    ]
    parts += consistency_section(consistency)
    if fit:
        curve = fit["learning_curve"]
        parts += [
            "## Learning curve",
            "",
            f"`benchmarks/surrogate_fit.py` (`surrogate_fit.json`, {ran(fit)}) refits the shipped model's first n "
            "impacts and scores the pooled held-out runs (RMSE):",
            "",
        ]
        rows = [
            [point["n_train"], number(point["cpu_hours"], 2)]
            + [number(point["holdout"][name]["rmse"]) for name in TARGETS]
            for point in curve
        ]
        replicated = fit["with_replicates"]
        rows.append(
            [
                f"{replicated['distinct_impacts']} + replicates ({replicated['runs']} runs)",
                number(replicated["cpu_hours"], 2),
            ]
            + [number(replicated["holdout"][name]["rmse"]) for name in TARGETS]
        )
        parts += [
            table(["training impacts", "CPU-hours", *(LABELS[name] for name in TARGETS)], rows),
            "",
            "![Learning curve](../benchmarks/results/surrogate_fit.png)",
            "",
        ]
        peer = fit["sklearn_comparison"]
        parts += [
            f"scikit-learn's GaussianProcessRegressor on the same {peer['n_train']} runs: Rn RMSE "
            f"{number(peer['sklearn']['holdout']['Rn']['rmse'])} in {number(peer['sklearn']['fit_time_s'], 2)} s, "
            f"against {number(peer['rockbounce']['holdout']['Rn']['rmse'])} in "
            f"{number(peer['rockbounce']['fit_time_s'], 2)} s here. Fit time: "
            + ", ".join(
                f"{row['n']} runs × {row['outputs']} outputs {number(row['fit_time_s'], 2)} s"
                + (" (synthetic)" if row["synthetic"] else "")
                for row in fit["fit_time"]
            )
            + ".",
            "",
        ]
    if auxiliary:
        parts += [
            "## How many impacts the auxiliary outputs train on",
            "",
            f"`benchmarks/auxiliary_runs.py` (`auxiliary_runs.json`, {ran(auxiliary)}): ω_out and the contact's "
            "outputs train on a space-filling subset, so that one `predict` of every output reads fewer "
            "covariance entries:",
            "",
        ]
        rows = [
            [
                row["auxiliary_runs"],
                number(row["predict_all_outputs_single_us"], 2),
                number(row["holdout"]["omega_out"]["rmse"]),
                number(row["holdout"]["force_max"]["q2"]),
                number(row["holdout"]["contact_duration"]["q2"]),
            ]
            for row in auxiliary["rows"]
        ]
        parts += [
            table(
                [
                    "auxiliary impacts",
                    "`predict`, every output, one call [µs]",
                    "ω_out RMSE [rad/s]",
                    "force_max Q²",
                    "contact_duration Q²",
                ],
                rows,
            ),
            "",
            "![Auxiliary runs](../benchmarks/results/auxiliary_runs.png)",
            "",
        ]
    return "\n".join(parts)


# -- performance -----------------------------------------------------------------------------------


def small_batches_section(result: dict | None) -> list[str]:
    """A few impacts: one compiled call each against the numpy batch path (``benchmarks/small_batches.py``)."""
    if not result:
        return []
    rows = [
        [row["impacts"]]
        + [
            number(row[f"{route}_{kind}_us_per_impact"])
            for kind in ("with_std", "means")
            for route in ("each", "batch", "predict")
        ]
        for row in result["sizes"]
    ]
    return [
        "## A few impacts at once",
        "",
        f"`benchmarks/small_batches.py --model {result['model']}` (`small_batches.json`, {ran(result)}): µs per "
        "impact of n validated impacts, every output with std and means only, through one compiled call each "
        "(the single impact's path) or the numpy batch path, and of the public `predict` (validation included), "
        f"which takes the first up to {result['few_impacts']} impacts (`api.query.FEW_IMPACTS`):",
        "",
        table(
            [
                "impacts",
                "with std: each",
                "with std: batch",
                "with std: `predict`",
                "means: each",
                "means: batch",
                "means: `predict`",
            ],
            rows,
        ),
        "",
    ]


def performance_page(speed: dict | None, scaling: dict | None) -> str:
    parts = ["# Performance", ""]
    cost = load("cost_vs_error.json")
    if cost:
        rows = [
            [
                point["family"],
                point["label"],
                number(point["cost"], 3) + (" (side by side)" if point.get("cost_source") == "level_cost.json" else ""),
                number(point["error"], 3),
            ]
            for point in cost["points"]
        ]
        parts += [
            "## Every rebound model: cost against error",
            "",
            f"`benchmarks/cost_vs_error.py` (`cost_vs_error.json`, {ran(cost)}): error = the worst held-out "
            f"RMSE of {' and '.join(cost['error_outputs'])} ({cost['holdout_runs']} held-out runs; for a YADE "
            "level, its RMSE to the fidelity ladder's reference over the panel, single runs); cost = seconds "
            "per rebound (a YADE level's: its median in `level_cost.json`, side by side, where that has it; else "
            "the ladder's single runs, of other days).",
            "",
            table(["model", "variant", "cost per rebound [s]", "error [-]"], rows),
            "",
            "![Cost against error](../benchmarks/results/cost_vs_error.png)",
            "",
        ]
    if speed:
        single, batched = speed["single_call_us"], speed["batched"]
        parts += [
            "## Queries",
            "",
            f"`benchmarks/query_speed.py` (`query_speed.json`, {ran(speed)}, numpy "
            f"{speed['machine'].get('numpy', 'as installed then')}), one core, the shipped model "
            f"({speed['model_distinct_impacts']} distinct impacts):",
            "",
        ]
        rows = [[f"`{name}`", number(value, 2)] for name, value in single.items()]
        parts += [table(["one call in a Python loop", "µs"], rows), ""]
        sizes = sorted({size for entries in batched.values() for size in entries}, key=int)
        rows = [
            [f"`{name}`"] + [number(entries[size]["per_second"], 2) if size in entries else "–" for size in sizes]
            for name, entries in batched.items()
        ]
        parts += [table(["batched, queries per second", *(f"{int(size):,} queries" for size in sizes)], rows), ""]
        rows = [
            [
                row["n_train"],
                number(row["predict_mean_Rn_per_second"], 2),
                number(row["rebound_single_us"], 2),
                number(row["predict_Rn_Rt_RTE_single_us"], 2),
            ]
            for row in speed["by_training_size"]
        ]
        parts += [
            "Every query sums over all distinct training impacts (replicates cost nothing):",
            "",
            table(
                [
                    "training impacts",
                    "`predict_mean` (Rn) per second",
                    "`rebound` one call [µs]",
                    "`predict` Rn, Rt, RTE one call [µs]",
                ],
                rows,
            ),
            "",
            f"Means are {number(speed['speedup_vs_sklearn_1e6'], 2)}× scikit-learn's at 10⁶ queries; one "
            f"default-fidelity YADE impact ({number(speed['yade_impact_s'])} s) buys "
            f"{number(speed['predictions_per_yade_impact'], 2)} mean predictions.",
            "",
        ]
    parts += sparse_section("sparse_gp_growth", "Sparse GPs: a query's cost independent of the campaign")
    parts += sparse_section("sparse_gp", "A sparse GP's hyperparameters from an exact GP on a subset of its runs")
    parts += sparse_section(
        "sparse_gp_nystrom",
        "A sparse GP with the exact GP's own hyperparameters: the inducing impacts' share",
        "sparse_gp",
    )
    parts += sparse_section("sparse_gp_m800", "Twice the inducing impacts", "sparse_gp")
    parts += auxiliary_inducing_section(load("auxiliary_inducing.json"))
    shipped = load("model_query_speed.json")
    if shipped:
        reference = shipped.get("reference")

        def cells(kind: str, name: str, digits: int) -> list[str]:
            return [number(shipped[kind][name], digits)] + (
                [number(reference[kind][name], digits)] if reference else []
            )

        rows = [[f"one `{name}` [µs]", *cells("single_call_us", name, 3)] for name in shipped["single_call_us"]]
        rows += [
            [f"`{name}` per second", *cells("batched_per_second", name, 2)] for name in shipped["batched_per_second"]
        ]
        reference_name = Path(reference["model"]).name if reference else None
        header = ["query", "value"] + (
            [f"`{reference_name}` ({reference['training_runs']} runs), same run"] if reference else []
        )
        reference_note = (
            f"; beside it, `{reference_name}` timed in the same run ({reference['order']})" if reference else ""
        )
        parts += [
            f"The shipped `{shipped['model']}` model ({shipped['training_runs']} runs, "
            f"{inducing_description(shipped['inducing_points'])}"
            + (
                f", {shipped['auxiliary_inducing_points']} for the auxiliary outputs"
                if shipped.get("auxiliary_inducing_points")
                else ""
            )
            + ") through the public API, one core, "
            + ("CPU time of its process" if shipped.get("timer") == "process_time" else "wall time")
            + f" (`benchmarks/model_query_speed.py`, `model_query_speed.json`, {ran(shipped)})"
            + reference_note
            + ":",
            "",
            table(header, rows),
            "",
        ]
        kernel = shipped.get("means_kernel")
        if kernel:
            public = shipped["batched_per_second"]["predict means, consistent=False"]
            parts += [
                f"The batched means are bound by the kernel: `Surrogate.predict_mean` of "
                f"{', '.join(kernel['outputs'])} alone answers {number(kernel['per_second'], 2)} impacts a second in "
                f"the same run (the public `predict`, consistent=False: {number(public / kernel['per_second'], 2)}× "
                f"that), each impact summing {kernel['correlations_per_query']} kernel correlations (each GP's "
                f"inducing impacts) at {number(kernel['ns_per_correlation'], 2)} ns a correlation; 10⁶ impacts a "
                f"second would need {number(1e3 / kernel['correlations_per_query'], 2)} ns a correlation, or fewer "
                "inducing impacts than the accuracy needs ([sparse GPs](#sparse-gps-a-querys-cost-independent-of-"
                "the-campaign)).",
                "",
            ]
        read = shipped.get("triangle_read")
        if read:
            single = shipped["single_call_us"]["predict every output with std"]
            parts += [
                f"One `predict` of every output with its std reads every learnt output's covariance triangle, "
                f"{number(read['megabytes'], 2)} MB, at {number(1e3 * read['megabytes'] / single, 2)} GB/s over the "
                "whole call: its cost is that read.",
                "",
            ]
    parts += small_batches_section(load("small_batches.json"))
    if scaling:
        overhead = scaling["overhead"]
        threads = scaling["threads_vs_side_by_side"]
        parts += [
            "## Campaigns",
            "",
            f"`benchmarks/campaign_scaling.py` (`campaign_scaling.json`, {ran(scaling)}; "
            f"{scaling['one_worker']['runs']} impacts at the `{scaling['fidelity']}` level of then):",
            "",
            table(
                ["", "value"],
                [
                    ["runs per hour, 1 worker", number(scaling["one_worker"]["runs_per_hour"])],
                    ["runs per hour, 2 workers", number(scaling["two_workers"]["runs_per_hour"])],
                    ["speed-up with 2 workers", f"{number(scaling['speedup_2_workers'])}×"],
                    ["CPU time per run, 2 side by side ÷ 1", number(scaling["cpu_time_per_run_2_workers_vs_1"])],
                    ["YADE start-up per run [s]", number(overhead["yade_startup_s"])],
                    ["scene building per run, median [s]", number(overhead["median_building_s"])],
                    ["time integration per run, median [s]", number(overhead["median_integration_s"])],
                    ["one impact on 2 threads, impacts per hour", number(threads["impacts_per_hour_threads"])],
                    ["two impacts side by side, impacts per hour", number(threads["impacts_per_hour_side_by_side"])],
                    ["threaded answer identical to single-threaded", "yes" if threads["same_answer"] else "no"],
                ],
            ),
            "",
            "Campaigns therefore run one thread per impact, one impact per core.",
            "",
        ]
    return "\n".join(parts)


def sparse_against_exact(rows: list[dict], exact_source: str | None = None) -> list[str]:
    """Each sparse GP's RMSE over the exact GP's on the same runs, at the largest training set an
    exact GP was fitted on (the criterion: within 5 %); ``exact_source``: the results file the exact
    GP's rows come from, where not the sparse GPs' own."""
    exact = [row for row in rows if row["inducing_points"] is None]
    if not exact:
        return []
    largest = max(exact, key=lambda row: row["n_train"])
    ratios = [
        f"{sparse_label(row)}: "
        + ", ".join(
            f"{LABELS[name]} {100 * (row['scores'][name]['rmse'] / largest['scores'][name]['rmse'] - 1):+.1f} %"
            for name in ("Rn", "vt_out_ratio", "RTE")
        )
        for row in rows
        if row["n_train"] == largest["n_train"] and row["inducing_points"] is not None
    ]
    return [
        f"At {largest['n_train']} runs, the largest with an exact GP, each sparse GP's RMSE against the exact "
        "one's (within 5 % is the aim"
        + (f"; the exact GP's scores from `{exact_source}`, the same runs and test set" if exact_source else "")
        + f"): {'; '.join(ratios)}.",
        "",
    ]


def sparse_label(row: dict) -> str:
    """A sparse GP of ``sparse_gp.py``'s results by its inducing impacts M and, where its hyperparameters are
    an exact GP's on H runs, H."""
    hyperparameter_runs = row.get("hyperparameter_runs")
    return f"M = {row['inducing_points']}" + (
        "" if hyperparameter_runs is None else f", hyperparameters from H = {hyperparameter_runs} runs"
    )


def sparse_section(name: str, heading: str, exact_from: str | None = None) -> list[str]:
    """Sparse against exact GPs (``benchmarks/sparse_gp.py --output name``: ``name.json``, ``name.png``);
    ``exact_from``: the results of a run whose exact GP the sparse GPs of ``name`` are set against,
    where ``name`` fitted none (an exact fit is the long one) on the same runs and test set."""
    sparse = load(f"{name}.json")
    if not sparse:
        return []
    settings = sparse["settings"]
    exact_rows, exact_source = [], None
    if exact_from and not any(row["inducing_points"] is None for row in sparse["real_campaign"]):
        reference = load(f"{exact_from}.json")
        same = ("campaign", "test", "test_campaign", "restarts", "trained_outputs")
        if reference and all(reference["settings"].get(key) == settings.get(key) for key in same):
            exact_rows = [row for row in reference["real_campaign"] if row["inducing_points"] is None]
            exact_source = f"{exact_from}.json"
    rows = []
    for row in sparse["real_campaign"]:
        scores, query = row["scores"], row["query"]
        rows.append(
            [
                row["n_train"],
                "exact" if row["inducing_points"] is None else f"sparse, {sparse_label(row)}",
                number(row["fit_seconds"], 3),
                *(number(scores[name]["rmse"], 3) for name in ("Rn", "vt_out_ratio", "RTE")),
                coverage_cells(scores["Rn"]),
                number(query["single_call_us"]["predict Rn Rt RTE with std"], 3),
                number(query["batched_per_second"]["predict means, consistent=False"], 2),
                number(query["batched_per_second"]["predict means, consistent"], 2),
                number(query["batched_per_second"]["rebound"], 2),
            ]
        )
    synthetic = [
        [
            row["n_train"],
            row["inducing_points"],
            row.get("hyperparameter_runs") or "–",
            number(row["fit_seconds"], 3),
            number(row["query"]["single_call_us"]["predict Rn Rt RTE with std"], 3),
            number(row["query"]["batched_per_second"]["rebound"], 2),
        ]
        for row in sparse["synthetic_fit_time"]
    ]
    return [
        f"## {heading}",
        "",
        f"`benchmarks/sparse_gp.py` (`{name}.json`, {ran(sparse)}: timings under load are upper bounds) "
        f"on the embankment domain's training campaign ({sparse['campaign_ok_runs']} ok runs then): the "
        + (
            f"first n runs train, the {sparse['test_runs']} ok runs of `{Path(settings['test_campaign']).name}` "
            "(a held-out campaign already spent on an earlier model) are scored; "
            if settings.get("test_campaign")
            else f"first n runs train, the last {settings['test']} are scored (the held-out campaign is not read); "
        )
        + f"{settings['restarts']} optimiser start(s) per output, outputs {', '.join(settings['trained_outputs'])}; "
        "a sparse GP's hyperparameters maximise its evidence bound on all n runs, or (H) are those of the "
        "exact GP on H space-filling runs. "
        "Queries: one `predict` of Rn, Rt, RTE with std [µs]; batched means (`std=False`) and `rebound` "
        "per second on 10⁵ impacts.",
        "",
        table(
            [
                "runs",
                "GP",
                "fit [s]",
                "Rn RMSE",
                "vt RMSE",
                "RTE RMSE",
                "Rn coverage 68/95/99",
                "one predict [µs]",
                "means/s, consistent=False",
                "means/s, consistent",
                "rebound/s",
            ],
            rows,
        ),
        "",
        *sparse_against_exact(sparse["real_campaign"] + exact_rows, exact_source),
        *(
            [
                "Fit time beyond the campaign, on a synthetic 7-D campaign of the same shape (fit time depends "
                "on the runs and the inducing points, not on the values):",
                "",
                table(["runs", "M", "H", "fit [s]", "one predict [µs]", "rebound/s"], synthetic),
                "",
            ]
            if synthetic
            else []
        ),
        f"![Sparse against exact](../benchmarks/results/{name}.png)",
        "",
    ]


def auxiliary_inducing_section(result: dict | None) -> list[str]:
    """The auxiliary outputs' inducing points against a single query's cost
    (``benchmarks/auxiliary_inducing.py``)."""
    if not result:
        return []
    settings, auxiliary = result["settings"], result["auxiliary_outputs"]
    calls = list(result["rows"][0]["cpu_us"])
    rows = [
        [
            f"sparse, M = {row['size']}" if row["arm"] == "sparse" else f"exact on {row['size']} runs",
            number(row["fit_seconds"], 3),
        ]
        + [
            f"{number(row['scores'][name]['rmse'], 3)} ({number(row['scores'][name]['coverage95'], 3)})"
            for name in auxiliary
        ]
        + [number(row["cpu_us"][call], 3) for call in calls]
        for row in result["rows"]
    ]
    rows.append(
        ["constant baseline", "–"]
        + [number(result["constant_rmse"][name], 3) for name in auxiliary]
        + ["–" for _ in calls]
    )
    return [
        "## The auxiliary outputs' inducing points",
        "",
        f"`benchmarks/auxiliary_inducing.py` (`auxiliary_inducing.json`, {ran(result)}): "
        f"{', '.join(result['stepped_outputs'])} through {settings['inducing']} inducing impacts, the "
        "auxiliary outputs through M (sparse) or exact on a space-filling subset of the runs; fitted on the "
        f"first {result['n_train']} ok runs of "
        f"`{result['campaign']}`, scored on its last {result['n_test']} ({settings['restarts']} optimiser "
        "start(s) per output). Held-out RMSE (coverage of the model's own 95 % interval) and the CPU time of "
        "one call [µs] (this process' only). An RMSE at the constant baseline's is a fit collapsed to its "
        "mean (`fit` now warns of it):",
        "",
        table(["auxiliary GPs", "fit [s]"] + [f"{name} RMSE (95 %)" for name in auxiliary] + calls, rows),
        "",
    ]


# -- fidelity --------------------------------------------------------------------------------------


def fidelity_page(ladder: dict | None, table6: list[tuple[str, dict]], slow: dict | None) -> str:
    parts = ["# Fidelity: the smallest scene that gives the answer", ""]
    sys.path.insert(0, str(ROOT))
    from rockbounce.runner.fidelity import LEVELS as NAMED

    keys = sorted({key for settings in NAMED.values() for key in settings})
    differing = [key for key in keys if len({json.dumps(settings.get(key)) for settings in NAMED.values()}) > 1]
    rows = [
        [f"`{name}`"]
        + [
            f"{settings.get(key):g}" if isinstance(settings.get(key), float) else str(settings.get(key))
            for key in differing
        ]
        for name, settings in NAMED.items()
    ]
    parts += [
        "The named levels (`rockbounce/runner/fidelity.py`), where they differ:",
        "",
        table(["level", *differing], rows),
        "",
    ]
    if ladder:
        reference = {
            tuple(case[k] for k in ("radius", "velocity", "angle", "omega")): case
            for level in ladder["levels"]
            if level["name"] == "reference"
            for case in level["cases"]
        }
        rows = []
        for level in ladder["levels"]:
            if level["name"] == "reference" or not level["cases"]:  # a variant with no row cached
                continue
            errors, walls = [], []
            for case in level["cases"]:
                walls.append(case["wall_time"])
                ref = reference.get(tuple(case[k] for k in ("radius", "velocity", "angle", "omega")))
                if ref and not case.get("extrapolated"):
                    errors += [
                        abs(case[c] - ref[c])
                        for c in ("Rn", "Rt", "RTE")
                        if case.get(c) is not None and ref.get(c) is not None
                    ]
            rows.append(
                [
                    level["name"],
                    len(level["cases"]),
                    number(statistics.median(walls), 3),
                    number(max(errors), 2) if errors else "– (extrapolated)",
                ]
            )
        parts += [
            "## The ladder",
            "",
            f"`benchmarks/fidelity_ladder.py` (`fidelity_ladder.json`, {ran(ladder)}): a panel of "
            f"{len(ladder['panel'])} impacts across the domain against the reference (the `lean-uniform` physics "
            "on a larger membrane, its step halved until the coefficients move by less than "
            f"{ladder['converged_when']}). Single runs (wall times of rows cached since earlier sessions, each "
            "measured in a new YADE process; `level_cost.json` below compares costs side by side):",
            "",
            table(["level or lever", "panel cases", "median wall time [s]", "worst single-run error"], rows),
            "",
            "Single runs scatter (the outcome is chaotic at the 0.01 level), so a level is judged by ensembles of "
            "grid landings (the membrane shifted within a cell; the slow corners, whose landings scatter most, by "
            "25 landings where the corners have 9):",
            "",
        ]
        judged = [("the panel", ladder)] + [
            (what, load(source))
            for what, source in (
                ("the corners", "fidelity_ladder_corners.json"),
                ("the slow corners", "fidelity_ladder_slow_corners.json"),
            )
        ]
        summaries = ("default_summary", "previous_default_summary", "uniform_summary")
        for (where, result), key in itertools.product(judged, summaries):
            worst = result and (result.get(key) or {}).get("worst_grid_ensemble_mean_difference")
            if worst:
                # each file's own default: a file written before lean-long-step judged lean
                name = {
                    "default_summary": result["default"],
                    "previous_default_summary": "lean",
                    "uniform_summary": "lean-uniform",
                }[key]
                parts.append(
                    f"- `{name}` on {where}: worst ensemble-mean difference from the reference "
                    f"{number(worst['value'], 2)} ± {number(worst.get('paired_standard_error', worst['standard_error']), 2)} "
                    f"({worst['coefficient']}, "
                    f"impact {worst['case']}, {worst['cases']} cases, {result['grid_scatter'][0]['ensemble_size']} "
                    "landings each)."
                )
        parts += [
            "",
            "![Fidelity ladder](../benchmarks/results/fidelity_ladder.png)",
            "",
            "![Stability map](../benchmarks/results/stability_map.png)",
            "",
        ]
        for source in (
            "fidelity_ladder.json",
            "fidelity_ladder_corners.json",
            "fidelity_ladder_slow_corners.json",
            "fidelity_ladder_50members.json",
            "fidelity_ladder_100members.json",
        ):
            ensembles = ladder if source == "fidelity_ladder.json" else load(source)
            if not ensembles:
                continue
            rows = []
            for entry in ensembles["grid_scatter"]:
                case = entry["case"] if isinstance(entry["case"], list) else ensembles["panel"][entry["case"]]
                # files written before the graded membrane judged the then default, today's lean-uniform
                level = entry.get("level", "lean-uniform")
                rows.append(
                    [
                        f"{case[0]:g} m, {case[1]:g} m/s, {case[2]:g}°, {case[3]:g} rad/s",
                        f"`{level}`",
                        entry["ensemble_size"],
                    ]
                    + [
                        f"{number(entry['mean_difference'][c], 2)} ± {number(entry['standard_error'][c], 2)}"
                        + (
                            f" (paired ± {number(entry['paired_standard_error'][c], 2)})"
                            if "paired_standard_error" in entry
                            else ""
                        )
                        if entry["mean_difference"][c] is not None
                        else "–"
                        for c in ("Rn", "Rt", "RTE")
                    ]
                )
            what = (
                "the slow corners, at more landings (their single runs scatter most)"
                if "slow_corners" in source
                else "the corners of the embankment campaigns' domain (slowest impact, spin at 1.5 × rolling, a large "
                "fast block grazing the face)"
                if "corners" in source
                else "the panel"
            )
            parts += [
                f"Grid-landing ensembles on {what} (`{source}`, {ran(ensembles)}): the level's mean minus the "
                "reference's, ± its standard error (and, where the file has it, ± the standard error of the "
                "differences landing by landing, each member against the reference's at the same grid shift):",
                "",
                table(["impact", "level", "landings", "Rn", "Rt", "RTE"], rows),
                "",
            ]
    cost = load("level_cost.json")
    if cost:
        rows = [
            [
                f"`{name}`" if name in ("lean", "lean-uniform") else name,
                entry["runs"],
                number(entry["median_wall_time"], 3),
                number(entry["median_ratio_to_uniform"], 2),
                number(1e3 * entry["median_time_per_step"], 3),
                number(entry["median_steps"], 4),
                number(entry["median_bodies"], 4),
                number(entry["median_overhead"], 2),
                entry["runs_touching_coarse_cells"],
            ]
            for name, entry in cost["variants"].items()
        ]
        parts += [
            "## What an impact costs, lever by lever",
            "",
            f"`benchmarks/level_cost.py` (`level_cost.json`, {ran(cost)}): the panel's impacts at "
            f"{cost['landings']} grid landings each, every variant side by side in one run, "
            f"{cost['workers']} at a time. The ratio is the median over the landings of the variant's wall "
            "time over `lean-uniform`'s on the same landing; the overhead is the wall time outside YADE's "
            "time integration (start-up where the process is new, and building the scene).",
            "",
            table(
                [
                    "variant",
                    "runs",
                    "median wall time [s]",
                    "ratio to lean-uniform",
                    "time per step [ms]",
                    "median steps",
                    "bodies",
                    "overhead [s]",
                    "runs touching coarse cells",
                ],
                rows,
            ),
            "",
            "![Cost per impact](../benchmarks/results/level_cost.png)",
            "",
        ]
    stability = load("stability_map.json")
    if stability:
        rows = [
            [
                f"{c['impact'][0]:g} m, {c['impact'][1]:g} m/s, {c['impact'][2]:g}°, {c['impact'][3]:g} rad/s",
                number(c["guarded_smallest_failing_factor"]),
                number(c["unguarded_smallest_failing_factor"]),
                number(c["default_travel_per_step"], 2),
            ]
            for c in stability["cases"]
        ]
        parts += [
            "## Where the time integration fails",
            "",
            f"`benchmarks/stability_map.py` (`stability_map.json`, {ran(stability)}): the default step times a "
            "factor K, with the runner's contact-travel refusal (guarded) and without:",
            "",
            table(
                [
                    "impact",
                    "smallest failing K, guarded",
                    "smallest failing K, unguarded",
                    "contact travel per step at K = 1 [element radii]",
                ],
                rows,
            ),
            "",
        ]
    if table6:
        rows, differences = [], []
        speeds = sorted({row["velocity"] for _, result in table6 for row in result["rows"]})
        first_source, first = table6[0]
        first_force = {row["velocity"]: row["ensemble"]["force_max"] for row in first["rows"]}
        for speed, (source, result) in itertools.product(speeds, table6):
            overrides = ", ".join(f"{key} {value}" for key, value in result["setting_overrides"].items())
            label = f"`{result['fidelity']}`" + (f" with {overrides}" if overrides else "")
            for row in (row for row in result["rows"] if row["velocity"] == speed):
                if source != first_source and speed in first_force:
                    mine, theirs = row["ensemble"]["force_max"], first_force[speed]
                    spread = math.hypot(mine["standard_error"], theirs["standard_error"])
                    difference = mine["mean"] - theirs["mean"]
                    differences.append(
                        f"{label} at {number(speed)} m/s: {difference * 1e-6:+.2f} ± {number(spread * 1e-6, 2)} MN "
                        f"({difference / spread:+.1f} standard errors)"
                    )
                cells = [
                    f"{number(row['velocity'])} m/s",
                    f"`{source}`",
                    label,
                    f"{row['ensemble']['ok']} of {row['landings']}",
                ]
                for key, scale in (("penetration_max", 1.0), ("force_max", 1e-6), ("time_to_max_penetration", 1e3)):
                    ensemble, unshifted = row["ensemble"][key], row["unshifted"][key]
                    cells.append(
                        f"{number(ensemble['thesis'] * scale)} / {number(ensemble['mean'] * scale)} "
                        f"± {number(ensemble['standard_error'] * scale, 2)} ({100 * ensemble['relative_error']:+.1f} %"
                        + ("" if ensemble["within_target"] else ", missed")
                        + f"; unshifted {100 * unshifted['relative_error']:+.1f} %)"
                    )
                rows.append(cells)
        tolerance = table6[0][1]["tolerance"]
        parts += [
            "## Thesis Table 6",
            "",
            "The elastic model with PFacets, R = 1 m, normal impacts, against La Porta (2019) Table 6 (targets: "
            + ", ".join(f"{key} within {100 * value:g} %" for key, value in tolerance.items())
            + "), `benchmarks/thesis_table6.py` ("
            + "; ".join(f"`{source}`, {ran(result)}" for source, result in table6)
            + "). Each speed is an ensemble of grid landings (the first unshifted): thesis / mean ± standard "
            "error (relative error of the mean, which the target judges; the unshifted run's beside it). "
            "One run's peak force is a noisy statistic: the members' spread (in the result file) shows how noisy."
            + (
                " `verlet_distance` None is YADE's own Verlet distance (the previous default's)."
                if any("verlet_distance" in result["setting_overrides"] for _, result in table6)
                else ""
            ),
            "",
            table(
                [
                    "speed",
                    "result file",
                    "level",
                    "ok runs",
                    "penetration [m] thesis / here",
                    "force [MN]",
                    "time to max. penetration [ms]",
                ],
                rows,
            ),
            "",
        ]
        if differences:
            parts += [
                f"The ensemble-mean peak force against `{first_source}`'s (± the two standard errors combined): "
                + "; ".join(differences)
                + ".",
                "",
            ]
    if slow:
        rows = []
        for case in slow["cases"]:
            statuses = ", ".join(f"{count} {status}" for status, count in sorted(case["statuses"].items()))
            rows.append(
                [number(case["radius"]), number(case["velocity"]), number(case["angle"]), statuses]
                + [
                    f"{number(case[c]['mean'])} ± {number(case[c]['std'], 2)}" if case[c]["mean"] is not None else "–"
                    for c in ("Rn", "Rt", "RTE")
                ]
                + [number(case["wall_time_median_s"])]
            )
        parts += [
            "## Slow impacts",
            "",
            f"`benchmarks/slow_impacts.py` (`slow_impacts.json`, {ran(slow)}): the `{slow['level']}` level below "
            f"the campaign domain's 5 m/s, {slow['members']} grid landings each (mean ± std), no spin:",
            "",
            table(["R [m]", "v [m/s]", "angle [°]", "runs", "Rn", "Rt", "RTE", "wall time [s]"], rows),
            "",
            "![Slow impacts](../benchmarks/results/slow_impacts.png)",
            "",
        ]
    return "\n".join(parts)


# -- PlatRock --------------------------------------------------------------------------------------


def platrock_page(scenario: dict | None) -> str:
    if not scenario:
        return "# PlatRock\n\nNo `platrock_embankment.json` yet: run `benchmarks/platrock_embankment.py`.\n"
    fitted = scenario["fitted_to_training_runs"]
    rows = []
    for key, models in scenario["scenarios"].items():
        for name, result in models.items():
            summary = result.get("rockbounce")
            heights = result["rebound_height_m"] or {}
            rows.append(
                [
                    f"{key.upper()}, {result['rocks']} blocks",
                    name,
                    result["face_impacts"],
                    number(result["face_impact_cost_us_median"]),
                    number(result["passed_crest_fraction"], 2),
                    f"{number(heights.get('0.5'), 2)} / {number(heights.get('0.9'), 2)}",
                    "–"
                    if not summary
                    else f"{summary['out_of_domain_impacts']} "
                    f"({100 * summary['out_of_domain_impacts'] / max(1, result['face_impacts']):.0f} %)"
                    + (
                        ": "
                        + ", ".join(
                            f"{name} {count}" for name, count in summary["out_of_domain_by_input"].items() if count
                        )
                        if summary["out_of_domain_impacts"]
                        else ""
                    ),
                ]
            )
    return "\n".join(
        [
            "# The embankment in PlatRock",
            "",
            f"`benchmarks/platrock_embankment.py` (`platrock_embankment.json`, {ran(scenario)}): one slope and "
            "embankment (`rockbounce.api.platrock_terrains.Embankment`), run by PlatRock's own 2-D and 3-D engines with "
            "the uphill face modelled by rockbounce (`rockbounce`: the default model; `rockbounce-embankment`: the "
            "embankment model on the thesis' facing; `-soft`: on "
            + (
                ", ".join(
                    f"{name} {number(value)}"
                    for name, value in (
                        scenario["scenarios"]["2d"].get("rockbounce-embankment-soft", {}).get("facing") or {}
                    ).items()
                )
                or "a soft facing"
            )
            + "), by Classical with the default model's training runs' mean coefficients "
            f"(R_n {number(fitted['classical']['R_n'])}, R_t {number(fitted['classical']['R_t'])}) and by Bourrier fitted "
            f"to them (R_t {number(fitted['bourrier']['R_t'])}, v_half {number(fitted['bourrier']['v_half'])} m/s, "
            f"phi {number(fitted['bourrier']['phi'])}°), one `random_seed`.",
            "",
            table(
                [
                    "scenario",
                    "face model",
                    "face impacts",
                    "cost per impact [µs]",
                    "blocks beyond the crest",
                    "rebound apex median / 90 % [m]",
                    "outside the trained domain",
                ],
                rows,
            ),
            "",
            "![PlatRock embankment](../benchmarks/results/platrock_embankment.png)",
            "",
        ]
    )


# -- the embankment's properties and adaptive designs -------------------------------------------------


def residual_spread_section(spread: dict | None) -> list[str]:
    """Along which input each output's out-of-fold residuals spread most (training runs only)."""
    if not spread:
        return []
    inputs = list(next(iter(spread["outputs"].values()))["widest_over_narrowest"])
    rows = [
        [LABELS.get(name, name), entry["n"], number(entry["width95"]), f"`{entry['most_spread_along']}`"]
        + [number(entry["widest_over_narrowest"][input_name]) for input_name in inputs]
        for name, entry in spread["outputs"].items()
    ]
    along = spread.get("calibrated_along")
    return [
        "### Where its residuals spread",
        "",
        f"`benchmarks/residual_spread.py --model {spread['model']}` (`residual_spread.json`, {ran(spread)}), on its "
        f"{spread['training_runs']} training runs only: each output's standardised out-of-fold residuals (those its "
        "calibration takes quantiles of) in equal-count quarters of each input, the width of their central 95 % in the "
        "widest quarter over the narrowest"
        + (f" (its calibration is banded along {along_phrase(along)})" if along else "")
        + ":",
        "",
        table(["output", "runs", "central 95 % width", "spreads most along", *(f"`{name}`" for name in inputs)], rows),
        "",
    ]


def training_description(validation: dict) -> str:
    """The model's training runs by design batch (``training_batches``), where it has more than one."""
    batches = validation.get("training_batches") or []
    if len(batches) < 2:
        return ""
    from rockbounce.space import EMBANKMENT_DOMAIN

    methods = {"lhs": "space-filling", "adaptive-imse": "adaptive (IMSE)"}

    def where(batch: dict) -> str:
        ranges = [
            f"{name} {number(low, 2)}–{number(high, 2)} {EMBANKMENT_DOMAIN[name].units}"
            for name, (low, high) in batch["narrowed"].items()
        ]
        return " at " + ", ".join(ranges) if ranges else " over the domain"

    parts = [f"{batches[0]['runs_ok']} of its Latin hypercube"] + [
        f"{batch['runs_ok']} of a {methods.get(batch['method'], batch['method'])} extension{where(batch)}"
        for batch in batches[1:]
    ]
    return " (" + "; ".join(parts) + ")"


# each role of an embankment model's section: its heading, and what the model is
MODEL_ROLES = {
    "shipped": (
        "## The shipped model of this domain",
        '`rockbounce/data/model_embankment.nc` (`predict(..., model="embankment")`)',
    ),
    "before": ("## The model before it", "The embankment model shipped before it"),
    "before that": ("## The model before that", "The embankment model shipped before that one"),
    "earlier": ("## An earlier model", "The embankment model shipped before those three"),
    "earlier still": ("## An earlier model still", "The embankment model shipped before those four"),
}


def inducing_description(inducing_points) -> str:
    """A model's ``fit_settings["inducing_points"]`` in words: "400 inducing impacts per output", or,
    for a per-output setting ({output: M}), the commonest M per output and the others by name."""
    if not isinstance(inducing_points, dict):
        return f"{inducing_points} inducing impacts per output"
    counts = Counter(inducing_points.values())
    common = counts.most_common(1)[0][0]
    others = [f"{m} for {LABELS.get(name, name)}" for name, m in inducing_points.items() if m != common]
    return f"{common} inducing impacts per output" + "".join(f", {other}" for other in others)


def hyperparameter_description(validation: dict) -> str:
    """How a model's sparse GPs got their hyperparameters: from their evidence bound (files of before
    ``hyperparameter_runs`` was recorded), or from the exact GP on H space-filling runs."""
    runs = validation.get("hyperparameter_runs")
    if runs is None:
        return ", their hyperparameters from each one's evidence bound"
    return f", their hyperparameters from the exact GP on {runs} space-filling runs (`--hyperparameter-runs {runs}`)"


def spent_pooled_section(shipped: dict | None, pooled: dict | None, source: str) -> list[str]:
    """The shipped model scored on every spent held-out run at once (``benchmarks/validation.py``): its
    intervals' coverage with 240 more runs per campaign than its one untouched set gives."""
    if not (shipped and pooled and pooled["model_provenance"] == shipped["model_provenance"]):
        return []
    rows, outside = [], []
    for name in TARGETS:
        scores = pooled["holdout"][name]
        cells = [LABELS[name], number(scores["rmse"]), number(scores["q2"])]
        for level in LEVELS:
            key = f"coverage{round(100 * level)}"
            low, high = pooled["coverage_interval"][name][key]
            cells.append(f"{number(scores[key])} [{number(low)}, {number(high)}]")
            if abs(scores[key] - level) > 0.03:
                outside.append(f"{LABELS[name]} at {round(100 * level)} %")
        rows.append(cells)
    campaigns = ", ".join(f"`{campaign['campaign']}`" for campaign in pooled["holdout_provenance"])
    verdict = (
        "every coverage lies within ±0.03 of nominal"
        if not outside
        else "outside ±0.03 of nominal: " + ", ".join(outside)
    )
    return [
        "### On every spent held-out run",
        "",
        f"The shipped model on the {pooled['n_holdout']} ok runs of {campaigns} together (`{source}`, {ran(pooled)}; "
        "all read before: one is this model's untouched set, scored once, the others chose something for earlier "
        "models, so this is no held-out score, but its coverages rest on every one of their runs): RMSE, Q² and the coverage of the model's own 68 / 95 / 99 % "
        "intervals with their 95 % binomial intervals; " + verdict + ".",
        "",
        table(["output", "RMSE", "Q²", "68 %", "95 %", "99 %"], rows),
        "",
    ]


def embankment_model_section(validation: dict | None, file_name: str, role: str, first_look: dict | None) -> list[str]:
    """A model of the embankment domain on its untouched held-out campaign, in its ``role`` (a key of
    ``MODEL_ROLES``: the shipped one, the one before it, ...); ``first_look``: its scores with
    Gaussian intervals where its held-out runs were read before it was calibrated."""
    if not validation:
        return []
    provenance = validation["model_provenance"]
    met = []
    for name, checks in validation["targets"].items():
        failed = [check for check, ok in checks.items() if ok is False]
        met.append(f"{LABELS[name]}: " + ("every target met" if not failed else "missed " + ", ".join(failed)))
    quarter_tables = []
    for parameter, unit in (("angle", "°"), ("velocity", "m/s")):
        entries = validation["holdout_by_quarter"][parameter]
        rows = [
            [LABELS[name], number(validation["holdout"][name]["rmse"])]
            + [number(entry[f"{name}_gp_rmse"]) for entry in entries]
            for name in TARGETS
        ]
        header = [f"{number(e['range'][0], 2)}–{number(e['range'][1], 2)} {unit} ({e['n']} runs)" for e in entries]
        quarter_tables += [
            f"Held-out RMSE by quarter of the {parameter}:",
            "",
            table(["output", "all", *header], rows),
            "",
        ]
    held_out = " + ".join(f"`{campaign['campaign']}`" for campaign in validation["holdout_provenance"])
    worst = max(validation["holdout_misses"]["Rn"], key=lambda miss: abs(miss["value"] - miss["mean"]))
    worst_inputs = ", ".join(
        f"{name} {number(worst[name], 3)}" for name in ("radius", "velocity", "angle", "spin_ratio") if name in worst
    )
    heading, what = MODEL_ROLES[role]
    return (
        [
            heading,
            "",
            f"{what}: trained on {validation['n_train']} ok runs of "
            f"`{provenance.get('campaign', 'the training campaign')}`{training_description(validation)}, sparse GPs "
            f"through {inducing_description(validation['inducing_points'])}{hyperparameter_description(validation)}. "
            "`benchmarks/validation.py` "
            f"(`{file_name}`, {ran(validation)}) scores it on the {validation['n_holdout']} ok runs "
            f"of {held_out}, run before the model was fitted and read only after the model was committed:",
            "",
            accuracy_table(validation),
            "",
            "Targets (`targets`): " + "; ".join(met) + ".",
            "",
        ]
        + calibration_note(validation, first_look)
        + quarter_tables
        + [
            f"The largest Rn miss: a run at {worst_inputs} whose Rn is {number(worst['value'], 3)} (the model: "
            f"{number(worst['mean'], 3)}, 95 % interval {number(worst['low'], 3)}–{number(worst['high'], 3)})"
            + (
                ": Rn = |vn_out / vn_in| divides by the small normal speed of a grazing impact, and the model's "
                "logit scale bounds it below 1."
                if worst["value"] >= 1.0
                else "."
            ),
            "",
            "The scatter of one run about the mean that each GP fitted (its physical noise, `physical_noise`): "
            + ", ".join(f"{LABELS[name]} {number(validation['physical_noise'][name], 2)}" for name in TARGETS)
            + ". Scored against single runs, an RMSE near it is the simulator's own scatter, not the model's error.",
            "",
        ]
    )


def normal_parametrisation_section(comparison: dict | None) -> list[str]:
    """Rn learnt against vn_out / |v_in| learnt with Rn derived, on the training campaign's own split."""
    if not comparison:
        return []
    edges = comparison["angle_quarters_deg"]
    header = [
        "variant",
        "fit [s]",
        "Rn RMSE",
        "Q²",
        "68 / 95 / 99 % coverage",
        *(
            f"RMSE {number(low, 2)}–{number(high, 2)}° ({count} runs)"
            for (low, high), count in zip(edges, comparison["test_runs_per_quarter"])
        ),
        "consistent-state Rn RMSE",
    ]
    rows = [
        [
            label,
            number(row["fit_seconds"], 3),
            number(row["scores"]["Rn"]["rmse"]),
            number(row["scores"]["Rn"]["q2"]),
            coverage_cells(row["scores"]["Rn"]),
            *(number(value) for value in row["rn_rmse_by_angle_quarter"]),
            number(row["consistent_rn_rmse"]),
        ]
        for label, row in comparison["variants"].items()
    ]
    return [
        "## What the normal GP learns",
        "",
        f"`benchmarks/rn_parametrisation.py` (`rn_parametrisation.json`, {ran(comparison)}): Rn itself (logit), or "
        "vn_out / |v_in| (logit; bounded and smooth at grazing incidence) with Rn = vn_out_ratio / sin(angle) "
        "derived, as Rt is from vt_out_ratio. Both fitted like the shipped model on the first "
        f"{comparison['n_train']} ok runs of `{comparison['campaign']}` and scored on its last {comparison['n_test']} "
        "(neither held-out campaign read; this split may choose):",
        "",
        table(header, rows),
        "",
    ]


def spin_parametrisation_section(comparison: dict | None) -> list[str]:
    """omega_out learnt against omega_out R / |v_in| learnt, on the training campaign's own split."""
    if not comparison:
        return []
    rows = [
        [
            label,
            number(row["fit_seconds"], 3),
            number(row["explained_variance"]),
            number(row["scores"]["rmse"]),
            number(row["scores"]["q2"]),
            coverage_cells(row["scores"]),
        ]
        for label, row in comparison["variants"].items()
    ]
    settings = comparison["settings"]
    return [
        "## What the spin GP learns",
        "",
        f"`benchmarks/spin_parametrisation.py` (`spin_parametrisation.json`, {ran(comparison)}): omega_out in "
        "rad/s, or the spin relative to rolling omega_out R / |v_in| with omega_out derived (`rockbounce train "
        "--spin spin_out_ratio`), sparse GPs through M inducing impacts "
        f"({settings['restarts']} starts), and an exact GP of omega_out "
        f"on a space-filling subset; fitted on the first {comparison['n_train']} ok runs of "
        f"`{comparison['campaign']}`, scored in rad/s on its last {comparison['n_test']} (neither held-out "
        "campaign read). The share of its training variance each GP explains shows a fit collapsed to its mean:",
        "",
        table(
            ["variant", "fit [s]", "variance explained", "omega_out RMSE [rad/s]", "Q²", "68 / 95 / 99 % coverage"],
            rows,
        ),
        "",
    ]


def scatter_section(title: str, source: str, scatter: dict | None, thesis_scatter: dict | None) -> list[str]:
    """Grid landings of training impacts (``benchmarks/grazing_scatter.py``): the simulator's own scatter."""
    if not scatter:
        return []
    settings = scatter["settings"]

    def span(name: str, unit: str) -> str:
        values = [impact["inputs"][name] for impact in scatter["impacts"]]
        return f"{number(min(values))}–{number(max(values))}{unit}"

    header = ["output", "pooled std", "largest std of one impact"]
    if thesis_scatter:
        header.append("pooled std, thesis domain's held-out impacts at 10-90° (`holdout_grid_repeats.json`)")
    rows = [
        [LABELS[name], number(scatter["pooled_std"][name]), number(scatter["largest_std"][name])]
        + ([number(thesis_scatter["scatter"][name]["pooled_std"])] if thesis_scatter else [])
        for name in scatter["pooled_std"]
    ]
    return [
        f"## {title}",
        "",
        f"`benchmarks/grazing_scatter.py` (`{source}`, {ran(scatter)}): the first "
        f"{settings['impacts']} ok impacts of `{scatter['campaign']}` at angles up to {number(settings['max_angle'])}° "
        f"(in run order; they span {span('velocity', ' m/s')} and {span('angle', '°')}) "
        f"run again with the membrane grid shifted {settings['shifts']} times (stores "
        + ", ".join(f"`{name}`" for name in scatter["stores"])
        + f"; {scatter['runs_ok']} ok runs with the campaign's own): the std of each impact's runs, pooled "
        "(the RMSE no predictor of single runs can beat there):",
        "",
        table(header, rows),
        "",
        f"![{title}](../benchmarks/results/{source.replace('.json', '.png')})",
        "",
    ]


def heteroscedastic_section(result: dict | None) -> list[str]:
    """Rn's physical noise constant against log-linear in the inputs, on the training campaign's own split."""
    if not result:
        return []
    levels = [float(level) for level in LEVELS]

    def met(scores: dict) -> bool:
        return all(abs(scores[f"coverage{round(100 * level)}"] - level) <= 0.03 for level in levels)

    header = ["physical noise of Rn", "noise × at test runs (min / median / max)", "Rn RMSE", "68 / 95 / 99 % coverage"]
    header += [f"95 % coverage, angle quarter {q + 1}" for q in range(4)] + ["all three within ±0.03"]
    rows = [
        [
            label,
            " / ".join(number(value, 2) for value in row["noise_factor_at_test_runs"]),
            number(row["scores"]["rmse"]),
            coverage_cells(row["scores"]),
            *(number(quarter["coverage95"]) for quarter in row["by_angle_quarter"]),
            "yes" if met(row["scores"]) else "no",
        ]
        for label, row in result["variants"].items()
    ]
    bound = result["negative_bound"]
    slopes = ", ".join(f"{name} {number(value, 2)}" for name, value in result["slopes"].items())
    return [
        "## Noise that depends on the inputs",
        "",
        f"`benchmarks/heteroscedastic_noise.py` (`heteroscedastic_noise.json`, {ran(result)}): the Rn GP's physical "
        "noise std times exp(β · (x − ½)) on its [0, 1] inputs, β fitted with the other hyperparameters by the "
        f"sparse GP's evidence bound from the constant-noise optimum; trained on the first {result['n_train']} ok runs "
        f"of `{result['campaign']}`, scored on its last {result['n_test']} with the model's own quantile intervals. "
        f"The bound rises by {number(bound['homoscedastic optimum'] - bound['heteroscedastic optimum'], 3)} "
        f"(slopes: {slopes}):",
        "",
        table(header, rows),
        "",
    ]


def along_phrase(along) -> str:
    """What a calibration is banded along, from a result's ``calibrated_along``: one input name (of
    results before per-output bands) or {output: input}."""
    if isinstance(along, str):
        along = {"": along}
    by_input: dict[str, list[str]] = {}
    for output, input_name in along.items():
        by_input.setdefault(input_name, []).append(output)
    if len(by_input) == 1:
        return f"the {next(iter(by_input))} for every output"
    common = max(by_input, key=lambda name: len(by_input[name]))
    others = [
        f"{', '.join(LABELS.get(output, output) for output in outputs)} along the {input_name}"
        for input_name, outputs in by_input.items()
        if input_name != common
    ]
    return f"{'; '.join(others)}; the other outputs along the {common}"


def calibration_note(validation: dict, gaussian: dict | None) -> list[str]:
    """Where a model's intervals are calibrated: when, and (``gaussian``: its held-out runs scored
    before it was calibrated) its coverage with Gaussian ones."""
    if not validation.get("calibrated_intervals"):
        return []
    along = validation.get("calibrated_along")
    what = (
        "Its intervals are calibrated (`rockbounce.surrogate.calibration`): each output's follow the quantiles of "
        "its training runs' standardised out-of-fold residuals"
        + (f", in bands ({along_phrase(along)})," if along else "")
        + " instead of a Gaussian (the simulator's noise is heavy-tailed, below); its means and stds are its GPs'. "
    )
    if gaussian is None:
        return [
            what + "They were calibrated from the training runs alone, before the model was committed: the "
            "coverages above are their first look at held-out runs.",
            "",
        ]
    rows = [
        [LABELS[name], coverage_cells(gaussian["holdout"][name]), coverage_cells(validation["holdout"][name])]
        for name in TARGETS
    ]
    return [
        what + "They were calibrated from the training runs "
        "alone, after these held-out runs had scored the same GPs with Gaussian intervals "
        "(`validation_embankment_gaussian_intervals.json`), then calibrated again in bands of the speed, so the "
        "coverages here are a later look at them; the grid landings below are new runs, each read only after the "
        "model it scores was committed:",
        "",
        table(["output", "Gaussian intervals: 68 / 95 / 99 %", "as shipped: 68 / 95 / 99 %"], rows),
        "",
    ]


def more_times(count: int) -> str:
    """'once more', or 'k more times'."""
    return "once more" if count == 1 else f"{count} more times"


def held_out_means_section(source: str, heading: str) -> list[str]:
    """An embankment model against the means of its held-out impacts' grid landings (the results file
    ``source``, under ``heading``): how much of its held-out error against single runs is the
    simulator's scatter."""
    repeats = load(source)
    if not repeats:
        return []
    holdout = repeats["stores"][0].rsplit("_grid_", 1)[0] + ".h5"
    header = [
        "output",
        "simulator's pooled std",
        "model RMSE vs single runs",
        "model RMSE vs the means",
        "RMSE floor vs the means",
        "1-NN RMSE vs the means",
        "95 % coverage of the means",
    ]
    rows = [
        [
            LABELS[name],
            number(repeats["scatter"][name]["pooled_std"]),
            number(repeats["single_runs"]["surrogate"][name]["rmse"]),
            number(repeats["point_means"]["surrogate"][name]["rmse"]),
            number(repeats["scatter"][name]["rmse_floor_point_means"]),
            number(repeats["point_means"]["nearest"][name]["rmse"]),
            number(repeats["coverage95_of_means"][name]),
        ]
        for name in TARGETS
    ]

    along = repeats.get("calibrated_along")
    shipped = f"banded along {along_phrase(along)}" if along else "one calibration per output"
    own = repeats.get("own_bands")
    own_label = (
        f"anew with {', '.join(f'{LABELS.get(name, name)} along the {input_name}' for name, input_name in own.items())}"
        if own
        else None
    )

    def band_cell(entry: dict) -> str:
        cell = f"{number(entry['pooled_std'])} / {number(entry['surrogate_rmse_vs_means'])}"
        coverage = entry.get("surrogate_coverage95_repeat_runs")
        if coverage is None:
            return cell
        cell = f"{cell} / {number(coverage)}"
        own_coverage = entry.get("surrogate_own_bands_coverage95_repeat_runs")
        return cell if own_coverage is None else f"{cell} ({number(own_coverage)})"

    band_rows = [
        [f"{label} {number(row['range'][0], 2)}–{number(row['range'][1], 2)}{unit} ({row['n']})"]
        + [band_cell(row[name]) for name in TARGETS]
        for key, label, unit in (
            ("by_angle", "angle", "°"),
            ("by_velocity", "speed", " m/s"),
            ("by_normal_speed", "normal speed", " m/s"),
        )
        for row in repeats.get(key, [])
    ]
    with_coverage = "surrogate_coverage95_repeat_runs" in repeats["by_angle"][0][TARGETS[0]]
    runs = 1 + repeats["repeats"]
    fresh = repeats.get("repeat_runs", {})
    columns = [("surrogate_gaussian_intervals", "Gaussian intervals"), ("surrogate", f"the model's ({shipped})")]
    if "surrogate_unbanded_calibration" in fresh:
        columns.append(("surrogate_unbanded_calibration", "one calibration per output"))
    if own:
        columns.append(("surrogate_own_bands", f"calibrated {own_label}"))
    coverage_rows = [
        [LABELS[name]] + [coverage_cells(fresh[key][name]) if key in fresh else "–" for key, _ in columns]
        for name in TARGETS
    ]
    coverage_part = (
        [
            "The new landings alone (runs nothing had read when the calibrated model was committed), inside the "
            "model's own intervals"
            + (
                " (the last column's calibration was made after the model was scored, from its training runs "
                "alone, before these landings were read)"
                if own
                else ""
            )
            + ":",
            "",
            table(["output", *(f"{label}: 68 / 95 / 99 %" for _, label in columns)], coverage_rows),
            "",
        ]
        if "surrogate" in fresh
        else []
    )
    return (
        [
            heading,
            "",
            f"`benchmarks/holdout_repeats.py --perturb grid --repeats {repeats['repeats']} --model embankment "
            f"--holdout data/{holdout}"
            + (f" --band-along {','.join(f'{name}={value}' for name, value in own.items())}" if own else "")
            + f"` (`{source}`, {ran(repeats)}): "
            f"each of the {repeats['n_points']} held-out impacts run {more_times(repeats['repeats'])} with the "
            f"membrane grid shifted within a cell ({runs} landings each), read only after the model was scored, choosing "
            + (
                "nothing for it (they have since compared the calibrations below, and so chose one for a later model)."
                if own
                else "nothing."
            )
            + " Against the mean of an impact's landings, the simulator's scatter is averaged out, and the "
            "rest is the model's own error (the floor: what a predictor of the simulator's exact mean would score "
            "against means of this many landings):",
            "",
            table(header, rows),
            "",
        ]
        + coverage_part
        + [
            "By band of impact angle, of speed and of normal speed |v_in| sin(angle) (its quarters), the "
            "simulator's pooled std / the model's RMSE against the means"
            + (
                f" / the share of the new landings inside the model's own 95 % interval ({shipped}"
                + (f"; in brackets, calibrated {own_label}" if own else "")
                + (": where the scatter is larger than its average, the interval is too narrow" if not along else "")
                + "):"
                if with_coverage
                else ":"
            ),
            "",
            table(["band (impacts)", *(LABELS[name] for name in TARGETS)], band_rows),
            "",
            f"![Held-out grid landings](../benchmarks/results/{source.removesuffix('.json')}.png)",
            "",
        ]
    )


def banded_calibration_section(fresh: dict | None) -> list[str]:
    """The previous model's calibration banded along the speed, scored on a fourth grid landing of
    its held-out impacts run before it was calibrated and read only after it was committed."""
    if not fresh:
        return []
    keys = (
        ("surrogate_gaussian_intervals", "Gaussian"),
        ("surrogate_unbanded_calibration", "one calibration"),
        ("surrogate", "banded along the speed"),
    )
    fresh_runs = fresh["repeat_runs"]
    overall = [
        [LABELS[name]] + [coverage_cells(fresh_runs[key][name]) if key in fresh_runs else "–" for key, _ in keys]
        for name in TARGETS
    ]
    bands = [
        [f"{number(row['range'][0], 2)}–{number(row['range'][1], 2)} m/s ({row['n']})"]
        + [" / ".join(number(row[name].get(f"{key}_coverage95_repeat_runs")) for key, _ in keys) for name in TARGETS]
        for row in fresh["by_velocity"]
    ]
    labels = " / ".join(label for _, label in keys)
    smallest = min(row["n"] for row in fresh["by_velocity"])
    return [
        "### Intervals banded along the speed",
        "",
        f"That model's calibration in bands of the impact speed (`rockbounce train --calibrate-intervals "
        f"--calibrate-along velocity`, from its training runs' out-of-fold residuals alone), scored on "
        f"`{', '.join(fresh['stores'])}`: the {fresh['n_points']} held-out impacts landing once more on a shifted grid, "
        "run before the bands were fitted and read only after the banded model was committed "
        f"(`benchmarks/holdout_repeats.py --stores`, `embankment_holdout_3_grid_4.json`, {ran(fresh)}). "
        "The share of those runs inside the intervals at 68 / 95 / 99 %:",
        "",
        table(["output", *(label for _, label in keys)], overall),
        "",
        f"Inside the 95 % interval by band of speed ({labels}):",
        "",
        table(["speed (impacts)", *(LABELS[name] for name in TARGETS)], bands),
        "",
        f"A band of {smallest} runs counts a 95 % coverage to within a "
        f"binomial standard error of {number(math.sqrt(0.95 * 0.05 / smallest), 2)}: "
        "one landing tells the calibrations apart only where they differ by more.",
        "",
    ]


def residual_tails_section(tails: dict | None) -> list[str]:
    """The shape of the previous embankment model's training residuals and of the simulator's
    noise between grid landings: what a Gaussian interval cannot cover."""
    if not tails:
        return []
    rows = []
    for source, label in (("training", "training runs, model's z"), ("replicates", "grid landings, simulator")):
        for name, entry in tails[source].items():
            coverage = " / ".join(number(entry["coverage"][str(level)]) for level in (0.68, 0.95, 0.99))
            rows.append(
                [
                    LABELS.get(name, name),
                    label,
                    entry["n"],
                    coverage,
                    number(entry["skewness"], 2),
                    number(entry["excess_kurtosis"], 2),
                    number(entry["student_t"]["degrees_of_freedom"], 2),
                ]
            )
    return [
        "### The shape of the residuals",
        "",
        f"`benchmarks/residual_tails.py` (`residual_tails.json`, {ran(tails)}), on training data only: the "
        f"standardised residuals of that model's {tails['training_runs']} training runs (each output's "
        "unbounded scale, the model's own predictive std), and, model-free, each grid landing of a replicated "
        "training impact against the mean of its other landings (physical scale, in units of their pooled std). "
        "A Gaussian has coverage 0.68 / 0.95 / 0.99 of its own intervals, skewness 0 and excess kurtosis 0; a "
        "Student-t with few degrees of freedom has heavy tails:",
        "",
        table(
            [
                "output",
                "residuals of",
                "n",
                "coverage of the Gaussian 68 / 95 / 99 % intervals",
                "skewness",
                "excess kurtosis",
                "Student-t degrees of freedom",
            ],
            rows,
        ),
        "",
        "![Residual tails](../benchmarks/results/residual_tails.png)",
        "",
    ] + (
        [
            "The simulator's own noise between grid landings is heavy-tailed for every output here, so no "
            "Gaussian noise, constant or varying with the inputs, covers both the core and the tails of new runs: "
            "a heavy-tailed (and, for Rn, skewed) predictive distribution is what the intervals need.",
            "",
        ]
        if tails["replicates"] and all(entry["excess_kurtosis"] > 1.0 for entry in tails["replicates"].values())
        else []
    )


def same_holdout_section(later: dict | None, file_name: str, later_role: str = "shipped") -> list[str]:
    """The model before ``later`` (the one in ``later_role``: shipped, or the one before it) scored on
    ``later``'s held-out runs (the results file ``file_name``), after ``later`` was committed and scored:
    what its new training runs, or its new fit of the same runs, changed there."""
    before = load(file_name)
    if not later or not before:
        return []
    rows = [
        [LABELS[name]]
        + [
            cell
            for validation in (before, later)
            for cell in (number(validation["holdout"][name]["rmse"]), coverage_cells(validation["holdout"][name]))
        ]
        for name in TARGETS
    ]
    slowest = [
        [LABELS[name]]
        + [
            number(validation["holdout_by_quarter"][parameter][0][f"{name}_gp_rmse"])
            for validation in (before, later)
            for parameter in ("velocity", "angle")
        ]
        for name in TARGETS
    ]
    speeds, angles = (later["holdout_by_quarter"][parameter][0]["range"] for parameter in ("velocity", "angle"))
    # the model scored above this section: the shipped one, or the one before it
    later_name, label = ("the shipped one", "shipped") if later_role == "shipped" else ("the model above", "above")
    if before["n_train"] == later["n_train"] and before["model_provenance"].get("campaign") == later[
        "model_provenance"
    ].get("campaign"):
        change = (
            "fitting the same runs differently changed there (before: "
            f"{inducing_description(before['inducing_points'])}{hyperparameter_description(before)}; "
            f"{later_name}: {inducing_description(later['inducing_points'])}{hyperparameter_description(later)})"
        )
    else:
        change = f"{later_name}'s new training runs changed there"
    return [
        "### The model before it on the same held-out runs",
        "",
        f"The model before it (trained on {before['n_train']} ok runs) scored on the same {later['n_holdout']} "
        f"held-out runs after {later_name} was committed and scored (`{file_name}`, {ran(before)}): "
        f"what {change}.",
        "",
        table(
            [
                "output",
                "before: RMSE",
                "before: 68 / 95 / 99 %",
                f"{label}: RMSE",
                f"{label}: 68 / 95 / 99 %",
            ],
            rows,
        ),
        "",
        f"RMSE in the slowest quarter of the speed ({number(speeds[0], 2)}–{number(speeds[1], 2)} m/s) and the "
        f"lowest quarter of the angle ({number(angles[0], 2)}–{number(angles[1], 2)}°):",
        "",
        table(
            ["output", "before: slowest", "before: lowest angle", f"{label}: slowest", f"{label}: lowest angle"],
            slowest,
        ),
        "",
    ]


def previous_models_section(current: dict | None, previous: list[tuple[str, dict]]) -> list[str]:
    """The earlier shipped models of the embankment domain, each on the held-out campaign it spent."""
    if not previous:
        return []
    current_level = (current or {}).get("model_provenance", {}).get("campaign_attrs", {}).get("fidelity_settings")
    parts = ["### Earlier models of this domain", ""]
    for file_name, model in previous:
        provenance = model["model_provenance"]
        held_out = " + ".join(f"`{campaign['campaign']}`" for campaign in model["holdout_provenance"])
        scores = "; ".join(
            f"{LABELS[name]} RMSE {number(model['holdout'][name]['rmse'])}, Q² {number(model['holdout'][name]['q2'])}"
            for name in TARGETS
        )
        level = provenance.get("campaign_attrs", {}).get("fidelity_settings")
        earlier_level = (
            " (run at an earlier `lean` level than today's)" if current_level and level != current_level else ""
        )
        parts += [
            f"- Trained on {model['n_train']} ok runs of `{provenance.get('campaign', 'its training campaign')}`"
            f"{earlier_level}, scored on the {model['n_holdout']} ok runs of {held_out} (`{file_name}`, "
            f"{ran(model)}): {scores}. That held-out campaign is spent: it showed where the model failed, which "
            "chose what was tried next.",
        ]
    return parts + [""]


def embankment_page(screening: dict | None, adaptive: dict | None) -> str:
    sys.path.insert(0, str(ROOT))
    from rockbounce.space import BLOCK_DENSITY, EMBANKMENT

    rows = [
        [f"`{name}`", prop.units, number(prop.default), f"{number(prop.low)} – {number(prop.high)}", prop.why]
        for name, prop in {**EMBANKMENT, "density": BLOCK_DENSITY}.items()
    ]
    parts = [
        "# Your embankment: its properties as inputs",
        "",
        "The candidate properties of the face and its supports (`rockbounce.space.EMBANKMENT`; the block's "
        "density is a run input of its own), their defaults — the thesis' calibration — and the ranges screened:",
        "",
        table(["property", "unit", "default", "range", "why"], rows),
        "",
        "`rockbounce simulate` and `rockbounce.runner.simulate(..., embankment={...})` take them and record them "
        "with the run.",
        "",
    ]
    if screening:
        coefficients = [c for c in next(iter(screening["effects"].values())) if c != "earns_a_dimension"]
        rows = [
            [f"`{name}`"]
            + [f"{number(entry[c]['mu_star'], 2)} ({number(entry[c]['sigma'], 2)})" for c in coefficients]
            + ["yes" if entry["earns_a_dimension"] else "no"]
            for name, entry in screening["effects"].items()
        ]
        floors = ", ".join(
            f"{LABELS.get(c, c)} {number(screening['floor_multiple'] * screening['noise_floor'][c], 2)}"
            for c in coefficients
        )
        statuses = ", ".join(f"{count} {status}" for status, count in screening["statuses"].items())
        parts += [
            "## Screening",
            "",
            f"`benchmarks/screening.py` (`screening.json`, {ran(screening)}): Morris elementary effects, "
            f"{screening['trajectories']} trajectories, {screening['runs']} YADE runs at the `{screening['level']}` level of then "
            f"({statuses}). mu* (sigma) of each coefficient: its change over the factor's whole range (and the "
            "spread of that change). A factor earns a dimension when its mu* exceeds "
            f"{number(screening['floor_multiple'], 2)} × the mu* that the simulator's own scatter alone would show "
            f"({floors}; with {screening['trajectories']} effects per factor, verdicts near it are marginal):",
            "",
            table(["factor", *(LABELS.get(c, c) for c in coefficients), "earns a dimension"], rows),
            "",
            "Properties kept: " + (", ".join(f"`{name}`" for name in screening["kept"]) or "none") + ".",
            "",
            "![Screening](../benchmarks/results/screening.png)",
            "",
        ]
    if adaptive:
        rows = []
        for arm, points in adaptive["curves"].items():
            for point in points:
                rows.append(
                    [arm, point["runs"], number(point["cpu_hours"], 2)]
                    + [number(point[name]) for name in ("Rn", "vt_out_ratio", "RTE")]
                )
        reached = adaptive["reached"]
        parts += [
            "## Adaptive against space-filling extension",
            "",
            f"`benchmarks/adaptive_design.py` (`adaptive_design.json`, {ran(adaptive)}): both arms start from "
            f"the same {adaptive['base']} impacts and grow by {adaptive['batches']} batches of {adaptive['batch']}; "
            f"held-out RMSE on `{adaptive['holdout']}` ({adaptive['n_holdout']} runs, used by neither):",
            "",
            table(["arm", "runs", "CPU-hours", *(LABELS[name] for name in ("Rn", "vt_out_ratio", "RTE"))], rows),
            "",
            "Runs the adaptive arm needed to reach the space-filling arm's final RMSE (target: "
            f"≤ {100 * adaptive['target_fraction']:.0f} % of its runs): "
            + ", ".join(
                f"{LABELS[name]} {entry['adaptive_runs_to_reach_it'] or 'not reached'}"
                + (f" ({100 * entry['fraction']:.0f} %)" if entry["fraction"] else "")
                for name, entry in reached.items()
            )
            + ".",
            "",
            "![Adaptive design](../benchmarks/results/adaptive_design.png)",
            "",
        ]
    parts += normal_parametrisation_section(load("rn_parametrisation.json"))
    parts += spin_parametrisation_section(load("spin_parametrisation.json"))
    for title, source in (
        ("The simulator's scatter at grazing impacts", "grazing_scatter.json"),
        ("The simulator's scatter at the campaign's first impacts", "domain_scatter.json"),
    ):
        parts += scatter_section(title, source, load(source), load("holdout_grid_repeats.json"))
    parts += heteroscedastic_section(load("heteroscedastic_noise.json"))
    validation_embankment = load("validation_embankment.json")
    gaussian_first_look = load("validation_embankment_gaussian_intervals.json")

    def first_look_of(validation: dict | None) -> dict | None:
        """The Gaussian-interval first look at a model's held-out runs, where it was that model's."""
        if validation and gaussian_first_look:
            if gaussian_first_look["model_provenance"] == validation["model_provenance"]:
                return gaussian_first_look
        return None

    parts += embankment_model_section(
        validation_embankment, "validation_embankment.json", "shipped", first_look_of(validation_embankment)
    )
    parts += held_out_means_section(
        "embankment_holdout_7_grid_repeats.json",
        "### Against the means of its held-out impacts' grid landings",
    )
    parts += same_holdout_section(validation_embankment, "validation_embankment_model6_on_holdout_7.json")
    parts += spent_pooled_section(
        validation_embankment, load("rn_inducing_400_spent.json"), "rn_inducing_400_spent.json"
    )
    parts += consistency_section(
        load("consistency_embankment.json"),
        "consistency_embankment.json",
        "### One physical rebound per query",
        "the domain's radius, speed, angle and spin relative to rolling (each impact on an embankment drawn "
        "in the properties' ranges)",
        "The construction was chosen on the default model's held-out runs; these were read after the model "
        "was scored on them.",
    )
    # the models before it: each one's untouched held-out campaign, the grid landings of those impacts
    # (its scores' noise floor), and the model before it on the same runs
    before = load("validation_embankment_model6.json")
    parts += embankment_model_section(before, "validation_embankment_model6.json", "before", first_look_of(before))
    parts += held_out_means_section(
        "embankment_holdout_6_grid_repeats.json",
        "### Against the means of its held-out impacts' grid landings",
    )
    parts += same_holdout_section(before, "validation_embankment_model5_on_holdout_6.json", "before")
    before_that = load("validation_embankment_model5.json")
    parts += embankment_model_section(
        before_that, "validation_embankment_model5.json", "before that", first_look_of(before_that)
    )
    parts += held_out_means_section(
        "embankment_holdout_5_grid_repeats.json",
        "### Against the means of its held-out impacts' grid landings",
    )
    parts += same_holdout_section(before_that, "validation_embankment_model4_on_holdout_5.json", "before that")
    # the one before those: the grid landings of its held-out impacts chose model 5's calibration bands
    earlier = load("validation_embankment_model4.json")
    parts += embankment_model_section(earlier, "validation_embankment_model4.json", "earlier", first_look_of(earlier))
    parts += held_out_means_section(
        "embankment_holdout_4_grid_repeats.json",
        "### Against the means of its held-out impacts' grid landings",
    )
    parts += residual_spread_section(load("residual_spread.json"))
    # an earlier one: its held-out campaign read before its intervals were calibrated, then the grid
    # landings of those impacts and the calibration banded along the speed
    previous = load("validation_embankment_model3.json")
    parts += embankment_model_section(
        previous, "validation_embankment_model3.json", "earlier still", first_look_of(previous)
    )
    parts += held_out_means_section(
        "embankment_holdout_3_grid_repeats.json",
        "### Against the means of the held-out impacts' grid landings",
    )
    parts += banded_calibration_section(load("embankment_holdout_3_grid_4.json"))
    parts += residual_tails_section(load("residual_tails.json"))
    parts += previous_models_section(
        validation_embankment or previous,
        [
            (name, result)
            for name in ("validation_embankment_model2.json", "validation_embankment_model1.json")
            if (result := load(name))
        ],
    )
    return "\n".join(parts)


# -- tried and dropped -----------------------------------------------------------------------------


def inducing_selection_section(selection: dict | None) -> list[str]:
    """Rn's sparse GP through inducing impacts space-filling in the unit box, in its lengthscales'
    metric, or twice as many: the training campaign's own split."""
    if not selection:
        return []
    settings = selection["settings"]
    (_, shipped), *rest = selection["variants"].items()
    baseline, others = shipped["rmse"], dict(rest)
    edges = shipped["rmse_by_angle_quarter"]
    rows = [
        [
            label,
            number(v["fit_cpu_s"]),
            number(v["rmse"]),
            number(v["q2"]),
            coverage_cells(v),
            *(number(q["rmse"]) for q in v["rmse_by_angle_quarter"]),
        ]
        for label, v in selection["variants"].items()
    ]
    return [
        "## Where a sparse GP's inducing impacts go",
        "",
        f"`benchmarks/inducing_selection.py` (`inducing_selection.json`, {ran(selection)}): Rn's sparse GP "
        f"trained on the first {settings['n_train']} ok runs of the first design batch of "
        f"`{Path(settings['campaign']).name}` and scored on its last {settings['n_test']} (no held-out campaign read; "
        "Gaussian intervals): inducing impacts space-filling in the unit box of the inputs (shipped), in the "
        "metric of the lengthscales of that first fit (then fitted again), or twice as many in the unit box "
        "(the single query then reads a triangle four times larger):",
        "",
        table(
            [
                "inducing impacts",
                "fit CPU [s]",
                "Rn RMSE",
                "Q²",
                "68 / 95 / 99 % coverage",
                *(f"RMSE {number(q['range'][0], 2)}–{number(q['range'][1], 2)}° ({q['n']})" for q in edges),
            ],
            rows,
        ),
        "",
        "Against the unit box's: "
        + ", ".join(f"{label} {100 * (v['rmse'] / baseline - 1):+.1f} %" for label, v in others.items())
        + f" in Rn's RMSE on {settings['n_test']} runs; the unit box's {settings['inducing']} stayed.",
        "",
    ]


def lowrank_section(lowrank: dict | None) -> list[str]:
    """A single query's std through a low-rank projector instead of its covariance triangle."""
    if not lowrank:
        return []
    ranks = [row["rank"] for row in next(iter(lowrank["outputs"].values()))["ranks"]]
    rows = [
        [LABELS.get(name, name), f"{entry['triangle_entries']:,}"]
        + [
            f"{row['entries_read']:,}: {number(row['median_relative_error'], 2)} / {number(row['max_relative_error'], 2)}"
            for row in entry["ranks"]
        ]
        for name, entry in lowrank["outputs"].items()
    ]
    return [
        "## A single query's std from a low-rank projector",
        "",
        f"`benchmarks/lowrank_std.py --model {lowrank['model']}` (`lowrank_std.json`, {ran(lowrank)}): the "
        "latent variance's |W^T k*|^2 through the top singular directions of W^T K* over "
        f"{lowrank['samples']} sampled queries, scored on {lowrank['fresh_queries']} others. Entries read, then "
        "the relative error of the latent variance (median / largest), against the triangle's entries:",
        "",
        table(["output", "triangle entries", *(f"rank {rank}" for rank in ranks)], rows),
        "",
        "Where it reads fewer entries than the triangle it misses the variance by far more than an interval "
        "can carry (near the noise floor the variance is a small difference of large terms): the triangle stayed.",
        "",
    ]


def triangle_precision_section(result: dict | None) -> list[str]:
    """The std's covariance triangles stored and multiplied in float32 (``benchmarks/triangle_precision.py``)."""
    if not result:
        return []
    rows = [
        [
            LABELS.get(name, name),
            entry["inducing_or_training_impacts"],
            number(entry["gemv_float64_us"], 2),
            number(entry["gemv_float32_us"], 2),
            number(entry["max_relative_std_error"]["random"], 2),
            number(entry["max_relative_std_error"]["near_training"], 2),
        ]
        for name, entry in result["outputs"].items()
    ]
    total = result["all_outputs_gemv_us"]
    rows.append(["every output", "", number(total["float64"], 2), number(total["float32"], 2), "", ""])
    return [
        "## The std's triangles in float32",
        "",
        f"`benchmarks/triangle_precision.py --model {result['model']}` (`triangle_precision.json`, {ran(result)}): "
        "one query's k* W (numpy's gemv, a read of W as the compiled loop's) in float64 and in float32 [µs], "
        "and the largest relative error float32 puts on the latent std (before the physical noise) at "
        f"{result['queries']['random']} random queries and at {result['queries']['near_training']} next to "
        "training impacts:",
        "",
        table(["output", "impacts", "float64 [µs]", "float32 [µs]", "error, random", "error, near training"], rows),
        "",
        "The read halves; not shipped: the std would move by up to the last columns' share, and one query's "
        "answer would no longer be the batch's to rounding (`predict` promises both).",
        "",
    ]


def angle_scaling_section(shipped: dict | None, log_angle: dict | None) -> list[str]:
    """The embankment model's GPs with the angle on a log scale against the shipped inputs, on spent
    held-out runs (``benchmarks/angle_scaling.py``)."""
    if not (shipped and log_angle):
        return []
    quarters = [
        f"Rn RMSE {entry['range'][0]:.0f}–{entry['range'][1]:.0f}° ({entry['n']})" for entry in shipped["Rn_by_angle"]
    ]
    rows = [
        [", ".join(result["log_inputs"]), number(result["fit_cpu_s"])]
        + [number(result["holdout"][name][key]) for name in ("Rn", "vt_out_ratio", "RTE") for key in ("rmse", "q2")]
        + [number(entry["Rn_rmse"]) for entry in result["Rn_by_angle"]]
        for result in (shipped, log_angle)
    ]
    change = {
        name: 100 * (log_angle["holdout"][name]["rmse"] / shipped["holdout"][name]["rmse"] - 1)
        for name in ("Rn", "vt_out_ratio", "RTE")
    }
    held_out = ", ".join(f"`{name}`" for name in shipped["spent_holdouts"])
    return [
        "## The angle on a log scale",
        "",
        f"`benchmarks/angle_scaling.py` (`angle_scaling_shipped.json`, `angle_scaling_log_angle.json`, {ran(log_angle)}): "
        f"Rn, the tangential ratio and RTE fitted on the {shipped['n_train']} ok runs of `{shipped['training']}` as "
        f"the shipped embankment model is ({inducing_description(shipped['inducing_points'])}, hyperparameters "
        f"from the exact GP on {shipped['hyperparameter_runs']} runs), with the inputs on a log scale below, scored "
        f"on the {shipped['n_holdout']} ok runs of {held_out} (all spent):",
        "",
        table(
            ["inputs on a log scale", "fit CPU [s]", "Rn RMSE", "Rn Q²", "vt RMSE", "vt Q²", "RTE RMSE", "RTE Q²"]
            + quarters,
            rows,
        ),
        "",
        "The log angle against the shipped inputs: "
        + ", ".join(f"{LABELS[name]} {value:+.1f} %" for name, value in change.items())
        + " in RMSE; Rn's grazing quarter, where most of its error lies, hardly moves: the shipped inputs stayed.",
        "",
    ]


def mean_compression_section(result: dict | None, speed: dict | None) -> list[str]:
    """A GP's mean summed over fewer centres than its inducing impacts (``benchmarks/mean_compression.py``)."""
    if not result:
        return []
    counts = sorted({reduced["centres"] for entry in result["outputs"].values() for reduced in entry["reduced"]})
    rows = []
    for name, entry in result["outputs"].items():
        held_out = entry["held_out_rmse"]
        cells = [LABELS.get(name, name), entry["inducing_impacts"], number(held_out)]
        tried = {reduced["centres"]: reduced for reduced in entry["reduced"]}
        for reduced in (tried.get(count) for count in counts):
            if reduced is None:
                cells.append("")
                continue
            grown = math.hypot(held_out, reduced["physical_rmse"]) / held_out - 1.0 if held_out else None
            cells.append(f"{number(reduced['physical_rmse'], 2)} ({'–' if grown is None else f'{100 * grown:+.1f} %'})")
        rows.append(cells)
    needed = (
        ""
        if not speed
        else (
            f": 10⁶ batched means a second would need {number(1e6 / speed['means_kernel']['per_second'], 2)} times "
            f"fewer at the means kernel's {number(speed['means_kernel']['ns_per_correlation'], 2)} ns a correlation "
            "(`model_query_speed.json`)"
        )
    )
    return [
        "## Fewer centres for the means",
        "",
        f"`benchmarks/mean_compression.py --model {result['model']}` (`mean_compression.json`, {ran(result)}): each "
        "output's inducing impacts ordered by a column-pivoted QR of their correlations at "
        f"{result['fit_queries']} random queries of the domain, the weights of the first M' fitted to the model's "
        f"own mean there by least squares, scored at {result['test_queries']} others: the RMS error the reduction "
        "puts on the physical median, and in brackets the held-out RMSE it would give if that error added in "
        "quadrature to the model's own (`validation_embankment.json`):",
        "",
        table(["output", "inducing impacts", "held-out RMSE"] + [f"M' = {count}" for count in counts], rows),
        "",
        "No output stays within 5 % of its own error on a quarter of its centres, so the means' correlations "
        f"would fall less than four-fold{needed}; not shipped.",
        "",
    ]


def inducing_candidate_section(shipped: dict | None, candidate: dict | None, speed: dict | None) -> list[str]:
    """The shipped embankment model against a candidate with more inducing impacts, on spent held-out
    runs (``benchmarks/validation.py``) and in one query's cost (``benchmarks/model_query_speed.py``,
    the candidate with the shipped model beside it in the same run)."""
    if not (shipped and candidate and speed):
        return []
    rows = [
        [LABELS[name]]
        + [number(result["holdout"][name][key]) for result in (shipped, candidate) for key in ("rmse", "q2")]
        for name in TARGETS
    ]
    query = "predict Rn Rt RTE with std"
    by_campaign = ", ".join(
        f"`{campaign}` {100 * (candidate['holdout_by_campaign'][campaign]['holdout']['Rn']['rmse'] / entry['holdout']['Rn']['rmse'] - 1):+.1f} %"
        for campaign, entry in shipped["holdout_by_campaign"].items()
    )
    held_out = ", ".join(f"`{campaign['campaign']}`" for campaign in candidate["holdout_provenance"])
    return [
        "## More inducing impacts for Rn",
        "",
        f"The shipped embankment model ({inducing_description(shipped['inducing_points'])}) against the same fit "
        f"with {inducing_description(candidate['inducing_points'])}, on the {candidate['n_holdout']} ok runs of "
        f"{held_out}, all spent (`rn_inducing_400_spent.json`, `rn_inducing_800_spent.json`, {ran(candidate)}):",
        "",
        table(["output", "shipped: RMSE", "shipped: Q²", "candidate: RMSE", "candidate: Q²"], rows),
        "",
        f"One `{query}` costs {number(speed['single_call_us'][query])} µs with the candidate against "
        f"{number(speed['reference']['single_call_us'][query])} µs with the shipped model in the same run "
        f"(`model_query_speed_rn800.json`, {ran(speed)}): Rn's RMSE "
        f"{100 * (candidate['holdout']['Rn']['rmse'] / shipped['holdout']['Rn']['rmse'] - 1):+.1f} % for "
        f"{100 * (speed['single_call_us'][query] / speed['reference']['single_call_us'][query] - 1):+.0f} % a "
        f"query (by campaign: {by_campaign}). Not shipped: a change of Rn this small does not pay for the longer "
        "query, and an untouched held-out campaign is kept for a change that earns it.",
        "",
    ]


def energy_level_section(results: list[tuple[str, dict]]) -> list[str]:
    """The consistent state's energy bound at other levels of RTE's interval, on spent held-out runs
    (``benchmarks/energy_bound_level.py``): one table per model."""
    if not results:
        return []
    parts = [
        "## How tightly the consistent state follows RTE's GP",
        "",
        "The consistent state scales the components into RTE's central interval at one level; towards 0 every "
        "state carries RTE's median, towards 1 the components stay as their GPs give them. "
        "`benchmarks/energy_bound_level.py` scores the state at other levels on spent held-out runs (RMSE):",
        "",
    ]
    for name, result in results:
        rows = [
            [
                ("0 (RTE's median)" if row["level"] == 0 else number(row["level"], 3))
                + (" (shipped)" if row["level"] == result["shipped_level"] else ""),
                f"{100 * row['scaled_fraction']:.0f} %",
                *(number(row["rmse"][output]) for output in ("Rn", "vt_out_ratio", "omega_out", "RTE")),
            ]
            for row in result["levels"]
        ]
        campaigns = ", ".join(f"`{campaign}`" for campaign in result["holdout"])
        parts += [
            f"The `{result['model']}` model on {result['n_holdout']} runs of {campaigns} (`{name}`, {ran(result)}; "
            f"RTE's own GP: {number(result['rte_gp_rmse'])}):",
            "",
            table(["level", "states scaled", "Rn", "vt_out/|v_in|", "ω_out [rad/s]", "RTE"], rows),
            "",
        ]
    parts += [
        "No level is better for every output on both models: a tighter bound moves RTE towards its GP and the "
        "components away from theirs, so the shipped level, which leaves the components a trajectory code steps "
        "with nearly as their GPs give them, stayed.",
        "",
    ]
    return parts


def tried_page(variants: dict | None, scaling: dict | None) -> str:
    parts = ["# Tried and dropped", "", "What was measured and not kept, with the result that decided it.", ""]
    if variants:
        rows = [
            [name, number(v.get("negative_log_likelihood"), 3), number(v.get("kfold_rmse")), number(v.get("rmse"))]
            for name, v in variants["variants"].items()
        ]
        parts += [
            "## Other GPs of Rn",
            "",
            f"`benchmarks/rn_variants.py` (`rn_variants.json`, {ran(variants)}), on the {variants['variants'][next(iter(variants['variants']))]['n_train']} "
            f"training runs of then and {variants['n_holdout']} held-out runs (the held-out runs scored, never chose):",
            "",
            table(["variant", "−log likelihood", "5-fold RMSE", "held-out RMSE"], rows),
            "",
            "None gained beyond the folds' noise enough to pay for another input warp in the compiled query "
            "path; the shipped inputs stayed.",
            "",
        ]
    if scaling:
        rows = [
            [
                ", ".join(candidate["log_inputs"]) or "none",
                number(sum(o["negative_log_likelihood"] for o in candidate["outputs"].values()), 4),
            ]
            for candidate in scaling["candidates"]
        ]
        parts += [
            "## Linear or log-scaled inputs",
            "",
            f"`benchmarks/input_scaling.py` (`input_scaling.json`, {ran(scaling)}): the total −log marginal "
            "likelihood over the outputs chose radius and speed on a log scale:",
            "",
            table(["inputs on a log scale", "total −log likelihood"], rows),
            "",
        ]
    parts += inducing_selection_section(load("inducing_selection.json"))
    parts += lowrank_section(load("lowrank_std.json"))
    parts += triangle_precision_section(load("triangle_precision.json"))
    parts += mean_compression_section(load("mean_compression.json"), load("model_query_speed.json"))
    parts += angle_scaling_section(load("angle_scaling_shipped.json"), load("angle_scaling_log_angle.json"))
    parts += inducing_candidate_section(
        load("rn_inducing_400_spent.json"), load("rn_inducing_800_spent.json"), load("model_query_speed_rn800.json")
    )
    parts += energy_level_section(
        [
            (name, result)
            for name in ("energy_bound_level.json", "energy_bound_level_embankment.json")
            if (result := load(name))
        ]
    )
    repeats = load("holdout_grid_repeats.json")
    if repeats:
        rows = [
            [
                LABELS.get(name, name),
                number(entry["pooled_std"]),
                number(entry["max_std"]),
                number(entry["rmse_floor_point_means"]),
            ]
            for name, entry in repeats["scatter"].items()
        ]
        parts += [
            "## The simulator's own scatter",
            "",
            f"`benchmarks/holdout_repeats.py --perturb grid` (`holdout_grid_repeats.json`, {ran(repeats)}): every "
            f"impact of a held-out campaign run {more_times(repeats['repeats'])} with the membrane grid shifted "
            "within a cell. No predictor of single runs can score below this scatter:",
            "",
            table(["output", "pooled std", "largest std of one impact", "RMSE floor against the means"], rows),
            "",
        ]
    cost = load("level_cost.json")
    if cost:
        default = cost["variants"][cost["default"]]
        rows = []
        for name, entry in cost["variants"].items():
            # the variants of the default that change one of YADE's engine settings (the membrane's are on
            # the fidelity page)
            engine = set(entry["overrides"]) <= {"track_energy", "verlet_distance"}
            if entry["level"] != cost["default"] or not entry["overrides"] or not engine:
                continue
            change = entry["median_time_per_step"] / default["median_time_per_step"] - 1
            if entry["overrides"].get("track_energy"):
                verdict = "dropped: YADE's energy bookkeeping changes no answer (bit for bit) and costs every step; "
                verdict += "`energy_plastic` is not recorded at the default level"
            elif change >= 0:
                verdict = "the default's Verlet distance kept: without it a step costs more"
            else:
                verdict = "the default's Verlet distance kept (on the ladder with it), though this run finds it slower"
            rows.append([name, number(1e3 * entry["median_time_per_step"], 3), f"{100 * change:+.0f} %", verdict])
        parts += [
            "## YADE's engine settings",
            "",
            f"`benchmarks/level_cost.py` (`level_cost.json`, {ran(cost)}): time per step against the default "
            f"`{cost['default']}` ({number(1e3 * default['median_time_per_step'], 3)} ms):",
            "",
            table(["variant", "time per step [ms]", "change", "verdict"], rows),
            "",
            "A smaller uniform membrane (±1.6, 1.2, 0.9 R instead of ±2.3 R, one impact each, *ad hoc*) cut "
            "the bodies but raised the steps and moved Rn by 0.04-0.08: the extent is physics, so the "
            "membrane was graded instead of shrunk.",
            "",
        ]
    slow = load("fidelity_ladder_slow_corners.json")
    longer = [
        entry for entry in (slow or {}).get("grid_scatter", []) if entry["level"] in ("lean", "lean with dt × 4/3")
    ]
    if longer:
        rows = [
            [
                "{0:g} m, {1:g} m/s, {2:g}°, {3:g} rad/s".format(*entry["case"]),
                f"`{entry['level']}`" if entry["level"] == "lean" else entry["level"],
                entry["ensemble_size"],
                *(
                    f"{number(entry['mean_difference'][c], 2)} ± {number(entry['paired_standard_error'][c], 2)}"
                    for c in ("Rn", "Rt", "RTE")
                ),
            ]
            for entry in longer
        ]
        parts += [
            "## The longer step below 5 m/s",
            "",
            f"`benchmarks/fidelity_ladder.py --corners` (`fidelity_ladder_slow_corners.json`, {ran(slow)}): the "
            "slow corners' ensemble means minus the reference's (± the paired standard error), at `lean`'s step and "
            "a third longer (target |Δ| <= 0.02). The longer step held on the panel (5-25 m/s) and was dropped below "
            "5 m/s: `lean-long-step` steps as `lean` there.",
            "",
            table(["impact", "step", "landings", "Rn", "Rt", "RTE"], rows),
            "",
        ]
    parts += [
        "## Also dropped",
        "",
        "- SALib for the Sobol indices: its releases that install beside PlatRock's numpy < 2 fail on current "
        "pandas; `scipy.stats.sobol_indices` computes the same estimators.",
        "- OpenMP threads inside one impact: slower per impact than two impacts side by side, and the answer "
        "changes with the summation order (see performance).",
        "- A fixed angle-dependent noise (sin θ^-p): a better likelihood, a worse 5-fold error (above).",
        "",
    ]
    return "\n".join(parts)


# -- index -------------------------------------------------------------------------------------


def index_page() -> str:
    """The pages and every benchmark script, with the first line of its docstring."""
    import ast

    rows = []
    for script in sorted((ROOT / "benchmarks").glob("*.py")):
        if script.name == "common.py":
            continue
        doc = ast.get_docstring(ast.parse(script.read_text())) or ""
        rows.append([f"`benchmarks/{script.name}`", doc.split("\n")[0]])
    return "\n".join(
        [
            "# rockbounce: the research",
            "",
            "Built by `make docs` from `benchmarks/results/*.json`: rerun a benchmark, then rebuild.",
            "",
            "- [Validation of the shipped surrogate](validation.md): held-out accuracy, intervals, learning curve",
            "- [Performance](performance.md): every rebound model's cost against its error, queries, campaigns",
            "- [Fidelity](fidelity.md): the levels, the ladder, thesis Table 6, slow impacts",
            "- [The embankment in PlatRock](platrock.md)",
            "- [Your embankment](embankment.md): its properties as inputs, screening, adaptive designs",
            "- [Tried and dropped](tried-and-dropped.md)",
            "",
            "## Benchmarks",
            "",
            "Each prints its figures and writes them, with the machine and date, to "
            "`benchmarks/results/`; run by hand (`.venv/bin/python benchmarks/NAME.py --help`). Where a "
            "result records a yardstick, it is the CPU seconds of one fixed workload at the start "
            "(`benchmarks/common.py`): this shared machine's speed changes from day to day, so timings of "
            "different days compare only through it; ratios within one run need no correction.",
            "",
            table(["script", "what"], rows),
            "",
        ]
    )


# -- assembly --------------------------------------------------------------------------------------


def domains_table() -> str:
    """The campaign domains of ``rockbounce.space``, one row per parameter (the README's conventions)."""
    sys.path.insert(0, str(ROOT))
    from rockbounce.space import CAMPAIGN_DOMAINS, EMBANKMENT

    names = list(dict.fromkeys(name for domain in CAMPAIGN_DOMAINS.values() for name in domain))
    derived = {"omega": "from `spin_ratio`", "spin_ratio": "from `omega`"}

    def cell(domain, name):
        if name in domain:
            return f"{domain[name].low:g} – {domain[name].high:g}"
        return derived.get(name) or f"{EMBANKMENT[name].default:g} (the thesis')"

    rows = []
    for name in names:
        parameter = next(domain[name] for domain in CAMPAIGN_DOMAINS.values() if name in domain)
        rows.append(
            [
                f"`{name}`",
                parameter.units,
                *(cell(domain, name) for domain in CAMPAIGN_DOMAINS.values()),
                parameter.long_name,
            ]
        )
    return table(["input", "unit", *(f"`{key}` domain" for key in CAMPAIGN_DOMAINS), "meaning"], rows)


def pages() -> dict[Path, str]:
    validation = load("validation.json")
    table6 = [
        (name, result)
        for name in (
            "thesis_table6.json",
            "thesis_table6_lean.json",
            "thesis_table6_yade_verlet.json",
            "thesis_table6_lean_uniform.json",
            "thesis_table6_fine_zone_1.5.json",
        )
        if (result := load(name))
    ]
    built = {
        DOCS / "index.md": index_page(),
        DOCS / "validation.md": validation_page(
            validation, load("surrogate_fit.json"), load("auxiliary_runs.json"), load("consistency.json")
        ),
        DOCS / "performance.md": performance_page(load("query_speed.json"), load("campaign_scaling.json")),
        DOCS / "fidelity.md": fidelity_page(load("fidelity_ladder.json"), table6, load("slow_impacts.json")),
        DOCS / "platrock.md": platrock_page(load("platrock_embankment.json")),
        DOCS / "embankment.md": embankment_page(load("screening.json"), load("adaptive_design.json")),
        DOCS / "tried-and-dropped.md": tried_page(load("rn_variants.json"), load("input_scaling.json")),
    }
    readme = README.read_text()
    embankment = load("validation_embankment.json")
    readme = replace_block(readme, "accuracy", accuracy_table(validation))
    readme = replace_block(
        readme,
        "embankment-accuracy",
        accuracy_table(embankment) if embankment else "(not scored yet: `benchmarks/validation.py`)",
    )
    built[README] = replace_block(readme, "domains", domains_table())
    return built


def replace_block(text: str, name: str, content: str) -> str:
    """``text`` with what stands between ``<!-- name:start -->`` and ``<!-- name:end -->`` replaced."""
    pattern = re.compile(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"README.md has no <!-- {name}:start --> ... <!-- {name}:end --> block")
    return pattern.sub(lambda match: match.group(1) + content + "\n" + match.group(2), text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a committed page differs from a fresh build")
    args = parser.parse_args()
    stale = []
    for path, text in pages().items():
        text = text.rstrip() + "\n"
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(str(path.relative_to(ROOT)))
        else:
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    if stale:
        print("out of date (run `make docs`): " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
