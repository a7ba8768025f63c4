"""`make demo`: a small real campaign at the default fidelity, a surrogate trained on it, predictions.

Usage: ``python -m rockbounce.demo --out DIR [--n 10]``. Re-running resumes the campaign
in DIR/runs.h5 instead of starting again.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="demo-output", help="folder for the store, export and model")
    parser.add_argument("--n", type=int, default=10, help="impacts in the demo campaign")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    from rockbounce.campaign import run_campaign
    from rockbounce.dataset import export_netcdf
    from rockbounce.surrogate import fit, kfold
    from rockbounce.surrogate.training import read_campaign

    store = out / "runs.h5"
    print(f"1/4 campaign: {args.n} YADE impacts at the default fidelity -> {store}")
    summary = run_campaign(store, n=None if store.exists() else args.n, seed=args.seed)
    print(f"    {summary['counts']}  ({summary['cpu_time_s']:.0f} s of YADE)")
    export = out / "runs.nc"
    export_netcdf(store, export, overwrite=True)
    print(f"2/4 NetCDF export -> {export}")

    x, y, provenance = read_campaign(store)
    print(f"3/4 training a GP on {len(x)} ok runs")
    model = fit(x, y, provenance=provenance)
    model.save(out / "model.nc")
    scores = kfold(x, y, k=min(5, len(x)))
    for name in ("Rn", "vt_out_ratio", "RTE"):
        if name in scores:
            print(f"    {name:>12}: k-fold RMSE {scores[name]['rmse']:.3f}  Q2 {scores[name]['q2']:.2f}")

    print(
        "4/4 predictions of the demo model (Rt is undefined at normal incidence; "
        "`rockbounce predict` uses the shipped model)"
    )
    import rockbounce

    queries = np.array([[0.5, 10.0, 90.0, 0.0], [1.0, 12.0, 45.0, 0.0], [1.5, 20.0, 30.0, 15.0]])
    predicted = rockbounce.predict(*queries.T, model=model)
    for row, query in enumerate(queries):
        text = "  ".join(
            f"{name} {predicted[name][row]:.3f} ± {predicted[name + '_std'][row]:.3f}" for name in ("Rn", "Rt", "RTE")
        )
        print(f"    R={query[0]} m, v={query[1]} m/s, angle={query[2]}°, ω={query[3]} rad/s:  {text}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
