"""What an impact costs at each lever toward the cheaper default level, side by side in one run.

Every variant runs the fidelity ladder's panel (member 0 of its grid ensembles, and the next
``--landings`` - 1 grid shifts), interleaved case by case so that the machine's load falls on
all variants alike:

- ``lean-uniform``: the default when the cost was first measured, one YADE process per impact (as
  campaigns ran it then);
- ``lean-uniform, reused process``: the same scenes in one persistent YADE process per thread;
- ``lean-long-step, new process``: the default, the graded membrane at a third longer step, one
  process per impact;
- ``lean-long-step``: the same in a persistent process (the default as campaigns run it);
- ``lean-long-step with YADE's Verlet distance``, ``... with energy tracking``: YADE's own engine
  settings (the default runs the collider once bodies moved an element radius, and tracks no energy);
- ``lean``, the default before it (the graded membrane at lean-uniform's step), the graded membrane
  before that (its fine zone stretched once the expected slide, YADE's Verlet distance), and the
  ladder's first candidate, membrane and fine zone stretched twice the slide, in a persistent process.

Reports per variant the median wall time per impact, the median of its ratio to
``lean-uniform`` on the same landing, the median time per step and the bodies. Accuracy is not
judged here (single landings scatter): ``fidelity_ladder.py --grid-members 25`` does that.

Run: ``.venv/bin/python benchmarks/level_cost.py [--landings 2] [--workers 2]``
Writes ``benchmarks/results/level_cost.json`` and ``level_cost.png``.
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ThreadPoolExecutor

from common import RESULTS, machine, write_json
from fidelity_ladder import GRADED_BEFORE, PANEL, PREVIOUS_DEFAULT, SLIDE_CANDIDATE, UNIFORM, grid_member_shifts
from fidelity_ladder import VARIANTS as VARIANTS_OF_LADDER

from rockbounce.runner import DEFAULT_LEVEL, level_settings, simulate

# name -> (level, overrides, reuse_process)
VARIANTS = {
    UNIFORM: (UNIFORM, {}, False),
    f"{UNIFORM}, reused process": (UNIFORM, {}, True),
    f"{DEFAULT_LEVEL}, new process": (DEFAULT_LEVEL, {}, False),
    DEFAULT_LEVEL: (DEFAULT_LEVEL, {}, True),
    f"{DEFAULT_LEVEL} with YADE's Verlet distance": (DEFAULT_LEVEL, {"verlet_distance": None}, True),
    f"{DEFAULT_LEVEL} with energy tracking": (DEFAULT_LEVEL, {"track_energy": True}, True),
    PREVIOUS_DEFAULT: (PREVIOUS_DEFAULT, {}, True),
    GRADED_BEFORE: (*VARIANTS_OF_LADDER[GRADED_BEFORE][:2], True),
    SLIDE_CANDIDATE: (*VARIANTS_OF_LADDER[SLIDE_CANDIDATE][:2], True),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--landings", type=int, default=2, help="grid landings per panel case")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    shifts = [(0.0, 0.0)] + [tuple(map(float, shift)) for shift in grid_member_shifts(args.landings)]
    jobs = [(case, landing, name) for case in PANEL for landing in range(args.landings) for name in VARIANTS]

    def run(job):
        case, landing, name = job
        level, overrides, reuse = VARIANTS[name]
        shift = dict(zip(("grid_shift_t", "grid_shift_b"), shifts[landing]))
        result = simulate(
            *case, fidelity=level, fidelity_overrides={**overrides, **shift}, reuse_process=reuse, timeout=3600
        )
        outputs = result.outputs
        row = {
            "variant": name,
            "case": list(case),
            "landing": landing,
            "status": result.status,
            "wall_time": outputs.get("wall_time"),
            "steps": outputs.get("steps"),
            "n_bodies": outputs.get("n_bodies"),
            "integration_time": result.diagnostics.get("integration_time"),
            "coarse_contact_samples": outputs.get("coarse_contact_samples"),
        }
        print(name, case, landing, result.status, round(row["wall_time"], 2), row["steps"], row["n_bodies"], flush=True)
        return row

    with ThreadPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run, jobs))
    baseline = {(tuple(r["case"]), r["landing"]): r["wall_time"] for r in rows if r["variant"] == UNIFORM}
    summaries = {}
    for name, (level, overrides, reuse) in VARIANTS.items():
        mine = [r for r in rows if r["variant"] == name]
        ok = [r for r in mine if r["status"] == "ok"]
        summaries[name] = {
            "level": level,
            "overrides": overrides,
            "reuse_process": reuse,
            "settings": level_settings(level, **overrides),
            "runs": len(mine),
            "ok": len(ok),
            "median_wall_time": statistics.median(r["wall_time"] for r in mine),
            "median_ratio_to_uniform": statistics.median(
                r["wall_time"] / baseline[(tuple(r["case"]), r["landing"])] for r in mine
            ),
            "median_time_per_step": statistics.median(r["integration_time"] / r["steps"] for r in ok),
            "median_steps": statistics.median(r["steps"] for r in ok),
            "median_bodies": statistics.median(r["n_bodies"] for r in ok),
            "median_overhead": statistics.median(r["wall_time"] - r["integration_time"] for r in ok),
            "runs_touching_coarse_cells": sum(1 for r in ok if r["coarse_contact_samples"]),
        }
        print(
            f"{name:40s} median {summaries[name]['median_wall_time']:.2f} s, "
            f"x{summaries[name]['median_ratio_to_uniform']:.3f} of {UNIFORM}",
            flush=True,
        )
    payload = {
        "machine": machine(),
        "panel": [list(c) for c in PANEL],
        "landings": args.landings,
        "workers": args.workers,
        "uniform": UNIFORM,
        "default": DEFAULT_LEVEL,
        "variants": summaries,
        "rows": rows,
    }
    write_json("level_cost.json", payload)
    plot(payload)


def plot(payload) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(payload["variants"])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for y, name in enumerate(names):
        walls = [r["wall_time"] for r in payload["rows"] if r["variant"] == name]
        ax.scatter(walls, [y] * len(walls), s=14, alpha=0.5, color="tab:blue")
        median = payload["variants"][name]["median_wall_time"]
        ax.scatter([median], [y], marker="|", s=400, color="black")
        ax.annotate(
            f"×{payload['variants'][name]['median_ratio_to_uniform']:.2f}",
            (median, y),
            textcoords="offset points",
            xytext=(6, 6),
            fontsize=8,
        )
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel(
        f"wall time per impact [s] (log); bar: median; ×: median ratio to {payload['uniform']} on the same landing"
    )
    ax.set_title(
        f"Cost per panel impact, {payload['landings']} landings per case, side by side "
        f"({payload['machine']['date'][:10]}, {payload['workers']} at a time)",
        fontsize=9,
    )
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    path = RESULTS / "level_cost.png"
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
