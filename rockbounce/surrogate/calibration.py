"""Calibrated intervals: the shape of a new run's standardised residual, learnt from the training runs.

Each GP's predictive distribution of a new run is Gaussian on the output's unbounded scale, u ~
N(mean, std^2). The simulator's scatter is not: single grid landings fall far from the others
(heavy tails, and for Rn mostly below: ``benchmarks/residual_tails.py``), so Gaussian intervals are
too wide in the core and too narrow in the tails. A calibrated output keeps its GP's mean and std
and replaces the standard normal of z = (u - mean) / std by the distribution of the training runs'
own z, each predicted by the GP conditioned on the other folds (out-of-fold, with the fitted
hyperparameters and inducing inputs: the GP never sees the run it predicts). That distribution is
kept as a monotone map T of normal scores, s -> T(s), through its quantiles at ``PROBABILITIES``
(linear between them and beyond the last ones): the central ``level`` interval is
mean + std (T(-q), T(q)) with q the normal quantile of the level, and a draw is mean + std T(g)
with g standard normal. Without calibration T is the identity.

A banded calibration keeps one T per equal-count band of one input (the scatter changes along it: a
model's intervals otherwise too narrow where its runs scatter most and too wide elsewhere), each from
the residuals of its band; between the bands' centres (medians of the input) T is interpolated
linearly, beyond them it is the outer band's.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtri

# Probabilities of the stored quantiles: the central 68, 95 and 99 % intervals' ends among them.
PROBABILITIES = (
    0.001,
    0.0025,
    0.005,
    0.01,
    0.025,
    0.05,
    0.1,
    0.16,
    0.25,
    0.5,
    0.75,
    0.84,
    0.9,
    0.95,
    0.975,
    0.99,
    0.995,
    0.9975,
    0.999,
)
NORMAL_SCORES = ndtri(np.asarray(PROBABILITIES))
# Residuals a calibration needs: at least one beyond each outermost probability.
MIN_RESIDUALS = math.ceil(1.0 / min(PROBABILITIES))
CALIBRATION_FOLDS = 5
CALIBRATION_SEED = 0
# A band's residuals: its 0.5 % and 99.5 % quantiles (the 99 % interval's ends) still between runs.
MIN_BAND_RESIDUALS = 500
MAX_BANDS = 4


def residual_quantiles(z: np.ndarray, minimum: int = MIN_RESIDUALS) -> np.ndarray:
    """The quantiles (len(PROBABILITIES),) of standardised residuals ``z`` (finite ones), at least
    ``minimum`` of them, else ValueError."""
    z = np.asarray(z, dtype=np.float64)
    z = z[np.isfinite(z)]
    if len(z) < minimum:
        raise ValueError(f"calibration needs at least {minimum} residuals, got {len(z)}")
    return np.quantile(z, PROBABILITIES)


def residual_bands(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(edges (B + 1,), centres (B,)) of B = min(MAX_BANDS, n // MIN_BAND_RESIDUALS) equal-count
    bands of the input ``values`` (n,) of the runs, their centres the medians; ValueError below 2."""
    values = np.asarray(values, dtype=np.float64)
    count = min(MAX_BANDS, len(values) // MIN_BAND_RESIDUALS)
    if count < 2:
        raise ValueError(f"a banded calibration needs at least {2 * MIN_BAND_RESIDUALS} residuals, got {len(values)}")
    edges = np.quantile(values, np.linspace(0.0, 1.0, count + 1))
    band = band_of(values, edges)
    centres = np.array([np.median(values[band == b]) for b in range(count)])
    return edges, centres


# Band inputs beyond a model's own: a quantity of the impact computed from its inputs, by name.
# The normal speed |v_in| sin(angle) [m/s] is what Rn divides by: its scatter falls along it more
# than along the speed or the angle alone (residual_spread.json).
NORMAL_SPEED = "normal_speed"
BAND_QUANTITIES = (NORMAL_SPEED,)


def band_input_values(name: str, input_names: tuple[str, ...], x: np.ndarray) -> np.ndarray:
    """The values (m,) of band input ``name`` at the inputs ``x`` (m, d), columns ``input_names``: a
    column of ``x``, or a quantity of ``BAND_QUANTITIES``."""
    if name == NORMAL_SPEED:
        return x[:, input_names.index("velocity")] * np.sin(np.radians(x[:, input_names.index("angle")]))
    return x[:, input_names.index(name)]


def band_input_value_one(name: str, input_names: tuple[str, ...], row) -> float:
    """``band_input_values`` of one query's inputs ``row`` (d,), in Python floats."""
    if name == NORMAL_SPEED:
        return float(row[input_names.index("velocity")]) * math.sin(math.radians(row[input_names.index("angle")]))
    return float(row[input_names.index(name)])


def band_of(values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The band index of each of ``values`` (the outer edges close the outer bands)."""
    return np.clip(np.searchsorted(edges, values, side="right") - 1, 0, len(edges) - 2)


def banded_residual_quantiles(z: np.ndarray, values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(B, len(PROBABILITIES)): ``residual_quantiles`` of the residuals ``z`` of each band of ``values``."""
    band = band_of(np.asarray(values, dtype=np.float64), edges)
    return np.stack([residual_quantiles(z[band == b], MIN_BAND_RESIDUALS) for b in range(len(edges) - 1)])


def band_weights(values: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(n, B) weights of the bands at the input ``values`` (n,): linear between the centres, the
    outer band's beyond them; a row sums to 1."""
    values = np.asarray(values, dtype=np.float64)
    return np.stack([np.interp(values, centres, column) for column in np.eye(len(centres))], axis=1)


# T beyond the outermost knots continues along their segments; np.interp does it in one call through two
# far knots (a standard normal score never reaches them: its largest finite quantile in float64 is ~38).
_FAR_SCORE = 40.0


def score_map(quantiles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """T as ``np.interp``'s knots and values: the stored ``quantiles`` at ``NORMAL_SCORES`` (linear
    between them) and one far knot at each end, on the outermost segments; ``np.interp(scores,
    *score_map(quantiles))`` is T(scores) (a surrogate keeps the map: a draw's hot path)."""
    low_slope = (quantiles[1] - quantiles[0]) / (NORMAL_SCORES[1] - NORMAL_SCORES[0])
    high_slope = (quantiles[-1] - quantiles[-2]) / (NORMAL_SCORES[-1] - NORMAL_SCORES[-2])
    knots = np.concatenate([[-_FAR_SCORE], NORMAL_SCORES, [_FAR_SCORE]])
    values = np.concatenate(
        [
            [quantiles[0] + low_slope * (-_FAR_SCORE - NORMAL_SCORES[0])],
            quantiles,
            [quantiles[-1] + high_slope * (_FAR_SCORE - NORMAL_SCORES[-1])],
        ]
    )
    return knots, values
