"""Thesis Table 6 side by side with the backend, judged on ensembles of grid landings.

The elastic model with PFacets, R = 1 m, density 2650 kg/m3 (m = 11 100 kg),
normal impacts at 10 and 25 m/s, against La Porta (2019) Table 6, "System with
PFacets": 0.39 m, 5.2 MN, 58 ms and 0.75 m, 12 MN, 49 ms. Targets: penetration
within 10 %, force within 20 %, time to maximum penetration within 15 %.

Each speed runs ``--landings`` times: landing 0 on the unshifted grid, the others with the
membrane grid shifted within a cell (``common.grid_shifts``, as the fidelity ladder).  The
peak force of one run is a noisy statistic (the members' spread in the result file), so a
target is judged on the ensemble mean; the unshifted run's verdict is kept beside it.

``--unbreakable-wires`` extends the wires' stress-strain curve past its last point
(strain 0.45) along its last slope up to strain 1: an experiment, not the thesis'
model, to see how much of the deeper penetration at 25 m/s comes from wires breaking.

``--material ELEMENT.KEY=VALUE`` overrides one material number, e.g. ``support.young=2e7`` (Table 12's
wire modulus; the script's 2e8 is the default) or ``pfacet.density=3500`` (Table 12; the script: 2650).
``--setting NAME=VALUE`` overrides one setting of the level (a JSON value, ``null`` for None), e.g.
``verlet_distance=null``.

Run: ``.venv/bin/python benchmarks/thesis_table6.py [--fidelity lean-uniform] [--landings 9] [--dt-factor 0.5]
[--unbreakable-wires] [--material ELEMENT.KEY=VALUE] [--setting NAME=VALUE] [--output NAME.json]``
"""

from __future__ import annotations

import argparse
import json
import math
import statistics

from common import grid_shifts, machine, write_json

from rockbounce.runner import DEFAULT_LEVEL, level_settings, simulate

THESIS = {  # Table 6, system with PFacets
    10.0: {"penetration_max": 0.39, "force_max": 5.2e6, "time_to_max_penetration": 0.058},
    25.0: {"penetration_max": 0.75, "force_max": 1.2e7, "time_to_max_penetration": 0.049},
}
TOLERANCE = {"penetration_max": 0.10, "force_max": 0.20, "time_to_max_penetration": 0.15}
# The thesis' wire curve (Appendix C script; the default of rockbounce/runner/scene.py, which only
# YADE can import), (strain, stress [Pa]), and its extension to strain 1.
WIRE_CURVE = [(0.001923, 38461.54), (0.15, 3.0e6), (0.35, 7.0e6), (0.45, 9.0e6)]
LAST_SLOPE = (WIRE_CURVE[-1][1] - WIRE_CURVE[-2][1]) / (WIRE_CURVE[-1][0] - WIRE_CURVE[-2][0])
EXTENDED_WIRE_CURVE = WIRE_CURVE + [(1.0, WIRE_CURVE[-1][1] + LAST_SLOPE * (1.0 - WIRE_CURVE[-1][0]))]


def ensemble_summary(members: list[dict], thesis: dict) -> dict:
    """Mean and standard error of each Table 6 quantity over the ok ``members``, its relative error
    against ``thesis`` and whether the mean is within the target."""
    ok = [member for member in members if member["status"] == "ok"]
    summary = {"ok": len(ok)}
    for name, expected in thesis.items():
        values = [member[name] for member in ok]
        mean = statistics.fmean(values) if values else math.nan
        error = statistics.stdev(values) / math.sqrt(len(values)) if len(values) > 1 else math.nan
        summary[name] = {
            "mean": mean,
            "standard_error": error,
            "thesis": expected,
            "relative_error": (mean - expected) / expected,
            "within_target": abs(mean - expected) <= TOLERANCE[name] * expected,
        }
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--fidelity", default=DEFAULT_LEVEL)
    parser.add_argument("--landings", type=int, default=9, help="runs per speed, the first on the unshifted grid")
    parser.add_argument("--dt-factor", type=float, default=1.0)
    parser.add_argument("--output", default="thesis_table6.json", help="file name under benchmarks/results")
    parser.add_argument(
        "--unbreakable-wires",
        action="store_true",
        help="extend the wire curve to strain 1 along its last slope (an experiment)",
    )
    parser.add_argument(
        "--material",
        action="append",
        default=[],
        metavar="ELEMENT.KEY=VALUE",
        help="override one material number, e.g. support.young=2e7 (repeatable; an experiment)",
    )
    parser.add_argument(
        "--setting",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one setting of the level, a JSON value, e.g. verlet_distance=null (repeatable)",
    )
    args = parser.parse_args()
    if args.landings < 1:
        parser.error(f"--landings must be >= 1, got {args.landings}")
    materials = {}
    for item in args.material:
        key, _, value = item.partition("=")
        element, _, name = key.partition(".")
        materials.setdefault(element, {})[name] = float(value)
    if args.unbreakable_wires:
        materials.setdefault("support", {})["strainStressValues"] = EXTENDED_WIRE_CURVE
    materials = materials or None
    settings = {}
    for item in args.setting:
        name, _, value = item.partition("=")
        settings[name] = json.loads(value)
    level_settings(args.fidelity, **settings)  # refuses an unknown or invalid setting before anything runs
    shifts = [(0.0, 0.0)] + [tuple(map(float, shift)) for shift in grid_shifts(args.landings - 1)]
    rows = []
    for velocity, thesis in THESIS.items():
        members = []
        for landing, (along, across) in enumerate(shifts):
            result = simulate(
                1.0,
                velocity,
                90.0,
                0.0,
                density=2650.0,
                support="elastic",
                pfacets=True,
                fidelity=args.fidelity,
                fidelity_overrides={**settings, "grid_shift_t": along, "grid_shift_b": across},
                dt_factor=args.dt_factor,
                materials=materials,
                timeout=3600,
            )
            member = {
                "landing": landing,
                "grid_shift": [along, across],
                "status": result.status,
                "message": result.message,
                "mass": result.diagnostics.get("mass"),
                "wall_time": result.outputs.get("wall_time"),
                "dt": result.outputs.get("dt"),
                "steps": result.outputs.get("steps"),
                "force_peak_instant": result.diagnostics.get("force_peak_instant"),
                "membrane_deflection_max": result.outputs.get("membrane_deflection_max"),
                "supports_broken": result.diagnostics.get("supports_broken"),
                **{name: result.outputs.get(name, math.nan) for name in thesis},
            }
            members.append(member)
            print({k: member[k] for k in ("landing", "status", *thesis)}, flush=True)
        central = members[0]
        row = {
            "velocity": velocity,
            "landings": args.landings,
            "ensemble": ensemble_summary(members, thesis),
            "unshifted": {
                name: {
                    "value": central[name],
                    "relative_error": (central[name] - expected) / expected,
                    "within_target": abs(central[name] - expected) <= TOLERANCE[name] * expected,
                }
                for name, expected in thesis.items()
            },
            "members": members,
        }
        rows.append(row)
        print(velocity, "m/s:", {name: round(row["ensemble"][name]["relative_error"], 3) for name in thesis})
    write_json(
        args.output,
        {
            "description": "elastic model with PFacets, R = 1 m, m = 11 100 kg, normal impact, vs thesis Table 6",
            "fidelity": args.fidelity,
            "setting_overrides": settings,
            "fidelity_settings": level_settings(args.fidelity, **settings),
            "dt_factor": args.dt_factor,
            "materials": materials,
            "tolerance": TOLERANCE,
            "machine": machine(),
            "rows": rows,
        },
    )


if __name__ == "__main__":
    main()
