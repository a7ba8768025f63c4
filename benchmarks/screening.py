"""Screening: which of the embankment's properties earn a dimension of the surrogate? Morris elementary effects.

Morris (1991) trajectories over the four impact inputs (the campaign domain) and every candidate
property of the embankment (``space.EMBANKMENT``) and the block's density (``space.BLOCK_DENSITY``),
each uniform in its practitioner range: ``--trajectories`` r of (k + 1) YADE runs at the default
level, k = 11 factors, p = 4 levels, a step of Delta = 2/3 of a range.  For each factor and each
of Rn, vt_out/|v_in| and RTE: mu* (the mean |elementary effect|, i.e. the output's change over
the factor's whole range) and sigma (its spread: non-linearity and interactions).

The yardstick is the simulator's own scatter: a run is one draw of a chaotic outcome
(``holdout_grid_repeats.json``: the pooled std s of each coefficient over grid landings).  An
elementary effect is a difference of two runs over Delta, so a factor with no effect still shows
mu* ~ sqrt(2) s / Delta * sqrt(2 / pi) (the mean |.| of that noise): the noise floor.  A factor
earns a dimension when its mu* exceeds ``FLOOR_MULTIPLE`` times the floor for any coefficient.

Run: ``.venv/bin/python benchmarks/screening.py [--trajectories 8] [--workers 2]``
Writes ``benchmarks/results/screening.json`` and ``.png``; every run is cached in
``screening_cache.json`` (keyed on the scene script), so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import json
import math
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from common import RESULTS, machine, scene_fingerprint, write_json

from rockbounce.runner import DEFAULT_LEVEL, simulate
from rockbounce.space import BLOCK_DENSITY, DOMAIN, EMBANKMENT, INPUT_NAMES

FACTORS = {**{name: DOMAIN[name] for name in INPUT_NAMES}, **EMBANKMENT, "density": BLOCK_DENSITY}
COEFFICIENTS = ("Rn", "vt_out_ratio", "RTE")  # the tangential one as the surrogate learns it (NaN-free)
LEVELS = 4
DELTA = LEVELS / (2 * (LEVELS - 1))
FLOOR_MULTIPLE = 2.0
SEED = 2026
CACHE = RESULTS / "screening_cache.json"


def trajectories(count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``count`` Morris trajectories in the unit cube, each (k + 1, k): a base point on the lower
    levels, then one factor at a time moved by +Delta, in a random order, each factor mirrored
    (x -> 1 - x) at random so that steps go both ways."""
    k = len(FACTORS)
    lower = np.arange(LEVELS) / (LEVELS - 1)
    lower = lower[lower + DELTA <= 1.0 + 1e-12]
    result = []
    for _ in range(count):
        base = rng.choice(lower, size=k)
        points = [base.copy()]
        for factor in rng.permutation(k):
            step = points[-1].copy()
            step[factor] += DELTA
            points.append(step)
        mirror = rng.random(k) < 0.5
        result.append(np.where(mirror, 1.0 - np.array(points), np.array(points)))
    return result


def physical(unit: np.ndarray) -> dict[str, float]:
    return {name: float(p.low + u * (p.high - p.low)) for (name, p), u in zip(FACTORS.items(), unit)}


def noise_floor(scatter: float) -> float:
    """mu* of a factor without effect: the mean |difference of two runs| / Delta, in output units."""
    return math.sqrt(2.0) * scatter / DELTA * math.sqrt(2.0 / math.pi)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trajectories", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    design = trajectories(args.trajectories, np.random.default_rng(SEED))
    fingerprint = scene_fingerprint()
    cache = json.loads(CACHE.read_text()) if CACHE.exists() else {}
    lock = threading.Lock()

    def run(unit):
        point = physical(unit)
        key = f"{fingerprint} {DEFAULT_LEVEL} " + json.dumps(point, sort_keys=True)
        with lock:
            if key in cache:
                return cache[key]
        impact = {name: point[name] for name in INPUT_NAMES}
        result = simulate(
            **impact,
            density=point["density"],
            fidelity=DEFAULT_LEVEL,
            embankment={name: point[name] for name in EMBANKMENT},
        )
        row = {
            "status": result.status,
            "wall_time": result.outputs.get("wall_time"),
            **{name: result.outputs.get(name) for name in COEFFICIENTS},
        }
        with lock:
            cache[key] = row
            CACHE.write_text(json.dumps(cache, indent=1, sort_keys=True))
        print(result.status, {n: row[n] for n in COEFFICIENTS}, flush=True)
        return row

    with ThreadPoolExecutor(args.workers) as pool:
        rows = [list(pool.map(run, trajectory)) for trajectory in design]
    effects = {name: {c: [] for c in COEFFICIENTS} for name in FACTORS}
    for trajectory, results in zip(design, rows):
        for before, after, a, b in zip(trajectory, trajectory[1:], results, results[1:]):
            factor = list(FACTORS)[int(np.argmax(np.abs(after - before)))]
            step = float(np.sum(after - before))  # +Delta or -Delta
            for c in COEFFICIENTS:
                if (
                    a["status"] == b["status"] == "ok"
                    and a[c] is not None
                    and b[c] is not None
                    and math.isfinite(a[c])
                    and math.isfinite(b[c])
                ):
                    effects[factor][c].append((b[c] - a[c]) / step)
    scatter_file = json.loads((RESULTS / "holdout_grid_repeats.json").read_text())["scatter"]
    scatter = {c: scatter_file[c]["pooled_std"] for c in COEFFICIENTS}
    floors = {c: noise_floor(scatter[c]) for c in COEFFICIENTS}
    table = {}
    for name, by_coefficient in effects.items():
        table[name] = {}
        for c, values in by_coefficient.items():
            values = np.asarray(values)
            table[name][c] = {
                "mu_star": float(np.mean(np.abs(values))) if len(values) else None,
                "sigma": float(np.std(values, ddof=1)) if len(values) > 1 else None,
                "effects": len(values),
            }
        table[name]["earns_a_dimension"] = any(
            table[name][c]["mu_star"] is not None and table[name][c]["mu_star"] > FLOOR_MULTIPLE * floors[c]
            for c in COEFFICIENTS
        )
    statuses = [row["status"] for results in rows for row in results]
    payload = {
        "machine": machine(),
        "level": DEFAULT_LEVEL,
        "trajectories": args.trajectories,
        "levels": LEVELS,
        "delta": DELTA,
        "seed": SEED,
        "runs": len(statuses),
        "statuses": {s: statuses.count(s) for s in sorted(set(statuses))},
        "factors": {
            name: {
                "units": p.units,
                "range": [p.low, p.high],
                "default": getattr(p, "default", None),
                "why": getattr(p, "why", ""),
            }
            for name, p in FACTORS.items()
        },
        "scatter": scatter,
        "noise_floor": floors,
        "floor_multiple": FLOOR_MULTIPLE,
        "effects": table,
        "kept": [name for name in EMBANKMENT if table[name]["earns_a_dimension"]]
        + (["density"] if table["density"]["earns_a_dimension"] else []),
    }
    for name, entry in table.items():
        print(
            f"{name:>30}: "
            + "  ".join(f"{c} mu* {number(entry[c]['mu_star'])}" for c in COEFFICIENTS)
            + ("  <- earns a dimension" if entry["earns_a_dimension"] else "")
        )
    path = write_json("screening.json", payload)
    plot(payload, path.with_suffix(".png"))


def number(value) -> str:
    return "-" if value is None else f"{value:.3f}"


def plot(payload, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(16, 5))
    for ax, c in zip(axes, COEFFICIENTS):
        for name, entry in payload["effects"].items():
            mu, sigma = entry[c]["mu_star"], entry[c]["sigma"]
            if mu is None or sigma is None:
                continue
            impact = name in INPUT_NAMES
            ax.scatter(mu, sigma, marker="o" if impact else "s", color="tab:blue" if impact else "tab:red")
            ax.annotate(name, (mu, sigma), fontsize=7, xytext=(3, 3), textcoords="offset points")
        floor = payload["floor_multiple"] * payload["noise_floor"][c]
        ax.axvline(
            floor,
            color="grey",
            linestyle=":",
            label=f"{payload['floor_multiple']:g} x the noise floor of the simulator's scatter",
        )
        ax.set_xlabel(f"mu* of {c} (change over the factor's range)")
        ax.set_ylabel("sigma")
        ax.set_title(c)
    axes[0].legend(fontsize=8)
    figure.suptitle(
        f"Morris screening, {payload['trajectories']} trajectories, {payload['runs']} YADE runs at "
        f"{payload['level']} (circles: impact inputs, squares: properties)"
    )
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
