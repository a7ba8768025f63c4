"""The simulator's own scatter: the same impact with tiny input perturbations.

The DEM outcome of an impact on the PFacet membrane is sensitive to the exact
contact sequence; a surrogate cannot be more accurate than that scatter. Each case
is run at the default fidelity with the angle shifted by k x 1e-6 degrees
(k = 0..N-1); the spread of Rn, vt_out_ratio and RTE is the scatter. Six cases span
the domain; three more are the held-out impacts the shipped surrogate misses most in Rn
(inputs rounded to 4 digits): is the miss the model's, or the simulator's own scatter?

Run: ``.venv/bin/python benchmarks/simulator_scatter.py [--repeats 5]``
Writes ``benchmarks/results/simulator_scatter.json``.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import machine, write_json

from rockbounce.runner import DEFAULT_LEVEL, level_settings
from rockbounce.runner.pool import run_impacts

CASES = [
    (0.3, 5.0, 89.0, 0.0),
    (0.5, 15.0, 60.0, 10.0),
    (1.0, 12.0, 45.0, 0.0),
    (1.0, 25.0, 80.0, -20.0),
    (1.5, 8.0, 30.0, 25.0),
    (2.0, 20.0, 70.0, 0.0),
]
HOLDOUT_WORST = [
    (0.3552, 14.7863, 19.0328, -24.4199),
    (0.6286, 18.8518, 13.2004, -13.4328),
    (0.5646, 15.9235, 28.7334, 15.2299),
]
OUTPUTS = ("Rn", "vt_out_ratio", "RTE")
SHIFT = 1e-6  # degrees


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cases = [("domain", case) for case in CASES] + [("holdout_worst", case) for case in HOLDOUT_WORST]
    points = []
    for _, case in cases:
        for k in range(args.repeats):
            radius, velocity, angle, omega = case
            points.append({"radius": radius, "velocity": velocity, "angle": angle - k * SHIFT, "omega": omega})
    results = dict(run_impacts(enumerate(points), {"fidelity": DEFAULT_LEVEL, "timeout": 3600}, workers=args.workers))
    rows = []
    for index, (kind, case) in enumerate(cases):
        runs = [results[index * args.repeats + k] for k in range(args.repeats)]
        values = {name: np.array([r.outputs.get(name, np.nan) for r in runs]) for name in OUTPUTS}
        rows.append(
            {
                "impact": list(case),
                "kind": kind,
                "statuses": [r.status for r in runs],
                "values": {k: v.tolist() for k, v in values.items()},
                "std": {k: float(np.nanstd(v, ddof=1)) for k, v in values.items()},
                "range": {k: float(np.nanmax(v) - np.nanmin(v)) for k, v in values.items()},
            }
        )
        print(case, {k: round(v, 4) for k, v in rows[-1]["std"].items()}, flush=True)
    pooled = {
        kind: {
            name: float(np.sqrt(np.mean([row["std"][name] ** 2 for row in rows if row["kind"] == kind])))
            for name in OUTPUTS
        }
        for kind in ("domain", "holdout_worst")
    }
    write_json(
        "simulator_scatter.json",
        {
            "fidelity": DEFAULT_LEVEL,
            "fidelity_settings": level_settings(DEFAULT_LEVEL),
            "angle_shift_deg": SHIFT,
            "repeats": args.repeats,
            "machine": machine(),
            "cases": rows,
            "pooled_std": pooled["domain"],
            "pooled_std_holdout_worst": pooled["holdout_worst"],
        },
    )
    print("pooled std", pooled)


if __name__ == "__main__":
    main()
