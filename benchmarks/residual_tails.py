"""The shape of a model's residuals: why its Gaussian intervals are too wide in the core and too narrow in the tails.

Every held-out score of the embankment models so far covers more than 68 % of the runs with the
68 % interval and fewer than 99 % with the 99 % one (``validation_embankment*.json``). This
script asks whether the training runs show the same, without any held-out run: for each learnt
output of a model, the standardised residual of every training run on the output's unbounded
scale, z = (u - mean) / std with the model's own predictive std (noise included), and

* the coverage of the model's own 68, 95 and 99 % intervals of the training runs (in-sample: a
  sparse GP through a few hundred inducing impacts cannot follow a run's own noise, so this is
  close to what new runs of the same inputs would give);
* the quantiles of z against the standard normal's, its skewness and excess kurtosis, and a
  Student-t fitted to it (degrees of freedom, scale): heavy tails have few degrees of freedom,
  and a one-sided tail shows as skewness;
* the simulator's own noise, model-free, from training impacts run again on shifted membrane grids
  (``--replicates``: stores whose impacts repeat the training campaign's): each landing against
  the mean of the other landings of its impact, divided by its pooled std; the same statistics.

Run: ``.venv/bin/python benchmarks/residual_tails.py [--model embankment] [--replicates
data/embankment_train_2.h5 data/embankment_train_2_grazing_grid_*.h5 ...]``.  Writes
``benchmarks/results/residual_tails.json`` and a PNG of the same name (a normal Q-Q plot).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import DATA, RESULTS, machine, write_json
from scipy import stats

from rockbounce.api.query import resolve_model
from rockbounce.dataset import Store
from rockbounce.surrogate.validation import COVERAGE_LEVELS

OUTPUTS = ("Rn", "RTE", "vt_out_ratio", "spin_out_ratio")
PROBABILITIES = (0.005, 0.025, 0.16, 0.84, 0.975, 0.995)
REPLICATES = (
    "embankment_train_2_grazing_grid_1.h5",
    "embankment_train_2_grazing_grid_2.h5",
    "embankment_train_2_grazing_grid_3.h5",
    "embankment_train_2_domain_grid_1.h5",
    "embankment_train_2_domain_grid_2.h5",
    "embankment_train_2_domain_grid_3.h5",
)


def shape(z: np.ndarray) -> dict:
    """Coverage at the normal's central quantiles, quantiles, moments and a Student-t fit of ``z``."""
    z = z[np.isfinite(z)]
    degrees, _, scale = stats.t.fit(z, floc=0.0)
    return {
        "n": int(len(z)),
        "coverage": {
            str(level): float(np.mean(np.abs(z) <= stats.norm.ppf(0.5 + level / 2))) for level in COVERAGE_LEVELS
        },
        "quantiles": {str(p): float(np.quantile(z, p)) for p in PROBABILITIES},
        "normal_quantiles": {str(p): float(stats.norm.ppf(p)) for p in PROBABILITIES},
        "mean": float(np.mean(z)),
        "std": float(np.std(z)),
        "skewness": float(stats.skew(z)),
        "excess_kurtosis": float(stats.kurtosis(z)),
        "student_t": {"degrees_of_freedom": float(degrees), "scale": float(scale)},
        "sorted": np.sort(z).tolist(),
    }


def training_residuals(model, name: str) -> np.ndarray:
    """z of the model's training runs of learnt output ``name`` on its unbounded scale."""
    values = np.asarray(model.training_outputs[name], dtype=np.float64)
    ok = np.isfinite(values)
    mean, std = model.predict_latent(model.inputs[ok], [name])[name]
    return (model.transforms[name].to_unbounded(values[ok]) - mean) / std


def replicate_deviations(campaign: Path, stores: list[Path], name: str) -> np.ndarray:
    """Each landing of a replicated impact minus the mean of its other landings, in units of
    the pooled std of such differences (physical scale): the simulator's noise alone.  A
    replicate store repeats a subset of ``campaign``'s impacts, matched by their inputs."""
    original = Store.open(campaign).dataset()
    parameters = Store.open(campaign).parameters
    key = lambda data, i: tuple(float(data[p].values[i]) for p in parameters)  # noqa: E731
    index = {key(original, i): i for i in range(original.sizes["run"])}
    groups: dict[int, list[float]] = {}
    for path in stores:
        data = Store.open(path).dataset()
        for i in range(data.sizes["run"]):
            run = index.get(key(data, i))
            if run is None or str(data["status"].values[i]) != "ok":
                continue
            group = groups.setdefault(run, [])
            if not group and str(original["status"].values[run]) == "ok":
                group.append(float(original[name].values[run]))
            group.append(float(data[name].values[i]))
    deviations = []
    for values in groups.values():
        values = np.asarray(values)
        if len(values) < 3:
            continue
        others = (values.sum() - values) / (len(values) - 1)
        # var(x - mean of the m - 1 others) = sigma^2 (1 + 1 / (m - 1))
        deviations.extend((values - others) / np.sqrt(1.0 + 1.0 / (len(values) - 1)))
    deviations = np.asarray(deviations)
    return deviations / np.sqrt(np.mean(deviations**2))


def plot(payload: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(OUTPUTS), figsize=(4 * len(OUTPUTS), 4), sharex=True, sharey=True)
    for axis, name in zip(axes, OUTPUTS):
        for label, entry, style in (
            ("training runs (model)", payload["training"][name], "."),
            ("grid landings (simulator)", payload["replicates"].get(name), "x"),
        ):
            if not entry:
                continue
            z = np.asarray(entry["sorted"])
            normal = stats.norm.ppf((np.arange(len(z)) + 0.5) / len(z))
            axis.plot(normal, z, style, ms=3, label=f"{label}, n = {len(z)}")
        axis.plot([-4, 4], [-4, 4], "k:", lw=1)
        axis.set_title(name)
        axis.set_xlabel("standard normal quantile")
    axes[0].set_ylabel("standardised residual")
    axes[0].legend(fontsize=7)
    fig.suptitle("Residuals against a Gaussian: above the line on the right and below it on the left = heavy tails")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="embankment", help="a model file or a shipped model's name")
    parser.add_argument("--campaign", type=Path, default=DATA / "embankment_train_2.h5")
    parser.add_argument("--replicates", type=Path, nargs="*", default=[DATA / name for name in REPLICATES])
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    outputs = [name for name in OUTPUTS if name in model.learnt_outputs]
    payload = {
        "machine": started,
        "model": args.model,
        "training_runs": int(len(model.inputs)),
        "replicate_stores": [path.name for path in args.replicates],
        "training": {name: shape(training_residuals(model, name)) for name in outputs},
        "replicates": {
            name: shape(replicate_deviations(args.campaign, args.replicates, name))
            for name in outputs
            if name in Store.open(args.campaign).dataset()
        },
    }
    for source in ("training", "replicates"):
        for name, entry in payload[source].items():
            print(
                f"{source:>10} {name:>14}: n {entry['n']}, coverage {entry['coverage']}, skew {entry['skewness']:.2f}, "
                f"kurtosis {entry['excess_kurtosis']:.1f}, t dof {entry['student_t']['degrees_of_freedom']:.2f}"
            )
    write_json("residual_tails.json", payload)
    plot(payload, RESULTS / "residual_tails.png")


if __name__ == "__main__":
    main()
