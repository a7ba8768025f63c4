"""Gaussian-process surrogate of the impact outputs (JAX training, numpy prediction).

``fit`` trains a ``Surrogate`` on impact runs, ``load`` reads a saved one;
``validation`` scores it against baselines.  Everything is float64: JAX's
64-bit mode is switched on here, before any JAX array exists.
"""

import jax

jax.config.update("jax_enable_x64", True)

from .artifact import DERIVED_OUTPUTS, RT_MIN_COS, Surrogate, fit, load  # noqa: E402
from .kernels import KERNELS  # noqa: E402
from .transforms import OUTPUT_TRANSFORMS  # noqa: E402
from .validation import (  # noqa: E402
    ConstantBaseline,
    NearestNeighbourBaseline,
    holdout,
    kfold,
    metrics,
    validate,
)

__all__ = [
    "DERIVED_OUTPUTS",
    "KERNELS",
    "OUTPUT_TRANSFORMS",
    "RT_MIN_COS",
    "ConstantBaseline",
    "NearestNeighbourBaseline",
    "Surrogate",
    "fit",
    "holdout",
    "kfold",
    "load",
    "metrics",
    "validate",
]
