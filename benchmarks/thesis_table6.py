"""Thesis Table 6 side by side with the backend.

The elastic model with PFacets, R = 1 m, density 2650 kg/m3 (m = 11 100 kg),
normal impacts at 10 and 25 m/s, against La Porta (2019) Table 6, "System with
PFacets": 0.39 m, 5.2 MN, 58 ms and 0.75 m, 12 MN, 49 ms. Targets: penetration
within 10 %, force within 20 %, time to maximum penetration within 15 %.

``--unbreakable-wires`` extends the wires' stress-strain curve past its last point
(strain 0.45) along its last slope up to strain 1: an experiment, not the thesis'
model, to see how much of the deeper penetration at 25 m/s comes from wires breaking.

``--material ELEMENT.KEY=VALUE`` overrides one material number, e.g. ``support.young=2e7`` (Table 12's
wire modulus; the script's 2e8 is the default) or ``pfacet.density=3500`` (Table 12; the script: 2650).

Run: ``.venv/bin/python benchmarks/thesis_table6.py [--fidelity lean] [--dt-factor 0.5] [--unbreakable-wires]
[--material ELEMENT.KEY=VALUE] [--output NAME.json]``
"""

from __future__ import annotations

import argparse

from common import machine, write_json

from rockbounce.runner import level_settings, simulate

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--fidelity", default="lean")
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
    args = parser.parse_args()
    materials = {}
    for item in args.material:
        key, _, value = item.partition("=")
        element, _, name = key.partition(".")
        materials.setdefault(element, {})[name] = float(value)
    if args.unbreakable_wires:
        materials.setdefault("support", {})["strainStressValues"] = EXTENDED_WIRE_CURVE
    materials = materials or None
    rows = []
    for velocity, thesis in THESIS.items():
        result = simulate(
            1.0,
            velocity,
            90.0,
            0.0,
            density=2650.0,
            support="elastic",
            pfacets=True,
            fidelity=args.fidelity,
            dt_factor=args.dt_factor,
            materials=materials,
            timeout=3600,
        )
        row = {
            "velocity": velocity,
            "status": result.status,
            "message": result.message,
            "mass": result.diagnostics.get("mass"),
            "wall_time": result.outputs.get("wall_time"),
            "dt": result.outputs.get("dt"),
            "steps": result.outputs.get("steps"),
            "force_peak_instant": result.diagnostics.get("force_peak_instant"),
            "membrane_deflection_max": result.outputs.get("membrane_deflection_max"),
            "supports_broken": result.diagnostics.get("supports_broken"),
        }
        for name, expected in thesis.items():
            value = result.outputs.get(name, float("nan"))
            row[name] = value
            row[f"{name}_thesis"] = expected
            row[f"{name}_relative_error"] = (value - expected) / expected
            row[f"{name}_within_target"] = abs(value - expected) <= TOLERANCE[name] * expected
        rows.append(row)
        print({k: row[k] for k in ("velocity", "status", "penetration_max", "force_max", "time_to_max_penetration")})
    write_json(
        args.output,
        {
            "description": "elastic model with PFacets, R = 1 m, m = 11 100 kg, normal impact, vs thesis Table 6",
            "fidelity": args.fidelity,
            "fidelity_settings": level_settings(args.fidelity),
            "dt_factor": args.dt_factor,
            "materials": materials,
            "tolerance": TOLERANCE,
            "machine": machine(),
            "rows": rows,
        },
    )


if __name__ == "__main__":
    main()
