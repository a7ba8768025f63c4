"""One physical rebound per query: energy violations and RTE mismatch on a dense grid, and what the
consistent construction costs on the held-out runs.

Three ways to turn the shipped model's GPs into an outgoing state (``rockbounce.surrogate.consistency``):

* ``independent``: each output's own GP (``predict(consistent=False)``);
* ``components, capped``: the components' GPs, RTE computed from them, all scaled down only where
  their energy exceeds the incoming one (what ``rebound`` did before);
* ``RTE as magnitude``: the components' direction, the RTE GP's median as the energy of every state;
* ``consistent`` (shipped, ``predict``'s default): the components' GPs, scaled together only where
  their energy leaves the RTE GP's 95 % interval; RTE is the state's energy.

On a grid of ``--grid``^4 impacts over the model's domain (radius, speed, angle and spin; for a
model of the embankment domain the spin relative to rolling, each impact with its embankment
properties drawn uniformly in their ranges, seeded): the fraction where the outgoing energy of Rn,
vt_out and omega_out exceeds the incoming one, and where it differs from the returned RTE by more
than 0.01.  On held-out campaigns (the shipped ones pooled, or ``--holdout``): RMSE and the coverage
of the 95 % intervals of Rn, vt_out/|v_in|, omega_out and RTE.

Run: ``.venv/bin/python benchmarks/consistency.py [--grid 20] [--model embankment --holdout H.nc
--output NAME.json]``.  Writes ``benchmarks/results/consistency.json`` (or ``--output``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import DATA, machine, write_json

import rockbounce
from rockbounce.api.query import resolve_model
from rockbounce.shipped import SHIPPED_HOLDOUTS
from rockbounce.space import EMBANKMENT, INPUT_NAMES, domain_of
from rockbounce.surrogate.consistency import component_energy, incoming_energy
from rockbounce.surrogate.training import read_campaigns

OUTPUTS = ("Rn", "vt_out_ratio", "omega_out", "RTE")
METHODS = ("independent", "components, capped", "RTE as magnitude", "consistent")
VIOLATION = 1e-12  # relative: rounding of a state scaled to exactly the incoming energy


def states(
    model, X: np.ndarray, properties: dict[str, np.ndarray], interval: float | None = None
) -> dict[str, dict[str, np.ndarray]]:
    """Each method's outputs (and ``<name>_lo``/``_hi`` with ``interval``) at the impacts ``X`` (n, 4:
    radius, speed, angle, omega in rad/s) on an embankment of ``properties`` ({name: (n,)}; empty: the
    thesis' calibration)."""
    columns = [X[:, k] for k in range(len(INPUT_NAMES))]
    asked = {"model": model, "outputs": OUTPUTS, "interval": interval, **properties}
    independent = rockbounce.predict(*columns, consistent=False, **asked)
    consistent = rockbounce.predict(*columns, **asked)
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


def model_impacts(model, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The impacts (n, 4: radius, speed, angle, omega in rad/s) of ``model``'s own inputs ``x`` (n, d),
    its spin in rad/s from ``Surrogate.incident_spin``, and the embankment properties among them."""
    names = model.input_names
    X = np.stack(
        [x[:, names.index(name)] for name in ("radius", "velocity", "angle")] + [model.incident_spin(x)], axis=1
    )
    return X, {name: x[:, k] for k, name in enumerate(names) if name in EMBANKMENT}


def grid_check(model, size: int) -> dict:
    """The energy checks on ``size``^4 impacts of ``model``'s domain (see the module)."""
    domain = domain_of(model.input_names)
    impact_names = [name for name in model.input_names if name not in EMBANKMENT]
    axes = []
    for name in impact_names:
        low, high = domain[name].low, domain[name].high
        axes.append(np.geomspace(low, high, size) if name in ("radius", "velocity") else np.linspace(low, high, size))
    columns = dict(zip(impact_names, (a.ravel() for a in np.meshgrid(*axes, indexing="ij"))))
    count = len(next(iter(columns.values())))
    rng = np.random.default_rng(0)
    for name in model.input_names:
        if name in EMBANKMENT:
            columns[name] = rng.uniform(domain[name].low, domain[name].high, count)
    X, properties = model_impacts(model, np.stack([columns[name] for name in model.input_names], axis=1))
    report = {}
    for method, out in states(model, X, properties).items():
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


def holdout_impacts(model, paths: list[Path]) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``model_impacts`` of the ok runs of the held-out campaigns ``paths``, pooled, and their outputs;
    SystemExit where the campaigns vary other inputs than the model's."""
    x, y, provenances = read_campaigns(paths)  # of one domain (read_campaigns refuses a mix)
    if tuple(provenances[0]["input_names"]) != model.input_names:
        raise SystemExit(
            f"--holdout: its inputs {provenances[0]['input_names']} are not the model's {model.input_names}"
        )
    return *model_impacts(model, x), y


def holdout_scores(model, paths: list[Path]) -> dict:
    """Each method's RMSE and 95 % coverage on the held-out campaigns ``paths``, pooled."""
    X, properties, y = holdout_impacts(model, paths)
    report = {}
    for method, out in states(model, X, properties, interval=0.95).items():
        report[method] = {}
        for name in OUTPUTS:
            keep = np.isfinite(y[name])
            error = out[name][keep] - y[name][keep]
            inside = (out[f"{name}_lo"][keep] <= y[name][keep]) & (y[name][keep] <= out[f"{name}_hi"][keep])
            report[method][name] = {"rmse": float(np.sqrt(np.mean(error**2))), "coverage95": float(np.mean(inside))}
    return {"n_holdout": int(len(X)), "campaigns": [path.name for path in paths], "scores": report}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--grid", type=int, default=20)
    parser.add_argument("--model", help="a model file or a shipped model's name (default: the default model)")
    parser.add_argument(
        "--holdout", type=Path, nargs="+", help="held-out campaigns (default: the shipped ones, of the thesis domain)"
    )
    parser.add_argument("--output", default="consistency.json", help="results file under benchmarks/results")
    args = parser.parse_args()
    model = resolve_model(args.model)
    holdouts = args.holdout or [DATA.parent / path for path in SHIPPED_HOLDOUTS]
    payload = {
        "machine": machine(),
        "model": args.model or "default",
        "model_provenance": model.provenance,
        "grid": grid_check(model, args.grid),
        "holdout": holdout_scores(model, holdouts),
    }
    for method in METHODS:
        print(method, payload["grid"][method], payload["holdout"]["scores"][method])
    write_json(args.output, payload)


if __name__ == "__main__":
    main()
