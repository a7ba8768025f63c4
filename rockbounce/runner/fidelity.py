"""Named fidelity levels of the YADE scene: every numerical choice, explicit.

A level is a set of settings passed verbatim to ``scene.py`` and recorded with
every result. The physics (materials, element sizes relative to the block, support
length) is the thesis' at every level but ``smoke``; the levels differ in the
numerics: time step, contact detection, membrane extent and sampling.

Settings (lengths relative to the block radius R unless a unit is given):
    cell_ratio            R / grid spacing (thesis: 5.2)
    element_radius_ratio  R / node and connection radius (thesis: 20)
    half_extent_t         membrane half-length along the incident tangent t, in R
    half_extent_b         membrane half-width across t, in R
    slide_allowance       extra membrane length along +t per unit of expected slide
                          (|vt_in| x contact_time_scale x sqrt(R)), 0 to disable
    contact_time_scale    s/m^0.5, expected contact duration ~ scale * sqrt(R)
    support_length        m, length of the vertical supports (thesis: 2 m)
    grid_shift_t, grid_shift_b  the grid moved along t and across it by these fractions
                          of a cell, in [0, 1): where in a cell the block lands (0: on a
                          node line across t, the campaigns' choice; along t the slide
                          offset already moves it with the impact)
    self_contacts         detect contacts between membrane elements (thesis: yes)
    dt                    "stable" (safety x the critical estimate) or a fixed value in s
    dt_safety             fraction of the critical time step when dt = "stable"
    slow_speed            m/s: an impact slower than this steps at slow_dt_safety instead (None: never)
    slow_dt_safety        fraction of the critical time step for impacts slower than slow_speed
    sample_period         s, how often the block is sampled and end conditions checked
    max_time              s, simulated time after which the run is "not_separated"
    separation_hold       s, how long the block must be free and moving away
    max_travel_per_step   largest (|v| + |omega| R) dt / element radius; beyond it a run is
                          refused as unstable, its answer would drift (None: never refused)
    stop_on_separation    end the run once the block has separated (else run to max_time)
    contact_force_fraction  a contact pushing with less than this x the peak force
                          has ended (a block rolling off a weightless membrane)
    initial_gap_ratio     gap between block and membrane at the start, in R
    energy_growth_limit   block kinetic energy / input energy that flags "unstable"
    track_energy          let YADE book energies (costs a little)
    coarse_cell_max       1: the uniform membrane; 2, 4, ...: the graded one, whose cells grow up to
                          this many thesis cells away from the fine zone
    fine_half_extent      graded membrane: half-size of the zone of thesis cells and PFacets
                          around the landing point, in R
    fine_slide_allowance  graded membrane: the fine zone's extra length along +t per unit of
                          expected slide (None: the membrane's slide_allowance)
    verlet_distance       how far a body moves before the collider runs again, in element radii
                          (None: YADE's default)
"""

from __future__ import annotations

import math
from types import MappingProxyType

from rockbounce.space import ParameterError

_COMMON = {
    "cell_ratio": 5.2,
    "element_radius_ratio": 20.0,
    "support_length": 2.0,
    "max_time": 0.5,
    "separation_hold": 2e-3,
    "initial_gap_ratio": 0.02,
    "energy_growth_limit": 1.5,
    "contact_force_fraction": 0.01,
    "max_travel_per_step": 0.25,
    "stop_on_separation": True,
    "track_energy": True,
    "grid_shift_t": 0.0,
    "grid_shift_b": 0.0,
    "coarse_cell_max": 1,
    "fine_half_extent": None,
    "fine_slide_allowance": None,
    "verlet_distance": None,
    "slow_speed": None,
    "slow_dt_safety": None,
}

_LEAN_UNIFORM = {
    **_COMMON,
    "half_extent_t": 12 / 5.2,
    "half_extent_b": 12 / 5.2,
    "slide_allowance": 1.0,
    "contact_time_scale": 0.12,
    "self_contacts": False,
    "dt": "stable",
    "dt_safety": 0.0625,
    "sample_period": 5e-4,
}

_LEAN = {
    **_LEAN_UNIFORM,
    "coarse_cell_max": 4,
    "fine_half_extent": 1.0,
    "fine_slide_allowance": 2.0,
    "verlet_distance": 1.0,
    "track_energy": False,
}

LEVELS = MappingProxyType(
    {
        # The published configuration: 25 x 25 corner nodes (24 x 24 cells of R/5.2),
        # dt = 1e-7 s, contacts detected between all membrane elements.
        "thesis": MappingProxyType(
            {
                **_COMMON,
                "half_extent_t": 12 / 5.2,
                "half_extent_b": 12 / 5.2,
                "slide_allowance": 0.0,
                "contact_time_scale": 0.12,
                "self_contacts": True,
                "dt": 1e-7,
                "dt_safety": 1.0,
                "sample_period": 5e-4,
            }
        ),
        # The thesis' physics on a uniform membrane, block-membrane contacts only, dt from the
        # stability limit (1/16 of it, benchmarks/results/lever_ensembles_50members.json),
        # membrane stretched along the slide: the default until the graded membrane replaced it.
        "lean-uniform": MappingProxyType(_LEAN_UNIFORM),
        # The default before lean-long-step (the embankment model's campaigns ran at it): lean-uniform
        # with its membrane graded, the thesis' cells and PFacets within one block radius of the
        # landing and of twice the expected slide (a grazing block slides farther than
        # contact_time_scale says: fidelity_ladder_corners.json), cells up to 4 x coarser farther out
        # (benchmarks/results/fidelity_ladder.json), YADE's collider run once bodies have moved an
        # element radius, and no energy bookkeeping: it changes no answer and costs time every step
        # (level_cost.json); energy_plastic is then not recorded.
        "lean": MappingProxyType(_LEAN),
        # The default: lean with a third longer step (1/12 of the stability limit), the same graded
        # membrane in fewer steps (level_cost.json); impacts slower than 5 m/s keep lean's step: at
        # 1 and 3 m/s the longer one moved the ensemble-mean Rn past 0.02 of the reference, at 5 m/s
        # and above it stayed inside (fidelity_ladder.json, fidelity_ladder_slow_corners.json).
        "lean-long-step": MappingProxyType({**_LEAN, "dt_safety": 1 / 12, "slow_speed": 5.0, "slow_dt_safety": 1 / 16}),
        # Tests only: seconds a run, physics not converged, never used for training.
        "smoke": MappingProxyType(
            {
                **_COMMON,
                "half_extent_t": 1.2,
                "half_extent_b": 1.2,
                "slide_allowance": 0.0,
                "contact_time_scale": 0.12,
                "self_contacts": False,
                "dt": "stable",
                "dt_safety": 0.5,
                "sample_period": 5e-4,
                "max_time": 0.3,
                "track_energy": False,
                "max_travel_per_step": 0.6,  # not converged anyway: only blow-ups are refused
            }
        ),
    }
)
DEFAULT_LEVEL = "lean-long-step"


# What a setting added after a store was created meant in that store: the value reproducing the
# scene it ran (``rockbounce.campaign.recorded_overrides``).
BEFORE_ADDED = MappingProxyType(
    {
        "coarse_cell_max": 1,
        "fine_half_extent": None,
        "verlet_distance": None,
        "fine_slide_allowance": None,
        "slow_speed": None,
        "slow_dt_safety": None,
    }
)
# A setting removed since (no level used it): the value a store must have recorded for the scene of
# today to reproduce its runs.
REMOVED = MappingProxyType({"contact_travel_per_step": None})


def recorded_settings(recorded: dict) -> dict:
    """The settings a store recorded, in today's terms: a setting added since takes what it meant
    before it existed (``BEFORE_ADDED``); one removed since is dropped where it was moot
    (``REMOVED``), else ParameterError (today's scene cannot reproduce those runs)."""
    settings = {**BEFORE_ADDED, **recorded}
    for key, moot in REMOVED.items():
        if key in settings and settings.pop(key) != moot:
            raise ParameterError(
                key, recorded[key], f"{moot} (the setting was removed: these runs used a scene of before)"
            )
    return settings


def level_settings(name: str, **overrides) -> dict:
    """The settings of level ``name`` with ``overrides`` applied (unknown keys refused)."""
    if name not in LEVELS:
        raise ParameterError("fidelity", name, f"one of {sorted(LEVELS)}")
    settings = dict(LEVELS[name])
    unknown = sorted(set(overrides) - set(settings))
    if unknown:
        raise ParameterError(unknown[0], overrides[unknown[0]], f"one of the fidelity settings {sorted(settings)}")
    settings.update(overrides)
    # slow_dt_safety is used, and checked, only with a slow_speed
    for key in ("dt_safety",) if settings["slow_speed"] is None else ("dt_safety", "slow_dt_safety"):
        safety = settings[key]
        if isinstance(safety, bool) or not isinstance(safety, (int, float)) or not 0.0 < safety < math.inf:
            raise ParameterError(key, safety, "a finite fraction > 0 of the critical time step")
    slow = settings["slow_speed"]
    if slow is not None and (isinstance(slow, bool) or not isinstance(slow, (int, float)) or not 0.0 < slow < math.inf):
        raise ParameterError("slow_speed", slow, "None or a finite impact speed > 0 in m/s")
    cells = settings["coarse_cell_max"]
    if isinstance(cells, bool) or not isinstance(cells, int) or cells < 1 or cells & (cells - 1):
        raise ParameterError("coarse_cell_max", cells, "a power of two >= 1 (1: the uniform membrane)")
    fine = settings["fine_half_extent"]
    if cells > 1 and (isinstance(fine, bool) or not isinstance(fine, (int, float)) or not 0.0 < fine < math.inf):
        raise ParameterError("fine_half_extent", fine, "a finite half-size > 0, in block radii, for a graded membrane")
    allowance = settings["fine_slide_allowance"]
    if allowance is not None and (
        isinstance(allowance, bool) or not isinstance(allowance, (int, float)) or not 0.0 <= allowance < math.inf
    ):
        raise ParameterError("fine_slide_allowance", allowance, "None or a finite multiple >= 0 of the expected slide")
    if cells > 1 and settings["self_contacts"]:
        raise ParameterError("self_contacts", True, "false with a graded membrane (coarse_cell_max > 1)")
    for key in ("grid_shift_t", "grid_shift_b"):
        shift = settings[key]
        if isinstance(shift, bool) or not isinstance(shift, (int, float)) or not 0.0 <= shift < 1.0:
            raise ParameterError(key, shift, "a fraction of a cell in [0, 1)")
    return settings


def scene_settings(settings: dict, radius: float, velocity: float, angle: float) -> dict:
    """Settings for one impact: the membrane stretched and shifted along the slide.

    The block slides about |vt_in| x contact_time along +t, so the membrane gets
    ``slide_allowance`` times that extra length on the +t side (``offset_t`` shifts its
    centre, in R), and a graded membrane's fine zone (``coarse_cell_max`` > 1)
    ``fine_slide_allowance`` times it (``fine_extra_t``, in R; a uniform membrane has none).
    An impact slower than ``slow_speed`` [m/s] steps at ``slow_dt_safety``.
    """
    scene = dict(settings)
    if settings["slow_speed"] is not None and velocity < settings["slow_speed"]:
        scene["dt_safety"] = settings["slow_dt_safety"]
    slide = velocity * math.cos(math.radians(angle)) * settings["contact_time_scale"] * math.sqrt(radius)
    extra = settings["slide_allowance"] * slide / radius
    fine = settings["fine_slide_allowance"]
    scene["half_extent_t"] = settings["half_extent_t"] + extra / 2
    scene["offset_t"] = extra / 2
    if settings["coarse_cell_max"] > 1:
        scene["fine_extra_t"] = extra if fine is None else fine * slide / radius
    return scene
