"""Where the block reaches the graded membrane's coarse cells, in a campaign at the `lean` level.

The `lean` level keeps the thesis' cells and PFacets only within ``fine_half_extent`` block radii
of the landing point and of the slide allowance (``rockbounce.runner.fidelity``); every run records
``coarse_contact_samples``, the contact samples where the block touched a coarser cell. This
script reads a campaign (the embankment domain's training campaign by default: not its held-out
one) and reports, per quarter of each impact input's range, the fraction of ok runs that touched
the coarse cells and their median count of samples there: where the fine zone is too short.

Run: ``.venv/bin/python benchmarks/coarse_contacts.py [--campaign S.h5|S.nc]``
Writes ``benchmarks/results/coarse_contacts.json``.
"""

from __future__ import annotations

import argparse

import numpy as np
import xarray as xr
from common import DATA, machine, write_json

from rockbounce.space import domain_of

IMPACT_INPUTS = ("radius", "velocity", "angle", "spin_ratio")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", default=str(DATA / "embankment_train.nc"))
    args = parser.parse_args()
    with xr.open_dataset(args.campaign, engine="h5netcdf") as ds:
        ok = ds["status"].values.astype(str) == "ok"
        samples = ds["coarse_contact_samples"].values[ok]
        inputs = {name: ds[name].values[ok] for name in IMPACT_INPUTS if name in ds}
        fidelity = sorted(set(ds["fidelity"].values[ok].astype(str)))
    domain = domain_of(
        tuple(inputs) + tuple(name for name in ("facing_friction", "facing_young", "support_tension_modulus"))
    )
    touched = samples > 0
    by_quarter = {}
    for name, values in inputs.items():
        edges = np.linspace(domain[name].low, domain[name].high, 5)
        quarter = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, 3)
        by_quarter[name] = [
            {
                "range": [float(edges[q]), float(edges[q + 1])],
                "runs": int(np.sum(quarter == q)),
                "touched_fraction": float(np.mean(touched[quarter == q])) if np.any(quarter == q) else None,
                "median_samples_when_touched": (
                    float(np.median(samples[(quarter == q) & touched])) if np.any((quarter == q) & touched) else None
                ),
            }
            for q in range(4)
        ]
    payload = {
        "machine": machine(),
        "campaign": args.campaign,
        "fidelity": fidelity,
        "ok_runs": int(ok.sum()),
        "touched_runs": int(touched.sum()),
        "touched_fraction": float(np.mean(touched)),
        "by_quarter": by_quarter,
    }
    print(f"{payload['touched_runs']} of {payload['ok_runs']} ok runs touched the coarse cells")
    for name, rows in by_quarter.items():
        print(name, [(row["range"], row["runs"], row["touched_fraction"]) for row in rows])
    write_json("coarse_contacts.json", payload)


if __name__ == "__main__":
    main()
