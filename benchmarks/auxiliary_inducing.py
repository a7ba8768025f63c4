"""How many inducing impacts the auxiliary outputs need: one query of every output with its std, against their accuracy.

A single ``predict`` with std reads one covariance triangle per learnt output, M (M + 1) / 2
doubles at M inducing impacts, so its cost grows as M^2 per output, and seven of them are read
when every output is asked.  The outputs a trajectory code steps with (Rn, vt_out_ratio, RTE)
keep ``--inducing``; the auxiliary ones (``AUXILIARY_OUTPUTS``: omega_out, force_max,
penetration_max, contact_duration) are fitted at each of ``--auxiliary`` inducing impacts, on the
training campaign's own split (``rn_parametrisation.split_parser``: its last ``--test`` ok runs in
run order are scored, the ones before them train; neither held-out campaign is read).  Beside
them, exact GPs of the auxiliary outputs on ``--exact-subsets`` space-filling runs
(``fit(auxiliary_runs=N)``): no sparse bound, whose trace term can push a smooth, quiet output
to "all noise".

For each M: the auxiliary outputs' scores (RMSE, Q2, coverage of the model's own intervals; the
constant baseline's RMSE beside them, where a fit that collapsed to its mean shows) and the CPU
time of this process per single call (``time.process_time``, best of 5 loops: the shared
machine's other work does not count) of ``rockbounce.predict`` of every output with std, of Rn, Rt
and RTE with std, of every output's means, and of ``rockbounce.rebound``.

Fitted models are kept in ``--cache`` (keyed on the campaign file and the fit), so a rerun times
the current code without refitting.

Run: ``.venv/bin/python benchmarks/auxiliary_inducing.py [--auxiliary 50 100 200 400]``; writes
``benchmarks/results/auxiliary_inducing.json``.
"""

from __future__ import annotations

import hashlib
import json
import time
import timeit
from pathlib import Path

import numpy as np
from common import machine, write_json
from rn_parametrisation import split_parser

import rockbounce
from rockbounce.surrogate import Surrogate, fit, load
from rockbounce.surrogate.artifact import AUXILIARY_OUTPUTS
from rockbounce.surrogate.baselines import ConstantBaseline
from rockbounce.surrogate.training import read_campaign
from rockbounce.surrogate.validation import COVERAGE_LEVELS, metrics

STEPPED = ("Rn", "vt_out_ratio", "RTE")
CALLS_PER_LOOP = 500


def merged(stepped: Surrogate, auxiliary: Surrogate, auxiliary_settings: dict) -> Surrogate:
    """One model of every output from two fitted on the same runs: what ``fit(...,
    **auxiliary_settings)`` gives, without refitting the stepped outputs for each variant."""
    parts = (stepped, auxiliary)
    return Surrogate(
        kernel=stepped.kernel,
        inputs=stepped.inputs,
        **{
            field: {name: value for part in parts for name, value in getattr(part, field).items()}
            for field in ("training_outputs", "trained", "transforms", "processes", "reports")
        },
        domain_low=stepped.domain_low,
        domain_high=stepped.domain_high,
        log_inputs=stepped.scaling.log_inputs,
        provenance=stepped.provenance,
        version=stepped.version,
        fit_settings={**stepped.fit_settings, **auxiliary_settings},
        input_names=stepped.input_names,
    )


def cached_fit(cache: Path, campaign: str, x, y: dict, **settings) -> tuple[Surrogate, float | None]:
    """``fit(x, y, **settings)``, or the model a previous run fitted on the same campaign file with
    the same runs and settings: (model, the time its fit took [s])."""
    key = json.dumps(
        {
            "campaign": hashlib.sha256(Path(campaign).read_bytes()).hexdigest(),
            "runs": len(x),
            "outputs": sorted(y),
            **{name: list(value) if isinstance(value, tuple) else value for name, value in settings.items()},
        },
        sort_keys=True,
    )
    path = cache / f"{hashlib.sha256(key.encode()).hexdigest()[:16]}.nc"
    timing = path.with_suffix(".json")
    if path.exists() and timing.exists():
        return load(path), json.loads(timing.read_text())["fit_seconds"]
    start = time.perf_counter()
    model = fit(x, y, **settings)
    seconds = time.perf_counter() - start
    cache.mkdir(parents=True, exist_ok=True)
    model.save(path)
    timing.write_text(json.dumps({"fit_seconds": seconds}))
    return model, seconds


def single_call_cpu_us(model: Surrogate, x: np.ndarray) -> dict[str, float]:
    """CPU time [us] of one call of each public single-impact query at the first run of ``x``."""
    columns = dict(zip(model.input_names, x[0].tolist()))
    radius, velocity, angle = columns.pop("radius"), columns.pop("velocity"), columns.pop("angle")
    omega = columns.pop("spin_ratio") * velocity / radius
    v_in = [velocity * np.cos(np.radians(angle)), 0.0, -velocity * np.sin(np.radians(angle))]
    calls = {
        "predict every output with std": lambda: rockbounce.predict(
            radius, velocity, angle, omega, model=model, **columns
        ),
        "predict Rn Rt RTE with std": lambda: rockbounce.predict(
            radius, velocity, angle, omega, model=model, outputs=("Rn", "Rt", "RTE"), **columns
        ),
        "predict every output means": lambda: rockbounce.predict(
            radius, velocity, angle, omega, model=model, std=False, **columns
        ),
        "rebound": lambda: rockbounce.rebound(v_in, [0.0, omega, 0.0], [0.0, 0.0, 1.0], radius, model=model, **columns),
    }
    cost = {}
    for label, call in calls.items():
        call()
        loops = timeit.repeat(call, number=CALLS_PER_LOOP, repeat=5, timer=time.process_time)
        cost[label] = min(loops) / CALLS_PER_LOOP * 1e6
    return cost


def main() -> None:
    parser = split_parser(__doc__.splitlines()[0])
    parser.add_argument("--auxiliary", type=int, nargs="+", default=[50, 100, 200, 400])
    parser.add_argument("--exact-subsets", type=int, nargs="+", default=[200, 400])
    parser.add_argument("--cache", default="/tmp/rockbounce-auxiliary-inducing", help="where fitted models are kept")
    args = parser.parse_args()
    started = machine()
    x, y, provenance = read_campaign(args.campaign)
    input_names = tuple(provenance["input_names"])
    n_train = len(x) - args.test
    train, test = slice(0, n_train), slice(n_train, len(x))
    settings = {"restarts": args.restarts, "seed": 0, "input_names": input_names}
    stepped, seconds = cached_fit(
        Path(args.cache),
        args.campaign,
        x[train],
        {name: y[name][train] for name in STEPPED},
        inducing_points=args.inducing,
        **settings,
    )
    print(f"stepped outputs at M = {args.inducing}: fit {seconds:.0f} s", flush=True)
    constant = ConstantBaseline(x[train], {name: y[name][train] for name in AUXILIARY_OUTPUTS}).predict(x[test])
    constant_rmse = {}
    for name in AUXILIARY_OUTPUTS:
        finite = np.isfinite(y[name][test])
        constant_rmse[name] = float(np.sqrt(np.mean((constant[name][0] - y[name][test])[finite] ** 2)))
    rows = []
    variants = [("sparse", size, {"inducing_points": size}) for size in args.auxiliary] + [
        ("exact subset", size, {"auxiliary_runs": size}) for size in args.exact_subsets
    ]
    for arm, size, auxiliary_settings in variants:
        auxiliary, seconds = cached_fit(
            Path(args.cache),
            args.campaign,
            x[train],
            {name: y[name][train] for name in AUXILIARY_OUTPUTS},
            **auxiliary_settings,
            **settings,
        )
        prediction = auxiliary.predict(x[test], AUXILIARY_OUTPUTS)
        intervals = auxiliary.predict_intervals(x[test], COVERAGE_LEVELS, AUXILIARY_OUTPUTS)
        scores = {name: metrics(y[name][test], *prediction[name], intervals[name]) for name in AUXILIARY_OUTPUTS}
        recorded = (
            {"auxiliary_inducing_points": size}
            if arm == "sparse"
            else {"auxiliary_runs": size, "inducing_points": None}
        )
        cost = single_call_cpu_us(merged(stepped, auxiliary, recorded), x[test])
        rows.append({"arm": arm, "size": size, "fit_seconds": seconds, "scores": scores, "cpu_us": cost})
        print(
            f"auxiliary {arm} {size:4d}: fit {seconds:4.0f} s; "
            + "; ".join(
                f"{name} RMSE {scores[name]['rmse']:.4g} cov95 {scores[name]['coverage95']:.3f}" for name in scores
            )
            + "; "
            + "; ".join(f"{label} {value:.1f} us" for label, value in cost.items()),
            flush=True,
        )
    write_json(
        "auxiliary_inducing.json",
        {
            "machine": started,
            "settings": vars(args),
            "campaign": provenance["campaign"],
            "n_train": n_train,
            "n_test": args.test,
            "stepped_outputs": list(STEPPED),
            "auxiliary_outputs": list(AUXILIARY_OUTPUTS),
            "constant_rmse": constant_rmse,
            "rows": rows,
        },
    )


if __name__ == "__main__":
    main()
