"""Designs of impacts: narrowing the domain, Latin hypercubes, space-filling extension, adaptive batches."""

from rockbounce.sampler.adaptive import imse_batch
from rockbounce.sampler.lhs import (
    extend_design,
    latin_hypercube,
    narrow_space,
    parse_fix,
    parse_range,
    space_from_dict,
    space_to_dict,
    uniform_points,
    validate_points,
)

__all__ = [
    "extend_design",
    "imse_batch",
    "latin_hypercube",
    "narrow_space",
    "parse_fix",
    "parse_range",
    "space_from_dict",
    "space_to_dict",
    "uniform_points",
    "validate_points",
]
