"""The impact parameter space and the output variables: names, units, bounds.

This module is the one source of truth for every name that crosses a module
boundary: the sampler draws in ``DOMAIN``, the runner validates against
``PHYSICAL_LIMITS``, the dataset writes ``INPUTS`` and ``OUTPUTS`` with their
units and long names, the surrogate and the API read them back.

Conventions (face frame): ``n`` is the outward normal of the embankment face,
``t`` the tangential direction of the incident velocity (at normal incidence the
scene's fixed in-plane axis), the angle is measured between the incident
trajectory and the face (90 deg = normal impact), and a positive ``omega`` is the
rolling sense toward +t, i.e. the angular velocity vector is ``omega * (n x t)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping


class ParameterError(ValueError):
    """An input outside its allowed range; the message names the field and the range."""

    def __init__(self, field: str, value, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}={value!r} is invalid: allowed {allowed}")


@dataclass(frozen=True)
class Parameter:
    """One impact parameter with its units and a closed or half-open range [low, high]."""

    name: str
    units: str
    long_name: str
    low: float
    high: float
    low_inclusive: bool = True
    high_inclusive: bool = True

    def describe(self) -> str:
        left = "[" if self.low_inclusive else "("
        right = "]" if self.high_inclusive else ")"
        return f"{left}{self.low:g}, {self.high:g}{right} {self.units}".rstrip()

    def contains(self, value: float) -> bool:
        above = value >= self.low if self.low_inclusive else value > self.low
        below = value <= self.high if self.high_inclusive else value < self.high
        return above and below

    def check(self, value) -> float:
        """Return ``value`` as a float or raise ParameterError naming this field."""
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ParameterError(self.name, value, f"a number in {self.describe()}") from None
        if not math.isfinite(number) or not self.contains(number):
            raise ParameterError(self.name, value, self.describe())
        return number


# The campaign domain: the thesis' Table 7 ranges, with both spin senses.
DOMAIN: dict[str, Parameter] = {
    "radius": Parameter("radius", "m", "block radius", 0.3, 2.0),
    "velocity": Parameter("velocity", "m/s", "incident speed |v_in|", 5.0, 25.0),
    "angle": Parameter("angle", "degree", "angle between trajectory and face (90 = normal)", 10.0, 90.0),
    "omega": Parameter("omega", "rad/s", "incident spin, positive = rolling toward +t", -30.0, 30.0),
}
INPUT_NAMES: tuple[str, ...] = tuple(DOMAIN)

# What a single simulation accepts: physically meaningful, wider than the domain.
PHYSICAL_LIMITS: dict[str, Parameter] = {
    "radius": replace(DOMAIN["radius"], low=0.0, high=10.0, low_inclusive=False),
    "velocity": replace(DOMAIN["velocity"], low=0.0, high=100.0, low_inclusive=False),
    "angle": replace(DOMAIN["angle"], low=0.0, high=90.0, low_inclusive=False),
    "omega": replace(DOMAIN["omega"], low=-500.0, high=500.0),
    "density": Parameter("density", "kg/m3", "block density", 100.0, 20000.0),
}

DEFAULT_DENSITY = 2650.0  # kg/m3, the thesis' block


@dataclass(frozen=True)
class Property(Parameter):
    """A property of the embankment (or the block) the scene takes as an input: its thesis value
    (``default``), the range a practitioner would defend for it, and why that range."""

    default: float = math.nan
    why: str = ""


# The embankment's properties (elasto-plastic support law, thesis Table 13 and its scripts).
# Defaults are the thesis' calibration, so every call without them keeps its
# meaning; the thesis says the elasto-plastic system is "not calibrated yet with experimental data".
def _uncalibrated(name: str, units: str, long_name: str, default: float, source: str) -> Property:
    """A property the thesis gives one uncalibrated value for (``source``): screened from half to twice it."""
    return Property(
        name,
        units,
        long_name,
        0.5 * default,
        2.0 * default,
        default=default,
        why=f"{source}'s {default:g} {units}, uncalibrated: x0.5-x2",
    )


EMBANKMENT: dict[str, Property] = {
    "facing_friction": Property(
        "facing_friction",
        "degree",
        "friction angle of the block-facing contact",
        15.0,
        40.0,
        default=20.0,
        why="YADE takes the smaller angle of the two materials: the thesis scene's block (20 deg), "
        "not Table 13's 30 deg for the PFacets; facings from wet geotextile to rough soil",
    ),
    "facing_young": _uncalibrated("facing_young", "MPa", "Young's modulus of the facing (PFacets)", 40.0, "Table 13"),
    "support_tension_modulus": _uncalibrated(
        "support_tension_modulus", "MPa", "tension modulus of the supports", 1.5, "Table 13"
    ),
    "support_compression_modulus": _uncalibrated(
        "support_compression_modulus", "MPa", "compression modulus of the supports", 10.0, "Table 13"
    ),
    "support_compression_strength": _uncalibrated(
        "support_compression_strength", "MPa", "compression strength of the supports", 35.0, "Table 13"
    ),
    "membrane_density": _uncalibrated(
        "membrane_density",
        "kg/m3",
        "density of the membrane's nodes (the facing's mass lumped on them)",
        4500.0,
        "the scripts",
    ),
}
# The block's density is a run input of its own (``density``); its practitioner range:
BLOCK_DENSITY = Property(
    "density",
    "kg/m3",
    "block density",
    2000.0,
    3000.0,
    default=DEFAULT_DENSITY,
    why="rock from sandstone (about 2000) to basalt (about 3000 kg/m3)",
)


def validate_embankment(values: Mapping[str, object], support: str = "elastoplastic") -> dict[str, float]:
    """Check embankment properties: known names, finite values in the scene's physical limits
    (> 0; the friction angle below 90 deg), with the elasto-plastic support law whose
    calibration (Table 13) they vary.  Returns every property as a float, the defaults filled
    in; raises ParameterError naming the first bad field."""
    unknown = sorted(set(values) - set(EMBANKMENT))
    if unknown:
        raise ParameterError(unknown[0], values[unknown[0]], f"one of the embankment properties {sorted(EMBANKMENT)}")
    if support != "elastoplastic" and values:
        name = next(iter(values))
        raise ParameterError(name, values[name], "a property of the support='elastoplastic' embankment only")
    return {name: _physical_limits(prop).check(values.get(name, prop.default)) for name, prop in EMBANKMENT.items()}


def _physical_limits(prop: Property) -> Property:
    """What the scene accepts for an embankment property: > 0, an angle below 90 deg."""
    return replace(
        prop, low=0.0, high=90.0 if prop.units == "degree" else math.inf, low_inclusive=False, high_inclusive=False
    )


# The impacts trajectory codes send, and the embankment properties that matter: the domain of
# the embankment campaigns. Spin is bounded relative to rolling (a 0.3 m block rolling at 20 m/s
# spins at 67 rad/s) and becomes omega [rad/s] only when a run starts (``run_arguments``).
SPIN_RATIO = Parameter(
    "spin_ratio",
    "1",
    "incident spin relative to rolling, omega R / |v_in| (1: rolling toward +t without slip, < 0: backspin)",
    -1.5,
    1.5,
)
# The properties whose effect on the rebound exceeds the simulator's own scatter
# (benchmarks/results/screening.json); the others stay at their defaults.
KEPT_PROPERTIES = ("facing_friction", "facing_young", "support_tension_modulus")
EMBANKMENT_DOMAIN: dict[str, Parameter] = {
    "radius": DOMAIN["radius"],
    "velocity": replace(DOMAIN["velocity"], low=1.0, high=30.0),
    "angle": replace(DOMAIN["angle"], low=5.0),
    "spin_ratio": SPIN_RATIO,
    **{name: EMBANKMENT[name] for name in KEPT_PROPERTIES},
}
# Every parameter a campaign design may vary, with the limits a run accepts (wider than any domain).
DESIGN_LIMITS: dict[str, Parameter] = {
    **{name: PHYSICAL_LIMITS[name] for name in INPUT_NAMES},
    "spin_ratio": replace(SPIN_RATIO, low=-10.0, high=10.0),
    **{name: _physical_limits(prop) for name, prop in EMBANKMENT.items()},
}
# Campaign domains by name: a design varies the parameters of one of them.
CAMPAIGN_DOMAINS: dict[str, dict[str, Parameter]] = {"thesis": DOMAIN, "embankment": EMBANKMENT_DOMAIN}


def domain_of(names) -> dict[str, Parameter]:
    """The campaign domain whose parameters are ``names`` (in any order), or ParameterError."""
    for domain in CAMPAIGN_DOMAINS.values():
        if sorted(names) == sorted(domain):
            return domain
    raise ParameterError(
        "space", list(names), " or ".join(f"the parameters {list(domain)}" for domain in CAMPAIGN_DOMAINS.values())
    )


def run_arguments(point: Mapping[str, float]) -> dict:
    """``simulate`` keywords of a design point of either campaign domain: radius, velocity, angle,
    omega [rad/s] (from ``spin_ratio`` where the domain has it) and, where it has them, the
    ``embankment`` properties."""
    arguments = {name: float(point[name]) for name in ("radius", "velocity", "angle")}
    if "spin_ratio" in point:
        arguments["omega"] = float(point["spin_ratio"]) * arguments["velocity"] / arguments["radius"]
    else:
        arguments["omega"] = float(point["omega"])
    properties = {name: float(point[name]) for name in EMBANKMENT if name in point}
    if properties:
        arguments["embankment"] = properties
    return arguments


SUPPORT_LAWS = ("elastoplastic", "elastic")
STATUSES = ("ok", "no_contact", "not_separated", "unstable", "timeout", "crashed")


def validate_impact(
    values: Mapping[str, object], limits: Mapping[str, Parameter] = PHYSICAL_LIMITS
) -> dict[str, float]:
    """Check an impact's inputs against ``limits``; unknown names are refused.

    Returns a new dict of floats; raises ParameterError naming the first bad field.
    """
    unknown = sorted(set(values) - set(limits))
    if unknown:
        raise ParameterError(unknown[0], values[unknown[0]], f"one of the fields {sorted(limits)}")
    return {name: limits[name].check(value) for name, value in values.items()}


@dataclass(frozen=True)
class Output:
    """One output variable of a run, as stored and as learnt."""

    name: str
    units: str
    long_name: str


_OUTPUT_TABLE = [
    ("vn_in", "m/s", "incident normal velocity (n outward, negative toward the face)"),
    ("vt_in", "m/s", "incident tangential velocity"),
    ("vn_out", "m/s", "rebound normal velocity"),
    ("vt_out", "m/s", "rebound tangential velocity"),
    ("omega_in", "rad/s", "incident spin about n x t"),
    ("omega_out", "rad/s", "rebound spin about n x t"),
    ("Rn", "1", "normal restitution coefficient |vn_out / vn_in|"),
    ("Rt", "1", "tangential restitution coefficient vt_out / vt_in (NaN when vt_in ~ 0)"),
    ("vn_out_ratio", "1", "vn_out / |v_in|"),
    ("vt_out_ratio", "1", "vt_out / |v_in|"),
    ("RTE", "1", "total kinetic energy out / in, rotation included"),
    ("R_omega", "1", "omega_out / omega_in (NaN when omega_in = 0)"),
    ("force_max", "N", "peak contact force on the block, m |dv|/dt over the sample period"),
    ("penetration_max", "m", "block displacement along -n past first contact"),
    ("membrane_deflection_max", "m", "deepest membrane node below the undeformed face during contact"),
    ("contact_duration", "s", "first contact to separation"),
    ("time_to_max_penetration", "s", "first contact to maximum penetration"),
    ("energy_in", "J", "block kinetic energy before impact"),
    ("energy_out", "J", "block kinetic energy after impact"),
    ("energy_plastic", "J", "energy dissipated in plastic support and friction work (YADE tracker)"),
    ("energy_membrane", "J", "elastic and kinetic energy left in the membrane at the end"),
    ("wall_time", "s", "wall-clock time of the YADE process"),
    ("steps", "1", "time steps integrated"),
    ("dt", "s", "time step"),
    ("n_bodies", "1", "bodies in the scene"),
    ("n_interactions", "1", "interactions at the end of the run"),
    (
        "coarse_contact_samples",
        "1",
        "samples at which the block touched a graded membrane's coarse cells (0: only the thesis' cells)",
    ),
]
OUTPUTS: dict[str, Output] = {name: Output(name, units, long) for name, units, long in _OUTPUT_TABLE}
# What a surrogate's normal GP may learn: Rn itself, or vn_out / |v_in| with Rn = vn_out_ratio / sin(angle)
# derived (benchmarks/rn_parametrisation.py compares them).
NORMAL_OUTPUTS = ("Rn", "vn_out_ratio")
# Outputs a surrogate may learn that a store does not record: computed from the recorded ones when training.
LEARNT_ONLY_OUTPUTS: dict[str, Output] = {
    "spin_out_ratio": Output(
        "spin_out_ratio", "1", "omega_out R / |v_in|: the rebound spin relative to rolling at the incident speed"
    ),
}
# What a surrogate's spin GP may learn: omega_out itself, or spin_out_ratio with omega_out derived
# (benchmarks/spin_parametrisation.py compares them).
SPIN_OUTPUTS = ("omega_out", "spin_out_ratio")
