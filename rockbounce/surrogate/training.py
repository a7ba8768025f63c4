"""Training data from a campaign file (a store or its NetCDF export): ``status == ok`` runs only."""

from __future__ import annotations

from pathlib import Path

import json

import numpy as np
import xarray as xr

from ..space import INPUT_NAMES, NORMAL_OUTPUTS, SPIN_OUTPUTS, ParameterError
from .transforms import OUTPUT_TRANSFORMS


def read_campaign(path, normal: str = "Rn", spin: str = "omega_out") -> tuple[np.ndarray, dict[str, np.ndarray], dict]:
    """(X (n, d), outputs name -> (n,), provenance) of the ok runs of ``path``; X's columns are the
    campaign's design parameters, ``provenance["input_names"]`` (the thesis' four for a store of
    the thesis domain).  The outputs are the learnable ones (``OUTPUT_TRANSFORMS``) with one of
    ``NORMAL_OUTPUTS``, ``normal``, and one of ``SPIN_OUTPUTS``, ``spin`` (spin_out_ratio =
    omega_out R / |v_in| [1], computed from the runs' omega_out, radius and velocity).

    Runs with any other status (pending, unstable, not_separated, ...) never train
    a model; the provenance counts them.
    """
    if normal not in NORMAL_OUTPUTS:
        raise ParameterError("normal", normal, f"one of {NORMAL_OUTPUTS}")
    if spin not in SPIN_OUTPUTS:
        raise ParameterError("spin", spin, f"one of {SPIN_OUTPUTS}")
    path = Path(path)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        status = ds["status"].values.astype(str)
        ok = status == "ok"
        names = tuple(json.loads(ds.attrs["design_parameters"])) if "design_parameters" in ds.attrs else INPUT_NAMES
        x = np.column_stack([ds[name].values.astype(float)[ok] for name in names])
        learnable = [
            name
            for name in OUTPUT_TRANSFORMS
            if (name not in NORMAL_OUTPUTS or name == normal) and name not in SPIN_OUTPUTS
        ]
        y = {name: ds[name].values.astype(float)[ok] for name in learnable if name in ds}
        if "omega_out" in ds:
            omega_out = ds["omega_out"].values.astype(float)[ok]
            y[spin] = omega_out if spin == "omega_out" else spin_out_ratio(omega_out, x, names)
        versions = sorted(set(ds["yade_version"].values.astype(str)[ok])) if "yade_version" in ds else []
        fidelities = sorted(set(ds["fidelity"].values.astype(str)[ok])) if "fidelity" in ds else []
        provenance = {
            "campaign": path.name,
            "input_names": list(names),
            "runs_total": int(status.size),
            "runs_ok": int(ok.sum()),
            "runs_excluded_by_status": {str(s): int((status == s).sum()) for s in sorted(set(status)) if s != "ok"},
            "mean_wall_time_ok_s": float(np.mean(ds["wall_time"].values[ok])) if ok.any() else float("nan"),
            "cpu_time_ok_s": float(np.sum(ds["wall_time"].values[ok])),
            "yade_versions": versions,
            "fidelity": fidelities[0] if len(fidelities) == 1 else fidelities,
            "campaign_attrs": {k: str(v) for k, v in ds.attrs.items()},
        }
    return x, y, provenance


def spin_out_ratio(omega_out: np.ndarray, x: np.ndarray, input_names) -> np.ndarray:
    """omega_out R / |v_in| [1] of runs with outgoing spin ``omega_out`` [rad/s] at inputs ``x`` (n, d),
    columns ``input_names``: the rebound spin relative to rolling."""
    names = tuple(input_names)
    return omega_out * x[:, names.index("radius")] / x[:, names.index("velocity")]


def read_campaigns(
    paths, normal: str = "Rn", spin: str = "omega_out"
) -> tuple[np.ndarray, dict[str, np.ndarray], list[dict]]:
    """The ok runs of several campaign files pooled, in the order given: (X, outputs, provenances);
    ``normal`` and ``spin`` as in ``read_campaign``.

    An output a campaign lacks is NaN for its runs (the scores skip NaN).
    """
    parts = [read_campaign(path, normal, spin) for path in paths]
    if not parts:
        raise ValueError("read_campaigns needs at least one campaign file")
    names = {tuple(part[2]["input_names"]) for part in parts}
    if len(names) > 1:
        raise ValueError(f"the campaigns vary different parameters {sorted(names)}: they cannot be pooled")
    names = sorted({name for _, y, _ in parts for name in y})
    x = np.concatenate([part[0] for part in parts])
    y = {name: np.concatenate([part[1].get(name, np.full(len(part[0]), np.nan)) for part in parts]) for name in names}
    return x, y, [part[2] for part in parts]


def merged_provenance(provenances: list[dict]) -> dict:
    """One provenance for runs pooled from several campaigns: the counts summed, the versions and
    fidelities joined, ``campaign`` the names joined by " + ", and each campaign's own in ``campaigns``."""
    if len(provenances) == 1:
        return dict(provenances[0])
    excluded: dict[str, int] = {}
    for provenance in provenances:
        for status, count in provenance["runs_excluded_by_status"].items():
            excluded[status] = excluded.get(status, 0) + count
    runs_ok = sum(p["runs_ok"] for p in provenances)
    cpu_time = sum(p["cpu_time_ok_s"] for p in provenances)
    fidelities = sorted(
        {
            fidelity
            for p in provenances
            for fidelity in ([p["fidelity"]] if isinstance(p["fidelity"], str) else p["fidelity"])
        }
    )
    return {
        "campaign": " + ".join(p["campaign"] for p in provenances),
        "input_names": provenances[0]["input_names"],
        "runs_total": sum(p["runs_total"] for p in provenances),
        "runs_ok": runs_ok,
        "runs_excluded_by_status": excluded,
        "mean_wall_time_ok_s": cpu_time / runs_ok if runs_ok else float("nan"),
        "cpu_time_ok_s": cpu_time,
        "yade_versions": sorted({v for p in provenances for v in p["yade_versions"]}),
        "fidelity": fidelities[0] if len(fidelities) == 1 else fidelities,
        "campaigns": [dict(p) for p in provenances],
    }
