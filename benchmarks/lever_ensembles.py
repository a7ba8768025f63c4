"""Which lever moves lean-uniform's mean answer on one panel impact: dt or the membrane's extent?

Where the fidelity ladder's grid-shift ensembles show lean-uniform's mean off the reference's by
more than the target (``fidelity_ladder.py --grid-members N``), lean differs from the
reference in two settings: a larger dt and a smaller membrane. This script runs the same
grid-shift ensembles (the ladder's shifts, member 0 unshifted) for single-lever variants of
lean — by default ``lean-uniform with dt / 2`` (the reference's dt after its halving) and
``lean-uniform with dt × 2`` (lean-uniform's first step, 1/8 of the critical one) — and compares each
ensemble mean with lean-uniform's and the reference's, read from the ladder's cache at the end (the
ladder's members must be there by then; nothing of it is re-run).

Run: ``.venv/bin/python benchmarks/lever_ensembles.py --case 5 [--members 25]
[--variants "lean-uniform with dt / 2,lean-uniform with dt × 2"] [--workers 2] [--output NAME.json]``
Writes ``benchmarks/results/lever_ensembles.json`` (or ``--output``; cases and variants of one
ensemble size merge) and caches every member in ``lever_ensembles_cache.json`` (keyed on the
scene script, so an interrupted run resumes).
"""

from __future__ import annotations

import argparse
import json
import os
import threading
from concurrent.futures import ThreadPoolExecutor

from common import COEFFICIENT_TARGET, RESULTS, accepted_scenes, machine, scene_fingerprint, write_json
from fidelity_ladder import (
    COEFFICIENTS,
    PANEL,
    UNIFORM,
    VARIANTS,
    coefficients,
    ensemble_difference,
    ensemble_summary,
    grid_member_shifts,
    run_case,
)

DEFAULT_VARIANTS = ("lean-uniform with dt / 2", "lean-uniform with dt × 2")
LADDER_CACHE = RESULTS / "fidelity_ladder_cache.json"
CACHE = RESULTS / "lever_ensembles_cache.json"
OUTPUT = "lever_ensembles.json"


def ladder_members(cache: dict, name: str, case: tuple, members: int) -> list[dict]:
    """Members 0 .. members - 1 of the ladder's grid ensemble of ``name`` (lean or reference)."""
    first = cache[f"{name} {case}"]
    rows = [{"status": first["status"], **{k: first[k] for k in COEFFICIENTS}}]
    for k in range(1, members):
        key = f"{name} grid ensemble member {k} {case}"
        if key not in cache:
            raise SystemExit(f"the ladder's cache lacks {key!r}: run fidelity_ladder.py --grid-members {members} first")
        rows.append(cache[key])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", type=int, required=True, help=f"panel index, 0 .. {len(PANEL) - 1}")
    parser.add_argument("--members", type=int, default=25)
    parser.add_argument("--variants", default=",".join(DEFAULT_VARIANTS), help="names from fidelity_ladder.VARIANTS")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", default=OUTPUT, help="results file under benchmarks/results")
    args = parser.parse_args()
    if not 0 <= args.case < len(PANEL):
        parser.error(f"--case {args.case} is outside 0 .. {len(PANEL) - 1}")
    names = args.variants.split(",")
    unknown = [name for name in names if name not in VARIANTS or VARIANTS[name][2] != "full"]
    if unknown:
        parser.error(f"--variants: {unknown} are not run-to-the-end variants of fidelity_ladder.VARIANTS")
    case = PANEL[args.case]
    scene = scene_fingerprint()
    ladder = json.loads(LADDER_CACHE.read_text())
    accepted = accepted_scenes()
    if ladder.get("scene_sha256") not in accepted:
        raise SystemExit("the ladder's cache is of another scene script: rerun the ladder")
    cache = json.loads(CACHE.read_text()) if CACHE.exists() else {}
    cache = {**cache, "scene_sha256": scene} if cache.get("scene_sha256") in accepted else {"scene_sha256": scene}
    shifts = grid_member_shifts(args.members)
    lock = threading.Lock()

    def member(name: str, k: int) -> dict:
        """Member k of ``name``'s ensemble; member 0 is the ladder's own row where it ran one."""
        if k == 0 and f"{name} {case}" in ladder:
            return ladder[f"{name} {case}"]
        key = f"{name} grid ensemble member {k} {case}"
        if key not in cache:
            base, overrides, _ = VARIANTS[name]
            shift = {} if k == 0 else dict(zip(("grid_shift_t", "grid_shift_b"), map(float, shifts[k - 1])))
            result = run_case(case, base, {**overrides, **shift})
            print(name, k, result.status, coefficients(result), flush=True)
            with lock:
                cache[key] = {
                    "status": result.status,
                    **shift,
                    "wall_time": result.outputs.get("wall_time"),
                    **coefficients(result),
                }
                partial = CACHE.with_suffix(".json.tmp")  # a kill mid-write must not lose the cache
                partial.write_text(json.dumps(cache))
                os.replace(partial, CACHE)
        return cache[key]

    jobs = [(name, k) for name in names for k in range(args.members)]
    with ThreadPoolExecutor(args.workers) as pool:  # each run is its own YADE process
        rows = list(pool.map(lambda job: member(*job), jobs))
    ladder = json.loads(LADDER_CACHE.read_text())  # the ladder may have run on meanwhile
    lean = ensemble_summary(ladder_members(ladder, UNIFORM, case, args.members))
    reference = ensemble_summary(ladder_members(ladder, "reference", case, args.members))
    entries = {}
    for name in names:
        summary = ensemble_summary([row for (variant, _), row in zip(jobs, rows) if variant == name])
        entries[name] = {
            **summary,
            "against_reference": ensemble_difference(summary, reference, args.members),
            "against_lean": ensemble_difference(summary, lean, args.members),
        }
        print(
            name,
            {
                k: f"{entries[name]['against_reference']['mean_difference'][k]:+.3f} ± "
                f"{entries[name]['against_reference']['standard_error'][k]:.3f}"
                for k in COEFFICIENTS
            },
        )
    path = RESULTS / args.output
    results = json.loads(path.read_text()) if path.exists() else {}
    cases = {tuple(entry["case"]): entry for entry in results.get("cases", [])}
    kept = cases.get(case, {}).get("variants", {}) if cases.get(case, {}).get("ensemble_size") == args.members else {}
    cases[case] = {
        "case": list(case),
        "ensemble_size": args.members,
        "lean": lean,
        "reference": reference,
        "lean_against_reference": ensemble_difference(lean, reference, args.members),
        "variants": {**kept, **entries},
    }
    write_json(args.output, {"machine": machine(), "target": COEFFICIENT_TARGET, "cases": list(cases.values())})


if __name__ == "__main__":
    main()
