"""Direct YADE points of the response surfaces (the thesis' Figs 40-44) drawn by ``rockbounce report``.

The sweeps are ``rockbounce.report.RESPONSE_SWEEPS``: angles 10, 30, 50, 70, 90°
at 12 m/s; velocities 6, 12, 18, 24 m/s at 70°; spins -30, -15, 0, 15, 30 rad/s
at 10 and 25 m/s at normal incidence (all others at omega = 0), each for
R = 0.3 and 1 m (``RESPONSE_RADII``): 38 impacts, one YADE process each, at the
default fidelity unless ``--fidelity`` says otherwise.

Run: ``.venv/bin/python benchmarks/response_points.py [--fidelity lean] [--workers 2]``
Writes ``benchmarks/results/response_points.json``.
"""

from __future__ import annotations

import argparse
import math

from common import machine, write_json

from rockbounce.report import RESPONSE_RADII, RESPONSE_SWEEPS
from rockbounce.runner import DEFAULT_LEVEL, LEVELS, level_settings
from rockbounce.runner.pool import run_impacts
from rockbounce.space import INPUT_NAMES

COEFFICIENTS = ("Rn", "Rt", "RTE", "vt_out_ratio", "R_omega", "omega_out")


def design() -> list[tuple[str, dict]]:
    """(sweep key, impact inputs) of every point of every sweep, for each radius."""
    points = []
    for sweep in RESPONSE_SWEEPS:
        for radius in RESPONSE_RADII:
            for value in sweep.points:
                row = sweep.inputs(radius, [value])[0]
                points.append((sweep.key, dict(zip(INPUT_NAMES, map(float, row)))))
    return points


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--fidelity", choices=sorted(LEVELS), default=DEFAULT_LEVEL)
    parser.add_argument("--workers", type=int, help="impacts at once (default: one per core)")
    parser.add_argument("--timeout", type=float, default=3600.0, help="wall-clock limit of one impact [s]")
    args = parser.parse_args()
    points = design()
    started = machine()
    results = run_impacts(
        enumerate(point for _, point in points),
        {"fidelity": args.fidelity, "timeout": args.timeout},
        workers=args.workers,
    )
    runs = [None] * len(points)
    for index, result in results:
        key, point = points[index]
        runs[index] = {
            "sweep": key,
            **point,
            "status": result.status,
            "message": result.message,
            "wall_time": result.outputs.get("wall_time"),
            **{name: result.outputs.get(name, math.nan) for name in COEFFICIENTS},
        }
        print(
            key, point, result.status, {name: runs[index][name] for name in ("Rn", "vt_out_ratio", "RTE")}, flush=True
        )
    write_json(
        "response_points.json",
        {
            "description": "direct YADE runs along the response-surface sweeps of rockbounce.report",
            "fidelity": args.fidelity,
            "fidelity_settings": level_settings(args.fidelity),
            "machine": started,
            "radii": list(RESPONSE_RADII),
            "sweeps": {
                s.key: {"variable": s.variable, "points": list(s.points), "fixed": dict(s.fixed)}
                for s in RESPONSE_SWEEPS
            },
            "runs": runs,
        },
    )


if __name__ == "__main__":
    main()
