import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import netCDF4
import numpy as np
import pytest
import xarray as xr

from rockbounce.dataset import PENDING, NotAStoreError, Store, StoreLockedError, export_netcdf
from rockbounce.sampler import latin_hypercube, narrow_space, space_to_dict
from rockbounce.space import DOMAIN, INPUT_NAMES, OUTPUTS, ParameterError

PROVENANCE = ("yade_version", "rockbounce_version", "fidelity", "host", "start_time", "stderr_tail")
STRINGS = ("status", "message", *PROVENANCE)
SPACE = narrow_space({"omega": 0.0}, {"radius": (0.3, 1.0)})
SETTINGS = {
    "density": 2650.0,
    "support_law": "elastoplastic",
    "fidelity": {"name": "coarse", "settings": {"mesh": 0.5, "damping": 0.2}},
    "pfacets": True,
    "space": space_to_dict(SPACE),
}


def full_result(i, status="ok"):
    result = {name: 0.5 + i + k for k, name in enumerate(OUTPUTS)}
    result.update(
        status=status,
        message=f"run {i}: fini ✓",
        yade_version="2023.02a",
        rockbounce_version="0.1.0",
        fidelity=json.dumps({"name": "coarse", "settings": {"mesh": 0.5}}),
        host="node-é",
        start_time="2024-05-01T12:00:00Z",
        stderr_tail="line 1\nline 2 \u00b5s\x00end",
    )
    return result


def fingerprint(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest(), os.stat(path).st_mtime_ns


@pytest.fixture
def store(tmp_path):
    return Store.create(tmp_path / "campaign.h5", latin_hypercube(6, SPACE, 1), settings=SETTINGS, seed=1)


def test_create_writes_pending_design_before_any_run(tmp_path, store):
    design = latin_hypercube(6, SPACE, 1)
    with xr.open_dataset(tmp_path / "campaign.h5", engine="h5netcdf") as ds:
        assert ds.sizes["run"] == 6
        assert list(ds["status"].values) == [PENDING] * 6
        np.testing.assert_array_equal(np.column_stack([ds[n].values for n in INPUT_NAMES]), design)
        assert all(np.isnan(ds[name].values).all() for name in OUTPUTS)
        assert ds.attrs["rockbounce_store"] == "1"
        assert ds.attrs["support_law"] == "elastoplastic" and ds.attrs["density"] == 2650.0
        assert json.loads(ds.attrs["fidelity"]) == SETTINGS["fidelity"]
        assert json.loads(ds.attrs["space"]) == SETTINGS["space"]
    reopened = Store.open(tmp_path / "campaign.h5")
    assert reopened.settings == SETTINGS
    assert reopened.design_seeds == [1]
    np.testing.assert_array_equal(reopened.design, design)
    assert reopened.pending() == list(range(6))


def test_create_refuses_existing_file_and_bad_input(tmp_path, store):
    before = fingerprint(store.path)
    with pytest.raises(FileExistsError):
        Store.create(store.path, latin_hypercube(2, SPACE, 0), settings={}, seed=0)
    assert fingerprint(store.path) == before
    bad = latin_hypercube(3, SPACE, 0)
    bad[2, 0] = -1.0
    with pytest.raises(ParameterError, match="row 2"):
        Store.create(tmp_path / "bad.h5", bad, settings={}, seed=0)
    with pytest.raises(ValueError, match="setting name"):
        Store.create(tmp_path / "bad.h5", bad[:2], settings={"title": "x"}, seed=0)
    with pytest.raises(TypeError):
        Store.create(tmp_path / "bad.h5", bad[:2], settings={}, seed=1.5)
    assert not (tmp_path / "bad.h5").exists()


def test_record_round_trip(store):
    with store.writer():
        store.record(0, full_result(0))
        store.record(3, {"status": "timeout", "message": "no separation after 2 s", "wall_time": 7.0, "Rt": math.nan})
        store.record(5, full_result(5, status="crashed"))
        store.record(5, full_result(50))  # overwrite, no duplicate
    assert len(store) == 6
    for ds in (Store.open(store.path).dataset(), xr.open_dataset(store.path, engine="h5netcdf").load()):
        assert ds.sizes["run"] == 6
        np.testing.assert_array_equal(ds["run"].values, np.arange(6))
        assert list(ds["status"].values) == ["ok", PENDING, PENDING, "timeout", PENDING, "ok"]
        expected = full_result(0)
        for name in OUTPUTS:
            assert ds[name].values[0] == expected[name]
            assert ds[name].values[5] == full_result(50)[name]
        for name in PROVENANCE + ("message",):
            assert str(ds[name].values[0]) == expected[name].replace("\x00", "\ufffd")
        assert ds["stderr_tail"].values[0] == "line 1\nline 2 µs\ufffdend"
        assert ds["message"].values[3] == "no separation after 2 s" and ds["host"].values[3] == ""
        assert ds["wall_time"].values[3] == 7.0 and np.isnan(ds["Rt"].values[3]) and np.isnan(ds["vn_out"].values[3])
        assert np.isnan(ds["vn_out"].values[1])
        assert list(ds["design_index"].values) == [0] * 6


def test_every_variable_has_cf_units_and_long_name(store):
    with store.writer():
        store.record(1, full_result(1))
    with netCDF4.Dataset(store.path) as nc:  # the store itself is NetCDF-4 too
        assert nc["status"][1] == "ok" and float(nc["vn_out"][1]) == full_result(1)["vn_out"]
        assert nc.rockbounce_store == "1" and nc.dimensions["run"].size == 6
    with xr.open_dataset(store.path, engine="h5netcdf") as ds:
        expected = {*INPUT_NAMES, *OUTPUTS, *STRINGS, "design_index"}
        assert set(ds.data_vars) == expected
        for name, variable in ds.variables.items():
            assert variable.attrs.get("long_name"), name
            if name in STRINGS:
                assert "units" not in variable.attrs, name
            else:
                assert variable.attrs.get("units"), name
        for name in INPUT_NAMES:
            assert ds[name].attrs["units"] == DOMAIN[name].units
        for name, output in OUTPUTS.items():
            assert (ds[name].attrs["units"], ds[name].attrs["long_name"]) == (output.units, output.long_name)


@pytest.mark.parametrize(
    "result, match",
    [
        ({"status": "ok", "colour": "red"}, "unknown result keys"),
        ({"status": "exploded"}, "status"),
        ({"status": PENDING}, "status"),
        ({"vn_out": 1.0}, "status"),
        ({"status": "ok", "vn_out": "fast"}, "vn_out"),
        ({"status": "ok", "message": 3}, "message"),
        ({"status": "ok", "start_time": "yesterday"}, "start_time"),
        ({"status": "ok", "start_time": "2024-05-01T12:00:00+02:00"}, "start_time"),
        ({"status": "ok", "fidelity": "{coarse"}, "fidelity"),
    ],
)
def test_record_rejects_bad_results_and_leaves_file_unchanged(store, result, match):
    before = fingerprint(store.path)
    with store.writer():
        with pytest.raises(ValueError, match=match):
            store.record(0, result)
    assert fingerprint(store.path) == before
    assert store.pending() == list(range(6))


def test_record_and_extend_need_the_writer(store):
    with pytest.raises(RuntimeError, match="writer"):
        store.record(0, {"status": "ok"})
    with pytest.raises(RuntimeError, match="writer"):
        store.extend(latin_hypercube(2, SPACE, 0))
    with store.writer():
        with pytest.raises(IndexError):
            store.record(6, {"status": "ok"})
        with pytest.raises(RuntimeError, match="already"):
            with store.writer():
                pass


def test_pending_and_retry_failed(store):
    with store.writer():
        for run, status in enumerate(["ok", "no_contact", "crashed", "ok", "timeout"]):
            store.record(run, {"status": status})
    assert store.pending() == [5]
    assert store.pending(retry_failed=True) == [1, 2, 4, 5]
    assert Store.open(store.path).pending(retry_failed=True) == [1, 2, 4, 5]


def test_extend_appends_pending_batch(store):
    with store.writer():
        store.record(0, full_result(0))
        new_points = latin_hypercube(3, SPACE, 9)
        assert store.extend(new_points, seed=9) == [6, 7, 8]
        assert store.extend(latin_hypercube(1, SPACE, 10)) == [9]
        store.record(7, full_result(7))
        with pytest.raises(ParameterError):
            store.extend(np.full((1, 4), np.nan))
    reopened = Store.open(store.path)
    assert len(reopened) == 10
    assert reopened.design_seeds == [1, 9, None]
    assert reopened.design_spaces == [None, None, None]  # no space given: unknown, not guessed
    np.testing.assert_array_equal(reopened.design[6:9], new_points)
    assert reopened.pending() == [1, 2, 3, 4, 5, 6, 8, 9]
    ds = reopened.dataset()
    assert list(ds["design_index"].values) == [0] * 6 + [1] * 3 + [2]
    assert ds["status"].values[0] == "ok" and ds["vn_out"].values[7] == full_result(7)["vn_out"]


def test_summary(store):
    with store.writer():
        store.record(0, {"status": "ok", "wall_time": 10.0})
        store.record(1, {"status": "ok", "wall_time": 20.0})
        store.record(2, {"status": "timeout", "wall_time": 100.0})
        store.record(3, {"status": "crashed"})
    summary = store.summary(workers=2)
    assert summary["runs"] == 6
    assert summary["counts"] == {
        PENDING: 2,
        "ok": 2,
        "no_contact": 0,
        "not_separated": 0,
        "unstable": 0,
        "timeout": 1,
        "crashed": 1,
    }
    assert summary["cpu_time_s"] == 130.0
    assert summary["mean_wall_time_ok_s"] == 15.0
    assert summary["eta_s"] == 15.0 and summary["eta_workers"] == 2
    assert store.summary()["eta_s"] == 30.0
    with pytest.raises(ValueError):
        store.summary(workers=0)


def test_open_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        Store.open(tmp_path / "nowhere.h5")


def _foreign_files(tmp_path):
    text = tmp_path / "notes.h5"
    text.write_text("not a store\n")
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as f:
        f["x"] = np.arange(3.0)
        f.attrs["title"] = "someone else's data"
    netcdf = tmp_path / "other.nc"
    xr.Dataset({"radius": ("run", [1.0, 2.0])}).to_netcdf(netcdf, engine="h5netcdf")
    return [text, empty, plain, netcdf]


def test_foreign_files_are_refused_and_untouched(tmp_path):
    for path in _foreign_files(tmp_path):
        before = fingerprint(path)
        with pytest.raises(NotAStoreError) as info:
            Store.open(path)
        assert str(path) in str(info.value)
        assert fingerprint(path) == before
        assert not os.path.exists(str(path) + ".lock")


def test_lock_in_process(store):
    other = Store.open(store.path)
    with store.writer():
        with pytest.raises(StoreLockedError, match=str(store.path)):
            with other.writer():
                pass
    with other.writer():
        other.record(0, {"status": "ok"})


HOLDER = textwrap.dedent(
    """
    import sys, time
    from rockbounce.dataset import Store
    store = Store.open(sys.argv[1])
    with store.writer():
        print("locked", flush=True)
        time.sleep(120)
    """
)


def test_lock_across_processes_and_release_on_sigkill(store):
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, store.path], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(StoreLockedError) as info:
            with Store.open(store.path).writer():
                pass
        assert store.path in str(info.value)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
        holder.stdout.close()
    with Store.open(store.path).writer() as writer:
        writer.record(2, {"status": "ok"})
    assert Store.open(store.path).pending() == [0, 1, 3, 4, 5]


WRITER = textwrap.dedent(
    """
    import os, sys
    import numpy as np
    from rockbounce.dataset import Store

    def point(i):
        return [0.3 + 0.01 * (i % 50), 5.0 + 0.1 * (i % 100), 10.0 + (i % 80), 0.0]

    def result(i):
        return {"status": "ok", "vn_out": float(i), "wall_time": 0.5 + i, "message": f"run {i} é", "host": "child"}

    path = sys.argv[1]
    if os.path.exists(path):
        store = Store.open(path)
    else:
        store = Store.create(path, np.array([point(i) for i in range(8)]), settings={"density": 2650.0}, seed=0)
    with store.writer():
        todo = store.pending()
        i = todo[0] if todo else len(store)
        while True:
            if i >= len(store):
                store.extend(np.array([point(k) for k in range(i, i + 8)]), seed=i)
            store.record(i, result(i))
            print(i, flush=True)
            i += 1
    """
)


def test_sigkill_at_random_moments_keeps_every_reported_run(tmp_path):
    path = str(tmp_path / "killed.h5")
    rng = np.random.default_rng(20240501)
    printed, in_flight = set(), set()
    for _ in range(3):
        child = subprocess.Popen(
            [sys.executable, "-c", WRITER, path], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        wanted, lines = 3 + int(rng.integers(3)), []
        while len(lines) < wanted:
            line = child.stdout.readline()
            assert line, f"writer died: {child.communicate()[1]}"
            lines.append(line)
        time.sleep(float(rng.uniform(0.0, 0.4)))  # a random moment within the next few records (tens of ms each)
        child.send_signal(signal.SIGKILL)
        out, _ = child.communicate()
        assert child.returncode == -signal.SIGKILL
        reported = [int(line) for line in lines + out.split()]
        printed.update(reported)
        in_flight.add(max(reported) + 1)  # recorded but killed before printing, possibly

        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds.load()
        done = set(np.flatnonzero(ds["status"].values == "ok").tolist())
        assert printed <= done, "a reported run is missing"
        assert done - printed <= in_flight, "a run appeared that was never recorded"
        assert set(ds["status"].values) <= {"ok", PENDING}
        for i in range(ds.sizes["run"]):
            assert ds["radius"].values[i] == 0.3 + 0.01 * (i % 50)
            assert ds["angle"].values[i] == 10.0 + (i % 80)
            if i in done:
                assert ds["vn_out"].values[i] == float(i) and ds["message"].values[i] == f"run {i} é"
            else:
                assert np.isnan(ds["vn_out"].values[i]) and ds["message"].values[i] == ""
    assert len(printed) >= 9
    with Store.open(path).writer():  # the lock died with its holder
        pass


def test_export_is_cf_netcdf4_readable_by_netcdf4(tmp_path, store):
    with store.writer():
        store.record(0, full_result(0))
        store.record(1, {"status": "no_contact", "yade_version": "2024.01", "message": "missed"})
    nc_path = tmp_path / "campaign.nc"
    assert export_netcdf(
        store.path, nc_path, command="rockbounce export campaign.h5", institution="Politecnico di Torino"
    ) == str(nc_path)
    with netCDF4.Dataset(nc_path) as nc:
        assert nc.data_model == "NETCDF4"
        assert nc.Conventions == "CF-1.8"
        assert nc.title and "La Porta G., 2019" in nc.references and "Politecnico di Torino" in nc.references
        assert nc.institution == "Politecnico di Torino"
        assert "2023.02a" in nc.source and "2024.01" in nc.source and "rockbounce" in nc.source
        assert nc.history.splitlines()[-1].endswith("rockbounce export campaign.h5")
        assert len(nc.history.splitlines()) == 2
        assert "rockbounce_store" not in nc.ncattrs()
        assert nc.dimensions["run"].size == 6
        assert nc["status"][0] == "ok" and nc["status"][1] == "no_contact" and nc["status"][2] == PENDING
        assert nc["message"][0] == "run 0: fini ✓"
        assert float(nc["vn_out"][0]) == full_result(0)["vn_out"]
        assert np.ma.is_masked(nc["vn_out"][1])
        for name, variable in nc.variables.items():
            assert "long_name" in variable.ncattrs(), name
            assert ("units" in variable.ncattrs()) == (name not in STRINGS), name
    with xr.open_dataset(nc_path, engine="h5netcdf") as ds:
        assert ds["radius"].attrs["units"] == "m"
    with pytest.raises(NotAStoreError):
        Store.open(nc_path)
    with pytest.raises(FileExistsError):
        export_netcdf(store.path, nc_path)
    export_netcdf(store.path, nc_path, overwrite=True)
    with pytest.raises(ValueError):
        export_netcdf(store.path, store.path, overwrite=True)


def test_each_design_batch_keeps_the_space_it_was_sampled_in(tmp_path):
    narrowed = narrow_space({"omega": 0.0}, {"radius": (0.3, 0.5), "angle": (10.0, 30.0)})
    store = Store.create(tmp_path / "runs.h5", latin_hypercube(3, SPACE, 1), settings=SETTINGS, seed=1, space=SPACE)
    with store.writer():
        store.extend(latin_hypercube(2, narrowed, 2), seed=2, space=narrowed)
        before = (tmp_path / "runs.h5").read_bytes()
        with pytest.raises(ParameterError) as error:  # points outside the space they claim
            store.extend(latin_hypercube(2, SPACE, 3), seed=3, space=narrowed)
        assert error.value.field in ("radius", "angle")
    assert (tmp_path / "runs.h5").read_bytes() == before  # the refused batch left nothing behind
    reopened = Store.open(tmp_path / "runs.h5")
    assert reopened.design_spaces == [space_to_dict(SPACE), space_to_dict(narrowed)]
    assert reopened.design_seeds == [1, 2]
    with xr.open_dataset(tmp_path / "runs.h5", engine="h5netcdf") as ds:
        assert json.loads(ds.attrs["design_spaces"])[1]["angle"] == [10.0, 30.0]
