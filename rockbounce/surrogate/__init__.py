"""Gaussian-process surrogate of the impact outputs (JAX training, numpy prediction).

``load`` reads a saved ``Surrogate`` and predicts with numpy, scipy and the compiled
kernels alone.  ``fit`` (``fitting``) trains one, with JAX in float64 (``gp``; the
``train`` extra); ``validation`` scores it against baselines.  Both are imported when
first used, so that querying never loads JAX.
"""

from .artifact import AUXILIARY_OUTPUTS, DERIVED_OUTPUTS, RT_MIN_COS, Surrogate, load
from .kernels import KERNELS
from .transforms import OUTPUT_TRANSFORMS

_TRAINING = {
    "fit": "fitting",
    "ConstantBaseline": "baselines",
    "NearestNeighbourBaseline": "baselines",
    "BourrierBaseline": "baselines",
    "cross_validate": "validation",
    "holdout": "validation",
    "kfold": "validation",
    "metrics": "validation",
    "validate": "validation",
}

__all__ = [
    "AUXILIARY_OUTPUTS",
    "DERIVED_OUTPUTS",
    "KERNELS",
    "OUTPUT_TRANSFORMS",
    "RT_MIN_COS",
    "Surrogate",
    "load",
    *_TRAINING,
]


def __getattr__(name):
    """``fit`` and the validation names load their module (and JAX) only when first used."""
    if name in _TRAINING:
        import importlib

        value = getattr(importlib.import_module(f"{__name__}.{_TRAINING[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
