"""The simulator's own scatter at grazing impacts of the embankment domain, where Rn is hardest to learn.

On the training campaign's own split the Rn GP's largest errors are grazing impacts whose run
gave Rn near 0 where its neighbours gave 0.2-0.4. Is that the inputs' doing, or where the block
landed in a membrane cell? The first ``--impacts`` impacts of the training campaign (in run
order) at angles up to ``--max-angle`` whose run is ok are run again ``--shifts`` times with the
membrane grid shifted within a cell (``common.grid_shifts``, one resumable store per shift:
``data/<campaign>_<label>_grid_<k>.h5``, with the campaign's recorded settings; they are
replicates of training impacts, never held-out runs). Per impact the std over its runs (the
campaign's, unshifted, and the shifted ones) of Rn, vt_out / |v_in| and RTE; pooled
(sqrt of the mean variance): the RMSE no predictor of single runs can beat there.

``--label domain --max-angle 90`` measures the same over the whole domain (the first impacts at
any angle), for the floor of a held-out RMSE there.

Run: ``.venv/bin/python benchmarks/grazing_scatter.py [--campaign data/embankment_train_2.h5]
[--max-angle 20] [--impacts 12] [--shifts 3] [--workers 1] [--label grazing]``; writes
``benchmarks/results/<label>_scatter.json`` and ``<label>_scatter.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import DATA, RESULTS, create_grid_shifted_store, grid_shifts, machine, write_json

from rockbounce.campaign import run_campaign
from rockbounce.dataset import Store

OUTPUTS = ("Rn", "vt_out_ratio", "RTE")


def chosen_runs(store: Store, max_angle: float, impacts: int) -> np.ndarray:
    """The first ``impacts`` runs (in run order) of ``store`` at angles <= ``max_angle`` whose run is ok."""
    data = store.dataset()
    ok = data["status"].values.astype(str) == "ok"
    grazing = np.flatnonzero(ok & (data["angle"].values <= max_angle))
    if len(grazing) < impacts:
        raise SystemExit(f"only {len(grazing)} ok runs at angles <= {max_angle} deg in {store.path}")
    return grazing[:impacts]


def shifted_stores(
    campaign: Path, label: str, design: np.ndarray, settings: dict, parameters, shifts: int
) -> list[Path]:
    """Create (or find) one store per grid shift of the chosen impacts, with the campaign's settings."""
    paths = []
    for k, shift in enumerate(grid_shifts(shifts), start=1):
        path = DATA / f"{campaign.stem}_{label}_grid_{k}.h5"
        if not path.exists():
            create_grid_shifted_store(path, design, settings, shift, parameters)
        paths.append(path)
    return paths


def plot(payload: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(OUTPUTS), figsize=(13, 4))
    for axis, name in zip(axes, OUTPUTS):
        for point in payload["impacts"]:
            values = [v for v in point[name] if v is not None]
            axis.plot([point["inputs"]["angle"]] * len(values), values, "o", alpha=0.6)
        axis.set_xlabel("angle [deg]")
        axis.set_title(f"{name}: pooled std {payload['pooled_std'][name]:.3f}")
    axes[0].set_ylabel("value of each run (unshifted and grid-shifted)")
    fig.suptitle(
        f"Grid landings of {len(payload['impacts'])} training impacts at angles up to "
        f"{payload['settings']['max_angle']:g} deg ({payload['campaign']})"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", type=Path, default=DATA / "embankment_train_2.h5")
    parser.add_argument("--max-angle", type=float, default=20.0, help="deg")
    parser.add_argument("--impacts", type=int, default=12)
    parser.add_argument("--shifts", type=int, default=3, help="grid-shifted runs per impact")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--label", default="grazing", help="names the stores and the results file")
    args = parser.parse_args()
    started = machine()
    store = Store.open(args.campaign)
    runs = chosen_runs(store, args.max_angle, args.impacts)
    parameters = store.parameters
    paths = shifted_stores(args.campaign, args.label, store.design[runs], store.settings, parameters, args.shifts)
    for path in paths:
        run_campaign(path, workers=args.workers, progress=False)
    original = store.dataset().isel(run=runs)
    shifted = [Store.open(path).dataset() for path in paths]
    values = {}
    for name in OUTPUTS:
        columns = [
            np.where(ds["status"].values.astype(str) == "ok", ds[name].values, np.nan) for ds in [original, *shifted]
        ]
        values[name] = np.column_stack(columns)  # (impacts, 1 + shifts)
    impacts = [
        {
            "run": int(run),
            "inputs": {name: float(original[name].values[i]) for name in parameters},
            **{name: [None if np.isnan(v) else float(v) for v in values[name][i]] for name in OUTPUTS},
        }
        for i, run in enumerate(runs)
    ]
    payload = {
        "machine": started,
        "campaign": args.campaign.name,
        "stores": [path.name for path in paths],
        "settings": {"max_angle": args.max_angle, "impacts": args.impacts, "shifts": args.shifts},
        "grid_shifts": grid_shifts(args.shifts).tolist(),
        "pooled_std": {name: float(np.sqrt(np.nanmean(np.nanvar(values[name], axis=1, ddof=1)))) for name in OUTPUTS},
        "largest_std": {name: float(np.nanmax(np.nanstd(values[name], axis=1, ddof=1))) for name in OUTPUTS},
        "runs_ok": int(np.isfinite(values["Rn"]).sum()),
        "impacts": impacts,
    }
    print({key: payload[key] for key in ("pooled_std", "largest_std", "runs_ok")})
    write_json(f"{args.label}_scatter.json", payload)
    plot(payload, RESULTS / f"{args.label}_scatter.png")


if __name__ == "__main__":
    main()
