"""Adaptive designs: the batch of candidate points that most reduces a model's integrated variance.

IMSE / ALC (Cohn 1996; Gramacy 2020, ch. 6): for a Gaussian-process model, the predictive
variance after new runs does not depend on their outcomes, so a batch can be chosen before any
of it runs.  Greedily, each pick is the candidate that most lowers the variance summed over the
integration points once its run is known, and the posterior is updated as if it had run (a
rank-one update): W workers get W points at once.
"""

from __future__ import annotations

import numpy as np


def imse_batch(covariance: np.ndarray, integration: int, noise: float, size: int) -> np.ndarray:
    """Indices (into the candidates) of ``size`` candidates chosen one after another.

    ``covariance``: the model's posterior covariance (noise excluded) over the ``integration``
    points of the domain, then the candidates; ``noise``: the variance of one new run's noise.
    A candidate c lowers the summed variance by sum_i cov(i, c)^2 / (var(c) + noise).
    """
    covariance = np.array(covariance, dtype=np.float64)
    total = len(covariance)
    if covariance.shape != (total, total) or not 0 < integration < total:
        raise ValueError(
            f"covariance must be square over integration points then candidates, got "
            f"{covariance.shape} with {integration} integration points"
        )
    if not noise > 0.0:
        raise ValueError(f"noise={noise!r} is invalid: allowed a variance > 0")
    candidates = total - integration
    if not 1 <= size <= candidates:
        raise ValueError(f"size={size!r} is invalid: allowed 1 .. {candidates} (the candidates)")
    chosen: list[int] = []
    available = np.ones(candidates, dtype=bool)
    for _ in range(size):
        columns = covariance[:integration, integration:]
        gain = np.sum(columns**2, axis=0) / (np.diag(covariance)[integration:] + noise)
        gain[~available] = -np.inf
        pick = int(np.argmax(gain))
        chosen.append(pick)
        available[pick] = False
        column = covariance[:, integration + pick].copy()
        covariance -= np.outer(column, column) / (column[integration + pick] + noise)
    return np.array(chosen)
