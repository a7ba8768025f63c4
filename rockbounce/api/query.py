"""The query layer: rebound predictions for trajectory codes.

``predict`` answers in the surrogate's own impact parameters (radius, speed,
angle to the face, spin); ``rebound`` works with 3-D vectors in any frame.
Both use ``model`` (a ``Surrogate`` or a path to a saved one), or by default the
model shipped as ``rockbounce/data/model.nc``.  Loaded files are cached (keyed
on path and modification time).
"""

from __future__ import annotations

import functools
import math
import os
import stat
from pathlib import Path
from collections.abc import Iterator, Mapping

import numpy as np

from ..space import (
    DEFAULT_DENSITY,
    DOMAIN,
    EMBANKMENT,
    INPUT_NAMES,
    KEPT_PROPERTIES,
    PHYSICAL_LIMITS,
    ParameterError,
    domain_of,
)
from ..surrogate import RT_MIN_COS, Surrogate, load
from ..surrogate.consistency import (
    COMPONENTS,
    ENERGY_BOUND_LEVEL,
    bounded_state,
    component_energy,
    incoming_energy,
)

PREDICTED_OUTPUTS = (
    "Rn",
    "Rt",
    "RTE",
    "vt_out_ratio",
    "omega_out",
    "R_omega",
    "force_max",
    "penetration_max",
    "contact_duration",
)
REBOUND_OUTPUTS = COMPONENTS  # Rn, vt_out_ratio, omega_out; RTE, where learnt, bounds their energy
# What the consistent outgoing state rescales: the three components and the ratios derived from them.
RESCALED_OUTPUTS = ("Rn", "vt_out_ratio", "Rt", "omega_out", "R_omega")
UNIT_NORMAL_TOLERANCE = 1e-6
NORMAL_INCIDENCE_TOLERANCE = 1e-12  # |vt_in| / |v_in| below which the impact is taken as normal
NORMAL_INCIDENCE_ANGLE = math.degrees(math.acos(RT_MIN_COS))  # deg: above it Rt is NaN
RADIUS, VELOCITY, ANGLE, OMEGA = (INPUT_NAMES.index(name) for name in ("radius", "velocity", "angle", "omega"))
OUT_OF_DOMAIN_POLICIES = ("extrapolate", "clamp", "error")
ENERGY_WITHOUT_RTE = (0.0, 1.0)  # the energy ratios a consistent state may carry when no RTE is learnt
# Up to this many impacts, predict makes one compiled call each: numpy's per-call cost of the batch path
# is larger there (small_batches.json)
FEW_IMPACTS = 256


@functools.lru_cache(maxsize=8)
def _load_cached(path: str, modified_ns: int) -> Surrogate:
    return load(path)


_SHIPPED_DIRECTORY = Path(__file__).resolve().parent.parent / "data"
# The models shipped in the package, by name: ``predict(..., model="embankment")``.
SHIPPED_MODELS: dict[str, str] = {"thesis": "model.nc", "embankment": "model_embankment.nc"}
DEFAULT_MODEL = "thesis"
_SHIPPED_PATHS = {name: _SHIPPED_DIRECTORY / file for name, file in SHIPPED_MODELS.items()}  # resolved once


def default_model_path() -> Path:
    """Where the shipped default surrogate lives: ``rockbounce/data/model.nc`` in the package."""
    return shipped_model_path(DEFAULT_MODEL)


def shipped_model_path(name: str) -> Path:
    """The file of the shipped model ``name`` (one of ``SHIPPED_MODELS``) in the package."""
    return _SHIPPED_PATHS[name]


def resolve_model(model: Surrogate | str | os.PathLike | None) -> Surrogate:
    """``model`` itself, a shipped model by name (``SHIPPED_MODELS``: ``"thesis"``, the default,
    or ``"embankment"``), the surrogate saved at that path, or (``None``) the shipped default.

    A file is loaded once and reloaded only when its modification time changes: one
    ``os.stat`` a call (a trajectory code calls this once per impact)."""
    if isinstance(model, Surrogate):
        return model
    if model is None:
        path = default_model_path()
    elif isinstance(model, str) and model in SHIPPED_MODELS:
        path = _SHIPPED_PATHS[model]
    else:  # absolute, not resolved: a trajectory code's call should not pay a realpath per impact
        path = os.path.abspath(model)
    try:
        status = os.stat(path)
        found = stat.S_ISREG(status.st_mode)
    except OSError:
        found = False
    if not found:
        if model is None:
            raise FileNotFoundError(
                f"no default surrogate at {path}: train one with `rockbounce train runs.h5 -o model.nc` "
                "and pass model='model.nc', or ship it there"
            )
        raise FileNotFoundError(f"no surrogate file at {path}")
    return _load_cached(os.fspath(path), status.st_mtime_ns)


class Prediction(Mapping):
    """Predicted outputs as numpy arrays of the broadcast input shape: ``p["Rn"]`` is ``p.Rn``.

    Fields: each output of ``PREDICTED_OUTPUTS`` the surrogate provides, its
    ``<name>_std`` (and ``<name>_lo``, ``<name>_hi`` with ``predict(interval=...)``), and
    ``in_domain`` (True where all inputs lie in ``DOMAIN``).
    """

    def __init__(self, fields: dict[str, np.ndarray]):
        self._fields = fields

    def __getitem__(self, name: str) -> np.ndarray:
        return self._fields[name]

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._fields[name]
        except KeyError:
            raise AttributeError(f"no field {name!r}: available {sorted(self._fields)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields)

    def __len__(self) -> int:
        return len(self._fields)

    def __repr__(self) -> str:
        return f"Prediction(shape={self._fields['in_domain'].shape}, fields={list(self._fields)})"


def _as_float_array(name: str, value) -> np.ndarray:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a number or an array of numbers") from None


def _require(name: str, values: np.ndarray, ok: np.ndarray, allowed: str) -> None:
    """Raise ParameterError with the first offending value (or (..., 3) row) where ``ok`` is False."""
    if not ok.all():
        raise ParameterError(name, values[~ok][0].tolist(), allowed)


def _inside(parameter, values: np.ndarray) -> np.ndarray:
    above = values >= parameter.low if parameter.low_inclusive else values > parameter.low
    below = values <= parameter.high if parameter.high_inclusive else values < parameter.high
    return above & below


def _positive(name: str, value) -> np.ndarray:
    values = _as_float_array(name, value)
    _require(name, values, np.isfinite(values) & (values > 0.0), f"a finite value > 0 {DOMAIN[name].units}")
    return values


def _is_real_scalar(value) -> bool:
    """Whether ``value`` is a real Python or numpy scalar (not a bool): what one impact's compiled call
    takes (as a float)."""
    if type(value) is float:  # the common case first: one call per input of a single query
        return True
    return isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)


def _array_inputs(radius, velocity, angle, omega, strict: bool) -> tuple[np.ndarray, tuple, np.ndarray]:
    """Validated, broadcast inputs as a (n, 4) array, the broadcast shape and the in-domain mask."""
    inputs = {"radius": _positive("radius", radius), "velocity": _positive("velocity", velocity)}
    inputs["angle"] = _as_float_array("angle", angle)
    _require(
        "angle",
        inputs["angle"],
        _inside(PHYSICAL_LIMITS["angle"], inputs["angle"]),
        PHYSICAL_LIMITS["angle"].describe(),
    )
    inputs["omega"] = _as_float_array("omega", omega)
    _require("omega", inputs["omega"], np.isfinite(inputs["omega"]), f"a finite value in {DOMAIN['omega'].units}")
    try:
        broadcast = np.broadcast_arrays(*(inputs[name] for name in INPUT_NAMES))
    except ValueError:
        shapes = {name: inputs[name].shape for name in INPUT_NAMES}
        raise ValueError(f"radius, velocity, angle and omega do not broadcast together: shapes {shapes}") from None
    inputs = dict(zip(INPUT_NAMES, broadcast))
    inside = {name: _inside(DOMAIN[name], inputs[name]) for name in INPUT_NAMES}
    if strict:
        for name in INPUT_NAMES:
            _require(name, inputs[name], inside[name], DOMAIN[name].describe())
    X = np.stack([inputs[name].ravel() for name in INPUT_NAMES], axis=1)
    return X, broadcast[0].shape, np.logical_and.reduce([inside[name] for name in INPUT_NAMES])


def _thesis_properties(properties: Mapping) -> None:
    """A model of the thesis domain knows one embankment: any other property value is refused."""
    for name, value in properties.items():
        values = _as_float_array(name, value)
        default = EMBANKMENT[name].default
        _require(
            name,
            values,
            values == default,
            f"{default:g} {EMBANKMENT[name].units} (the thesis' calibration): this model was trained on "
            "that one embankment; a model of the embankment domain takes other values",
        )


def _embankment_inputs(surrogate: Surrogate, radius, velocity, angle, omega, properties: Mapping, strict: bool):
    """For a model of the embankment domain: (the impacts (n, 4), the broadcast shape, the
    in-domain mask, the model's own inputs (n, d): the spin as omega R / velocity and the
    embankment's properties, their thesis values where not given)."""
    values = _facing_values(properties)
    impact = [_as_float_array(name, value) for name, value in zip(INPUT_NAMES, (radius, velocity, angle, omega))]
    try:
        shape = np.broadcast_shapes(*(value.shape for value in impact), *(value.shape for value in values.values()))
    except ValueError:
        shapes = {name: value.shape for name, value in zip(INPUT_NAMES + tuple(values), impact + list(values.values()))}
        raise ValueError(
            f"the impact and the embankment properties do not broadcast together: shapes {shapes}"
        ) from None
    X, _, _ = _array_inputs(*(np.broadcast_to(value, shape) for value in impact), strict=False)
    queries = _model_queries(
        surrogate, X, {name: np.broadcast_to(value, shape).ravel() for name, value in values.items()}
    )
    domain = _domain(surrogate.input_names)
    inside = np.stack([_inside(domain[name], queries[:, k]) for k, name in enumerate(surrogate.input_names)], axis=1)
    if strict and not inside.all():
        row, column = np.argwhere(~inside)[0]
        name = surrogate.input_names[column]
        raise ParameterError(
            name,
            float(queries[row, column]),
            f"{domain[name].describe()} (the trained domain"
            + ("; the spin ratio is omega * radius / velocity)" if name == "spin_ratio" else ")"),
        )
    return X, shape, inside.all(axis=1).reshape(shape), queries


@functools.lru_cache(maxsize=8)
def _domain(input_names: tuple[str, ...]) -> dict:
    """``space.domain_of``, memoised: a single query's path calls it every time."""
    return domain_of(input_names)


def _scalar_facing(properties: Mapping) -> dict[str, float] | None:
    """The embankment's ``KEPT_PROPERTIES`` as finite floats (the thesis' values where not given),
    or None where any is not a finite real scalar (the array path then decides and raises)."""
    facing = {}
    for name in KEPT_PROPERTIES:
        value = properties.get(name, EMBANKMENT[name].default)
        if not _is_real_scalar(value):
            return None
        facing[name] = float(value)
        if not math.isfinite(facing[name]):
            return None
    return facing


def _facing_values(properties: Mapping) -> dict[str, np.ndarray]:
    """The embankment's ``KEPT_PROPERTIES`` as float arrays, the thesis' values where not given;
    non-finite values refused naming the field."""
    values = {}
    for name in KEPT_PROPERTIES:
        values[name] = _as_float_array(name, properties.get(name, EMBANKMENT[name].default))
        _require(name, values[name], np.isfinite(values[name]), f"a finite value in {EMBANKMENT[name].units}")
    return values


def _model_queries(surrogate: Surrogate, impacts: np.ndarray, facing: Mapping) -> np.ndarray:
    """A model of the embankment domain's own inputs (n, d) of the impacts (n, 4) on a facing
    ({property: (n,)}): the spin as omega R / velocity, the properties as they are."""
    columns = _model_columns(impacts[:, RADIUS], impacts[:, VELOCITY], impacts[:, ANGLE], impacts[:, OMEGA], facing)
    return np.stack([columns[name] for name in surrogate.input_names], axis=1)


def _model_columns(radius, velocity, angle, omega, facing: Mapping) -> dict:
    """A model of the embankment domain's inputs by name, from one impact's floats or arrays of
    them: the spin as omega R / velocity, the facing's properties as they are."""
    return {"radius": radius, "velocity": velocity, "angle": angle, "spin_ratio": omega * radius / velocity, **facing}


@functools.lru_cache(maxsize=32)
def _available_outputs(surrogate_outputs: tuple[str, ...]) -> tuple[str, ...]:
    """The names of ``PREDICTED_OUTPUTS`` a surrogate with these outputs provides, in that order."""
    return tuple(name for name in PREDICTED_OUTPUTS if name in surrogate_outputs)


def predict(
    radius,
    velocity,
    angle,
    omega,
    model=None,
    strict: bool = False,
    outputs=None,
    interval: float | None = None,
    consistent: bool = True,
    *,
    std: bool = True,
    facing_friction=None,
    facing_young=None,
    support_tension_modulus=None,
) -> Prediction:
    """Predicted rebound of a block from its impact parameters.

    radius (m), velocity = speed |v_in| (m/s), angle between trajectory and face
    (degree, 90 = normal), omega = incident spin (rad/s, > 0 rolls toward +t).
    Scalars or arrays, broadcast together.  Always refused (ParameterError naming
    the argument): NaN, radius or velocity <= 0, angle outside (0, 90].  Rows outside
    ``DOMAIN`` are extrapolated and flagged ``in_domain = False``, or refused with
    ``strict=True``.  Means are medians, stds 68.3 % half-widths (see
    ``rockbounce.surrogate``).  ``Rt = vt_out_ratio / cos(angle)`` is NaN where
    ``cos(angle) < RT_MIN_COS`` (normal incidence, vt_in ~ 0); ``R_omega`` is NaN
    where ``omega == 0``.  ``outputs``: the names to predict (default: every one of
    ``PREDICTED_OUTPUTS`` the surrogate provides); fewer names cost less.  ``interval``: a
    probability in (0, 1), e.g. 0.95, adds ``<name>_lo`` and ``<name>_hi``, the model's own central
    interval of a new run's output (its predictive quantiles, see
    ``Surrogate.predict_intervals``; not mean +- k std).  ``consistent`` (default): Rn,
    vt_out_ratio, Rt, omega_out and R_omega describe one outgoing state and RTE is its energy,
    never more than the incoming one (``rockbounce.surrogate.consistency``: the components' GPs,
    scaled together where their energy would leave RTE's 95 % interval; their stds and intervals
    scale with them, RTE's are its GP's); False: each output's own GP, independent of the others.
    ``std=False``: means only, no ``<name>_std`` fields; the means are those with std (the
    consistent state still needs RTE's std for its bound, so ``consistent=False`` is the fastest).

    ``facing_friction`` (degree), ``facing_young`` (MPa), ``support_tension_modulus`` (MPa): the
    embankment's properties (``space.EMBANKMENT``; None: the thesis' calibration), scalars or
    arrays broadcast with the impact. A model of the embankment domain takes them as inputs (and
    the spin as omega R / velocity); a model of the thesis' one embankment refuses any other value.
    Non-finite values are refused naming the field; values outside the trained ranges are
    flagged (``in_domain``) or, with ``strict``, refused.
    """
    if interval is not None and not (isinstance(interval, float) and 0.0 < interval < 1.0):
        raise ParameterError("interval", interval, "None or a probability in (0, 1), e.g. 0.95")
    properties = {
        name: value
        for name, value in (
            ("facing_friction", facing_friction),
            ("facing_young", facing_young),
            ("support_tension_modulus", support_tension_modulus),
        )
        if value is not None
    }
    surrogate = resolve_model(model)
    thesis = surrogate.input_names == INPUT_NAMES
    if thesis:
        _thesis_properties(properties)
    available = _available_outputs(surrogate.outputs)
    if outputs is None:
        names = available
    else:
        names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
        unknown = [name for name in names if name not in available]
        if unknown or not names:
            raise ParameterError("outputs", unknown[0] if unknown else names, f"names among {available}")
    consistent = consistent and _needs_state(names, surrogate.outputs)
    facing = {} if thesis else _scalar_facing(properties)
    one_impact = None if facing is None else _one_impact((radius, velocity, angle, omega))
    if one_impact is not None:  # one impact: one compiled call
        impact, shape = one_impact
        plan, labels = _prediction_plan(surrogate, names, std, interval, consistent)
        one = plan.one(*impact, tuple(facing.values()), strict)
        if one is not None:
            make = np.array if shape == () else functools.partial(np.full, shape)
            fields = dict(zip(labels, map(make, one[:-1])))
            fields["in_domain"] = np.bool_(one[-1]) if shape == () else np.full(shape, one[-1])
            return Prediction(fields)
    # arrays, or invalid or (strict) out-of-domain scalars: validated, broadcast, or refused naming the field
    if thesis:
        X, shape, in_domain = _array_inputs(radius, velocity, angle, omega, strict)
        queries = X
    else:
        X, shape, in_domain, queries = _embankment_inputs(surrogate, radius, velocity, angle, omega, properties, strict)
    arguments = (surrogate, X, queries, shape, in_domain, names, std, interval, consistent)
    return _predict_each(*arguments) if 0 < len(X) <= FEW_IMPACTS else _predict_batch(*arguments)


def _predict_each(surrogate: Surrogate, X, queries, shape, in_domain, names, std, interval, consistent) -> Prediction:
    """``predict`` of a few validated impacts X (n, 4), their model inputs ``queries`` (n, d), of the
    broadcast ``shape``: one compiled call each (``_prediction_plan``), each the batch's answer to
    rounding."""
    plan, labels = _prediction_plan(surrogate, names, std, interval, consistent)
    facing = [surrogate.input_names.index(name) for name in KEPT_PROPERTIES if name in surrogate.input_names]
    values = np.array(
        [
            plan.one(*impact, tuple(query[column] for column in facing), False)[:-1]
            for impact, query in zip(X.tolist(), queries.tolist())
        ]
    )
    fields = {label: column.reshape(shape) for label, column in zip(labels, values.T)}
    fields["in_domain"] = in_domain
    return Prediction(fields)


def _predict_batch(surrogate: Surrogate, X, queries, shape, in_domain, names, std, interval, consistent) -> Prediction:
    """``predict`` of validated impacts X (n, 4), their model inputs ``queries`` (n, d), of the
    broadcast ``shape``, in numpy: each output's GP over every impact at once."""
    asked = _with_components(names) if consistent else names
    # RTE's bound comes from the same evaluation where RTE is asked for anyway
    bound_level = ENERGY_BOUND_LEVEL if consistent and "RTE" in names else None
    if std or interval is not None:
        levels = tuple(dict.fromkeys(level for level in (interval, bound_level) if level is not None))
        full = surrogate.predict_with_intervals(
            queries,
            asked,
            levels,
            interval_names=((names if interval is not None else ()) + (("RTE",) if bound_level is not None else ())),
        )
        bounds = None if bound_level is None else full["RTE"][2][bound_level]
        answers = {
            name: (median, spread, *(intervals[interval] if interval is not None and name in names else ()))
            for name, (median, spread, intervals) in full.items()
        }
    else:  # means only; a consistent RTE is the state's energy, its bounds come from _consistent_state
        mean_names = tuple(name for name in asked if not (consistent and name == "RTE"))
        bounds, answers = None, {name: (mean,) for name, mean in surrogate.predict_mean(queries, mean_names).items()}
    if consistent:
        factor, energy = _consistent_state(
            surrogate, X, [answers[name][0] for name in REBOUND_OUTPUTS], bounds, queries
        )
        for name in names:
            if name in RESCALED_OUTPUTS:
                answers[name] = tuple(value * factor for value in answers[name])
        if "RTE" in names:  # the state's energy; its std and interval stay its GP's
            answers["RTE"] = (np.asarray(energy, dtype=np.float64).reshape(-1), *answers.get("RTE", (None,))[1:])
    answers = {name: answers[name] for name in names}
    if "Rt" in answers:  # cos(angle) < RT_MIN_COS: normal incidence, vt_in ~ 0
        normal_incidence = X[:, ANGLE] > NORMAL_INCIDENCE_ANGLE
        if normal_incidence.any():
            answers["Rt"] = tuple(np.where(normal_incidence, np.nan, value) for value in answers["Rt"])
    fields = {}
    for name, (mean, *spreads) in answers.items():
        fields[name] = mean.reshape(shape)
        if std:
            fields[name + "_std"] = spreads[0].reshape(shape)
        if interval is not None:
            fields[name + "_lo"], fields[name + "_hi"] = (bound.reshape(shape) for bound in spreads[1:])
    fields["in_domain"] = in_domain
    return Prediction(fields)


@functools.lru_cache(maxsize=64)
def _needs_state(names: tuple[str, ...], predicted: tuple[str, ...]) -> bool:
    """Whether ``names`` include an output of the consistent state and the surrogate predicts its
    components (learnt, or Rn derived)."""
    return any(name in RESCALED_OUTPUTS or name == "RTE" for name in names) and set(REBOUND_OUTPUTS) <= set(predicted)


@functools.lru_cache(maxsize=64)
def _with_components(names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` and the components of the consistent state they lack."""
    return names + tuple(name for name in REBOUND_OUTPUTS if name not in names)


def _vectors(name: str, value) -> np.ndarray:
    values = _as_float_array(name, value)
    if values.ndim == 0 or values.shape[-1] != 3:
        raise ParameterError(name, f"an array of shape {values.shape}", "an array of shape (..., 3)")
    _require(name, values, np.isfinite(values).all(axis=-1), "finite components")
    return values


def _rebound_one(
    v_in, omega_in, normal, radius, density, surrogate: Surrogate, rng, out_of_domain: str, with_inside: bool, facing
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    """``rebound`` of one impact in one compiled call (``Surrogate.rebound_plan``: a trajectory
    code's single call, where numpy's per-call cost would dominate), its median or (``rng``) one
    draw, or None where the arguments are not one valid impact, or one outside the domain under
    ``"error"``: the array path then answers or raises naming the field.  ``facing``: the
    embankment's properties for a model of the embankment domain (``_scalar_facing``), else None."""
    facing = () if facing is None else tuple(facing.values())
    plan, clamp = _rebound_plan(surrogate), out_of_domain == "clamp"
    checked = out_of_domain == "error" and rng is not None  # no draw before the domain is known
    state = plan.one(v_in, omega_in, normal, radius, density, facing, clamp, None if checked else rng)
    if state is None:
        return None
    inside, dimensions = state[6], len(surrogate.input_names)
    if out_of_domain == "error" and inside != (1 << dimensions) - 1:
        return None
    if checked:
        state = plan.one(v_in, omega_in, normal, radius, density, facing, clamp, rng)
    mask = np.array([bool(inside >> k & 1) for k in range(dimensions)]) if with_inside else None
    return np.array(state[:3]), np.array(state[3:6]), mask


def rebound(
    v_in,
    omega_in,
    normal,
    radius,
    density=DEFAULT_DENSITY,
    model=None,
    rng: np.random.Generator | None = None,
    out_of_domain: str = "extrapolate",
    **properties,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity (m/s) and angular velocity (rad/s) of a spherical block after it hits a face.

    v_in, omega_in, normal: arrays (..., 3) in one frame; ``normal`` is the outward
    unit face normal.  radius (m), density (kg/m3): scalars or arrays (...).  All
    broadcast together; results have the broadcast shape (..., 3).

    The impact is decomposed in the face frame: vn = v_in . n (must be < 0, toward
    the face), t = direction of the tangential velocity (at normal incidence a fixed
    in-plane axis: the coordinate axis least aligned with n, projected on the face),
    angle = atan2(|vn|, |vt|), and the spin about the rolling axis n x t.  The part
    of omega_in perpendicular to that axis is passed through unchanged.  The
    surrogate gives Rn, vt_out_ratio and omega_out, so that
    v_out = Rn |vn| n + vt_out_ratio |v_in| t (leaving the face) and
    omega_out = omega_out (n x t) + the unchanged part.

    Impacts outside the surrogate's trained domain (``OUT_OF_DOMAIN_POLICIES``):
    ``"extrapolate"`` (default) asks the GPs there; ``"clamp"`` answers with the
    coefficients of the nearest similar impact inside it: radius, speed and angle
    clipped to the domain, the spin set so that omega R / |v| (the spin relative to
    rolling) is kept, then clipped; Rn and vt_out_ratio are taken as they are and
    omega_out scaled back by the ratio of |v| / R (the dimensionless rebound of the
    clamped impact); ``"error"`` raises ParameterError naming the first input outside (before
    any draw from ``rng``: the error leaves the generator as it was).

    Energy cap: if the kinetic energy out (translation + rotation, m = density 4/3 pi R^3,
    I = 2/5 m R^2) exceeds the energy in, v_out and omega_out are scaled down by one
    common factor to match it.  The result does not depend on ``density`` (validated
    only): the cap compares energies of one block, and the campaign, hence the
    surrogate, has a single density.

    With ``rng`` each of Rn, vt_out_ratio, omega_out is drawn from its predictive
    distribution on the GP's unbounded scale (so bounds hold) instead of the median;
    a seeded generator gives reproducible draws (anything with numpy's ``standard_normal``,
    e.g. PlatRock's ``RandomState``).

    ``properties``: the embankment's ``facing_friction``, ``facing_young``,
    ``support_tension_modulus`` as in ``predict`` (scalars or arrays (...)); a model of the
    embankment domain takes them as inputs, with the spin relative to rolling, and its domain
    (``out_of_domain``) includes them.
    """
    return _rebound(v_in, omega_in, normal, radius, density, model, rng, out_of_domain, False, properties)[:2]


def rebound_in_domain(
    v_in,
    omega_in,
    normal,
    radius,
    density=DEFAULT_DENSITY,
    model=None,
    rng=None,
    out_of_domain: str = "extrapolate",
    **properties,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``rebound``, and where each impact's inputs lie in the trained domain: a bool array
    (..., d), one column per input of the model (``Surrogate.input_names``)."""
    return _rebound(v_in, omega_in, normal, radius, density, model, rng, out_of_domain, True, properties)


def _rebound(
    v_in, omega_in, normal, radius, density, model, rng, out_of_domain: str, with_inside: bool, properties: Mapping
):
    """``rebound``'s work: (v_out, omega_out, the in-domain mask or None unless ``with_inside``)."""
    if out_of_domain not in OUT_OF_DOMAIN_POLICIES:
        raise ParameterError("out_of_domain", out_of_domain, f"one of {OUT_OF_DOMAIN_POLICIES}")
    if properties:
        unknown = sorted(set(properties) - set(KEPT_PROPERTIES))
        if unknown:
            raise ParameterError(unknown[0], properties[unknown[0]], f"a keyword among {list(KEPT_PROPERTIES)}")
        properties = {name: value for name, value in properties.items() if value is not None}
    surrogate = resolve_model(model)
    embankment = surrogate.input_names != INPUT_NAMES
    if properties and not embankment:
        _thesis_properties(properties)
    facing = _scalar_facing(properties) if embankment else None
    if facing is not None or not embankment:
        one = _rebound_one(v_in, omega_in, normal, radius, density, surrogate, rng, out_of_domain, with_inside, facing)
        if one is not None:
            return one
    velocity, spin, normal = _vectors("v_in", v_in), _vectors("omega_in", omega_in), _vectors("normal", normal)
    radius = _positive("radius", radius)
    density = _as_float_array("density", density)
    _require("density", density, _inside(PHYSICAL_LIMITS["density"], density), PHYSICAL_LIMITS["density"].describe())
    facing = _facing_values(properties) if embankment else {}
    shapes = {
        "v_in": velocity.shape,
        "omega_in": spin.shape,
        "normal": normal.shape,
        "radius": radius.shape,
        "density": density.shape,
        **{name: a.shape for name, a in facing.items()},
    }
    try:
        shape = np.broadcast_shapes(
            velocity.shape[:-1],
            spin.shape[:-1],
            normal.shape[:-1],
            radius.shape,
            density.shape,
            *(a.shape for a in facing.values()),
        )
    except ValueError:
        raise ValueError(
            f"v_in, omega_in, normal, radius, density (and the embankment's properties) do not "
            f"broadcast: shapes {shapes}"
        ) from None
    velocity, spin, normal = (
        a.reshape(-1, 3) if a.shape[:-1] == shape else np.broadcast_to(a, shape + (3,)).reshape(-1, 3)
        for a in (velocity, spin, normal)
    )
    radius, density = (a.ravel() if a.shape == shape else np.broadcast_to(a, shape).ravel() for a in (radius, density))

    unit = np.abs(np.sqrt(np.einsum("ij,ij->i", normal, normal)) - 1.0) <= UNIT_NORMAL_TOLERANCE
    _require("normal", normal, unit, f"a unit vector (|normal| = 1 within {UNIT_NORMAL_TOLERANCE:g})")
    toward = np.einsum("ij,ij->i", velocity, normal) < 0.0
    _require("v_in", velocity, toward, "a velocity toward the face: v_in . normal < 0")
    columns = [np.broadcast_to(a, shape).ravel() for a in facing.values()]
    impacts = (
        velocity,
        spin,
        normal,
        radius,
        density,
        np.stack(columns, axis=1) if columns else np.empty((len(radius), 0)),
        out_of_domain == "clamp",
    )
    checked = out_of_domain == "error" and rng is not None  # no draw before the domain is known
    draws = None if rng is None or checked else rng.standard_normal((len(REBOUND_OUTPUTS), len(radius)))
    outgoing, queries = _rebound_plan(surrogate).many(*impacts, draws)
    inside = (queries >= surrogate.domain_low) & (queries <= surrogate.domain_high)
    if out_of_domain == "error" and not inside.all():
        names, low, high = surrogate.input_names, surrogate.domain_low, surrogate.domain_high
        row, column = np.argwhere(~inside)[0]
        raise ParameterError(
            names[column],
            float(queries[row, column]),
            f"[{low[column]:g}, {high[column]:g}] {domain_of(names)[names[column]].units} "
            "(the trained domain; out_of_domain='clamp' or 'extrapolate' answer outside it)",
        )
    if checked:
        outgoing, _ = _rebound_plan(surrogate).many(*impacts, rng.standard_normal((len(REBOUND_OUTPUTS), len(radius))))
    return (
        outgoing[:, :3].reshape(shape + (3,)),
        outgoing[:, 3:].reshape(shape + (3,)),
        inside.reshape(shape + (inside.shape[1],)) if with_inside else None,
    )


def _one_impact(impact: tuple) -> tuple[tuple, tuple] | None:
    """The four inputs of one impact as the compiled call takes them (real scalars as floats) and
    the answer's shape: () for scalars, the broadcast shape of arrays of one value each (a (1,)
    column, say); None for anything else (the array path then broadcasts or refuses it)."""
    if all(type(value) is float for value in impact):  # the common case first
        return impact, ()
    if not any(isinstance(value, np.ndarray) for value in impact):
        return tuple(float(value) if _is_real_scalar(value) else value for value in impact), ()
    try:
        arrays = [np.asarray(value, dtype=np.float64) for value in impact]
    except (TypeError, ValueError):
        return None
    if any(array.size != 1 for array in arrays):
        return None
    return tuple(float(array.reshape(-1)[0]) for array in arrays), np.broadcast_shapes(*(a.shape for a in arrays))


def _prediction_plan(surrogate: Surrogate, names: tuple[str, ...], std: bool, interval, consistent: bool):
    """``surrogate``'s compiled prediction of one impact and its fields' names
    (``Surrogate.prediction_plan``, memoised there), on the trained domain of ``space``."""
    return surrogate.prediction_plan(
        names,
        std,
        interval,
        consistent,
        RESCALED_OUTPUTS,
        NORMAL_INCIDENCE_ANGLE,
        () if surrogate.input_names == INPUT_NAMES else KEPT_PROPERTIES,
        _closed_bounds(surrogate.input_names),
    )


@functools.lru_cache(maxsize=8)
def _closed_bounds(input_names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the trained domain's parameters ``input_names`` (``DOMAIN``, or the campaign
    domain of a model of the embankment domain), each closed (what a compiled check of one impact
    assumes), else ValueError."""
    domain = DOMAIN if input_names == INPUT_NAMES else _domain(input_names)
    parameters = [domain[name] for name in input_names]
    open_ends = [p.name for p in parameters if not (p.low_inclusive and p.high_inclusive)]
    if open_ends:
        raise ValueError(f"the trained domain's {open_ends} are not closed intervals")
    return np.array([p.low for p in parameters]), np.array([p.high for p in parameters])


def _rebound_plan(surrogate: Surrogate):
    """``surrogate``'s compiled rebound (``Surrogate.rebound_plan``, memoised there): a model of the
    embankment domain takes the facing's ``KEPT_PROPERTIES``, in that order."""
    facing_names = KEPT_PROPERTIES if surrogate.input_names != INPUT_NAMES else ()
    return surrogate.rebound_plan(facing_names, UNIT_NORMAL_TOLERANCE, NORMAL_INCIDENCE_TOLERANCE)


def _consistent_state(
    surrogate: Surrogate, queries: np.ndarray, components, bounds=None, model_queries: np.ndarray | None = None
) -> tuple:
    """(k, RTE of the state) of the components (n,) each at the impacts ``queries`` (n, 4)
    (``consistency.bounded_state``), within ``bounds``, RTE's interval where already computed, else
    ``_energy_bounds`` at ``model_queries`` (the surrogate's own inputs of those impacts; default:
    ``queries``, a model of the thesis domain)."""
    inputs = queries if model_queries is None else model_queries
    if bounds is None:
        bounds = _energy_bounds(surrogate, inputs, component_energy(queries, *components) / incoming_energy(queries))
    return bounded_state(queries, *components, *bounds)


def _energy_bounds(
    surrogate: Surrogate, queries: np.ndarray, ratio: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """RTE's central ``ENERGY_BOUND_LEVEL`` interval at ``queries`` (its GP's quantiles), or (0, 1)
    for a surrogate that has not learnt RTE: the energy ratios a consistent state may carry.  Given
    the components' energy ratio (n,), the interval is computed only where it may clamp it: where
    the ratio (> 0) lies inside RTE's ``Surrogate.nested_intervals`` (from its mean alone), that
    interval is returned instead, which leaves the ratio as the full one would (k = 1)."""
    if "RTE" not in surrogate.learnt_outputs:
        return tuple(np.full(len(queries), edge) for edge in ENERGY_WITHOUT_RTE)
    if ratio is None:
        return surrogate.predict_intervals(queries, (ENERGY_BOUND_LEVEL,), ("RTE",))["RTE"][ENERGY_BOUND_LEVEL]
    low, high = surrogate.nested_intervals(queries, ENERGY_BOUND_LEVEL, "RTE")
    undecided = ~((ratio > 0.0) & (ratio >= low) & (ratio <= high))
    if undecided.any():
        low[undecided], high[undecided] = surrogate.predict_intervals(
            queries[undecided], (ENERGY_BOUND_LEVEL,), ("RTE",)
        )["RTE"][ENERGY_BOUND_LEVEL]
    return low, high
