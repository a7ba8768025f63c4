"""Every rebound model: cost per rebound against held-out error, on one chart.

The YADE levels (the fidelity ladder's named levels, error = RMSE to its reference over the
panel; cost = their median wall time in ``level_cost.json``, measured side by side, where it has the
level, else the ladder's single runs, measured on different days), the shipped GP and its learning curve (``surrogate_fit.json``), a 1-NN look-up in the
campaign, constant coefficients and PlatRock's Bourrier model fitted to the same runs. The
error of a model fitted on runs is the worst of its held-out RMSE of Rn and of RTE on the
shipped held-out campaigns; costs are seconds per rebound: YADE's median wall time per impact,
the GP's and the 1-NN's batched queries (``query_speed.json``), the constant's and Bourrier's
vectorised formulas timed here.

Run: ``.venv/bin/python benchmarks/cost_vs_error.py``
Writes ``benchmarks/results/cost_vs_error.json`` and ``cost_vs_error.png``.
"""

from __future__ import annotations

import json
import math
import statistics

import numpy as np
from common import DATA, RESULTS, best_of, domain_queries, machine, write_json

from rockbounce.api.query import default_model_path, resolve_model
from rockbounce.shipped import SHIPPED_HOLDOUTS, SHIPPED_TRAINING
from rockbounce.surrogate import ConstantBaseline, NearestNeighbourBaseline
from rockbounce.surrogate import holdout as score
from rockbounce.surrogate.baselines import BourrierBaseline
from rockbounce.surrogate.training import read_campaigns

ERROR_OUTPUTS = ("Rn", "RTE")  # a model's error: the worst of their RMSEs
NAMED_LEVELS = ("thesis", "lean-uniform", "lean", "lean-long-step", "smoke")
TIMING_QUERIES = 100_000
ROOT = DATA.parent


def load(name: str) -> dict | None:
    path = RESULTS / name
    return json.loads(path.read_text()) if path.exists() else None


def worst_rmse(scores: dict) -> float:
    values = [scores[name]["rmse"] for name in ERROR_OUTPUTS if name in scores and scores[name]["rmse"] is not None]
    return max(values) if values else math.nan


def ladder_points(ladder: dict, side_by_side: dict | None) -> tuple[list[dict], float]:
    """The named levels' (cost, error) and the reference's cost; a level's cost from
    ``side_by_side`` (``level_cost.json``'s variants) where it has it."""
    variants = (side_by_side or {}).get("variants", {})
    reference = next(level for level in ladder["levels"] if level["name"] == ladder["reference"])
    impact = lambda case: (case["radius"], case["velocity"], case["angle"], case["omega"])  # noqa: E731
    references = {impact(case): case for case in reference["cases"]}
    points = []
    for level in ladder["levels"]:
        if level["name"] not in NAMED_LEVELS or not level["cases"]:
            continue
        extrapolated = any(case.get("extrapolated") for case in level["cases"])
        rmses = []
        for name in ERROR_OUTPUTS:
            deltas = [
                case[name] - references[impact(case)][name]
                for case in level["cases"]
                if impact(case) in references
                and case["status"] == "ok"
                and case.get(name) is not None
                and references[impact(case)].get(name) is not None
            ]
            if deltas:
                rmses.append(math.sqrt(sum(d * d for d in deltas) / len(deltas)))
        measured = variants.get(level["name"])
        points.append(
            {
                "family": "YADE",
                "label": level["name"],
                "cost": measured["median_wall_time"]
                if measured
                else statistics.median(case["wall_time"] for case in level["cases"]),
                "cost_source": "level_cost.json" if measured else "fidelity_ladder.json",
                "error": math.nan if extrapolated else max(rmses, default=math.nan),
                "extrapolated": extrapolated,
            }
        )
    return points, statistics.median(case["wall_time"] for case in reference["cases"])


def per_query(speed: dict, method: str) -> float:
    entries = speed["batched"][method]
    size = max(entries, key=int)
    return entries[size]["seconds"] / int(size)


def main() -> None:
    ladder, speed, fit_curve = load("fidelity_ladder.json"), load("query_speed.json"), load("surrogate_fit.json")
    x, y, _ = read_campaigns([ROOT / path for path in SHIPPED_TRAINING])
    xh, yh, _ = read_campaigns([ROOT / path for path in SHIPPED_HOLDOUTS])
    model = resolve_model(default_model_path())
    bourrier = BourrierBaseline(x, y)
    scores = {
        "gp": score(model, xh, {name: v for name, v in yh.items() if name in model.learnt_outputs}),
        "nearest": score(NearestNeighbourBaseline(x, y), xh, yh),
        "constant": score(ConstantBaseline(x, y), xh, yh),
        "bourrier": score(bourrier, xh, yh),
    }
    queries = domain_queries(TIMING_QUERIES)
    costs = {
        "constant": best_of(lambda: np.broadcast_to(np.float64(0.3), (10 * TIMING_QUERIES,)).copy(), 5)
        / (10 * TIMING_QUERIES),
        "bourrier": best_of(lambda: bourrier.predict(queries)) / TIMING_QUERIES,
    }
    if speed:
        costs["gp"] = per_query(speed, "Surrogate.predict_mean (Rn)")
        costs["nearest"] = per_query(speed, "cKDTree 1-NN (Rn)")
    labels = {
        "gp": "GP (the shipped model)",
        "nearest": "1-NN look-up",
        "constant": "constant coefficients",
        "bourrier": "PlatRock Bourrier (fitted)",
    }
    points = [
        {"family": key, "label": label, "cost": costs.get(key, math.nan), "error": worst_rmse(scores[key])}
        for key, label in labels.items()
    ]
    reference_cost = math.nan
    if ladder:
        yade, reference_cost = ladder_points(ladder, load("level_cost.json"))
        points += yade
    if fit_curve:
        for entry in fit_curve["learning_curve"]:
            points.append(
                {
                    "family": "GP curve",
                    "label": f"n={entry['n_train']}",
                    "cost": costs.get("gp", math.nan),
                    "error": worst_rmse(entry["holdout"]),
                }
            )
    payload = {
        "machine": machine(),
        "error_outputs": list(ERROR_OUTPUTS),
        "points": points,
        "reference_cost": reference_cost,
        "holdout_runs": len(xh),
        "training_runs": len(x),
        "bourrier_parameters": bourrier.parameters,
        "scores": scores,
    }
    for point in points:
        print(f"{point['family']:10s} {point['label']:28s} cost {point['cost']:.3g} s  error {point['error']:.3g}")
    write_json("cost_vs_error.json", payload)
    plot(payload)


STYLE = {
    "YADE": ("o", "tab:blue"),
    "gp": ("*", "tab:orange"),
    "GP curve": ("s", "tab:orange"),
    "nearest": ("D", "tab:green"),
    "constant": ("P", "tab:grey"),
    "bourrier": ("X", "tab:red"),
}


def plot(payload: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 5.5))
    measured = [p for p in payload["points"] if math.isfinite(p["cost"]) and math.isfinite(p["error"])]
    top = 1.5 * max(p["error"] for p in measured)
    for family, (marker, colour) in STYLE.items():
        mine = [p for p in payload["points"] if p["family"] == family and math.isfinite(p["cost"])]
        for p in mine:
            error = p["error"] if math.isfinite(p["error"]) else top
            ax.scatter(
                [p["cost"]],
                [error],
                marker="^" if not math.isfinite(p["error"]) else marker,
                color=colour,
                s=90 if marker == "*" else 45,
                zorder=3,
            )
            if family != "GP curve" or p is mine[0]:
                ax.annotate(
                    p["label"] + (" (time extrapolated)" if not math.isfinite(p["error"]) else ""),
                    (p["cost"], error),
                    textcoords="offset points",
                    xytext=(5, 4),
                    fontsize=7,
                )
    if math.isfinite(payload["reference_cost"]):
        ax.axvline(payload["reference_cost"], color="tab:blue", linestyle=":", linewidth=1)
        ax.annotate("YADE reference", (payload["reference_cost"], top), fontsize=7, rotation=90, va="top")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("cost per rebound [s] (log)")
    ax.set_ylabel(f"error: worst RMSE of {', '.join(payload['error_outputs'])} [-] (log)")
    ax.set_title(f"Rebound models: cost against error ({payload['machine']['date'][:10]})", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = RESULTS / "cost_vs_error.png"
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
