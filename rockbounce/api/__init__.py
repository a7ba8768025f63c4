"""Query the surrogate: ``predict`` in impact parameters, ``rebound`` with 3-D vectors.

``rockbounce.api.platrock.RockbounceBounceModel`` plugs ``rebound`` into PlatRock.
"""

from .query import Prediction, default_model_path, predict, rebound, resolve_model

__all__ = ["Prediction", "default_model_path", "predict", "rebound", "resolve_model"]
