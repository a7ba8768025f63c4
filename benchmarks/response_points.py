"""Direct YADE points of the response surfaces (the thesis' Figs 40-44).

The sweeps are ``RESPONSE_SWEEPS``: angles 10, 30, 50, 70, 90°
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

from dataclasses import dataclass

import numpy as np
from common import machine, write_json

from rockbounce.runner import DEFAULT_LEVEL, LEVELS, level_settings
from rockbounce.runner.pool import run_impacts
from rockbounce.space import INPUT_NAMES


@dataclass(frozen=True)
class Sweep:
    """A response-surface sweep: ``variable`` over ``points`` with the other inputs ``fixed``
    (units of ``rockbounce.space.DOMAIN``; the radius is given per curve)."""

    key: str
    variable: str
    points: tuple[float, ...]
    fixed: tuple[tuple[str, float], ...]

    def inputs(self, radius: float, values) -> np.ndarray:
        """Physical inputs (n, 4) in ``INPUT_NAMES`` order along the sweep at ``values``."""
        values = np.asarray(values, dtype=np.float64)
        columns = dict(self.fixed, radius=radius)
        columns[self.variable] = values
        return np.column_stack(
            [np.broadcast_to(np.asarray(columns[name], dtype=np.float64), values.shape) for name in INPUT_NAMES]
        )


RESPONSE_RADII = (0.3, 1.0)  # m
# The thesis' Figs 40-44: against angle at 12 m/s, against velocity at 70°, against spin at 10 and 25 m/s
# (normal impact), each for RESPONSE_RADII.
RESPONSE_SWEEPS = (
    Sweep("angle", "angle", (10.0, 30.0, 50.0, 70.0, 90.0), (("velocity", 12.0), ("omega", 0.0))),
    Sweep("velocity", "velocity", (6.0, 12.0, 18.0, 24.0), (("angle", 70.0), ("omega", 0.0))),
    Sweep("omega_v10", "omega", (-30.0, -15.0, 0.0, 15.0, 30.0), (("velocity", 10.0), ("angle", 90.0))),
    Sweep("omega_v25", "omega", (-30.0, -15.0, 0.0, 15.0, 30.0), (("velocity", 25.0), ("angle", 90.0))),
)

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
            "description": "direct YADE runs along the response-surface sweeps of the thesis' Figs 40-44",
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
