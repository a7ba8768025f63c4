"""Fewer kernel centres for the means: can a GP's mean be summed over fewer impacts than it has?

A batched mean costs one kernel correlation per inducing impact of each output (the embankment
model's Rn, tangential ratio and RTE: 1600 a query, ``model_query_speed.json``); 10^6 means a second
on one core would need a few hundred.  The correlations at a query of many centres are nearly
collinear and the weights large and of both signs, which hints that a few of the centres could carry
the mean.  For each output this orders its inducing impacts by a column-pivoted QR of their
correlations at ``--fit`` random queries of the trained domain (the most independent first), fits
the weights of the first M' of them to the model's own latent mean there by least squares, and
scores the reduced mean at ``--test`` other random queries: the error it adds on the latent
(unbounded) scale and on the physical median, against the output's held-out RMSE in the model's
``validation_embankment.json`` (what a change must stay well below).

Run: ``.venv/bin/python benchmarks/mean_compression.py [--model embankment]``.  Writes
``benchmarks/results/mean_compression.json``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from common import RESULTS, machine, write_json
from scipy.linalg import lstsq, qr
from sparse_gp import QUERY_OUTPUTS

from rockbounce.api.query import resolve_model
from rockbounce.surrogate.kernels import fast_correlations

CENTRES = (50, 100, 200, 300, 600)  # those below an output's own count are tried


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="embankment", help="a model file or a shipped model's name")
    parser.add_argument("--fit", type=int, default=20_000, help="random queries the reduced weights are fitted on")
    parser.add_argument("--test", type=int, default=5_000, help="other random queries they are scored on")
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    learnt = model.learnt_needed(QUERY_OUTPUTS)
    stack = model._stack(learnt)
    rng = np.random.default_rng(0)
    width = model.domain_high - model.domain_low

    def queries(count: int) -> tuple[np.ndarray, np.ndarray]:
        x = model.domain_low + width * rng.random((count, len(model.input_names)))
        return x, np.ascontiguousarray(model.scaling.warp(x)[None] * stack.query_scale - stack.query_offset)

    _, fit_queries = queries(args.fit)
    _, test_queries = queries(args.test)
    validation = json.loads((RESULTS / "validation_embankment.json").read_text()) if args.model == "embankment" else {}
    outputs = {}
    for k, name in enumerate(learnt):
        n = int(stack.packed_sizes[k])
        centres = np.ascontiguousarray(stack.train[k : k + 1, :, :n])
        fit_c = fast_correlations(model.kernel, np.ascontiguousarray(fit_queries[k : k + 1]), centres)[0]
        test_c = fast_correlations(model.kernel, np.ascontiguousarray(test_queries[k : k + 1]), centres)[0]
        weights = stack.weights[k, :n]
        fit_mean, test_mean = fit_c @ weights, test_c @ weights
        _, _, order = qr(fit_c, mode="economic", pivoting=True)
        transform = stack.transforms
        loc = stack.one_query_parameters[k, 2 * len(model.input_names)]

        def physical(latent: np.ndarray) -> np.ndarray:
            u = np.zeros((len(learnt), len(latent)))
            u[k] = latent + loc
            return transform.from_unbounded(u)[k]

        exact = physical(test_mean)
        rows = []
        for count in (count for count in CENTRES if count < n):
            chosen = order[:count]
            reduced_weights, *_ = lstsq(fit_c[:, chosen], fit_mean)
            latent_error = test_c[:, chosen] @ reduced_weights - test_mean
            physical_error = physical(test_mean + latent_error) - exact
            rows.append(
                {
                    "centres": count,
                    "latent_rmse": float(np.sqrt(np.mean(latent_error**2))),
                    "latent_max_abs": float(np.max(np.abs(latent_error))),
                    "physical_rmse": float(np.sqrt(np.mean(physical_error**2))),
                    "physical_max_abs": float(np.max(np.abs(physical_error))),
                }
            )
            print(name, rows[-1])
        outputs[name] = {
            "inducing_impacts": n,
            "latent_mean_std": float(np.std(test_mean)),
            "held_out_rmse": validation.get("holdout", {}).get(name, {}).get("rmse"),
            "reduced": rows,
        }
    write_json(
        "mean_compression.json",
        {
            "machine": started,
            "model": args.model,
            "fit_queries": args.fit,
            "test_queries": args.test,
            "outputs": outputs,
        },
    )


if __name__ == "__main__":
    main()
