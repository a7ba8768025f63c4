"""Which impact inputs drive the rebound: Sobol indices of the surrogate's Rn, Rt and RTE.

First-order (S1: the share of an output's variance that one input explains alone) and total
(ST: its share with all its interactions) indices over the campaign domain or a sub-range,
inputs uniform in their ranges, computed on the surrogate's medians by ``scipy.stats.sobol_indices``
(Saltelli 2010's sampling and estimators on a scrambled Sobol' sequence), with bootstrap
confidence intervals.  (SALib's releases that install beside PlatRock's numpy < 2 fail on current
pandas.)  ``Rt = vt_out / vt_in`` is undefined at normal incidence: its indices are taken over
the part of the range below ``RT_MAX_ANGLE``.
"""

from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from ..space import ParameterError, domain_of
from .query import resolve_model

SENSITIVITY_OUTPUTS = ("Rn", "Rt", "RTE")
RT_MAX_ANGLE = 80.0  # degree: above it vt_in ~ 0 and Rt's variance is that of a ratio of noise
CONFIDENCE = 0.95


def sobol_indices_of(
    function: Callable[[np.ndarray], Mapping[str, np.ndarray]],
    bounds: Mapping[str, tuple],
    samples: int = 4096,
    seed: int = 0,
) -> dict[str, dict]:
    """Sobol indices of each output of ``function`` ((n, d) inputs -> {name: (n,)}) with inputs
    uniform within ``bounds`` ({input: (low, high)}, in order): ``{output: {"S1", "S1_low",
    "S1_high", "ST", "ST_low", "ST_high"}: {input: value}}``, ``*_low``/``*_high`` the
    ``CONFIDENCE`` bootstrap interval.  ``samples`` (a power of 2) base points:
    ``samples * (d + 2)`` evaluations."""
    from scipy import stats

    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 16 or samples & (samples - 1):
        raise ParameterError("samples", samples, "a power of 2 >= 16")
    names = list(bounds)
    outputs = []

    def vectorised(x):  # scipy passes (d, n) and wants (outputs, n)
        values = function(x.T)
        outputs[:] = list(values)
        return np.stack([np.asarray(values[name], dtype=np.float64) for name in outputs])

    dists = [
        stats.uniform(loc=float(bounds[name][0]), scale=float(bounds[name][1]) - float(bounds[name][0]))
        for name in names
    ]
    result = stats.sobol_indices(func=vectorised, n=samples, dists=dists, rng=np.random.default_rng(seed))
    interval = result.bootstrap(confidence_level=CONFIDENCE, n_resamples=200)
    answer = {}
    for k, output in enumerate(outputs):
        entry = {}
        for key, values, bootstrap in (
            ("S1", result.first_order, interval.first_order),
            ("ST", result.total_order, interval.total_order),
        ):
            low, high = bootstrap.confidence_interval
            for suffix, array in (("", values), ("_low", low), ("_high", high)):
                # scipy drops the output axis when there is one output
                entry[key + suffix] = dict(zip(names, map(float, np.reshape(array, (len(outputs), -1))[k])))
        answer[output] = entry
    return answer


def sobol_indices(model=None, ranges: Mapping[str, tuple] | None = None, samples: int = 4096, seed: int = 0) -> dict:
    """Sobol indices of the surrogate's Rn, Rt and RTE (those it provides; see the module) over its campaign domain
    (the thesis' four inputs, or the embankment domain's with the spin ratio and the facing's
    properties), each input's range narrowed by ``ranges`` ({input: (low, high)}, inside it).

    Returns ``{"ranges": {input: [low, high]}, "samples", "indices": {output: ...}}`` with the
    ranges each output's indices were computed over (Rt's angle capped at ``RT_MAX_ANGLE``)."""
    surrogate = resolve_model(model)
    names = surrogate.input_names
    domain = domain_of(names)
    bounds = {name: (domain[name].low, domain[name].high) for name in names}
    for name, (low, high) in (ranges or {}).items():
        if name not in domain:
            raise ParameterError("range", name, f"one of the model's inputs {list(names)}")
        if not (domain[name].contains(low) and domain[name].contains(high) and low < high):
            raise ParameterError(name, [low, high], f"a range low < high within {domain[name].describe()}")
        bounds[name] = (float(low), float(high))

    def medians(names):
        return lambda points: surrogate.predict_mean(points, names)

    provided = tuple(name for name in ("Rn", "RTE") if name in surrogate.outputs)
    indices = sobol_indices_of(medians(provided), bounds, samples, seed) if provided else {}
    rt_bounds = dict(bounds, angle=(bounds["angle"][0], min(bounds["angle"][1], RT_MAX_ANGLE)))
    if "Rt" in surrogate.outputs and rt_bounds["angle"][0] < rt_bounds["angle"][1]:
        indices.update(sobol_indices_of(medians(("Rt",)), rt_bounds, samples, seed))
    ordered = {name: indices[name] for name in SENSITIVITY_OUTPUTS if name in indices}
    return {
        "ranges": {name: list(bounds[name]) for name in names},
        "rt_angle_range": list(rt_bounds["angle"]),
        "samples": samples,
        "confidence": CONFIDENCE,
        "indices": ordered,
    }
