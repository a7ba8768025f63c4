"""Tests of the GP surrogate on small analytic data sets (no YADE data needed)."""

import json

import numpy as np
import pytest

from rockbounce.space import INPUT_NAMES
from rockbounce.surrogate import (
    ConstantBaseline,
    NearestNeighbourBaseline,
    Surrogate,
    fit,
    holdout,
    kfold,
    load,
    metrics,
    validate,
)
from rockbounce.surrogate import _kernels
from rockbounce.sampler.subset import space_filling_subset
from rockbounce.surrogate.artifact import LOG_SCALED_INPUTS
from rockbounce.surrogate.scaling import InputScaling, domain_bounds
from rockbounce.surrogate.kernels import (
    DISTANCE_FACTOR,
    KERNELS,
    fast_correlations,
    fast_means,
    kernel_matrix,
    one_query_columns,
)
from rockbounce.surrogate.transforms import TANGENTIAL_BOUND, Transform, TransformStack

LOW, HIGH = domain_bounds()


def sample_inputs(n, rng, low=0.0, high=1.0):
    """n physical inputs whose coordinates as the GPs see them (log radius and speed, then
    scaled to [0, 1]) are uniform in [low, high]^4."""
    scaling = InputScaling(LOW, HIGH, LOG_SCALED_INPUTS)
    x = scaling.low + rng.uniform(low, high, size=(n, 4)) / scaling.inverse_range
    logged = [INPUT_NAMES.index(name) for name in LOG_SCALED_INPUTS]
    x[:, logged] = np.exp(x[:, logged])
    return x


def analytic_outputs(X):
    """Smooth, noise-free functions of the 4 inputs, as the GPs see them, with plausible ranges."""
    u = InputScaling(LOW, HIGH, LOG_SCALED_INPUTS).unit(X)
    return {
        "Rn": 1.0 / (1.0 + np.exp(-(1.5 * u[:, 0] - u[:, 1] + 0.5 * np.sin(3.0 * u[:, 2])))),
        "vt_out_ratio": 0.8 * np.tanh(u[:, 2] - 0.5 + 0.3 * u[:, 3]),
        "omega_out": 10.0 * np.sin(2.0 * u[:, 0]) + 5.0 * u[:, 1] * u[:, 2] - 3.0 * np.cos(3.0 * u[:, 3]),
        "force_max": np.exp(12.0 + u[:, 0] + 0.5 * u[:, 1]),
    }


@pytest.fixture(scope="module")
def data():
    X = sample_inputs(40, np.random.default_rng(1))
    return X, analytic_outputs(X)


@pytest.fixture(scope="module")
def model(data):
    X, Y = data
    return fit(X, Y, restarts=2, seed=0, provenance={"campaign": "analytic", "n": 40})


def test_interpolates_noise_free_data_at_training_points(model, data):
    X, Y = data
    means = model.predict_mean(X)
    for name, y in Y.items():
        assert np.max(np.abs(means[name] - y)) < 1e-6 * max(1.0, np.max(np.abs(y))), name
    for process in model.processes.values():  # the jitter stays tiny relative to the signal variance
        assert process.jitter <= 1e-10 * process.hyperparameters.amplitude**2


def test_predict_gives_mean_and_std_for_learnt_and_derived_outputs(model, data):
    X, _ = data
    prediction = model.predict(X[:5])
    assert set(prediction) == {"Rn", "vt_out_ratio", "omega_out", "force_max", "Rt", "R_omega"}
    for mean, std in prediction.values():
        assert mean.shape == std.shape == (5,)
        assert np.all(std >= 0.0)
    angle = np.radians(X[:5, INPUT_NAMES.index("angle")])
    np.testing.assert_allclose(prediction["Rt"][0], prediction["vt_out_ratio"][0] / np.cos(angle), rtol=1e-12)
    mean_only = model.predict_mean(X[:5], names=["Rt", "Rn"])
    assert list(mean_only) == ["Rt", "Rn"]
    np.testing.assert_array_equal(mean_only["Rn"], prediction["Rn"][0])


@pytest.fixture(scope="module")
def se_model(data):
    X, Y = data
    return fit(X, {name: Y[name] for name in ("Rn", "omega_out")}, kernel="se", restarts=1, seed=0)


@pytest.mark.parametrize("kernel", ["matern52", "se"])
@pytest.mark.parametrize("queries", [1, 50])  # one query takes BLAS dtrmv, a batch dtrmm
def test_fast_path_matches_exact_gp(model, se_model, kernel, queries):
    model = model if kernel == "matern52" else se_model
    x = sample_inputs(queries, np.random.default_rng(7))
    latent = model.predict_latent(x)
    for name, process in model.processes.items():
        transform = model.transforms[name]
        gradient = transform.noise_gradient(transform.from_unbounded(latent[name][0]))
        z_mean, z_std = process.predict(model.scale_inputs(x), gradient)
        np.testing.assert_allclose(latent[name][0], transform.unstandardise(z_mean), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(latent[name][1], transform.scale * z_std, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("kernel", ["matern52", "se"])
def test_one_compiled_query_agrees_with_the_batch_path(model, se_model, kernel):
    """One query takes ``_kernels.one_query`` (transforms in C); a batch the numpy path. All four
    transform kinds, inside and far outside the domain (where the logistic outputs clip).  The
    latent means are the same sums; the stds are not bit for bit (packed dot products against
    BLAS dtrmm, cancellation in prior - |v|^2: the tolerance of the exact-GP test above)."""
    model = model if kernel == "matern52" else se_model
    x = np.concatenate([sample_inputs(20, np.random.default_rng(3)), sample_inputs(5, np.random.default_rng(4), -3, 4)])
    levels = (0.68, 0.95)
    batch, latent = model.predict(x), model.predict_latent(x)
    batch_intervals = model.predict_intervals(x, levels)
    for i in range(len(x)):
        one, one_latent = model.predict(x[i]), model.predict_latent(x[i : i + 1])
        one_intervals = model.predict_intervals(x[i], levels)  # from the same compiled call
        for name in batch:
            np.testing.assert_allclose(one[name][0], batch[name][0][i : i + 1], rtol=1e-14, atol=1e-15)
            np.testing.assert_allclose(one[name][1], batch[name][1][i : i + 1], rtol=1e-6, atol=1e-9)
            for level in levels:
                for bound in (0, 1):
                    np.testing.assert_allclose(
                        one_intervals[name][level][bound],
                        batch_intervals[name][level][bound][i : i + 1],
                        rtol=1e-6,
                        atol=1e-9,
                    )
        for name in latent:
            np.testing.assert_array_equal(one_latent[name][0], latent[name][0][i : i + 1])
            np.testing.assert_allclose(one_latent[name][1], latent[name][1][i : i + 1], rtol=1e-6, atol=1e-9)


def test_physical_noise_is_recovered_and_widens_the_logit_intervals_near_the_bound():
    """Scatter constant on the physical scale of a logit output: the MLE finds its size, and the
    latent std is wider where the logit stretches it (Rn near 0) than mid-range."""
    rng = np.random.default_rng(11)
    X = sample_inputs(150, rng)
    u = (X - LOW) / (HIGH - LOW)
    clean = 0.02 + 0.6 * u[:, 2] ** 2  # from 0.02 to 0.62
    scatter = 0.01
    model = fit(X, {"Rn": clean + scatter * rng.standard_normal(len(X))}, restarts=2, seed=0)
    recovered = model.processes["Rn"].hyperparameters.physical_noise * model.transforms["Rn"].spread
    assert 0.5 * scatter < recovered < 2.0 * scatter
    low_rn, mid_rn = LOW + (HIGH - LOW) * 0.5, LOW + (HIGH - LOW) * 0.5
    low_rn[2], mid_rn[2] = LOW[2], LOW[2] + 0.8 * (HIGH[2] - LOW[2])
    mean, std = model.predict(np.stack([low_rn, mid_rn]))["Rn"]
    assert mean[0] < 0.1 < 0.3 < mean[1]
    _, latent_std = model.predict_latent(np.stack([low_rn, mid_rn]), ["Rn"])["Rn"]
    assert latent_std[0] > 2.0 * latent_std[1]
    np.testing.assert_allclose(std, scatter, rtol=0.6)  # about the scatter on the physical scale at both


def test_std_grows_away_from_the_data():
    rng = np.random.default_rng(3)
    X = sample_inputs(30, rng, 0.0, 0.5)  # data in one corner of the domain
    model = fit(X, {"omega_out": analytic_outputs(X)["omega_out"]}, restarts=1)
    near = X[0] + 0.01 * (HIGH - LOW)
    far = HIGH
    _, std = model.predict(np.stack([near, far]))["omega_out"]
    assert std[1] > 10.0 * std[0]


def test_degenerate_data_give_finite_predictions():
    rng = np.random.default_rng(4)
    X = sample_inputs(6, rng)
    duplicated = np.concatenate([X, X, X[:2]])
    y = analytic_outputs(duplicated)
    queries = np.concatenate([sample_inputs(5, rng), duplicated[:3]])
    cases = {
        "duplicated inputs": (duplicated, {"Rn": y["Rn"], "omega_out": y["omega_out"] + 0.1 * rng.standard_normal(14)}),
        "constant outputs": (X, {"Rn": np.full(6, 0.7), "force_max": np.full(6, 3e5)}),
        "one run": (X[:1], {"Rn": np.array([0.4]), "omega_out": np.array([2.0])}),
    }
    for label, (inputs, outputs) in cases.items():
        model = fit(inputs, outputs, restarts=2)
        for name, (mean, std) in model.predict(queries).items():
            if name == "R_omega":
                continue  # NaN by definition where omega_in == 0
            assert np.all(np.isfinite(mean)) and np.all(np.isfinite(std)), (label, name)
        assert np.all(np.isfinite([p.jitter for p in model.processes.values()])), label
    constant = fit(X, {"Rn": np.full(6, 0.7)}, restarts=1)
    np.testing.assert_allclose(constant.predict_mean(queries)["Rn"], 0.7, rtol=1e-9)


def _replicated_runs(rng):
    """12 distinct [0, 1] inputs, four of them run again (one three more times): 18 runs."""
    x = rng.uniform(size=(12, 4))
    rows = np.concatenate([np.arange(12), [0, 0, 3, 5, 5, 5]])
    return x[rows], rng.standard_normal(len(rows)), rng.uniform(0.5, 2.0, len(rows))


@pytest.mark.parametrize("kernel", KERNELS)
def test_replicates_condition_the_gp_exactly_as_all_their_runs_do(kernel):
    """One row per distinct input, yet the likelihood and the posterior of a dense GP on every run."""
    import jax.numpy as jnp

    from rockbounce.surrogate import gp

    x, z, gradient = _replicated_runs(np.random.default_rng(11))
    h = gp.Hyperparameters(1.3, np.array([0.4, 0.7, 0.5, 1.1]), 0.05, 0.1)
    covariance = kernel_matrix(x, x, h.amplitude, h.lengthscales, kernel) + np.diag(h.noise_variance(gradient))
    factor = np.linalg.cholesky(covariance)
    w = np.linalg.solve(factor, z)
    dense_nll = 0.5 * w @ w + np.sum(np.log(np.diag(factor))) + 0.5 * len(z) * np.log(2 * np.pi)
    arguments = gp._likelihood_arguments(x, z, gradient)  # switches JAX to 64-bit before theta exists
    nll = gp._negative_log_likelihood(jnp.asarray(h.to_log()), *arguments, kernel=kernel)
    assert float(nll) == pytest.approx(dense_nll, rel=1e-9)

    process = gp.GaussianProcess(x, z, kernel, h, gradient)
    assert len(process.x) == 12 and process.replicates.tolist() == [3, 1, 1, 2, 1, 4] + [1] * 6
    queries = np.random.default_rng(12).uniform(size=(7, 4))
    cross = kernel_matrix(queries, x, h.amplitude, h.lengthscales, kernel)
    dense_mean = cross @ np.linalg.solve(covariance, z)
    dense_std = np.sqrt(
        h.amplitude**2 + h.noise**2 - np.einsum("ij,ji->i", cross, np.linalg.solve(covariance, cross.T))
    )
    mean, std = process.predict(queries)
    np.testing.assert_allclose(mean, dense_mean, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(std, dense_std, rtol=1e-8)


def test_replicates_pin_the_noise_down_and_stay_together_in_subsets_and_folds():
    """Ten runs at each of 15 impacts of a constant response: the scatter is all noise, and the fit
    finds its level; the auxiliary subset and the k-fold folds take an impact's runs together."""
    rng = np.random.default_rng(13)
    X = np.repeat(sample_inputs(15, rng), 10, axis=0)
    noisy = np.exp(12.0 + 0.1 * rng.standard_normal(len(X)))  # log scale: noise std 0.1
    model = fit(X, {"force_max": noisy}, restarts=2, auxiliary_runs=6)
    process, transform = model.processes["force_max"], model.transforms["force_max"]
    assert len(process.x) == 6 and model.trained["force_max"].sum() == 60
    assert transform.scale * process.hyperparameters.noise == pytest.approx(0.1, rel=0.2)

    from rockbounce.surrogate.process import replicate_folds

    folds = replicate_folds(X, 5, seed=0)
    assert sorted(np.concatenate(folds).tolist()) == list(range(len(X)))
    for fold in folds:
        assert len(fold) == 30 and not set(map(tuple, X[fold])) & set(map(tuple, np.delete(X, fold, axis=0)))
    with pytest.raises(ValueError, match=r"k=16 is invalid: allowed an integer in \[2, 15\]"):
        replicate_folds(X, 16, seed=0)


def test_nearest_neighbour_baseline_averages_an_impacts_replicates():
    X = sample_inputs(5, np.random.default_rng(14))
    runs = np.concatenate([X, X[:2]])
    values = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.3, 0.6])
    mean, _ = NearestNeighbourBaseline(runs, {"Rn": values}).predict(X)["Rn"]
    np.testing.assert_allclose(mean, [0.2, 0.4, 0.3, 0.4, 0.5])


def test_nan_outputs_drop_runs_for_that_output_only(data):
    X, Y = data
    partial = dict(Y, Rn=np.where(np.arange(len(X)) % 4 == 0, np.nan, Y["Rn"]))
    model = fit(X, {"Rn": partial["Rn"], "omega_out": partial["omega_out"]}, restarts=1)
    assert len(model.processes["Rn"].x) == 30
    assert len(model.processes["omega_out"].x) == 40


def test_space_filling_subset_starts_at_the_centre_and_spreads():
    x = np.random.default_rng(3).uniform(size=(200, 4))
    chosen = space_filling_subset(x, 20)
    assert len(set(chosen.tolist())) == 20
    assert chosen[0] == np.argmin(np.linalg.norm(x - 0.5, axis=1))
    assert np.array_equal(chosen, space_filling_subset(x, 20))

    def covering_radius(rows):  # the farthest any run is from the nearest chosen one
        return np.max(np.min(np.linalg.norm(x[:, None] - x[rows][None], axis=2), axis=1))

    assert covering_radius(chosen) < covering_radius(np.arange(20))  # the first 20 runs of a random sample


def test_auxiliary_outputs_train_on_a_subset_that_survives_save_load_and_kfold(data, tmp_path, monkeypatch):
    X, Y = data
    Y = dict(Y, force_max=np.where(np.arange(len(X)) == 7, np.nan, Y["force_max"]))
    model = fit(X, {"Rn": Y["Rn"], "force_max": Y["force_max"]}, restarts=1, auxiliary_runs=15)
    assert len(model.processes["Rn"].x) == 40 and model.trained["Rn"].all()
    assert len(model.processes["force_max"].x) == model.trained["force_max"].sum() == 15
    assert not model.trained["force_max"][7]  # chosen among the runs that have the output
    np.testing.assert_array_equal(model.training_outputs["force_max"], Y["force_max"])  # nothing stored is lost
    assert fit(X, {"force_max": Y["force_max"]}, restarts=1, auxiliary_runs=100).trained["force_max"].sum() == 39

    model.save(tmp_path / "subset.nc")
    loaded = load(tmp_path / "subset.nc")
    assert loaded.fit_settings["auxiliary_runs"] == 15
    for name in ("Rn", "force_max"):
        np.testing.assert_array_equal(loaded.trained[name], model.trained[name])
    x = sample_inputs(50, np.random.default_rng(6))
    for name, (mean, std) in model.predict(x).items():
        assert np.array_equal(mean, loaded.predict(x)[name][0]) and np.array_equal(std, loaded.predict(x)[name][1])

    from rockbounce.surrogate import validation

    seen = []
    monkeypatch.setattr(validation, "fit", lambda *args, **kwargs: seen.append(kwargs) or fit(*args, **kwargs))
    validate(loaded, loaded.inputs, loaded.training_outputs, k=2)
    assert seen and all(kwargs["auxiliary_runs"] == 15 for kwargs in seen)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="auxiliary_runs"):
            fit(X, {"force_max": Y["force_max"]}, auxiliary_runs=bad)


def test_log_scaled_inputs_must_be_positive_and_named(model, data):
    for query in ([0.0, 10.0, 45.0, 0.0], [[1.0, 10.0, 45.0, 0.0], [1.0, -2.0, 45.0, 0.0]]):
        with pytest.raises(ValueError, match="must be > 0"):
            model.predict(np.array(query))
    X, Y = data
    with pytest.raises(ValueError, match="log_inputs"):
        fit(X, {"Rn": Y["Rn"]}, log_inputs=("mass",))
    linear = fit(X, {"Rn": Y["Rn"]}, restarts=1, log_inputs=())
    np.testing.assert_allclose(linear.scale_inputs(X), (X - LOW) / (HIGH - LOW))
    # one query's log is the batch's, bit for bit (math.log differs from numpy's now and then)
    rows = sample_inputs(20_000, np.random.default_rng(8))  # math.log differs in 74 of these 40 000 logs here
    for scaling in (model.scaling, InputScaling(LOW, HIGH, ("radius", "angle"))):
        batch = scaling.warp(rows)
        assert all(np.array_equal(scaling.warp_one(row), batch[i]) for i, row in enumerate(rows))


def test_save_load_round_trip_is_bit_identical(model, tmp_path):
    path = tmp_path / "model.nc"
    model.save(path)
    loaded = load(path)
    assert isinstance(loaded, Surrogate)
    x = sample_inputs(200, np.random.default_rng(5), -0.2, 1.2)
    before, after = model.predict(x), loaded.predict(x)
    assert set(before) == set(after)
    for name in before:
        assert np.array_equal(before[name][0], after[name][0], equal_nan=True), name
        assert np.array_equal(before[name][1], after[name][1], equal_nan=True), name
    assert loaded.provenance == {"campaign": "analytic", "n": 40}
    assert loaded.scaling.log_inputs == model.scaling.log_inputs == LOG_SCALED_INPUTS
    assert loaded.version == model.version and loaded.kernel == model.kernel
    for name, report in model.reports.items():
        assert np.array_equal(loaded.reports[name].negative_log_likelihood, report.negative_log_likelihood)
        assert loaded.processes[name].jitter == model.processes[name].jitter


def test_saved_file_is_self_describing(model, tmp_path):
    import rockbounce
    import xarray as xr

    path = tmp_path / "model.nc"
    model.save(path)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds.attrs["rockbounce_version"] == rockbounce.__version__
        assert json.loads(ds.attrs["provenance"])["campaign"] == "analytic"
        assert list(ds["input"].values) == list(INPUT_NAMES)
        np.testing.assert_array_equal(ds["domain_low"].values, LOW)
        assert ds["jitter"].dims == ("output",) and ds["restart_failed"].dims == ("output", "restart")


def test_bounded_outputs_stay_in_range_for_extreme_inputs(model):
    extreme = np.array(
        [
            [1e-3, 1e3, 1e-3, -1e4],
            [1e3, 1e-3, 179.0, 1e4],  # radius and speed > 0: the GPs see their logarithms
            [0.3, 5.0, 90.0, 0.0],
            [50.0, 1e4, 45.0, 300.0],
        ]
    )
    prediction = model.predict(extreme)
    means = model.predict_mean(extreme)
    rn, rn_std = prediction["Rn"]
    assert np.all((rn >= 0.0) & (rn <= 1.0)) and np.all((means["Rn"] >= 0.0) & (means["Rn"] <= 1.0))
    assert np.all(np.isfinite(rn_std))
    vt = prediction["vt_out_ratio"][0]
    assert np.all((vt >= -TANGENTIAL_BOUND) & (vt <= TANGENTIAL_BOUND))
    assert np.all(prediction["force_max"][0] > 0.0)
    rng = np.random.default_rng(0)
    for name in ("Rn", "vt_out_ratio"):
        u_mean, u_std = model.predict_latent(extreme, [name])[name]
        samples = model.transforms[name].from_unbounded(u_mean + 50.0 * u_std * rng.standard_normal(u_mean.shape))
        low, high = (0.0, 1.0) if name == "Rn" else (-TANGENTIAL_BOUND, TANGENTIAL_BOUND)
        assert np.all((samples >= low) & (samples <= high))


def test_transforms_round_trip():
    y = np.array([0.01, 0.5, 0.99])
    for kind, values in (("logit", y), ("scaled_logit", 2 * y - 1), ("identity", 10 * y), ("log", 1e5 * y)):
        transform = Transform(kind, loc=0.3, scale=2.0)
        u = transform.to_unbounded(values)
        np.testing.assert_allclose(
            transform.from_unbounded(transform.unstandardise(transform.standardise(u))), values, rtol=1e-12
        )
    with pytest.raises(ValueError, match="force_max"):
        fit(sample_inputs(3, np.random.default_rng(0)), {"force_max": np.array([1.0, 0.0, 2.0])})
    with pytest.raises(ValueError, match="cannot be learnt"):
        fit(sample_inputs(3, np.random.default_rng(0)), {"energy_in": np.ones(3)})


def test_stacked_transforms_agree_with_each_transform():
    """TransformStack (the prediction path) maps every row as its own Transform does, far tails included."""
    transforms = [
        Transform("logit", 0.1, 2.0, spread=0.2),
        Transform("scaled_logit", -0.3, 1.5, spread=0.4),
        Transform("identity", 3.0, 7.0, spread=6.0),
        Transform("log", 12.0, 0.8, spread=1e5),
    ]
    u = np.random.default_rng(2).normal(0.0, 3.0, (len(transforms), 200))
    u[:, :3] = [-60.0, 0.0, 60.0]  # far tails: bounded kinds clip, exp stays finite here
    u_std = np.abs(u[::-1]) / 3.0 + 0.01
    stack = TransformStack(transforms)
    y = stack.from_unbounded(u)
    median, gradient = stack.median_and_noise_gradient(u)
    half_width = stack.half_width(u, u_std)
    for k, transform in enumerate(transforms):
        np.testing.assert_allclose(y[k], transform.from_unbounded(u[k]), rtol=1e-14, err_msg=transform.kind)
        np.testing.assert_array_equal(median[k], y[k])
        np.testing.assert_allclose(gradient[k], transform.noise_gradient(y[k]), rtol=1e-12, err_msg=transform.kind)
        expected = 0.5 * (transform.from_unbounded(u[k] + u_std[k]) - transform.from_unbounded(u[k] - u_std[k]))
        np.testing.assert_allclose(
            half_width[k],
            u_std[k] if transform.kind == "identity" else expected,
            rtol=1e-12,
            atol=1e-300,
            err_msg=transform.kind,
        )


@pytest.mark.parametrize("kernel", KERNELS)
def test_kernel_matrix_is_positive_semidefinite_in_4d(kernel):
    rng = np.random.default_rng(6)
    x = rng.random((200, 4))
    K = kernel_matrix(x, x, 1.3, np.array([0.1, 0.5, 2.0, 0.05]), kernel)
    eigenvalues = np.linalg.eigvalsh(K)
    assert eigenvalues.min() >= -1e-10 * eigenvalues.max()


def test_tinygp_l1_matern_is_not_positive_definite_in_4d_but_ours_is():
    tinygp = pytest.importorskip("tinygp")
    rng = np.random.default_rng(0)
    x = rng.random((150, 4))
    l1 = np.asarray(tinygp.kernels.Matern52(scale=0.5)(x, x))
    l2 = np.asarray(tinygp.kernels.Matern52(scale=0.5, distance=tinygp.kernels.distance.L2Distance())(x, x))
    ours = kernel_matrix(x, x, 1.0, np.full(4, 0.5), "matern52")
    assert np.linalg.eigvalsh(l1).min() < -1e-6
    np.testing.assert_allclose(ours, l2, rtol=1e-10, atol=1e-12)
    assert np.linalg.eigvalsh(ours).min() >= -1e-10 * 150


def test_squared_exponential_kernel_fits(data):
    X, Y = data
    model = fit(X, {"omega_out": Y["omega_out"]}, kernel="se", restarts=1)
    assert model.kernel == "se"
    assert np.max(np.abs(model.predict_mean(X)["omega_out"] - Y["omega_out"])) < 1e-4
    with pytest.raises(ValueError, match="kernel"):
        fit(X, Y, kernel="rbf")


def test_restarts_are_recorded(model):
    for report in model.reports.values():
        assert report.negative_log_likelihood.shape == report.failed.shape == (2,)
        assert not report.failed.any()
        assert np.all(np.isfinite(report.negative_log_likelihood))


def test_failed_restarts_are_recorded_and_survived(data, monkeypatch, tmp_path):
    from rockbounce.surrogate import gp

    def non_finite(theta, *arguments, kernel):
        return np.nan, np.full(len(theta), np.nan)

    monkeypatch.setattr(gp, "_value_and_grad", non_finite)
    X, Y = data
    model = fit(X, {"Rn": Y["Rn"]}, restarts=3)
    report = model.reports["Rn"]
    assert report.failed.all() and np.all(np.isinf(report.negative_log_likelihood))
    h = model.processes["Rn"].hyperparameters  # the default start is kept
    assert h.amplitude == pytest.approx(1.0) and np.allclose(h.lengthscales, 0.5)
    assert np.all(np.isfinite(model.predict_mean(X)["Rn"]))
    model.save(tmp_path / "failed.nc")
    assert load(tmp_path / "failed.nc").reports["Rn"].failed.all()


def test_metrics_values():
    y = np.array([1.0, 2.0, 3.0, np.nan])
    result = metrics(y, np.array([1.0, 2.0, 4.0, 0.0]), np.array([0.1, 0.1, 0.1, 0.1]))
    assert result["rmse"] == pytest.approx(np.sqrt(1.0 / 3.0))
    assert result["q2"] == pytest.approx(1.0 - 1.0 / 2.0)
    assert result["max_abs"] == pytest.approx(1.0)
    assert result["coverage95"] == pytest.approx(2.0 / 3.0)
    assert np.isnan(metrics(y, y, np.full(4, np.nan))["coverage95"])
    # the model's own intervals, where given, decide: the third run is inside only the widest
    intervals = {
        0.68: (np.array([0.9, 1.9, 3.5, 0.0]), np.array([1.1, 2.1, 4.5, 0.0])),
        0.95: (np.array([0.5, 1.5, 3.2, 0.0]), np.array([1.5, 2.5, 5.0, 0.0])),
        0.99: (np.array([0.0, 1.0, 2.9, 0.0]), np.array([2.0, 3.0, 5.0, 0.0])),
    }
    own = metrics(y, np.array([1.0, 2.0, 4.0, 0.0]), np.full(4, np.nan), intervals=intervals)
    assert (own["coverage68"], own["coverage95"], own["coverage99"]) == pytest.approx((2 / 3, 2 / 3, 1.0))


def test_the_models_own_intervals_are_its_latent_quantiles_and_cover_as_stated():
    """Nested, around the median, Gaussian on an identity output, asymmetric on a logit one; and on
    fresh noisy runs of the training function they cover about their nominal fraction."""
    rng = np.random.default_rng(5)
    X = sample_inputs(150, rng)

    def truth(X):
        return 3.0 * np.sin(2.0 * X[:, 2] / 90.0) + 0.2 * X[:, 1]

    noise = 0.3
    model = fit(
        X, {"omega_out": truth(X) + noise * rng.standard_normal(len(X)), "Rn": analytic_outputs(X)["Rn"]}, restarts=1
    )
    X_new = sample_inputs(3000, rng)
    intervals = model.predict_intervals(X_new, (0.68, 0.95, 0.99))
    mean, std = model.predict(X_new)["omega_out"]
    for level in (0.68, 0.95, 0.99):
        low, high = intervals["omega_out"][level]
        z = {0.68: 0.994457883209753, 0.95: 1.959963984540054, 0.99: 2.5758293035489}[level]
        np.testing.assert_allclose(high - mean, z * std, rtol=1e-9)  # identity transform: mean +- z std
        np.testing.assert_allclose(mean - low, z * std, rtol=1e-9)
        fresh = truth(X_new) + noise * rng.standard_normal(len(X_new))
        assert abs(np.mean((low <= fresh) & (fresh <= high)) - level) < 0.03
    rn_median = model.predict(X_new)["Rn"][0]
    previous = (rn_median, rn_median)
    for level in (0.68, 0.95, 0.99):
        low, high = intervals["Rn"][level]
        assert np.all((low <= previous[0]) & (previous[1] <= high) & (low > 0.0) & (high < 1.0))
        previous = (low, high)


def test_baselines(data):
    X, Y = data
    constant = ConstantBaseline(X, Y).predict(X[:3])
    np.testing.assert_allclose(constant["Rn"][0], np.mean(Y["Rn"]))
    nearest = NearestNeighbourBaseline(X, Y).predict(X[:3] + 1e-6)
    np.testing.assert_array_equal(nearest["omega_out"][0], Y["omega_out"][:3])
    assert np.all(np.isnan(nearest["omega_out"][1]))


def test_validation_report_shape_and_quality(data):
    X, Y = data
    X_test = sample_inputs(20, np.random.default_rng(8), 0.1, 0.9)
    Y_test = analytic_outputs(X_test)
    small = {name: Y[name] for name in ("Rn", "omega_out")}
    surrogate = fit(X, small, restarts=1)
    report = validate(surrogate, X, small, X_test, Y_test, k=3)
    assert set(report) == {"n_train", "n_holdout", "holdout", "kfold", "baselines"}
    assert report["n_train"] == 40 and report["n_holdout"] == 20
    assert set(report["holdout"]) == set(report["kfold"]) == {"Rn", "omega_out"}
    assert set(report["baselines"]) == {"constant", "nearest"}
    for scores in (report["holdout"]["Rn"], report["kfold"]["omega_out"], report["baselines"]["nearest"]["Rn"]):
        assert set(scores) == {"rmse", "q2", "max_abs", "coverage68", "coverage95", "coverage99"}
    for name in small:
        assert report["holdout"][name]["q2"] > 0.95 and report["kfold"][name]["q2"] > 0.9
        assert report["holdout"][name]["rmse"] < report["baselines"]["nearest"][name]["rmse"]
        assert report["holdout"][name]["rmse"] < report["baselines"]["constant"][name]["rmse"]
    assert holdout(surrogate, X_test, Y_test)["Rn"] == report["holdout"]["Rn"]
    json.dumps(report)


def test_validation_without_holdout_scores_baselines_by_kfold(data):
    X, Y = data
    surrogate = fit(X[:12], {"Rn": Y["Rn"][:12]}, restarts=1)
    report = validate(surrogate, X[:12], {"Rn": Y["Rn"][:12]}, k=2)
    assert report["holdout"] == {} and report["n_holdout"] == 0
    assert set(report["kfold"]) == set(report["baselines"]["constant"]) == set(report["baselines"]["nearest"]) == {"Rn"}
    assert np.isnan(report["baselines"]["nearest"]["Rn"]["coverage95"])
    assert kfold(X[:12], {"Rn": Y["Rn"][:12]}, k=2, restarts=1) == report["kfold"]
    with pytest.raises(ValueError, match="k=13"):
        kfold(X[:12], {"Rn": Y["Rn"][:12]}, k=13)


def test_no_queries_give_empty_answers(model):
    assert model.predict_mean(np.empty((0, 4)))["Rn"].shape == (0,)
    mean, std = model.predict(np.empty((0, 4)), ["Rn", "Rt"])["Rt"]
    assert mean.shape == std.shape == (0,)


def test_compiled_kernels_refuse_mismatched_buffers():
    queries, train = np.zeros((1, 3, 4)), np.zeros((1, 4, 5))
    with pytest.raises(ValueError, match="buffer sizes"):
        _kernels.correlations(0, queries, train, np.empty((1, 3, 4)), 1, 3, 5, 4)
    with pytest.raises(ValueError, match="buffer sizes"):
        _kernels.means(0, queries, train, np.zeros((1, 4)), np.array([5]), np.empty((1, 3)), 1, 3, 5, 4)
    with pytest.raises(ValueError, match="lengths must be p integers 0 .. n"):  # more points than the stack has
        _kernels.means(0, queries, train, np.zeros((1, 5)), np.array([6]), np.empty((1, 3)), 1, 3, 5, 4)
    with pytest.raises(ValueError, match="kind=7"):
        _kernels.correlations(7, queries, train, np.empty((1, 3, 5)), 1, 3, 5, 4)
    with pytest.raises(ValueError, match="train must be a C-contiguous float64"):  # refused, not misread
        _kernels.correlations(0, queries, np.zeros((1, 5, 4)).transpose(0, 2, 1), np.empty((1, 3, 5)), 1, 3, 5, 4)
    with pytest.raises(ValueError, match="queries must be a C-contiguous float64"):  # int64: same size, not read
        _kernels.means(
            0, np.zeros((1, 3, 4), dtype=np.int64), train, np.zeros((1, 5)), np.array([5]), np.empty((1, 3)), 1, 3, 5, 4
        )
    query, parameters, train3, weights = (
        np.zeros(4),
        np.zeros((1, len(one_query_columns(4)))),
        np.zeros((1, 4, 3)),
        np.zeros((1, 3)),
    )
    packed, sizes, spreads = np.zeros(6), np.array([3]), np.array([[[-1.96], [1.96]]])  # (levels, low/high, p)

    def one_query(parameters=parameters, offsets=np.array([0]), out=np.empty((6, 1)), lengths=np.array([3])):
        return _kernels.one_query(
            0, query, parameters, train3, weights, lengths, packed, offsets, sizes, spreads, out, 1, 3, 4
        )

    with pytest.raises(ValueError, match="offsets must be a C-contiguous int64"):
        one_query(offsets=np.zeros(1))
    with pytest.raises(ValueError, match="outside packed"):  # a triangle of order 3 from entry 1 of 6
        one_query(offsets=np.array([1]))
    with pytest.raises(ValueError, match="exceeds its output's length"):  # a triangle of order 3 over 2 points
        one_query(lengths=np.array([2]))
    with pytest.raises(ValueError, match="buffer sizes"):  # one parameter column short
        one_query(parameters=parameters[:, 1:].copy())
    with pytest.raises(ValueError, match="buffer sizes"):  # no room for the one interval's bounds
        one_query(out=np.empty((4, 1)))
    with pytest.raises(ValueError, match="buffer sizes"):  # one multiplier per level, not a low and a high
        _kernels.one_query(0, query, parameters, train3, weights, np.array([3]), packed, np.array([0]), sizes,
                           np.array([1.96]), np.empty((6, 1)), 1, 3, 4)  # fmt: skip
    one_query()  # the same buffers, sized right: accepted
    with pytest.raises(ValueError, match="out must be a C-contiguous writable float64"):
        read_only = np.empty((1, 3, 5))
        read_only.flags.writeable = False
        _kernels.correlations(0, queries, train, read_only, 1, 3, 5, 4)


def test_the_consistent_state_carries_its_own_energy_inside_the_bounds():
    from rockbounce.surrogate.consistency import bounded_state, component_energy, incoming_energy

    rng = np.random.default_rng(9)
    x = np.column_stack(
        [rng.uniform(0.3, 2, 50), rng.uniform(5, 25, 50), rng.uniform(10, 90, 50), rng.uniform(-30, 30, 50)]
    )
    rn, vt, omega = rng.uniform(0.05, 0.6, 50), rng.uniform(-0.2, 0.9, 50), rng.uniform(-40, 40, 50)
    low, high = rng.uniform(0.05, 0.3, 50), rng.uniform(0.3, 0.9, 50)
    factor, energy = bounded_state(x, rn, vt, omega, low, high)
    assert np.all((low <= energy) & (energy <= high)) and np.any(factor != 1.0) and np.any(factor == 1.0)
    state = component_energy(x, rn * factor, vt * factor, omega * factor) / incoming_energy(x)
    np.testing.assert_allclose(state, energy, rtol=1e-13)
    inside = factor == 1.0
    np.testing.assert_array_equal(energy[inside], (component_energy(x, rn, vt, omega) / incoming_energy(x))[inside])


@pytest.mark.parametrize("dimensions", [1, 7])
def test_compiled_kernels_in_any_dimension_match_numpy(dimensions):
    """The embankment domain's seven inputs (and one) through the same compiled passes."""
    rng = np.random.default_rng(dimensions)
    queries, train, weights = rng.random((2, 3, dimensions)), rng.random((2, dimensions, 6)), rng.random((2, 6))
    for kernel in KERNELS:
        expected = np.stack(
            [kernel_matrix(queries[k], train[k].T, 1.0, np.full(dimensions, 1.0), kernel) / 1.0 for k in range(2)]
        )
        factor = DISTANCE_FACTOR[kernel]
        correlations = fast_correlations(
            kernel, np.ascontiguousarray(queries * factor), np.ascontiguousarray(train * factor)
        )
        np.testing.assert_allclose(correlations, expected, rtol=1e-12)
        scaled_queries, scaled_train = np.ascontiguousarray(queries * factor), np.ascontiguousarray(train * factor)
        means = fast_means(kernel, scaled_queries, scaled_train, weights, np.array([6, 6]))
        np.testing.assert_allclose(means, np.einsum("kmn,kn->km", expected, weights), rtol=1e-12)
        # the second output's own 4 points of the 6 its row holds: the padding beyond them is not read
        padded_train, padded_weights = scaled_train.copy(), weights.copy()
        padded_train[1, :, 4:], padded_weights[1, 4:] = np.nan, np.nan
        means = fast_means(kernel, scaled_queries, padded_train, padded_weights, np.array([6, 4]))
        np.testing.assert_allclose(means[1], np.einsum("mn,n->m", expected[1][:, :4], weights[1, :4]), rtol=1e-12)
        # correlations with each output's length: its own points, the padding neither read nor written
        own = fast_correlations(kernel, scaled_queries, padded_train, np.array([6, 4]))
        np.testing.assert_allclose(own[0], expected[0], rtol=1e-12)
        np.testing.assert_allclose(own[1][:, :4], expected[1][:, :4], rtol=1e-12)
        with pytest.raises(ValueError, match="lengths"):
            fast_correlations(kernel, scaled_queries, scaled_train, np.array([6, 7]))


def test_compiled_kernels_refuse_a_dimension_out_of_range():
    with pytest.raises(ValueError, match="d must be"):
        _kernels.correlations(0, np.zeros((1, 1, 17)), np.zeros((1, 17, 1)), np.empty((1, 1, 1)), 1, 1, 1, 17)


def test_a_surrogate_of_the_embankment_domain_predicts_saves_and_loads(tmp_path):
    """Seven inputs (spin relative to rolling, three facing properties): fitted, one query through
    the compiled path equal to the batch, R_omega divided by the spin the ratio describes, and
    the input names kept by the model file."""
    from rockbounce.space import EMBANKMENT_DOMAIN

    names = tuple(EMBANKMENT_DOMAIN)
    low, high = domain_bounds(names)
    rng = np.random.default_rng(3)
    X = low + rng.random((30, len(names))) * (high - low)
    u = (X - low) / (high - low)
    Y = {
        "Rn": 0.2 + 0.5 * u[:, 0] * u[:, 4],
        "vt_out_ratio": 0.6 * np.cos(np.radians(X[:, 2])) - 0.1 * u[:, 5],
        "omega_out": 5.0 * u[:, 3] - 2.0 * u[:, 6],
    }
    model = fit(X, Y, restarts=1, seed=0, input_names=names)
    assert model.input_names == names
    batch = model.predict(X[:3])
    for row in range(3):
        one = model.predict(X[row])
        for name, (median, std) in one.items():
            np.testing.assert_allclose(median, batch[name][0][row], rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(std, batch[name][1][row], rtol=1e-9, atol=1e-8)  # at a training point
    omega_in = X[:3, 3] * X[:3, 1] / X[:3, 0]
    np.testing.assert_allclose(batch["R_omega"][0], batch["omega_out"][0] / omega_in, rtol=1e-12)
    with pytest.raises(ValueError, match="shape"):
        model.predict(X[:2, :4])
    model.save(tmp_path / "embankment.nc")
    loaded = load(tmp_path / "embankment.nc")
    assert loaded.input_names == names
    np.testing.assert_array_equal(loaded.predict(X[:3])["Rn"][0], batch["Rn"][0])


@pytest.mark.parametrize("kernel", KERNELS)
def test_a_sparse_gp_through_every_distinct_input_is_the_exact_gp(kernel):
    """Same posterior (mean, std, covariance) and its lower bound equals the exact likelihood: the
    Nystrom approximation through every input is exact, replicates and physical noise included."""
    import jax.numpy as jnp

    from rockbounce.surrogate import gp
    from rockbounce.surrogate.process import SparseGaussianProcess

    x, z, gradient = _replicated_runs(np.random.default_rng(21))
    h = gp.Hyperparameters(1.3, np.array([0.4, 0.7, 0.5, 1.1]), 0.05, 0.1)
    exact = gp.GaussianProcess(x, z, kernel, h, gradient)
    sparse = SparseGaussianProcess(x, z, kernel, h, exact.x, gradient, jitter=1e-12)
    assert sparse.replicates.tolist() == exact.replicates.tolist()
    queries = np.random.default_rng(22).uniform(size=(9, 4))
    for a, b in zip(exact.predict(queries, 0.3), sparse.predict(queries, 0.3)):
        np.testing.assert_allclose(b, a, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(
        sparse.posterior_covariance(queries, queries), exact.posterior_covariance(queries, queries), atol=1e-9
    )
    arguments = gp._likelihood_arguments(x, z, gradient)  # switches JAX to 64-bit before theta exists
    exact_nll = gp._negative_log_likelihood(jnp.asarray(h.to_log()), *arguments, kernel=kernel)
    rows = np.arange(len(x))
    elbo = gp._negative_elbo(jnp.asarray(h.to_log()), exact.x, x[rows], z, gradient, np.ones(len(x)), kernel=kernel)
    assert float(elbo) == pytest.approx(float(exact_nll), rel=1e-6)


def test_a_sparse_gp_is_a_bound_below_the_exact_one_with_few_inducing_inputs():
    """Through a few inducing inputs the lower bound is below the exact likelihood, and the
    posterior std is never below the exact one's (the explained variance is a Nystrom part of it)."""
    import jax.numpy as jnp

    from rockbounce.surrogate import gp
    from rockbounce.surrogate.process import SparseGaussianProcess

    rng = np.random.default_rng(23)
    x = rng.uniform(size=(60, 4))
    z = np.sin(3.0 * x[:, 0]) + x[:, 1] * x[:, 2] + 0.05 * rng.standard_normal(60)
    h = gp.Hyperparameters(1.0, np.array([0.5, 0.6, 0.8, 1.0]), 0.05, 1e-6)
    inducing = x[space_filling_subset(x, 12)]
    arguments = gp._likelihood_arguments(x, z, np.zeros(60))  # switches JAX to 64-bit before theta exists
    exact_nll = gp._negative_log_likelihood(jnp.asarray(h.to_log()), *arguments, kernel="matern52")
    elbo = gp._negative_elbo(jnp.asarray(h.to_log()), inducing, x, z, np.zeros(60), np.ones(60), kernel="matern52")
    assert float(elbo) > float(exact_nll) + 1.0
    queries = rng.uniform(size=(50, 4))
    exact_std = gp.GaussianProcess(x, z, "matern52", h).predict(queries)[1]
    sparse_std = SparseGaussianProcess(x, z, "matern52", h, inducing).predict(queries)[1]
    assert np.all(sparse_std >= exact_std - 1e-9)


def test_fit_with_inducing_points_is_sparse_fast_and_survives_save_load(tmp_path):
    """Outputs with more distinct inputs than ``inducing_points`` get a sparse GP through that many
    of them (the others stay exact); the compiled fast path, one query and a batch, is the sparse
    GP's own posterior; a save/load round trip keeps every answer bit for bit."""
    from rockbounce.surrogate.process import GaussianProcess, SparseGaussianProcess

    X = sample_inputs(120, np.random.default_rng(24))
    Y = analytic_outputs(X)
    Y = {name: y + 0.01 * np.std(y) * np.random.default_rng(25).standard_normal(len(y)) for name, y in Y.items()}
    Y["force_max"][40:] = np.nan  # 40 runs: fewer than the inducing points, so exact
    model = fit(X, Y, restarts=1, seed=0, inducing_points=50)
    assert model.fit_settings["inducing_points"] == 50
    for name, process in model.processes.items():
        assert isinstance(process, GaussianProcess if name == "force_max" else SparseGaussianProcess), name
        assert len(process.x) == (40 if name == "force_max" else 50)
    queries = sample_inputs(30, np.random.default_rng(26), -0.1, 1.1)
    latent = model.predict_latent(queries)
    for name, process in model.processes.items():
        transform = model.transforms[name]
        gradient = transform.noise_gradient(transform.from_unbounded(latent[name][0]))
        z_mean, z_std = process.predict(model.scale_inputs(queries), gradient)
        np.testing.assert_allclose(latent[name][0], transform.unstandardise(z_mean), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(latent[name][1], transform.scale * z_std, rtol=1e-6, atol=1e-9)
        one = model.predict_latent(queries[3])
        np.testing.assert_allclose(one[name][1], latent[name][1][3:4], rtol=1e-6, atol=1e-9)
    path = tmp_path / "sparse.nc"
    model.save(path)
    loaded = load(path)
    assert loaded.fit_settings["inducing_points"] == 50
    before, after = model.predict(queries), loaded.predict(queries)
    for name in before:
        assert np.array_equal(before[name][0], after[name][0], equal_nan=True), name
        assert np.array_equal(before[name][1], after[name][1], equal_nan=True), name
    with pytest.raises(ValueError, match="inducing_points=0 is invalid"):
        fit(X, Y, inducing_points=0)


def test_each_output_can_take_its_own_inducing_points(tmp_path):
    """``inducing_points={output: M}``: each named output a sparse GP through its own M (the auxiliary
    ones through ``auxiliary_inducing_points`` where not named), kept by the model file; a mapping
    that leaves an output without M, or names one not trained, is refused naming it."""
    from rockbounce.surrogate.artifact import AUXILIARY_OUTPUTS

    X = sample_inputs(90, np.random.default_rng(28))
    Y = {name: y + 0.01 * np.std(y) for name, y in analytic_outputs(X).items()}
    main = [name for name in Y if name not in AUXILIARY_OUTPUTS]
    assert len(main) >= 2 and len(main) < len(Y), "the test needs two main outputs and an auxiliary one"
    sizes = {name: 20 + 10 * i for i, name in enumerate(main)}
    model = fit(X, Y, restarts=1, seed=0, inducing_points=sizes, auxiliary_inducing_points=15)
    expected = {name: sizes.get(name, 15) for name in Y}
    assert {name: len(process.x) for name, process in model.processes.items()} == expected
    path = tmp_path / "per_output.nc"
    model.save(path)
    assert load(path).fit_settings["inducing_points"] == sizes
    with pytest.raises(ValueError, match=rf"inducing_points names no M for \['{main[1]}'\]"):
        fit(X, Y, inducing_points={main[0]: 20}, auxiliary_inducing_points=15)
    with pytest.raises(ValueError, match=r"inducing_points names \['Rx'\], not outputs being trained"):
        fit(X, Y, inducing_points={**sizes, "Rx": 20}, auxiliary_inducing_points=15)
    with pytest.raises(ValueError, match=rf"inducing_points\['{main[0]}'\]=0 is invalid"):
        fit(X, Y, inducing_points={**sizes, main[0]: 0}, auxiliary_inducing_points=15)


def test_a_gp_that_learns_nothing_but_the_mean_is_warned_of():
    """A sparse GP through too few inducing impacts for its output's wiggles collapses to the mean:
    fit warns, naming the output and its inducing impacts; the smooth outputs beside it are not
    warned of."""
    import warnings

    X = sample_inputs(80, np.random.default_rng(31))
    Y = {name: y for name, y in analytic_outputs(X).items() if name in ("Rn", "vt_out_ratio")}
    Y["omega_out"] = 10.0 * np.sin(40.0 * X[:, INPUT_NAMES.index("angle")] / 90.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit(X, Y, restarts=1, seed=0, auxiliary_inducing_points=2)
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(messages) == 1 and messages[0].startswith("the GP of omega_out explains"), messages
    assert "(a sparse GP through 2 inducing impacts: try more)" in messages[0]


def test_auxiliary_outputs_take_their_own_inducing_points_and_keep_them_through_save_load(tmp_path):
    """``auxiliary_inducing_points``: the outputs of AUXILIARY_OUTPUTS get sparse GPs through that
    many inducing impacts, the others through ``inducing_points``; a model file keeps the setting,
    and one written before it existed loads it as None."""
    from rockbounce.surrogate.artifact import AUXILIARY_OUTPUTS
    from rockbounce.surrogate.process import SparseGaussianProcess

    X = sample_inputs(90, np.random.default_rng(27))
    Y = {name: y + 0.01 * np.std(y) for name, y in analytic_outputs(X).items()}
    model = fit(X, Y, restarts=1, seed=0, inducing_points=40, auxiliary_inducing_points=15)
    for name, process in model.processes.items():
        assert isinstance(process, SparseGaussianProcess), name
        assert len(process.x) == (15 if name in AUXILIARY_OUTPUTS else 40), name
    assert {name for name in model.processes if name in AUXILIARY_OUTPUTS}, "the test needs an auxiliary output"
    path = tmp_path / "auxiliary.nc"
    model.save(path)
    loaded = load(path)
    assert loaded.fit_settings["auxiliary_inducing_points"] == 15
    assert {name: len(p.x) for name, p in loaded.processes.items()} == {
        name: len(p.x) for name, p in model.processes.items()
    }
    import h5py

    with h5py.File(path, "a") as handle:  # as a file written before the setting existed
        del handle.attrs["fit_auxiliary_inducing_points"]
    older = load(path)
    assert older.fit_settings["auxiliary_inducing_points"] is None
    assert {name: len(p.x) for name, p in older.processes.items()} == {
        name: len(p.x) for name, p in model.processes.items()
    }
    with pytest.raises(ValueError, match="auxiliary_inducing_points=0 is invalid"):
        fit(X, Y, auxiliary_inducing_points=0)


def test_a_sparse_gp_can_take_the_hyperparameters_of_an_exact_gp_on_a_subset_of_its_runs(tmp_path):
    """``hyperparameter_runs``: each sparse GP's hyperparameters are the exact GP's on a space-filling
    subset of that many of its runs (not the evidence bound's optimum on all of them), and its
    posterior is the sparse one through the inducing inputs on every run; the setting survives a
    save/load, a file without it loads it as None, and it is refused without inducing points."""
    from rockbounce.surrogate import gp
    from rockbounce.surrogate.fitting import space_filling_rows
    from rockbounce.surrogate.process import SparseGaussianProcess

    X = sample_inputs(120, np.random.default_rng(41))
    Y = {name: y for name, y in analytic_outputs(X).items() if name in ("Rn", "RTE")}
    Y = {name: y + 0.01 * np.std(y) * np.random.default_rng(42).standard_normal(len(y)) for name, y in Y.items()}
    model = fit(X, Y, restarts=1, seed=0, inducing_points=50, hyperparameter_runs=60)
    bound = fit(X, Y, restarts=1, seed=0, inducing_points=50)
    x01 = model.scale_inputs(X)
    queries = sample_inputs(20, np.random.default_rng(43))
    for name, y in Y.items():
        transform, process = model.transforms[name], model.processes[name]
        z, gradient = transform.standardise(transform.to_unbounded(y)), transform.noise_gradient(y)
        rows = space_filling_rows(x01, 60)
        assert len(rows) == 60
        exact, _ = gp.train(x01[rows], z[rows], "matern52", 1, np.random.default_rng(0), gradient[rows])
        assert np.array_equal(process.hyperparameters.to_log(), exact.hyperparameters.to_log()), name
        assert not np.array_equal(process.hyperparameters.to_log(), bound.processes[name].hyperparameters.to_log())
        assert isinstance(process, SparseGaussianProcess) and np.array_equal(process.x, bound.processes[name].x)
        expected = SparseGaussianProcess(x01, z, "matern52", exact.hyperparameters, process.x, gradient)
        for a, b in zip(process.predict(model.scale_inputs(queries)), expected.predict(model.scale_inputs(queries))):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    path = tmp_path / "subset_hyperparameters.nc"
    model.save(path)
    assert load(path).fit_settings["hyperparameter_runs"] == 60
    import h5py

    with h5py.File(path, "a") as handle:  # as a file written before the setting existed
        del handle.attrs["fit_hyperparameter_runs"]
    assert load(path).fit_settings["hyperparameter_runs"] is None
    with pytest.raises(ValueError, match="hyperparameter_runs=60 is invalid: allowed with inducing_points"):
        fit(X, Y, restarts=1, hyperparameter_runs=60)
    with pytest.raises(ValueError, match="hyperparameter_runs=0 is invalid"):
        fit(X, Y, inducing_points=50, hyperparameter_runs=0)
    with pytest.raises(ValueError, match="hyperparameter_rows: allowed with inducing inputs only"):
        gp.train(x01, z, "matern52", 1, np.random.default_rng(0), hyperparameter_rows=rows)


def test_kfold_of_a_sparse_model_refits_sparse_models(monkeypatch):
    """validate's k-fold refits with the model's own settings: a sparse model's folds are sparse."""
    from rockbounce.surrogate import validation

    X = sample_inputs(60, np.random.default_rng(27))
    Y = {"Rn": analytic_outputs(X)["Rn"]}
    model = fit(X, Y, restarts=1, seed=0, inducing_points=20)
    settings = []
    original = validation.fit
    monkeypatch.setattr(
        validation, "fit", lambda *a, **kw: settings.append(kw.get("inducing_points")) or original(*a, **kw)
    )
    report = validation.validate(model, X, Y, k=2)
    assert settings == [20, 20] and np.isfinite(report["kfold"]["Rn"]["rmse"])


def test_a_sparse_fit_learns_what_the_exact_fit_learns():
    """Through a quarter of the runs as inducing inputs the sparse GP's error on new impacts stays
    near the exact GP's (a poor start once led the bound to a flat, all-noise model: error ~ spread)."""
    rng = np.random.default_rng(28)
    X, X_new = sample_inputs(160, rng), sample_inputs(200, rng)
    truth = analytic_outputs(np.concatenate([X, X_new]))["Rn"]
    y = truth[:160] + 0.01 * rng.standard_normal(160)
    errors = {}
    for inducing in (None, 40):
        model = fit(X, {"Rn": y}, restarts=1, seed=0, inducing_points=inducing)
        errors[inducing] = np.sqrt(np.mean((model.predict_mean(X_new, ["Rn"])["Rn"] - truth[160:]) ** 2))
    assert errors[40] < 2.0 * errors[None] + 0.005 < 0.2 * np.std(truth)


def test_a_model_of_vn_out_ratio_derives_rn_its_intervals_draws_and_scores():
    """The normal GP learns vn_out / |v_in|: Rn = vn_out_ratio / sin(angle), with the learnt output's
    std and intervals divided alike, drawn the same way, predicted by one query as by the batch,
    scored by ``validate`` against the runs' Rn, and kept by the model file."""
    rng = np.random.default_rng(5)
    X = sample_inputs(40, rng)
    sine = np.sin(np.radians(X[:, 2]))
    Y = analytic_outputs(X)
    Y["vn_out_ratio"] = 0.3 * Y.pop("Rn") * sine
    del Y["force_max"]
    model = fit(X, Y, restarts=1, seed=0)
    assert "Rn" in model.derived_outputs and "Rn" not in model.learnt_outputs
    queries = sample_inputs(6, rng)
    query_sine = np.sin(np.radians(queries[:, 2]))
    learnt = model.predict_with_intervals(queries, ("vn_out_ratio",), (0.95,))["vn_out_ratio"]
    derived = model.predict_with_intervals(queries, ("Rn",), (0.95,))["Rn"]
    np.testing.assert_allclose(derived[0], learnt[0] / query_sine, rtol=1e-12)
    np.testing.assert_allclose(derived[1], learnt[1] / query_sine, rtol=1e-12)
    for bound in (0, 1):
        np.testing.assert_allclose(derived[2][0.95][bound], learnt[2][0.95][bound] / query_sine, rtol=1e-12)
    one = model.predict(queries[2], ("Rn",))["Rn"]
    np.testing.assert_allclose(one[0], derived[0][2], rtol=1e-10)
    draws = model.sample(queries, ("Rn", "vn_out_ratio"), np.random.default_rng(0))
    np.testing.assert_allclose(
        draws["Rn"] * query_sine, model.sample(queries, ("vn_out_ratio",), np.random.default_rng(0))["vn_out_ratio"]
    )
    test = sample_inputs(20, rng)
    Y_test = analytic_outputs(test)
    Y_test["vn_out_ratio"] = 0.3 * Y_test["Rn"] * np.sin(np.radians(test[:, 2]))
    report = validate(model, X, Y, test, {"Rn": 0.3 * Y_test["Rn"]}, k=0)
    assert set(report["holdout"]) == {"Rn"}
    assert report["holdout"]["Rn"]["rmse"] < report["baselines"]["constant"]["Rn"]["rmse"]
    with pytest.raises(KeyError, match="unknown output"):
        model.predict(queries, ("force_max",))


def test_a_model_of_spin_out_ratio_derives_omega_out_and_r_omega_and_keeps_them_in_its_file(tmp_path):
    """The spin GP learns omega_out R / |v_in|: omega_out = spin_out_ratio |v_in| / R and R_omega =
    spin_out_ratio / (omega_in R / |v_in|), their std and intervals scaled alike, one query as the
    batch, scored by ``validate`` against the runs' omega_out, and kept by the model file."""
    from rockbounce.surrogate.training import spin_out_ratio

    rng = np.random.default_rng(6)
    X = sample_inputs(40, rng)
    Y = analytic_outputs(X)
    Y["spin_out_ratio"] = spin_out_ratio(Y.pop("omega_out"), X, INPUT_NAMES)
    del Y["force_max"]
    model = fit(X, Y, restarts=1, seed=0)
    assert model.spin_output == "spin_out_ratio" and {"omega_out", "R_omega"} <= set(model.derived_outputs)
    queries = sample_inputs(6, rng)
    rolling = queries[:, 1] / queries[:, 0]  # |v_in| / R [1/s]
    got = model.predict_with_intervals(queries, ("spin_out_ratio", "omega_out", "R_omega"), (0.95,))
    learnt, omega_out, r_omega = got["spin_out_ratio"], got["omega_out"], got["R_omega"]
    for k in (0, 1):
        np.testing.assert_allclose(omega_out[k], learnt[k] * rolling, rtol=1e-12)
    np.testing.assert_allclose(r_omega[0], omega_out[0] / queries[:, 3], rtol=1e-10)
    np.testing.assert_allclose(r_omega[1], omega_out[1] / np.abs(queries[:, 3]), rtol=1e-10)
    for bound in (0, 1):
        np.testing.assert_allclose(omega_out[2][0.95][bound], learnt[2][0.95][bound] * rolling, rtol=1e-12)
    low, high = r_omega[2][0.95]
    assert np.all(low <= r_omega[0]) and np.all(r_omega[0] <= high)  # a negative omega_in swaps the bounds
    for i in (0, 3):
        one = model.predict(queries[i], ("omega_out", "R_omega"))
        np.testing.assert_allclose(one["omega_out"][0][0], omega_out[0][i], rtol=1e-10)
        np.testing.assert_allclose(one["R_omega"][0][0], r_omega[0][i], rtol=1e-10)
    test = sample_inputs(20, rng)
    Y_test = analytic_outputs(test)
    report = validate(
        model, X, Y, test, {"spin_out_ratio": spin_out_ratio(Y_test["omega_out"], test, INPUT_NAMES)}, k=0
    )
    assert set(report["holdout"]) == {"spin_out_ratio", "omega_out"}
    np.testing.assert_allclose(  # scored against the runs' own omega_out
        report["holdout"]["omega_out"]["rmse"],
        np.sqrt(np.mean((model.predict_mean(test, ("omega_out",))["omega_out"] - Y_test["omega_out"]) ** 2)),
        rtol=1e-9,
    )
    assert report["holdout"]["omega_out"]["rmse"] < report["baselines"]["constant"]["omega_out"]["rmse"]
    model.save(tmp_path / "spin.nc")
    loaded = load(tmp_path / "spin.nc")
    assert loaded.spin_output == "spin_out_ratio"
    np.testing.assert_allclose(loaded.predict_mean(queries, ("omega_out",))["omega_out"], omega_out[0], rtol=1e-12)


def test_calibrated_intervals_follow_a_heavy_tailed_noise_where_gaussian_ones_miss(tmp_path):
    """Runs scattered by a heavy-tailed noise, skewed low (the simulator's shape:
    benchmarks/residual_tails.py): the GP's Gaussian intervals cover too much in the core and too
    little in the tails of fresh runs; calibrated on its out-of-fold residuals they cover their
    nominal fraction; one query, a batch and a save/load agree; draws follow the same shape; too
    few runs to pin the tails are refused."""
    from rockbounce.surrogate.calibration import MIN_RESIDUALS, PROBABILITIES
    from rockbounce.surrogate.fitting import calibrated

    rng = np.random.default_rng(8)

    def truth(X):
        return 3.0 * np.sin(2.0 * X[:, 2] / 90.0) + 0.2 * X[:, 1]

    def noise(n):
        t = rng.standard_t(2.5, n)
        return 0.1 * np.where(t < 0.0, 1.6 * t, t)

    X = sample_inputs(1500, rng)
    gaussian = fit(X, {"omega_out": truth(X) + noise(len(X))}, restarts=1, inducing_points=40)
    model = calibrated(gaussian)
    assert set(model.residual_quantiles) == {"omega_out"} and not gaussian.residual_quantiles
    X_new = sample_inputs(4000, rng)
    fresh = truth(X_new) + noise(len(X_new))
    coverage = {}
    for label, surrogate in (("gaussian", gaussian), ("calibrated", model)):
        intervals = surrogate.predict_intervals(X_new, (0.68, 0.95, 0.99))["omega_out"]
        coverage[label] = {level: np.mean((low <= fresh) & (fresh <= high)) for level, (low, high) in intervals.items()}
    assert max(abs(value - level) for level, value in coverage["gaussian"].items()) > 0.05, coverage
    # within 3 standard errors: of the two tail quantiles of the training residuals, and of the fresh share
    tail = {level: (1.0 - level) / 2.0 for level in coverage["calibrated"]}
    error = {level: np.sqrt(2 * p * (1 - p) / len(X) + level * (1 - level) / len(X_new)) for level, p in tail.items()}
    assert all(abs(value - level) < 3 * error[level] for level, value in coverage["calibrated"].items()), coverage
    np.testing.assert_array_equal(model.predict(X_new)["omega_out"][0], gaussian.predict(X_new)["omega_out"][0])
    one = model.predict_intervals(X_new[:1], (0.95,))["omega_out"][0.95]
    batch = model.predict_intervals(X_new[:2], (0.95,))["omega_out"][0.95]
    np.testing.assert_allclose([one[0][0], one[1][0]], [batch[0][0], batch[1][0]], rtol=1e-12)
    path = tmp_path / "calibrated.nc"
    model.save(path)
    loaded = load(path)
    np.testing.assert_array_equal(loaded.residual_quantiles["omega_out"], model.residual_quantiles["omega_out"])
    before, after = (surrogate.predict_intervals(X_new[:50])["omega_out"][0.95] for surrogate in (model, loaded))
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)
    draws = model.sample(np.repeat(X_new[:1], 40000, axis=0), ["omega_out"], np.random.default_rng(9))["omega_out"]
    low, high = (bound[0] for bound in one)
    assert abs(np.mean(draws < low) - 0.025) < 0.004 and abs(np.mean(draws > high) - 0.025) < 0.004
    with pytest.raises(ValueError, match=f"omega_out: calibration needs at least {MIN_RESIDUALS} residuals"):
        calibrated(fit(X[:200], {"omega_out": truth(X[:200])}, restarts=1))
    with pytest.raises(ValueError, match="non-decreasing"):
        gaussian.with_residual_quantiles({"omega_out": np.arange(len(PROBABILITIES))[::-1]})


def test_a_calibration_banded_along_an_input_covers_where_the_scatter_changes_along_it(tmp_path):
    """Runs whose scatter falls with the speed (the simulator's: slow impacts scatter most,
    benchmarks/holdout_repeats.py by_velocity): one calibration per output covers too little of
    the slow thirds' fresh runs and too much of the fast ones'; banded along the speed, every third
    is covered within 0.03 of nominal; one query, a batch and a save/load agree; draws follow the
    band's shape; a band input that is not an input, or too few runs for two bands, are refused."""
    from rockbounce.surrogate.calibration import MIN_BAND_RESIDUALS
    from rockbounce.surrogate.fitting import calibrated

    rng = np.random.default_rng(11)
    speed = INPUT_NAMES.index("velocity")

    def truth(X):
        return 3.0 * np.sin(2.0 * X[:, 2] / 90.0) + 0.2 * X[:, 1]

    def noise(X):
        return 0.3 * (X[:, speed].min() / X[:, speed]) * rng.standard_normal(len(X))

    X = sample_inputs(1500, rng)
    gaussian = fit(X, {"omega_out": truth(X) + noise(X)}, restarts=1, inducing_points=40)
    single, banded = calibrated(gaussian), calibrated(gaussian, along="velocity")
    assert banded.residual_bands["omega_out"][0] == "velocity" and banded.residual_quantiles["omega_out"].shape[0] == 3
    X_new = sample_inputs(6000, rng)
    fresh = truth(X_new) + noise(X_new)
    thirds = np.digitize(X_new[:, speed], np.quantile(X_new[:, speed], [1 / 3, 2 / 3]))
    coverage = {}
    for label, surrogate in (("single", single), ("banded", banded)):
        low, high = surrogate.predict_intervals(X_new, (0.95,))["omega_out"][0.95]
        inside = (low <= fresh) & (fresh <= high)
        coverage[label] = [float(np.mean(inside[thirds == k])) for k in range(3)]
    assert max(abs(value - 0.95) for value in coverage["single"]) > 0.04, coverage
    assert all(abs(value - 0.95) < 0.03 for value in coverage["banded"]), coverage
    one = banded.predict_intervals(X_new[:1], (0.95,))["omega_out"][0.95]
    batch = banded.predict_intervals(X_new[:3], (0.95,))["omega_out"][0.95]
    np.testing.assert_allclose([one[0][0], one[1][0]], [batch[0][0], batch[1][0]], rtol=1e-12)
    path = tmp_path / "banded.nc"
    banded.save(path)
    loaded = load(path)
    assert loaded.residual_bands["omega_out"][0] == "velocity"
    np.testing.assert_array_equal(loaded.residual_bands["omega_out"][1], banded.residual_bands["omega_out"][1])
    for a, b in zip(
        banded.predict_intervals(X_new[:50])["omega_out"][0.95], loaded.predict_intervals(X_new[:50])["omega_out"][0.95]
    ):
        np.testing.assert_array_equal(a, b)
    slow = X_new[np.argmin(X_new[:, speed])][None, :]
    low, high = (bound[0] for bound in banded.predict_intervals(slow, (0.95,))["omega_out"][0.95])
    draws = banded.sample(np.repeat(slow, 40000, axis=0), ["omega_out"], np.random.default_rng(12))["omega_out"]
    assert abs(np.mean(draws < low) - 0.025) < 0.004 and abs(np.mean(draws > high) - 0.025) < 0.004
    with pytest.raises(ValueError, match="along: 'speed' is not a band input"):
        calibrated(gaussian, along="speed")
    few = X[: 2 * MIN_BAND_RESIDUALS - 1]
    model_of_few = fit(few, {"omega_out": truth(few) + noise(few)}, restarts=1, inducing_points=40)
    with pytest.raises(ValueError, match=f"at least {2 * MIN_BAND_RESIDUALS} residuals"):
        calibrated(model_of_few, along="velocity")


def test_each_output_is_banded_along_its_own_input(tmp_path):
    """One output scatters less as the speed grows, another more as the angle does, a third less as
    the normal speed |v_in| sin(angle) grows (as Rn, residual_spread.json): each banded along its own
    band input covers every third of it within 0.03 of nominal, where the speed's bands leave the
    others' thirds off; one query equals the
    batch, a save/load round trip keeps every band, draws follow each output's bands; a mapping
    that leaves out an output or names what is not an input or a learnt output is refused."""
    from rockbounce.surrogate.fitting import calibrated

    rng = np.random.default_rng(13)
    speed, angle = INPUT_NAMES.index("velocity"), INPUT_NAMES.index("angle")

    def outputs(X):
        slow = 0.3 * (X[:, speed].min() / X[:, speed]) * rng.standard_normal(len(X))
        steep = 0.03 * np.exp(2.0 * X[:, angle] / 90.0) * rng.standard_normal(len(X))
        normal = X[:, speed] * np.sin(np.radians(X[:, angle]))
        slow_normal = 0.3 * (1.0 + normal.min()) / (1.0 + normal) * rng.standard_normal(len(X))
        return {
            "omega_out": 3.0 * np.sin(2.0 * X[:, 2] / 90.0) + 0.2 * X[:, 1] + slow,
            "force_max": np.exp(1.0 + 2.0 * np.sin(2.0 * X[:, angle] / 90.0) + 0.05 * X[:, 1] + steep),
            "contact_duration": np.exp(-3.0 + 0.5 * np.cos(2.0 * X[:, angle] / 90.0) + slow_normal),
        }

    X = sample_inputs(1500, rng)
    gaussian = fit(X, outputs(X), restarts=1, inducing_points=40)
    own = {"omega_out": "velocity", "force_max": "angle", "contact_duration": "normal_speed"}
    banded, common = calibrated(gaussian, along=own), calibrated(gaussian, along="velocity")
    assert {name: band[0] for name, band in banded.residual_bands.items()} == own
    again = calibrated(common, along=own)  # a banded model calibrated anew: its residuals are its GPs'
    for name in own:
        np.testing.assert_array_equal(again.residual_quantiles[name], banded.residual_quantiles[name])
    X_new = sample_inputs(6000, rng)
    fresh = outputs(X_new)

    normal_speed = X_new[:, speed] * np.sin(np.radians(X_new[:, angle]))

    def coverage_by_third(surrogate, name, values):
        thirds = np.digitize(values, np.quantile(values, [1 / 3, 2 / 3]))
        low, high = surrogate.predict_intervals(X_new, (0.95,), (name,))[name][0.95]
        inside = (low <= fresh[name]) & (fresh[name] <= high)
        return [float(np.mean(inside[thirds == k])) for k in range(3)]

    for name, values in (
        ("omega_out", X_new[:, speed]),
        ("force_max", X_new[:, angle]),
        ("contact_duration", normal_speed),
    ):
        covered = coverage_by_third(banded, name, values)
        assert all(abs(value - 0.95) < 0.03 for value in covered), (name, covered)
        if name != "omega_out":  # banded along the speed, its thirds are off
            along_speed = coverage_by_third(common, name, values)
            assert max(abs(value - 0.95) for value in along_speed) > 0.04, (name, along_speed)
    for x in X_new[:5]:
        one = banded.predict_one(x, ("omega_out", "force_max", "contact_duration"), (0.95,))
        batch = banded.predict_intervals(X_new[:5], (0.95,), ("omega_out", "force_max", "contact_duration"))
        row = int(np.flatnonzero((X_new[:5] == x).all(axis=1))[0])
        for name in ("omega_out", "force_max", "contact_duration"):
            low, high = one[name][2][0.95]
            np.testing.assert_allclose([low, high], [batch[name][0.95][0][row], batch[name][0.95][1][row]], rtol=1e-12)
    path = tmp_path / "own_bands.nc"
    banded.save(path)
    loaded = load(path)
    for name in own:
        assert loaded.residual_bands[name][0] == own[name]
        np.testing.assert_array_equal(loaded.residual_bands[name][1], banded.residual_bands[name][1])
        for a, b in zip(
            banded.predict_intervals(X_new[:50])[name][0.95], loaded.predict_intervals(X_new[:50])[name][0.95]
        ):
            np.testing.assert_array_equal(a, b)
    steepest = X_new[np.argmax(X_new[:, angle])][None, :]
    low, high = (bound[0] for bound in banded.predict_intervals(steepest, (0.95,))["force_max"][0.95])
    draws = banded.sample(np.repeat(steepest, 40000, axis=0), ["omega_out", "force_max"], np.random.default_rng(14))
    assert abs(np.mean(draws["force_max"] < low) - 0.025) < 0.004
    assert abs(np.mean(draws["force_max"] > high) - 0.025) < 0.004
    with pytest.raises(ValueError, match="along: 'force_max' has no band input"):
        calibrated(gaussian, along={"omega_out": "velocity"})
    with pytest.raises(ValueError, match="along: 'Rn' is not a learnt output"):
        calibrated(gaussian, along={**own, "Rn": "angle"})
    with pytest.raises(ValueError, match="along: 'speed' is not a band input"):
        calibrated(gaussian, along={**own, "force_max": "speed"})
    with pytest.raises(ValueError, match="one number of bands"):
        banded.with_residual_quantiles(
            banded.residual_quantiles, {**banded.residual_bands, "force_max": ("angle", np.array([10.0, 50.0]))}
        )
