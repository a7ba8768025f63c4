"""The shipped campaigns run again at the candidate default step: how far do the answers move?

``data/campaign_train_half_dt.h5`` and ``data/campaign_holdout_half_dt.h5`` repeat the designs
of the shipped ``lean`` campaigns (the same Latin hypercubes and grazing extension, checked
point for point) at ``lean`` with dt / 2 (``rockbounce campaign run --dt-safety 0.0625``).
Each impact is run at both steps, so the difference of the two runs of an impact is paired:
this script reports, over all ok impacts and by band of impact angle, the mean difference
(half step minus lean) of Rn, vt_out/|v_in| (the tangential coefficient the surrogate models),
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

PAIRS = (("campaign_train.h5", "campaign_train_half_dt.h5"), ("campaign_holdout.h5", "campaign_holdout_half_dt.h5"))
OUTPUTS = ("Rn", "vt_out_ratio", "RTE", "Rt")
BANDS = ((10.0, 30.0), (30.0, 50.0), (50.0, 70.0), (70.0, 90.0))
RT_MAX_ANGLE = 80.0  # degrees: above it vt_in is small and Rt a ratio of small numbers


def read(path: Path) -> xr.Dataset:
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def in_band(angle: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """low <= angle < high; the last band includes 90 degrees."""
    return (angle >= band[0]) & ((angle <= band[1]) if band[1] == BANDS[-1][1] else (angle < band[1]))


def differences(lean: xr.Dataset, half: xr.Dataset, rows: np.ndarray) -> dict:
    """Mean, standard error and RMS of half - lean over ``rows``, per output."""
    result = {"n": int(rows.sum())}
    for name in OUTPUTS:
        keep = rows & (lean["angle"].values < RT_MAX_ANGLE) if name == "Rt" else rows
        delta = half[name].values[keep] - lean[name].values[keep]
        delta = delta[np.isfinite(delta)]
        result[name] = {"n": int(delta.size), "mean": float(np.mean(delta)),
                        "standard_error": float(np.std(delta, ddof=1) / np.sqrt(delta.size)),
                        "rms": float(np.sqrt(np.mean(delta**2)))}
    return result


def main() -> None:
    campaigns = {}
    for lean_name, half_name in PAIRS:
        lean, half = read(DATA / lean_name), read(DATA / half_name)
        if not all(np.array_equal(lean[name].values, half[name].values) for name in INPUT_NAMES):
            raise SystemExit(f"{half_name} does not repeat the design of {lean_name}")
        ok = (lean["status"].values.astype(str) == "ok") & (half["status"].values.astype(str) == "ok")
        angle = lean["angle"].values
        campaigns[half_name] = {
            "runs": int(len(ok)), "both_ok": int(ok.sum()),
            "mean_wall_time_s": {"lean": float(np.mean(lean["wall_time"].values[ok])),
                                 "half_step": float(np.mean(half["wall_time"].values[ok]))},
            "all": differences(lean, half, ok),
            "by_angle": [{"range": list(band), **differences(lean, half, ok & in_band(angle, band))}
                         for band in BANDS],
        }
        summary = campaigns[half_name]["all"]
        print(half_name, {name: f"{summary[name]['mean']:+.4f} ± {summary[name]['standard_error']:.4f} "
                                f"(rms {summary[name]['rms']:.3f})" for name in OUTPUTS}, flush=True)
    write_json("campaign_step.json", {"machine": machine(), "campaigns": campaigns})


if __name__ == "__main__":
    main()
