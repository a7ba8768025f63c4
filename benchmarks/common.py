"""Shared helpers of the benchmark scripts: machine facts and JSON output."""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import socket
import subprocess
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
DATA = Path(__file__).resolve().parent.parent / "data"  # the shipped campaigns
SCENE = Path(__file__).resolve().parent.parent / "rockbounce" / "runner" / "scene.py"
# Issue 3: the default level's Rn, Rt, RTE may differ from the converged answer by at most this.
COEFFICIENT_TARGET = 0.02
GRID_SEED = 2026


def grid_shifts(count: int, seed: int = GRID_SEED) -> np.ndarray:
    """(count, 2) membrane grid shifts (``grid_shift_t``, ``grid_shift_b``) in [0, 1): a seeded
    2-D Latin hypercube, so that repeats land all over a cell."""
    from scipy.stats import qmc

    return qmc.LatinHypercube(d=2, seed=seed).random(count)


def create_grid_shifted_store(path: Path, design: np.ndarray, settings: dict, shift, parameters) -> None:
    """A new store of the campaign impacts ``design`` (columns ``parameters``) at the campaign's
    recorded ``settings`` (its numerics even if its level changed since), with the membrane grid
    shifted by ``shift`` = (along t, across) in cells: replicates of those impacts landing elsewhere."""
    from rockbounce.campaign import campaign_settings, recorded_overrides
    from rockbounce.dataset import Store
    from rockbounce.sampler import space_from_dict

    space = space_from_dict(settings["space"])
    overrides = {**recorded_overrides(settings), "grid_shift_t": float(shift[0]), "grid_shift_b": float(shift[1])}
    Store.create(
        path,
        design,
        seed=None,
        space=space,
        parameters=parameters,
        settings=campaign_settings(
            settings["fidelity"], settings["support"], settings["pfacets"], settings["density"], space, overrides
        ),
    )


def scene_fingerprint() -> str:
    """First 12 hex digits of the SHA-256 of the YADE scene script: which scene a result
    (or a cached run) comes from."""
    return hashlib.sha256(SCENE.read_bytes()).hexdigest()[:12]


def best_of(function, repeats: int = 3, timer=None) -> float:
    """Shortest time [s] of ``repeats`` calls of ``function``: wall time, or ``timer``'s (e.g.
    ``time.process_time``: this process' CPU time, which the machine's other work counts less in)."""
    import time

    timer = timer or time.perf_counter
    times = []
    for _ in range(repeats):
        start = timer()
        function()
        times.append(timer() - start)
    return min(times)


def domain_queries(n: int, seed: int = 0) -> np.ndarray:
    """``n`` uniform random impacts (n, 4) inside the thesis' ``DOMAIN``, physical units."""
    from rockbounce.space import DOMAIN, INPUT_NAMES

    low = np.array([DOMAIN[name].low for name in INPUT_NAMES])
    high = np.array([DOMAIN[name].high for name in INPUT_NAMES])
    return low + (high - low) * np.random.default_rng(seed).random((n, len(INPUT_NAMES)))


def accepted_scenes() -> set[str]:
    """Fingerprints of scene scripts whose cached runs stand for the current one: itself, and the
    scripts ``scene_equivalence.py`` found to give bit-identical runs (it reruns cached rows of
    levels the edit must not touch and records the old fingerprint only when every one matched)."""
    current = scene_fingerprint()
    path = RESULTS / "scene_equivalence.json"
    accepted = {current}
    if path.exists():
        record = json.loads(path.read_text())
        if record.get("scene_sha256") == current and record.get("identical"):
            accepted.add(record["equivalent_to"])
    return accepted


def yardstick_seconds() -> float:
    """CPU seconds of a fixed workload (a Python loop and numpy exponentials), the better of three:
    the machine's speed when a benchmark ran, so that timings of different days compare (this
    shared machine's speed changes from day to day at the same load)."""
    values = np.linspace(-5.0, 0.0, 100_000)
    best = math.inf
    for _ in range(3):
        start = time.process_time()
        total = 0
        for i in range(1_000_000):
            total += i
        for _ in range(50):
            np.exp(values)
        best = min(best, time.process_time() - start)
    return best


def machine() -> dict:
    """Where and when a benchmark ran: every timing is only valid with this."""
    try:
        yade = subprocess.run(["yade", "--version"], capture_output=True, text=True, timeout=60).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        yade = ""
    return {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "host": socket.gethostname(),
        "cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "yade": yade.splitlines()[-1] if yade else "",
        "load_average_at_start": os.getloadavg(),
        "yardstick_s": yardstick_seconds(),
        "scene_sha256": scene_fingerprint(),
    }


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def write_json(name: str, payload: dict) -> Path:
    """Write ``benchmarks/results/NAME`` (NaN/inf as null) and return its path."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / name
    path.write_text(json.dumps(_clean(payload), indent=2, sort_keys=False) + "\n")
    print(f"wrote {path}")
    return path


def wall_times_and_batch_ends(path) -> tuple[np.ndarray, list[int]]:
    """Wall time [s] of each ok run, in run order, and the number of ok runs at the end of each design batch."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ok = ds["status"].values.astype(str) == "ok"
        batch = ds["design_index"].values[ok]
        return ds["wall_time"].values[ok].astype(float), [int(np.sum(batch <= b)) for b in np.unique(batch)]


def learning_curve_sizes(batch_ends: list[int], n_runs: int) -> list[int]:
    """The training sizes of the learning curve: fixed steps and the end of each design batch, up to ``n_runs``.

    ``surrogate_fit.py`` fits at these sizes and ``query_speed.py`` times queries at them,
    so that the report can price every learning-curve point by its own size.
    """
    return sorted({n for n in (25, 50, 100, 150, 200, *batch_ends) if n <= n_runs})
