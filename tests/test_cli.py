"""train, validate and predict from the command line, on small real files."""

import json

import numpy as np
import pytest
import xarray as xr

from rockbounce.cli import main as cli
from rockbounce.dataset import Store, export_netcdf
from rockbounce.sampler import latin_hypercube, narrow_space


def synthetic_outputs(x):
    """Plausible smooth outputs of (radius, velocity, angle, omega): a stand-in for YADE runs."""
    u = (x - [0.3, 5, 10, -30]) / [1.7, 20, 80, 60]
    rn = 0.1 + 0.25 * u[:, 0] * (1 - 0.5 * u[:, 1]) + 0.05 * u[:, 2]
    return {
        "Rn": rn,
        "vn_out_ratio": rn * np.sin(np.radians(x[:, 2])),
        "RTE": np.clip(rn**2 + 0.3 * (1 - u[:, 2]), 0.02, 0.98),
        "vt_out_ratio": 0.6 * np.cos(np.radians(x[:, 2])) + 0.02 * u[:, 3],
        "omega_out": 10 * np.cos(np.radians(x[:, 2])) * x[:, 1] / x[:, 0] / 20,
        "force_max": 1e6 * x[:, 0] ** 2 * x[:, 1] / 10,
        "penetration_max": 0.05 + 0.3 * u[:, 0] * u[:, 1],
        "contact_duration": 0.03 + 0.05 * u[:, 0],
    }


def make_campaign(path, n, seed, failed=()):
    design = latin_hypercube(n, narrow_space(None, None), seed)
    outputs = synthetic_outputs(design)
    store = Store.create(path, design, settings={"fidelity": "synthetic"}, seed=seed)
    with store.writer():
        for run in range(n):
            status = "unstable" if run in failed else "ok"
            record = {name: float(values[run]) for name, values in outputs.items()} if status == "ok" else {}
            store.record(run, dict(record, status=status, wall_time=10.0))
    return path


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    train = make_campaign(folder / "train.h5", 24, 1, failed=(3, 7))
    holdout = folder / "holdout.nc"
    export_netcdf(make_campaign(folder / "holdout.h5", 8, 2), holdout)
    model = folder / "model.nc"
    assert cli(["train", str(train), "-o", str(model), "--restarts", "1", "--auxiliary-runs", "16"]) == 0
    return folder, model, holdout


def test_train_uses_only_ok_runs(trained):
    from rockbounce.surrogate import load

    _, model, _ = trained
    loaded = load(model)
    assert len(loaded.inputs) == 22  # two unstable runs left out
    assert loaded.provenance["runs_excluded_by_status"]["unstable"] == 2
    assert {name: int(mask.sum()) for name, mask in loaded.trained.items()} == {
        "Rn": 22,
        "RTE": 22,
        "vt_out_ratio": 22,
        "omega_out": 16,
        "force_max": 16,
        "penetration_max": 16,
        "contact_duration": 16,
    }  # --auxiliary-runs 16


def test_train_pools_campaigns_and_treats_repeated_impacts_as_replicates(trained, tmp_path, capsys):
    from rockbounce.surrogate import load

    folder, _, _ = trained
    train = folder / "train.h5"
    model = tmp_path / "pooled.nc"
    assert cli(["train", str(train), str(train), "-o", str(model), "--restarts", "1"]) == 0
    assert "trained on 44 ok runs (22 distinct impacts) of 48" in capsys.readouterr().out
    loaded = load(model)
    assert len(loaded.inputs) == 44 and all(len(p.x) == 22 for p in loaded.processes.values())
    assert all(p.replicates.tolist() == [2] * 22 for p in loaded.processes.values())
    assert loaded.provenance["campaign"] == "train.h5 + train.h5" and loaded.provenance["runs_ok"] == 44
    assert loaded.provenance["runs_excluded_by_status"] == {"unstable": 4}
    assert [p["runs_ok"] for p in loaded.provenance["campaigns"]] == [22, 22]


def test_train_can_learn_vn_out_ratio_and_validate_scores_the_derived_rn(trained, tmp_path, capsys):
    from rockbounce.surrogate import load

    folder, default_model, holdout = trained
    assert "vn_out_ratio" not in load(default_model).learnt_outputs  # the default learns Rn (and not both)
    model = tmp_path / "normal.nc"
    assert (
        cli(["train", str(folder / "train.h5"), "-o", str(model), "--restarts", "1", "--normal", "vn_out_ratio"]) == 0
    )
    loaded = load(model)
    assert "vn_out_ratio" in loaded.learnt_outputs and "Rn" in loaded.derived_outputs
    capsys.readouterr()
    assert cli(["validate", str(model), "--holdout", str(holdout), "-k", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for section in ("holdout", "kfold"):
        assert {"Rn", "vn_out_ratio"} <= set(report[section])
        assert report[section]["Rn"]["rmse"] < 0.05  # the synthetic Rn is smooth: the derived one follows it
    assert {"Rn", "vn_out_ratio"} <= set(report["baselines"]["nearest"])
    with pytest.raises(SystemExit):
        cli(["train", str(folder / "train.h5"), "-o", str(model), "--normal", "Rt"])
    assert "invalid choice: 'Rt'" in capsys.readouterr().err


def test_train_can_learn_the_spin_relative_to_rolling_and_the_model_answers_in_rad_per_s(trained, tmp_path, capsys):
    """``--spin spin_out_ratio``: the spin GP learns omega_out R / |v_in|; validate scores the derived
    omega_out against the runs' own, and predict and rebound answer omega_out in rad/s from it."""
    import rockbounce
    from rockbounce.surrogate import load

    folder, default_model, holdout = trained
    assert load(default_model).spin_output == "omega_out"  # the default learns omega_out (and not both)
    model = tmp_path / "spin.nc"
    assert (
        cli(["train", str(folder / "train.h5"), "-o", str(model), "--restarts", "1", "--spin", "spin_out_ratio"]) == 0
    )
    loaded = load(model)
    assert "spin_out_ratio" in loaded.learnt_outputs and "omega_out" not in loaded.learnt_outputs
    capsys.readouterr()
    assert cli(["validate", str(model), "--holdout", str(holdout), "-k", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    with xr.open_dataset(holdout) as ds:
        spread = float(np.std(ds["omega_out"].values))
    for section in ("holdout", "kfold"):
        assert {"omega_out", "spin_out_ratio"} <= set(report[section])
        assert report[section]["omega_out"]["rmse"] < 0.3 * spread  # the synthetic spin is smooth in the ratio
    radius, velocity = 1.0, 12.0
    answer = rockbounce.predict(radius, velocity, 45.0, 5.0, model=str(model), outputs=("omega_out",), consistent=False)
    ratio = loaded.predict_mean(np.array([[radius, velocity, 45.0, 5.0]]), ("spin_out_ratio",))["spin_out_ratio"]
    np.testing.assert_allclose(answer["omega_out"], ratio[0] * velocity / radius, rtol=1e-12)
    v_out, omega_out = rockbounce.rebound([12.0, 0.0, -12.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0, model=str(model))
    assert np.all(np.isfinite(v_out)) and np.all(np.isfinite(omega_out)) and np.linalg.norm(omega_out) > 0
    with pytest.raises(SystemExit):
        cli(["train", str(folder / "train.h5"), "-o", str(model), "--spin", "R_omega"])
    assert "invalid choice: 'R_omega'" in capsys.readouterr().err


def test_train_refuses_to_calibrate_intervals_on_too_few_runs(trained, tmp_path, capsys):
    """``--calibrate-intervals`` needs enough runs to pin the 0.1 % quantiles of the residuals: a
    small campaign is refused before any fit, naming the option and what it needs."""
    folder, _, _ = trained
    model = tmp_path / "calibrated.nc"
    assert cli(["train", str(folder / "train.h5"), "-o", str(model), "--calibrate-intervals"]) == 2
    error = capsys.readouterr().err
    assert "--calibrate-intervals" in error and "at least 1000 ok runs" in error
    assert not model.exists()
    assert cli(["train", str(folder / "train.h5"), "-o", str(model), "--calibrate-along", "velocity"]) == 2
    assert "--calibrate-along" in capsys.readouterr().err and not model.exists()  # without --calibrate-intervals
    along_speed = ["--calibrate-intervals", "--calibrate-along", "speed"]
    assert cli(["train", str(folder / "train.h5"), "-o", str(model), *along_speed]) == 2
    error = capsys.readouterr().err
    assert "--calibrate-along" in error and "'velocity'" in error and not model.exists()  # not an input
    for spec, named in (
        ("velocity,Rx=angle", "OUTPUT one of"),
        ("Rn=angle", "a plain INPUT for the outputs not named"),
    ):
        assert (
            cli(
                [
                    "train",
                    str(folder / "train.h5"),
                    "-o",
                    str(model),
                    "--calibrate-intervals",
                    "--calibrate-along",
                    spec,
                ]
            )
            == 2
        )
        error = capsys.readouterr().err
        assert "--calibrate-along" in error and named in error and not model.exists()


def test_calibrate_along_gives_each_output_a_band_input():
    """``--calibrate-along velocity,Rn=angle``: Rn along the angle, every other output along the speed."""
    from rockbounce.cli import _band_inputs

    inputs, outputs = ("radius", "velocity", "angle", "omega"), ("Rn", "vt_out_ratio", "RTE")
    assert _band_inputs("velocity", inputs, outputs) == "velocity"
    assert _band_inputs("velocity,Rn=angle", inputs, outputs) == {
        "Rn": "angle",
        "vt_out_ratio": "velocity",
        "RTE": "velocity",
    }
    assert _band_inputs("Rn=angle,RTE=radius,vt_out_ratio=omega", inputs, outputs) == {
        "Rn": "angle",
        "RTE": "radius",
        "vt_out_ratio": "omega",
    }


def test_inducing_points_gives_each_named_output_its_own_m():
    """``--inducing-points 400,RTE=800``: RTE through 800, every other output through 400, but the
    auxiliary outputs when ``--auxiliary-inducing-points`` sets theirs; a bad item is refused naming
    the option and what it allows."""
    from rockbounce.cli import _inducing_points
    from rockbounce.space import ParameterError

    outputs = ("Rn", "vt_out_ratio", "RTE", "spin_out_ratio")
    assert _inducing_points("400", outputs, ()) == 400
    assert _inducing_points("400,RTE=800", outputs, ()) == {
        "Rn": 400,
        "vt_out_ratio": 400,
        "RTE": 800,
        "spin_out_ratio": 400,
    }
    assert _inducing_points("400,RTE=800", outputs, ("spin_out_ratio",)) == {
        "Rn": 400,
        "vt_out_ratio": 400,
        "RTE": 800,
    }
    for spec, allowed in (
        ("RTE=800", "a plain M for the outputs not named"),
        ("400,Rx=800", "OUTPUT one of"),
        ("400,RTE=0", "M an integer >= 1"),
        ("many", "M an integer >= 1"),
    ):
        with pytest.raises(ParameterError, match="--inducing-points") as error:
            _inducing_points(spec, outputs, ())
        assert allowed in str(error.value), (spec, str(error.value))


def test_train_gives_the_auxiliary_outputs_their_own_inducing_points(trained, tmp_path):
    from rockbounce.surrogate import load
    from rockbounce.surrogate.artifact import AUXILIARY_OUTPUTS

    folder, _, _ = trained
    model = tmp_path / "sparse.nc"
    argv = ["train", str(folder / "train.h5"), "-o", str(model), "--restarts", "1", "--inducing-points", "12"]
    assert cli(argv + ["--auxiliary-inducing-points", "6", "--hyperparameter-runs", "15"]) == 0
    loaded = load(model)
    sizes = {name: len(process.x) for name, process in loaded.processes.items()}
    assert sizes == {name: 6 if name in AUXILIARY_OUTPUTS else 12 for name in sizes}
    assert loaded.fit_settings["auxiliary_inducing_points"] == 6
    assert loaded.fit_settings["hyperparameter_runs"] == 15


def test_validate_reports_holdout_and_baselines(trained, capsys):
    _, model, holdout = trained
    assert cli(["validate", str(model), "--holdout", str(holdout), "-k", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["n_train"] == 22 and report["n_holdout"] == 8
    assert {"Rn", "RTE", "vt_out_ratio"} <= set(report["holdout"])
    assert {"constant", "nearest"} <= set(report["baselines"])


def test_validate_without_kfold_scores_the_holdout_only_and_needs_one(trained, capsys):
    _, model, holdout = trained
    assert cli(["validate", str(model), "--holdout", str(holdout), "-k", "0", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["kfold"] == {} and report["n_holdout"] == 8 and "Rn" in report["holdout"]
    assert cli(["validate", str(model), "-k", "0"]) == 2
    assert "k=0" in capsys.readouterr().err


def test_validate_pools_repeated_holdouts(trained, capsys):
    folder, model, holdout = trained
    second = make_campaign(folder / "holdout_b.h5", 6, 3)
    scores = {}
    for label, files in (("first", [holdout]), ("second", [second]), ("pooled", [holdout, second])):
        assert cli(["validate", str(model), *[f"--holdout={path}" for path in files], "-k", "2", "--json"]) == 0
        scores[label] = json.loads(capsys.readouterr().out)
    assert scores["pooled"]["n_holdout"] == 14
    for name in ("Rn", "RTE"):
        squares = {label: report["holdout"][name]["rmse"] ** 2 for label, report in scores.items()}
        assert np.isclose(14 * squares["pooled"], 8 * squares["first"] + 6 * squares["second"], rtol=1e-12)


def test_predict_one_impact(trained, capsys):
    _, model, _ = trained
    assert (
        cli(
            [
                "predict",
                "--radius",
                "1",
                "--velocity",
                "12",
                "--angle",
                "45",
                "--omega",
                "0",
                "--model",
                str(model),
                "--json",
            ]
        )
        == 0
    )
    values = json.loads(capsys.readouterr().out)
    assert 0 < values["Rn"] < 1 and 0 < values["RTE"] < 1 and values["in_domain"] is True


@pytest.mark.parametrize("suffix", [".csv", ".nc"])
def test_predict_batch(trained, suffix):
    folder, model, _ = trained
    table = folder / "impacts.csv"
    table.write_text("radius,velocity,angle,omega\n0.5,10,90,0\n1.0,12,45,5\n3.0,12,45,5\n")
    out = folder / f"out{suffix}"
    assert cli(["predict", "--input", str(table), "--output", str(out), "--model", str(model)]) == 0
    if suffix == ".csv":
        rows = np.genfromtxt(out, delimiter=",", names=True)
        assert len(rows) == 3 and np.all((rows["Rn"] > 0) & (rows["Rn"] < 1))
        assert list(rows["in_domain"]) == [1, 1, 0]  # radius 3 m is outside the campaign domain
    else:
        with xr.open_dataset(out) as ds:
            assert ds.sizes["impact"] == 3 and ds["Rn"].attrs["units"] == "1"
            assert ds["radius"].attrs["units"] == "m"


def test_predict_refuses_bad_input(trained, capsys):
    _, model, _ = trained
    assert cli(["predict", "--velocity", "12", "--angle", "45", "--model", str(model)]) == 2
    assert "radius" in capsys.readouterr().err
    assert cli(["predict", "--radius", "1", "--velocity", "12", "--angle", "0", "--model", str(model)]) == 2
    assert "angle" in capsys.readouterr().err


SMOKE_SIMULATE = ["simulate", "--radius", "0.3", "--velocity", "8", "--angle", "40", "--fidelity", "smoke"]


def test_simulate_takes_embankment_properties_and_refuses_bad_ones(capsys):
    assert cli([*SMOKE_SIMULATE, "--embankment", "facing_friction=30", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["facing_friction"] == 30.0 and result["support_tension_modulus"] == 1.5
    assert cli([*SMOKE_SIMULATE, "--embankment", "facing_young=-5"]) == 2
    assert "facing_young" in capsys.readouterr().err


def test_predict_refuses_another_facing_for_the_thesis_model(capsys):
    assert cli(["predict", "--radius", "1", "--velocity", "12", "--angle", "45", "--facing-friction", "30"]) != 0
    assert "facing_friction" in capsys.readouterr().err
