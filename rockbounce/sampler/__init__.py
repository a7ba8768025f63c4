"""Space-filling designs of impacts: narrowing the domain, Latin hypercubes, sequential extension."""

from rockbounce.sampler.lhs import (
    extend_design,
    latin_hypercube,
    narrow_space,
    parse_fix,
    parse_range,
    space_from_dict,
    space_to_dict,
    validate_points,
)

__all__ = [
    "extend_design",
    "latin_hypercube",
    "narrow_space",
    "parse_fix",
    "parse_range",
    "space_from_dict",
    "space_to_dict",
    "validate_points",
]
