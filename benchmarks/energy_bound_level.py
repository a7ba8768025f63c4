"""How tightly the consistent state should hold the components' energy to RTE's GP: a level dial.

The consistent state (``rockbounce.surrogate.consistency``) keeps the energy of the components' GPs
(Rn, vt_out/|v_in|, omega_out) inside RTE's own central ``ENERGY_BOUND_LEVEL`` interval (95 %),
scaling all three by one factor where it falls outside.  The level is a dial between two
constructions of ``benchmarks/consistency.py``: towards 1 the components are left as their GPs give
them (the state's RTE is their energy); at 0 every state carries the RTE GP's median ("RTE as
magnitude").  Which end is better depends on which GPs are the more accurate: on the default
model the components' energy beat RTE's GP, on the embankment model with RTE through 800 inducing
impacts it does not (``consistency.json``, ``consistency_embankment.json``).

For each level of ``--levels`` (0: the RTE GP's median itself) this scores the state's Rn,
vt_out/|v_in|, omega_out and RTE on spent held-out campaigns (RMSE, pooled): a level that helps
RTE without costing the components would be a better default; one chosen here must be confirmed
on a held-out campaign that did not choose it.

Run: ``.venv/bin/python benchmarks/energy_bound_level.py --model embankment --holdout H.nc [H2.nc ...]
--output NAME.json``.  Writes ``benchmarks/results/NAME.json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import machine, write_json
from consistency import OUTPUTS, holdout_impacts

import rockbounce
from rockbounce.api.query import resolve_model
from rockbounce.space import INPUT_NAMES
from rockbounce.surrogate.consistency import ENERGY_BOUND_LEVEL, bounded_state

LEVELS = (0.0, 0.2, 0.38, 0.5, 0.68, 0.8, 0.9, 0.95, 0.99, 0.999)


def level_states(model, X: np.ndarray, properties: dict, levels) -> dict[float, dict[str, np.ndarray]]:
    """The state's outputs at the impacts ``X`` (n, 4) for each level: the components' GPs scaled
    into RTE's central interval at that level (level 0: to the RTE GP's median)."""
    columns = [X[:, k] for k in range(len(INPUT_NAMES))]
    states = {}
    for level in levels:
        asked = {"model": model, "outputs": OUTPUTS, "consistent": False, **properties}
        independent = rockbounce.predict(*columns, **asked, **({"interval": level} if level > 0 else {}))
        low, high = (
            (independent["RTE"], independent["RTE"]) if level == 0 else (independent["RTE_lo"], independent["RTE_hi"])
        )
        components = [independent[name] for name in ("Rn", "vt_out_ratio", "omega_out")]
        factor, energy = bounded_state(X, *components, low, high)
        states[level] = {
            **{name: value * factor for name, value in zip(("Rn", "vt_out_ratio", "omega_out"), components)},
            "RTE": energy,
            "RTE_gp": independent["RTE"],
            "scaled": factor != 1.0,
        }
    return states


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", help="a model file or a shipped model's name (default: the default model)")
    parser.add_argument("--holdout", type=Path, nargs="+", required=True, help="spent held-out campaigns, pooled")
    parser.add_argument("--levels", type=float, nargs="+", default=LEVELS)
    parser.add_argument("--output", required=True, help="results file under benchmarks/results")
    args = parser.parse_args()
    if any(not 0.0 <= level < 1.0 for level in args.levels):
        raise SystemExit(f"--levels {args.levels}: each must be in [0, 1)")
    model = resolve_model(args.model)
    X, properties, y = holdout_impacts(model, args.holdout)
    rows = []
    for level, state in level_states(model, X, properties, args.levels).items():
        scores = {}
        for name in OUTPUTS:
            keep = np.isfinite(y[name])
            scores[name] = float(np.sqrt(np.mean((state[name][keep] - y[name][keep]) ** 2)))
        rows.append({"level": level, "rmse": scores, "scaled_fraction": float(np.mean(state["scaled"]))})
        print(
            f"level {level:5.3f}",
            {k: round(v, 5) for k, v in scores.items()},
            f"scaled {rows[-1]['scaled_fraction']:.3f}",
        )
    keep = np.isfinite(y["RTE"])
    rte_gp = float(np.sqrt(np.mean((state["RTE_gp"][keep] - y["RTE"][keep]) ** 2)))
    print(f"RTE's own GP: {rte_gp:.5f}")
    write_json(
        args.output,
        {
            "machine": machine(),
            "model": args.model or "default",
            "model_provenance": model.provenance,
            "holdout": [path.name for path in args.holdout],
            "n_holdout": int(len(X)),
            "shipped_level": ENERGY_BOUND_LEVEL,
            "rte_gp_rmse": rte_gp,
            "levels": rows,
        },
    )


if __name__ == "__main__":
    main()
