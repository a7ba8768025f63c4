"""The shipped campaigns at lean's two steps: how far do the answers move when dt halves?

``data/campaign_train.h5`` and ``data/campaign_holdout.h5`` (lean, dt_safety 1/16) repeat the
designs of ``data/campaign_train_dt_x2.h5`` and ``data/campaign_holdout_dt_x2.h5`` (lean's first
step, 1/8: the same Latin hypercubes and grazing extension, checked point for point).
Each impact is run at both steps, so the difference of the two runs of an impact is paired:
this script reports, over all ok impacts and by band of impact angle, the mean difference
(dt_safety 1/16 minus 1/8) of Rn, vt_out/|v_in| (the tangential coefficient the surrogate models),
RTE and Rt (where the angle is below 80 degrees), its standard error, and the RMS difference
(which includes the runs' own scatter: a single run is one draw of a chaotic outcome), and the
mean wall time of a run in each campaign (as recorded; the two ran at different times).

Run: ``.venv/bin/python benchmarks/campaign_step.py``; writes ``benchmarks/results/campaign_step.json``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from common import DATA, machine, write_json

from rockbounce.space import INPUT_NAMES

PAIRS = (("campaign_train_dt_x2.h5", "campaign_train.h5"), ("campaign_holdout_dt_x2.h5", "campaign_holdout.h5"))
OUTPUTS = ("Rn", "vt_out_ratio", "RTE", "Rt")
BANDS = ((10.0, 30.0), (30.0, 50.0), (50.0, 70.0), (70.0, 90.0))
RT_MAX_ANGLE = 80.0  # degrees: above it vt_in is small and Rt a ratio of small numbers


def read(path: Path) -> xr.Dataset:
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def in_band(angle: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """low <= angle < high; the last band includes 90 degrees."""
    return (angle >= band[0]) & ((angle <= band[1]) if band[1] == BANDS[-1][1] else (angle < band[1]))


def differences(coarse: xr.Dataset, fine: xr.Dataset, rows: np.ndarray) -> dict:
    """Mean, standard error and RMS of fine - coarse (dt_safety 1/16 minus 1/8) over ``rows``, per output."""
    result = {"n": int(rows.sum())}
    for name in OUTPUTS:
        keep = rows & (coarse["angle"].values < RT_MAX_ANGLE) if name == "Rt" else rows
        delta = fine[name].values[keep] - coarse[name].values[keep]
        delta = delta[np.isfinite(delta)]
        result[name] = {
            "n": int(delta.size),
            "mean": float(np.mean(delta)),
            "standard_error": float(np.std(delta, ddof=1) / np.sqrt(delta.size)),
            "rms": float(np.sqrt(np.mean(delta**2))),
        }
    return result


def main() -> None:
    campaigns = {}
    for coarse_name, fine_name in PAIRS:
        coarse, fine = read(DATA / coarse_name), read(DATA / fine_name)
        fine = fine.isel(run=slice(0, coarse.sizes["run"]))  # runs added to the campaign since have no pair
        if not all(np.array_equal(coarse[name].values, fine[name].values) for name in INPUT_NAMES):
            raise SystemExit(f"{fine_name} does not repeat the design of {coarse_name}")
        ok = (coarse["status"].values.astype(str) == "ok") & (fine["status"].values.astype(str) == "ok")
        angle = coarse["angle"].values
        campaigns[fine_name] = {
            "runs": int(len(ok)),
            "both_ok": int(ok.sum()),
            "mean_wall_time_s": {
                "dt_safety_1/8": float(np.mean(coarse["wall_time"].values[ok])),
                "dt_safety_1/16": float(np.mean(fine["wall_time"].values[ok])),
            },
            "all": differences(coarse, fine, ok),
            "by_angle": [
                {"range": list(band), **differences(coarse, fine, ok & in_band(angle, band))} for band in BANDS
            ],
        }
        summary = campaigns[fine_name]["all"]
        print(
            fine_name,
            {
                name: f"{summary[name]['mean']:+.4f} ± {summary[name]['standard_error']:.4f} "
                f"(rms {summary[name]['rms']:.3f})"
                for name in OUTPUTS
            },
            flush=True,
        )
    write_json("campaign_step.json", {"machine": machine(), "campaigns": campaigns})


if __name__ == "__main__":
    main()
