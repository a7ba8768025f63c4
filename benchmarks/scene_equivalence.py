"""Does an edited scene script still give the cached runs, bit for bit?

The fidelity ladder's caches are keyed on the SHA-256 of ``scene.py``, so that no run of another
scene is ever reused. An edit that only adds a path (a setting the cached levels leave off) should
not cost the hours of reference ensembles behind them: this script reruns, with the current
script, the ladder's unshifted row of every panel case at ``lean-uniform`` and at ``lean`` (the
graded membrane) and the reference's row of the cheapest cases, and compares every coefficient, the step count, the bodies and the
interactions with the cached row exactly. Only when all match does it record the cached
fingerprint as equivalent (``common.accepted_scenes``); a single difference records
``identical: false`` and the caches stay unused.

Run: ``.venv/bin/python benchmarks/scene_equivalence.py [--references 1] [--workers 2]``
Writes ``benchmarks/results/scene_equivalence.json``.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ThreadPoolExecutor

from common import RESULTS, machine, scene_fingerprint, write_json
from fidelity_ladder import PANEL, REFERENCE_OVERRIDES, UNIFORM, row_of, run_case

GRADED = "lean"  # the ladder's rows of the graded membrane, cached under this level's name
COMPARED = ("Rn", "Rt", "RTE", "vt_out_ratio", "contact_duration", "steps", "dt", "n_bodies", "status")


def same(a, b) -> bool:
    """Equal, NaN equal to NaN (JSON stores it as null)."""
    if a is None or b is None or a != a or b != b:
        return (a is None or a != a) and (b is None or b != b)
    return a == b


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--references", type=int, default=1, help="reference rows rerun, cheapest first")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cache = json.loads((RESULTS / "fidelity_ladder_cache.json").read_text())
    cached_scene = cache["scene_sha256"]
    references = sorted(PANEL, key=lambda case: cache[f"reference {case}"]["wall_time"])[: args.references]
    jobs = [(name, case, name, {}, 1.0) for name in (UNIFORM, GRADED) for case in PANEL]
    jobs += [
        ("reference", case, UNIFORM, REFERENCE_OVERRIDES, 0.5 ** cache[f"reference {case}"]["halvings"])
        for case in references
    ]

    def rerun(job):
        name, case, base, overrides, dt_factor = job
        row = row_of(case, run_case(case, base, overrides, dt_factor=dt_factor))
        old = cache[f"{name} {case}"]
        differing = [key for key in COMPARED if not same(row[key], old[key])]
        print(name, case, "identical" if not differing else f"differs in {differing}", flush=True)
        return {
            "name": name,
            "case": list(case),
            "differing": differing,
            "rerun": {key: row[key] for key in COMPARED},
            "cached": {key: old[key] for key in COMPARED},
        }

    with ThreadPoolExecutor(args.workers) as pool:
        compared = list(pool.map(rerun, jobs))
    payload = {
        "scene_sha256": scene_fingerprint(),
        "equivalent_to": cached_scene,
        "identical": all(not entry["differing"] for entry in compared),
        "compared": compared,
        "machine": machine(),
    }
    write_json("scene_equivalence.json", payload)
    print("identical" if payload["identical"] else "NOT identical: the caches stay unused")


if __name__ == "__main__":
    main()
