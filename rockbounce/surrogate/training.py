"""Training data from a campaign file (a store or its NetCDF export): ``status == ok`` runs only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from ..space import INPUT_NAMES
from .transforms import OUTPUT_TRANSFORMS


def read_campaign(path) -> tuple[np.ndarray, dict[str, np.ndarray], dict]:
    """(X (n, 4) in INPUT_NAMES order, outputs name -> (n,), provenance) of the ok runs of ``path``.

    Runs with any other status (pending, unstable, not_separated, ...) never train
    a model; the provenance counts them.
    """
    path = Path(path)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        status = ds["status"].values.astype(str)
        ok = status == "ok"
        x = np.column_stack([ds[name].values.astype(float)[ok] for name in INPUT_NAMES])
        y = {name: ds[name].values.astype(float)[ok] for name in OUTPUT_TRANSFORMS if name in ds}
        versions = sorted(set(ds["yade_version"].values.astype(str)[ok])) if "yade_version" in ds else []
        fidelities = sorted(set(ds["fidelity"].values.astype(str)[ok])) if "fidelity" in ds else []
        provenance = {
            "campaign": path.name,
            "runs_total": int(status.size),
            "runs_ok": int(ok.sum()),
            "runs_excluded_by_status": {s: int((status == s).sum()) for s in sorted(set(status)) if s != "ok"},
            "mean_wall_time_ok_s": float(np.mean(ds["wall_time"].values[ok])) if ok.any() else float("nan"),
            "cpu_time_ok_s": float(np.sum(ds["wall_time"].values[ok])),
            "yade_versions": versions,
            "fidelity": fidelities[0] if len(fidelities) == 1 else fidelities,
            "campaign_attrs": {k: str(v) for k, v in ds.attrs.items()},
        }
    return x, y, provenance


def read_campaigns(paths) -> tuple[np.ndarray, dict[str, np.ndarray], list[dict]]:
    """The ok runs of several campaign files pooled, in the order given: (X, outputs, provenances).

    An output a campaign lacks is NaN for its runs (the scores skip NaN).
    """
    parts = [read_campaign(path) for path in paths]
    if not parts:
        raise ValueError("read_campaigns needs at least one campaign file")
    names = sorted({name for _, y, _ in parts for name in y})
    x = np.concatenate([part[0] for part in parts])
    y = {name: np.concatenate([part[1].get(name, np.full(len(part[0]), np.nan)) for part in parts]) for name in names}
    return x, y, [part[2] for part in parts]
