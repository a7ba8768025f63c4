"""Can another GP of Rn close its held-out targets? Model variants on the shipped split.

The shipped Rn GP misses its held-out RMSE target (0.03) at grazing incidence
(``validation.json``, ``holdout_grid_repeats.json``: at 10-30 degrees it misses the five-run
means by more than the runs scatter). Each variant below changes one modelling choice and
is fitted and scored like the shipped one (Matern-5/2 ARD, 3 restarts, seed 0, logit scale,
both noise terms, inputs (log R, log v, angle, omega) scaled to [0, 1] between the domain's bounds):

* ``features``: other inputs, each scaled to [0, 1] over the training runs: (R, v, angle,
  omega) linear, the normal and tangential speeds (1 + v cos under a log: it is 0 at normal
  incidence), the angle warped by log or sqrt;
* ``offset``: logit(Rn) + log(sin angle) is modelled instead, so that Rn ~ vn_out / |v_in| / sin(angle)
  follows the steep rise of Rn at grazing incidence (the mean function a rebound with
  vn_out ~ |v_in| would have);
* ``noise``: the physical noise scaled by sin(angle)^-p (grazing runs trusted less);
* ``local``: a GP trained only on the runs below 45 degrees, scored at 10-30 degrees.

Scores on ``data/campaign_holdout.nc`` (48 runs): RMSE, RMSE at 10-30 degrees, RMSE against
the means of the five grid-shifted runs of each held-out impact (``holdout_repeats.py
--perturb grid``), 95 % coverage (as ``rockbounce validate``: |error| <= 1.96 x the 68 %
half-width), the fitted negative log marginal likelihood (comparable
between variants with the same targets, i.e. the features and noise variants), and the
5-fold RMSE and coverage on the training runs (``kfold_*``). The likelihood and the k-fold
scores use the training runs only: they, not the held-out scores, may choose a variant.

Run: ``.venv/bin/python benchmarks/rn_variants.py``; writes ``benchmarks/results/rn_variants.json``.
"""

from __future__ import annotations


import numpy as np
from common import DATA, machine, write_json

from rockbounce.surrogate import metrics  # (importing rockbounce.surrogate switches JAX to float64)
from rockbounce.surrogate.artifact import LOG_SCALED_INPUTS
from rockbounce.surrogate.scaling import InputScaling, domain_bounds
from rockbounce.surrogate.gp import train
from rockbounce.surrogate.training import read_campaign
from rockbounce.surrogate.transforms import fit_transform
from rockbounce.surrogate.validation import cross_validate

GRAZING = (10.0, 30.0)
FOLDS = 5


VARIANTS = {
    "shipped (log R, log v, angle, omega)": {},
    "features (R, v, angle, omega)": {"features": lambda X: X},
    "features (log R, v sin, v cos, omega)": {
        "features": lambda X: np.column_stack(
            [np.log(X[:, 0]), X[:, 1] * np.sin(np.radians(X[:, 2])), X[:, 1] * np.cos(np.radians(X[:, 2])), X[:, 3]]
        )
    },
    "features (log R, log v sin, log(1 + v cos), omega)": {
        "features": lambda X: np.column_stack(
            [
                np.log(X[:, 0]),
                np.log(X[:, 1] * np.sin(np.radians(X[:, 2]))),
                np.log(X[:, 1] * np.cos(np.radians(X[:, 2])) + 1.0),
                X[:, 3],
            ]
        )
    },
    "features (log R, log v, log angle, omega)": {
        "features": lambda X: np.column_stack([np.log(X[:, 0]), np.log(X[:, 1]), np.log(X[:, 2]), X[:, 3]])
    },
    "features (log R, log v, sqrt angle, omega)": {
        "features": lambda X: np.column_stack([np.log(X[:, 0]), np.log(X[:, 1]), np.sqrt(X[:, 2]), X[:, 3]])
    },
    "offset logit(Rn) + log sin(angle)": {"offset": lambda X: np.log(np.sin(np.radians(X[:, 2])))},
    "noise x sin(angle)^-0.5": {"noise": lambda X: np.sin(np.radians(X[:, 2])) ** -0.5},
    "noise x sin(angle)^-1": {"noise": lambda X: np.sin(np.radians(X[:, 2])) ** -1.0},
    "local: trained below 45 degrees": {"train_below": 45.0},
}


def fit_predict(spec, X, y, Xq):
    """Fit the variant on (X, y); its median and 68 % half-width at Xq, and the fit's report."""
    features = spec.get("features")
    offset = spec.get("offset", lambda X: np.zeros(len(X)))
    noise = spec.get("noise", lambda X: np.ones(len(X)))
    transform = fit_transform("Rn", y)
    u = transform.to_unbounded(y) + offset(X)
    loc, scale = float(np.mean(u)), float(np.std(u))
    if "features" in spec:
        F, Fq = features(X), features(Xq)
        low, high = F.min(axis=0), F.max(axis=0)
        to_unit = lambda F: (F - low) / (high - low)  # noqa: E731
    else:
        F, Fq, to_unit = X, Xq, InputScaling(*domain_bounds(), LOG_SCALED_INPUTS).unit
    gradient = transform.noise_gradient(y) * transform.scale / scale * noise(X)
    process, report = train(
        to_unit(F), (u - loc) / scale, "matern52", 3, np.random.default_rng(0), noise_gradient=gradient
    )
    mean, _ = process.predict(to_unit(Fq), 0.0)
    physical = lambda z: transform.from_unbounded(z * scale + loc - offset(Xq))  # noqa: E731
    median = physical(mean)
    _, std = process.predict(to_unit(Fq), transform.noise_gradient(median) * transform.scale / scale * noise(Xq))
    return median, (physical(mean + std) - physical(mean - std)) / 2.0, process, report


def rmse(error) -> float:
    return float(np.sqrt(np.mean(np.square(error))))


class _Variant:
    """A variant fitted on some runs, in the shape ``surrogate.validation`` cross-validates."""

    def __init__(self, spec, X, y):
        self.spec, self.X, self.y = spec, X, y

    def predict(self, Xq):
        return {"Rn": fit_predict(self.spec, self.X, self.y, Xq)[:2]}


def kfold_scores(spec, X, y) -> dict:
    """RMSE and 95 % coverage of the pooled out-of-fold predictions, FOLDS folds (seed 0, the
    partition ``rockbounce validate`` uses): a score on the training runs alone, so a variant can
    be chosen without the held-out runs."""
    scores = cross_validate(X, {"Rn": y}, FOLDS, 0, lambda X_train, Y_train: _Variant(spec, X_train, Y_train["Rn"]))
    return {"kfold_rmse": scores["Rn"]["rmse"], "kfold_coverage95": scores["Rn"]["coverage95"]}


def score(spec, X, y, Xh, yh, mean5):
    """Fit the variant on (X, y), score it on (Xh, yh), on the five-run means and by k-fold."""
    rows = X[:, 2] < spec.get("train_below", np.inf)
    X, y = X[rows], y[rows]
    median, half_width, process, report = fit_predict(spec, X, y, Xh)
    grazing = (Xh[:, 2] >= GRAZING[0]) & (Xh[:, 2] <= GRAZING[1])
    result = {
        "n_train": int(len(X)),
        "rmse_grazing": rmse(median[grazing] - yh[grazing]),
        "rmse_grazing_vs_five_run_means": rmse(median[grazing] - mean5[grazing]),
        "lengthscales": process.hyperparameters.lengthscales.tolist(),
        "negative_log_likelihood": float(np.min(report.negative_log_likelihood)),
    }
    if "train_below" not in spec:  # a local model answers only at grazing incidence
        result.update(
            rmse=rmse(median - yh),
            rmse_vs_five_run_means=rmse(median - mean5),
            coverage95=metrics(yh, median, half_width)["coverage95"],
            **kfold_scores(spec, X, y),
        )
    return result


def main() -> None:
    X, Y, _ = read_campaign(DATA / "campaign_train.nc")
    Xh, Yh, _ = read_campaign(DATA / "campaign_holdout.nc")
    repeats = [Yh["Rn"]] + [read_campaign(DATA / f"campaign_holdout_grid_{k}.nc")[1]["Rn"] for k in range(1, 5)]
    mean5 = np.mean(repeats, axis=0)
    results = {}
    for name, spec in VARIANTS.items():
        results[name] = score(spec, X, Y["Rn"], Xh, Yh["Rn"], mean5)
        print(name, {k: round(v, 4) for k, v in results[name].items() if isinstance(v, float)}, flush=True)
    write_json(
        "rn_variants.json",
        {"machine": machine(), "n_holdout": int(len(Xh)), "grazing_deg": list(GRAZING), "variants": results},
    )


if __name__ == "__main__":
    main()
