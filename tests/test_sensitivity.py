"""Sobol indices: the estimator on a function with known indices, and on the surrogate."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rockbounce.api.sensitivity import RT_MAX_ANGLE, sobol_indices, sobol_indices_of
from rockbounce.cli import main
from rockbounce.space import ParameterError

# Ishigami (a = 7, b = 0.1) on [-pi, pi]^3: its indices in closed form (Sobol' & Levitan 1999).
ISHIGAMI_S1 = {"x1": 0.3139, "x2": 0.4424, "x3": 0.0}
ISHIGAMI_ST = {"x1": 0.5576, "x2": 0.4424, "x3": 0.2437}


def ishigami(x):
    return {"y": np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])}


def test_sobol_indices_of_the_ishigami_function():
    bounds = {name: (-np.pi, np.pi) for name in ISHIGAMI_S1}
    indices = sobol_indices_of(ishigami, bounds, samples=2048, seed=3)["y"]
    for key, truth in (("S1", ISHIGAMI_S1), ("ST", ISHIGAMI_ST)):
        for name, value in truth.items():
            assert indices[key][name] == pytest.approx(value, abs=0.04)
            assert indices[f"{key}_low"][name] < indices[key][name] < indices[f"{key}_high"][name]
    with pytest.raises(ParameterError) as error:
        sobol_indices_of(ishigami, bounds, samples=1000)
    assert error.value.field == "samples"


def test_sobol_indices_of_the_shipped_surrogate_over_a_sub_range():
    result = sobol_indices(ranges={"velocity": (5.0, 10.0)}, samples=256)
    assert result["ranges"]["velocity"] == [5.0, 10.0] and result["rt_angle_range"] == [10.0, RT_MAX_ANGLE]
    assert list(result["indices"]) == ["Rn", "Rt", "RTE"]
    for indices in result["indices"].values():
        assert all(-0.2 < value < 1.2 for value in indices["ST"].values())
        assert sum(indices["S1"].values()) < 1.2
    # the angle to the face drives the normal coefficient most
    assert max(result["indices"]["Rn"]["ST"], key=result["indices"]["Rn"]["ST"].get) == "angle"
    with pytest.raises(ParameterError) as error:
        sobol_indices(ranges={"velocity": (1.0, 10.0)}, samples=256)
    assert error.value.field == "velocity"


def test_sensitivity_command(capsys):
    assert main(["sensitivity", "--samples", "256", "--range", "angle=30:60", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["ranges"]["angle"] == [30.0, 60.0] and set(result["indices"]) == {"Rn", "Rt", "RTE"}
    assert main(["sensitivity", "--samples", "100"]) == 2


def test_sobol_indices_of_an_embankment_model_rank_the_facing_properties(tmp_path, capsys):
    """A model of the embankment domain: its indices are over its own inputs (the spin ratio and
    the facing's properties); an Rn that depends on the facing's friction and not on its Young's
    modulus says so, and a range outside that domain is refused naming the input."""
    from rockbounce.space import EMBANKMENT_DOMAIN
    from rockbounce.surrogate import fit

    names = tuple(EMBANKMENT_DOMAIN)
    low = np.array([EMBANKMENT_DOMAIN[name].low for name in names])
    high = np.array([EMBANKMENT_DOMAIN[name].high for name in names])
    X = low + (high - low) * np.random.default_rng(5).random((80, len(names)))
    u = (X - low) / (high - low)
    outputs = {
        "Rn": 0.15 + 0.25 * u[:, names.index("facing_friction")] + 0.1 * u[:, names.index("angle")],
        "RTE": 0.2 + 0.3 * u[:, names.index("velocity")],
    }
    model = fit(X, outputs, restarts=1, seed=0, input_names=names)
    result = sobol_indices(model, ranges={"velocity": (1.0, 10.0)}, samples=512)
    assert list(result["ranges"]) == list(names) and result["ranges"]["velocity"] == [1.0, 10.0]
    rn = result["indices"]["Rn"]
    assert rn["ST"]["facing_friction"] > 0.5 and abs(rn["ST"]["facing_young"]) < 0.05
    with pytest.raises(ParameterError) as error:
        sobol_indices(model, ranges={"omega": (0.0, 10.0)}, samples=256)
    assert error.value.field == "range"
    model.save(tmp_path / "embankment.nc")
    command = ["sensitivity", "--model", str(tmp_path / "embankment.nc"), "--samples", "256", "--json"]
    assert main([*command, "--range", "facing_friction=20:30"]) == 0
    assert json.loads(capsys.readouterr().out)["ranges"]["facing_friction"] == [20.0, 30.0]
    assert main([*command, "--range", "facing_friction=5:30"]) == 2
    assert "facing_friction" in capsys.readouterr().err
