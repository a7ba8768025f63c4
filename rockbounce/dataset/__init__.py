"""Campaign storage: one crash-safe HDF5/NetCDF-4 file per campaign, and its CF export."""

from rockbounce.dataset.export import export_netcdf
from rockbounce.dataset.store import PENDING, NotAStoreError, Store, StoreLockedError

__all__ = ["PENDING", "NotAStoreError", "Store", "StoreLockedError", "export_netcdf"]
