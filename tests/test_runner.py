"""The YADE backend on tiny real scenes (smoke fidelity): no mocks of YADE."""

import json
import math
from concurrent.futures import ThreadPoolExecutor

import pytest

from rockbounce.runner import LEVELS, level_settings, restitution, simulate
from rockbounce.space import OUTPUTS, ParameterError

pytestmark = pytest.mark.yade
SMOKE = dict(fidelity="smoke", timeout=300)


@pytest.fixture(scope="module")
def normal_impact():
    return simulate(0.3, 8.0, 90.0, 0.0, **SMOKE)


def test_normal_impact_without_spin_is_symmetric(normal_impact):
    result = normal_impact
    assert result.status == "ok", result.message + result.stderr_tail
    vn_in = abs(result.vn_in)
    assert result.vn_out > 0  # the block leaves the face
    assert abs(result.vt_out) <= 0.02 * vn_in
    assert abs(result.omega_out) * 0.3 <= 0.02 * vn_in  # rim speed of the spin
    assert math.isnan(result.Rt)  # undefined at normal incidence ...
    assert abs(result.vt_out_ratio) <= 0.02  # ... while the ratio always exists
    assert 0 < result.Rn < 1 and 0 < result.RTE < 1


def test_result_schema_is_complete(normal_impact):
    flat = normal_impact.to_dict()
    for name in OUTPUTS:
        assert name in flat, name
    for name in (
        "status",
        "message",
        "radius",
        "velocity",
        "angle",
        "omega",
        "density",
        "support",
        "pfacets",
        "fidelity",
        "yade_version",
        "rockbounce_version",
        "host",
        "start_time",
    ):
        assert name in flat, name
    assert flat["yade_version"].startswith("20")
    assert flat["steps"] > 10 and flat["dt"] > 0 and flat["n_bodies"] > 100
    assert flat["force_max"] > 0 and flat["penetration_max"] > 0
    assert 0 < flat["time_to_max_penetration"] < flat["contact_duration"]


@pytest.mark.parametrize(
    "overrides, cause",
    [
        ({}, "too large: the contact point moves"),  # refused before the first step
        ({"max_travel_per_step": None}, "kinetic energy grew"),  # refusal off: the integration blows up
    ],
)
def test_absurd_time_step_is_reported_unstable(overrides, cause):
    result = simulate(0.3, 8.0, 90.0, 0.0, dt_factor=40.0, fidelity_overrides=overrides, **SMOKE)
    assert result.status == "unstable", (result.status, result.message)
    assert cause in result.message
    assert "Rn" not in result.outputs and math.isnan(result.to_dict()["Rn"])


@pytest.mark.parametrize("level", sorted(LEVELS))
def test_level_settings_are_strict_json(level):  # a campaign store keeps them as JSON without NaN/inf
    json.dumps(level_settings(level), allow_nan=False)


def test_too_short_timeout_is_reported():
    # A lean impact takes seconds even on a fast idle machine (a smoke one can end within 0.5 s).
    result = simulate(1.0, 10.0, 70.0, 0.0, fidelity="lean", timeout=0.5)
    assert result.status == "timeout", (result.status, result.message)
    assert "wall-clock limit" in result.message and result.outputs["wall_time"] < 30.0


@pytest.mark.parametrize(
    "field, kwargs",
    [
        ("radius", dict(radius=-1.0)),
        ("radius", dict(radius=float("nan"))),
        ("angle", dict(angle=0.0)),
        ("angle", dict(angle=95.0)),
        ("velocity", dict(velocity=float("inf"))),
        ("density", dict(density=0.0)),
        ("support", dict(support="rubber")),
        ("fidelity", dict(fidelity="ultra")),
        ("dt_factor", dict(dt_factor=0.0)),
        ("materials.block.young", dict(materials={"block": {"young": float("nan")}})),
        (
            "materials.support.strainStressValues",  # strain not increasing
            dict(support="elastic", materials={"support": {"strainStressValues": [(0.2, 1e6), (0.1, 2e6)]}}),
        ),
        (
            "materials.support.strainStressValues",  # a curve for the elasto-plastic supports
            dict(materials={"support": {"strainStressValues": [(0.1, 1e6), (0.2, 2e6)]}}),
        ),
        (
            "materials.support.strainStressValues",
            dict(support="elastic", materials={"support": {"strainStressValues": 3}}),
        ),
    ],
)
def test_bad_input_is_refused_before_launch(monkeypatch, field, kwargs):
    monkeypatch.setenv("ROCKBOUNCE_YADE", "/nonexistent/yade")  # a launch would fail differently
    args = dict(radius=0.3, velocity=8.0, angle=90.0, omega=0.0) | kwargs
    with pytest.raises(ParameterError) as error:
        simulate(**args)
    assert error.value.field == field
    assert field in str(error.value)


@pytest.mark.parametrize("shift", [1.0, -0.1, float("nan"), "half", True])
@pytest.mark.parametrize("field", ["grid_shift_t", "grid_shift_b"])
def test_grid_shift_outside_one_cell_is_refused(field, shift):
    with pytest.raises(ParameterError) as error:
        level_settings("lean", **{field: shift})
    assert error.value.field == field and "[0, 1)" in str(error.value)


def test_grid_shift_moves_where_the_block_lands():  # half a cell both ways: a cell centre, not a node
    on_node = simulate(0.3, 8.0, 90.0, 0.0, **SMOKE)
    in_cell = simulate(0.3, 8.0, 90.0, 0.0, **SMOKE, fidelity_overrides={"grid_shift_t": 0.5, "grid_shift_b": 0.5})
    assert on_node.status == in_cell.status == "ok", (on_node.message, in_cell.message)
    assert on_node.outputs["Rn"] != in_cell.outputs["Rn"]


def test_unknown_fidelity_setting_is_refused():
    with pytest.raises(ParameterError, match="dt_safety_typo"):
        level_settings("lean", dt_safety_typo=1)


def test_two_concurrent_runs_succeed():
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda v: simulate(0.3, v, 90.0, 0.0, **SMOKE), (6.0, 8.0)))
    assert [r.status for r in results] == ["ok", "ok"], [r.message + r.stderr_tail for r in results]
    assert results[0].penetration_max < results[1].penetration_max


def test_restitution_at_normal_incidence_is_nan_free_where_defined():
    raw = dict(
        vn_in=-10.0, vt_in=0.0, vn_out=2.0, vt_out=0.1, omega_in=0.0, omega_out=1.0, energy_in=100.0, energy_out=5.0
    )
    coefficients = restitution(raw)
    assert coefficients["Rn"] == pytest.approx(0.2)
    assert math.isnan(coefficients["Rt"]) and math.isnan(coefficients["R_omega"])
    assert coefficients["vt_out_ratio"] == pytest.approx(0.01)
    assert coefficients["RTE"] == pytest.approx(0.05)


def test_normal_impact_stays_symmetric_at_the_default_level():
    """PFacet irregularity (thesis s.7.2) must not push a normal impact sideways."""
    result = simulate(0.3, 10.0, 90.0, 0.0, timeout=600)
    assert result.status == "ok", result.message + result.stderr_tail
    assert abs(result.vt_out) / abs(result.vn_in) <= 0.02


def test_overstrained_elastic_supports_break_and_are_counted(normal_impact):
    """A wire strained past the last point of its stress-strain curve (here cut at 1 %) loses its
    interaction; the run reports how many did (none on the thesis' curve, which reaches 45 %; the
    elasto-plastic supports have none to lose)."""
    short_curve = {"support": {"strainStressValues": [(0.001923, 38461.54), (0.01, 2.0e5)]}}
    overstrained = simulate(0.3, 25.0, 90.0, 0.0, support="elastic", materials=short_curve, **SMOKE)
    thesis_curve = simulate(0.3, 25.0, 90.0, 0.0, support="elastic", **SMOKE)
    assert overstrained.diagnostics["supports_broken"] > 0, overstrained.message
    assert thesis_curve.diagnostics["supports_broken"] == 0
    assert normal_impact.diagnostics["supports_broken"] == 0


def expected_membrane_mass(result, support, node_density, support_density):
    """Mass of the membrane's clumps from its geometry [kg]: each grid connection lends its
    nodes its length x pi r^2 x the node density; each foot adds its own share (a wire sphere,
    or half the elasto-plastic support cylinder)."""
    settings = level_settings("smoke")
    radius = result.inputs["radius"]
    spacing = radius / settings["cell_ratio"]
    r = radius / settings["element_radius_ratio"]
    nx, nz = result.diagnostics["membrane_cells"]
    nodes = (nx + 1) * (nz + 1) + nx * nz
    connection_length = ((nx + 1) * nz + nx * (nz + 1)) * spacing + 4 * nx * nz * spacing / math.sqrt(2.0)
    membrane = node_density * math.pi * r**2 * connection_length
    if support == "elastic":
        foot = support_density * 4.0 / 3.0 * math.pi * r**3
    else:
        foot = support_density * 0.5 * (settings["support_length"] - 2.0 * r) * math.pi * r**2
    return membrane + nodes * foot


@pytest.mark.parametrize(
    "support, node_density, support_density",
    [
        ("elastic", 3500.0, 3500.0),
        ("elastic", 7000.0, 3500.0),
        ("elastoplastic", 4500.0, 4500.0),
        ("elastoplastic", 9000.0, 4500.0),
    ],
)
def test_membrane_mass_follows_the_node_density(support, node_density, support_density):
    """YADE fixes a clump's mass when the clump is made; the nodes must already carry their
    connections' mass then (thesis Appendix C clumps last), or the membrane weighs nothing."""
    result = simulate(
        0.3, 8.0, 90.0, 0.0, support=support, materials={"node": {"density": node_density}}, max_steps=2, **SMOKE
    )
    assert result.status == "timeout", result.message + result.stderr_tail
    expected = expected_membrane_mass(result, support, node_density, support_density)
    assert result.diagnostics["membrane_mass"] == pytest.approx(expected, rel=1e-9)


OBLIQUE = (0.3, 8.0, 40.0, 0.0)


def test_embankment_properties_are_run_inputs_and_their_defaults_are_the_thesis_scene():
    from rockbounce.space import EMBANKMENT

    with ThreadPoolExecutor(2) as pool:
        plain, defaults, rough = pool.map(
            lambda e: simulate(*OBLIQUE, **SMOKE, embankment=e),
            [None, {}, {"facing_friction": 35.0, "support_tension_modulus": 3.0}],
        )
    assert plain.status == defaults.status == rough.status == "ok"
    for name in ("Rn", "Rt", "RTE"):  # the defaults are what the scene always used: the same run
        assert defaults.outputs[name] == plain.outputs[name]
    assert {name: defaults.inputs[name] for name in EMBANKMENT} == {n: p.default for n, p in EMBANKMENT.items()}
    assert rough.inputs["facing_friction"] == 35.0 and rough.inputs["support_tension_modulus"] == 3.0
    assert rough.outputs["Rt"] != plain.outputs["Rt"]  # a rougher, stiffer face answers otherwise
    assert "facing_friction" not in plain.inputs


@pytest.mark.parametrize(
    "embankment, support, field",
    [
        ({"facing_friction": float("nan")}, "elastoplastic", "facing_friction"),
        ({"facing_young": -1.0}, "elastoplastic", "facing_young"),
        ({"facing_friction": 90.0}, "elastoplastic", "facing_friction"),
        ({"membrane_stiffness": 1.0}, "elastoplastic", "membrane_stiffness"),
        ({"support_tension_modulus": 2.0}, "elastic", "support_tension_modulus"),
    ],
)
def test_bad_embankment_properties_are_refused_before_launch(embankment, support, field):
    with pytest.raises(ParameterError) as error:
        simulate(*OBLIQUE, **SMOKE, support=support, embankment=embankment)
    assert error.value.field == field


def test_an_impact_slower_than_the_levels_slow_speed_steps_at_its_slow_dt_safety(normal_impact):
    """The default level keeps lean's finer step below 5 m/s: the run itself takes it."""
    slower = {"slow_speed": 10.0, "slow_dt_safety": 0.25}  # smoke steps at 0.5
    slow = simulate(0.3, 8.0, 90.0, 0.0, **SMOKE, fidelity_overrides=slower)
    fast = simulate(0.3, 8.0, 90.0, 0.0, **SMOKE, fidelity_overrides={**slower, "slow_speed": 8.0})
    assert slow.status == fast.status == "ok", (slow.message, fast.message)
    assert slow.outputs["dt"] == pytest.approx(0.5 * normal_impact.outputs["dt"], rel=1e-12)
    assert fast.outputs["dt"] == normal_impact.outputs["dt"] and fast.outputs["Rn"] == normal_impact.outputs["Rn"]


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"slow_speed": -1.0, "slow_dt_safety": 0.1}, "slow_speed"),
        ({"slow_speed": float("inf"), "slow_dt_safety": 0.1}, "slow_speed"),
        ({"slow_speed": 3.0}, "slow_dt_safety"),  # a slow speed without its step
        ({"slow_speed": 3.0, "slow_dt_safety": 0.0}, "slow_dt_safety"),
    ],
)
def test_a_bad_slow_step_is_refused_naming_the_field(overrides, field):
    with pytest.raises(ParameterError) as error:
        level_settings("lean", **overrides)
    assert error.value.field == field
