"""Fidelity ladder: wall time per impact against the error of Rn, Rt, RTE.

A panel of impacts spanning the domain is run at every variant. Each lever of the
lean scene is measured on its own, applied to the thesis scene or removed from the
lean one (those single-lever rows were measured at lean's first step, twice today's dt:
``lean with dt × 2 ...``). The reference is the lean physics on a larger membrane with dt halved
until Rn, Rt and RTE move by < 0.005. Variants too slow to run to the end (dt =
1e-7 s) are timed over a few hundred steps and extrapolated to the steps the impact
needs (``extrapolated: true``): those have no coefficients.

On every panel case, lean and the reference are also run as ensembles of
ENSEMBLE_SIZE impacts, perturbed two ways: the angle lowered by k x 1e-6 degrees
(the DEM outcome is chaotic at the 0.01 level), and the membrane grid shifted
within a cell (``grid_shift_t``, ``grid_shift_b`` from ``common.grid_shifts``: where
the block lands in a cell, which the angle shifts never move). The difference of
the ensemble means, with its standard error, says whether lean moved the answer or
only drew another sample.

Run: ``.venv/bin/python benchmarks/fidelity_ladder.py [--cases 0,3] [--variants lean,smoke]
[--grid-members 25]``
Writes ``benchmarks/results/fidelity_ladder.json`` and ``fidelity_ladder.png``.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import os
import statistics
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from common import (
    COEFFICIENT_TARGET,
    GRID_SEED,
    RESULTS,
    accepted_scenes,
    grid_shifts,
    machine,
    scene_fingerprint,
    write_json,
)

from rockbounce.runner import DEFAULT_LEVEL, level_settings, simulate

# (radius [m], velocity [m/s], angle [deg], omega [rad/s]) spanning the domain.
PANEL = [
    (0.3, 5.0, 90.0, 0.0),
    (0.3, 20.0, 30.0, 20.0),
    (0.5, 25.0, 10.0, 0.0),
    (1.0, 12.0, 45.0, 0.0),
    (1.0, 25.0, 90.0, 0.0),
    (1.0, 10.0, 70.0, -15.0),
    (2.0, 5.0, 70.0, -30.0),
    (2.0, 18.0, 20.0, 30.0),
]
# Corners of the embankment campaigns' domain (rockbounce.space.EMBANKMENT_DOMAIN) that the panel
# does not reach: the slowest impact, topspin and backspin at 1.5 x rolling, and a large fast block
# grazing the face, where graded lean runs touch its coarse cells most (coarse_contacts.json) (--corners).
CORNERS = [
    (1.0, 1.0, 45.0, 0.0),
    (0.3, 20.0, 20.0, 100.0),
    (2.0, 3.0, 60.0, -2.25),
    (2.0, 25.0, 8.0, 0.0),
]
COEFFICIENTS = ("Rn", "Rt", "RTE")
REFERENCE_EXTENT = 3.5
CONVERGED = 0.005
EXTRAPOLATION_STEPS = (100, 300)
THESIS_EXTENT = 12 / 5.2

UNIFORM = "lean-uniform"  # the default until the graded membrane: the reference is its physics
LEAN = level_settings(UNIFORM)
# The reference's first step, fixed in numbers so that its cached rows keep their meaning
# when the default level changes: half of lean's first dt_safety (1/8), now lean's own.
REFERENCE_START_SAFETY = 0.0625
# The reference: the lean physics on a larger membrane, dt halved from REFERENCE_START_SAFETY.
REFERENCE_OVERRIDES = {
    "half_extent_t": REFERENCE_EXTENT,
    "half_extent_b": REFERENCE_EXTENT,
    "dt_safety": REFERENCE_START_SAFETY,
}
MAX_HALVINGS = 1  # CPU budget: a case whose coefficients still move is marked converged: false
# lean's first dt_safety: the single-lever variants below were measured at it.
COARSE = {"dt_safety": 0.125}
COARSE_NAME = "lean-uniform with dt × 2"
# name -> (base level, overrides, mode). The named levels run on the whole panel; the
# single-lever variants (thesis + one lever, lean - one lever) on LEVER_CASES, the
# convergence variants on CONVERGENCE_CASES (VARIANT_CASES).
PREVIOUS_DEFAULT = "lean"  # the graded membrane at lean-uniform's step, the default before lean-long-step
LEVELS_RUN = ("thesis", UNIFORM, PREVIOUS_DEFAULT, DEFAULT_LEVEL, "smoke")
# The default before this one: its fine zone stretched as far as the membrane along the slide (once
# the expected slide), YADE's own Verlet distance. Grazing runs of the embankment campaign touch its
# coarse cells most, their contacts lasting longer than contact_time_scale sqrt(R) (coarse_contacts.json).
GRADED_BEFORE = "graded lean with the fine zone × 1 along the slide"
GRADED_BEFORE_OVERRIDES = {"fine_slide_allowance": None, "verlet_distance": None}
# It with the membrane and its fine zone stretched twice as far: the first candidate for today's lean.
SLIDE_CANDIDATE = "lean with slide allowance × 2"
# lean at lean-long-step's step at every speed: on the slow corners it moved Rn past 0.02 of the
# reference, so lean-long-step keeps lean's step below its slow_speed (its panel rows are lean-long-step's).
STEP_CANDIDATE = "lean with dt × 4/3"
# Levels judged by grid-landing ensembles on every case they run.
ENSEMBLE_LEVELS = (UNIFORM, PREVIOUS_DEFAULT, GRADED_BEFORE, SLIDE_CANDIDATE, STEP_CANDIDATE, DEFAULT_LEVEL)
LEVER_CASES = (0, 1, 3)
# The four cases where lean at dt x 2 missed the reference by more than 0.02: which lever,
# dt or extent, closes the gap, and is the miss more than the scatter?
CONVERGENCE_CASES = (3, 5, 6, 7)
VARIANTS = {
    "thesis": ("thesis", {}, "extrapolate"),
    "thesis + stable dt": ("thesis", {"dt": "stable", **COARSE}, "full"),
    "thesis + block-membrane contacts only": ("thesis", {"self_contacts": False}, "extrapolate"),
    f"{COARSE_NAME} without early stop": (UNIFORM, {**COARSE, "stop_on_separation": False}, "full"),
    f"{COARSE_NAME} on the thesis membrane extent": (
        UNIFORM,
        {**COARSE, "slide_allowance": 0.0, "half_extent_t": THESIS_EXTENT, "half_extent_b": THESIS_EXTENT},
        "full",
    ),
    UNIFORM: (UNIFORM, {}, "full"),
    PREVIOUS_DEFAULT: (PREVIOUS_DEFAULT, {}, "full"),
    DEFAULT_LEVEL: (DEFAULT_LEVEL, {}, "full"),
    "smoke": ("smoke", {}, "full"),
    COARSE_NAME: (UNIFORM, COARSE, "full"),
    "lean-uniform with dt / 2": (UNIFORM, {"dt_safety": LEAN["dt_safety"] / 2}, "full"),
    f"{COARSE_NAME} on the reference extent": (
        UNIFORM,
        {**COARSE, "half_extent_t": REFERENCE_EXTENT, "half_extent_b": REFERENCE_EXTENT},
        "full",
    ),
    # Is the reference converged in its step? Its ensembles at half its final step.
    "reference with dt / 2": (UNIFORM, {**REFERENCE_OVERRIDES, "dt_safety": REFERENCE_START_SAFETY / 4}, "full"),
    GRADED_BEFORE: (PREVIOUS_DEFAULT, GRADED_BEFORE_OVERRIDES, "full"),
    SLIDE_CANDIDATE: (PREVIOUS_DEFAULT, {**GRADED_BEFORE_OVERRIDES, "slide_allowance": 2.0}, "full"),
    STEP_CANDIDATE: (PREVIOUS_DEFAULT, {"dt_safety": 1 / 12}, "full"),
}
ALL_CASES = tuple(range(len(PANEL)))
VARIANT_CASES = {
    COARSE_NAME: ALL_CASES,
    "lean-uniform with dt / 2": CONVERGENCE_CASES,
    f"{COARSE_NAME} on the reference extent": CONVERGENCE_CASES,
    "reference with dt / 2": (5, 6),
    GRADED_BEFORE: ALL_CASES,
    SLIDE_CANDIDATE: ALL_CASES,
    STEP_CANDIDATE: (),  # the corners only (--corners --variants)
}
ENSEMBLE_SIZE = 5
ENSEMBLE_SHIFT = 1e-6  # degrees
GRID_BLOCK = 25  # grid-ensemble members 25, 50, ... start a new hypercube of shifts


def grid_member_shifts(members: int) -> np.ndarray:
    """Grid shifts of grid-ensemble members 1 .. members - 1 (member 0 is unshifted): members
    1 .. 4 a Latin hypercube, 5 .. 24 a second one with its own seed, then blocks of 25 members,
    each its own hypercube, so that a larger ensemble (``--grid-members``) extends the cached
    members instead of moving them."""
    sizes = [ENSEMBLE_SIZE - 1, GRID_BLOCK - ENSEMBLE_SIZE]
    while sum(sizes) < members - 1:
        sizes.append(GRID_BLOCK)
    return np.concatenate([grid_shifts(size, seed=GRID_SEED + block) for block, size in enumerate(sizes)])[
        : members - 1
    ]


def coefficients(result) -> dict:
    return {name: result.outputs.get(name, math.nan) for name in COEFFICIENTS}


def worst_change(a: dict, b: dict) -> float:
    """max |a - b| over the coefficients defined in both (Rt is NaN at normal incidence)."""
    changes = [abs(a[k] - b[k]) for k in COEFFICIENTS if math.isfinite(a[k]) and math.isfinite(b[k])]
    return max(changes) if changes else math.nan


def ensemble_summary(members: list[dict]) -> dict:
    """Mean and sample std of each coefficient over the ok members (NaN where undefined)."""
    summary = {"members": members, "mean": {}, "std": {}}
    for name in COEFFICIENTS:
        values = [m[name] for m in members if m.get("status") == "ok" and math.isfinite(m[name])]
        summary["mean"][name] = sum(values) / len(values) if values else math.nan
        summary["std"][name] = (
            math.sqrt(sum((v - summary["mean"][name]) ** 2 for v in values) / (len(values) - 1))
            if len(values) > 1
            else math.nan
        )
    return summary


def ensemble_difference(summary: dict, other: dict, members: int) -> dict:
    """Mean difference of two ensembles of ``members`` each and its standard error, per coefficient;
    and the paired one: member k of both landed at the same grid shift, so the differences landing by
    landing (where both are ok) have their own standard error, smaller where the landing point
    drives the outcome of both (``paired_standard_error``, ``pairs``)."""
    paired, pairs = {}, {}
    for k in COEFFICIENTS:
        differences = [
            a[k] - b[k]
            for a, b in zip(summary["members"], other["members"])
            if a.get("status") == b.get("status") == "ok" and math.isfinite(a[k]) and math.isfinite(b[k])
        ]
        pairs[k] = len(differences)
        mean = sum(differences) / len(differences) if differences else math.nan
        paired[k] = (
            math.sqrt(sum((d - mean) ** 2 for d in differences) / (len(differences) - 1) / len(differences))
            if len(differences) > 1
            else math.nan
        )
    return {
        "mean_difference": {k: summary["mean"][k] - other["mean"][k] for k in COEFFICIENTS},
        "standard_error": {
            k: math.sqrt((summary["std"][k] ** 2 + other["std"][k] ** 2) / members) for k in COEFFICIENTS
        },
        "paired_standard_error": paired,
        "pairs": pairs,
    }


def worst_mean_difference(ensembles, cases=None) -> dict:
    """The largest |ensemble mean - reference's| over the cases and coefficients, with its standard error."""
    cases = cases or [entry["case"] for entry in ensembles]
    worst = max(
        (
            (abs(d), k, entry, case)
            for entry, case in zip(ensembles, cases)
            for k, d in entry["mean_difference"].items()
            if math.isfinite(d)
        ),
        key=lambda item: item[0],
    )
    return {
        "value": worst[0],
        "coefficient": worst[1],
        "case": worst[3],
        "standard_error": worst[2]["standard_error"][worst[1]],
        "paired_standard_error": worst[2]["paired_standard_error"][worst[1]],
        "cases": len(ensembles),
    }


def level_summary(level, ensembles, ensemble_cases, thesis) -> dict:
    """Median wall time, worst single-run and ensemble-mean |difference| to the reference,
    and the median wall-time ratio of the thesis scene to ``level`` over the panel."""
    errors = [c["error_to_reference"] for c in level["cases"] if math.isfinite(c["error_to_reference"])]
    summary = {
        "median_wall_time": statistics.median(c["wall_time"] for c in level["cases"]),
        "worst_error": max(errors, default=math.nan),
        "all_ok": all(c["status"] == "ok" for c in level["cases"]),
    }
    if ensembles:
        summary["worst_ensemble_mean_difference"] = worst_mean_difference(ensembles, ensemble_cases)
    if thesis:
        impact = lambda row: (row["radius"], row["velocity"], row["angle"], row["omega"])  # noqa: E731
        by_impact = {impact(row): row for row in level["cases"]}
        summary["median_speedup_vs_thesis"] = statistics.median(
            row["wall_time"] / by_impact[impact(row)]["wall_time"]
            for row in thesis["cases"]
            if impact(row) in by_impact
        )
    return summary


def run_case(case, base, overrides, **kwargs):
    return simulate(*case, fidelity=base, fidelity_overrides=overrides, timeout=7200, **kwargs)


def reference(case) -> dict:
    """Halve dt from REFERENCE_START_SAFETY until the coefficients move < CONVERGED."""
    history = []
    previous = None
    for halving in range(MAX_HALVINGS + 1):
        result = run_case(case, UNIFORM, REFERENCE_OVERRIDES, dt_factor=0.5**halving)
        row = row_of(case, result)
        history.append(row)
        print("  reference", case, halving, result.status, {k: row[k] for k in COEFFICIENTS}, flush=True)
        if result.status != "ok":
            break
        if previous is not None and worst_change(coefficients(result), previous) < CONVERGED:
            break
        previous = coefficients(result)
    final = dict(history[-1])
    final["halvings"] = len(history) - 1
    final["dt_history"] = [row["dt"] for row in history]
    final["coefficient_history"] = [{k: row[k] for k in COEFFICIENTS} for row in history]
    final["converged"] = (
        len(history) > 1 and history[-1]["status"] == "ok" and worst_change(history[-1], history[-2]) < CONVERGED
    )
    return final


def row_of(case, result, extrapolated=False, wall_time=None, steps=None) -> dict:
    radius, velocity, angle, omega = case
    row = {
        "radius": radius,
        "velocity": velocity,
        "angle": angle,
        "omega": omega,
        "status": result.status,
        "message": result.message,
        "wall_time": wall_time if wall_time is not None else result.outputs.get("wall_time"),
        "steps": steps if steps is not None else result.outputs.get("steps"),
        "dt": result.outputs.get("dt"),
        "n_bodies": result.outputs.get("n_bodies"),
        "extrapolated": extrapolated,
    }
    row.update({name: (math.nan if extrapolated else result.outputs.get(name, math.nan)) for name in COEFFICIENTS})
    for name in ("vt_out_ratio", "contact_duration"):
        row[name] = math.nan if extrapolated else result.outputs.get(name, math.nan)
    return row


def extrapolated_row(case, base, overrides, needed_time) -> dict:
    """Time steps EXTRAPOLATION_STEPS[0] to [1] and scale to the steps ``needed_time`` [s] takes.

    The difference of two runs excludes building and the first steps' contact detection.
    """
    short, long = (run_case(case, base, overrides, max_steps=n) for n in EXTRAPOLATION_STEPS)
    time_per_step = (long.diagnostics["integration_time"] - short.diagnostics["integration_time"]) / (
        long.outputs["steps"] - short.outputs["steps"]
    )
    building = long.outputs["wall_time"] - long.diagnostics["integration_time"]
    dt = long.outputs["dt"]
    needed_steps = math.ceil(needed_time / dt)
    row = row_of(case, long, extrapolated=True, wall_time=building + time_per_step * needed_steps, steps=needed_steps)
    row["timed_steps"] = list(EXTRAPOLATION_STEPS)
    row["time_per_step"] = time_per_step
    return row


def plot_scatter(ax, grid_scatter) -> None:
    """Grid-landing ensemble mean minus the reference's, +- one paired standard error, per case and
    coefficient, for every ENSEMBLE_LEVELS level (one marker each)."""
    colours = {"Rn": "tab:blue", "Rt": "tab:green", "RTE": "tab:red"}
    markers = dict(zip(ENSEMBLE_LEVELS, ("s", "D", "^", "o", "v", "P")))
    cases = sorted({tuple(entry["case"]) for entry in grid_scatter}, key=(PANEL + CORNERS).index)
    for entry in grid_scatter:
        row = cases.index(tuple(entry["case"]))
        offset = 0.16 * (ENSEMBLE_LEVELS.index(entry["level"]) - (len(ENSEMBLE_LEVELS) - 1) / 2)
        for step, name in zip((-0.08, 0.0, 0.08), COEFFICIENTS):
            difference, error = entry["mean_difference"][name], entry["paired_standard_error"][name]
            if difference is not None and math.isfinite(difference):  # None: Rt at normal incidence, from JSON
                label = f"{name}, {entry['level']}"
                filled = entry["level"] == DEFAULT_LEVEL
                ax.errorbar(
                    [difference],
                    [row + offset + step],
                    xerr=[error],
                    fmt=markers[entry["level"]],
                    color=colours[name],
                    markerfacecolor=colours[name] if filled else "white",
                    capsize=3,
                    label=label if label not in ax.get_legend_handles_labels()[1] else None,
                )
    ax.axvspan(
        -COEFFICIENT_TARGET, COEFFICIENT_TARGET, color="grey", alpha=0.15, label=f"target |Δ| ≤ {COEFFICIENT_TARGET:g}"
    )
    ax.axvline(0.0, color="grey", linewidth=0.8)
    ax.set_yticks(range(len(cases)), ["R={0:g} m, {1:g} m/s, {2:g}°, ω={3:g}".format(*c) for c in cases], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("ensemble mean − reference's, ± one standard error of the landing-by-landing differences [-]")
    ax.set_title(f"Ensembles of {grid_scatter[0]['ensemble_size']} landings, the grid shifted in a cell", fontsize=9)
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3)


def plot(payload, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid_scatter = payload.get("grid_scatter") or []
    if grid_scatter:
        fig, (ax, spread_ax) = plt.subplots(1, 2, figsize=(17, 8), gridspec_kw={"width_ratios": [11, 6]})
        plot_scatter(spread_ax, grid_scatter)
    else:
        fig, ax = plt.subplots(figsize=(11, 8))
    top = 0.0
    for level in payload["levels"]:
        errors = [c.get("error_to_reference", math.nan) for c in level["cases"]]
        finite = [e for e in errors if e is not None and math.isfinite(e)]
        top = max([top] + finite)
    for level in payload["levels"]:
        walls = [c["wall_time"] for c in level["cases"] if c["wall_time"]]
        if not walls:
            continue
        median_wall = sorted(walls)[len(walls) // 2]
        errors = [c.get("error_to_reference") for c in level["cases"]]
        finite = [e for e in errors if e is not None and math.isfinite(e)]
        if level["name"] == "reference":
            ax.scatter(
                [median_wall], [0.0], marker="*", s=140, color="black", label="reference (error 0 by definition)"
            )
            ax.annotate("reference", (median_wall, 0.0), textcoords="offset points", xytext=(5, 5), fontsize=8)
        elif finite:
            ax.scatter([median_wall], [max(finite)], s=60, label=f"{level['name']} (worst over panel)")
            ax.annotate(
                level["name"], (median_wall, max(finite)), textcoords="offset points", xytext=(5, 5), fontsize=8
            )
        else:
            y = 1.15 * top if top else 1.0
            ax.scatter(
                [median_wall], [y], marker="^", s=70, label=f"{level['name']} (extrapolated, error not measured)"
            )
            ax.annotate(level["name"], (median_wall, y), textcoords="offset points", xytext=(5, -12), fontsize=8)
    for key, marker in (("uniform_summary", "s"), ("default_summary", "D")):
        summary = payload.get(key) or {}
        worst_mean = summary.get("worst_grid_ensemble_mean_difference")
        if worst_mean:  # the level's answer as the ensembles measure it, not one draw
            name = UNIFORM if key == "uniform_summary" else payload["default"]
            ax.errorbar(
                [summary["median_wall_time"]],
                [worst_mean["value"]],
                yerr=[worst_mean["paired_standard_error"]],
                fmt=marker,
                color="black",
                capsize=3,
                label=f"{name}: worst |Δ| of a grid-ensemble mean "
                f"({payload['grid_scatter'][0]['ensemble_size']} landings), ± s.e.",
            )
    ax.axhline(
        COEFFICIENT_TARGET, color="grey", linestyle="--", linewidth=1, label=f"target |Δ| = {COEFFICIENT_TARGET:g}"
    )
    ax.set_xscale("log")
    ax.set_xlabel("median wall time per impact [s] (log)")
    ax.set_ylabel("worst |ΔRn|, |ΔRt|, |ΔRTE| to the reference over the panel [-]")
    ax.set_title(
        f"Fidelity ladder: cost against error ({payload['machine']['date'][:10]}, {payload['machine']['cpus']} cores)"
    )
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", help="comma-separated panel indices (default: all)")
    parser.add_argument(
        "--corners",
        action="store_true",
        help="run the CORNERS of the embankment domain instead of the panel (with --output)",
    )
    parser.add_argument("--variants", help="comma-separated variant names (default: all)")
    parser.add_argument("--output", default="fidelity_ladder", help="file stem under benchmarks/results")
    parser.add_argument("--workers", type=int, default=2, help="panel cases run side by side")
    parser.add_argument(
        "--grid-members",
        type=int,
        default=ENSEMBLE_SIZE,
        help=f"members of each grid-shift ensemble (default {ENSEMBLE_SIZE}; more extend the cached ones)",
    )
    parser.add_argument(
        "--cached-only", action="store_true", help="write the results of the rows measured so far, run nothing"
    )
    args = parser.parse_args()
    panel = CORNERS if args.corners else PANEL
    cases = [panel[int(i)] for i in args.cases.split(",")] if args.cases else panel
    names = args.variants.split(",") if args.variants else list(VARIANTS)
    cache_path = RESULTS / "fidelity_ladder_cache.json"
    lock = threading.Lock()

    scene = scene_fingerprint()

    accepted = accepted_scenes()

    def read_cache() -> dict:
        """The cached rows of this scene script or of one it was found equivalent to (rows of
        another scene are never reused)."""
        stored = json.loads(cache_path.read_text()) if cache_path.exists() else {}
        if stored.get("scene_sha256") not in accepted:
            return {"scene_sha256": scene}
        return {**stored, "scene_sha256": scene}

    def cached(key, compute):
        """Rows already measured are reused, so an interrupted ladder resumes; ladders
        running side by side on disjoint cases share the cache (merged under a file lock)."""
        known = read_cache()
        if key in known:
            return known[key]
        if args.cached_only:
            return None
        value = compute()
        with lock, open(cache_path.with_suffix(".lock"), "w") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            merged = read_cache()
            merged[key] = value
            partial = cache_path.with_suffix(".json.tmp")  # a kill mid-write must not lose the cache
            partial.write_text(json.dumps(merged))
            os.replace(partial, cache_path)
        return value

    def run_all(case):
        ref = cached(f"reference {case}", lambda: reference(case))
        rows = {}
        if ref is None:
            return None, rows
        for name in names:
            # a panel case runs the variants measured there; a corner the levels and those named in --variants
            if name not in LEVELS_RUN and (
                PANEL.index(case) not in VARIANT_CASES.get(name, LEVER_CASES) if case in PANEL else not args.variants
            ):
                continue
            row = cached(f"{name} {case}", lambda: variant_row(name, case, ref))
            if row is not None:
                rows[name] = row
        return ref, rows

    def variant_row(name, case, ref):
        base, overrides, mode = VARIANTS[name]
        if mode == "extrapolate":
            base_settings = level_settings(base)
            approach = base_settings["initial_gap_ratio"] * case[0] / (case[1] * math.sin(math.radians(case[2])))
            needed = approach + ref["contact_duration"] + base_settings["separation_hold"]
            row = extrapolated_row(case, base, overrides, needed)
        else:
            row = row_of(case, run_case(case, base, overrides))
            row["error_to_reference"] = worst_change(row, ref) if row["status"] == "ok" else math.nan
        print(name, case, row["status"], row["wall_time"], row.get("error_to_reference"), flush=True)
        return row

    shifts = grid_member_shifts(args.grid_members)

    def member(case, k, name, base, overrides, dt_factor, kind):
        """Ensemble member k > 0: the angle lowered by k x ENSEMBLE_SHIFT, or the grid shifted."""
        if kind == "angle":
            impact, shift = (case[0], case[1], case[2] - k * ENSEMBLE_SHIFT, case[3]), {}
        else:
            impact = case
            shift = dict(zip(("grid_shift_t", "grid_shift_b"), map(float, shifts[k - 1])))
        result = run_case(impact, base, {**overrides, **shift}, dt_factor=dt_factor)
        print("  ensemble", kind, name, impact, shift, result.status, coefficients(result), flush=True)
        return {
            "status": result.status,
            "angle": impact[2],
            **shift,
            "wall_time": result.outputs.get("wall_time"),
            **coefficients(result),
        }

    def ensemble(case, name, first, base, overrides, dt_factor, kind):
        """The summary of ``name``'s ensemble of ``kind`` on ``case``; member 0: its row already run
        (None while members are missing with --cached-only)."""
        size, label = (ENSEMBLE_SIZE, "ensemble") if kind == "angle" else (args.grid_members, "grid ensemble")
        members = [
            {
                "status": first["status"],
                "angle": case[2],
                "wall_time": first["wall_time"],
                **{k: first[k] for k in COEFFICIENTS},
            }
        ]
        members += [
            cached(
                f"{name} {label} member {k} {case}", lambda k=k: member(case, k, name, base, overrides, dt_factor, kind)
            )
            for k in range(1, size)
        ]
        return None if any(m is None for m in members) else ensemble_summary(members)

    def scatter(case, ref, rows, kind):
        """Ensembles against the reference's: (angle kind) of lean-uniform,
        (grid kind) of every ENSEMBLE_LEVELS level, one entry per level."""
        size = ENSEMBLE_SIZE if kind == "angle" else args.grid_members
        reference = ensemble(case, "reference", ref, UNIFORM, REFERENCE_OVERRIDES, 0.5 ** ref["halvings"], kind)
        if reference is None:
            return []
        names = (UNIFORM,) if kind == "angle" else ENSEMBLE_LEVELS
        entries = []
        for name in names:
            if name not in rows:
                continue
            summary = ensemble(case, name, rows[name], *VARIANTS[name][:2], 1.0, kind)
            if summary is None:
                continue
            entry = {
                "case": list(case),
                "level": name,
                "ensemble_size": size,
                "ensemble": summary,
                "reference": reference,
                **ensemble_difference(summary, reference, size),
            }
            if kind == "angle":
                entry["angle_shift_deg"] = ENSEMBLE_SHIFT
            else:
                entry["grid_shifts"] = shifts.tolist()
            entries.append(entry)
        return entries

    def run_with_scatter(case):
        ref, rows = run_all(case)
        spreads = {}
        if ref is not None:
            kinds = ("grid",) if args.corners else ("angle", "grid")  # the angle shifts never moved the answer
            spreads = {kind: scatter(case, ref, rows, kind) for kind in kinds}
        return ref, rows, spreads

    with ThreadPoolExecutor(args.workers) as pool:  # each run is its own YADE process
        results = list(pool.map(run_with_scatter, cases))
    outcomes = [(ref, rows) for ref, rows, _ in results if ref is not None]
    scatters = [entry for _, _, spreads in results for entry in spreads.get("angle", [])]
    grid_scatters = [entry for _, _, spreads in results for entry in spreads.get("grid", [])]
    levels = [
        {
            "name": "reference",
            "settings": level_settings(UNIFORM, **REFERENCE_OVERRIDES),
            "dt_halving": f"until the coefficients move < {CONVERGED}, at most {MAX_HALVINGS} times",
            "cases": [ref for ref, _ in outcomes],
        }
    ]
    for name in names:
        base, overrides, mode = VARIANTS[name]
        levels.append(
            {
                "name": name,
                "base": base,
                "overrides": overrides,
                "settings": dict(level_settings(base, **overrides)),
                "cases": [rows[name] for _, rows in outcomes if name in rows],
            }
        )
    payload = {
        "reference": "reference",
        "default": DEFAULT_LEVEL,
        "machine": machine(),
        "panel": [list(c) for c in cases],
        "cases_measured": len(outcomes),
        "converged_when": CONVERGED,
        "levels": levels,
        "scatter": scatters,
        "grid_scatter": grid_scatters,
    }
    thesis = next((level for level in levels if level["name"] == "thesis"), None)
    # coarse_summary: the cost of lean-uniform at dt x 2 (its first step), whose grid ensembles
    # lever_ensembles.py compares
    for key, name in (
        ("default_summary", DEFAULT_LEVEL),
        ("previous_default_summary", PREVIOUS_DEFAULT),
        ("uniform_summary", UNIFORM),
        ("coarse_summary", COARSE_NAME),
    ):
        level = next((level for level in levels if level["name"] == name), None)
        if not level or not level["cases"]:
            continue
        angle = [entry for entry in scatters if entry["level"] == name]
        payload[key] = level_summary(level, angle, [entry["case"] for entry in angle], thesis)
        grid = [entry for entry in grid_scatters if entry["level"] == name]
        if grid:
            payload[key]["worst_grid_ensemble_mean_difference"] = worst_mean_difference(grid)
    write_json(f"{args.output}.json", payload)
    plot(payload, RESULTS / f"{args.output}.png")


if __name__ == "__main__":
    main()
