"""Where the time integration fails: a sweep of the dt factor K on three panel cases.

K scales the default level's time step (K = 1 is the default). The runner flags a
run ``unstable`` when the block state turns NaN, its kinetic energy grows past the
limit of the level, or it passes through the membrane; such runs give no
coefficients. The chart shows the status and the coefficients against K.

Run: ``.venv/bin/python benchmarks/stability_map.py``
Writes ``benchmarks/results/stability_map.json`` and ``stability_map.png``.
"""

from __future__ import annotations

import math

from common import RESULTS, machine, write_json

from rockbounce.runner import DEFAULT_LEVEL, level_settings, simulate

CASES = [(0.3, 20.0, 30.0, 20.0), (1.0, 25.0, 90.0, 0.0), (2.0, 5.0, 70.0, -30.0)]
FACTORS = [0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 20.0]


def plot(payload, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"ok": "tab:green", "unstable": "tab:red", "not_separated": "tab:orange",
               "no_contact": "tab:grey", "timeout": "tab:purple", "crashed": "black"}
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for index, case in enumerate(payload["cases"]):
        label = "R={0} m, v={1} m/s, {2}°, ω={3} rad/s".format(*case["impact"])
        for run in case["runs"]:
            top.scatter(run["dt_factor"], index, color=colours.get(run["status"], "black"), s=80)
        ks = [r["dt_factor"] for r in case["runs"] if r["status"] == "ok"]
        bottom.plot(ks, [r["Rn"] for r in case["runs"] if r["status"] == "ok"], "o-", label=f"Rn, {label}")
        bottom.plot(ks, [r["RTE"] for r in case["runs"] if r["status"] == "ok"], "s--", label=f"RTE, {label}")
    top.set_yticks(range(len(payload["cases"])))
    top.set_yticklabels(["R={0}, v={1}, {2}°, ω={3}".format(*c["impact"]) for c in payload["cases"]], fontsize=8)
    for status, colour in colours.items():
        top.scatter([], [], color=colour, label=status)
    top.axvline(1.0, color="grey", linestyle=":", label="default (K = 1)")
    top.legend(fontsize=7, ncol=4, loc="upper left")
    top.set_title(f"Stability map of the {payload['level']} level (dt = K x default dt)")
    bottom.set_xscale("log")
    bottom.set_xlabel("dt factor K [-] (log)")
    bottom.set_ylabel("coefficient of ok runs [-]")
    bottom.axvline(1.0, color="grey", linestyle=":")
    bottom.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main() -> None:
    cases = []
    for impact in CASES:
        runs = []
        for factor in FACTORS:
            result = simulate(*impact, fidelity=DEFAULT_LEVEL, dt_factor=factor, timeout=3600)
            run = {"dt_factor": factor, "status": result.status, "message": result.message,
                   "dt": result.outputs.get("dt"), "steps": result.outputs.get("steps"),
                   "wall_time": result.outputs.get("wall_time"),
                   **{k: result.outputs.get(k, math.nan) for k in ("Rn", "Rt", "RTE", "vt_out_ratio")}}
            runs.append(run)
            print(impact, factor, result.status, result.message, run["Rn"], flush=True)
        stable = [r["dt_factor"] for r in runs if r["status"] == "ok"]
        first_failure = min((r["dt_factor"] for r in runs if r["status"] == "unstable"), default=None)
        cases.append({"impact": list(impact), "runs": runs, "largest_stable_factor_below_first_failure":
                      max((k for k in stable if first_failure is None or k < first_failure), default=None),
                      "smallest_unstable_factor": first_failure})
    payload = {"level": DEFAULT_LEVEL, "settings": level_settings(DEFAULT_LEVEL), "machine": machine(),
               "factors": FACTORS, "cases": cases}
    write_json("stability_map.json", payload)
    plot(payload, RESULTS / "stability_map.png")


if __name__ == "__main__":
    main()
