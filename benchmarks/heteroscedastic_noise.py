"""Does noise that depends on the inputs bring the model's own intervals to their nominal coverage?

The shipped embankment model's intervals are too wide in the core and too narrow in the tails
(``validation_embankment_model2.json``: 68 % and 99 % coverages off by more than 0.03): each GP has one
physical noise, while the simulator's scatter depends on the impact (grid repeats: larger at
grazing angles, ``train_grid_repeats.json``).  Here the Rn GP's physical noise standard deviation
becomes ``physical_noise * exp(beta . (x - 1/2))`` on the GP's [0, 1] inputs ``x``: a log-linear
heteroscedastic likelihood whose slopes ``beta`` (one per input, bounded by ``--slope-bound``) are
fitted together with the other hyperparameters by the same evidence lower bound of the sparse GP
the package trains (``surrogate.gp``), from the homoscedastic optimum (beta = 0), so the bound can
only rise.  Its intervals are the latent Gaussian's quantiles mapped through the output's
transform, as the package's (``Surrogate.predict_intervals``).

Both fits use the embankment training campaign only, split as ``rn_parametrisation.py``: its
last ``--test`` ok runs in run order are scored, the ones before train.  No held-out campaign is read.

Run: ``.venv/bin/python benchmarks/heteroscedastic_noise.py``; writes
``benchmarks/results/heteroscedastic_noise.json``.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
from common import machine, write_json
from rn_parametrisation import angle_quarters, split_parser
from scipy.special import ndtri

from rockbounce.surrogate import fit
from rockbounce.surrogate.gp import _bounds, _elbo_arguments, _negative_elbo
from rockbounce.surrogate.process import Hyperparameters, SparseGaussianProcess
from rockbounce.surrogate.training import read_campaign
from rockbounce.surrogate.validation import COVERAGE_LEVELS, metrics

OUTPUT = "Rn"


def parse_arguments() -> argparse.Namespace:
    parser = split_parser(__doc__.splitlines()[0])
    parser.add_argument("--slope-bound", type=float, default=6.0, help="|beta_k| at most this")
    return parser.parse_args()


def heteroscedastic_fit(process, x01, z, gradient, kernel, slope_bound):
    """The hyperparameters and slopes maximising the bound with the physical noise std scaled by
    exp(beta . (x01 - 1/2)), from ``process``'s optimum: (Hyperparameters, beta, -bound before, -bound after)."""
    inducing, x, zz, g, mask = _elbo_arguments(process.x, x01, z, gradient)
    centred = x - 0.5

    def objective(parameters):
        theta, beta = parameters[: -x.shape[1]], parameters[-x.shape[1] :]
        return _negative_elbo(theta, inducing, x, zz, g * jnp.exp(centred @ beta), mask, kernel)

    value_and_grad = jax.jit(jax.value_and_grad(objective))

    def wrapped(parameters):
        value, grad = value_and_grad(jnp.asarray(parameters))
        return float(value), np.asarray(grad, dtype=np.float64)

    start = np.concatenate([process.hyperparameters.to_log(), np.zeros(x01.shape[1])])
    before = wrapped(start)[0]
    bounds = _bounds(x01.shape[1]) + [(-slope_bound, slope_bound)] * x01.shape[1]
    result = scipy.optimize.minimize(wrapped, start, jac=True, method="L-BFGS-B", bounds=bounds)
    theta, beta = result.x[: -x01.shape[1]], result.x[-x01.shape[1] :]
    return Hyperparameters.from_log(theta), beta, before, float(result.fun)


def scores_of(y_true, transform, u_mean, u_std) -> dict:
    """metrics() with the intervals of the latent N(u_mean, u_std) mapped through ``transform``."""
    intervals = {}
    for level in COVERAGE_LEVELS:
        half = ndtri(0.5 + level / 2) * u_std
        intervals[level] = (transform.from_unbounded(u_mean - half), transform.from_unbounded(u_mean + half))
    median = transform.from_unbounded(u_mean)
    std = 0.5 * (transform.from_unbounded(u_mean + u_std) - transform.from_unbounded(u_mean - u_std))
    return metrics(y_true, median, std, intervals)


def latent(process, transform, x01, factor):
    """Mean and std of a new run on the unbounded scale; the physical noise at the predicted median
    times ``factor`` (its heteroscedastic scaling at the queries, 1: homoscedastic)."""
    z_mean, _ = process.predict(x01, 0.0)
    median = transform.from_unbounded(transform.unstandardise(z_mean))
    _, z_std = process.predict(x01, transform.noise_gradient(median) * factor)
    return transform.unstandardise(z_mean), transform.scale * z_std


def main() -> None:
    args = parse_arguments()
    started = machine()
    x, y, provenance = read_campaign(args.campaign)
    input_names = tuple(provenance["input_names"])
    n_train = len(x) - args.test
    train, test = slice(0, n_train), slice(n_train, len(x))
    _, quarter = angle_quarters(x[test, input_names.index("angle")])
    clock = time.perf_counter()
    model = fit(
        x[train],
        {OUTPUT: y[OUTPUT][train]},
        restarts=args.restarts,
        inducing_points=args.inducing,
        input_names=input_names,
    )
    homoscedastic_seconds = time.perf_counter() - clock
    process, transform = model.processes[OUTPUT], model.transforms[OUTPUT]
    x01 = model.scaling.unit(x)
    keep = model.trained[OUTPUT]
    z = transform.standardise(transform.to_unbounded(y[OUTPUT][train][keep]))
    gradient = transform.noise_gradient(y[OUTPUT][train][keep])
    clock = time.perf_counter()
    hyperparameters, beta, before, after = heteroscedastic_fit(
        process, x01[train][keep], z, gradient, model.kernel, args.slope_bound
    )
    heteroscedastic_seconds = time.perf_counter() - clock
    factor_train = np.exp((x01[train][keep] - 0.5) @ beta)
    varying = SparseGaussianProcess(
        x01[train][keep], z, model.kernel, hyperparameters, process.x, gradient * factor_train
    )
    rows = {}
    for label, gp, factor in (
        ("homoscedastic", process, np.ones(args.test)),
        ("log-linear heteroscedastic", varying, np.exp((x01[test] - 0.5) @ beta)),
    ):
        u_mean, u_std = latent(gp, transform, x01[test], factor)
        by_quarter = [
            scores_of(y[OUTPUT][test][quarter == q], transform, u_mean[quarter == q], u_std[quarter == q])
            for q in range(4)
        ]
        rows[label] = {
            "scores": scores_of(y[OUTPUT][test], transform, u_mean, u_std),
            "by_angle_quarter": by_quarter,
            "physical_noise": gp.hyperparameters.physical_noise * transform.spread,
            "noise_factor_at_test_runs": [float(np.min(factor)), float(np.median(factor)), float(np.max(factor))],
        }
        s = rows[label]["scores"]
        print(
            f"{label:28s} RMSE {s['rmse']:.4f} cov68/95/99 {s['coverage68']:.3f}/{s['coverage95']:.3f}/"
            f"{s['coverage99']:.3f}",
            flush=True,
        )
    write_json(
        "heteroscedastic_noise.json",
        {
            "machine": started,
            "settings": vars(args),
            "campaign": provenance["campaign"],
            "output": OUTPUT,
            "n_train": n_train,
            "n_test": args.test,
            "input_names": list(input_names),
            "slopes": dict(zip(input_names, map(float, beta))),
            "negative_bound": {"homoscedastic optimum": before, "heteroscedastic optimum": after},
            "fit_seconds": {"homoscedastic": homoscedastic_seconds, "heteroscedastic slopes": heteroscedastic_seconds},
            "target": "every coverage within 0.03 of its nominal level",
            "variants": rows,
        },
    )


if __name__ == "__main__":
    main()
