import math

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from rockbounce.sampler import (
    extend_design,
    latin_hypercube,
    narrow_space,
    parse_fix,
    parse_range,
    space_from_dict,
    space_to_dict,
    validate_points,
)
from rockbounce.space import DOMAIN, INPUT_NAMES, ParameterError


def unit(X, space):
    low = np.array([space[n].low for n in INPUT_NAMES])
    high = np.array([space[n].high for n in INPUT_NAMES])
    free = high > low
    return (X[:, free] - low[free]) / (high[free] - low[free])


def test_narrow_space_fix_and_range():
    space = narrow_space({"omega": 0}, {"radius": (0.3, 1.0)})
    assert list(space) == list(INPUT_NAMES)
    assert (space["omega"].low, space["omega"].high) == (0.0, 0.0)
    assert (space["radius"].low, space["radius"].high) == (0.3, 1.0)
    assert space["velocity"] == DOMAIN["velocity"]
    assert space["radius"].units == DOMAIN["radius"].units
    assert narrow_space() == DOMAIN and narrow_space() is not DOMAIN


@pytest.mark.parametrize(
    "fix, ranges, field",
    [
        ({"mass": 1.0}, None, "mass"),
        (None, {"spin": (0, 1)}, "spin"),
        ({"radius": 5.0}, None, "radius"),
        ({"angle": math.nan}, None, "angle"),
        ({"angle": "steep"}, None, "angle"),
        (None, {"velocity": (1.0, 10.0)}, "velocity"),
        (None, {"velocity": (10.0, 10.0)}, "velocity"),
        (None, {"velocity": (20.0, 10.0)}, "velocity"),
        (None, {"omega": (math.nan, 1.0)}, "omega"),
        (None, {"omega": (1.0,)}, "omega"),
        ({"omega": 0}, {"omega": (-1, 1)}, "omega"),
    ],
)
def test_narrow_space_errors_name_field_and_range(fix, ranges, field):
    with pytest.raises(ParameterError) as info:
        narrow_space(fix, ranges)
    assert info.value.field == field
    if field in DOMAIN and not (fix and ranges):
        assert DOMAIN[field].describe() in str(info.value)


def test_parse_fix_and_range():
    assert parse_fix("omega=0") == ("omega", 0.0)
    assert parse_fix(" angle = 45 ") == ("angle", 45.0)
    assert parse_range("radius=0.3:1") == ("radius", (0.3, 1.0))
    assert parse_range("omega=-10:-2.5") == ("omega", (-10.0, -2.5))
    name, value = parse_fix("velocity=7")
    assert narrow_space({name: value})["velocity"].high == 7.0


@pytest.mark.parametrize("text", ["omega", "omega=", "=0", "spin=0", "omega:0"])
def test_parse_fix_malformed(text):
    with pytest.raises(ParameterError, match="NAME=VALUE"):
        parse_fix(text)


@pytest.mark.parametrize(
    "text", ["radius=0.3", "radius=0.3-1", "radius=0.3:", "radius=:1", "radius=0.3:0.5:1", "mass=1:2"]
)
def test_parse_range_malformed(text):
    with pytest.raises(ParameterError, match="NAME=LOW:HIGH"):
        parse_range(text)


@pytest.mark.parametrize(
    "text, field",
    [("radius=a:1", "radius"), ("radius=1:0.5", "radius"), ("radius=0.1:1", "radius"), ("omega=x", "omega")],
)
def test_parse_bad_values_name_the_parameter(text, field):
    parse = parse_range if ":" in text else parse_fix
    with pytest.raises(ParameterError) as info:
        parse(text)
    assert info.value.field == field


def test_space_dict_round_trip():
    space = narrow_space({"omega": 0}, {"angle": (20, 60)})
    as_dict = space_to_dict(space)
    assert as_dict["omega"] == [0.0, 0.0] and as_dict["angle"] == [20.0, 60.0]
    assert space_from_dict(as_dict) == space


def test_latin_hypercube_shape_bounds_strata_and_seed():
    space = narrow_space({"omega": 0.0}, {"radius": (0.3, 1.0)})
    n = 16
    X = latin_hypercube(n, space, seed=3)
    assert X.shape == (n, 4)
    validate_points(X, space)
    assert np.all(X[:, INPUT_NAMES.index("omega")] == 0.0)
    for column in np.floor(unit(X, space) * n).T:  # one point per stratum in every free column
        assert sorted(column) == list(range(n))
    np.testing.assert_array_equal(X, latin_hypercube(n, space, seed=3))
    assert not np.array_equal(X, latin_hypercube(n, space, seed=4))


def test_latin_hypercube_one_point_and_all_fixed():
    assert latin_hypercube(1, DOMAIN, 0).shape == (1, 4)
    fixed = narrow_space({"radius": 1, "velocity": 10, "angle": 45, "omega": 0})
    np.testing.assert_array_equal(latin_hypercube(3, fixed, 0), [[1, 10, 45, 0]] * 3)


@pytest.mark.parametrize("n", [True, 0, -3, 2.0, "5", None])
def test_latin_hypercube_rejects_bad_n(n):
    with pytest.raises(ParameterError) as info:
        latin_hypercube(n, DOMAIN, 0)
    assert info.value.field == "n"


def test_latin_hypercube_rejects_incomplete_space():
    space = dict(DOMAIN)
    del space["omega"]
    with pytest.raises(ParameterError):
        latin_hypercube(4, space, 0)


def test_extend_design_is_more_space_filling_than_naive_append():
    space = narrow_space({"omega": 0.0})
    extended, naive = [], []
    for seed in range(4):
        existing = latin_hypercube(12, space, seed)
        new = extend_design(existing, 10, space, seed=100 + seed)
        assert new.shape == (10, 4)
        validate_points(new, space)
        assert np.all(new[:, INPUT_NAMES.index("omega")] == 0.0)
        extended.append(pdist(unit(np.vstack([existing, new]), space)).min())
        naive.append(pdist(unit(np.vstack([existing, latin_hypercube(10, space, 100 + seed)]), space)).min())
    assert np.mean(extended) > np.mean(naive)


def test_extend_design_keeps_new_batch_a_latin_hypercube_and_is_reproducible():
    existing = latin_hypercube(8, DOMAIN, 0)
    new = extend_design(existing, 6, DOMAIN, seed=1)
    for column in np.floor(unit(new, DOMAIN) * 6).T:
        assert sorted(column) == list(range(6))
    np.testing.assert_array_equal(new, extend_design(existing, 6, DOMAIN, seed=1))
    assert extend_design(np.empty((0, 4)), 1, DOMAIN, seed=2).shape == (1, 4)


@pytest.mark.parametrize(
    "existing, n_new, field",
    [(np.zeros((3, 3)), 2, "existing"), (np.full((2, 4), np.nan), 2, "existing"), (np.ones((2, 4)), 0, "n_new")],
)
def test_extend_design_rejects_bad_input(existing, n_new, field):
    with pytest.raises(ParameterError) as info:
        extend_design(existing, n_new, DOMAIN, seed=0)
    assert info.value.field == field


def test_validate_points_names_column_and_row():
    space = narrow_space(ranges={"velocity": (5, 10)})
    X = latin_hypercube(5, space, 0)
    assert validate_points(X, space) is not None
    bad = X.copy()
    bad[3, INPUT_NAMES.index("velocity")] = 12.0
    with pytest.raises(ParameterError, match="row 3") as info:
        validate_points(bad, space)
    assert info.value.field == "velocity" and info.value.row == 3
    assert space["velocity"].describe() in str(info.value)
    bad = X.copy()
    bad[1, INPUT_NAMES.index("angle")] = np.nan
    with pytest.raises(ParameterError, match="row 1") as info:
        validate_points(bad, space)
    assert info.value.field == "angle"
    with pytest.raises(ParameterError, match=r"\(n, 4\)"):
        validate_points(X[:, :3], space)


def test_imse_batch_fills_the_largest_gap_first_and_never_repeats():
    from rockbounce.sampler import imse_batch
    from rockbounce.surrogate.process import GaussianProcess, Hyperparameters

    observed = np.array([[0.0], [0.05], [1.0]])
    process = GaussianProcess(observed, np.zeros(3), "matern52", Hyperparameters(1.0, np.array([0.15]), 1e-3, 1e-6))
    integration = np.linspace(0.0, 1.0, 101)[:, None]
    candidates = np.linspace(0.0, 1.0, 41)[:, None]
    points = np.vstack([integration, candidates])
    chosen = imse_batch(process.posterior_covariance(points, points), len(integration), 1e-4, 3)
    assert len(set(chosen.tolist())) == 3
    first, *rest = candidates[chosen, 0]
    assert 0.35 <= first <= 0.65  # the middle of the widest gap, between 0.05 and 1
    assert all(abs(x - first) > 0.15 for x in rest)  # the update spreads the batch
    with pytest.raises(ValueError, match="size"):
        imse_batch(process.posterior_covariance(points, points), len(integration), 1e-4, 42)
