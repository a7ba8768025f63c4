"""One physical rebound per query: energy violations and RTE mismatch on a dense grid, and what the
consistent construction costs on the held-out runs.

Three ways to turn the shipped model's GPs into an outgoing state (``rockbounce.surrogate.consistency``):

* ``independent``: each output's own GP (``predict(consistent=False)``);
* ``components, capped``: the components' GPs, RTE computed from them, all scaled down only where
  their energy exceeds the incoming one (what ``rebound`` did before);
* ``RTE as magnitude``: the components' direction, the RTE GP's median as the energy of every state;
* ``consistent`` (shipped, ``predict``'s default): the components' GPs, scaled together only where
  their energy leaves the RTE GP's 95 % interval; RTE is the state's energy.

On a grid of ``--grid``^4 impacts over the domain: the fraction where the outgoing energy of Rn,
vt_out and omega_out exceeds the incoming one, and where it differs from the returned RTE by more
than 0.01.  On the pooled held-out campaigns: RMSE and the coverage of the 95 % intervals of Rn,
vt_out/|v_in|, omega_out and RTE.

Run: ``.venv/bin/python benchmarks/consistency.py [--grid 20]``
Writes ``benchmarks/results/consistency.json``.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import DATA, machine, write_json

import rockbounce
from rockbounce.shipped import SHIPPED_HOLDOUTS
from rockbounce.space import DOMAIN, INPUT_NAMES
from rockbounce.surrogate.consistency import component_energy, incoming_energy
from rockbounce.surrogate.training import read_campaigns

OUTPUTS = ("Rn", "vt_out_ratio", "omega_out", "RTE")
METHODS = ("independent", "components, capped", "RTE as magnitude", "consistent")
VIOLATION = 1e-12  # relative: rounding of a state scaled to exactly the incoming energy


def states(X: np.ndarray, interval: float | None = None) -> dict[str, dict[str, np.ndarray]]:
    """Each method's outputs (and ``<name>_lo``/``_hi`` with ``interval``) at inputs ``X``."""
    columns = [X[:, k] for k in range(len(INPUT_NAMES))]
    independent = rockbounce.predict(*columns, outputs=OUTPUTS, consistent=False, interval=interval)
    consistent = rockbounce.predict(*columns, outputs=OUTPUTS, interval=interval)
    result = {"independent": dict(independent), "consistent": dict(consistent)}
    energy = component_energy(X, independent["Rn"], independent["vt_out_ratio"], independent["omega_out"])
    ratio = energy / incoming_energy(X)
    factor = np.sqrt(np.minimum(1.0, 1.0 / ratio))
    suffixes = ("", "_lo", "_hi") if interval is not None else ("",)
    capped = {
        base + suffix: independent[base + suffix] * factor
        for base in ("Rn", "vt_out_ratio", "omega_out")
        for suffix in suffixes
    }
    capped["RTE"] = np.minimum(ratio, 1.0)
    if interval is not None:
        capped["RTE_lo"], capped["RTE_hi"] = independent["RTE_lo"], independent["RTE_hi"]  # no own interval
    result["components, capped"] = capped
    magnitude = np.sqrt(independent["RTE"] / ratio)
    result["RTE as magnitude"] = {
        **{
            base + suffix: independent[base + suffix] * magnitude
            for base in ("Rn", "vt_out_ratio", "omega_out")
            for suffix in suffixes
        },
        **{key: independent[key] for key in ("RTE", "RTE_lo", "RTE_hi") if key in independent},
    }
    return result


def grid_check(size: int) -> dict:
    axes = []
    for name in INPUT_NAMES:
        low, high = DOMAIN[name].low, DOMAIN[name].high
        axes.append(np.geomspace(low, high, size) if name in ("radius", "velocity") else np.linspace(low, high, size))
    X = np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")], axis=1)
    report = {}
    for method, out in states(X).items():
        energy = component_energy(X, out["Rn"], out["vt_out_ratio"], out["omega_out"]) / incoming_energy(X)
        mismatch = np.abs(energy - out["RTE"])
        report[method] = {
            "impacts": int(len(X)),
            "energy_gain_fraction": float(np.mean(energy > 1.0 + VIOLATION)),
            "largest_energy_ratio": float(energy.max()),
            "rte_mismatch_over_0.01_fraction": float(np.mean(mismatch > 0.01)),
            "largest_rte_mismatch": float(mismatch.max()),
        }
    return report


def holdout_scores() -> dict:
    x, y, _ = read_campaigns([DATA.parent / path for path in SHIPPED_HOLDOUTS])
    report = {}
    for method, out in states(x, interval=0.95).items():
        report[method] = {}
        for name in OUTPUTS:
            keep = np.isfinite(y[name])
            error = out[name][keep] - y[name][keep]
            inside = (out[f"{name}_lo"][keep] <= y[name][keep]) & (y[name][keep] <= out[f"{name}_hi"][keep])
            report[method][name] = {"rmse": float(np.sqrt(np.mean(error**2))), "coverage95": float(np.mean(inside))}
    return {"n_holdout": int(len(x)), "scores": report}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--grid", type=int, default=20)
    args = parser.parse_args()
    payload = {"machine": machine(), "grid": grid_check(args.grid), "holdout": holdout_scores()}
    for method in METHODS:
        print(method, payload["grid"][method], payload["holdout"]["scores"][method])
    write_json("consistency.json", payload)


if __name__ == "__main__":
    main()
