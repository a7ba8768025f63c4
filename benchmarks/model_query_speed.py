"""Query cost of one model file through the public API: ``sparse_gp.query_cost`` on it.

One ``rockbounce.predict`` of Rn, Rt and RTE (with std, means only, with std and the 95 % interval)
and one ``rockbounce.rebound`` (best of three loops of 200 calls, microseconds), and batched rates (impacts per second): predict's means
(``std=False``, ``consistent=False`` and ``True``) and rebound on 10^5 impacts, predict with std on
10^4.  And the bound of the batched means: ``Surrogate.predict_mean`` of the outputs they are computed
from on the same 10^5 impacts, the correlations one query sums (each GP's training or inducing
impacts, as the kernel computes them) and so the nanoseconds of one correlation; and the covariance
triangles one predict of every output with std reads.  Run it on a quiet machine: ``taskset -c 0 .venv/bin/python benchmarks/model_query_speed.py
[--model embankment] [--reference other.nc] [--output NAME.json]``.  Writes
``benchmarks/results/model_query_speed.json`` (or ``--output``: a candidate's, the shipped model's file left alone).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import best_of, machine, write_json
from sparse_gp import QUERY_OUTPUTS, query_cost

from rockbounce.api.query import resolve_model


def best_of_runs(costs: list[dict]) -> dict:
    """``query_cost`` results of one model merged: the lowest latency and the highest rate of each call."""
    merged = dict(costs[0])
    merged["single_call_us"] = {key: min(c["single_call_us"][key] for c in costs) for key in costs[0]["single_call_us"]}
    merged["batched_per_second"] = {
        key: max(c["batched_per_second"][key] for c in costs) for key in costs[0]["batched_per_second"]
    }
    return merged


def means_kernel(model, count: int = 100_000) -> dict:
    """``Surrogate.predict_mean`` of ``QUERY_OUTPUTS`` on ``count`` random impacts of the model's domain:
    its rate [1/s], the correlations one query sums and the CPU nanoseconds of one correlation."""
    rng = np.random.default_rng(1)
    x = model.domain_low + (model.domain_high - model.domain_low) * rng.random((count, len(model.input_names)))
    learnt = model.learnt_needed(QUERY_OUTPUTS)
    correlations = sum(len(model.processes[name].x) for name in learnt)
    seconds = best_of(lambda: model.predict_mean(x, QUERY_OUTPUTS), 3, time.process_time)
    return {
        "outputs": list(learnt),
        "correlations_per_query": correlations,
        "per_second": count / seconds,
        "ns_per_correlation": seconds / (count * correlations) * 1e9,
    }


def triangle_read(model) -> dict:
    """What one ``predict`` of every output with std reads beyond its means: every learnt output's
    covariance triangle (entries, MB)."""
    packed = model._stack(model.learnt_outputs).packed_whitening
    return {"entries": int(packed.size), "megabytes": packed.nbytes / 1e6}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="embankment", help="a model file or a shipped model's name")
    parser.add_argument(
        "--reference",
        help="another model file timed the same way in the same run, in the order model, reference, reference, "
        "model (the machine's speed varies from run to run: compare the two within one run)",
    )
    parser.add_argument(
        "--output", default="model_query_speed.json", help="results file under benchmarks/results (a candidate's)"
    )
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    reference_entry = None
    if args.reference:  # ABBA: a drift of the machine's speed over the run weighs on both alike
        reference = resolve_model(args.reference)
        first = query_cost(model, model.input_names)
        reference_costs = [query_cost(reference, reference.input_names) for _ in range(2)]
        cost = best_of_runs([first, query_cost(model, model.input_names)])
        reference_entry = {
            "model": args.reference,
            "training_runs": len(reference.inputs),
            "order": "model, reference, reference, model; each figure the better of its model's two runs",
            **best_of_runs(reference_costs),
        }
    else:
        cost = query_cost(model, model.input_names)
    payload = {
        "machine": started,
        "model": args.model,
        "training_runs": len(model.inputs),
        "inducing_points": model.fit_settings.get("inducing_points"),
        "auxiliary_inducing_points": model.fit_settings.get("auxiliary_inducing_points"),
        **cost,
        "means_kernel": means_kernel(model),
        "triangle_read": triangle_read(model),
    }
    print(cost, payload["means_kernel"])
    if reference_entry:
        payload["reference"] = reference_entry
        print(reference_entry)
    write_json(args.output, payload)


if __name__ == "__main__":
    main()
