"""Tests of the query layer on a small surrogate fitted to analytic data (no YADE data needed)."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from rockbounce.api import Prediction, predict, rebound, resolve_model
from rockbounce.api import query
from rockbounce.api.platrock import RockbounceBounceModel
from rockbounce.api.query import rebound_in_domain
from rockbounce.runner import level_settings
from rockbounce.space import EMBANKMENT, KEPT_PROPERTIES, ParameterError
from rockbounce.surrogate import fit
from rockbounce.surrogate.scaling import domain_bounds
from rockbounce.surrogate.training import read_campaign, read_campaigns

LOW, HIGH = domain_bounds()


def plausible_outputs(X):
    """Smooth stand-ins for the DEM outputs, with realistic ranges and signs, and physical: RTE is
    the energy of the outgoing state (Rn, vt_out, omega_out), below the incoming one."""
    radius, speed, angle, omega = X.T
    normal_part = np.sin(np.radians(angle))
    rn = 1.0 / (1.0 + np.exp(0.8 + 0.04 * speed - 0.3 * radius))
    vt_ratio = 0.6 * np.cos(np.radians(angle)) + 0.003 * omega * radius
    omega_out = (0.8 * vt_ratio * speed + 0.1 * omega * radius) / radius  # towards rolling
    incoming = 1.0 + 0.4 * (omega * radius / speed) ** 2
    outgoing = (rn * normal_part) ** 2 + vt_ratio**2 + 0.4 * (omega_out * radius / speed) ** 2
    return {
        "Rn": rn,
        "RTE": outgoing / incoming,
        "vt_out_ratio": vt_ratio,
        "omega_out": omega_out,
        "force_max": 2e5 * radius**2 * speed * normal_part,
        "penetration_max": 0.05 * radius * speed * normal_part,
        "contact_duration": 0.02 * radius**0.5 + 0.001 * speed,
    }


@pytest.fixture(scope="module")
def model():
    X = LOW + (HIGH - LOW) * np.random.default_rng(11).random((30, 4))
    return fit(X, plausible_outputs(X), restarts=1, seed=0)


def random_impacts(n, rng):
    """Random 3-D impacts: unit normals, velocities toward the face, spins, radii, densities."""
    normal = rng.standard_normal((n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    toward = np.einsum("ij,ij->i", direction, normal)
    direction -= np.where(toward > 0, 2 * toward, 0.0)[:, None] * normal  # mirror those leaving the face
    speed = rng.uniform(5.0, 25.0, n)
    spin = rng.uniform(-30.0, 30.0, (n, 3))
    return direction * speed[:, None], spin, normal, rng.uniform(0.3, 2.0, n), rng.uniform(2000.0, 3000.0, n)


def kinetic_energy(v, w, radius, density):
    mass = density * 4.0 / 3.0 * np.pi * radius**3
    return 0.5 * mass * np.sum(v * v, axis=-1) + 0.5 * 0.4 * mass * radius**2 * np.sum(w * w, axis=-1)


def test_predict_broadcasts_inputs(model):
    p = predict(np.array([0.5, 1.0])[:, None], np.array([10.0, 15.0, 20.0]), 45.0, 0.0, model=model)
    assert isinstance(p, Prediction)
    for name in query.PREDICTED_OUTPUTS:
        assert p[name].shape == (2, 3) and p[f"{name}_std"].shape == (2, 3), name
    assert p.in_domain.shape == (2, 3) and p.in_domain.all()
    scalar = predict(1.0, 10.0, 30.0, 5.0, model=model)
    assert scalar.Rn.shape == () and scalar.in_domain.shape == ()
    with pytest.raises(ValueError, match="broadcast"):
        predict(np.ones(2), np.ones(3) * 10, 45.0, 0.0, model=model)


def test_scalar_inputs_take_the_float_path_with_the_array_paths_answer(model, monkeypatch):
    """predict() of four real scalars skips the array validation and answers one impact in one
    compiled call; every field must equal a batch's (the means to rounding, the stds and intervals
    to the one-query kernel's), with every option, out of the domain, at normal incidence and with
    numpy scalars too; a (1,) array gets the (1,) shape; invalid or (strict) out-of-domain scalars
    get the array path's errors."""
    monkeypatch.setattr(query, "FEW_IMPACTS", 0)  # the arrays take the numpy batch path: the reference
    cases = [
        (1.0, 10.0, 30.0, 5.0),
        (0.3, 25, 90, 0),
        (2.5, 30.0, 5.0, -40.0),
        (np.float64(1.2), np.int64(8), 60.0, 1.0),
    ]
    options = (
        {},
        {"std": False},
        {"interval": 0.9},
        {"interval": 0.95, "std": False},
        {"consistent": False},
        {"outputs": ("Rn", "Rt"), "std": False},
        {"outputs": ("RTE",), "interval": 0.5},
    )
    for case in cases:
        for option in options:
            one = predict(*case, model=model, **option)
            batch = predict(*(np.array([value, value]) for value in case), model=model, **option)
            assert set(one) == set(batch)
            for name in one:
                assert one[name].shape == (), name
                if name == "in_domain":
                    assert one[name] == batch[name][0]
                elif not name.endswith(("_std", "_lo", "_hi")):  # equal unless RTE's bound moves the state
                    np.testing.assert_allclose(one[name], batch[name][0], rtol=1e-12, err_msg=f"{name} {option}")
                else:
                    np.testing.assert_allclose(one[name], batch[name][0], rtol=1e-6, atol=1e-9, err_msg=name)
        column = predict(*(np.array([value]) for value in case), model=model)
        assert all(column[name].shape == (1,) for name in column)
    assert not predict(2.5, 30.0, 5.0, -40.0, model=model).in_domain
    with pytest.raises(ParameterError, match="radius"):
        predict(2.5, 30.0, 45.0, 0.0, model=model, strict=True)
    for bad, field in (
        ((-1.0, 10.0, 30.0, 0.0), "radius"),
        ((1.0, float("nan"), 30.0, 0.0), "velocity"),
        ((1.0, 10.0, 0.0, 0.0), "angle"),
        ((1.0, 10.0, 30.0, float("inf")), "omega"),
    ):
        with pytest.raises(ParameterError, match=field):
            predict(*bad, model=model)


def test_one_predict_is_one_compiled_call_with_the_batchs_answer_on_both_shipped_models(monkeypatch):
    """One impact of real scalars (or arrays of one value) never reaches the array path
    (``_kernels.predict_one``), on the thesis model (omega_out learnt, Gaussian intervals) and on the
    embankment model (the spin ratio, a facing, intervals banded along the speed and the normal
    speed): every field, with every option,
    inside and far outside the domain, at normal incidence and without spin, is the batch's: the
    same names in the same order, NaN where the batch's is, the means to rounding, the stds and
    intervals to the one-query triangle's."""
    rng = np.random.default_rng(23)
    options = (
        {},
        {"interval": 0.95},
        {"std": False},
        {"consistent": False},
        {"std": False, "consistent": False},
        {"interval": 0.68, "std": False},
        {"outputs": ("Rt", "RTE")},
        {"outputs": ("Rn", "Rt")},  # RTE's std not asked: its triangle read only where the state needs it
        {"outputs": ("force_max", "R_omega"), "interval": 0.9},
    )
    models = (resolve_model("thesis"), resolve_model("embankment"))
    impacts = []
    for k in range(40):
        impact = [rng.uniform(0.1, 3.0), rng.uniform(0.5, 40.0), 90.0 if k % 10 == 0 else rng.uniform(0.5, 90.0)]
        impacts.append([float(value) for value in impact] + [0.0 if k % 7 == 0 else float(rng.uniform(-60.0, 60.0))])
    facings = [{"facing_friction": float(rng.uniform(10.0, 45.0)), "facing_young": float(rng.uniform(10.0, 90.0))}]
    batches = {}
    monkeypatch.setattr(query, "FEW_IMPACTS", 0)  # the arrays take the numpy batch path: the reference
    for surrogate in models:
        facing = {} if surrogate.input_names == query.INPUT_NAMES else facings[0]
        for number, option in enumerate(options):
            batches[surrogate.input_names, number] = predict(
                *np.array(impacts).T,
                model=surrogate,
                **{name: np.full(len(impacts), v) for name, v in facing.items()},
                **option,
            )
    monkeypatch.setattr(query, "_array_inputs", None)  # the array path, were it taken, would fail
    monkeypatch.setattr(query, "_embankment_inputs", None)
    for surrogate in models:
        facing = {} if surrogate.input_names == query.INPUT_NAMES else facings[0]
        for number, option in enumerate(options):
            batch = batches[surrogate.input_names, number]
            for row, impact in enumerate(impacts):
                one = predict(*impact, model=surrogate, **facing, **option)
                assert list(one) == list(batch), option
                assert bool(one.in_domain) == bool(batch.in_domain[row])
                for name in one:
                    tolerance = 1e-12 if not name.endswith(("_std", "_lo", "_hi")) else 1e-9
                    np.testing.assert_allclose(one[name], batch[name][row], rtol=tolerance, err_msg=f"{name} {option}")
    column = predict(*(np.array([value]) for value in impacts[1]), model=models[1], **facings[0])  # (1,) arrays too
    assert all(column[name].shape == (1,) for name in column)
    assert column.Rn[0] == predict(*impacts[1], model=models[1], **facings[0]).Rn
    numpy_scalars = predict(
        np.float32(1.5), np.int64(12), np.float64(45.0), 3, model=models[1], facing_young=np.int64(60)
    )
    assert numpy_scalars.Rn == predict(1.5, 12.0, 45.0, 3.0, model=models[1], facing_young=60.0).Rn
    assert any(not predict(*impact, model=models[1], **facings[0]).in_domain for impact in impacts)
    assert any(np.isnan(predict(*impact, model=models[1]).Rt) for impact in impacts)  # normal incidence


def test_a_few_impacts_take_one_compiled_call_each_with_the_batch_paths_answer(monkeypatch):
    """Up to ``FEW_IMPACTS`` impacts, arrays of impacts and facings get one compiled call each
    (``_predict_each``; the numpy batch path is not called), above it the batch path: the same
    fields in the same shape either way, to rounding, on both shipped models and every option."""
    rng = np.random.default_rng(29)
    n = 17
    impacts = [rng.uniform(0.2, 2.5, n), rng.uniform(0.8, 35.0, n), rng.uniform(1.0, 90.0, n), rng.uniform(-40, 40, n)]
    impacts[2][:3] = 90.0
    facing = {"facing_friction": rng.uniform(12.0, 42.0, n), "support_tension_modulus": rng.uniform(0.5, 3.5, n)}
    options = ({}, {"interval": 0.9}, {"std": False}, {"consistent": False}, {"outputs": ("Rt", "R_omega")})
    for surrogate in (resolve_model("thesis"), resolve_model("embankment")):
        properties = {} if surrogate.input_names == query.INPUT_NAMES else facing
        shaped = [value.reshape(n, 1) for value in impacts] if not properties else impacts  # a column, or (n,)
        for option in options:
            monkeypatch.setattr(query, "_predict_batch", None)
            each = predict(*shaped, model=surrogate, **properties, **option)
            monkeypatch.undo()
            monkeypatch.setattr(query, "FEW_IMPACTS", n - 1)
            monkeypatch.setattr(query, "_predict_each", None)
            batch = predict(*shaped, model=surrogate, **properties, **option)
            monkeypatch.undo()
            assert list(each) == list(batch), option
            for name in each:
                assert each[name].shape == batch[name].shape == ((n,) if properties else (n, 1)), name
                tolerance = 1e-12 if not name.endswith(("_std", "_lo", "_hi")) else 1e-9
                np.testing.assert_allclose(each[name], batch[name], rtol=tolerance, err_msg=f"{name} {option}")


def test_fields_by_key_and_attribute(model):
    p = predict(1.0, 10.0, 30.0, 5.0, model=model)
    assert p.Rn is p["Rn"] and p.force_max_std is p["force_max_std"]
    assert set(p) == {*query.PREDICTED_OUTPUTS, *(f"{n}_std" for n in query.PREDICTED_OUTPUTS), "in_domain"}
    with pytest.raises(AttributeError, match="available"):
        p.Rn_typo
    with pytest.raises(KeyError):
        p["Rn_typo"]


def test_predictions_are_plausible_and_consistent(model):
    angle = np.array([20.0, 45.0, 80.0, 90.0])
    p = predict(1.0, 12.0, angle, np.array([-10.0, 0.0, 10.0, 20.0]), model=model)
    assert np.all((p.Rn > 0) & (p.Rn < 1)) and np.all((p.RTE > 0) & (p.RTE < 1))
    assert np.all(np.abs(p.vt_out_ratio) < 1) and np.all(p.force_max > 0) and np.all(p.contact_duration > 0)
    np.testing.assert_allclose(p.Rt[:3], p.vt_out_ratio[:3] / np.cos(np.radians(angle[:3])), rtol=1e-12)
    assert np.isnan(p.Rt[3]) and np.isnan(p.Rt_std[3])  # vt_in = 0 at normal incidence
    assert np.isnan(p.R_omega[1]) and np.isfinite(p.R_omega[[0, 2, 3]]).all()  # undefined for omega_in = 0
    truth = plausible_outputs(np.array([[1.0, 12.0, 45.0, 0.0]]))
    assert p.Rn[1] == pytest.approx(truth["Rn"][0], abs=0.02)
    assert np.all(p.Rn_std > 0)


def test_out_of_domain_rows_are_flagged_or_refused(model):
    radius = np.array([1.0, 3.0, 0.31])
    p = predict(radius, 10.0, np.array([45.0, 45.0, 5.0]), 0.0, model=model)
    np.testing.assert_array_equal(p.in_domain, [True, False, False])
    assert np.all(np.isfinite(p.Rn)) and np.all((p.Rn > 0) & (p.Rn < 1))
    with pytest.raises(ParameterError) as error:
        predict(radius, 10.0, 45.0, 0.0, model=model, strict=True)
    assert error.value.field == "radius" and "[0.3, 2] m" in str(error.value)
    with pytest.raises(ParameterError) as error:
        predict(1.0, 10.0, 45.0, 31.0, model=model, strict=True)
    assert error.value.field == "omega"
    assert predict(1.0, 10.0, 45.0, 30.0, model=model, strict=True).in_domain


@pytest.mark.parametrize(
    "field, arguments",
    [
        ("radius", (np.nan, 10.0, 45.0, 0.0)),
        ("radius", (-1.0, 10.0, 45.0, 0.0)),
        ("velocity", (1.0, [10.0, 0.0], 45.0, 0.0)),
        ("angle", (1.0, 10.0, 0.0, 0.0)),
        ("angle", (1.0, 10.0, 95.0, 0.0)),
        ("angle", (1.0, 10.0, np.nan, 0.0)),
        ("omega", (1.0, 10.0, 45.0, np.inf)),
        ("radius", ("big", 10.0, 45.0, 0.0)),
    ],
)
def test_invalid_inputs_raise_naming_the_field(model, field, arguments):
    with pytest.raises(ParameterError) as error:
        predict(*arguments, model=model)
    assert error.value.field == field and field in str(error.value)


def test_default_model_is_loaded_once_or_explained(model, tmp_path, monkeypatch):
    monkeypatch.setattr(query, "default_model_path", lambda: tmp_path / "absent.nc")
    with pytest.raises(FileNotFoundError, match="rockbounce train runs.h5 -o model.nc"):
        predict(1.0, 10.0, 45.0, 0.0)
    path = tmp_path / "model.nc"
    model.save(path)
    monkeypatch.setattr(query, "default_model_path", lambda: path)
    assert resolve_model(None) is resolve_model(None)
    by_default, by_path, by_object = (predict(1.0, 10.0, 45.0, 3.0, model=m) for m in (None, path, model))
    assert by_default.Rn == by_path.Rn == by_object.Rn
    first = resolve_model(None)
    modified = path.stat().st_mtime_ns + 10**9
    os.utime(path, ns=(modified, modified))  # a retrained file: reloaded, not the cached one
    assert resolve_model(None) is not first


def test_shipped_models_by_name(monkeypatch, tmp_path, model):
    """``model="thesis"`` is the shipped default; a name whose file is absent says where it looked."""
    from rockbounce.api.query import SHIPPED_MODELS, shipped_model_path

    assert resolve_model("thesis") is resolve_model(None)
    assert set(SHIPPED_MODELS) == {"thesis", "embankment"}
    assert shipped_model_path("embankment").name == SHIPPED_MODELS["embankment"]
    monkeypatch.setitem(query._SHIPPED_PATHS, "embankment", tmp_path / "absent.nc")
    with pytest.raises(FileNotFoundError, match="absent.nc"):
        predict(1.0, 10.0, 45.0, 0.0, model="embankment")


def test_the_shipped_model_is_trained_on_the_shipped_campaigns_at_the_uniform_level():
    """rockbounce/data/model.nc loads (its file format is the current one), holds the runs of
    cli.SHIPPED_TRAINING (the training campaign, then its grid-shifted replicates: each one an
    impact of the training campaign), and those ran at lean-uniform, the default when they ran
    (recorded as "lean", before the graded membrane; the replicates with the grid shifted)."""
    from rockbounce.runner.fidelity import recorded_settings

    from rockbounce.cli import SHIPPED_TRAINING

    root = Path(__file__).resolve().parents[1]
    X, _, provenances = read_campaigns([root / path for path in SHIPPED_TRAINING])
    model = resolve_model(query.default_model_path())
    assert np.array_equal(model.inputs, X) and model.provenance["runs_ok"] == len(X)
    train, replicates = provenances
    Xt = X[: train["runs_ok"]]
    assert (X[train["runs_ok"] :, None, :] == Xt[None, :, :]).all(axis=2).any(axis=1).all()
    assert len(model.processes["Rn"].x) == len(Xt)
    for campaign, recorded in zip(provenances, model.provenance["campaigns"]):
        assert recorded["runs_ok"] == campaign["runs_ok"]
        fidelity = json.loads(campaign["fidelity"])
        settings = {
            key: value
            for key, value in recorded_settings(fidelity["settings"]).items()
            if not key.startswith("grid_shift")
        }
        uniform = {
            key: value for key, value in level_settings("lean-uniform").items() if not key.startswith("grid_shift")
        }
        assert fidelity["name"] == "lean" and settings == uniform
    assert recorded_settings(json.loads(train["fidelity"])["settings"]) == level_settings("lean-uniform")
    p = predict(1.0, 12.0, 45.0, 0.0, model=model)
    assert 0.0 < p.Rn < 1.0 and 0.0 < p.RTE < 1.0 and p.in_domain


def test_the_shipped_holdouts_are_independent_of_the_training_runs_and_at_the_same_level():
    """The held-out campaigns ``rockbounce validate`` scores by default: their own hypercube seeds,
    no training impact among them, and the training campaign's fidelity."""
    from rockbounce.cli import SHIPPED_HOLDOUTS

    root = Path(__file__).resolve().parents[1]
    X, _, train = read_campaign(root / "data" / "campaign_train.nc")
    seeds = [json.loads(train["campaign_attrs"]["design_seeds"])[0]]
    for path in SHIPPED_HOLDOUTS:
        Xh, _, holdout = read_campaign(root / path)
        assert len(Xh) >= 40 and holdout["fidelity"] == train["fidelity"]
        seed = json.loads(holdout["campaign_attrs"]["design_seeds"])[0]
        assert seed not in seeds
        seeds.append(seed)
        assert not (Xh[:, None, :] == X[None, :, :]).all(axis=2).any()


def test_rebound_at_exact_normal_incidence(model):
    v_out, omega_out = rebound([0.0, 0.0, -10.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0, model=model)
    assert v_out.shape == omega_out.shape == (3,)
    assert np.all(np.isfinite(v_out)) and np.all(np.isfinite(omega_out))
    assert v_out[2] > 0.0
    tilted = np.array([0.0, 0.6, 0.8])
    v_out, omega_out = rebound(-12.0 * tilted, [5.0, 0.0, 0.0], tilted, 0.5, model=model)
    assert np.all(np.isfinite(v_out)) and np.all(np.isfinite(omega_out)) and v_out @ tilted > 0.0


def test_rebound_matches_predict_in_the_face_frame(model):
    angle = np.radians(35.0)
    speed, spin = 15.0, 8.0
    v_in = speed * np.array([np.cos(angle), 0.0, -np.sin(angle)])  # t = +x, n = +z, n x t = +y
    v_out, omega_out = rebound(v_in, [0.0, spin, 2.0], [0.0, 0.0, 1.0], 1.2, model=model)
    p = predict(1.2, speed, 35.0, spin, model=model)
    assert v_out[1] == 0.0
    assert v_out[2] / v_out[0] == pytest.approx(p.Rn * speed * np.sin(angle) / (p.vt_out_ratio * speed), rel=1e-9)
    assert omega_out[1] / omega_out[2] == pytest.approx(p.omega_out / 2.0, rel=1e-9)  # spin about n kept, same factor


@pytest.mark.parametrize("shipped", [False, True], ids=["fitted", "embankment"])
def test_rebound_never_gains_energy_and_leaves_the_face(model, shipped):
    """Also with the shipped embankment model, whose draws follow its residuals' heavy tails."""
    rng = np.random.default_rng(12)
    v_in, omega_in, normal, radius, density = random_impacts(10_000, rng)
    for draws in (None, np.random.default_rng(5)):
        v_out, omega_out = rebound(
            v_in, omega_in, normal, radius, density, model="embankment" if shipped else model, rng=draws
        )
        assert v_out.shape == omega_out.shape == (10_000, 3)
        assert np.all(np.isfinite(v_out)) and np.all(np.isfinite(omega_out))
        assert np.all(np.einsum("ij,ij->i", v_out, normal) > 0.0)
        energy_in = kinetic_energy(v_in, omega_in, radius, density)
        energy_out = kinetic_energy(v_out, omega_out, radius, density)
        assert np.all(energy_out <= energy_in * (1.0 + 1e-12))


def test_energy_cap_scales_down_a_too_bouncy_surrogate():
    X = LOW + (HIGH - LOW) * np.random.default_rng(14).random((30, 4))
    u = (X - LOW) / (HIGH - LOW)
    bouncy = fit(
        X,
        {"Rn": 0.9 + 0.05 * u[:, 0], "vt_out_ratio": 0.8 + 0.1 * u[:, 1], "omega_out": 3.0 * X[:, 3] + 20.0},
        restarts=1,
    )
    v_in, omega_in, normal, radius, density = random_impacts(2000, np.random.default_rng(15))
    v_out, omega_out = rebound(v_in, omega_in, normal, radius, density, model=bouncy)
    ratio = kinetic_energy(v_out, omega_out, radius, density) / kinetic_energy(v_in, omega_in, radius, density)
    capped = np.abs(ratio - 1.0) < 1e-12
    assert np.all(ratio <= 1.0 + 1e-12) and capped.mean() > 0.5
    assert np.all(np.einsum("ij,ij->i", v_out, normal) > 0.0)


def test_rebound_sampling_is_reproducible_and_random(model):
    v_in, omega_in, normal, radius, density = random_impacts(50, np.random.default_rng(13))
    first = rebound(v_in, omega_in, normal, radius, model=model, rng=np.random.default_rng(42))
    second = rebound(v_in, omega_in, normal, radius, model=model, rng=np.random.default_rng(42))
    median = rebound(v_in, omega_in, normal, radius, model=model)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert not np.allclose(first[0], median[0])


def test_rebound_broadcasts_shared_normal_and_radius(model):
    v_in = np.array([[[3.0, 0.0, -10.0]], [[0.0, 4.0, -8.0]]])  # (2, 1, 3)
    v_out, omega_out = rebound(v_in, np.zeros(3), [0.0, 0.0, 1.0], np.array([0.5, 1.0, 1.5]), model=model)
    assert v_out.shape == omega_out.shape == (2, 3, 3)


@pytest.mark.parametrize(
    "field, arguments",
    [
        ("normal", ([0.0, 0.0, -10.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.1], 1.0)),
        ("normal", ([0.0, 0.0, -10.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 1.0)),
        ("normal", ([0.0, 0.0, -10.0], [0.0, 0.0, 0.0], [0.0, 1.0], 1.0)),
        ("v_in", ([0.0, -10.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0)),
        ("v_in", ([1.0, 0.0, 10.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0)),
        ("v_in", ([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0)),
        ("v_in", ([np.nan, 0.0, -1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0)),
        ("omega_in", ([0.0, 0.0, -10.0], 5.0, [0.0, 0.0, 1.0], 1.0)),
        ("radius", ([0.0, 0.0, -10.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], -1.0)),
    ],
)
def test_rebound_refuses_bad_vectors(model, field, arguments):
    with pytest.raises(ParameterError) as error:
        rebound(*arguments, model=model)
    assert error.value.field == field


def test_rebound_refuses_shapes_that_do_not_broadcast(model):
    with pytest.raises(ValueError, match="broadcast"):
        rebound(np.tile([0.0, 0.0, -10.0], (2, 1)), np.zeros((3, 3)), [0.0, 0.0, 1.0], 1.0, model=model)


class MinimalRock:
    """The attributes PlatRock's 3-D bounce models use on a rock."""

    def __init__(self, vel, angVel, radius, density=None, mass=None):
        self.vel, self.angVel, self.radius = np.array(vel, float), np.array(angVel, float), radius
        if density is not None:
            self.density = density
        if mass is not None:
            self.mass = mass


class MinimalFace:
    def __init__(self, normal):
        self.normal = np.array(normal, float)


def test_platrock_bounce_model_sets_the_rebound_of_the_rock(model):
    bounce = RockbounceBounceModel.using(model)()
    rock = MinimalRock([4.0, 0.0, -10.0], [0.0, 3.0, 0.0], 0.8, density=2650.0)
    face = MinimalFace([0.0, 0.0, 1.0])
    expected = rebound(rock.vel.copy(), rock.angVel.copy(), face.normal, 0.8, density=2650.0, model=model)
    bounce.run(rock, face)
    np.testing.assert_array_equal(rock.vel, expected[0])
    np.testing.assert_array_equal(rock.angVel, expected[1])
    np.testing.assert_array_equal(bounce.updated_normal, face.normal)
    assert bounce.impacts == 1 and bounce.out_of_domain_impacts == 0
    without_density = MinimalRock([4.0, 0.0, -10.0], [0.0, 3.0, 0.0], 0.8)  # the default density
    RockbounceBounceModel.using(model)().run(without_density, face)
    np.testing.assert_allclose(without_density.vel, expected[0], rtol=1e-12)


def test_predict_computes_only_the_outputs_asked_for(model):
    everything = predict([0.5, 1.5], 12.0, 40.0, 5.0, model=model)
    some = predict([0.5, 1.5], 12.0, 40.0, 5.0, model=model, outputs=("Rt", "RTE"))
    assert set(some) == {"Rt", "Rt_std", "RTE", "RTE_std", "in_domain"}
    for name in ("Rt", "Rt_std", "RTE", "RTE_std"):
        np.testing.assert_array_equal(some[name], everything[name])
    with pytest.raises(ParameterError, match="outputs='Rx'.*names among"):
        predict(1.0, 12.0, 40.0, 0.0, model=model, outputs=["Rn", "Rx"])
    with pytest.raises(ParameterError, match="outputs"):
        predict(1.0, 12.0, 40.0, 0.0, model=model, outputs=[])


@pytest.mark.parametrize("consistent", [True, False])
def test_predict_without_std_gives_the_same_means_and_no_stds(model, consistent, monkeypatch):
    monkeypatch.setattr(query, "FEW_IMPACTS", 0)  # the arrays take the numpy batch path: the reference
    rng = np.random.default_rng(31)
    X = LOW + (HIGH - LOW) * rng.random((40, 4))
    for rows in (X, X[:1]):  # a batch, and one impact
        full = predict(*rows.T, model=model, consistent=consistent)
        means = predict(*rows.T, model=model, consistent=consistent, std=False)
        assert set(means) == {name for name in full if not name.endswith("_std")}
        for name in means:
            np.testing.assert_allclose(means[name], full[name], rtol=1e-12, atol=1e-14, err_msg=name)
    # one impact at a time, states that clamp and states that do not: the batch's means
    batch = predict(*X.T, model=model, consistent=consistent, std=False)
    for row, impact in enumerate(X):
        one = predict(*impact, model=model, consistent=consistent, std=False)
        for name in one:
            np.testing.assert_allclose(one[name], batch[name][row], rtol=1e-12, atol=1e-14, err_msg=name)
    # a few outputs with their intervals: the state's other components are computed, not returned
    with_interval = predict(*X.T, model=model, std=False, interval=0.95, outputs=("Rn", "RTE"), consistent=consistent)
    assert set(with_interval) == {"Rn", "Rn_lo", "Rn_hi", "RTE", "RTE_lo", "RTE_hi", "in_domain"}
    full = predict(*X.T, model=model, interval=0.95, consistent=consistent)
    for name in with_interval:
        np.testing.assert_allclose(with_interval[name], full[name], rtol=1e-12, atol=1e-14, err_msg=name)


def test_one_impact_takes_the_plain_float_path_with_the_same_answer(model):
    """rebound() of a single (3,) impact skips numpy's per-call cost; it must agree with the
    array path (the same impact given as a (1, 3) batch) to rounding (the GP amplifies input rounding
    to ~1e-12), normal incidence included."""
    rng = np.random.default_rng(5)
    normal = np.array([0.3, 0.9, -0.1])
    normal /= np.linalg.norm(normal)
    cases = [
        (np.array([4.0, -11.0, 2.0]), np.array([0.5, -3.0, 7.0]), normal, 0.8),
        (-9.0 * normal, np.zeros(3), normal, 1.5),  # exactly normal
        ([8.0, -9.0, 0.0], (0.0, 0.0, 12.0), [0.0, 1.0, 0.0], 1),
    ]  # lists, tuples, an int radius
    for _ in range(20):
        v = rng.normal(size=3) * 10.0
        v -= (max(v @ normal, 0.0) + 1.0) * normal  # toward the face
        cases.append((v, rng.normal(size=3) * 10.0, normal, float(rng.uniform(0.3, 2.0))))
    for v_in, omega_in, n, radius in cases:
        v_one, w_one = rebound(v_in, omega_in, n, radius, model=model)
        v_batch, w_batch = rebound(
            np.atleast_2d(v_in), np.atleast_2d(omega_in), np.atleast_2d(n), [radius], model=model
        )
        assert v_one.shape == w_one.shape == (3,)
        np.testing.assert_allclose(v_one, v_batch[0], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(w_one, w_batch[0], rtol=1e-10, atol=1e-10)
        v_one, w_one = rebound(v_in, omega_in, n, radius, model=model, rng=np.random.default_rng(3))
        v_batch, w_batch = rebound(
            np.atleast_2d(v_in),
            np.atleast_2d(omega_in),
            np.atleast_2d(n),
            [radius],
            model=model,
            rng=np.random.default_rng(3),
        )  # the same seeded draws
        np.testing.assert_allclose(v_one, v_batch[0], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(w_one, w_batch[0], rtol=1e-10, atol=1e-10)
    with pytest.raises(ParameterError, match="v_in"):  # invalid single impacts get the array path's errors
        rebound([1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 1.0, model=model)
    with pytest.raises(ParameterError, match="density"):
        rebound([1.0, -1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 1.0, density=1e6, model=model)


def _face_frame_impact(speed, angle):
    """v_in toward the face z = 0 at ``angle`` to it, moving along +x: t = x, the rolling axis n x t = y."""
    return np.array([speed * np.cos(np.radians(angle)), 0.0, -speed * np.sin(np.radians(angle))])


def test_rebound_clamps_out_of_domain_impacts_to_a_similar_one_inside(model):
    radius, angle = 1.0, 45.0
    slow = _face_frame_impact(2.0, angle)  # below the domain's 5 m/s; spin 0.75 of rolling
    spin = 0.75 * 2.0 / radius
    v_out, w_out, inside = rebound_in_domain(
        slow, [0.0, spin, 0.0], [0.0, 0.0, 1.0], radius, model=model, out_of_domain="clamp"
    )
    assert inside.tolist() == [True, False, True, True]
    # the coefficients of the impact at 5 m/s with the same spin relative to rolling, 0.75 * 5 / R
    similar = predict(radius, 5.0, angle, 0.75 * 5.0 / radius, model=model)
    normal_speed = 2.0 * np.sin(np.radians(angle))
    expected_ratio = similar.Rn * normal_speed / (similar.omega_out * 2.0 / 5.0)  # one energy cap scales both
    assert v_out[2] / w_out[1] == pytest.approx(float(expected_ratio), rel=1e-9)
    inside_impact = _face_frame_impact(12.0, angle)
    for policy in ("clamp", "error"):  # inside the domain every policy answers as extrapolation does
        np.testing.assert_array_equal(
            rebound(inside_impact, [0.0, 3.0, 0.0], [0.0, 0.0, 1.0], radius, model=model, out_of_domain=policy)[0],
            rebound(inside_impact, [0.0, 3.0, 0.0], [0.0, 0.0, 1.0], radius, model=model)[0],
        )


def test_rebound_error_policy_names_the_input_outside_the_domain(model):
    with pytest.raises(ParameterError) as error:
        rebound(
            _face_frame_impact(2.0, 45.0), [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0, model=model, out_of_domain="error"
        )
    assert error.value.field == "velocity" and "trained domain" in str(error.value)
    # the error takes no draw from the generator (one impact, and a batch with one outside); inside
    # the domain, the policy draws as "extrapolate" does
    inside, outside, normal = _face_frame_impact(12.0, 45.0), _face_frame_impact(2.0, 45.0), [0.0, 0.0, 1.0]
    for v_in in (outside, np.stack([inside, outside])):
        rng = np.random.default_rng(4)
        with pytest.raises(ParameterError, match="velocity"):
            rebound(v_in, np.zeros_like(v_in), normal, 1.0, model=model, rng=rng, out_of_domain="error")
        assert rng.standard_normal() == np.random.default_rng(4).standard_normal()
    for v_in in (inside, np.stack([inside, inside * 1.1])):
        drawn = [
            rebound(v_in, np.zeros_like(v_in), normal, 1.0, model=model, rng=np.random.default_rng(5), out_of_domain=p)
            for p in ("error", "extrapolate")
        ]
        np.testing.assert_array_equal(drawn[0][0], drawn[1][0])
        np.testing.assert_array_equal(drawn[0][1], drawn[1][1])
    with pytest.raises(ParameterError) as error:
        rebound(
            _face_frame_impact(12.0, 45.0), [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0, model=model, out_of_domain="nearest"
        )
    assert error.value.field == "out_of_domain"


def test_the_query_path_loads_neither_jax_nor_xarray():
    """predict, rebound and the PlatRock adapter need numpy, scipy, h5py and the compiled kernels only."""
    import subprocess
    import sys

    code = (
        "import sys, rockbounce, rockbounce.api.platrock\n"
        "rockbounce.predict(1.0, 12.0, 45.0, 0.0)\n"
        "rockbounce.rebound([3.0, 0.0, -9.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], 0.5)\n"
        "print(sorted(name for name in ('jax', 'xarray', 'h5netcdf', 'dask', 'matplotlib') if name in sys.modules))"
    )
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert loaded.strip() == "[]"


def test_predict_returns_the_models_own_interval(model):
    p = predict([0.5, 1.5], 12.0, [40.0, 90.0], 5.0, model=model, interval=0.95, consistent=False)
    bounds = model.predict_intervals(np.array([[0.5, 12.0, 40.0, 5.0], [1.5, 12.0, 90.0, 5.0]]), (0.95,))
    for name in ("Rn", "RTE", "vt_out_ratio"):
        np.testing.assert_allclose(p[f"{name}_lo"], bounds[name][0.95][0], rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(p[f"{name}_hi"], bounds[name][0.95][1], rtol=1e-12, atol=1e-13)
        assert np.all((p[f"{name}_lo"] <= p[name]) & (p[name] <= p[f"{name}_hi"]))
    assert np.isfinite(p.Rt_lo[0]) and np.isnan(p.Rt_lo[1]) and np.isnan(p.Rt_hi[1])  # normal incidence
    assert "Rn_lo" not in predict(0.5, 12.0, 40.0, 5.0, model=model)
    for bad in (0.0, 1.0, 95, "0.95"):
        with pytest.raises(ParameterError) as error:
            predict(0.5, 12.0, 40.0, 5.0, model=model, interval=bad)
        assert error.value.field == "interval"


def test_predict_returns_one_physical_rebound_whose_energy_is_its_rte(model):
    from rockbounce.surrogate.consistency import component_energy, incoming_energy

    rng = np.random.default_rng(21)
    X = np.column_stack(
        [
            rng.uniform(0.1, 3.0, 400),
            rng.uniform(1.0, 35.0, 400),
            rng.uniform(5.0, 90.0, 400),
            rng.uniform(-60.0, 60.0, 400),
        ]
    )  # inside the domain and beyond it
    p = predict(*X.T, model=model, interval=0.95)
    energy = component_energy(X, p.Rn, p.vt_out_ratio, p.omega_out) / incoming_energy(X)
    np.testing.assert_allclose(p.RTE, energy, rtol=1e-12)
    assert np.all(p.RTE < 1.0)
    assert np.all((p.RTE_lo <= p.RTE) & (p.RTE <= p.RTE_hi)) and np.all(p.RTE_std >= 0.0)
    shipped = predict(*X[p.in_domain].T)  # a model whose RTE and components agree: they rarely meet the bound
    assert np.mean(shipped.RTE_std > 0.0) > 0.9
    for name in ("Rn", "vt_out_ratio", "omega_out"):
        assert np.all((p[f"{name}_lo"] <= p[name]) & (p[name] <= p[f"{name}_hi"]))
    independent = predict(*X.T, model=model, consistent=False)
    independent_energy = component_energy(
        X, independent.Rn, independent.vt_out_ratio, independent.omega_out
    ) / incoming_energy(X)
    assert np.max(np.abs(independent_energy - independent.RTE)) > 0.01  # what the construction fixes
    single = predict(*X[0], model=model, interval=0.95)  # one query: the same state
    for name in ("Rn", "RTE", "RTE_lo", "omega_out"):
        assert float(single[name]) == pytest.approx(float(p[name][0]), rel=1e-9)


@pytest.fixture(scope="module")
def embankment_model():
    """A model of the embankment domain: the outputs above, Rn lowered by the facing's friction."""
    from rockbounce.space import EMBANKMENT_DOMAIN

    names = tuple(EMBANKMENT_DOMAIN)
    low, high = domain_bounds(names)
    E = low + (high - low) * np.random.default_rng(12).random((40, len(names)))
    impact = np.column_stack([E[:, 0], E[:, 1], E[:, 2], E[:, 3] * E[:, 1] / E[:, 0]])
    outputs = plausible_outputs(impact)
    outputs["Rn"] = outputs["Rn"] * (1.2 - 0.01 * E[:, 4])
    keep = {name: outputs[name] for name in ("Rn", "vt_out_ratio", "omega_out")}
    return fit(E, keep, restarts=1, seed=0, input_names=names)


def test_a_model_of_the_embankment_domain_takes_the_properties_as_keywords(embankment_model):
    m = embankment_model
    impact = dict(radius=1.0, velocity=np.array([5.0, 12.0]), angle=45.0, omega=3.0)
    p = predict(**impact, model=m, facing_friction=np.array([[18.0], [35.0]]), consistent=False)
    assert p.Rn.shape == (2, 2) and p.in_domain.all()
    queries = np.array([[1.0, v, 45.0, 3.0 / v, friction, 40.0, 1.5] for friction in (18.0, 35.0) for v in (5.0, 12.0)])
    np.testing.assert_allclose(p.Rn.ravel(), m.predict(queries, ["Rn"])["Rn"][0], rtol=1e-12)
    assert (p.Rn[0] != p.Rn[1]).all()  # the friction reached the model
    defaults = predict(**impact, model=m, consistent=False)
    np.testing.assert_array_equal(
        defaults.Rn,
        predict(
            **impact, model=m, facing_friction=20.0, facing_young=40.0, support_tension_modulus=1.5, consistent=False
        ).Rn,
    )
    slow = predict(1.0, 1.0, 45.0, 0.0, model=m)  # inside the embankment domain, outside the thesis'
    assert bool(slow.in_domain)


def test_embankment_properties_out_of_range_are_flagged_or_refused(embankment_model):
    m = embankment_model
    outside = predict(1.0, 12.0, 45.0, 0.0, model=m, facing_friction=np.array([30.0, 50.0]))
    assert outside.in_domain.tolist() == [True, False]
    with pytest.raises(ParameterError, match="facing_friction"):
        predict(1.0, 12.0, 45.0, 0.0, model=m, facing_friction=50.0, strict=True)
    with pytest.raises(ParameterError, match="spin_ratio"):  # 1.6 x rolling
        predict(1.0, 10.0, 45.0, 16.0, model=m, strict=True)
    with pytest.raises(ParameterError, match="facing_young"):
        predict(1.0, 12.0, 45.0, 0.0, model=m, facing_young=float("nan"))


def test_a_model_of_the_thesis_embankment_refuses_another_facing(model):
    assert (
        predict(1.0, 12.0, 45.0, 0.0, model=model, facing_friction=20.0).Rn
        == predict(1.0, 12.0, 45.0, 0.0, model=model).Rn
    )
    with pytest.raises(ParameterError, match="facing_friction"):
        predict(1.0, 12.0, 45.0, 0.0, model=model, facing_friction=30.0)


def test_rebound_on_an_embankment_model_matches_predict_and_takes_the_properties(embankment_model):
    m = embankment_model
    angle = np.radians(35.0)
    speed, spin = 15.0, 8.0
    v_in = speed * np.array([np.cos(angle), 0.0, -np.sin(angle)])  # t = +x, n = +z, n x t = +y
    for friction in (18.0, 35.0):
        v_out, omega_out = rebound(v_in, [0.0, spin, 0.0], [0.0, 0.0, 1.0], 1.2, model=m, facing_friction=friction)
        p = predict(1.2, speed, 35.0, spin, model=m, facing_friction=friction)
        assert v_out[2] / v_out[0] == pytest.approx(p.Rn * np.sin(angle) / p.vt_out_ratio, rel=1e-9)
    frictions = np.array([18.0, 35.0, 50.0])
    v_out, _, inside = rebound_in_domain(
        np.tile(v_in, (3, 1)), [0.0, spin, 0.0], [0.0, 0.0, 1.0], 1.2, model=m, facing_friction=frictions
    )
    assert inside.shape == (3, len(m.input_names))
    assert inside[:, m.input_names.index("facing_friction")].tolist() == [True, True, False]
    clamped, _ = rebound(
        v_in, [0.0, spin, 0.0], [0.0, 0.0, 1.0], 1.2, model=m, facing_friction=50.0, out_of_domain="clamp"
    )
    at_edge, _ = rebound(v_in, [0.0, spin, 0.0], [0.0, 0.0, 1.0], 1.2, model=m, facing_friction=40.0)
    np.testing.assert_allclose(clamped, at_edge, rtol=1e-12)
    with pytest.raises(ParameterError, match="facing_friction"):
        rebound(v_in, [0.0, spin, 0.0], [0.0, 0.0, 1.0], 1.2, model=m, facing_friction=50.0, out_of_domain="error")
    with pytest.raises(ParameterError, match="facing_stiffness"):
        rebound(v_in, [0.0, spin, 0.0], [0.0, 0.0, 1.0], 1.2, model=m, facing_stiffness=1.0)


def test_platrock_elements_carry_the_embankment_properties(model, embankment_model):
    rock = MinimalRock([4.0, 0.0, -10.0], [0.0, 3.0, 0.0], 0.8, density=2650.0)
    face = MinimalFace([0.0, 0.0, 1.0])
    face.facing_friction = 32.0
    bounce = RockbounceBounceModel.using(embankment_model)()
    expected = rebound(
        rock.vel.copy(), rock.angVel.copy(), face.normal, 0.8, model=embankment_model, facing_friction=32.0
    )
    bounce.run(rock, face)
    np.testing.assert_array_equal(rock.vel, expected[0])
    assert set(bounce.summary()["out_of_domain_by_input"]) == set(embankment_model.input_names)
    with pytest.raises(ParameterError, match="facing_friction"):  # the thesis model knows one facing
        RockbounceBounceModel.using(model)().run(MinimalRock([4.0, 0.0, -10.0], [0.0, 3.0, 0.0], 0.8), face)


def test_a_model_of_the_embankment_domain_validates_against_its_baselines(embankment_model):
    from rockbounce.surrogate import validate

    m = embankment_model
    report = validate(
        m, m.inputs, m.training_outputs, m.inputs[:10], {k: v[:10] for k, v in m.training_outputs.items()}, k=2
    )
    assert report["n_holdout"] == 10 and set(report["kfold"]) == set(m.learnt_outputs)
    assert report["baselines"]["nearest"]["Rn"]["rmse"] == 0.0  # its own training impacts


def test_one_impact_on_an_embankment_model_takes_the_float_path_with_the_array_paths_answer(
    embankment_model, monkeypatch
):
    """Scalars (impact and properties, numpy scalars too) skip the array validation with the numpy
    batch path's answer (to rounding), outside the domain as well; a non-finite property or
    (strict) a spin outside the trained ratio still gets the array path's error naming it."""
    monkeypatch.setattr(query, "FEW_IMPACTS", 0)  # the arrays take the numpy batch path: the reference
    cases = [
        ((1.0, 10.0, 30.0, 5.0), {}),
        ((0.5, 3.0, 80.0, -2.0), {"facing_friction": 22.0, "support_tension_modulus": np.float64(2.5)}),
        ((2.5, 35.0, 5.0, 40.0), {"facing_young": 90.0}),
    ]
    for impact, properties in cases:
        one = predict(*impact, model=embankment_model, **properties)
        batch = predict(
            *(np.array([value, value]) for value in impact),
            model=embankment_model,
            **{name: np.array([value, value]) for name, value in properties.items()},
        )
        assert set(one) == set(batch)
        for name in one:
            assert one[name].shape == (), name
            tolerance = 1e-12 if not name.endswith(("_std", "_lo", "_hi")) else 1e-9
            np.testing.assert_allclose(one[name], batch[name][0], rtol=tolerance, err_msg=name)
    assert not predict(2.5, 35.0, 5.0, 40.0, model=embankment_model).in_domain
    with pytest.raises(ParameterError, match="facing_young"):
        predict(1.0, 10.0, 30.0, 5.0, model=embankment_model, facing_young=float("nan"))
    with pytest.raises(ParameterError, match="spin_ratio"):
        predict(0.5, 2.0, 45.0, 10.0, model=embankment_model, strict=True)


def test_one_rebound_on_an_embankment_model_takes_the_float_path_with_the_array_paths_answer(embankment_model):
    rng = np.random.default_rng(41)
    v_in, spin, normal, radius, _ = random_impacts(6, rng)
    frictions = rng.uniform(10.0, 45.0, 6)  # some outside the trained 15-40 degrees
    for policy in ("extrapolate", "clamp"):
        batch_v, batch_w, batch_inside = rebound_in_domain(
            v_in, spin, normal, radius, model=embankment_model, facing_friction=frictions, out_of_domain=policy
        )
        for i in range(6):
            one_v, one_w, one_inside = rebound_in_domain(
                v_in[i].tolist(),
                spin[i].tolist(),
                normal[i].tolist(),
                float(radius[i]),
                model=embankment_model,
                facing_friction=float(frictions[i]),
                out_of_domain=policy,
            )
            np.testing.assert_allclose(one_v, batch_v[i], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(one_w, batch_w[i], rtol=1e-12, atol=1e-12)
            np.testing.assert_array_equal(one_inside, batch_inside[i])


def reference_rebound(surrogate, v_in, omega_in, normal, radius, density, properties, policy, rng=None):
    """One rebound as ``rebound``'s docstring defines it, built here in numpy from ``predict``'s
    consistent state (an implementation independent of the compiled one): the face frame, the
    model's inputs clamped (the spin relative to rolling kept, then clipped) under ``"clamp"``,
    v_out = Rn |vn| n + vt_out_ratio |v| t, omega_out about n x t plus the rest of omega_in, the
    energy cap; with ``rng``, the components drawn by ``Surrogate.sample`` and their energy kept
    inside RTE's 95 % interval (``consistency.bounded_state``).  Returns (v_out, omega_out, the
    consistent factor k)."""
    vn = v_in @ normal
    tangential = v_in - vn * normal
    speed, vt = np.linalg.norm(v_in), np.linalg.norm(tangential)
    if vt > query.NORMAL_INCIDENCE_TOLERANCE * speed:
        t = tangential / vt
    else:
        t = np.eye(3)[np.argmin(np.abs(normal))]
        t = t - (t @ normal) * normal
        t, vt = t / np.linalg.norm(t), 0.0
    axis = np.cross(normal, t)
    spin = omega_in @ axis
    names = surrogate.input_names
    row = {"radius": radius, "velocity": speed, "angle": np.degrees(np.arctan2(-vn, vt))}
    row["omega" if "omega" in names else "spin_ratio"] = spin if "omega" in names else spin * radius / speed
    row.update({key: properties.get(key, EMBANKMENT[key].default) for key in names if key in KEPT_PROPERTIES})
    x = np.array([row[key] for key in names])
    spin_scale = 1.0
    low, high = surrogate.domain_low, surrogate.domain_high
    if policy == "clamp" and not np.all((x >= low) & (x <= high)):
        clamped = np.clip(x, low, high)
        r, v = names.index("radius"), names.index("velocity")
        if "omega" in names:
            k = names.index("omega")
            clamped[k] = np.clip(x[k] * x[r] / x[v] * clamped[v] / clamped[r], low[k], high[k])
        spin_scale = (x[v] / x[r]) / (clamped[v] / clamped[r])
        x = clamped
    point = dict(zip(names, x))
    omega = point["omega"] if "omega" in names else point["spin_ratio"] * point["velocity"] / point["radius"]
    facing = {key: point[key] for key in names if key in KEPT_PROPERTIES}
    outputs = ("Rn", "vt_out_ratio", "omega_out")
    state = predict(point["radius"], point["velocity"], point["angle"], omega, model=surrogate, std=False, **facing)
    alone = predict(
        point["radius"],
        point["velocity"],
        point["angle"],
        omega,
        model=surrogate,
        std=False,
        consistent=False,
        **facing,
    )
    rn, ratio, omega_out = (float(state[key]) for key in outputs)
    factor = rn / float(alone["Rn"])
    if rng is not None:
        from rockbounce.surrogate.consistency import bounded_state

        draws = surrogate.sample(x[None], outputs, rng)
        low, high = surrogate.predict_intervals(x[None], (0.95,), ("RTE",))["RTE"][0.95]
        impact = np.array([[point["radius"], point["velocity"], point["angle"], omega]])
        factor = float(bounded_state(impact, *(draws[key] for key in outputs), low, high)[0][0])
        rn, ratio, omega_out = (float(draws[key][0]) * factor for key in outputs)
    v_out = rn * -vn * normal + ratio * speed * t
    w_out = omega_out * spin_scale * axis + (omega_in - spin * axis)
    kept = kinetic_energy(v_in, omega_in, radius, density) / kinetic_energy(v_out, w_out, radius, density)
    cap = np.sqrt(min(1.0, kept))
    return v_out * cap, w_out * cap, factor


@pytest.mark.parametrize("name", ["thesis", "embankment"])
def test_one_rebound_is_predicts_consistent_state_in_the_face_frame(name):
    """``rebound`` of one impact and of a batch (one compiled core: the face frame, the model's
    inputs, clamping, the components, their energy inside RTE's banded interval, the energy cap)
    against the same rebound built in numpy from ``predict``'s consistent state, on both shipped
    models, under both policies, inside and outside the domain (slow, fast, spinning, at normal
    incidence), on impacts where RTE's interval moves the state (its triangle read) and where it
    does not; and a seeded draw, one impact's and a batch of one's, is the one ``Surrogate.sample``
    gives with the same generator, its energy inside RTE's interval."""
    surrogate = resolve_model(name)
    rng = np.random.default_rng(23)
    n = 40
    v_in, spin, normal, radius, density = random_impacts(n, rng)
    v_in[:8] *= 0.15  # 0.75-3.75 m/s
    v_in[8:16] *= 1.6  # up to 40 m/s
    spin[16:24] *= 4.0
    v_in[24] = -7.0 * normal[24]  # exactly normal
    properties = {} if name == "thesis" else {"facing_friction": rng.uniform(10.0, 45.0, n)}
    factors = []
    for policy in ("extrapolate", "clamp"):
        batch_v, batch_w, batch_inside = rebound_in_domain(
            v_in, spin, normal, radius, density, model=surrogate, out_of_domain=policy, **properties
        )
        assert not batch_inside.all(axis=1).all() and batch_inside.all(axis=1).any()
        for i in range(n):
            given = {key: float(value[i]) for key, value in properties.items()}
            one_v, one_w, one_inside = rebound_in_domain(
                v_in[i], spin[i].tolist(), tuple(normal[i]), radius[i], float(density[i]),
                model=surrogate, out_of_domain=policy, **given,
            )  # fmt: skip
            expected_v, expected_w, factor = reference_rebound(
                surrogate, v_in[i], spin[i], normal[i], radius[i], density[i], given, policy
            )
            factors.append(factor)
            for got in ((one_v, one_w), (batch_v[i], batch_w[i])):
                np.testing.assert_allclose(got[0], expected_v, rtol=1e-9, atol=1e-9, err_msg=f"{policy} {i}")
                np.testing.assert_allclose(got[1], expected_w, rtol=1e-9, atol=1e-9, err_msg=f"{policy} {i}")
            np.testing.assert_array_equal(one_inside, batch_inside[i])
            drawn = [
                rebound(*impact, model=surrogate, rng=np.random.default_rng(i), out_of_domain=policy, **facing)
                for impact, facing in (
                    (
                        (v_in[i : i + 1], spin[i : i + 1], normal[i : i + 1], radius[i : i + 1]),
                        {k: [v] for k, v in given.items()},
                    ),
                    ((v_in[i], spin[i], normal[i], float(radius[i])), given),
                )
            ]
            expected_v, expected_w, _ = reference_rebound(
                surrogate, v_in[i], spin[i], normal[i], radius[i], 2650.0, given, policy, np.random.default_rng(i)
            )
            for got in (drawn[1], (drawn[0][0][0], drawn[0][1][0])):
                np.testing.assert_allclose(got[0], expected_v, rtol=1e-9, atol=1e-9, err_msg=f"draw {i}")
                np.testing.assert_allclose(got[1], expected_w, rtol=1e-9, atol=1e-9, err_msg=f"draw {i}")
            assert not np.allclose(drawn[1][0], one_v, rtol=1e-6)
    moved = np.abs(np.array(factors) - 1.0) > 1e-12  # both branches of the energy bound ran
    assert 0 < moved.sum() < len(factors) // 2, moved.sum()


def test_a_calibration_off_centre_never_takes_the_nested_interval_for_rtes_own(model, monkeypatch):
    """Where RTE's calibrated multipliers do not straddle 0 (its residuals all above the median), an
    interval at the std's floor is not inside the model's own: one impact's energy bound (predict and
    the compiled rebound) then reads RTE's triangle, as the batch's does, and answers the batch's."""
    monkeypatch.setattr(query, "FEW_IMPACTS", 0)  # the arrays take the numpy batch path: the reference
    from rockbounce.surrogate.calibration import PROBABILITIES

    shifted = model.with_residual_quantiles({"RTE": np.linspace(0.2, 3.0, len(PROBABILITIES))})
    X = LOW + (HIGH - LOW) * np.random.default_rng(8).random((20, 4))
    np.testing.assert_array_equal(np.ravel(shifted.nested_intervals(X[:1], 0.95, "RTE")), [np.inf, -np.inf])
    batch = predict(*X.T, model=shifted, std=False)
    v_in, spin, normal, radius, _ = random_impacts(20, np.random.default_rng(9))
    batch_v, batch_w = rebound(v_in, spin, normal, radius, model=shifted)
    for i in range(20):
        one = predict(*X[i], model=shifted, std=False)
        for name in one:
            np.testing.assert_allclose(one[name], batch[name][i], rtol=1e-12, err_msg=name)
        one_v, one_w = rebound(v_in[i], spin[i], normal[i], float(radius[i]), model=shifted)
        np.testing.assert_allclose(one_v, batch_v[i], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(one_w, batch_w[i], rtol=1e-10, atol=1e-10)
    # the shifted interval lies above the median: the states' energy is pushed up to its bottom
    assert np.any(batch["RTE"] > predict(*X.T, model=model, std=False)["RTE"] + 1e-6)


def test_the_energy_bound_reads_rtes_covariance_only_where_it_may_clamp(monkeypatch):
    """RTE's nested interval (from its mean, its std at the noise's floor) lies inside its own
    interval everywhere, contains most states' energy on both shipped models, and the batched
    consistent state built on it is the one built on the full intervals."""
    monkeypatch.setattr(query, "FEW_IMPACTS", 0)  # the arrays take the numpy batch path: the reference
    from rockbounce.surrogate.consistency import bounded_state, component_energy, incoming_energy

    rng = np.random.default_rng(11)
    for name in ("thesis", "embankment"):
        surrogate = resolve_model(name)
        x = surrogate.domain_low + rng.random((3000, len(surrogate.input_names))) * (
            surrogate.domain_high - surrogate.domain_low
        )
        exact_low, exact_high = surrogate.predict_intervals(x, (0.95,), ("RTE",))["RTE"][0.95]
        low, high = surrogate.nested_intervals(x, 0.95, "RTE")
        assert np.all(low >= exact_low) and np.all(high <= exact_high), name
        assert np.all(high - low < exact_high - exact_low), name  # narrower: the GP's own variance left out
        impacts = np.column_stack(
            [x[:, surrogate._radius], x[:, surrogate._velocity], x[:, surrogate._angle], surrogate.incident_spin(x)]
        )
        means = surrogate.predict_mean(x, query.REBOUND_OUTPUTS)
        components = [means[output] for output in query.REBOUND_OUTPUTS]
        ratio = component_energy(impacts, *components) / incoming_energy(impacts)
        assert np.mean((ratio >= low) & (ratio <= high)) > 0.5, name  # the covariance skipped for most
        factor, energy = query._consistent_state(surrogate, impacts, components, None, x)
        exact_factor, exact_energy = bounded_state(impacts, *components, exact_low, exact_high)
        np.testing.assert_allclose(factor, exact_factor, rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(energy, exact_energy, rtol=1e-12, err_msg=name)
        assert np.any(exact_factor < 1.0), name  # some states are clamped, and alike
        # one impact's state (the compiled predict): the nested interval where it decides, RTE's own
        # where it may clamp, and the batch's answer either way
        clamped, free = np.flatnonzero(exact_factor < 1.0)[:3], np.flatnonzero(exact_factor == 1.0)[:3]
        rows = np.concatenate([clamped, free])
        facing = [name for name in KEPT_PROPERTIES if name in surrogate.input_names]
        properties = {name: x[rows, surrogate.input_names.index(name)] for name in facing}
        batch = predict(*impacts[rows].T, model=surrogate, std=False, **properties)
        for row, i in enumerate(rows):
            single = predict(
                *impacts[i].tolist(),
                model=surrogate,
                std=False,
                **{name: float(properties[name][row]) for name in facing},
            )
            for output, component in zip(query.REBOUND_OUTPUTS, components):
                np.testing.assert_allclose(single[output], component[i] * exact_factor[i], rtol=1e-12, err_msg=name)
            for output in single:
                np.testing.assert_allclose(single[output], batch[output][row], rtol=1e-12, err_msg=output)


def test_the_shipped_embankment_model_is_trained_on_its_campaign_and_takes_a_facing():
    """model="embankment": sparse GPs over the embankment domain, trained on the shipped training
    campaign's ok runs (none of any held-out campaign's); it answers for another facing, and the
    answer moves with it."""
    from rockbounce.space import EMBANKMENT_DOMAIN
    from rockbounce.surrogate.training import read_campaign

    surrogate = resolve_model("embankment")
    assert surrogate.input_names == tuple(EMBANKMENT_DOMAIN)
    assert surrogate.fit_settings["inducing_points"] and surrogate.provenance["campaign"] == "embankment_train_2.nc"
    root = Path(__file__).resolve().parent.parent
    x, _, _ = read_campaign(root / "data" / "embankment_train_2.nc")
    assert len(surrogate.inputs) == surrogate.provenance["runs_ok"] <= len(x)
    assert surrogate.spin_output == "spin_out_ratio"
    # its intervals follow its out-of-fold residuals; the thesis model's file (format 6) loads Gaussian ones
    assert set(surrogate.residual_quantiles) == set(surrogate.learnt_outputs)
    assert resolve_model("thesis").residual_quantiles == {}
    assert (surrogate.inputs[:, None, :] == x[None, :, :]).all(axis=2).any(axis=1).all()
    for campaign in (
        "embankment_holdout.nc",
        "embankment_holdout_2.nc",
        "embankment_holdout_3.nc",
        "embankment_holdout_4.nc",
        "embankment_holdout_5.nc",
        "embankment_holdout_6.nc",
        "embankment_holdout_7.nc",
        "embankment_holdout_8.nc",
    ):
        held_out, _, _ = read_campaign(root / "data" / campaign)
        assert not (held_out[:, None, :] == surrogate.inputs[None, :, :]).all(axis=2).any()
    soft, hard = (
        predict(1.0, 12.0, 45.0, 5.0, model="embankment", facing_young=young, strict=True) for young in (20.0, 80.0)
    )
    assert soft.in_domain and hard.in_domain and soft.Rn != hard.Rn
    with pytest.raises(ParameterError, match="facing_young"):
        predict(1.0, 12.0, 45.0, 5.0, model="embankment", facing_young=100.0, strict=True)


@pytest.mark.parametrize("name", sorted(query.SHIPPED_MODELS))
def test_every_gp_of_a_shipped_model_explains_its_training_runs(name):
    """No output of a shipped model is a GP collapsed to its training mean (``fit`` warns of one;
    the embankment model learns its spin relative to rolling, whose sparse GP does not collapse)."""
    from rockbounce.surrogate.fitting import EXPLAINED_VARIANCE_WARNING, model_explained_variance

    model = resolve_model(name)
    for output in model.processes:
        explained = model_explained_variance(model, output)
        assert explained >= EXPLAINED_VARIANCE_WARNING, (output, explained)
