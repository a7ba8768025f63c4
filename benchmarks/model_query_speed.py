"""Query cost of one model file through the public API: ``sparse_gp.query_cost`` on it.

One ``rockbounce.predict`` of Rn, Rt and RTE (with std, means only, with std and the 95 % interval)
and one ``rockbounce.rebound`` (best of three loops of 200 calls, microseconds), and batched rates (impacts per second): predict's means
(``std=False``, ``consistent=False`` and ``True``) and rebound on 10^5 impacts, predict with std on
10^4.  Run it on a quiet machine: ``taskset -c 0 .venv/bin/python benchmarks/model_query_speed.py
[--model embankment]``.  Writes ``benchmarks/results/model_query_speed.json``.
"""

from __future__ import annotations

import argparse

from common import machine, write_json
from sparse_gp import query_cost

from rockbounce.api.query import resolve_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="embankment", help="a model file or a shipped model's name")
    args = parser.parse_args()
    started = machine()
    model = resolve_model(args.model)
    cost = query_cost(model, model.input_names)
    payload = {
        "machine": started,
        "model": args.model,
        "training_runs": len(model.inputs),
        "inducing_points": model.fit_settings.get("inducing_points"),
        "auxiliary_inducing_points": model.fit_settings.get("auxiliary_inducing_points"),
        **cost,
    }
    print(cost)
    write_json("model_query_speed.json", payload)


if __name__ == "__main__":
    main()
