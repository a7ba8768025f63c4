"""What the scene answers below the campaign domain's 5 m/s, where trajectory codes send most toe impacts.

At each radius and speed (an oblique and a normal impact, no spin), the default level is run
``--members`` times with the membrane grid shifted within a cell (member 0 unshifted; the
ladder's shifts, ``common.grid_shifts``): the status of every run, and the mean and standard
deviation of Rn, Rt, RTE over the ok ones, with the wall time and contact duration.  A speed
where runs stop being ``ok`` or the scatter swamps the mean is where the scene stops giving a
meaningful answer.

Run: ``.venv/bin/python benchmarks/slow_impacts.py [--members 5] [--workers 2]``
Writes ``benchmarks/results/slow_impacts.json`` (and ``.png``); every run is cached in
``slow_impacts_cache.json`` (keyed on the scene script), so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import threading
from concurrent.futures import ThreadPoolExecutor

from common import RESULTS, grid_shifts, machine, scene_fingerprint, write_json

from rockbounce.runner import DEFAULT_LEVEL, simulate

RADII = (0.3, 1.0, 2.0)  # m
SPEEDS = (0.5, 1.0, 2.0, 3.5, 5.0)  # m/s: 5 is the campaign domain's lower bound
ANGLES = (45.0, 90.0)  # degree
COEFFICIENTS = ("Rn", "Rt", "RTE")
CACHE = RESULTS / "slow_impacts_cache.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--members", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    shifts = grid_shifts(args.members)
    fingerprint = scene_fingerprint()
    cache = json.loads(CACHE.read_text()) if CACHE.exists() else {}
    lock = threading.Lock()

    def member(radius, speed, angle, k):
        key = f"{fingerprint} {DEFAULT_LEVEL} {radius} {speed} {angle} {k}"
        with lock:
            if key in cache:
                return cache[key]
        overrides = {} if k == 0 else {"grid_shift_t": float(shifts[k][0]), "grid_shift_b": float(shifts[k][1])}
        result = simulate(radius, speed, angle, 0.0, fidelity=DEFAULT_LEVEL, fidelity_overrides=overrides)
        row = {
            "status": result.status,
            "message": result.message,
            "wall_time": result.outputs.get("wall_time"),
            "contact_duration": result.outputs.get("contact_duration"),
            **{name: result.outputs.get(name) for name in COEFFICIENTS},
        }
        with lock:
            cache[key] = row
            CACHE.write_text(json.dumps(cache, indent=1, sort_keys=True))
        print(radius, speed, angle, k, row["status"], {n: row[n] for n in COEFFICIENTS}, flush=True)
        return row

    jobs = [(r, v, a, k) for r in RADII for v in SPEEDS for a in ANGLES for k in range(args.members)]
    with ThreadPoolExecutor(args.workers) as pool:
        rows = list(pool.map(lambda job: member(*job), jobs))
    cases = []
    for index in range(0, len(jobs), args.members):
        radius, speed, angle, _ = jobs[index]
        members = rows[index : index + args.members]
        ok = [m for m in members if m["status"] == "ok"]
        summary = {
            "radius": radius,
            "velocity": speed,
            "angle": angle,
            "statuses": {s: sum(m["status"] == s for m in members) for s in {m["status"] for m in members}},
            "wall_time_median_s": statistics.median(m["wall_time"] for m in members if m["wall_time"]),
            "members": members,
        }
        for name in COEFFICIENTS:
            values = [m[name] for m in ok if m[name] is not None and math.isfinite(m[name])]
            summary[name] = {
                "mean": statistics.fmean(values) if values else None,
                "std": statistics.stdev(values) if len(values) > 1 else None,
            }
        durations = [m["contact_duration"] for m in ok if m["contact_duration"] is not None]
        summary["contact_duration_mean_s"] = statistics.fmean(durations) if durations else None
        cases.append(summary)
    payload = {"machine": machine(), "level": DEFAULT_LEVEL, "members": args.members, "cases": cases}
    path = write_json("slow_impacts.json", payload)
    plot(payload, path.with_suffix(".png"))


def plot(payload, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, name in zip(axes, COEFFICIENTS):
        for radius in RADII:
            for angle, style in zip(ANGLES, ("-o", "--s")):
                if name == "Rt" and angle == 90.0:
                    continue  # undefined at normal incidence
                rows = [
                    c
                    for c in payload["cases"]
                    if c["radius"] == radius and c["angle"] == angle and c[name]["mean"] is not None
                ]
                ax.errorbar(
                    [c["velocity"] for c in rows],
                    [c[name]["mean"] for c in rows],
                    yerr=[c[name]["std"] or 0.0 for c in rows],
                    fmt=style,
                    capsize=3,
                    label=f"R = {radius} m, {angle:g}°",
                )
        ax.axvline(5.0, color="grey", linestyle=":", label="campaign domain's lower bound")
        ax.set_xlabel("incident speed [m/s]")
        ax.set_ylabel(f"{name}: mean ± std over {payload['members']} grid landings")
        ax.set_xscale("log")
    axes[0].legend(fontsize=8)
    figure.suptitle(f"Slow impacts at the {payload['level']} level, no spin")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
