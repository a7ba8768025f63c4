"""YADE impact runs: one impact (``simulate``), fidelity levels, and many impacts in parallel."""

from rockbounce.runner.fidelity import DEFAULT_LEVEL, LEVELS, level_settings
from rockbounce.runner.simulate import ImpactResult, YadeNotFoundError, restitution, simulate

__all__ = ["DEFAULT_LEVEL", "LEVELS", "ImpactResult", "YadeNotFoundError", "level_settings", "restitution", "simulate"]
