"""Surrogate fit time, learning curve, and scikit-learn's GPR as a peer.

* fit time of the JAX GP (all learnt outputs, 3 restarts) for n = 50, 100, 200, 400
  training runs: the real campaign's runs while there are enough of them, then
  synthetic inputs with an analytic response (marked ``synthetic``) — fit time
  depends on n, not on the values;
* learning curve: held-out RMSE of Rn, vt_out_ratio and RTE against the number of
  training runs (the first n of the training campaign in run order, and each whole design
  batch) and against the CPU-hours of YADE simulation those runs cost, then with the
  campaigns of replicates pooled (the shipped model's training runs);
* scikit-learn's GaussianProcessRegressor (ARD Matern 5/2 + white noise, same
  transformed targets, same input scaling, same split: every training run) for accuracy and time.

Held-out: the campaigns ``rockbounce validate`` pools (``cli.SHIPPED_HOLDOUTS``).

Run: ``.venv/bin/python benchmarks/surrogate_fit.py [--train campaign.nc [replicates.nc ...]] [--holdout ...]``
Writes ``benchmarks/results/surrogate_fit.json`` and ``surrogate_fit.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from common import DATA, RESULTS, learning_curve_sizes, machine, wall_times_and_batch_ends, write_json

from rockbounce.cli import SHIPPED_HOLDOUTS, SHIPPED_TRAINING
from rockbounce.surrogate import fit, holdout
from rockbounce.surrogate.process import replicate_groups
from rockbounce.surrogate.artifact import LOG_SCALED_INPUTS
from rockbounce.surrogate.scaling import InputScaling, domain_bounds
from rockbounce.surrogate.training import read_campaign, read_campaigns
from rockbounce.surrogate.transforms import fit_transform

TARGETS = ("Rn", "vt_out_ratio", "RTE")


def synthetic(n: int, seed: int) -> tuple[np.ndarray, dict]:
    rng = np.random.default_rng(seed)
    low, high = domain_bounds()
    x = low + (high - low) * rng.random((n, 4))
    u = (x - low) / (high - low)
    rn = 0.1 + 0.3 * u[:, 0] * (1 - u[:, 1]) + 0.05 * np.sin(3 * u[:, 2])
    return x, {
        "Rn": rn,
        "vt_out_ratio": 0.6 * np.cos(np.radians(x[:, 2])) + 0.01 * u[:, 3],
        "RTE": np.clip(rn**2 + 0.3 * (1 - u[:, 2]), 0.01, 0.99),
    }


def sklearn_peer(x_train, y_train, x_test, y_test) -> dict:
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    unit = InputScaling(*domain_bounds(), LOG_SCALED_INPUTS).unit  # the inputs as our GPs see them
    scores = {}
    total = 0.0
    for name in TARGETS:
        keep = np.isfinite(y_train[name])
        transform = fit_transform(name, y_train[name][keep])
        z = transform.to_unbounded(y_train[name][keep])
        loc, scale = z.mean(), z.std() or 1.0
        kernel = ConstantKernel(1.0) * Matern(length_scale=np.ones(4), nu=2.5) + WhiteKernel(1e-3)
        gpr = GaussianProcessRegressor(kernel, n_restarts_optimizer=2, random_state=0, normalize_y=False)
        start = time.perf_counter()
        gpr.fit(unit(x_train[keep]), (z - loc) / scale)
        total += time.perf_counter() - start
        mean = transform.from_unbounded(gpr.predict(unit(x_test)) * scale + loc)
        truth = y_test[name]
        ok = np.isfinite(truth)
        scores[name] = {"rmse": float(np.sqrt(np.mean((mean[ok] - truth[ok]) ** 2)))}
    return {"fit_time_s": total, "holdout": scores}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--train",
        nargs="+",
        default=[str(DATA.parent / path) for path in SHIPPED_TRAINING],
        help="the learning curve's campaign, then campaigns of its replicates (pooled at the end)",
    )
    parser.add_argument("--holdout", nargs="+", default=[str(DATA.parent / path) for path in SHIPPED_HOLDOUTS])
    args = parser.parse_args()
    x, y, _ = read_campaign(args.train[0])
    xh, yh, _ = read_campaigns(args.holdout)
    cpu, batch_ends = wall_times_and_batch_ends(args.train[0])

    timing = []
    for n in (50, 100, 200, 400):
        is_synthetic = n > len(x)
        xs, ys = synthetic(n, n) if is_synthetic else (x[:n], {k: v[:n] for k, v in y.items()})
        start = time.perf_counter()
        fit(xs, ys, restarts=3, seed=0)
        timing.append(
            {"n": n, "outputs": len(ys), "fit_time_s": time.perf_counter() - start, "synthetic": is_synthetic}
        )
        print(timing[-1], flush=True)

    curve = []
    sizes = learning_curve_sizes(batch_ends, len(x))
    for n in sizes:
        model = fit(x[:n], {k: v[:n] for k, v in y.items()}, restarts=3, seed=0)
        scores = holdout(model, xh, yh)
        curve.append(
            {
                "n_train": n,
                "cpu_hours": float(cpu[:n].sum() / 3600),
                "holdout": {k: scores[k] for k in TARGETS if k in scores},
            }
        )
        print(n, {k: round(v["rmse"], 4) for k, v in curve[-1]["holdout"].items()}, flush=True)

    replicated = len(args.train) > 1
    if replicated:  # every campaign pooled: the same impacts, some run again
        x, y, _ = read_campaigns(args.train)
    start = time.perf_counter()
    model = fit(x, {k: y[k] for k in TARGETS}, restarts=3, seed=0)
    ours_time = time.perf_counter() - start
    ours = holdout(model, xh, yh)
    with_replicates = (
        None
        if not replicated
        else {
            "runs": len(x),
            "distinct_impacts": int(len(replicate_groups(x)[0])),
            "cpu_hours": sum(float(wall_times_and_batch_ends(path)[0].sum()) for path in args.train) / 3600,
            "holdout": {k: ours[k] for k in TARGETS},
        }
    )
    print("with replicates", with_replicates, flush=True)
    peer = sklearn_peer(x, y, xh, yh)
    comparison = {
        "n_train": len(x),
        "n_holdout": len(xh),
        "rockbounce": {"fit_time_s": ours_time, "holdout": {k: {"rmse": ours[k]["rmse"]} for k in TARGETS}},
        "sklearn": peer,
    }
    print(comparison, flush=True)
    payload = {
        "machine": machine(),
        "training_campaigns": [Path(path).name for path in args.train],
        "holdout_campaigns": [Path(path).name for path in args.holdout],
        "fit_time": timing,
        "learning_curve": curve,
        "with_replicates": with_replicates,
        "sklearn_comparison": comparison,
    }
    write_json("surrogate_fit.json", payload)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    for name in TARGETS:
        rmse = [c["holdout"][name]["rmse"] for c in curve]
        (line,) = left.plot([c["n_train"] for c in curve], rmse, "o-", label=name)
        right.plot([c["cpu_hours"] for c in curve], rmse, "o-", label=name)
        if with_replicates is not None:
            replicated = with_replicates["holdout"][name]["rmse"]
            left.plot(with_replicates["distinct_impacts"], replicated, "*", ms=11, color=line.get_color())
            right.plot(with_replicates["cpu_hours"], replicated, "*", ms=11, color=line.get_color())
    left.set_xlabel("training runs [-]")
    right.set_xlabel("YADE CPU time of the training runs [h]")
    for ax in (left, right):
        ax.set_ylabel("held-out RMSE [-]")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend()
    stars = ", ★ with the replicates" if with_replicates is not None else ""
    fig.suptitle(f"Learning curve of the GP surrogate ({len(xh)} held-out runs{stars}, {machine()['date'][:10]})")
    fig.tight_layout()
    fig.savefig(RESULTS / "surrogate_fit.png", dpi=120)
    print(f"wrote {RESULTS / 'surrogate_fit.png'}")


if __name__ == "__main__":
    main()
