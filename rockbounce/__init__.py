"""rockbounce: rebound of rock blocks on rockfall protection embankments.

YADE DEM impacts (``rockbounce.runner``) feed a Gaussian-process surrogate
(``rockbounce.surrogate``) that trajectory codes query through
``rockbounce.predict`` and ``rockbounce.rebound``.
"""

__version__ = "0.1.0"
