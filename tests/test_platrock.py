"""rockbounce inside the real PlatRock: its 2-D and 3-D engines run a slope and an embankment whose
uphill face rebounds through rockbounce (``Simulation.run()``, PlatRock's own loop and checks).

PlatRock builds its forest model with every Simulation, which downloads a table: the tests use
``offline_forest_table`` (the forest stays disabled), so they need no network.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rockbounce import rebound
from rockbounce.api import platrock as adapter
from rockbounce.api.platrock_terrains import Embankment, write_profile, write_terrain_3d
from rockbounce.space import ParameterError

from platrock.Common import BounceModels  # make setup installs PlatRock: these tests are not optional
from platrock.Common.Math import Vector1, Vector2, Vector3

NUMBER = adapter.DEFAULT_NUMBER
EMBANKMENT = Embankment(slope_height=30.0)


@pytest.fixture(scope="module", autouse=True)
def offline(tmp_path_factory):
    adapter.offline_forest_table(tmp_path_factory.mktemp("platrock_data"))


class Recording:
    """A spy mixed into the registered class: every impact's state before and after."""

    calls: list

    def run(self, rock, element, *arguments):
        before = (np.array(rock.vel, float), np.array(rock.angVel, float))
        impacts = self.impacts
        super().run(rock, element, *arguments)
        if self.impacts > impacts:
            type(self).calls.append(
                {
                    "vel_in": before[0],
                    "spin_in": before[1],
                    "vel_out": np.array(rock.vel, float),
                    "spin_out": np.array(rock.angVel, float),
                    "normal": np.array(element.normal, float),
                    "facing_young": getattr(element, "facing_young", None),
                    "mass": rock.mass,
                    "I": rock.I,
                }
            )


def _recording(model=None) -> type:
    registered = adapter.register(NUMBER, model=model)
    spy = type("RecordingModel", (Recording, registered), {"calls": []})
    BounceModels.number_to_model_correspondance[NUMBER] = spy
    return spy


def _energy(call, side):
    vel, spin = call[f"vel_{side}"], call[f"spin_{side}"]
    return 0.5 * call["mass"] * vel @ vel + 0.5 * call["I"] * spin @ spin


def _check_impacts(calls):
    assert calls, "no impact went through rockbounce"
    for call in calls:
        for key in ("vel_out", "spin_out"):
            assert np.all(np.isfinite(call[key]))
        normal = call["normal"] / np.linalg.norm(call["normal"])
        assert call["vel_in"] @ normal < 0.0 < call["vel_out"] @ normal  # toward the face, then away
        assert _energy(call, "out") <= _energy(call, "in") * (1.0 + 1e-12)


def _run_2d(tmp_path, seed, rocks=12, model=None, facing=None):
    import platrock.TwoD.Objects as objects
    import platrock.TwoD.Simulations as simulations

    spy = _recording(model)
    terrain = objects.Terrain(write_profile(tmp_path / "profile.csv", EMBANKMENT, NUMBER, facing=facing))
    simulation = simulations.Simulation(
        terrain=terrain,
        random_seed=seed,
        enable_forest=False,
        name=f"rockbounce-2d-{seed}",
        rocks_start_params={
            "nb_rocks": rocks,
            "rocks_min_vol": 0.05,
            "rocks_max_vol": 4.0,
            "rocks_min_x": 2.0,
            "rocks_max_x": 15.0,
            "rocks_min_z": 1.0,
            "rocks_max_z": 4.0,
            "rocks_vx": 1.0,
            "rocks_vz": 0.0,
            "rocks_angVel": 0.0,
            "rocks_density": 2650.0,
        },
    )
    report = simulation.get_parameters_verification_report()
    assert report.nb_of_errors == 0, report.messages
    simulation.run()
    assert simulation.status == "finished"
    return simulation, spy


def test_platrock_2d_embankment_impacts_go_through_rockbounce(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # PlatRock writes its log beside the simulation
    simulation, spy = _run_2d(tmp_path, seed=7)
    model = simulation.number_to_bounce_model_instance[NUMBER]
    assert isinstance(model, adapter.RockbounceBounceModel)
    assert model.impacts == len(spy.calls) > 0
    _check_impacts(spy.calls)
    foot, top = EMBANKMENT.face
    slope = math.radians(EMBANKMENT.face_angle)
    for call in spy.calls:  # the face's normal: up the face, against the incoming blocks
        np.testing.assert_allclose(call["normal"], [-math.sin(slope), math.cos(slope)], atol=1e-9)
    summary = model.summary()
    assert summary["impacts"] == model.impacts
    assert 0 <= summary["out_of_domain_impacts"] <= model.impacts
    assert sum(summary["out_of_domain_by_input"].values()) >= summary["out_of_domain_impacts"]


def test_platrock_2d_random_seed_reproduces_a_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first, again, other = (
        np.concatenate([call["vel_out"] for call in _run_2d(tmp_path, seed)[1].calls]) for seed in (3, 3, 4)
    )
    np.testing.assert_array_equal(first, again)
    assert first.shape != other.shape or not np.array_equal(first, other)


def test_platrock_3d_embankment_impacts_go_through_rockbounce(tmp_path, monkeypatch):
    import platrock.ThreeD.Objects as objects
    import platrock.ThreeD.Simulations as simulations

    monkeypatch.chdir(tmp_path)
    outputs = []
    for seed in (5, 5):
        spy = _recording()
        paths = write_terrain_3d(tmp_path / "terrain", EMBANKMENT, width=12.0, rocks=4)
        terrain = objects.Terrain(DEM_asc=paths["dem"], soil_params_geojson=paths["soil"])
        simulation = simulations.Simulation(
            terrain=terrain,
            random_seed=seed,
            enable_forest=False,
            rocks_start_params_geojson=paths["rocks"],
            name="rockbounce-3d",
        )
        report = simulation.get_parameters_verification_report()
        assert report.nb_of_errors == 0, report.messages
        simulation.run()
        assert simulation.status == "finished"
        model = simulation.number_to_bounce_model_instance[NUMBER]
        assert model.impacts == len(spy.calls) > 0
        _check_impacts(spy.calls)
        outputs.append(np.concatenate([call["vel_out"] for call in spy.calls]))
    np.testing.assert_array_equal(*outputs)


def test_platrock_2d_face_segments_carry_the_embankments_properties_to_the_embankment_model(tmp_path, monkeypatch):
    """With ``model="embankment"``, the face segment's properties (``write_profile(facing=...)``)
    reach the surrogate at every impact: the same seeded run on a soft and on a stiff facing
    rebounds differently, and a facing outside the trained range is clamped and counted."""
    monkeypatch.chdir(tmp_path)
    outputs = {}
    for young in (20.0, 80.0):
        simulation, spy = _run_2d(tmp_path, seed=7, model="embankment", facing={"facing_young": young})
        model = simulation.number_to_bounce_model_instance[NUMBER]
        assert model.surrogate.input_names[-3:] == ("facing_friction", "facing_young", "support_tension_modulus")
        _check_impacts(spy.calls)
        assert {call["facing_young"] for call in spy.calls} == {young}
        assert model.summary()["out_of_domain_by_input"]["facing_young"] == 0
        outputs[young] = spy.calls[0]["vel_out"]  # the first face impact: the same block, the same approach
    assert not np.allclose(outputs[20.0], outputs[80.0])
    simulation, spy = _run_2d(tmp_path, seed=7, model="embankment", facing={"facing_young": 120.0})
    summary = simulation.number_to_bounce_model_instance[NUMBER].summary()
    assert summary["out_of_domain_by_input"]["facing_young"] == summary["impacts"] == len(spy.calls) > 0
    with pytest.raises(ValueError, match="facing_young"):
        write_profile(tmp_path / "bad.csv", EMBANKMENT, NUMBER, facing={"young": 20.0})


def test_platrock_validates_the_models_own_parameters(tmp_path):
    import platrock.TwoD.Objects as objects
    import platrock.TwoD.Simulations as simulations

    _recording()
    terrain = objects.Terrain(write_profile(tmp_path / "profile.csv", EMBANKMENT, NUMBER, draw=2))
    simulation = simulations.Simulation(terrain=terrain, random_seed=1, enable_forest=False)
    messages = [text for kind, text in simulation.get_parameters_verification_report().messages if kind == "E"]
    assert any("rockbounce_draw" in text for text in messages), messages
    terrain = objects.Terrain(write_profile(tmp_path / "soft.csv", EMBANKMENT, NUMBER, facing={"facing_young": -5.0}))
    simulation = simulations.Simulation(terrain=terrain, random_seed=1, enable_forest=False)
    messages = [text for kind, text in simulation.get_parameters_verification_report().messages if kind == "E"]
    assert any("facing_young" in text for text in messages), messages


def test_2d_spin_is_counter_clockwise_in_x_z():
    """A block rolling toward +x has PlatRock angVel < 0: the surrogate sees it rolling (omega > 0)."""
    speed, angle, radius = 12.0, 40.0, 0.8
    vel = Vector2([speed * math.cos(math.radians(angle)), -speed * math.sin(math.radians(angle))])
    rolling = speed * math.cos(math.radians(angle)) / radius
    rock = type("Rock", (), {})()
    rock.vel, rock.angVel, rock.radius, rock.density = vel, Vector1(-rolling), radius, 2650.0
    segment = type("Segment", (), {"normal": Vector2([0.0, 1.0])})()
    bounce = adapter.RockbounceBounceModel.using()()
    bounce.run(rock, segment, True)
    assert isinstance(rock.vel, Vector2) and isinstance(rock.angVel, Vector1)
    v3, w3 = rebound([vel[0], 0.0, vel[1]], [0.0, rolling, 0.0], [0.0, 0.0, 1.0], radius, out_of_domain="clamp")
    np.testing.assert_allclose(rock.vel, [v3[0], v3[2]], rtol=1e-12)
    np.testing.assert_allclose(rock.angVel, [-w3[1]], rtol=1e-12)
    backspin, _ = rebound([vel[0], 0.0, vel[1]], [0.0, -rolling, 0.0], [0.0, 0.0, 1.0], radius, out_of_domain="clamp")
    assert not np.allclose(rock.vel, [backspin[0], backspin[2]])


@pytest.mark.parametrize(
    "field, change",
    [
        ("rock.vel", lambda rock, face: setattr(rock, "vel", Vector3([np.nan, 0.0, -5.0]))),
        ("rock.angVel", lambda rock, face: setattr(rock, "angVel", Vector3([0.0, np.inf, 0.0]))),
        ("face.normal", lambda rock, face: setattr(face, "normal", Vector3([0.0, 0.0, 0.0]))),
        ("rock.radius", lambda rock, face: setattr(rock, "radius", -1.0)),
    ],
)
def test_bad_input_through_the_adapter_names_the_field(field, change):
    rock = type(
        "Rock",
        (),
        {"vel": Vector3([3.0, 0.0, -9.0]), "angVel": Vector3([0.0, 1.0, 0.0]), "radius": 0.5, "density": 2650.0},
    )()
    face = type("Face", (), {"normal": Vector3([0.0, 0.0, 1.0])})()
    change(rock, face)
    with pytest.raises(ParameterError) as error:
        adapter.RockbounceBounceModel.using()().run(rock, face)
    assert error.value.field == field


def test_register_refuses_platrocks_own_numbers_and_unknown_policies():
    with pytest.raises(ParameterError, match="Classical"):
        adapter.register(0)
    with pytest.raises(ParameterError, match="out_of_domain"):
        adapter.register(NUMBER, out_of_domain="ignore")


def test_a_block_leaving_the_face_is_left_alone():
    rock = type(
        "Rock",
        (),
        {"vel": Vector3([3.0, 0.0, 2.0]), "angVel": Vector3([0.0, 1.0, 0.0]), "radius": 0.5, "density": 2650.0},
    )()
    face = type("Face", (), {"normal": Vector3([0.0, 0.0, 1.0])})()
    bounce = adapter.RockbounceBounceModel.using()()
    bounce.run(rock, face)
    np.testing.assert_array_equal(rock.vel, [3.0, 0.0, 2.0])
    assert bounce.not_approaching == 1 and bounce.impacts == 0
