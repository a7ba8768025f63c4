"""Which normal quantity should the embankment model learn: Rn itself, or vn_out / |v_in| with Rn derived?

The shipped embankment model learns Rn = |vn_out / vn_in| and misses its held-out targets at
grazing incidence (``validation_embankment_model2.json``): Rn divides by the small normal speed
|v_in| sin(angle), so its runs scatter most where the GP has least to go on, and its logit
bounds it below 1 where grazing runs exceed 1.  vn_out / |v_in| (``vn_out_ratio``) is bounded,
small and smooth at grazing angles (it is Rn sin(angle)); Rn = vn_out_ratio / sin(angle) is then
derived, as Rt is from vt_out_ratio.

Both variants are fitted like the shipped model (sparse GPs through ``--inducing`` points, 3
starts, seed 0) with the other outputs of a consistent query (vt_out_ratio, omega_out, RTE), on
the embankment domain's training campaign only: its last ``--test`` ok runs in run order are
scored, the ones before them train.  Neither held-out campaign is read (``embankment_holdout_2``
stays untouched for the next shipped model; this split may choose the variant).

Scores: Rn and vn_out_ratio from the surrogate (RMSE, Q2, coverage of the model's own 68/95/99 %
intervals), Rn's RMSE per quarter of the angle range, and Rn of ``rockbounce.predict``'s
consistent state (its energy kept inside RTE's 95 % interval: what the constraint costs).

Run: ``.venv/bin/python benchmarks/rn_parametrisation.py``; writes
``benchmarks/results/rn_parametrisation.json``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import DATA, machine, write_json

import rockbounce
from rockbounce.space import EMBANKMENT_DOMAIN
from rockbounce.surrogate import fit
from rockbounce.surrogate.training import read_campaign
from rockbounce.surrogate.validation import COVERAGE_LEVELS, metrics

SHARED = ("vt_out_ratio", "omega_out", "RTE")
VARIANTS = {"Rn learnt": "Rn", "vn_out_ratio learnt, Rn derived": "vn_out_ratio"}


def split_parser(description: str) -> argparse.ArgumentParser:
    """The options of a comparison on the training campaign's own split (this script's and the other
    comparisons' that import it): the campaign, how many last runs are scored, the sparse GP's fit."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--campaign", default=str(DATA / "embankment_train.nc"))
    parser.add_argument("--test", type=int, default=300, help="the last ok runs, in run order, scored")
    parser.add_argument("--inducing", type=int, default=400)
    parser.add_argument("--restarts", type=int, default=3)
    return parser


def parse_arguments() -> argparse.Namespace:
    return split_parser(__doc__.splitlines()[0]).parse_args()


def angle_quarters(angle: np.ndarray) -> tuple[list[list[float]], np.ndarray]:
    """The edges of the four quarters of the domain's angle range and each run's quarter (0-3)."""
    low, high = EMBANKMENT_DOMAIN["angle"].low, EMBANKMENT_DOMAIN["angle"].high
    edges = np.linspace(low, high, 5)
    quarter = np.clip(np.searchsorted(edges, angle, side="right") - 1, 0, 3)
    return [[float(edges[q]), float(edges[q + 1])] for q in range(4)], quarter


def consistent_rn(model, x: np.ndarray, input_names: tuple[str, ...]) -> np.ndarray:
    """Rn of ``rockbounce.predict``'s consistent state at the runs ``x`` (the spin given as omega)."""
    columns = {name: x[:, k] for k, name in enumerate(input_names)}
    omega = columns["spin_ratio"] * columns["velocity"] / columns["radius"]
    properties = {
        name: values for name, values in columns.items() if name not in ("radius", "velocity", "angle", "spin_ratio")
    }
    answer = rockbounce.predict(
        columns["radius"], columns["velocity"], columns["angle"], omega, model=model, outputs=("Rn",), **properties
    )
    return np.asarray(answer["Rn"])


def main() -> None:
    args = parse_arguments()
    started = machine()
    x, y, provenance = read_campaign(args.campaign)
    y["vn_out_ratio"] = read_campaign(args.campaign, normal="vn_out_ratio")[1]["vn_out_ratio"]
    input_names = tuple(provenance["input_names"])
    n_train = len(x) - args.test
    train, test = slice(0, n_train), slice(n_train, len(x))
    edges, quarter = angle_quarters(x[test, input_names.index("angle")])
    rows = {}
    for label, normal in VARIANTS.items():
        start = time.perf_counter()
        model = fit(
            x[train],
            {name: y[name][train] for name in (normal,) + SHARED},
            restarts=args.restarts,
            seed=0,
            inducing_points=args.inducing,
            input_names=input_names,
        )
        seconds = time.perf_counter() - start
        scored = ("Rn", "vn_out_ratio") if normal == "vn_out_ratio" else ("Rn",)
        prediction = model.predict(x[test], scored)
        intervals = model.predict_intervals(x[test], COVERAGE_LEVELS, scored)
        scores = {name: metrics(y[name][test], *prediction[name], intervals[name]) for name in scored}
        error = prediction["Rn"][0] - y["Rn"][test]
        state = consistent_rn(model, x[test], input_names)
        rows[label] = {
            "learnt": normal,
            "fit_seconds": seconds,
            "scores": scores,
            "rn_rmse_by_angle_quarter": [float(np.sqrt(np.mean(error[quarter == q] ** 2))) for q in range(4)],
            "consistent_rn_rmse": float(np.sqrt(np.mean((state - y["Rn"][test]) ** 2))),
        }
        print(
            f"{label:32s}: fit {seconds:5.0f} s, Rn RMSE {scores['Rn']['rmse']:.4f} Q2 {scores['Rn']['q2']:.3f} "
            f"cov68/95/99 {scores['Rn']['coverage68']:.3f}/{scores['Rn']['coverage95']:.3f}/"
            f"{scores['Rn']['coverage99']:.3f}; by angle quarter "
            + " ".join(f"{value:.4f}" for value in rows[label]["rn_rmse_by_angle_quarter"])
            + f"; consistent Rn RMSE {rows[label]['consistent_rn_rmse']:.4f}",
            flush=True,
        )
    write_json(
        "rn_parametrisation.json",
        {
            "machine": started,
            "settings": vars(args),
            "campaign": provenance["campaign"],
            "n_train": n_train,
            "n_test": args.test,
            "angle_quarters_deg": edges,
            "test_runs_per_quarter": [int(np.sum(quarter == q)) for q in range(4)],
            "variants": rows,
        },
    )


if __name__ == "__main__":
    main()
