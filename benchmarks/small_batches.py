"""A few impacts at once: one compiled call each, or the batch path?

``predict`` of n validated impacts either makes one compiled call per impact
(``api.query._predict_each``, the single impact's path) or runs every output's GP over all of
them in numpy (``_predict_batch``); the first costs the same per impact at any n, the second a
fixed numpy cost per call that many impacts share.  For n from 1 to 256 this times both routes on
the same validated impacts (CPU time per impact, best of ``--repeats`` loops of
``IMPACTS_PER_LOOP`` impacts), with std and means
only, and the public ``predict`` (validation included), whose route ``api.query.FEW_IMPACTS``
chooses.  Run on a quiet core: ``taskset -c 0 .venv/bin/python benchmarks/small_batches.py
[--model embankment]``.  Writes ``benchmarks/results/small_batches.json``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import best_of, machine, write_json

import rockbounce
from rockbounce.api import query
from rockbounce.api.query import resolve_model

SIZES = (1, 2, 4, 8, 16, 32, 64, 128, 256, 512)
IMPACTS_PER_LOOP = 512  # each timing: best of --repeats loops of this many impacts


def per_impact(function, n: int, repeats: int) -> float:
    """CPU microseconds per impact of ``function`` (n impacts a call): best of ``repeats`` loops."""
    calls = max(1, IMPACTS_PER_LOOP // n)
    return best_of(lambda: [function() for _ in range(calls)], repeats, time.process_time) / (calls * n) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="embankment", help="a model file or a shipped model's name")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    thesis = model.input_names == query.INPUT_NAMES
    rng = np.random.default_rng(0)
    rows = []
    for n in SIZES:
        impacts = [
            rng.uniform(0.3, 2.0, n),
            rng.uniform(1.0, 30.0, n),
            rng.uniform(5.0, 90.0, n),
            rng.uniform(-5, 5, n),
        ]
        facing = {} if thesis else {"facing_friction": rng.uniform(15.0, 40.0, n)}
        if thesis:
            x, shape, inside = query._array_inputs(*impacts, strict=False)
            queries = x
        else:
            x, shape, inside, queries = query._embankment_inputs(model, *impacts, facing, strict=False)
        row = {"impacts": n}
        for std in (True, False):
            names = query._available_outputs(model.outputs)
            arguments = (model, x, queries, shape, inside, names, std, None, True)
            label = "with_std" if std else "means"
            for route, function in (("each", query._predict_each), ("batch", query._predict_batch)):
                row[f"{route}_{label}_us_per_impact"] = per_impact(lambda: function(*arguments), n, args.repeats)
            row[f"predict_{label}_us_per_impact"] = per_impact(
                lambda: rockbounce.predict(*impacts, model=model, std=std, **facing), n, args.repeats
            )
        print({key: round(value, 1) for key, value in row.items()}, flush=True)
        rows.append(row)
    write_json(
        "small_batches.json",
        {"machine": started, "model": args.model, "few_impacts": query.FEW_IMPACTS, "sizes": rows},
    )


if __name__ == "__main__":
    main()
