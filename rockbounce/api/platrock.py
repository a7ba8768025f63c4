"""A PlatRock bounce model backed by the rockbounce surrogate (PlatRock stays optional).

Written against the interface of PlatRock's 3-D bounce models (platrock 0.4.6,
``platrock/Common/BounceModels.py``: ``Classical``, ``Pfeiffer``, ``Bourrier``),
as used by ``platrock/ThreeD/Engines.py::Rock_terrain_nscd_basic_contact.run``:
the engine calls ``BM.run(r, f)`` with the rock ``r`` and the terrain face ``f``,
then reads ``BM.updated_normal``.  A rock (``platrock/Common/Objects.py::GenericRock``
and ``ThreeD/Objects.py::Sphere``) has ``vel`` and ``angVel`` (``Math.Vector3``, a
numpy array subclass), ``radius``, ``density`` and ``mass``; a face
(``platrock/Common/ThreeDObjects.py::Face``) has a unit ``normal`` pointing out
of the terrain.  The face's own rebound parameters (R_n, R_t, roughness) are not
used: the surrogate replaces them, and no roughness perturbs the normal.

PlatRock's simulations instantiate their models from
``BounceModels.number_to_model_correspondance`` in ``before_run_tasks``; to use
this one, replace an entry of ``simulation.number_to_bounce_model_instance``
after that call (e.g. in a ``before_run_tasks`` override).
"""

from __future__ import annotations

import math

import numpy as np

from ..space import DEFAULT_DENSITY
from .query import rebound, resolve_model


def _density(rock) -> float:
    """``rock.density``, else ``rock.mass`` over the sphere's volume, else ``DEFAULT_DENSITY`` (kg/m3)."""
    density = getattr(rock, "density", None)
    if density is not None:
        return float(density)
    mass = getattr(rock, "mass", None)
    if mass is not None:
        return float(mass) / (4.0 / 3.0 * math.pi * float(rock.radius) ** 3)
    return DEFAULT_DENSITY


class RockbounceBounceModel:
    """PlatRock-style bounce model: ``run(rock, face)`` sets the rebound ``vel`` and ``angVel`` in place.

    ``model``: a ``Surrogate``, a path to one, or None for the shipped default.
    ``rng``: a numpy Generator to draw each rebound from the predictive
    distribution instead of using the median (see ``rockbounce.api.rebound``).
    """

    def __init__(self, model=None, rng: np.random.Generator | None = None):
        self.model = resolve_model(model)
        self.rng = rng
        self.updated_normal = None

    def run(self, rock, face) -> None:
        """Apply the rebound of ``rock`` on ``face``; ``updated_normal`` is the face normal used."""
        v_out, omega_out = rebound(rock.vel, rock.angVel, face.normal, rock.radius, density=_density(rock),
                                   model=self.model, rng=self.rng)
        rock.vel[...] = v_out
        rock.angVel[...] = omega_out
        self.updated_normal = face.normal
