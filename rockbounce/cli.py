"""Command line: ``rockbounce simulate|campaign|export|train|validate|predict|report``."""

from __future__ import annotations

import argparse
import json
import math
import sys

from rockbounce.space import DEFAULT_DENSITY, SUPPORT_LAWS, ParameterError


def _json_default(value):
    return None if isinstance(value, float) and math.isnan(value) else str(value)


def _print_json(payload) -> None:
    clean = json.loads(json.dumps(payload, default=_json_default).replace("NaN", "null"))
    print(json.dumps(clean, indent=2, sort_keys=True))


def cmd_simulate(args) -> int:
    from rockbounce.runner import LEVELS, simulate

    result = simulate(args.radius, args.velocity, args.angle, args.omega, density=args.density,
                      support=args.support, pfacets=not args.no_pfacets, fidelity=args.fidelity,
                      dt_factor=args.dt_factor, timeout=args.timeout, threads=args.threads)
    if args.json:
        _print_json(result.to_dict())
    else:
        out = result.outputs
        print(f"status: {result.status}" + (f" ({result.message})" if result.message else ""))
        for name in ("Rn", "Rt", "RTE", "R_omega", "vn_out_ratio", "vt_out_ratio", "force_max",
                     "penetration_max", "contact_duration", "time_to_max_penetration", "wall_time", "steps", "dt"):
            if name in out:
                print(f"  {name:>24} = {out[name]:.6g}")
        print(f"  fidelity {args.fidelity}: {dict(LEVELS[args.fidelity])}")
    return 0 if result.status == "ok" else 3


def build_parser() -> argparse.ArgumentParser:
    from rockbounce.runner import DEFAULT_LEVEL, LEVELS

    parser = argparse.ArgumentParser(prog="rockbounce", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    sim = commands.add_parser("simulate", help="run one YADE impact")
    sim.add_argument("--radius", type=float, required=True, help="block radius [m]")
    sim.add_argument("--velocity", type=float, required=True, help="incident speed [m/s]")
    sim.add_argument("--angle", type=float, required=True, help="angle between trajectory and face [deg], 90 = normal")
    sim.add_argument("--omega", type=float, default=0.0, help="incident spin [rad/s], > 0 rolls toward +t")
    sim.add_argument("--density", type=float, default=DEFAULT_DENSITY, help="block density [kg/m3]")
    sim.add_argument("--support", choices=SUPPORT_LAWS, default="elastoplastic")
    sim.add_argument("--no-pfacets", action="store_true", help="membrane without PFacets")
    sim.add_argument("--fidelity", choices=sorted(LEVELS), default=DEFAULT_LEVEL)
    sim.add_argument("--dt-factor", type=float, default=1.0, help="scale the level's time step")
    sim.add_argument("--timeout", type=float, default=3600.0, help="wall-clock limit [s]")
    sim.add_argument("--threads", type=int, default=1, help="OpenMP threads inside YADE")
    sim.add_argument("--json", action="store_true", help="print the full result as JSON")
    sim.set_defaults(handler=cmd_simulate)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except ParameterError as error:
        print(f"rockbounce {args.command}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
