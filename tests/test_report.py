"""Tests of ``rockbounce report`` on a tiny data set (no YADE runs).

The benchmark JSON files here are small fixtures built from dicts, shaped exactly
like the output of the scripts in ``benchmarks/``: they test the rendering only,
and their numbers mean nothing.  The surrogate is a real one fitted on a small
synthetic data set; the campaign files are real ``Store`` files exported to NetCDF.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from rockbounce.cli import SHIPPED_HOLDOUTS
from rockbounce.dataset import Store, export_netcdf
from rockbounce.report import (
    BENCHMARKS,
    FIGURES,
    RESPONSE_RADII,
    RESPONSE_SWEEPS,
    _campaign,
    build_report,
)
from rockbounce.space import INPUT_NAMES
from rockbounce.surrogate import fit
from rockbounce.surrogate.baselines import BourrierBaseline, bourrier_rebound
from rockbounce.surrogate.scaling import domain_bounds

LOW, HIGH = domain_bounds()
MACHINE = {
    "date": "2026-01-02T03:04:05+00:00",
    "host": "fixture-host",
    "cpus": 2,
    "processor": "x86_64",
    "python": "3.11.7",
    "yade": "Yade version: 2023.02a",
    "load_average_at_start": [1.0, 1.0, 1.0],
}


def synthetic_outputs(X):
    """Plausible restitution coefficients of impacts X (n, 4): Rn, vt_out_ratio, RTE in range."""
    u = (X - LOW) / (HIGH - LOW)
    cosine = np.cos(np.radians(X[:, 2]))
    rn = 0.15 + 0.25 * u[:, 0] * (1.0 - 0.5 * u[:, 1])
    vt = 0.6 * cosine + 0.02 * (u[:, 3] - 0.5)
    rte = np.clip(0.8 * (rn**2 * (1.0 - cosine**2) + vt**2) + 0.01, 0.01, 0.99)
    return {
        "Rn": rn,
        "vt_out_ratio": vt,
        "RTE": rte,
        "omega_out": 5.0 * vt / X[:, 0],
        "wall_time": 40.0 + 20.0 * u[:, 0],
    }


def write_campaign(tmp_path, name, X):
    """A real campaign file: Store.create, every run recorded ok with synthetic outputs, exported to NetCDF."""
    store_path = tmp_path / f"{name}.h5"
    store = Store.create(store_path, X, settings={"fidelity": "lean", "support": "elastoplastic"}, seed=0)
    outputs = synthetic_outputs(X)
    with store.writer():
        for run in range(len(X)):
            store.record(run, {"status": "ok", **{key: float(values[run]) for key, values in outputs.items()}})
    data_dir = tmp_path / "data"
    data_dir.mkdir(exist_ok=True)
    export_netcdf(store_path, data_dir / f"{name}.nc")
    return data_dir


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """(data_dir with campaign_train.nc and campaign_holdout.nc, a surrogate fitted on the training runs)."""
    tmp_path = tmp_path_factory.mktemp("campaign")
    rng = np.random.default_rng(3)
    X_train = LOW + (HIGH - LOW) * rng.random((20, 4))
    X_holdout = LOW + (HIGH - LOW) * rng.random((8, 4))
    write_campaign(tmp_path, "campaign_train", X_train)
    data_dir = write_campaign(tmp_path, "campaign_holdout", X_holdout)
    Y = synthetic_outputs(X_train)
    model = fit(
        X_train,
        {name: Y[name] for name in ("Rn", "vt_out_ratio", "RTE")},
        restarts=1,
        seed=0,
        provenance={"campaign": "synthetic"},
    )
    return data_dir, model


def case_row(impact, status="ok", wall=60.0, error=None, extrapolated=False, shift=0.0):
    radius, velocity, angle, omega = impact
    cosine = np.cos(np.radians(angle))
    coefficients = {
        "Rn": 0.3 + shift,
        "Rt": None if angle == 90.0 else 0.6 + shift,
        "RTE": 0.2 + shift,
        "vt_out_ratio": 0.6 * cosine + 1e-3,
        "contact_duration": 0.05,
    }
    if extrapolated:
        coefficients = dict.fromkeys(coefficients)
    row = {
        "radius": radius,
        "velocity": velocity,
        "angle": angle,
        "omega": omega,
        "status": status,
        "message": "",
        "wall_time": wall,
        "steps": 2000.0,
        "dt": 5e-5,
        "n_bodies": 900.0,
        "extrapolated": extrapolated,
        **coefficients,
    }
    if error is not None:
        row["error_to_reference"] = error
    return row


def fixtures() -> dict:
    """One dict per benchmark JSON, with the keys its script writes."""
    panel = [(0.3, 5.0, 90.0, 0.0), (1.0, 12.0, 45.0, 0.0), (2.0, 18.0, 20.0, 30.0)]
    ladder = {
        "reference": "reference",
        "default": "lean",
        "machine": MACHINE,
        "panel": [list(c) for c in panel],
        "converged_when": 0.005,
        "levels": [
            {"name": "reference", "settings": {}, "cases": [case_row(c, wall=600.0) for c in panel]},
            {
                "name": "thesis",
                "base": "thesis",
                "overrides": {},
                "settings": {},
                "cases": [case_row(c, wall=5000.0, extrapolated=True) for c in panel],
            },
            {
                "name": "lean",
                "base": "lean",
                "overrides": {},
                "settings": {},
                "cases": [case_row(c, wall=60.0, error=0.004, shift=0.003) for c in panel],
            },
            {
                "name": "smoke",
                "base": "smoke",
                "overrides": {},
                "settings": {},
                "cases": [case_row(c, wall=5.0, error=0.05, shift=0.04) for c in panel[:2]]
                + [case_row(panel[2], status="unstable", wall=3.0, error=None)],
            },
        ],
        "default_summary": {"median_wall_time": 60.0, "worst_error": 0.004, "all_ok": True},
        "scatter": [
            {
                "case": list(panel[1]),
                "ensemble_size": 5,
                "angle_shift_deg": 1e-6,
                **{
                    level: {
                        "members": [],
                        "mean": {"Rn": 0.25, "Rt": 0.69, "RTE": 0.3},
                        "std": {"Rn": 0.01, "Rt": 0.005, "RTE": 0.004},
                    }
                    for level in ("lean", "reference")
                },
                "mean_difference": {"Rn": 0.0, "Rt": 0.0, "RTE": 0.0},
                "standard_error": {"Rn": 0.006, "Rt": 0.003, "RTE": 0.002},
            }
        ],
    }

    def stability_runs(statuses):
        return [
            {
                "dt_factor": k,
                "status": s,
                "message": "",
                "dt": 5e-5 * k,
                "travel_per_step": 0.1 * k,
                "steps": 2000 / k,
                "wall_time": 60.0 / k,
                "Rn": 0.3 if s == "ok" else None,
                "Rt": None,
                "RTE": 0.1 if s == "ok" else None,
                "vt_out_ratio": 2e-4 * k if s == "ok" else None,
            }
            for k, s in statuses
        ]

    stability = {
        "level": "lean",
        "settings": {},
        "machine": MACHINE,
        "factors": [0.5, 1.0, 4.0],
        "unguarded_factors": [0.5, 1.0, 4.0, 8.0],
        "cases": [
            {
                "impact": [1.0, 25.0, 90.0, 0.0],
                "guarded_runs": stability_runs(((0.5, "ok"), (1.0, "ok"), (4.0, "unstable"))),
                "guarded_largest_ok_factor_below_first_failure": 1.0,
                "guarded_smallest_failing_factor": 4.0,
                "unguarded_runs": stability_runs(((0.5, "ok"), (1.0, "ok"), (4.0, "ok"), (8.0, "unstable"))),
                "unguarded_largest_ok_factor_below_first_failure": 4.0,
                "unguarded_smallest_failing_factor": 8.0,
                "default_travel_per_step": 0.1,
                "guard_margin": 2.5,
            }
        ],
    }
    table6_rows = []
    for velocity, (pen, force, time) in {10.0: (0.39, 5.2e6, 0.058), 25.0: (0.75, 1.2e7, 0.049)}.items():
        row = {
            "velocity": velocity,
            "status": "ok",
            "message": "",
            "mass": 11100.0,
            "wall_time": 55.0,
            "dt": 7e-5,
            "steps": 1700.0,
            "force_peak_instant": 1.1 * force,
        }
        for key, expected in (("penetration_max", pen), ("force_max", force), ("time_to_max_penetration", time)):
            row[key] = 1.05 * expected
            row[f"{key}_thesis"] = expected
            row[f"{key}_relative_error"] = 0.05
            row[f"{key}_within_target"] = True
        table6_rows.append(row)
    table6 = {
        "description": "elastic model with PFacets, R = 1 m, normal impact, vs thesis Table 6",
        "fidelity": "lean",
        "fidelity_settings": {},
        "dt_factor": 1.0,
        "tolerance": {"penetration_max": 0.1, "force_max": 0.2, "time_to_max_penetration": 0.15},
        "machine": MACHINE,
        "rows": table6_rows,
    }
    scores = {
        name: {"rmse": 0.05, "q2": 0.9, "max_abs": 0.1, "coverage95": 0.95} for name in ("Rn", "vt_out_ratio", "RTE")
    }
    surrogate_fit = {
        "machine": MACHINE,
        "fit_time": [{"n": n, "outputs": 7, "fit_time_s": 0.02 * n, "synthetic": n > 100} for n in (50, 100, 200)],
        "learning_curve": [
            {
                "n_train": n,
                "cpu_hours": n / 60.0,
                "holdout": {k: dict(v, rmse=v["rmse"] * (50.0 / n) ** 0.5) for k, v in scores.items()},
            }
            for n in (25, 50, 100)
        ],
        "sklearn_comparison": {
            "n_train": 100,
            "n_holdout": 40,
            "rockbounce": {"fit_time_s": 3.0, "holdout": {k: {"rmse": 0.03} for k in scores}},
            "sklearn": {"fit_time_s": 9.0, "holdout": {k: {"rmse": 0.031} for k in scores}},
        },
    }
    timing = {str(n): {"seconds": n * 1e-6, "per_second": 1e6} for n in (1, 1000, 100000)}
    query_speed = {
        "machine": MACHINE,
        "model_training_runs": 100,
        "single_call_us": {"rockbounce.predict (all outputs, with std)": 150.0, "rockbounce.rebound (mean)": 90.0},
        "batched": {
            "rockbounce.predict (mean + std, all outputs)": timing,
            "Surrogate.predict_mean (Rn)": timing,
            "sklearn GPR predict (Rn, mean)": timing,
            "cKDTree 1-NN (Rn)": {k: {"seconds": v["seconds"] / 50, "per_second": 5e7} for k, v in timing.items()},
        },
        "speedup_vs_sklearn_1e6": 2.0,
        "yade_impact_s": 60.0,
        "predictions_per_yade_impact": 6e7,
        "by_training_size": [
            {
                "n_train": 50,
                "predict_mean_Rn_per_second": 2e6,
                "rebound_single_us": 80.0,
                "predict_Rn_Rt_RTE_single_us": 100.0,
            }
        ],
    }
    workers = {
        "workers": 1,
        "runs": 2,
        "elapsed": 120.0,
        "runs_per_hour": 60.0,
        "statuses": ["ok", "ok"],
        "wall_time": [60.0, 60.0],
        "integration_time": [50.0, 50.0],
    }
    scaling = {
        "fidelity": "lean",
        "machine": MACHINE,
        "one_worker": workers,
        "two_workers": dict(workers, workers=2, runs_per_hour=110.0),
        "speedup_2_workers": 110.0 / 60.0,
        "overhead": {
            "yade_startup_s": 2.0,
            "median_wall_time_s": 60.0,
            "median_building_s": 8.0,
            "median_integration_s": 50.0,
            "overhead_fraction": 0.17,
        },
        "threads_vs_side_by_side": {
            "one_impact_2_threads_s": 40.0,
            "two_impacts_side_by_side_s": 62.0,
            "impacts_per_hour_threads": 90.0,
            "impacts_per_hour_side_by_side": 116.0,
            "same_answer": True,
        },
        "machine_ceiling_2_processes": {"cache_resident": 1.97, "memory_streaming": 1.5},
    }
    runs = []
    for sweep in RESPONSE_SWEEPS:
        for radius in RESPONSE_RADII:
            for value in sweep.points:
                point = dict(zip(INPUT_NAMES, map(float, sweep.inputs(radius, [value])[0])))
                ok = not (sweep.key == "velocity" and value == 24.0)
                cosine = np.cos(np.radians(point["angle"]))
                runs.append(
                    {
                        "sweep": sweep.key,
                        **point,
                        "status": "ok" if ok else "unstable",
                        "message": "" if ok else "energy grew",
                        "wall_time": 50.0,
                        "Rn": 0.3,
                        "Rt": 0.6 if cosine > 1e-6 else None,
                        "RTE": 0.2,
                        "vt_out_ratio": 0.6 * cosine,
                        "R_omega": None,
                        "omega_out": 0.0,
                    }
                )
    response = {
        "description": "fixture",
        "fidelity": "lean",
        "fidelity_settings": {},
        "machine": MACHINE,
        "radii": list(RESPONSE_RADII),
        "sweeps": {
            s.key: {"variable": s.variable, "points": list(s.points), "fixed": dict(s.fixed)} for s in RESPONSE_SWEEPS
        },
        "runs": runs,
    }
    return {
        "fidelity_ladder": ladder,
        "stability_map": stability,
        "thesis_table6": table6,
        "surrogate_fit": surrogate_fit,
        "query_speed": query_speed,
        "campaign_scaling": scaling,
        "response_points": response,
    }


def check_figures(out_dir, page_text):
    for name in FIGURES:
        path = out_dir / f"{name}.png"
        assert path.is_file() and path.stat().st_size > 0, name
        assert f"]({name}.png)" in page_text, name


def test_report_renders_every_benchmark(tmp_path, dataset):
    data_dir, model = dataset
    results = tmp_path / "results"
    results.mkdir()
    payloads = fixtures()
    assert set(payloads) == set(BENCHMARKS)
    for name, payload in payloads.items():
        (results / f"{name}.json").write_text(json.dumps(payload))
    model_path = tmp_path / "model.nc"
    model.save(model_path)

    page = build_report(tmp_path / "report", data_dir=data_dir, model=model_path, results_dir=results)

    assert page == tmp_path / "report" / "index.md"
    text = page.read_text()
    check_figures(tmp_path / "report", text)
    assert "not yet measured" not in text
    assert text.count("2026-01-02T03:04:05+00:00 on fixture-host (2 CPUs)") >= len(BENCHMARKS) - 1
    assert "| 10 | maximum penetration [m] | 0.41 | 0.39 | +5.0 | ±10 % | yes | ok |" in text
    assert "PlatRock Bourrier model fitted" in text and "1-NN look-up" in text
    assert "energy grew" in text  # the failed response point is listed
    assert "| 1, 12, 45, 0 | Rn | 0.25 ± 0.01 | 0.25 ± 0.01 | 0 ± 0.006 |" in text  # the ladder's ensembles
    assert "rockbounce.rebound (mean) 90 µs" in text and "memory-streaming loop | 1.5 |" in text
    # learning-curve points are priced by their own training size where query_speed measured it
    assert "| 5e-07 | " in text and "cost of a model refitted on these 50 runs" in text
    assert "cost of the 100-run model" in text  # the sizes it did not measure


def test_report_without_benchmark_json(tmp_path, dataset):
    data_dir, model = dataset
    empty = tmp_path / "results"
    empty.mkdir()

    page = build_report(tmp_path / "report", data_dir=data_dir, model=model, results_dir=empty)

    text = page.read_text()
    check_figures(tmp_path / "report", text)
    for name in BENCHMARKS:
        assert f"not yet measured: run benchmarks/{name}.py" in text, name


def test_bourrier_fit_recovers_its_parameters():
    rng = np.random.default_rng(0)
    X = LOW + (HIGH - LOW) * rng.random((200, 4))
    truth = {"R_t": 0.7, "v_half": 8.0, "phi": 25.0}
    out = bourrier_rebound(*X.T, **truth)
    assert 0.0 < out["adhesion"].mean() < 1.0  # both branches are exercised
    stuck = out["adhesion"]
    np.testing.assert_allclose(out["omega_out"][stuck] * X[stuck, 0], out["vt_out_ratio"][stuck] * X[stuck, 1])

    baseline = BourrierBaseline(X, out)

    assert baseline.parameters == pytest.approx(truth, rel=1e-4)
    np.testing.assert_allclose(baseline.predict(X)["Rn"][0], out["Rn"], rtol=1e-6)


def test_ladder_error_pairs_each_case_with_the_reference_of_the_same_impact():
    """Levels measure different subsets of the panel, in any order: pairs go by impact, not position."""
    from rockbounce.report import _ladder_rmse

    def case(radius, rn):
        return {
            "radius": radius,
            "velocity": 10.0,
            "angle": 45.0,
            "omega": 0.0,
            "status": "ok",
            "Rn": rn,
            "Rt": 0.5,
            "RTE": 0.3,
        }

    reference = {"cases": [case(0.3, 0.10), case(1.0, 0.20), case(2.0, 0.30)]}
    level = {"cases": [case(2.0, 0.33), case(0.3, 0.14)]}  # no R = 1 m case, reversed order
    assert _ladder_rmse(level, reference) == pytest.approx(np.sqrt((0.03**2 + 0.04**2) / 2))


def test_the_report_pools_the_held_out_campaigns_validate_pools(tmp_path):
    """The report scores on the held-out campaigns ``rockbounce validate`` pools by default, those
    present in data_dir: here the first alone, then both."""
    stems = [Path(path).stem for path in SHIPPED_HOLDOUTS]
    X = LOW + (HIGH - LOW) * np.random.default_rng(5).random((13, 4))
    data_dir = write_campaign(tmp_path, stems[0], X[:8])
    assert len(_campaign(data_dir, stems)[0]) == 8
    write_campaign(tmp_path, stems[1], X[8:])
    x, y, label = _campaign(data_dir, stems)
    assert np.array_equal(x, X) and len(y["Rn"]) == 13 and f"{stems[1]}.nc" in label
