"""The std's covariance triangles in float32: what their read would save and what it would cost the std.

One query's std reads each learnt output's triangle W (variance = prior - |W^T k*|^2); on the
embankment model (RTE through 800 inducing impacts) those reads are most of a single ``predict``
with std (``model_query_speed.json``).  For each learnt output of a shipped model this times one
query's product k* W with numpy (BLAS gemv reads W once, as the compiled loop does: float64 against
float32, best of ``--calls`` calls, interleaved) and measures the relative error float32 (k* and W
rounded, the product accumulated in float32) puts on the latent std before the physical noise
(which only shrinks it), at random queries of the trained domain and at queries next to training
impacts, where the variance left is smallest.

Run on a quiet core: ``taskset -c 0 .venv/bin/python benchmarks/triangle_precision.py [--model embankment]``.
Writes ``benchmarks/results/triangle_precision.json``.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import best_of, machine, write_json

from rockbounce.api.query import resolve_model
from rockbounce.surrogate.kernels import fast_correlations

RANDOM_QUERIES = 2000
NEAR_QUERIES = 500
NEAR_SCALE = 1e-4  # relative perturbation of a training impact's inputs


def latent_std(prior: float, correlations: np.ndarray, whitening: np.ndarray, dtype) -> np.ndarray:
    """sqrt(prior - |W^T k*|^2) of each row of ``correlations``, the product in ``dtype``."""
    products = (correlations.astype(dtype) @ whitening.astype(dtype)).astype(np.float64)
    return np.sqrt(np.maximum(prior - np.sum(products**2, axis=1), 0.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="embankment", help="a model file or a shipped model's name")
    parser.add_argument("--calls", type=int, default=2000, help="gemv calls per timing")
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    learnt = model.learnt_outputs
    stack = model._stack(learnt)
    rng = np.random.default_rng(0)
    dimensions = len(model.input_names)
    random = model.domain_low + rng.random((RANDOM_QUERIES, dimensions)) * (model.domain_high - model.domain_low)
    picked = model.inputs[rng.choice(len(model.inputs), NEAR_QUERIES, replace=False)]
    near = picked * (1.0 + NEAR_SCALE * rng.standard_normal(picked.shape))
    outputs = {}
    for k, name in enumerate(learnt):
        whitening = stack.whitening[k]
        order = len(whitening)
        errors = {}
        for label, x in (("random", random), ("near_training", near)):
            queries = np.ascontiguousarray(model.scaling.warp(x)[None] * stack.query_scale - stack.query_offset)
            correlations = fast_correlations(model.kernel, queries, stack.train)[k, :, :order]
            exact = latent_std(stack.prior_variance[k, 0], correlations, whitening, np.float64)
            rounded = latent_std(stack.prior_variance[k, 0], correlations, whitening, np.float32)
            errors[label] = float(np.max(np.abs(rounded - exact) / exact))
        one = np.ascontiguousarray(model.scaling.warp(random[:1])[None] * stack.query_scale - stack.query_offset)
        vector = fast_correlations(model.kernel, one, stack.train)[k, 0, :order]
        factors = {np.float64: np.asfortranarray(whitening), np.float32: np.asfortranarray(whitening, np.float32)}
        vectors = {np.float64: vector, np.float32: vector.astype(np.float32)}
        seconds = {np.float64: [], np.float32: []}
        for _ in range(3):  # taking turns: a slow spell of the machine falls on both
            for dtype in (np.float64, np.float32):
                w, c = factors[dtype], vectors[dtype]
                seconds[dtype].append(best_of(lambda: [c @ w for _ in range(args.calls)], 1) / args.calls)
        outputs[name] = {
            "inducing_or_training_impacts": order,
            "gemv_float64_us": min(seconds[np.float64]) * 1e6,
            "gemv_float32_us": min(seconds[np.float32]) * 1e6,
            "max_relative_std_error": errors,
        }
        print(name, outputs[name], flush=True)
    total64 = sum(o["gemv_float64_us"] for o in outputs.values())
    total32 = sum(o["gemv_float32_us"] for o in outputs.values())
    write_json(
        "triangle_precision.json",
        {
            "machine": started,
            "model": args.model,
            "training_runs": len(model.inputs),
            "queries": {"random": RANDOM_QUERIES, "near_training": NEAR_QUERIES, "near_scale": NEAR_SCALE},
            "timer": "perf_counter",
            "outputs": outputs,
            "all_outputs_gemv_us": {"float64": total64, "float32": total32},
        },
    )


if __name__ == "__main__":
    main()
