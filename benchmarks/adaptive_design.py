"""Adaptive (IMSE) against plain Latin-hypercube extension: learning curves at equal budgets.

Both arms start from the same Latin hypercube of ``--base`` impacts at the default level and
grow by ``--batches`` batches of ``--batch`` impacts: one by space-filling extension
(``campaign run --extend``), one by the batch that most reduces the integrated predictive
variance of GPs fitted on its own runs (``--extend --adaptive``).  After every batch each arm's
surrogate is fitted on its ok runs and scored on one held-out campaign that neither arm used
(``data/campaign_holdout_seed4.nc``, from its own hypercube): held-out RMSE of Rn, vt_out/|v_in|
and RTE against runs and CPU-hours.  Target: the adaptive curve reaches the LHS curve's final
RMSE with <= 60 % of its runs.

Run: ``.venv/bin/python benchmarks/adaptive_design.py [--base 24] [--batch 16] [--batches 3]``
Stores: ``data/adaptive_lhs.h5`` and ``data/adaptive_imse.h5`` (they resume).
Writes ``benchmarks/results/adaptive_design.json`` and ``.png``.
"""

from __future__ import annotations

import argparse
import shutil

from common import DATA, machine, write_json

from rockbounce.campaign import run_campaign
from rockbounce.dataset import Store
from rockbounce.surrogate import fit, holdout
from rockbounce.surrogate.training import read_campaign

HOLDOUT = DATA / "campaign_holdout_seed4.nc"
ARMS = {"lhs": False, "adaptive-imse": True}
OUTPUTS = ("Rn", "vt_out_ratio", "RTE")
SEED = 11
TARGET_FRACTION = 0.6


def score(path, x_holdout, y_holdout) -> dict:
    X, Y, provenance = read_campaign(path)
    model = fit(X, {name: Y[name] for name in OUTPUTS}, restarts=2, seed=0)
    scores = holdout(model, x_holdout, {name: y_holdout[name] for name in OUTPUTS})
    return {
        "runs": int(len(X)),
        "cpu_hours": provenance["cpu_time_ok_s"] / 3600.0,
        **{name: scores[name]["rmse"] for name in OUTPUTS},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--base", type=int, default=24)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--batches", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    x_holdout, y_holdout, _ = read_campaign(HOLDOUT)
    stores = {arm: DATA / f"adaptive_{arm.split('-')[-1]}.h5" for arm in ARMS}
    base = stores["lhs"]
    if not base.exists() or len(Store.open(base)) == args.base:  # create the base, or finish its runs
        run_campaign(base, n=args.base, seed=SEED, workers=args.workers, progress=False)
    if not stores["adaptive-imse"].exists():  # the same base runs, copied before either arm extends
        if len(Store.open(base)) != args.base:
            raise SystemExit(f"{base} has already grown past its base: remove both stores to start again")
        shutil.copyfile(base, stores["adaptive-imse"])
    curves = {arm: [] for arm in ARMS}
    for arm, adaptive in ARMS.items():
        for batch in range(args.batches + 1):
            size = args.base + batch * args.batch
            if batch and len(Store.open(stores[arm])) < size:
                run_campaign(stores[arm], extend=args.batch, adaptive=adaptive, workers=args.workers, progress=False)
            point = score(stores[arm], x_holdout, y_holdout)
            curves[arm].append(point)
            print(arm, point, flush=True)
    final = curves["lhs"][-1]
    reached = {}
    for name in OUTPUTS:
        hit = next((p["runs"] for p in curves["adaptive-imse"] if p[name] <= final[name]), None)
        reached[name] = {
            "lhs_final_rmse": final[name],
            "lhs_final_runs": final["runs"],
            "adaptive_runs_to_reach_it": hit,
            "fraction": None if hit is None else hit / final["runs"],
            "target_met": hit is not None and hit / final["runs"] <= TARGET_FRACTION,
        }
    payload = {
        "machine": machine(),
        "holdout": HOLDOUT.name,
        "n_holdout": int(len(x_holdout)),
        "base": args.base,
        "batch": args.batch,
        "batches": args.batches,
        "seed": SEED,
        "stores": {a: p.name for a, p in stores.items()},
        "curves": curves,
        "reached": reached,
        "target_fraction": TARGET_FRACTION,
    }
    for name, entry in reached.items():
        print(name, entry)
    path = write_json("adaptive_design.json", payload)
    plot(payload, path.with_suffix(".png"))


def plot(payload, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(OUTPUTS), figsize=(15, 4.5))
    for ax, name in zip(axes, OUTPUTS):
        for arm, style in zip(ARMS, ("-o", "-s")):
            points = payload["curves"][arm]
            ax.plot([p["runs"] for p in points], [p[name] for p in points], style, label=arm)
        ax.set_xlabel("training runs")
        ax.set_ylabel(f"held-out RMSE of {name}")
        ax.set_title(f"{name} ({payload['n_holdout']} held-out runs)")
    axes[0].legend()
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
