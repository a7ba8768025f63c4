"""Does the default time step move the answer, or only the single run? Ensembles at seven dt factors.

``stability_map.py`` shows Rn of single runs changing with the dt factor K (e.g. 0.205,
0.190, 0.166 at K = 0.25, 0.5, 1 for R = 1 m at 25 m/s, normal), but one run is one
draw: the same impact with its angle shifted by 1e-6 degrees gives another Rn
(``simulator_scatter.py``). Here each case is run ``--repeats`` times (angle - k x 1e-6
degrees) at K = 0.125 ... 8 so that a change of the mean with K can be told from the
scatter: the difference of means to the finest K with its standard error. The runner's
refusal of a dt at which the contact point travels more than ``max_travel_per_step``
element radii a step is switched off (it never fires at K <= 1 on these cases), so
that the factors above 1 show how far the mean answer holds, i.e. the margin of the
default dt. The cases: the three of the stability map and the panel case with the
largest contact travel at the default dt (a 2 m block at 18 m/s spinning at 30 rad/s).

Run: ``.venv/bin/python benchmarks/dt_ensembles.py [--repeats 4]``
Writes ``benchmarks/results/dt_ensembles.json`` and ``dt_ensembles.png``.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import COEFFICIENT_TARGET, RESULTS, machine, write_json

from rockbounce.runner import DEFAULT_LEVEL, level_settings
from rockbounce.runner.pool import run_impacts

CASES = [(0.3, 20.0, 30.0, 20.0), (1.0, 25.0, 90.0, 0.0), (2.0, 5.0, 70.0, -30.0), (2.0, 18.0, 20.0, 30.0)]
FACTORS = [0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0]
GUARD_OFF = {"max_travel_per_step": None}
OUTPUTS = ("Rn", "vt_out_ratio", "RTE")
SHIFT = 1e-6  # degrees


def plot(payload, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"Rn": "tab:blue", "vt_out_ratio": "tab:green", "RTE": "tab:red"}
    fig, axes = plt.subplots(1, len(payload["cases"]), figsize=(4 * len(payload["cases"]), 4.4), sharey=True)
    for ax, case in zip(np.atleast_1d(axes), payload["cases"]):
        rows = [row for row in case["factors"] if row["n_ok"]]
        for shift, (name, marker) in zip((0.94, 1.0, 1.06), zip(OUTPUTS, "osd")):
            shown = [row for row in rows if row["its_standard_error"][name] is not None]
            ax.errorbar(
                [row["dt_factor"] * shift for row in shown],
                [row["mean_minus_finest"][name] for row in shown],
                yerr=[row["its_standard_error"][name] for row in shown],
                marker=marker,
                capsize=3,
                color=colours[name],
                label=f"{name}",
            )
        for row in case["factors"]:
            if row["n_ok"] < len(row["statuses"]):
                ax.annotate(
                    f"{len(row['statuses']) - row['n_ok']} of {len(row['statuses'])}\nnot ok",
                    (row["dt_factor"], 0.0),
                    textcoords="offset points",
                    xytext=(0, 30),
                    ha="center",
                    fontsize=7,
                    color="tab:orange",
                )
        ax.axhspan(-COEFFICIENT_TARGET, COEFFICIENT_TARGET, color="grey", alpha=0.15)
        ax.axhline(0.0, color="grey", linewidth=0.8)
        ax.axvline(1.0, color="grey", linestyle=":")
        ax.set_xscale("log")
        ax.set_xticks(FACTORS, [f"{k:g}" for k in FACTORS])
        ax.minorticks_off()
        ax.set_xlabel("dt factor K (1 = default)")
        ax.set_title("R={0} m, v={1} m/s, {2}°, ω={3} rad/s".format(*case["impact"]), fontsize=9)
    first = np.atleast_1d(axes)[0]
    first.set_ylabel(f"ensemble mean at K minus at K = {FACTORS[0]:g}, ± s.e. [-]")
    first.legend(fontsize=7, title=f"grey: ±{COEFFICIENT_TARGET:g}", title_fontsize=7)
    fig.suptitle(
        f"Does dt move the mean answer? {payload['repeats']} impacts per K (angle − k·{SHIFT:g}°), "
        "contact-travel refusal off",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    points = [
        {"radius": r, "velocity": v, "angle": a - k * SHIFT, "omega": w}
        for r, v, a, w in CASES
        for k in range(args.repeats)
    ]
    results = {}
    for factor in FACTORS:
        options = {"fidelity": DEFAULT_LEVEL, "fidelity_overrides": GUARD_OFF, "timeout": 3600, "dt_factor": factor}
        for index, result in run_impacts(enumerate(points), options, workers=args.workers):
            results[factor, index] = result
            print(factor, points[index], result.status, round(result.outputs.get("Rn", np.nan), 4), flush=True)
    cases = []
    for c, impact in enumerate(CASES):
        rows = []
        for factor in FACTORS:
            runs = [results[factor, c * args.repeats + k] for k in range(args.repeats)]
            ok = [r for r in runs if r.status == "ok"]
            values = {name: [r.outputs[name] for r in ok] for name in OUTPUTS}
            rows.append(
                {
                    "dt_factor": factor,
                    "statuses": [r.status for r in runs],
                    "n_ok": len(ok),
                    "dt": ok[0].outputs.get("dt") if ok else None,
                    "wall_time_median": float(np.median([r.outputs["wall_time"] for r in ok])) if ok else None,
                    "values": values,
                    "mean": {k: float(np.mean(v)) if v else None for k, v in values.items()},
                    "sem": {
                        k: float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None for k, v in values.items()
                    },
                }
            )
        finest = rows[0]
        for row in rows:
            row["mean_minus_finest"] = {
                name: (row["mean"][name] - finest["mean"][name]) if row["n_ok"] and finest["n_ok"] else None
                for name in OUTPUTS
            }
            row["its_standard_error"] = {
                name: float(np.hypot(row["sem"][name], finest["sem"][name]))
                if row["sem"][name] is not None and finest["sem"][name] is not None
                else None
                for name in OUTPUTS
            }
        cases.append({"impact": list(impact), "factors": rows})
        print(impact, [(r["dt_factor"], r["mean_minus_finest"]) for r in rows], flush=True)
    payload = {
        "level": DEFAULT_LEVEL,
        "settings": level_settings(DEFAULT_LEVEL, **GUARD_OFF),
        "angle_shift_deg": SHIFT,
        "repeats": args.repeats,
        "machine": machine(),
        "cases": cases,
    }
    write_json("dt_ensembles.json", payload)
    plot(payload, RESULTS / "dt_ensembles.png")


if __name__ == "__main__":
    main()
