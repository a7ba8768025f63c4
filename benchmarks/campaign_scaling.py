"""Campaign throughput: runs/hour with 1 and 2 workers, per-run overhead, threads vs side by side.

The same design points (default fidelity) run once with one worker and once with
two, as campaigns run them (one persistent YADE process per worker); the per-run overhead is
split into scene building and time integration, and YADE's start-up (an empty script, paid
once per worker) is reported beside it; one impact runs with 2 OpenMP threads against two
impacts side by side with 1 thread each.  Finally the machine's own ceiling: the
throughput ratio of 2 processes to 1 for a loop that stays in cache and for one that
streams memory (64 MB arrays), to tell YADE's scaling from the machine's.

Run: ``.venv/bin/python benchmarks/campaign_scaling.py [--runs 24]``
Writes ``benchmarks/results/campaign_scaling.json``.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
from common import machine, write_json

from rockbounce.runner import DEFAULT_LEVEL, level_settings, simulate
from rockbounce.runner.pool import run_impacts
from rockbounce.sampler import latin_hypercube, narrow_space
from rockbounce.space import INPUT_NAMES


def yade_startup(repeats: int = 3) -> float:
    """Median wall time [s] of ``yade -n -x`` on an empty script: process start and YADE import."""
    with tempfile.TemporaryDirectory() as work:
        script = Path(work) / "empty.py"
        script.write_text("pass\n")
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            subprocess.run(["yade", "-n", "-x", str(script)], cwd=work, capture_output=True, check=True)
            times.append(time.perf_counter() - start)
    return float(np.median(times))


def _multiply_passes(size: int, repeats: int) -> float:
    """Seconds for ``repeats`` passes of an in-place multiply over two arrays of ``size`` doubles."""
    a, b = np.ones(size), np.empty(size)
    start = time.perf_counter()
    for _ in range(repeats):
        np.multiply(a, 1.0001, out=b)
        a, b = b, a
    return time.perf_counter() - start


# (array size, passes): 2 x 1.6 MB stays in L2; 2 x 64 MB streams from memory.
CEILING_LOOPS = {"cache_resident": (200_000, 6000), "memory_streaming": (8_000_000, 150)}


def machine_ceiling() -> dict:
    """Throughput of 2 processes relative to 1 for a cache-resident and a memory-streaming loop."""
    ceiling = {}
    with ProcessPoolExecutor(2) as pool:
        for name, (size, repeats) in CEILING_LOOPS.items():
            alone = _multiply_passes(size, repeats)
            start = time.perf_counter()
            list(pool.map(_multiply_passes, [size, size], [repeats, repeats]))
            ceiling[name] = 2 * alone / (time.perf_counter() - start)
    return ceiling


def campaign(points, workers: int, fidelity: str) -> dict:
    start = time.perf_counter()
    options = {"fidelity": fidelity, "timeout": 3600, "reuse_process": True}
    results = list(run_impacts(enumerate(points), options, workers=workers))
    elapsed = time.perf_counter() - start
    rows = [r for _, r in results]
    return {
        "workers": workers,
        "runs": len(rows),
        "elapsed": elapsed,
        "runs_per_hour": 3600 * len(rows) / elapsed,
        "statuses": [r.status for r in rows],
        "wall_time": [r.outputs.get("wall_time") for r in rows],
        "integration_time": [r.diagnostics.get("integration_time") for r in rows],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=24)
    parser.add_argument("--fidelity", default=DEFAULT_LEVEL)
    args = parser.parse_args()
    design = latin_hypercube(args.runs, narrow_space(None, None), seed=11)
    points = [dict(zip(INPUT_NAMES, map(float, row))) for row in design]
    started = machine()
    startup = yade_startup()
    one = campaign(points, 1, args.fidelity)
    two = campaign(points, 2, args.fidelity)
    walls = np.array(one["wall_time"], dtype=float)
    integration = np.array(one["integration_time"], dtype=float)
    overhead = {
        "yade_startup_s": startup,
        "median_wall_time_s": float(np.median(walls)),
        "median_building_s": float(np.median(walls - integration)),
        "median_integration_s": float(np.median(integration)),
        "overhead_fraction": float(np.median((walls - integration) / walls)),
    }
    case = dict(radius=1.0, velocity=12.0, angle=45.0, omega=0.0, fidelity=args.fidelity, timeout=3600)
    threaded = simulate(**case, threads=2)
    start = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        pair = list(pool.map(lambda _: simulate(**case, threads=1), range(2)))
    side_by_side = time.perf_counter() - start
    threads = {
        "one_impact_2_threads_s": threaded.outputs["wall_time"],
        "two_impacts_side_by_side_s": side_by_side,
        "impacts_per_hour_threads": 3600 / threaded.outputs["wall_time"],
        "impacts_per_hour_side_by_side": 3600 * 2 / side_by_side,
        "same_answer": abs(threaded.outputs["Rn"] - pair[0].outputs["Rn"]) < 1e-9,
    }
    payload = {
        "fidelity": args.fidelity,
        "fidelity_settings": level_settings(args.fidelity),
        "machine": started,
        "one_worker": one,
        "two_workers": two,
        "speedup_2_workers": two["runs_per_hour"] / one["runs_per_hour"],
        "cpu_time_per_run_2_workers_vs_1": sum(two["wall_time"]) / sum(one["wall_time"]),
        "overhead": overhead,
        "threads_vs_side_by_side": threads,
        "machine_ceiling_2_processes": machine_ceiling(),
    }
    print(
        {
            k: payload[k]
            for k in ("speedup_2_workers", "cpu_time_per_run_2_workers_vs_1", "machine_ceiling_2_processes")
        },
        overhead,
        threads,
    )
    write_json("campaign_scaling.json", payload)


if __name__ == "__main__":
    main()
