"""Space-filling designs of impact parameters in the (possibly narrowed) campaign domain.

A *space* is a ``dict[str, Parameter]`` with the parameters of one of
``space.CAMPAIGN_DOMAINS`` (the thesis' ``DOMAIN`` by default, or the embankment campaigns'),
in its order; a fixed parameter has ``low == high``. Designs are ``(n, d)`` float arrays in the
parameters' physical units, columns in the space's order. Distances and discrepancies are
measured in the unit cube of the free (non-fixed) parameters.
"""

from __future__ import annotations

import numbers
from dataclasses import replace
from typing import Mapping

import numpy as np

from rockbounce.space import DOMAIN, Parameter, ParameterError, domain_of

# extend_design: candidate batches drawn, Morris-Mitchell exponent, exchange proposals per point and free dimension.
_CANDIDATES = 16
_PHI_P = 20.0
_EXCHANGES_PER_POINT_DIM = 30
_MAX_EXCHANGES = 20_000
_MIN_DISTANCE = 1e-9  # floor on unit-cube distances so d**-p stays finite


def narrow_space(
    fix: Mapping[str, float] | None = None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    domain: Mapping[str, Parameter] = DOMAIN,
) -> dict[str, Parameter]:
    """Return ``domain`` (a campaign domain) with parameters pinned (``fix``) or narrowed (``ranges``).

    Values and ranges are in the parameter's units and must lie inside ``domain``;
    a range needs ``low < high``. Raises ParameterError naming the field.
    """
    fix = dict(fix or {})
    ranges = dict(ranges or {})
    domain = domain_of(domain)
    space = dict(domain)
    for name in [*fix, *ranges]:
        if name not in domain:
            raise ParameterError(name, fix.get(name, ranges.get(name)), f"a parameter name, one of {', '.join(domain)}")
    both = sorted(set(fix) & set(ranges))
    if both:
        raise ParameterError(both[0], (fix[both[0]], ranges[both[0]]), "either a fixed value or a range, not both")
    for name, value in fix.items():
        number = domain[name].check(value)
        space[name] = replace(domain[name], low=number, high=number)
    for name, bounds in ranges.items():
        try:
            low, high = bounds
        except (TypeError, ValueError):
            raise ParameterError(name, bounds, f"a (low, high) pair inside {domain[name].describe()}") from None
        low, high = domain[name].check(low), domain[name].check(high)
        if not low < high:
            raise ParameterError(name, (low, high), f"low < high inside {domain[name].describe()}")
        space[name] = replace(domain[name], low=low, high=high)
    return space


def _split_assignment(text: str, option: str, form: str, domain: Mapping[str, Parameter]) -> tuple[str, str]:
    name, sep, value = str(text).partition("=")
    name, value = name.strip(), value.strip()
    if not sep or not value or name not in domain:
        raise ParameterError(option, text, f"{form} with NAME one of {', '.join(domain)}")
    return name, value


def parse_fix(text: str, domain: Mapping[str, Parameter] = DOMAIN) -> tuple[str, float]:
    """Parse a ``--fix NAME=VALUE`` string of ``domain``, e.g. ``"omega=0"`` -> ``("omega", 0.0)``."""
    name, value = _split_assignment(text, "--fix", "NAME=VALUE (e.g. omega=0)", domain)
    return name, domain[name].check(value)


def parse_range(text: str, domain: Mapping[str, Parameter] = DOMAIN) -> tuple[str, tuple[float, float]]:
    """Parse a ``--range NAME=LOW:HIGH`` string of ``domain``, e.g. ``"radius=0.3:1"`` -> ``("radius", (0.3, 1.0))``."""
    form = "NAME=LOW:HIGH (e.g. radius=0.3:1)"
    name, value = _split_assignment(text, "--range", form, domain)
    parts = value.split(":")
    if len(parts) != 2 or not all(part.strip() for part in parts):
        raise ParameterError("--range", text, f"{form} with LOW < HIGH inside {domain[name].describe()}")
    low, high = (domain[name].check(part.strip()) for part in parts)
    if not low < high:
        raise ParameterError(name, (low, high), f"low < high inside {domain[name].describe()}")
    return name, (low, high)


def space_to_dict(space: Mapping[str, Parameter]) -> dict[str, list[float]]:
    """JSON-friendly ``{name: [low, high]}`` of a space (``low == high`` for a fixed parameter)."""
    low, high = _bounds(space)
    return {name: [float(lo), float(hi)] for name, lo, hi in zip(space, low, high)}


def space_from_dict(bounds: Mapping[str, tuple[float, float]]) -> dict[str, Parameter]:
    """Inverse of :func:`space_to_dict`; validated through :func:`narrow_space` in the campaign
    domain of its parameters."""
    fix = {name: b[0] for name, b in bounds.items() if len(b) == 2 and b[0] == b[1]}
    ranges = {name: tuple(b) for name, b in bounds.items() if name not in fix}
    return narrow_space(fix, ranges, domain_of(bounds))


def _bounds(space: Mapping[str, Parameter]) -> tuple[np.ndarray, np.ndarray]:
    domain = domain_of(space)
    if tuple(space) != tuple(domain):
        raise ParameterError("space", list(space), f"the parameters in the order {list(domain)}")
    low = np.array([parameter.low for parameter in space.values()], dtype=float)
    high = np.array([parameter.high for parameter in space.values()], dtype=float)
    return low, high


def _check_count(value, field: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ParameterError(field, value, f"an integer >= {minimum}")
    return int(value)


def _to_physical(unit: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map unit-cube coordinates of the free columns to physical units; fixed columns are constant."""
    free = high > low
    points = np.tile(low, (unit.shape[0], 1))
    points[:, free] = low[free] + unit * (high[free] - low[free])
    return np.minimum(points, high)


def latin_hypercube(n: int, space: Mapping[str, Parameter], seed: int | None) -> np.ndarray:
    """``n`` Latin-hypercube points of ``space``, shape ``(n, d)``, physical units.

    Uses ``scipy.stats.qmc.LatinHypercube`` over the free parameters with the
    ``random-cd`` optimisation (centred-discrepancy-reducing column exchanges);
    fixed parameters are constant columns. Same ``seed`` -> same design.
    """
    n = _check_count(n, "n", 1)
    low, high = _bounds(space)
    d = int(np.count_nonzero(high > low))
    unit = _lhs(d, n, seed, "random-cd") if d else np.empty((n, 0))
    return _to_physical(unit, low, high)


def uniform_points(n: int, space: Mapping[str, Parameter], seed: int | None) -> np.ndarray:
    """``n`` points of ``space`` from an unoptimised Latin hypercube (fast for the thousands of
    candidates and integration points of an adaptive design), shape ``(n, d)``, physical units."""
    n = _check_count(n, "n", 1)
    low, high = _bounds(space)
    d = int(np.count_nonzero(high > low))
    unit = _lhs(d, n, seed, None) if d else np.empty((n, 0))
    return _to_physical(unit, low, high)


def _as_points(X, field: str, names) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != len(names):
        raise ParameterError(
            field, f"array of shape {X.shape}", f"an array of shape (n, {len(names)}), columns {', '.join(names)}"
        )
    return X


def validate_points(X, space: Mapping[str, Parameter]) -> np.ndarray:
    """Return ``X`` as a float ``(n, d)`` array, columns in the space's order, or raise ParameterError.

    The error's ``field`` is the offending column name, its ``row`` attribute and
    message give the row of the first NaN or out-of-space value.
    """
    X = _as_points(X, "points", tuple(space))
    for column, name in enumerate(space):
        parameter = space[name]
        values = X[:, column]
        above = values >= parameter.low if parameter.low_inclusive else values > parameter.low
        below = values <= parameter.high if parameter.high_inclusive else values < parameter.high
        bad = ~(np.isfinite(values) & above & below)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            error = ParameterError(name, float(values[row]), parameter.describe())
            error.row = row
            error.args = (f"row {row}: {error.args[0]}",)
            raise error
    return X


def _lhs(d: int, n: int, rng, optimization: str | None = None) -> np.ndarray:
    """``n`` scrambled Latin-hypercube points of the unit cube ``[0, 1)**d``."""
    from scipy.stats import (
        qmc,
    )  # imported here: scipy.stats is slow to import, and rockbounce.dataset needs only validate_points

    return qmc.LatinHypercube(d=d, optimization=optimization, rng=rng).random(n)


def _squared_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1)


def _terms(squared: np.ndarray) -> np.ndarray:
    """Morris-Mitchell terms ``d**-p`` from squared distances (``inf`` -> 0)."""
    return np.maximum(squared, _MIN_DISTANCE**2) ** (-_PHI_P / 2)


def _criterion(existing: np.ndarray, new: np.ndarray) -> float:
    """Sum of ``d**-p`` over the pairs of the union that involve a new point."""
    within = _terms(_squared_distances(new, new))
    return float(_terms(_squared_distances(new, existing)).sum() + within[np.triu_indices(len(new), 1)].sum())


def extend_design(existing, n_new: int, space: Mapping[str, Parameter], seed: int | None) -> np.ndarray:
    """``n_new`` new points of ``space`` that keep ``existing`` plus them space-filling.

    Method (in the unit cube of the free parameters of ``space``; ``existing``
    points outside ``space`` still count as neighbours): draw 16 scrambled Latin
    hypercubes of ``n_new`` points, keep the one minimising the Morris-Mitchell
    criterion ``sum d_ij**-20`` over the pairs of the union that involve a new
    point (a smooth surrogate of maximising the minimum distance), then improve it
    by random column exchanges between new points, accepted only when they lower
    that criterion. Exchanges keep the new batch a Latin hypercube in its own
    right. Returns an ``(n_new, d)`` array in physical units.
    """
    n_new = _check_count(n_new, "n_new", 1)
    existing = _as_points(existing, "existing", tuple(space))
    if not np.isfinite(existing).all():
        raise ParameterError("existing", "NaN or infinite values", "finite points")
    low, high = _bounds(space)
    free = high > low
    d = int(np.count_nonzero(free))
    if d == 0:
        return _to_physical(np.empty((n_new, 0)), low, high)
    rng = np.random.default_rng(seed)
    old = (existing[:, free] - low[free]) / (high[free] - low[free])
    candidates = [_lhs(d, n_new, rng) for _ in range(_CANDIDATES)]
    new = min(candidates, key=lambda c: _criterion(old, c)).copy()
    if n_new > 1:
        _exchange_search(old, new, rng, min(_MAX_EXCHANGES, _EXCHANGES_PER_POINT_DIM * n_new * d))
    return _to_physical(new, low, high)


def _exchange_search(old: np.ndarray, new: np.ndarray, rng: np.random.Generator, proposals: int) -> None:
    """Swap one coordinate between two new points when it lowers the criterion; edits ``new`` in place."""
    m, n = len(old), len(new)
    union = np.vstack([old, new])
    squared = _squared_distances(new, union)  # from each new point to [old, new]
    squared[np.arange(n), m + np.arange(n)] = np.inf  # no self-pairs
    terms = _terms(squared)
    row_sums = terms.sum(axis=1)
    first = rng.integers(n, size=proposals)
    second = (first + 1 + rng.integers(n - 1, size=proposals)) % n
    for a, b, j in zip(first.tolist(), second.tolist(), rng.integers(new.shape[1], size=proposals).tolist()):
        column, xa, xb = union[:, j], new[a, j], new[b, j]
        shift = (xb - column) ** 2 - (xa - column) ** 2  # a takes b's coordinate j and vice versa
        row_a, row_b = squared[a] + shift, squared[b] - shift
        row_a[m + b], row_b[m + a] = squared[a, m + b], squared[b, m + a]  # the (a, b) distance is unchanged
        terms_a, terms_b = _terms(row_a), _terms(row_b)
        if terms_a.sum() + terms_b.sum() < row_sums[a] + row_sums[b]:
            for i, row, row_terms in ((a, row_a, terms_a), (b, row_b, terms_b)):
                squared[i], squared[:, m + i] = row, row[m:]
                terms[i], terms[:, m + i] = row_terms, row_terms[m:]
            row_sums = terms.sum(axis=1)
            new[[a, b], j] = new[[b, a], j]
            union[[m + a, m + b], j] = union[[m + b, m + a], j]
