"""Campaigns end to end: real smoke-fidelity YADE runs, a real HDF5 store, a real Dask cluster."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from rockbounce.campaign import campaign_settings, extension_space, run_campaign
from rockbounce.cli import main as cli
from rockbounce.dataset import Store
from rockbounce.sampler import latin_hypercube, narrow_space, space_to_dict
from rockbounce.runner import DEFAULT_LEVEL, level_settings, simulate
from rockbounce.runner.fidelity import scene_settings
from rockbounce.space import EMBANKMENT_DOMAIN, INPUT_NAMES, ParameterError, run_arguments

pytestmark = pytest.mark.yade
QUICK = dict(
    fidelity="smoke",
    ranges={"radius": (0.3, 0.4), "velocity": (5.0, 8.0), "angle": (60.0, 90.0)},
    progress=False,
    timeout=300,
)
# Tiny embankment-domain campaigns: the smoke scene on a corner of the domain.
EMBANKMENT_RANGES = {"radius": (0.5, 1.0), "velocity": (8.0, 12.0), "angle": (50.0, 80.0)}
EMBANKMENT_QUICK = dict(domain="embankment", fidelity="smoke", workers=2, progress=False, timeout=300)
QUICK_ARGS = [
    "--fidelity",
    "smoke",
    "--range",
    "radius=0.3:0.4",
    "--range",
    "velocity=5:8",
    "--range",
    "angle=60:90",
    "--quiet",
]


def finished_runs(path):
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        status = ds["status"].values.astype(str)
        return {int(run): str(s) for run, s in zip(ds["run"].values, status) if s != "pending"}


def test_local_campaign_runs_every_point_once(tmp_path):
    store = tmp_path / "runs.h5"
    summary = run_campaign(store, n=4, seed=1, workers=2, **QUICK)
    done = finished_runs(store)
    assert sorted(done) == [0, 1, 2, 3]
    assert summary["counts"]["pending"] == 0
    with xr.open_dataset(store, engine="h5netcdf") as ds:
        ok = ds["status"].values.astype(str) == "ok"
        assert ok.sum() >= 3, ds["message"].values
        assert np.all(ds["Rn"].values[ok] > 0)
        assert ds["Rn"].attrs["units"] == "1" and "long_name" in ds["radius"].attrs
        assert set(ds["fidelity"].values.astype(str)) != {""}
    # Resuming a finished campaign runs nothing again.
    before = os.path.getmtime(store)
    run_campaign(store, **QUICK)
    assert finished_runs(store) == done
    assert os.path.getmtime(store) == before


def test_a_campaign_runs_with_its_recorded_fidelity_overrides(tmp_path):
    store = tmp_path / "shifted.h5"
    space = narrow_space(None, QUICK["ranges"])
    overrides = {"grid_shift_t": 0.25, "grid_shift_b": 0.5}
    Store.create(
        store,
        latin_hypercube(2, space, 3),
        seed=3,
        space=space,
        settings=campaign_settings("smoke", "elastoplastic", True, 2650.0, space, overrides),
    )
    run_campaign(store, progress=False, timeout=300, workers=2)
    with xr.open_dataset(store, engine="h5netcdf") as ds:
        used = [json.loads(text)["settings"] for text in ds["fidelity"].values.astype(str)]
    assert [(s["grid_shift_t"], s["grid_shift_b"]) for s in used] == [(0.25, 0.5)] * 2


def test_a_campaign_resumes_with_the_settings_it_recorded_after_its_level_changed(tmp_path):
    store = tmp_path / "older.h5"
    space = narrow_space(None, QUICK["ranges"])
    settings = campaign_settings("smoke", "elastoplastic", True, 2650.0, space)
    assert settings["fidelity_settings"]["dt_safety"] != 0.25
    settings["fidelity_settings"].update(dt_safety=0.25, max_time=0.2)  # as if smoke had been defined so
    Store.create(store, latin_hypercube(1, space, 3), seed=3, space=space, settings=settings)
    run_campaign(store, progress=False, timeout=300, workers=1)
    with xr.open_dataset(store, engine="h5netcdf") as ds:
        used = json.loads(ds["fidelity"].values.astype(str)[0])["settings"]
    assert (used["dt_safety"], used["max_time"]) == (0.25, 0.2)


def test_a_new_campaign_records_its_dt_safety_and_keeps_it(tmp_path, capsys):
    store = tmp_path / "fine.h5"
    assert (
        cli(["campaign", "run", "--store", str(store), "--n", "1", "--seed", "3", "--dt-safety", "0.25", *QUICK_ARGS])
        == 0
    )
    with xr.open_dataset(store, engine="h5netcdf") as ds:
        used = json.loads(ds["fidelity"].values.astype(str)[0])["settings"]
    recorded = Store.open(store).settings["fidelity_overrides"]
    assert used["dt_safety"] == 0.25 and recorded == {"dt_safety": 0.25, "slow_speed": None}
    # the asked step for every impact: at the default level a slow one steps at it too
    assert scene_settings(level_settings(DEFAULT_LEVEL, **recorded), 1.0, 2.0, 45.0)["dt_safety"] == 0.25
    with pytest.raises(ParameterError, match="fidelity_overrides"):  # a different step is not mixed in
        run_campaign(store, fidelity_overrides={"dt_safety": 0.5}, progress=False)
    run_campaign(store, fidelity_overrides={"dt_safety": 0.25}, progress=False)  # the same one resumes
    for bad in (0.0, float("nan"), -1.0):
        with pytest.raises(ParameterError, match="dt_safety"):
            run_campaign(tmp_path / f"bad{bad}.h5", n=1, seed=3, fidelity_overrides={"dt_safety": bad}, **QUICK)
        assert not (tmp_path / f"bad{bad}.h5").exists()


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster():
    """A real Dask scheduler and two single-thread worker processes on loopback."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    scheduler = subprocess.Popen(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    workers = subprocess.Popen(
        [dask, "worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    from distributed import Client

    try:
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for process in (workers, scheduler):
            process.terminate()
        for process in (workers, scheduler):
            process.wait(timeout=60)


def test_campaign_through_a_dask_scheduler(tmp_path, dask_cluster):
    store = tmp_path / "dask.h5"
    run_campaign(store, n=4, seed=2, scheduler=dask_cluster, **QUICK)
    done = finished_runs(store)
    assert sorted(done) == [0, 1, 2, 3]
    assert sum(status == "ok" for status in done.values()) >= 3


def test_kill_minus_nine_then_resume_runs_each_point_exactly_once(tmp_path):
    store = tmp_path / "killed.h5"
    launcher = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rockbounce.cli",
            "campaign",
            "run",
            "--store",
            str(store),
            "--n",
            "5",
            "--seed",
            "3",
            "--workers",
            "1",
            *QUICK_ARGS,
        ],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        if store.exists() and len(finished_runs(store)) >= 2:
            break
        time.sleep(0.2)
    os.killpg(launcher.pid, signal.SIGKILL)  # the launcher and the YADE run in flight
    launcher.wait()
    survived = finished_runs(store)
    assert len(survived) >= 2, launcher.stderr.read()
    with xr.open_dataset(store, engine="h5netcdf") as ds:
        started_before = {run: str(ds["start_time"].values[run]) for run in survived}
    assert cli(["campaign", "run", "--store", str(store), "--workers", "2", *QUICK_ARGS[:0], "--quiet"]) == 0
    done = finished_runs(store)
    assert sorted(done) == [0, 1, 2, 3, 4]
    with xr.open_dataset(store, engine="h5netcdf") as ds:
        assert ds.sizes["run"] == 5  # no duplicates
        for run, start in started_before.items():  # finished runs were not run again
            assert str(ds["start_time"].values[run]) == start


def test_foreign_file_is_refused_and_left_unchanged(tmp_path, capsys):
    foreign = tmp_path / "notes.h5"
    foreign.write_bytes(b"not a rockbounce store\n")
    before = foreign.read_bytes()
    assert cli(["campaign", "run", "--store", str(foreign), "--quiet"]) == 2
    assert "not a rockbounce store" in capsys.readouterr().err.lower()
    assert foreign.read_bytes() == before


def test_an_extension_samples_the_asked_range_inside_the_campaign_and_nothing_else(tmp_path):
    space = narrow_space(ranges=QUICK["ranges"])
    narrowed = extension_space(space, {"omega": 0.0}, {"angle": (70.0, 80.0)})
    assert (narrowed["angle"].low, narrowed["angle"].high) == (70.0, 80.0)
    assert narrowed["omega"].low == narrowed["omega"].high == 0.0
    assert narrowed["radius"] == space["radius"] and narrowed["velocity"] == space["velocity"]
    store = tmp_path / "runs.h5"
    Store.create(
        store,
        latin_hypercube(2, space, 1),
        settings=campaign_settings("smoke", "elastoplastic", True, 2650.0, space),
        seed=1,
        space=space,
    )
    before = store.read_bytes()
    with pytest.raises(ParameterError, match="angle.*campaign's range"):  # outside the campaign's own range
        run_campaign(store, extend=3, ranges={"angle": (10.0, 30.0)}, progress=False)
    with pytest.raises(ParameterError, match="angle.*or use --extend"):  # a different range only with --extend
        run_campaign(store, ranges={**QUICK["ranges"], "angle": (70.0, 80.0)}, progress=False)
    assert store.read_bytes() == before  # nothing stored was touched
    run_campaign(
        store, extend=1, fix={"omega": 0.0}, ranges={"angle": (70.0, 80.0)}, workers=2, progress=False, timeout=300
    )
    extended = Store.open(store)
    assert extended.design_seeds == [1, 2]
    assert extended.design_spaces == [space_to_dict(space), space_to_dict(narrowed)]  # the batch's own space
    angle, omega = extended.design[2, INPUT_NAMES.index("angle")], extended.design[2, INPUT_NAMES.index("omega")]
    assert 70.0 <= angle <= 80.0 and omega == 0.0
    assert extended.summary()["counts"]["pending"] == 0


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--n", "0", "--seed", "1"], "--n"),
        (["--n", "-3", "--seed", "1"], "--n"),
        (["--n", "4", "--seed", "1", "--range", "radius=3:5"], "radius"),
        (["--n", "4", "--seed", "1", "--range", "radius=1"], "radius"),
        (["--n", "4", "--seed", "1", "--fix", "spin=0"], "spin"),
        (["--n", "4", "--seed", "1", "--fix", "omega=99"], "omega"),
    ],
)
def test_bad_campaign_arguments_are_refused(tmp_path, capsys, argv, field):
    store = tmp_path / "bad.h5"
    try:
        code = cli(["campaign", "run", "--store", str(store), "--quiet", *argv])
    except SystemExit as exit_:  # argparse refuses malformed numbers itself
        code = exit_.code
    assert code == 2
    assert field in capsys.readouterr().err
    assert not store.exists()  # nothing was created


def test_campaigns_run_on_a_dask_cluster_by_default():
    from distributed.cfexecutor import ClientExecutor

    from rockbounce.runner.pool import impact_executor

    with impact_executor(workers=2) as (executor, slots):
        assert isinstance(executor, ClientExecutor) and slots == 2
        assert executor.submit(pow, 2, 5).result() == 32


def test_an_adaptive_extension_is_chosen_from_the_campaigns_runs_and_recorded(tmp_path):
    store = tmp_path / "adaptive.h5"
    with pytest.raises(ParameterError) as error:
        run_campaign(store, n=6, seed=4, adaptive=True, **QUICK)
    assert error.value.field == "adaptive" and not store.exists()
    run_campaign(store, n=6, seed=4, workers=2, **QUICK)
    summary = run_campaign(store, extend=2, adaptive=True, workers=2, **QUICK)
    opened = Store.open(store)
    assert opened.design_methods == ["lhs", "adaptive-imse"] and len(opened) == 8
    assert summary["counts"]["pending"] == 0
    space = narrow_space(None, QUICK["ranges"])
    for row in opened.design[6:]:
        for name, value in zip(INPUT_NAMES, row):
            assert space[name].contains(value)
    assert not np.any(np.all(opened.design[6] == opened.design[:6], axis=1))  # a new impact
    # an old store (no design_methods attribute) reads as Latin hypercubes
    run_campaign(store, extend=1, workers=1, **QUICK)
    assert Store.open(store).design_methods == ["lhs", "adaptive-imse", "lhs"]


def test_an_embankment_campaign_records_its_properties_and_runs_them(tmp_path):
    """The embankment domain end to end: the design varies spin relative to rolling and the
    facing's properties, the store keeps them, and every run is the impact they describe."""
    store_path = tmp_path / "embankment.h5"
    ranges = {**EMBANKMENT_RANGES, "spin_ratio": (-0.5, 0.5)}
    summary = run_campaign(
        store_path,
        n=2,
        seed=5,
        ranges=ranges,
        **EMBANKMENT_QUICK,
    )
    assert summary["counts"]["ok"] == 2
    store = Store.open(store_path)
    assert store.parameters == tuple(EMBANKMENT_DOMAIN)
    with xr.open_dataset(store_path, engine="h5netcdf") as ds:
        assert ds["spin_ratio"].attrs["units"] == "1" and ds["facing_young"].attrs["units"] == "MPa"
        assert "omega" not in ds
        np.testing.assert_allclose(
            ds["omega_in"].values, ds["spin_ratio"].values * ds["velocity"].values / ds["radius"].values
        )
        point = {name: float(ds[name].values[0]) for name in store.parameters}
        assert len({float(v) for v in ds["facing_friction"].values}) == 2  # the property was varied
        recorded = {name: float(ds[name].values[0]) for name in ("Rn", "vt_out_ratio", "RTE")}
    alone = simulate(**run_arguments(point), fidelity="smoke", timeout=300)
    assert {name: alone.outputs[name] for name in recorded} == recorded
    default_facing = simulate(**{**run_arguments(point), "embankment": {}}, fidelity="smoke", timeout=300)
    assert default_facing.outputs["Rn"] != recorded["Rn"]  # the properties reached the scene


def test_an_embankment_campaign_refuses_a_thesis_parameter_and_an_adaptive_batch(tmp_path):
    with pytest.raises(ParameterError, match="omega"):
        run_campaign(tmp_path / "a.h5", n=2, seed=1, domain="embankment", fix={"omega": 0.0}, progress=False)
    store_path = tmp_path / "b.h5"
    space = narrow_space(None, None, EMBANKMENT_DOMAIN)
    Store.create(
        store_path,
        latin_hypercube(2, space, 1),
        seed=1,
        space=space,
        parameters=tuple(space),
        settings=campaign_settings("smoke", "elastoplastic", True, 2650.0, space),
    )
    with pytest.raises(ParameterError, match="adaptive"):
        run_campaign(store_path, extend=2, adaptive=True, progress=False)
    with pytest.raises(ParameterError, match="domain"):
        run_campaign(store_path, domain="thesis", progress=False)


def test_an_embankment_campaign_trains_a_model_that_answers_for_other_facings(tmp_path):
    """Store -> train -> predict end to end on a tiny real campaign whose facing friction varies."""
    from rockbounce.api import predict
    from rockbounce.surrogate import fit, load
    from rockbounce.surrogate.training import merged_provenance, read_campaigns

    store_path = tmp_path / "facing.h5"
    ranges = {**EMBANKMENT_RANGES, "spin_ratio": (-0.3, 0.3)}
    run_campaign(
        store_path,
        n=6,
        seed=7,
        ranges=ranges,
        **EMBANKMENT_QUICK,
    )
    X, Y, provenances = read_campaigns([store_path])
    provenance = merged_provenance(provenances)
    assert provenance["input_names"] == list(EMBANKMENT_DOMAIN) and len(X) >= 5
    model = fit(
        X,
        {name: Y[name] for name in ("Rn", "vt_out_ratio", "omega_out", "RTE")},
        restarts=1,
        seed=0,
        input_names=provenance["input_names"],
        provenance=provenance,
    )
    model.save(tmp_path / "facing.nc")
    loaded = load(tmp_path / "facing.nc")
    p = predict(0.8, 10.0, 65.0, 0.0, model=loaded, facing_friction=[20.0, 35.0], facing_young=50.0)
    assert p.Rn.shape == (2,) and np.isfinite(p.Rn).all() and p.in_domain.all()
    assert (p.RTE <= 1.0).all()
    with pytest.raises(ParameterError, match="facing_friction"):
        predict(0.8, 10.0, 65.0, 0.0, model=loaded, facing_friction=45.0, strict=True)


def test_the_loops_steps_compose_by_hand(tmp_path):
    """open_campaign makes the store (nothing run), extend_campaign adds a batch (nothing run),
    run_pending runs what is pending; a new store asked to extend at once is narrowed as asked."""
    from rockbounce.campaign import extend_campaign, open_campaign, run_pending

    path = tmp_path / "steps.h5"
    store = open_campaign(path, n=2, seed=3, fidelity="smoke", ranges=QUICK["ranges"])
    assert finished_runs(path) == {} and len(store) == 2
    with pytest.raises(ParameterError, match="fidelity"):
        open_campaign(path, fidelity="lean")
    with store.writer():
        extend_campaign(store, 1, ranges={"angle": (70.0, 80.0)})
        assert finished_runs(path) == {} and len(store) == 3
        run_pending(store, workers=2, timeout=300, progress=False)
    assert sorted(finished_runs(path)) == [0, 1, 2]
    assert 70.0 <= Store.open(path).design[2][INPUT_NAMES.index("angle")] <= 80.0
    at_once = tmp_path / "at_once.h5"
    run_campaign(at_once, n=1, seed=4, extend=1, workers=2, **QUICK)
    design = Store.open(at_once).design
    assert len(design) == 2 and np.all(design[:, INPUT_NAMES.index("radius")] <= 0.4)


def test_a_new_campaign_records_the_default_level_lean_at_a_third_longer_step(tmp_path):
    """A campaign created without a level runs the default, lean stepped a third longer except for
    slow impacts (stores made at lean, the default before, resume at lean:
    test_a_campaign_resumes_with_the_settings_it_recorded_...)."""
    from rockbounce.campaign import open_campaign

    default, lean = level_settings(DEFAULT_LEVEL), level_settings("lean")
    assert {key for key in default if default[key] != lean[key]} == {"dt_safety", "slow_speed", "slow_dt_safety"}
    assert default["dt_safety"] == pytest.approx(4 / 3 * lean["dt_safety"])
    assert default["slow_dt_safety"] == lean["dt_safety"]
    new = open_campaign(tmp_path / "new.h5", n=1, seed=3, ranges=QUICK["ranges"])
    assert new.settings["fidelity"] == DEFAULT_LEVEL and new.settings["fidelity_settings"] == default
