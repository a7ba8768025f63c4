"""rockbounce: rebound of rock blocks on rockfall protection embankments.

YADE DEM impacts (``rockbounce.runner``) feed a Gaussian-process surrogate
(``rockbounce.surrogate``) that trajectory codes query through
``rockbounce.predict`` and ``rockbounce.rebound``.
"""

__version__ = "0.2.0"


def __getattr__(name):
    """``rockbounce.predict`` and ``rockbounce.rebound`` load JAX only when first used (then they are
    module attributes: later look-ups do not come here)."""
    if name in ("predict", "rebound"):
        from rockbounce import api

        globals()[name] = value = getattr(api, name)
        return value
    raise AttributeError(f"module 'rockbounce' has no attribute {name!r}")
