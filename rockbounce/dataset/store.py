"""One crash-safe HDF5 (NetCDF-4) file per impact campaign, dimension ``run``.

Layout (``xarray.open_dataset(path, engine="h5netcdf")`` opens it):

* coordinate ``run`` (0 .. n-1), the key of every run;
* the design parameters (the global attribute ``design_parameters``, JSON: ``radius``,
  ``velocity``, ``angle``, ``omega`` when absent, or those of another of
  ``space.CAMPAIGN_DOMAINS``) and every ``space.OUTPUTS`` variable (float64, NaN until
  recorded), each with CF ``units``/``long_name``;
* ``status`` ("pending" or one of ``space.STATUSES``), ``message`` and the
  provenance strings ``yade_version``, ``rockbounce_version``, ``fidelity``
  (JSON), ``host``, ``start_time`` (ISO 8601 UTC), ``stderr_tail`` ("" until
  recorded), all variable-length UTF-8 strings;
* ``design_index``: the design batch a run comes from (0 = the design given to
  ``Store.create``, k = the k-th ``Store.extend``); the global attribute
  ``design_seeds`` is the JSON list of the batches' seeds (``null`` if unknown) and
  ``design_spaces`` the JSON list of the spaces they were sampled in
  (``{name: [low, high]}``, ``null`` if unknown);
* global attributes: ``rockbounce_store = "1"`` (the format marker), CF
  ``Conventions``/``title``/``history``/``references``/``source``, the campaign
  settings one per attribute (str, int and float as such, anything else as a
  JSON string) and all of them as the JSON object ``rockbounce_settings``.

The file is written with h5py in the NetCDF-4 layout (HDF5 dimension scales),
readable by xarray/h5netcdf and netCDF4; ``export.export_netcdf`` makes the
CF-1.8 deliverable.

Crash safety: the file at ``path`` is only ever replaced atomically. Every change
rewrites the whole (small) dataset to ``path + ".tmp"``, fsyncs it,
``os.replace``-s it onto ``path`` and fsyncs the directory, so a ``kill -9`` (or
a power loss) at any moment leaves the previous or the new complete file; a
``.tmp`` left by a kill is garbage that the next write replaces. A single writer
is enforced by an exclusive ``fcntl.flock`` on the sidecar ``path + ".lock"``
(kept on disk), which the kernel releases when the holder dies; the lock
descriptor is not inherited by subprocesses (PEP 446), so a YADE child cannot
keep it alive. Readers take no lock: they always see a complete file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import math
import numbers
import os
import re
from datetime import datetime, timezone
from typing import TYPE_CHECKING, Iterator, Mapping

import h5py
import numpy as np

from rockbounce import __version__
from rockbounce.sampler import space_to_dict, validate_points
from rockbounce.space import DESIGN_LIMITS, INPUT_NAMES, OUTPUTS, STATUSES, domain_of

if TYPE_CHECKING:
    import xarray

MARKER = "rockbounce_store"
FORMAT_VERSION = "1"
PENDING = "pending"
FAILED = tuple(s for s in STATUSES if s != "ok")
TITLE = "rockbounce: YADE DEM impacts of rock blocks on a rockfall protection embankment"
REFERENCES = (
    'La Porta G., 2019, "Modelling of the rockfall rebound on Protective Embankments", '
    "MSc thesis, Politecnico di Torino"
)

STRINGS: dict[str, str] = {
    "status": f"run status: {PENDING} or one of {', '.join(STATUSES)}",
    "message": "status message of the run",
    "yade_version": "YADE version that ran the impact",
    "rockbounce_version": "rockbounce version that ran the impact",
    "fidelity": "fidelity level of the scene, JSON object of its name and settings",
    "host": "host name of the machine that ran the impact",
    "start_time": "start time of the YADE process, ISO 8601 UTC",
    "stderr_tail": "last lines of the YADE standard error",
}
RESULT_KEYS = frozenset(OUTPUTS) | frozenset(STRINGS)
_RESERVED_ATTRS = frozenset(
    {
        MARKER,
        "rockbounce_settings",
        "design_seeds",
        "design_spaces",
        "design_parameters",
        "Conventions",
        "title",
        "history",
        "source",
        "references",
        "institution",
    }
)
_SETTING_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_RUN_ATTRS = {"units": "1", "long_name": "run index"}


# How a design batch was chosen: a Latin hypercube (or its space-filling extension), or the batch
# that most reduces the current surrogate's integrated predictive variance.
DESIGN_METHODS = ("lhs", "adaptive-imse")


class StoreLockedError(RuntimeError):
    """Another process (or another Store object) is writing this store."""

    def __init__(self, path: str):
        self.path = path
        super().__init__(
            f"campaign store {path!r} is locked by another writer ({path + '.lock'!r} is held); "
            "wait for it to finish or stop it first"
        )


class NotAStoreError(ValueError):
    """The file exists but is not a rockbounce campaign store; it was not modified."""

    def __init__(self, path: str, reason: str):
        self.path = path
        super().__init__(f"{path!r} is not a rockbounce store (campaign file): {reason}")


def variable_attrs(parameters=INPUT_NAMES) -> dict[str, dict[str, str]]:
    """CF attributes of every variable of a store whose design varies ``parameters``."""
    attrs = {
        name: {"units": DESIGN_LIMITS[name].units, "long_name": DESIGN_LIMITS[name].long_name} for name in parameters
    }
    attrs.update({name: {"units": o.units, "long_name": o.long_name} for name, o in OUTPUTS.items()})
    attrs.update({name: {"long_name": long_name} for name, long_name in STRINGS.items()})
    attrs["design_index"] = {
        "units": "1",
        "long_name": "design batch of the run (0 = initial design, k = k-th extension)",
    }
    return attrs


def _parameters(attrs: Mapping) -> tuple[str, ...]:
    """The design parameters of a store from its attributes (the thesis' four before the record existed)."""
    return tuple(json.loads(attrs["design_parameters"])) if "design_parameters" in attrs else INPUT_NAMES


def _utc_now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _json_default(value):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _to_json(value) -> str:
    return json.dumps(value, default=_json_default, sort_keys=True, allow_nan=False)


def _setting_attrs(settings: Mapping) -> dict:
    """Settings as global attributes, plus their exact JSON in ``rockbounce_settings``."""
    if not isinstance(settings, Mapping):
        raise TypeError(f"settings must be a dict, not {type(settings).__name__}")
    attrs = {}
    for key, value in settings.items():
        if not isinstance(key, str) or not _SETTING_NAME.match(key) or key in _RESERVED_ATTRS:
            raise ValueError(
                f"setting name {key!r} is invalid: use letters, digits and '_', starting with a letter, "
                f"and none of {sorted(_RESERVED_ATTRS)}"
            )
        if isinstance(value, np.generic):
            value = value.item()
        native = isinstance(value, (str, float)) or (
            isinstance(value, int) and not isinstance(value, bool) and -(2**63) <= value < 2**63
        )
        attrs[key] = value if native else _to_json(value)
    attrs["rockbounce_settings"] = _to_json(dict(settings))
    return attrs


def _check_seed(seed) -> int | None:
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"seed must be an integer or None, not {seed!r}")
    return int(seed)


def _batch_space(points: np.ndarray, space) -> dict | None:
    """``space`` as ``{name: [low, high]}`` after checking that every point lies in it (None: unknown)."""
    if space is None:
        return None
    validate_points(points, space)
    return space_to_dict(space)


def _clean_string(text: str) -> str:
    """Make ``text`` storable as an HDF5 UTF-8 string: no NUL, no lone surrogates."""
    return text.replace("\x00", "\ufffd").encode("utf-8", "replace").decode("utf-8")


def _parse_result(result: Mapping) -> dict:
    """Validate a run result; return every recorded variable's value (missing -> NaN or "")."""
    if not isinstance(result, Mapping):
        raise TypeError(f"result must be a dict, not {type(result).__name__}")
    unknown = sorted(set(result) - RESULT_KEYS)
    if unknown:
        raise ValueError(f"unknown result keys {unknown}; allowed: outputs {list(OUTPUTS)} and {list(STRINGS)}")
    if result.get("status") not in STATUSES:
        raise ValueError(f"status={result.get('status')!r} is invalid: allowed one of {STATUSES}")
    values = {}
    for name in OUTPUTS:
        value = result.get(name)
        if value is None:
            value = math.nan
        elif isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ValueError(f"output {name}={value!r} is not a number")
        values[name] = float(value)
    for name in STRINGS:
        value = result.get(name)
        value = "" if value is None else value
        if not isinstance(value, str):
            raise ValueError(f"{name}={value!r} must be a string")
        values[name] = _clean_string(value)
    if values["fidelity"]:
        try:
            json.loads(values["fidelity"])
        except json.JSONDecodeError:
            raise ValueError(f"fidelity={values['fidelity']!r} must be a JSON string") from None
    if values["start_time"]:
        try:
            start = datetime.fromisoformat(values["start_time"])
        except ValueError:
            start = None
        if start is None or start.utcoffset() is None or start.utcoffset().total_seconds() != 0:
            raise ValueError(
                f"start_time={values['start_time']!r} must be an ISO 8601 UTC time, e.g. 2024-05-01T12:00:00Z"
            )
    return values


def _new_columns(points: np.ndarray, batch: int, parameters) -> dict[str, np.ndarray]:
    n = len(points)
    columns = {name: points[:, i].copy() for i, name in enumerate(parameters)}
    columns.update({name: np.full(n, math.nan) for name in OUTPUTS})
    columns.update({name: np.full(n, "", dtype=object) for name in STRINGS})
    columns["status"][:] = PENDING
    columns["design_index"] = np.full(n, batch, dtype=np.int64)
    return columns


def _check_design(points, field: str, parameters) -> np.ndarray:
    points = validate_points(points, {name: DESIGN_LIMITS[name] for name in parameters})
    if len(points) == 0:
        raise ValueError(f"{field} has no points")
    return points


def _fsync(path: str, flags: int = os.O_RDONLY) -> None:
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _lock(path: str) -> int:
    """Take the exclusive writer lock of the store at ``path``; return its descriptor."""
    fd = os.open(path + ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise StoreLockedError(path) from None
    except BaseException:
        os.close(fd)
        raise
    return fd


def _plain(value):
    """An HDF5 attribute value as a Python str, int or float."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return value.item() if isinstance(value, np.generic) else value


def _read(path: str) -> tuple[dict[str, np.ndarray], dict]:
    """Read a store into memory (read-only open: ``path`` is never modified)."""
    os.stat(path)  # FileNotFoundError on a missing file
    if not h5py.is_hdf5(path):
        raise NotAStoreError(path, "not an HDF5 file")
    try:
        with h5py.File(path, "r") as f:
            attrs = {key: _plain(value) for key, value in f.attrs.items()}
            if attrs.get(MARKER) is None:
                raise NotAStoreError(path, f"HDF5 file without the {MARKER!r} attribute")
            if attrs[MARKER] != FORMAT_VERSION:
                raise NotAStoreError(
                    path,
                    f"unsupported store format {MARKER}={attrs[MARKER]!r} (this rockbounce reads {FORMAT_VERSION!r})",
                )
            names = set(f) - {"run"}
            try:
                expected = variable_attrs(_parameters(attrs))
            except (KeyError, ValueError) as error:
                raise NotAStoreError(
                    path, f"bad design_parameters {attrs.get('design_parameters')!r} ({error})"
                ) from None
            missing = sorted(set(expected) - names - set(OUTPUTS))
            unknown = sorted(names - set(expected))
            n = len(f["run"]) if "run" in f else -1
            if missing or unknown or n < 0 or not np.array_equal(f["run"][()], np.arange(n)):
                raise NotAStoreError(
                    path, f"unexpected layout (missing {missing}, unknown {unknown}, or a bad 'run' coordinate)"
                )
            changed = sorted(
                name for name in names if _plain(f[name].attrs.get("units")) != expected[name].get("units")
            )
            if changed:
                raise NotAStoreError(path, f"units of {changed} differ from rockbounce.space")
            columns = {}
            for name in names:
                data = f[name]
                if data.shape != (n,):
                    raise NotAStoreError(path, f"variable {name!r} has shape {data.shape}, expected ({n},)")
                columns[name] = data.asstr()[()].astype(object) if name in STRINGS else data[()]
    except OSError as error:
        raise NotAStoreError(path, f"unreadable HDF5 ({error})") from None
    for name in OUTPUTS:  # an output added to space.OUTPUTS after this store was written
        columns.setdefault(name, np.full(n, math.nan))
    return columns, attrs


def _write_netcdf4(path: str, columns: Mapping[str, np.ndarray], attrs: Mapping) -> None:
    """Write the ``run``-dimensioned columns as a NetCDF-4 file (HDF5 dimension scales).

    Same layout as h5netcdf writes, with h5py directly: about 5x faster per
    rewrite. Floats get a NaN ``_FillValue``; strings are variable-length UTF-8.
    """
    with h5py.File(path, "w", track_order=True) as f:
        f.attrs.update(attrs)
        run = f.create_dataset("run", data=np.arange(len(columns["status"]), dtype=np.int64))
        run.make_scale("run")
        run.attrs["_Netcdf4Dimid"] = np.int32(0)
        run.attrs.update(_RUN_ATTRS)
        for name, attributes in variable_attrs(_parameters(attrs)).items():
            values = columns[name]
            if name in STRINGS:
                data = f.create_dataset(name, data=values, dtype=h5py.string_dtype("utf-8"))
            elif values.dtype.kind == "f":
                data = f.create_dataset(name, data=values, fillvalue=np.nan)
                data.attrs["_FillValue"] = np.float64(np.nan)
            else:
                data = f.create_dataset(name, data=values)
            data.attrs.update(attributes)
            data.dims[0].attach_scale(run)


class Store:
    """A campaign store: the design, the status and result of every run, its provenance.

    A Store object is an in-memory snapshot of the file, refreshed on entering
    :meth:`writer`; changes (``record``, ``extend``) need the writer and are on
    disk when they return.
    """

    def __init__(self, path: str, columns: dict[str, np.ndarray], attrs: dict):
        self.path = path
        self._columns = columns
        self._attrs = attrs
        self._lock_fd: int | None = None

    @classmethod
    def create(
        cls, path, design, *, settings: Mapping, seed: int | None, space: Mapping | None = None, parameters=INPUT_NAMES
    ) -> "Store":
        """Write a new store with every design point ``pending``; never overwrites (FileExistsError).

        ``design`` is ``(n, d)``: the ``parameters`` (those of one of ``space.CAMPAIGN_DOMAINS``) in
        physical units, within ``space.DESIGN_LIMITS``; ``settings`` are the campaign's fixed settings
        (density, support law, fidelity, pfacets, narrowed space...); ``seed`` is
        the design's seed, kept in ``design_seeds``; ``space`` (name -> ``Parameter``)
        the space it was sampled in, kept in ``design_spaces`` (every point must lie in it).
        """
        path = os.fspath(path)
        parameters = tuple(domain_of(parameters))
        design = _check_design(design, "design", parameters)
        batch_space = _batch_space(design, space)
        attrs = {
            MARKER: FORMAT_VERSION,
            "Conventions": "CF-1.8",
            "title": TITLE,
            "history": f"{_utc_now()} created by rockbounce {__version__} Store.create",
            "source": f"rockbounce {__version__}, YADE DEM impact simulations",
            "references": REFERENCES,
            "design_seeds": _to_json([_check_seed(seed)]),
            "design_spaces": _to_json([batch_space]),
            "design_methods": _to_json(["lhs"]),
            **_setting_attrs(settings),
        }
        if parameters != INPUT_NAMES:  # a thesis-domain store keeps the layout it always had
            attrs["design_parameters"] = _to_json(list(parameters))
        store = cls(path, _new_columns(design, 0, parameters), attrs)
        if os.path.lexists(path):  # checked before locking too, so no .lock appears next to someone else's file
            raise FileExistsError(f"refusing to overwrite the existing file {path!r}")
        fd = _lock(path)
        try:
            if os.path.lexists(path):
                raise FileExistsError(f"refusing to overwrite the existing file {path!r}")
            store._write()
        finally:
            os.close(fd)
        return store

    @classmethod
    def open(cls, path) -> "Store":
        """Open an existing store (FileNotFoundError, NotAStoreError); reading never modifies the file."""
        path = os.fspath(path)
        return cls(path, *_read(path))

    @contextlib.contextmanager
    def writer(self) -> Iterator["Store"]:
        """Hold the store's exclusive writer lock (StoreLockedError if taken) and reload it from disk."""
        if self._lock_fd is not None:
            raise RuntimeError(f"already inside writer() of {self.path!r}")
        fd = _lock(self.path)
        try:
            self._columns, self._attrs = _read(self.path)
            self._lock_fd = fd
            yield self
        finally:
            self._lock_fd = None
            os.close(fd)

    def __len__(self) -> int:
        return len(self._columns["status"])

    @property
    def parameters(self) -> tuple[str, ...]:
        """The design's parameters, the columns of ``design``."""
        return _parameters(self._attrs)

    @property
    def design(self) -> np.ndarray:
        """The ``(n, d)`` design of every run, ``parameters`` order, physical units."""
        return np.column_stack([self._columns[name] for name in self.parameters])

    @property
    def settings(self) -> dict:
        """The campaign settings given to ``create`` (dicts and lists as decoded JSON)."""
        return json.loads(self._attrs["rockbounce_settings"])

    @property
    def design_seeds(self) -> list[int | None]:
        """Seed of each design batch, indexed by ``design_index``."""
        return json.loads(self._attrs["design_seeds"])

    @property
    def design_methods(self) -> list[str]:
        """How each design batch was chosen, indexed by ``design_index``: ``DESIGN_METHODS``
        (``"lhs"`` for every batch of a store older than this record)."""
        known = json.loads(self._attrs.get("design_methods", "[]"))
        return known + ["lhs"] * (len(self.design_seeds) - len(known))

    @property
    def design_spaces(self) -> list[dict | None]:
        """Space ``{name: [low, high]}`` each design batch was sampled in, indexed by
        ``design_index`` (None if unknown, e.g. every batch of a store older than this record)."""
        known = json.loads(self._attrs.get("design_spaces", "[]"))
        return known + [None] * (len(self.design_seeds) - len(known))

    def pending(self, retry_failed: bool = False) -> list[int]:
        """Run indices still to do: ``pending`` ones, plus every non-``ok`` status if ``retry_failed``."""
        todo = (PENDING, *FAILED) if retry_failed else (PENDING,)
        return [int(i) for i in np.flatnonzero(np.isin(self._columns["status"], todo))]

    def record(self, run: int, result: Mapping) -> None:
        """Store the result of ``run`` (overwriting a previous one); durable on return.

        ``result`` keys: ``space.OUTPUTS`` (numbers, NaN or None allowed, missing ->
        NaN), ``status`` (one of ``space.STATUSES``, required), ``message`` and the
        provenance strings (missing -> ""). Unknown keys or a bad status -> ValueError.
        """
        self._require_writer("record")
        if isinstance(run, bool) or not isinstance(run, numbers.Integral) or not 0 <= run < len(self):
            raise IndexError(f"run={run!r} is not a run index of {self.path!r} (0 .. {len(self) - 1})")
        values = _parse_result(result)
        previous = {name: self._columns[name][run] for name in values}
        for name, value in values.items():
            self._columns[name][run] = value
        try:
            self._write()
        except BaseException:
            for name, value in previous.items():
                self._columns[name][run] = value
            raise

    def extend(
        self, points, *, seed: int | None = None, space: Mapping | None = None, method: str = "lhs"
    ) -> list[int]:
        """Append ``points`` ``(m, d)`` as pending runs of a new design batch; return their run indices.

        ``seed``, ``space`` (name -> ``Parameter``, every point must lie in it) and ``method``
        (one of ``DESIGN_METHODS``) are recorded as the batch's ``design_seeds``,
        ``design_spaces`` and ``design_methods`` entries.
        """
        self._require_writer("extend")
        if method not in DESIGN_METHODS:
            raise ValueError(f"method={method!r} is invalid: allowed one of {DESIGN_METHODS}")
        points = _check_design(points, "points", self.parameters)
        methods = self.design_methods + [method]
        spaces = self.design_spaces + [_batch_space(points, space)]
        seeds = self.design_seeds + [_check_seed(seed)]
        added = _new_columns(points, len(seeds) - 1, self.parameters)
        previous = (self._columns, self._attrs)
        start = len(self)
        self._columns = {name: np.concatenate([values, added[name]]) for name, values in self._columns.items()}
        self._attrs = {
            **self._attrs,
            "design_seeds": _to_json(seeds),
            "design_spaces": _to_json(spaces),
            "design_methods": _to_json(methods),
        }
        try:
            self._write()
        except BaseException:
            self._columns, self._attrs = previous
            raise
        return list(range(start, len(self)))

    def dataset(self) -> "xarray.Dataset":
        """The whole store as an in-memory ``xarray.Dataset`` (a copy)."""
        import xarray as xr  # imported here: recording runs and summaries need no xarray/pandas

        data_vars = {
            name: ("run", self._columns[name].copy(), dict(attrs))
            for name, attrs in variable_attrs(self.parameters).items()
        }
        coords = {"run": ("run", np.arange(len(self), dtype=np.int64), dict(_RUN_ATTRS))}
        return xr.Dataset(data_vars, coords=coords, attrs=dict(self._attrs))

    def summary(self, workers: int = 1) -> dict:
        """Counts by status and time bookkeeping, seconds.

        ``cpu_time_s``: sum of ``wall_time`` over finished runs; ``mean_wall_time_ok_s``:
        mean over ``ok`` runs (NaN if none); ``eta_s``: time for the pending runs on
        ``eta_workers`` (= ``workers``) parallel workers at that mean.
        """
        if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
            raise ValueError(f"workers={workers!r} must be a positive integer")
        status = self._columns["status"]
        wall = self._columns["wall_time"]
        counts = {name: int(np.count_nonzero(status == name)) for name in (PENDING, *STATUSES)}
        ok = (status == "ok") & np.isfinite(wall)
        mean_ok = float(wall[ok].mean()) if ok.any() else math.nan
        n_pending = counts[PENDING]
        return {
            "runs": len(self),
            "counts": counts,
            "cpu_time_s": float(np.nansum(wall[status != PENDING])),
            "mean_wall_time_ok_s": mean_ok,
            "eta_s": math.ceil(n_pending / workers) * mean_ok if n_pending else 0.0,
            "eta_workers": int(workers),
        }

    def _require_writer(self, action: str) -> None:
        if self._lock_fd is None:
            raise RuntimeError(f"{action} needs the writer lock: use `with store.writer():` on {self.path!r}")

    def _write(self) -> None:
        """Atomically replace the file with the in-memory state (tmp, fsync, replace, fsync dir)."""
        tmp = self.path + ".tmp"
        try:
            _write_netcdf4(tmp, self._columns, self._attrs)
            _fsync(tmp)
            os.replace(tmp, self.path)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise
        _fsync(os.path.dirname(os.path.abspath(self.path)), os.O_RDONLY | os.O_DIRECTORY)
