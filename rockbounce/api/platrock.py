"""A PlatRock bounce model backed by the rockbounce surrogate, for PlatRock's 2-D and 3-D engines.

Written against platrock 0.4.6 (``platrock/Common/BounceModels.py``).  PlatRock builds every
bounce model of ``BounceModels.number_to_model_correspondance`` as ``cls(simulation)`` when a
run starts, and calls it at each impact on a terrain element whose ``bounce_model_number``
names it:

* 2-D (``TwoD/Objects.py``, ``Rock.bounce``): ``run(rock, segment, disable_roughness)``; the
  rock's ``vel`` is (vx, vz), its ``angVel`` one scalar, counter-clockwise in the x-z plane (a
  block rolling toward +x has angVel < 0), the segment's ``normal`` a unit 2-vector;
* 3-D (``ThreeD/Engines.py``, ``Rock_terrain_nscd_basic_contact``): ``run(rock, face)`` with
  3-vectors.

Both then read ``updated_normal``.  ``register(number)`` adds the model under a number, with its
own parameters (``valid_input_attrs``) that PlatRock validates on every segment or face that
uses it and reads from terrain files: ``mu_r`` (PlatRock's rolling friction, used while a block
rolls on the element) and ``rockbounce_draw`` (1: each rebound is drawn from the surrogate's
predictive distribution with the simulation's seeded ``random_generator``, so ``random_seed``
reproduces a run; 0: the median rebound).  The element's roughness, R_n and R_t are not used.

In 2-D the impact is embedded in 3-D as v = (vx, 0, vz), n = (nx, 0, nz) and the spin about
the y axis = -angVel (so that the surrogate's positive spin, rolling toward +t, is PlatRock's
negative one); the rebound stays in the x-z plane.

Impacts outside the surrogate's trained domain follow ``out_of_domain`` (see
``rockbounce.rebound``; default ``"clamp"``: the coefficients of the nearest similar impact
inside the domain).  After a run, each model instance tells how many impacts it answered
(``impacts``), how many were outside the trained domain (``out_of_domain_impacts``), outside in
which input (``out_of_domain_by_input``), and how many calls found the block not moving toward
the element (``not_approaching``: its velocity is left as it was).
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..space import DEFAULT_DENSITY, EMBANKMENT, KEPT_PROPERTIES, PHYSICAL_LIMITS, ParameterError
from .query import OUT_OF_DOMAIN_POLICIES, rebound_in_domain, resolve_model

DEFAULT_NUMBER = 3  # PlatRock 0.4.6 numbers its own models 0 (Classical), 1 (Pfeiffer) and 2 (Bourrier)
DEFAULT_OUT_OF_DOMAIN = "clamp"
# The placeholder of PlatRock's forest table (``offline_forest_table``): never used with the forest off.
FOREST_TABLE = "Rock_impacts_on_tree_2022.hdf5"


def _finite_vector(field: str, value, size: int) -> np.ndarray:
    try:
        vector = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(field, value, f"a vector of {size} finite numbers") from None
    if vector.shape != (size,) or not np.all(np.isfinite(vector)):
        raise ParameterError(field, np.asarray(value).tolist(), f"a vector of {size} finite numbers")
    return vector


def _unit_normal(field: str, value, size: int) -> np.ndarray:
    normal = _finite_vector(field, value, size)
    length = math.sqrt(float(normal @ normal))
    if not length > 0.0:
        raise ParameterError(field, normal.tolist(), "a non-zero vector (the element's outward normal)")
    return normal / length


def _like(original, values) -> np.ndarray:
    """``values`` as a new float array of ``original``'s class (numpy, or PlatRock's ``Vector1/2/3``,
    which subclass it without state of their own)."""
    return np.array(values, dtype=np.float64).view(type(original))


def _positive(field: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(field, value, "a finite number > 0") from None
    if not (math.isfinite(number) and number > 0.0):
        raise ParameterError(field, value, "a finite number > 0")
    return number


class RockbounceBounceModel:
    """PlatRock bounce model: ``run(rock, element[, disable_roughness])`` sets the rock's rebound
    ``vel`` and ``angVel``.

    Built by PlatRock as ``cls(simulation)``; ``using`` (and ``register``, which calls it) makes
    the class with its surrogate (``model``: a path, a ``Surrogate`` or None for the shipped one)
    and its ``out_of_domain`` policy.  Without a simulation (``cls()``), every rebound is the median.
    """

    model = None
    out_of_domain = DEFAULT_OUT_OF_DOMAIN
    number = None
    valid_input_attrs = None  # set by ``register`` (PlatRock's ParametersDescriptorsSet)

    @classmethod
    def using(cls, model=None, out_of_domain: str = DEFAULT_OUT_OF_DOMAIN, **attributes) -> type:
        """A subclass that answers with ``model`` under the ``out_of_domain`` policy."""
        if out_of_domain not in OUT_OF_DOMAIN_POLICIES:
            raise ParameterError("out_of_domain", out_of_domain, f"one of {OUT_OF_DOMAIN_POLICIES}")
        number = attributes.get("number")
        name = cls.__name__ if number is None else f"RockbounceBounceModel{number}"
        return type(
            name, (cls,), {"model": model, "out_of_domain": out_of_domain, "__module__": __name__, **attributes}
        )

    def __init__(self, simulation=None):
        self.simulation = simulation
        self.surrogate = resolve_model(self.model)
        self.updated_normal = None
        self.impacts = 0
        self.out_of_domain_impacts = 0
        self.out_of_domain_by_input = dict.fromkeys(self.surrogate.input_names, 0)
        self.not_approaching = 0

    def _generator(self, element):
        """The simulation's seeded generator where the element asks for drawn rebounds, else None."""
        draw = getattr(element, "rockbounce_draw", 0)
        if self.simulation is None or not draw:
            return None
        return self.simulation.random_generator

    def run(self, rock, element, disable_roughness: bool = False) -> None:
        """Apply the rebound of ``rock`` on ``element`` (a 2-D segment or a 3-D face).

        ``disable_roughness`` is accepted for PlatRock 2-D's call convention: this model has no
        roughness.  ``updated_normal`` is the element's unit normal, as PlatRock's type.
        """
        planar = len(rock.vel) == 2
        size = 2 if planar else 3
        velocity = _finite_vector("rock.vel", rock.vel, size)
        normal = _unit_normal("segment.normal" if planar else "face.normal", element.normal, size)
        if planar:
            spin = np.array([0.0, -float(_finite_vector("rock.angVel", rock.angVel, 1)[0]), 0.0])
            velocity3, normal3 = np.array([velocity[0], 0.0, velocity[1]]), np.array([normal[0], 0.0, normal[1]])
        else:
            spin = _finite_vector("rock.angVel", rock.angVel, 3)
            velocity3, normal3 = velocity, normal
        radius = _positive("rock.radius", rock.radius)
        density = getattr(rock, "density", None)
        density = DEFAULT_DENSITY if density is None else PHYSICAL_LIMITS["density"].check(density)
        self.updated_normal = _like(element.normal, normal)
        if not float(velocity3 @ normal3) < 0.0:  # leaving or sliding along the element: no impact
            self.not_approaching += 1
            return
        properties = {name: getattr(element, name, None) for name in KEPT_PROPERTIES}
        v_out, omega_out, inside = rebound_in_domain(
            velocity3,
            spin,
            normal3,
            radius,
            density,
            self.surrogate,
            self._generator(element),
            self.out_of_domain,
            **properties,
        )
        self.impacts += 1
        if not inside.all():
            self.out_of_domain_impacts += 1
            for name, ok in zip(self.surrogate.input_names, inside):
                self.out_of_domain_by_input[name] += int(not ok)
        if planar:
            rock.vel, rock.angVel = _like(rock.vel, [v_out[0], v_out[2]]), _like(rock.angVel, [-omega_out[1]])
        else:
            rock.vel, rock.angVel = _like(rock.vel, v_out), _like(rock.angVel, omega_out)

    def summary(self) -> dict:
        """What this instance answered: impacts, out-of-domain impacts (and by input), not approaching."""
        return {
            "impacts": self.impacts,
            "out_of_domain_impacts": self.out_of_domain_impacts,
            "out_of_domain_by_input": dict(self.out_of_domain_by_input),
            "not_approaching": self.not_approaching,
            "out_of_domain_policy": self.out_of_domain,
        }


def register(number: int = DEFAULT_NUMBER, model=None, out_of_domain: str = DEFAULT_OUT_OF_DOMAIN) -> type:
    """Make rockbounce PlatRock's bounce model ``number`` and return the class PlatRock will build.

    Segments (2-D) and faces (3-D) with ``bounce_model_number = number`` then rebound through
    the surrogate ``model`` (a path, a ``Surrogate`` or None for the shipped one).  The model's
    parameters (``bounce_model_number``, ``mu_r``, ``rockbounce_draw`` and the embankment's
    ``facing_friction``, ``facing_young``, ``support_tension_modulus``, the thesis' values by
    default) join PlatRock's terrain parameters, so terrain files may carry them per segment or
    face and PlatRock checks them before a run; a model of the thesis' one embankment refuses
    other values of the properties.  Call it
    before building the terrain.  ``number`` may not replace one of PlatRock's own models.
    Outside PlatRock's launcher (a plain Python script) it also sets ``platrock.SICONOS_FOUND``
    to False where PlatRock left it unset, which 2-D runs need when a block leaves the terrain.
    """
    import platrock
    from platrock.Common import BounceModels
    from platrock.Common.Utils import ParametersDescriptorsSet
    from platrock.ThreeD.Objects import Terrain as Terrain3D
    from platrock.TwoD.Objects import Segment

    if not hasattr(platrock, "SICONOS_FOUND"):
        # PlatRock 0.4.6 sets this in its command-line launcher only: in a Python script, a 2-D block
        # leaving the terrain fails the whole simulation without it (its -Shape models need siconos).
        platrock.SICONOS_FOUND = False
    if isinstance(number, bool) or not isinstance(number, int) or number < 0:
        raise ParameterError("number", number, "an integer >= 0")
    existing = BounceModels.number_to_model_correspondance.get(number)
    if existing is not None and not issubclass(existing, RockbounceBounceModel):
        raise ParameterError("number", number, f"a number PlatRock does not use already (it is {existing.__name__})")
    parameters = ParametersDescriptorsSet(
        [
            [["bounce_model_number", "bounce_mod"], "bounce_model_number", "Rebound model", int, 0, number, 0],
            ["mu_r", "mu_r", "μ<sub>r</sub>", float, 0, 100, 0.2],
            [
                "rockbounce_draw",
                "rockbounce_draw",
                "rockbounce: draw rebounds (1) or take the median (0)",
                int,
                0,
                1,
                1,
            ],
            *(
                [
                    name,
                    name,
                    f"rockbounce: {EMBANKMENT[name].long_name} [{EMBANKMENT[name].units}]",
                    float,
                    0,
                    90 if EMBANKMENT[name].units == "degree" else 1e6,
                    EMBANKMENT[name].default,
                ]
                for name in KEPT_PROPERTIES
            ),
        ]
    )
    cls = RockbounceBounceModel.using(model, out_of_domain, number=number, valid_input_attrs=parameters)
    BounceModels.number_to_model_correspondance[number] = cls
    for terrain_parameters in (Segment.valid_input_attrs, Terrain3D.valid_input_soil_geojson_attrs):
        for parameter in parameters.parameters:
            terrain_parameters.add_parameter(parameter)  # skipped where PlatRock has it already
    return cls


def offline_forest_table(directory: str | os.PathLike) -> str:
    """Let PlatRock build simulations without the network, for runs with the forest disabled.

    Every PlatRock ``Simulation`` builds its rock-tree model (``Toe_Tree_2022``), which downloads
    a data table on first use.  This writes a small placeholder table to ``directory`` and points
    PlatRock's data directory there for this process: rock-tree impacts computed with it are
    meaningless, so use it only with ``enable_forest=False`` (rockbounce's tests and benchmarks
    do).  Returns the path of the table.
    """
    import h5py
    from platrock.Common import BounceModels

    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, FOREST_TABLE)
    rows = 1 + len(BounceModels.Toe_Tree_2022.params_weights) + 3  # an index column, the inputs, outputs
    table = np.random.default_rng(0).uniform(0.1, 1.0, size=(16, rows))
    with h5py.File(path, "w") as file:
        file["data"] = table
    BounceModels.DATA_DIR = directory.rstrip("/") + "/"
    tree = BounceModels.Toe_Tree_2022
    tree.raw_data = tree.cKDTree = tree.conv_tab = None  # reloaded from the placeholder
    return path
