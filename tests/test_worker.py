"""The persistent YADE process and the graded membrane, on tiny real scenes."""

import threading

import pytest

from rockbounce.campaign import recorded_overrides
from rockbounce.runner import level_settings, simulate
from rockbounce.runner.fidelity import scene_settings
from rockbounce.runner.simulate import SCENE, yade_executable
from rockbounce.runner.worker import thread_worker
from rockbounce.space import ParameterError

pytestmark = pytest.mark.yade
SMOKE = dict(fidelity="smoke", timeout=300)
# smoke's small membrane graded: thesis cells within 1 R of the landing (lean's), up to 2 x coarser
# beyond; within 0.6 R, smaller than the footprint of the block
GRADED = {"coarse_cell_max": 2, "fine_half_extent": 1.0}
GRADED_TOO_FINE = {"coarse_cell_max": 2, "fine_half_extent": 0.6}


def same_answer(a, b) -> bool:
    keys = set(a.outputs) - {"wall_time"}
    return keys == set(b.outputs) - {"wall_time"} and all(
        a.outputs[k] == b.outputs[k] or (a.outputs[k] != a.outputs[k] and b.outputs[k] != b.outputs[k]) for k in keys
    )


def test_an_impact_after_another_in_one_process_gives_the_fresh_process_answer():
    first = simulate(0.5, 10.0, 45.0, 5.0, reuse_process=True, **SMOKE)
    after = simulate(1.0, 12.0, 60.0, -3.0, reuse_process=True, **SMOKE)
    fresh = simulate(1.0, 12.0, 60.0, -3.0, **SMOKE)
    assert first.status == after.status == fresh.status == "ok", after.message + after.stderr_tail
    assert same_answer(after, fresh)
    assert not same_answer(first, fresh)  # the comparison can fail


def test_a_killed_process_is_that_impact_crash_and_the_next_impact_runs():
    worker = thread_worker(yade_executable(), SCENE, 1)
    assert simulate(0.5, 10.0, 45.0, 0.0, reuse_process=True, **SMOKE).status == "ok"
    process = worker.process
    killer = threading.Timer(0.5, process.kill)
    killer.start()
    crashed = simulate(1.0, 12.0, 45.0, 0.0, reuse_process=True, fidelity="lean", timeout=300)
    killer.join()
    assert crashed.status == "crashed" and "wrote no result" in crashed.message
    following = simulate(0.5, 10.0, 45.0, 0.0, reuse_process=True, **SMOKE)
    assert following.status == "ok"
    assert worker.process is not process


def test_a_process_is_replaced_after_its_share_of_impacts(monkeypatch):
    from rockbounce.runner import worker as worker_module

    monkeypatch.setattr(worker_module, "IMPACTS_PER_PROCESS", 1)
    worker = thread_worker(yade_executable(), SCENE, 1)
    processes, answers = [], []
    for _ in range(2):
        answers.append(simulate(0.5, 10.0, 45.0, 5.0, reuse_process=True, **SMOKE))
        processes.append(worker.process)
    assert all(answer.status == "ok" for answer in answers)
    assert processes[0] is not processes[1] and processes[0].poll() is not None  # the first one stopped
    assert same_answer(answers[0], answers[1])


def test_a_timed_out_impact_leaves_the_process_to_the_next_one():
    timed_out = simulate(1.0, 10.0, 70.0, 0.0, fidelity="lean", timeout=0.5, reuse_process=True)
    assert timed_out.status == "timeout"
    assert simulate(0.5, 10.0, 45.0, 0.0, reuse_process=True, **SMOKE).status == "ok"


def test_the_graded_membrane_keeps_the_mass_per_area_with_fewer_bodies():
    uniform = simulate(1.0, 10.0, 60.0, 0.0, max_steps=1, **SMOKE)
    graded = simulate(1.0, 10.0, 60.0, 0.0, max_steps=1, fidelity_overrides=GRADED_TOO_FINE, **SMOKE)
    assert graded.outputs["n_bodies"] < 0.8 * uniform.outputs["n_bodies"]

    def mass_per_cell(result):
        cells_x, cells_z = result.diagnostics["membrane_cells"]
        return result.diagnostics["membrane_mass"] / (cells_x * cells_z)

    assert mass_per_cell(graded) == pytest.approx(mass_per_cell(uniform), rel=0.05)


def test_a_graded_impact_runs_inside_its_fine_zone_and_says_when_it_does_not():
    inside = simulate(1.0, 10.0, 60.0, 0.0, fidelity_overrides=GRADED, **SMOKE)
    assert inside.status == "ok", inside.message + inside.stderr_tail
    assert inside.outputs["coarse_contact_samples"] == 0
    assert 0 < inside.Rn < 1 and 0 < inside.RTE < 1
    too_fine = simulate(1.0, 10.0, 60.0, 0.0, fidelity_overrides=GRADED_TOO_FINE, **SMOKE)
    assert too_fine.outputs["coarse_contact_samples"] > 0


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"coarse_cell_max": 3}, "coarse_cell_max"),
        ({"coarse_cell_max": 0}, "coarse_cell_max"),
        ({"coarse_cell_max": 2, "fine_half_extent": None}, "fine_half_extent"),
        ({"coarse_cell_max": 2, "fine_half_extent": 0.0}, "fine_half_extent"),
        ({"coarse_cell_max": 2, "fine_half_extent": 1.0, "self_contacts": True}, "self_contacts"),
        ({"fine_slide_allowance": -1.0}, "fine_slide_allowance"),
        ({"fine_slide_allowance": True}, "fine_slide_allowance"),
    ],
)
def test_bad_graded_settings_are_refused_naming_the_field(overrides, field):
    with pytest.raises(ParameterError, match=field):
        level_settings("lean-uniform", **overrides)


def test_the_fine_zone_follows_its_own_slide_allowance_on_the_same_membrane():
    grazing = (1.0, 20.0, 15.0, 0.0)
    sliding = {**GRADED, "slide_allowance": 1.0}

    def build(**overrides):
        return simulate(*grazing, max_steps=1, fidelity_overrides={**sliding, **overrides}, **SMOKE)

    as_membrane, explicit, unstretched = build(), build(fine_slide_allowance=1.0), build(fine_slide_allowance=0.0)
    assert as_membrane.outputs["n_bodies"] == explicit.outputs["n_bodies"]
    assert unstretched.outputs["n_bodies"] < as_membrane.outputs["n_bodies"]
    assert unstretched.diagnostics["membrane_cells"] == as_membrane.diagnostics["membrane_cells"]


def test_the_graded_membrane_keeps_the_elastic_supports_mass_per_area():
    uniform = simulate(1.0, 10.0, 90.0, 0.0, support="elastic", max_steps=1, **SMOKE)
    graded = simulate(1.0, 10.0, 90.0, 0.0, support="elastic", max_steps=1, fidelity_overrides=GRADED_TOO_FINE, **SMOKE)
    assert graded.outputs["n_bodies"] < 0.8 * uniform.outputs["n_bodies"]

    def mass_per_cell(result):
        cells_x, cells_z = result.diagnostics["membrane_cells"]
        return result.diagnostics["membrane_mass"] / (cells_x * cells_z)

    assert mass_per_cell(graded) == pytest.approx(mass_per_cell(uniform), rel=0.05)
    assert simulate(1.0, 10.0, 90.0, 0.0, support="elastic", fidelity_overrides=GRADED, **SMOKE).status == "ok"


def test_a_store_made_before_the_graded_membrane_resumes_uniform():
    recorded = dict(level_settings("lean-uniform"))
    for key in ("coarse_cell_max", "fine_half_extent", "verlet_distance", "fine_slide_allowance"):
        del recorded[key]  # what a store recorded before these settings existed
    overrides = recorded_overrides({"fidelity": "lean", "fidelity_settings": recorded})
    assert level_settings("lean", **overrides) == level_settings("lean-uniform")


def test_a_store_made_at_the_graded_level_before_resumes_with_its_fine_zone_and_collider():
    """The default before this one: its fine zone stretched as the membrane (once the slide), YADE's
    own Verlet distance; its stores recorded neither fine_slide_allowance nor a Verlet distance."""
    recorded = dict(level_settings("lean", fine_slide_allowance=None, verlet_distance=None))
    del recorded["fine_slide_allowance"]
    settings = level_settings("lean", **recorded_overrides({"fidelity": "lean", "fidelity_settings": recorded}))
    assert settings["fine_slide_allowance"] is None and settings["verlet_distance"] is None
    grazing = scene_settings(settings, 2.0, 25.0, 8.0)
    assert grazing["fine_extra_t"] == 2 * grazing["offset_t"] > 0  # the fine zone ends where the membrane does
    today = scene_settings(level_settings("lean"), 2.0, 25.0, 8.0)
    assert today["fine_extra_t"] == pytest.approx(2 * grazing["fine_extra_t"])
    assert "fine_extra_t" not in scene_settings(level_settings("lean-uniform"), 2.0, 25.0, 8.0)  # no fine zone


def test_a_store_that_recorded_a_removed_setting_resumes_only_where_it_was_moot():
    recorded = {**level_settings("lean"), "contact_travel_per_step": None}  # every store made before
    assert level_settings("lean", **recorded_overrides({"fidelity": "lean", "fidelity_settings": recorded})) == (
        level_settings("lean")
    )
    with pytest.raises(ParameterError, match="contact_travel_per_step"):
        recorded_overrides({"fidelity": "lean", "fidelity_settings": {**recorded, "contact_travel_per_step": 0.06}})


def test_a_worker_whose_host_dies_stops_within_its_impact(tmp_path):
    """A host killed mid-impact (kill -9: no clean-up) leaves no YADE process running: the worker
    stops within 10 s, long before that impact would have ended (it checks at every sample of the
    impact, whose wall-clock period stretches with the machine's load: 3 s failed with two campaign
    workers beside the test suite on two cores)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "host.py"
    script.write_text(
        "from rockbounce.runner import simulate\n"
        "from rockbounce.runner.simulate import SCENE, yade_executable\n"
        "from rockbounce.runner.worker import thread_worker\n"
        "worker = thread_worker(yade_executable(), SCENE, 1)\n"
        "simulate(0.5, 10.0, 45.0, 0.0, fidelity='smoke', reuse_process=True)\n"
        "print(worker.process.pid, flush=True)\n"
        "simulate(1.0, 12.0, 45.0, 0.0, fidelity='lean', reuse_process=True)\n"
    )
    host = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    worker_pid = int(host.stdout.readline())
    time.sleep(1.0)  # the lean impact has started
    host.send_signal(signal.SIGKILL)
    host.wait()
    for _ in range(100):
        try:
            os.kill(worker_pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        os.kill(worker_pid, signal.SIGKILL)
        raise AssertionError("the worker outlived its host by 10 s")
