"""Can a single query's std read less than its covariance triangle? A low-rank form of the variance.

One query's std costs reading each output's triangle W (n (n + 1) / 2 entries): the latent variance is
the prior's less |W^T k*|^2. If the correlations k* of the domain's queries spanned few directions,
W^T k* would too: the rank-r projector P = (W U_r)^T from the SVD of W^T K* over sampled queries gives
|P k*|^2 from r n entries. This measures, on a model file, how far that is from the exact variance
at r of 25 ... 300 on fresh queries (the variance near the noise floor is a small difference of large
terms: its relative error is what an interval would carry).

Run: ``.venv/bin/python benchmarks/lowrank_std.py [--model embankment]``; writes
``benchmarks/results/lowrank_std.json``.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import machine, write_json

from rockbounce.api.query import resolve_model
from rockbounce.surrogate.kernels import fast_correlations

OUTPUTS = ("Rn", "vt_out_ratio", "RTE")
RANKS = (25, 50, 100, 200, 300)


def correlations(model, names: tuple[str, ...], count: int, seed: int) -> np.ndarray:
    """Correlations (p, count, n) of ``count`` uniform random queries of the model's domain."""
    rng = np.random.default_rng(seed)
    x = model.domain_low + (model.domain_high - model.domain_low) * rng.random((count, len(model.input_names)))
    stack = model._stack(names)
    queries = np.ascontiguousarray(model.scaling.warp(x)[None] * stack.query_scale - stack.query_offset)
    return fast_correlations(model.kernel, queries, stack.train)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="embankment", help="a model file or a shipped model's name")
    parser.add_argument("--samples", type=int, default=6000, help="queries the projector is built from")
    parser.add_argument("--fresh", type=int, default=2000, help="other queries it is scored on")
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    names = tuple(name for name in OUTPUTS if name in model.learnt_outputs)
    stack = model._stack(names)
    sampled = correlations(model, names, args.samples, 0)
    fresh = correlations(model, names, args.fresh, 1)
    outputs = {}
    for k, name in enumerate(names):
        whitening = stack.whitening[k]
        n = len(whitening)
        left, _, _ = np.linalg.svd(whitening.T @ sampled[k, :, :n].T, full_matrices=False)
        exact = stack.prior_variance[k] - np.sum((whitening.T @ fresh[k, :, :n].T) ** 2, axis=0)
        rows = []
        for rank in (r for r in RANKS if r < n):
            projector = (whitening @ left[:, :rank]).T
            approximate = stack.prior_variance[k] - np.sum((projector @ fresh[k, :, :n].T) ** 2, axis=0)
            error = np.abs(approximate - exact) / exact
            rows.append(
                {
                    "rank": rank,
                    "entries_read": rank * n,
                    "median_relative_error": float(np.median(error)),
                    "max_relative_error": float(np.max(error)),
                }
            )
            print(name, rank, rows[-1])
        outputs[name] = {"inducing_points": n, "triangle_entries": n * (n + 1) // 2, "ranks": rows}
    write_json(
        "lowrank_std.json",
        {
            "machine": started,
            "model": args.model,
            "samples": args.samples,
            "fresh_queries": args.fresh,
            "outputs": outputs,
        },
    )


if __name__ == "__main__":
    main()
