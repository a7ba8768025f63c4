"""Output transforms: each learnt output is modelled by a GP on an unbounded scale.

A transform is a monotone map ``u = g(y)`` from the physical value ``y`` to an
unbounded value ``u``, followed by standardisation ``z = (u - loc) / scale`` with
``loc``/``scale`` the mean/standard deviation of ``u`` over the training runs.

=================  ==============  ==========================================
output             kind            g(y)
=================  ==============  ==========================================
Rn, RTE            ``logit``       logit(clip(y, eps, 1 - eps))
vn_out_ratio       ``logit``       the same (vn_out / |v_in| in [0, 1])
vt_out_ratio       ``scaled_logit`` logit(clip((y / B + 1) / 2, eps, 1 - eps)), B = TANGENTIAL_BOUND
omega_out          ``identity``    y
spin_out_ratio     ``identity``    the same (omega_out R / |v_in|)
force_max, ...     ``log``         log(y), y > 0 required
=================  ==============  ==========================================

``spread`` is the standard deviation of ``y`` itself over the training runs: the unit
of the GP's physical noise (see ``noise_gradient``).

The inverse clips the bounded kinds back into ``[eps, 1 - eps]`` (on the [0, 1]
scale), so bounded outputs always stay in range, whatever the latent value.

Back on the physical scale a Gaussian latent ``N(mu, sigma)`` is summarised by
its median ``g^-1(mu)`` (the "mean" returned by the surrogate) and by the
half-width of its central 68.3 % interval, ``(g^-1(mu + sigma) - g^-1(mu - sigma)) / 2``
(the "std": transformed-sample quantiles, equal to sigma for ``identity``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.special import expit, logit

BOUNDED_EPS = 1e-4
# vt_out / |v_in| lies in [-B, B]. A spinning block can leave faster than it came: the
# campaign has vt_out / |v_in| up to 1.07 (omega 11-30 rad/s, 10-30 degrees); energy caps it
# at sqrt(1 + 0.4 (omega R / v)^2), which B = 2 leaves room for over most of the domain.
TANGENTIAL_BOUND = 2.0
TRANSFORM_KINDS: tuple[str, ...] = ("logit", "scaled_logit", "identity", "log")
# How _kernels.c names the kinds: 0 logistic (gain, offset), 1 log, 2 identity.
COMPILED_KIND_CODES: dict[str, float] = {"logit": 0.0, "scaled_logit": 0.0, "log": 1.0, "identity": 2.0}

# The outputs the surrogate learns and the transform each one uses.
OUTPUT_TRANSFORMS: dict[str, str] = {
    "Rn": "logit",
    "vn_out_ratio": "logit",
    "RTE": "logit",
    "vt_out_ratio": "scaled_logit",
    "omega_out": "identity",
    "spin_out_ratio": "identity",
    "force_max": "log",
    "penetration_max": "log",
    "contact_duration": "log",
}


@dataclass(frozen=True)
class Transform:
    """Physical value ``y`` <-> unbounded ``u`` <-> standardised ``z``."""

    kind: str
    loc: float = 0.0
    scale: float = 1.0
    eps: float = BOUNDED_EPS
    spread: float = 1.0

    def to_unbounded(self, y: np.ndarray) -> np.ndarray:
        """``u = g(y)``; bounded kinds clip to ``[eps, 1 - eps]`` first."""
        y = np.asarray(y, dtype=np.float64)
        if self.kind == "logit":
            return logit(np.clip(y, self.eps, 1.0 - self.eps))
        if self.kind == "scaled_logit":
            return logit(np.clip(0.5 * (y / TANGENTIAL_BOUND + 1.0), self.eps, 1.0 - self.eps))
        if self.kind == "log":
            return np.log(y)
        return y.copy()

    @functools.cached_property
    def _row(self) -> TransformStack:
        """This transform as a one-row ``TransformStack``: the inverse and the slope are written there once."""
        return TransformStack([self])

    def from_unbounded(self, u: np.ndarray) -> np.ndarray:
        """``y = g^-1(u)``, never outside the output's bounds (any shape)."""
        u = np.asarray(u, dtype=np.float64)
        return self._row.from_unbounded(u.reshape(1, -1)).reshape(u.shape)

    def noise_gradient(self, y: np.ndarray) -> np.ndarray:
        """``d z / d (y / spread)`` at ``y``: how a physical scatter of one ``spread`` shows on the z scale.

        Bounded kinds are evaluated at ``y`` clipped to ``[eps, 1 - eps]`` (on the [0, 1] scale).
        """
        y = np.asarray(y, dtype=np.float64)
        return self._row.noise_gradient(y.reshape(1, -1)).reshape(y.shape)

    def standardise(self, u: np.ndarray) -> np.ndarray:
        return (u - self.loc) / self.scale

    def unstandardise(self, z: np.ndarray) -> np.ndarray:
        return self.loc + self.scale * z


class TransformStack:
    """The transforms of several outputs applied at once to ``(p, m)`` arrays, row k by ``transforms[k]``.

    The same maps as ``Transform`` in a few numpy passes over all rows: the
    prediction path calls it once per query batch rather than a method per output.
    A logistic kind is ``y = gain * clip(expit(u), eps, 1 - eps) + offset``
    (``logit``: gain 1, offset 0; ``scaled_logit``: gain 2B, offset -B).
    """

    def __init__(self, transforms):
        def column(values):
            return np.array(values, dtype=np.float64)[:, None]

        kinds = [t.kind for t in transforms]
        self.loc, self.scale = column([t.loc for t in transforms]), column([t.scale for t in transforms])
        self._low, self._high = column([t.eps for t in transforms]), column([1.0 - t.eps for t in transforms])
        scaled_logit = [kind == "scaled_logit" for kind in kinds]
        self._gain = column([2.0 * TANGENTIAL_BOUND if s else 1.0 for s in scaled_logit])
        self._offset = column([-TANGENTIAL_BOUND if s else 0.0 for s in scaled_logit])
        self._noise_unit = column([t.spread / t.scale for t in transforms])
        self._log = np.flatnonzero([kind == "log" for kind in kinds])
        self._identity = np.flatnonzero([kind == "identity" for kind in kinds])
        self._kind_codes = column([COMPILED_KIND_CODES[kind] for kind in kinds])

    def compiled_parameters(self) -> dict[str, np.ndarray]:
        """The rows' parameters by the names of ``kernels.TRANSFORM_COLUMNS``, each (p,): what the
        compiled one-query path needs to apply these transforms."""
        columns = {
            "loc": self.loc,
            "scale": self.scale,
            "kind": self._kind_codes,
            "gain": self._gain,
            "offset": self._offset,
            "low": self._low,
            "high": self._high,
            "noise_unit": self._noise_unit,
        }
        return {name: values[:, 0] for name, values in columns.items()}

    def _probability(self, u: np.ndarray) -> np.ndarray:
        """``clip(expit(u), eps, 1 - eps)`` (two ufuncs in place: cheaper than ``np.clip`` on small arrays)."""
        p = expit(u)
        return np.minimum(np.maximum(p, self._low, out=p), self._high, out=p)

    def _overwrite(self, y: np.ndarray, u: np.ndarray, log, identity) -> np.ndarray:
        """Replace the logistic formula's rows of ``y`` by ``log(u)``/``identity(u)`` on those kinds' rows."""
        if self._log.size:
            y[..., self._log, :] = log(u[..., self._log, :])
        if self._identity.size:
            y[..., self._identity, :] = identity(u[..., self._identity, :])
        return y

    def from_unbounded(self, u: np.ndarray) -> np.ndarray:
        """``Transform.from_unbounded`` of every row; ``u`` is (p, m) or (k, p, m)."""
        y = self._gain * self._probability(u) + self._offset
        return self._overwrite(y, u, np.exp, lambda u: u)

    def median_and_noise_gradient(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``y = from_unbounded(u)`` and ``noise_gradient(y)`` of every row."""
        p = self._probability(u)
        median = self._overwrite(self._gain * p + self._offset, u, np.exp, lambda u: u)
        return median, self._slope(p, median) * self._noise_unit

    def noise_gradient(self, y: np.ndarray) -> np.ndarray:
        """``d z / d (y / spread)`` of every row at physical values ``y`` (p, m); a logistic kind is
        evaluated at its [0, 1] value clipped to ``[eps, 1 - eps]``."""
        p = (y - self._offset) / self._gain
        np.minimum(np.maximum(p, self._low, out=p), self._high, out=p)
        return self._slope(p, y) * self._noise_unit

    def _slope(self, p: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``d u / d y`` of every row at ``y``, ``p`` its logistic kinds' [0, 1] value."""
        return self._overwrite(1.0 / (self._gain * p * (1.0 - p)), y, lambda y: 1.0 / y, np.ones_like)

    def half_width(self, u_mean: np.ndarray, u_std: np.ndarray) -> np.ndarray:
        """Physical 68.3 % half-width of the latent ``N(u_mean, u_std)``: transformed-sample
        quantiles, ``(g^-1(u + sigma) - g^-1(u - sigma)) / 2`` (exactly ``u_std`` for ``identity``)."""
        bounds = np.empty((2,) + np.shape(u_mean))
        np.subtract(u_mean, u_std, out=bounds[0])
        np.add(u_mean, u_std, out=bounds[1])
        lower, upper = self.from_unbounded(bounds)
        half_width = 0.5 * (upper - lower)
        if self._identity.size:
            half_width[self._identity] = u_std[self._identity]
        return half_width


def fit_transform(name: str, y: np.ndarray) -> Transform:
    """The transform of output ``name`` with ``loc``/``scale`` fitted on finite values ``y``.

    A constant output (or a single run) gets ``scale = 1``.
    """
    if name not in OUTPUT_TRANSFORMS:
        raise ValueError(f"output {name!r} cannot be learnt: allowed {sorted(OUTPUT_TRANSFORMS)}")
    kind = OUTPUT_TRANSFORMS[name]
    y = np.asarray(y, dtype=np.float64)
    if kind == "log" and np.any(y <= 0.0):
        raise ValueError(f"output {name!r} is log-transformed and must be > 0; mark bad runs as NaN to drop them")
    u = Transform(kind).to_unbounded(y)
    scale, spread = float(np.std(u)), float(np.std(y))
    return Transform(
        kind,
        loc=float(np.mean(u)),
        scale=scale if scale > 0.0 and np.isfinite(scale) else 1.0,
        spread=spread if spread > 0.0 and np.isfinite(spread) else 1.0,
    )
