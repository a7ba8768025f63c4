"""Physical impact inputs -> the GPs' [0, 1] coordinates (some inputs on a log scale)."""

from __future__ import annotations

from typing import Iterable

import numpy as np

from ..space import INPUT_NAMES, domain_of


def domain_bounds(names=INPUT_NAMES) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds, in ``names`` order, of the campaign domain of the inputs ``names``
    (the thesis' ``DOMAIN`` by default)."""
    domain = domain_of(names)
    return (np.array([domain[name].low for name in names]), np.array([domain[name].high for name in names]))


class InputScaling:
    """Physical inputs (columns ``names``) -> the GPs' coordinates: the log of ``log_inputs``, then
    linear, the domain's bounds (on the same scale) at 0 and 1."""

    def __init__(self, low: np.ndarray, high: np.ndarray, log_inputs: Iterable[str], names=INPUT_NAMES):
        self.log_inputs = tuple(log_inputs)
        self.names = tuple(names)
        unknown = sorted(set(self.log_inputs) - set(self.names))
        if unknown:
            raise ValueError(f"log_inputs: {unknown[0]!r} is not an input: allowed names among {self.names}")
        self._columns = [self.names.index(name) for name in self.log_inputs]
        columns = self._columns
        adjacent = bool(columns) and columns == list(range(columns[0], columns[-1] + 1))
        self._span = slice(columns[0], columns[-1] + 1) if adjacent else columns  # a view for radius, speed
        self.low, self.high = self.warp(low), self.warp(high)  # on the warped scale
        self.inverse_range = 1.0 / (self.high - self.low)

    def warp(self, x: np.ndarray) -> np.ndarray:
        """``x`` (..., d) with the log-scaled inputs replaced by their logarithm (a new array)."""
        x = np.array(x, dtype=np.float64)
        if x.shape == (1, len(self.names)):  # one query: fewer numpy calls, the same log
            return self.warp_one(x[0])[None]
        for column in self._columns:
            values = x[..., column]
            if not np.all(values > 0.0):
                self._refuse(column, values[~(values > 0.0)].flat[0])
            x[..., column] = np.log(values)
        return x

    def warp_one(self, row: np.ndarray) -> np.ndarray:
        """``warp`` of one query (d,) (a trajectory code's single call), with numpy's ``log`` as
        ``warp``: ``math.log`` differs from it in the last bit now and then."""
        for column in self._columns:
            if not row[column] > 0.0:
                self._refuse(column, row[column])
        values = np.array(row, dtype=np.float64)
        if self._columns:
            values[self._span] = np.log(values[self._span])
        return values

    def _refuse(self, column: int, value: float):
        raise ValueError(f"{self.names[column]} must be > 0 (the surrogate sees it on a log scale), got {value!r}")

    def unit(self, x: np.ndarray) -> np.ndarray:
        """Physical inputs (n, d) -> [0, 1] coordinates (outside for out-of-domain inputs)."""
        return (self.warp(x) - self.low) * self.inverse_range
