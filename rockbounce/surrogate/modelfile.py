"""The surrogate's file: one NetCDF-4/HDF5 file that holds everything needed to predict.

Training inputs and outputs (and which runs train each output), hyperparameters,
transforms, domain bounds and the inputs seen on a log scale, the jitter used, the
optimiser restarts, the provenance and the rockbounce version.  Loading refactorises the
covariance with the stored jitter, so predictions after a save/load round trip are
bit-identical.

``write`` builds the file with xarray (h5netcdf engine: the ``train`` extra); ``read``
needs h5py alone, so that the query path installs light.
"""

from __future__ import annotations

import json
import os

import h5py
import numpy as np

from ..space import INPUT_NAMES, LEARNT_ONLY_OUTPUTS, OUTPUTS
from .calibration import PROBABILITIES
from .scaling import InputScaling
from .process import GaussianProcess, Hyperparameters, SparseGaussianProcess, TrainingReport
from .transforms import Transform

FILE_FORMAT = "rockbounce-surrogate"
FILE_FORMAT_VERSION = 9  # 2: vt_out_ratio bounded by TANGENTIAL_BOUND = 2, not 1; 3: physical noise;
# 4: trained runs per output; 5: log-scaled inputs; 6: sparse GPs (their inducing runs); 7: calibrated
# intervals (residual quantiles); 8: calibrations banded along an input (quantiles per band); 9: each
# output's calibration banded along an input of its own
READABLE_VERSIONS = (5, 6, 7, 8, 9)  # a version-5 file has exact GPs only, a version-6 one Gaussian intervals


def write(model, path: str | os.PathLike) -> None:
    """Write ``model`` (a ``Surrogate``) to ``path``."""
    import xarray as xr

    names = list(model.learnt_outputs)
    processes = [model.processes[name] for name in names]
    transforms = [model.transforms[name] for name in names]
    reports = [model.reports[name] for name in names]
    output_units = [{**OUTPUTS, **LEARNT_ONLY_OUTPUTS}[name].units for name in names]
    x01 = model.scaling.unit(model.inputs)
    inducing = [_inducing_runs(model, name, x01) for name in names]
    width = max([len(runs) for runs in inducing] + [0])
    inducing_run = np.full((len(names), width), -1, dtype=np.int64)
    for i, runs in enumerate(inducing):
        inducing_run[i, : len(runs)] = runs
    bands = model.residual_bands
    band_centres = np.zeros((len(names), 1)) if bands is None else np.stack([bands[name][1] for name in names])
    residual_quantile = np.full((len(names), band_centres.shape[1], len(PROBABILITIES)), np.nan)
    for i, name in enumerate(names):
        if name in model.residual_quantiles:
            residual_quantile[i] = model.residual_quantiles[name]
    dataset = xr.Dataset(
        {
            "inputs": (("run", "input"), model.inputs, {"long_name": "training impact inputs, physical units"}),
            "training_outputs": (
                ("output", "run"),
                np.stack([model.training_outputs[n] for n in names]),
                {"long_name": "training outputs, physical units (NaN: run dropped)", "units_by_output": output_units},
            ),
            "trained": (
                ("output", "run"),
                np.stack([model.trained[n] for n in names]).astype(np.int8),
                {"long_name": "1 where the run trains this output's GP"},
            ),
            "domain_low": (
                ("input",),
                model.domain_low,
                {"long_name": "lower bound of the [0, 1] input scaling, physical units"},
            ),
            "domain_high": (
                ("input",),
                model.domain_high,
                {"long_name": "upper bound of the [0, 1] input scaling, physical units"},
            ),
            "transform_kind": (("output",), np.array([t.kind for t in transforms], dtype=object)),
            "transform_loc": (("output",), np.array([t.loc for t in transforms])),
            "transform_scale": (("output",), np.array([t.scale for t in transforms])),
            "transform_eps": (("output",), np.array([t.eps for t in transforms])),
            "transform_spread": (
                ("output",),
                np.array([t.spread for t in transforms]),
                {"long_name": "std of the physical training outputs: unit of physical_noise"},
            ),
            "amplitude": (
                ("output",),
                np.array([p.hyperparameters.amplitude for p in processes]),
                {"long_name": "GP signal std, standardised scale"},
            ),
            "lengthscale": (
                ("output", "input"),
                np.stack([p.hyperparameters.lengthscales for p in processes]),
                {"long_name": "GP lengthscales on the [0, 1] input scale"},
            ),
            "noise": (
                ("output",),
                np.array([p.hyperparameters.noise for p in processes]),
                {"long_name": "GP noise std, standardised scale"},
            ),
            "physical_noise": (
                ("output",),
                np.array([p.hyperparameters.physical_noise for p in processes]),
                {"long_name": "GP noise std constant on the physical scale, in transform_spread"},
            ),
            "jitter": (
                ("output",),
                np.array([p.jitter for p in processes]),
                {"long_name": "diagonal jitter variance used in the Cholesky factorisation"},
            ),
            "inducing_run": (
                ("output", "inducing"),
                inducing_run,
                {"long_name": "the runs whose inputs are the sparse GP's inducing inputs (-1: none; all -1: exact GP)"},
            ),
            "residual_quantile": (
                ("output", "band", "probability"),
                residual_quantile,
                {
                    "long_name": "quantiles of the output's standardised out-of-fold residuals on its unbounded "
                    "scale, its intervals' and draws' shape, per band of residual_band_input (NaN: Gaussian)"
                },
            ),
            "residual_band_centre": (
                ("output", "band"),
                band_centres,
                {
                    "long_name": "centres of the output's calibration bands of its residual_band_input (one band: unbanded)"
                },
            ),
            "restart_nll": (
                ("output", "restart"),
                np.stack([r.negative_log_likelihood for r in reports]),
                {"long_name": "final negative log marginal likelihood per optimiser start"},
            ),
            "restart_failed": (
                ("output", "restart"),
                np.stack([r.failed for r in reports]).astype(np.int8),
                {"long_name": "1 where the optimiser start ended at a non-finite likelihood"},
            ),
        },
        coords={"input": list(model.input_names), "output": names, "probability": list(PROBABILITIES)},
        attrs={
            "format": FILE_FORMAT,
            "format_version": FILE_FORMAT_VERSION,
            "kernel": model.kernel,
            "log_inputs": json.dumps(list(model.scaling.log_inputs)),
            "rockbounce_version": model.version,
            "provenance": json.dumps(model.provenance, sort_keys=True),
            "fit_restarts": model.fit_settings["restarts"],
            "fit_seed": model.fit_settings["seed"],
            "fit_auxiliary_runs": json.dumps(model.fit_settings["auxiliary_runs"]),
            "fit_inducing_points": json.dumps(model.fit_settings.get("inducing_points")),
            "fit_auxiliary_inducing_points": json.dumps(model.fit_settings.get("auxiliary_inducing_points")),
            "fit_hyperparameter_runs": json.dumps(model.fit_settings.get("hyperparameter_runs")),
            # JSON: each output's band input, in the order of the outputs ("": unbanded)
            "residual_band_input": "" if bands is None else json.dumps([bands[name][0] for name in names]),
        },
    )
    dataset.to_netcdf(path, engine="h5netcdf")


def _inducing_runs(model, name: str, x01: np.ndarray) -> np.ndarray:
    """Indices of runs of ``model.inputs`` (``x01`` on the GPs' [0, 1] scale) at the inducing inputs
    of output ``name``'s GP (empty: exact)."""
    process = model.processes[name]
    if not isinstance(process, SparseGaussianProcess):
        return np.zeros(0, dtype=np.int64)
    rows = np.flatnonzero(model.trained[name])
    # the inducing inputs are distinct training inputs: each matches its first run exactly
    matches = [rows[np.flatnonzero(np.all(x01[rows] == point, axis=1))[0]] for point in process.x]
    return np.asarray(matches, dtype=np.int64)


def _text(value) -> str:
    """An HDF5 string (bytes, numpy bytes or str) as str."""
    return value.decode() if isinstance(value, (bytes, np.bytes_)) else str(value)


def _scalar(value):
    """An attribute stored as a one-element array, as a Python scalar."""
    return np.asarray(value).reshape(-1)[0].item()


def read(path: str | os.PathLike) -> dict:
    """The ``Surrogate`` constructor's keyword arguments, from a file written by ``write``."""
    with h5py.File(path, "r") as file:
        attrs = {name: file.attrs[name] for name in file.attrs}
        if (
            _text(attrs.get("format", "")) != FILE_FORMAT
            or int(_scalar(attrs.get("format_version", -1))) not in READABLE_VERSIONS
        ):
            raise ValueError(f"{os.fspath(path)!r} is not a {FILE_FORMAT} file of version {READABLE_VERSIONS}")
        data = {name: file[name][()] for name in file if isinstance(file[name], h5py.Dataset)}
    kernel = _text(attrs["kernel"])
    inputs = np.asarray(data["inputs"], dtype=np.float64)
    low, high = data["domain_low"], data["domain_high"]
    log_inputs = json.loads(_text(attrs["log_inputs"]))
    input_names = tuple(_text(name) for name in data["input"]) if "input" in data else INPUT_NAMES
    x01 = InputScaling(low, high, log_inputs, input_names).unit(inputs)
    training_outputs, trained, transforms, processes, reports, residual_quantiles = {}, {}, {}, {}, {}, {}
    for i, name in enumerate(_text(n) for n in data["output"]):
        y = data["training_outputs"][i]
        transform = Transform(
            _text(data["transform_kind"][i]),
            float(data["transform_loc"][i]),
            float(data["transform_scale"][i]),
            float(data["transform_eps"][i]),
            float(data["transform_spread"][i]),
        )
        keep = data["trained"][i].astype(bool)
        hyperparameters = Hyperparameters(
            float(data["amplitude"][i]),
            data["lengthscale"][i].copy(),
            float(data["noise"][i]),
            float(data["physical_noise"][i]),
        )
        z = transform.standardise(transform.to_unbounded(y[keep]))
        inducing_run = data["inducing_run"][i] if "inducing_run" in data else np.zeros(0, dtype=np.int64)
        inducing_run = inducing_run[inducing_run >= 0]
        noise_gradient, jitter = transform.noise_gradient(y[keep]), float(data["jitter"][i])
        if len(inducing_run):
            processes[name] = SparseGaussianProcess(
                x01[keep], z, kernel, hyperparameters, x01[inducing_run], noise_gradient, jitter=jitter
            )
        else:
            processes[name] = GaussianProcess(x01[keep], z, kernel, hyperparameters, noise_gradient, jitter=jitter)
        reports[name] = TrainingReport(data["restart_nll"][i].copy(), data["restart_failed"][i].astype(bool))
        training_outputs[name], trained[name], transforms[name] = y, keep, transform
        if "residual_quantile" in data and np.all(np.isfinite(data["residual_quantile"][i])):
            if not np.allclose(data["probability"], PROBABILITIES):
                raise ValueError(
                    f"{os.fspath(path)!r}: its residual quantiles are at other probabilities than {PROBABILITIES}"
                )
            # a version-7 file: one unbanded row per output; version 8: (bands, probabilities)
            quantiles = data["residual_quantile"][i].astype(np.float64)
            residual_quantiles[name] = quantiles[0] if quantiles.ndim == 2 and len(quantiles) == 1 else quantiles
    band_input = _text(attrs.get("residual_band_input", ""))
    if not band_input:
        residual_bands = None
    elif int(_scalar(attrs["format_version"])) < 9:  # one input and one set of centres for every output
        residual_bands = (band_input, data["residual_band_centre"].astype(np.float64))
    else:
        centres = data["residual_band_centre"].astype(np.float64)
        residual_bands = {
            name: (input_name, centres[i])
            for i, (name, input_name) in enumerate(zip(processes, json.loads(band_input)))
        }
    return dict(
        kernel=kernel,
        inputs=inputs,
        training_outputs=training_outputs,
        trained=trained,
        transforms=transforms,
        processes=processes,
        reports=reports,
        domain_low=low,
        domain_high=high,
        log_inputs=log_inputs,
        input_names=input_names,
        residual_quantiles=residual_quantiles,
        residual_bands=residual_bands,
        provenance=json.loads(_text(attrs["provenance"])),
        version=_text(attrs["rockbounce_version"]),
        fit_settings={
            "restarts": int(_scalar(attrs["fit_restarts"])),
            "seed": int(_scalar(attrs["fit_seed"])),
            "auxiliary_runs": json.loads(_text(attrs["fit_auxiliary_runs"])),
            "inducing_points": json.loads(_text(attrs.get("fit_inducing_points", "null"))),
            "auxiliary_inducing_points": json.loads(_text(attrs.get("fit_auxiliary_inducing_points", "null"))),
            "hyperparameter_runs": json.loads(_text(attrs.get("fit_hyperparameter_runs", "null"))),
        },
    )
