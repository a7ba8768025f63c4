"""Subsets of existing points that fill the space: which runs of a campaign to keep."""

from __future__ import annotations

import numpy as np


def space_filling_subset(x: np.ndarray, size: int) -> np.ndarray:
    """Indices of ``size`` rows of ``x`` (n, d), in the order chosen: the row nearest the centre of
    the [0, 1] box, then each time the row farthest from those already chosen (greedy maximin)."""
    chosen = [int(np.argmin(np.linalg.norm(x - 0.5, axis=1)))]
    distance = np.linalg.norm(x - x[chosen[0]], axis=1)
    while len(chosen) < size:
        chosen.append(int(np.argmax(distance)))
        np.minimum(distance, np.linalg.norm(x - x[chosen[-1]], axis=1), out=distance)
    return np.array(chosen)
