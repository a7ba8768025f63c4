"""Export a campaign store to a standalone CF-1.8 NetCDF-4 file."""

from __future__ import annotations

import contextlib
import os

import numpy as np

from rockbounce import __version__
from rockbounce.dataset.store import MARKER, REFERENCES, TITLE, Store, _fsync, _utc_now


def _seen(values: np.ndarray) -> list[str]:
    return sorted({str(v) for v in values if v})


def export_netcdf(
    store_path,
    nc_path,
    *,
    command: str | None = None,
    institution: str | None = None,
    overwrite: bool = False,
) -> str:
    """Write the store at ``store_path`` as a CF-1.8 NetCDF-4 file ``nc_path``; return ``nc_path``.

    Global attributes: ``Conventions``, ``title``, ``history`` (the store's, plus
    an ISO 8601 UTC line with ``command``), ``source`` (rockbounce and YADE
    versions of the recorded runs), ``references`` and ``institution`` if given.
    The export is not a store (no ``rockbounce_store`` marker). An existing
    ``nc_path`` is replaced only with ``overwrite=True`` (atomically).
    """
    store_path, nc_path = os.fspath(store_path), os.fspath(nc_path)
    if os.path.abspath(nc_path) == os.path.abspath(store_path):
        raise ValueError(f"the export {nc_path!r} would replace the store itself")
    if not overwrite and os.path.lexists(nc_path):
        raise FileExistsError(f"refusing to overwrite {nc_path!r} (pass overwrite=True)")
    ds = Store.open(store_path).dataset()
    command = command or f"rockbounce.dataset.export_netcdf({store_path!r}, {nc_path!r})"
    rockbounce_seen = _seen(ds["rockbounce_version"].values) or [__version__]
    yade_seen = _seen(ds["yade_version"].values)
    attrs = {key: value for key, value in ds.attrs.items() if key != MARKER}
    attrs.update(
        Conventions="CF-1.8",
        title=TITLE,
        history=f"{attrs.get('history', '')}\n{_utc_now()} {command}".strip(),
        source=(
            f"rockbounce {', '.join(rockbounce_seen)} (exported by rockbounce {__version__}); "
            f"YADE {', '.join(yade_seen) if yade_seen else 'none recorded'}"
        ),
        references=REFERENCES,
    )
    if institution:
        attrs["institution"] = institution
    ds.attrs = attrs
    tmp = nc_path + ".tmp"
    try:
        ds.to_netcdf(tmp, engine="h5netcdf", invalid_netcdf=False)
        _fsync(tmp)
        os.replace(tmp, nc_path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return nc_path
