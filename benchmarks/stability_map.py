"""Where the time integration fails: a sweep of the dt factor K on three panel cases.

K scales the default level's time step (K = 1 is the default). Two sweeps per case:

* ``guarded``: the level as it runs in a campaign. Before the first step the runner
  refuses, as ``unstable``, a dt at which the block's contact point moves more than
  ``max_travel_per_step`` element radii a step (contacts would be missed and the answer
  drift although the run completes).
* ``unguarded``: the same with that refusal switched off, to find where the integration
  itself breaks down: the runner flags a run ``unstable`` when the block state turns NaN,
  its kinetic energy grows past the level's limit, or it passes through the membrane.

Runs that fail give no coefficients. The chart shows the status of both sweeps and the
coefficients of the ok runs against K, with the contact travel per step of each run.

Run: ``.venv/bin/python benchmarks/stability_map.py``
Writes ``benchmarks/results/stability_map.json`` and ``stability_map.png``.
"""

from __future__ import annotations

import math

from common import RESULTS, machine, write_json

from rockbounce.report import STATUS_COLOURS
from rockbounce.runner import DEFAULT_LEVEL, level_settings, simulate

CASES = [(0.3, 20.0, 30.0, 20.0), (1.0, 25.0, 90.0, 0.0), (2.0, 5.0, 70.0, -30.0)]
FACTORS = [0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 20.0]
UNGUARDED_FACTORS = FACTORS + [30.0, 40.0]
SWEEPS = {"guarded": ({}, FACTORS), "unguarded": ({"max_travel_per_step": None}, UNGUARDED_FACTORS)}
COEFFICIENTS = ("Rn", "Rt", "RTE", "vt_out_ratio")
TOP = 1.1  # upper limit of the coefficient axis


def travel_per_step(impact, dt) -> float:
    """Element radii the block's contact point moves in one step of ``dt`` [s] at impact speed."""
    radius, velocity, _, omega = impact
    element_radius = radius / level_settings(DEFAULT_LEVEL)["element_radius_ratio"]
    return (velocity + abs(omega) * radius) * dt / element_radius


def first_failure(runs) -> tuple[float | None, float | None]:
    """(largest ok K below the first failing one, smallest failing K); None where there is none."""
    failing = min((r["dt_factor"] for r in runs if r["status"] != "ok"), default=None)
    stable = max(
        (r["dt_factor"] for r in runs if r["status"] == "ok" and (failing is None or r["dt_factor"] < failing)),
        default=None,
    )
    return stable, failing


def plot(payload, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(12, 8.5), sharex=True)
    labels = []
    for case in payload["cases"]:
        for sweep, marker in (("guarded", "o"), ("unguarded", "D")):
            for run in case[f"{sweep}_runs"]:
                top.scatter(run["dt_factor"], len(labels), color=STATUS_COLOURS[run["status"]], marker=marker, s=70)
            labels.append("R={0}, v={1}, {2}°, ω={3}: {4}".format(*case["impact"], sweep))
        label = "R={0} m, v={1} m/s, {2}°, ω={3} rad/s".format(*case["impact"])
        ok = [r for r in case["unguarded_runs"] if r["status"] == "ok"]
        for name, style in (("Rn", "o-"), ("RTE", "s--")):
            (line,) = bottom.plot(
                [r["dt_factor"] for r in ok], [min(r[name], TOP) for r in ok], style, label=f"{name}, {label}"
            )
            for r in ok:
                if r[name] > TOP:  # off the chart: an undetected failure
                    bottom.annotate(
                        f"{name} = {r[name]:.2f}\n(not detected)",
                        (r["dt_factor"], TOP),
                        textcoords="offset points",
                        xytext=(-70, -30),
                        fontsize=7,
                        color=line.get_color(),
                        arrowprops={"arrowstyle": "->", "color": line.get_color()},
                    )
    top.set_yticks(range(len(labels)))
    top.set_yticklabels(labels, fontsize=7)
    for status, colour in STATUS_COLOURS.items():
        if status != "pending":  # every run here has run
            top.scatter([], [], color=colour, label=status)
    top.axvline(1.0, color="grey", linestyle=":", label="default (K = 1)")
    top.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    top.set_title(
        "status (circles: guarded, a contact travel over "
        f"{payload['settings']['max_travel_per_step']} element radii a step refused; diamonds: unguarded)",
        fontsize=9,
    )
    bottom.set_xscale("log")
    bottom.set_ylim(0.0, TOP)
    bottom.set_xlabel("dt factor K [-] (log)")
    bottom.set_ylabel("coefficient of the ok unguarded runs [-]")
    bottom.axvline(1.0, color="grey", linestyle=":")
    bottom.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle(f"Stability map of the {payload['level']} level: dt = K x default dt")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main() -> None:
    cases = []
    for impact in CASES:
        case = {"impact": list(impact)}
        for sweep, (overrides, factors) in SWEEPS.items():
            runs = []
            for factor in factors:
                result = simulate(
                    *impact, fidelity=DEFAULT_LEVEL, fidelity_overrides=overrides, dt_factor=factor, timeout=3600
                )
                dt = result.outputs.get("dt", math.nan)
                run = {
                    "dt_factor": factor,
                    "status": result.status,
                    "message": result.message,
                    "dt": dt,
                    "travel_per_step": travel_per_step(impact, dt),
                    "steps": result.outputs.get("steps"),
                    "wall_time": result.outputs.get("wall_time"),
                    **{k: result.outputs.get(k, math.nan) for k in COEFFICIENTS},
                }
                runs.append(run)
                print(impact, sweep, factor, result.status, result.message, run["Rn"], flush=True)
            stable, failing = first_failure(runs)
            case[f"{sweep}_runs"] = runs
            case[f"{sweep}_largest_ok_factor_below_first_failure"] = stable
            case[f"{sweep}_smallest_failing_factor"] = failing
        default = next(r for r in case["guarded_runs"] if r["dt_factor"] == 1.0)
        case["default_travel_per_step"] = default["travel_per_step"]
        case["guard_margin"] = level_settings(DEFAULT_LEVEL)["max_travel_per_step"] / default["travel_per_step"]
        cases.append(case)
    payload = {
        "level": DEFAULT_LEVEL,
        "settings": level_settings(DEFAULT_LEVEL),
        "machine": machine(),
        "factors": FACTORS,
        "unguarded_factors": UNGUARDED_FACTORS,
        "cases": cases,
    }
    write_json("stability_map.json", payload)
    plot(payload, RESULTS / "stability_map.png")


if __name__ == "__main__":
    main()
